"""
Signal-tools benchmark: numpy-only spline, convolution, Savitzky-Golay and running integral.

Measures, in the same run:

- run time of ``screw_calib.core.signals`` (``CubicSpline``, ``oaconvolve_valid``,
  ``savgol_coeffs``, ``cumulative_trapezoid``) against ``scipy.interpolate.CubicSpline``,
  ``scipy.signal.oaconvolve`` / ``np.convolve``, ``scipy.signal.savgol_coeffs`` and
  ``scipy.integrate.cumulative_trapezoid``, with the largest difference seen;
- what using scipy instead would add to the start-up of ``screw-calib identify``: the import
  time of ``scipy.interpolate``, ``scipy.signal`` and ``scipy.integrate`` in fresh interpreters
  that have already imported everything ``identify`` imports (which includes no scipy module).

Timings are the best of several repeats; the load average is recorded because the machine may
be shared. Prints a table and writes the same figures to ``bench-results/signal_tools.json``.

Usage: ``python benchmarks/bench_signal_tools.py [--quick]``
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
import time
from typing import Callable

import numpy as np
from scipy.integrate import cumulative_trapezoid as scipy_cumulative_trapezoid
from scipy.interpolate import CubicSpline as ScipyCubicSpline
from scipy.signal import oaconvolve, savgol_coeffs as scipy_savgol_coeffs

from screw_calib.core.signals import (
    CubicSpline, cumulative_trapezoid, oaconvolve_valid, savgol_coeffs)

ROOT = Path(__file__).resolve().parents[1]
#: What ``screw-calib identify`` imports before it reads a bag.
IDENTIFY_IMPORTS = ('screw_calib.commands.identify_run, screw_calib.core.identification, '
                    'screw_calib.io')


def best_time(function: Callable[[], object], repeats: int, number: int = 1) -> float:
    """Best mean wall time of ``number`` calls over ``repeats`` repeats [s per call]."""
    best = float('inf')
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            function()
        best = min(best, (time.perf_counter() - start) / number)
    return best


def import_seconds(modules: str, repeats: int, preamble: str = 'numpy') -> list[float]:
    """Wall times [s] of ``import <modules>`` in fresh interpreters after ``import <preamble>``."""
    code = (f'import time, {preamble}; start = time.perf_counter(); import {modules}; '
            'print(time.perf_counter() - start)')
    times = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                             check=True, cwd=ROOT)
        times.append(float(out.stdout.strip()))
    return times


def relative_difference(ours: np.ndarray, reference: np.ndarray) -> float:
    """Largest absolute difference over the largest reference magnitude."""
    return float(np.max(np.abs(ours - reference)) / np.max(np.abs(reference)))


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, write the JSON file."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--quick', action='store_true', help='fewer repeats, no 10^6 spline')
    parser.add_argument('--output', type=Path,
                        default=ROOT / 'bench-results' / 'signal_tools.json')
    args = parser.parse_args(argv)
    repeats = 3 if args.quick else 7
    rng = np.random.default_rng(0)
    rows: list[tuple[str, float, float, float]] = []

    for count in ((100_000,) if args.quick else (100_000, 1_000_000)):
        # 1 kHz encoder stamps with jitter and a few dropouts.
        steps = 1e-3 * rng.uniform(0.8, 1.2, count - 1)
        steps[rng.choice(count - 1, count // 1000, replace=False)] *= 20.0
        x = np.concatenate([[0.0], np.cumsum(steps)])
        y = 0.2 * np.sin(3.0 * x) + 1e-4 * rng.normal(size=count)
        points = np.sort(rng.uniform(x[0], x[-1], count))
        ours = CubicSpline(x, y)
        reference = ScipyCubicSpline(x, y)
        rows.append((f'spline build n={count}', best_time(lambda: CubicSpline(x, y), repeats),
                     best_time(lambda: ScipyCubicSpline(x, y), repeats),
                     relative_difference(ours(points), reference(points))))
        rows.append((f'spline eval n={count}', best_time(lambda: ours(points), repeats),
                     best_time(lambda: reference(points), repeats),
                     relative_difference(ours(points), reference(points))))

    signal = np.cumsum(rng.normal(size=100_000))
    for taps in (16, 32, 40, 64, 201, 401):
        kernel = rng.normal(size=taps)
        exact = np.convolve(signal, kernel, 'valid')
        ours_s = best_time(lambda: oaconvolve_valid(signal, kernel), repeats, 3)
        rows.append((f'conv 1e5 x {taps} vs scipy', ours_s,
                     best_time(lambda: oaconvolve(signal, kernel, 'valid'), repeats, 3),
                     relative_difference(oaconvolve_valid(signal, kernel), exact)))
        rows.append((f'conv 1e5 x {taps} vs np.convolve', ours_s,
                     best_time(lambda: np.convolve(signal, kernel, 'valid'), repeats, 3),
                     relative_difference(oaconvolve_valid(signal, kernel), exact)))
    for length in (51, 201):
        rows.append((f'savgol_coeffs({length}, 3)',
                     best_time(lambda: savgol_coeffs(length, 3), repeats, 20),
                     best_time(lambda: scipy_savgol_coeffs(length, 3), repeats, 20),
                     relative_difference(savgol_coeffs(length, 3),
                                         scipy_savgol_coeffs(length, 3))))

    # A gyro rate at irregular 1 kHz stamps, integrated to an angle.
    rate = np.sin(3.0 * x) + 1e-3 * rng.normal(size=x.size)
    rows.append((f'cumulative trapezoid n={x.size}',
                 best_time(lambda: cumulative_trapezoid(rate, x), repeats, 3),
                 best_time(lambda: scipy_cumulative_trapezoid(rate, x, initial=0.0), repeats, 3),
                 relative_difference(cumulative_trapezoid(rate, x),
                                     scipy_cumulative_trapezoid(rate, x, initial=0.0))))

    import_repeats = 3 if args.quick else 5
    ours_import = import_seconds('screw_calib.core.signals', import_repeats)
    scipy_import = import_seconds('scipy.interpolate, scipy.signal, scipy.integrate',
                                  import_repeats)
    rows.append(('import (fresh interpreter)', min(ours_import), min(scipy_import), 0.0))
    identify_imports = import_seconds(IDENTIFY_IMPORTS, import_repeats)
    added = {module: import_seconds(module, import_repeats, IDENTIFY_IMPORTS)
             for module in ('scipy.interpolate', 'scipy.signal', 'scipy.integrate')}

    print(f'{"case":<34}{"ours [ms]":>12}{"reference [ms]":>16}{"speed-up":>10}'
          f'{"rel. diff":>11}')
    for name, ours_s, reference_s, difference in rows:
        print(f'{name:<34}{ours_s * 1e3:>12.3f}{reference_s * 1e3:>16.3f}'
              f'{reference_s / ours_s:>10.2f}{difference:>11.1e}')

    print(f"import of identify's modules: {min(identify_imports) * 1e3:.0f} ms; scipy would add "
          + ', '.join(f'{module} {min(times) * 1e3:.0f} ms' for module, times in added.items())
          + f' on top (fresh interpreters, best of {import_repeats})')
    results = {
        'cases': [{'case': name, 'ours_s': ours_s, 'reference_s': reference_s,
                   'speedup': reference_s / ours_s, 'relative_difference': difference}
                  for name, ours_s, reference_s, difference in rows],
        'import_signals_s': ours_import,
        'import_scipy_interpolate_signal_integrate_s': scipy_import,
        'import_identify_s': identify_imports,
        'import_after_identify_s': added,
    }
    results.update({
        'load_average': list(os.getloadavg()), 'cpu_count': os.cpu_count(),
        'python': platform.python_version(), 'numpy': np.__version__,
        'note': 'best of repeats on a shared machine; import times in fresh interpreters '
                'with numpy already imported',
    })
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')
    print(f'load average {os.getloadavg()[0]:.2f}; wrote {args.output}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
