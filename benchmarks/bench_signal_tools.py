"""
Signal-tools benchmark: numpy-only spline, convolution and Savitzky-Golay beside scipy.

Measures, in the same run:

- run time of ``screw_calib.core.signals.primitives`` (``CubicSpline``, ``oaconvolve_valid``,
  ``savgol_coeffs``) against ``scipy.interpolate.CubicSpline``, ``scipy.signal.oaconvolve`` /
  ``np.convolve`` and ``scipy.signal.savgol_coeffs``, with the largest difference seen;
- import cost in fresh interpreters (numpy already imported, as in the identification):
  ``import screw_calib.core.signals.primitives`` against
  ``import scipy.interpolate, scipy.signal``;
- with ``--bag``, the end-to-end ``screw-calib identify <bag>`` wall time of the committed tree
  (``git archive HEAD``) before and after switching ``core/identify.py`` to this module (a
  patched temporary copy; the working tree is not touched), and whether both print the same.

Timings are the best of several repeats; the load average is recorded because the machine may
be shared. Prints a table and writes the same figures to ``bench-results/signal_tools.json``.

Usage: ``python benchmarks/bench_signal_tools.py [--quick] [--bag bags/ranger_mark1_sample]``
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Callable

import numpy as np
from scipy.interpolate import CubicSpline as ScipyCubicSpline
from scipy.signal import oaconvolve, savgol_coeffs as scipy_savgol_coeffs

from screw_calib.core.signals import CubicSpline, oaconvolve_valid, savgol_coeffs

ROOT = Path(__file__).resolve().parents[1]
#: The change that moves core/identify.py onto signal_tools (old text, new text).
IDENTIFY_PATCH = (
    ('from scipy.interpolate import CubicSpline\nfrom scipy.signal import oaconvolve, '
     'savgol_coeffs\n', ''),
    ('from screw_calib.core.identification.segmentation import',
     'from screw_calib.core.signals.primitives import '
     'CubicSpline, oaconvolve_valid, savgol_coeffs\n'
     'from screw_calib.core.identification.segmentation import'),
    ("rate = oaconvolve(q, -kernel.first_derivative[::-1], 'valid')",
     'rate = oaconvolve_valid(q, -kernel.first_derivative[::-1])'),
    ("acc = oaconvolve(q, kernel.second_derivative[::-1], 'valid')",
     'acc = oaconvolve_valid(q, kernel.second_derivative[::-1])'),
)


def best_time(function: Callable[[], object], repeats: int, number: int = 1) -> float:
    """Best mean wall time of ``number`` calls over ``repeats`` repeats [s per call]."""
    best = float('inf')
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            function()
        best = min(best, (time.perf_counter() - start) / number)
    return best


def import_seconds(modules: str, repeats: int) -> list[float]:
    """Wall times [s] of ``import <modules>`` in fresh interpreters, numpy imported beforehand."""
    code = ('import time, numpy; start = time.perf_counter(); import ' + modules
            + '; print(time.perf_counter() - start)')
    times = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                             check=True, cwd=ROOT)
        times.append(float(out.stdout.strip()))
    return times


def relative_difference(ours: np.ndarray, reference: np.ndarray) -> float:
    """Largest absolute difference over the largest reference magnitude."""
    return float(np.max(np.abs(ours - reference)) / np.max(np.abs(reference)))


def run_identify(tree: Path, bag: Path, output: Path) -> tuple[float, str]:
    """Run ``screw_calib.cli identify`` from source tree ``tree``; return wall time [s], stdout."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    start = time.perf_counter()
    out = subprocess.run([sys.executable, '-m', 'screw_calib.cli', 'identify', str(bag), '-o',
                          str(output)], capture_output=True, text=True, check=True, env=env,
                         cwd=tree)
    seconds = time.perf_counter() - start
    table = '\n'.join(line for line in out.stdout.splitlines() if not line.startswith('wrote'))
    return seconds, table


def end_to_end(bag: Path, repeats: int) -> dict:
    """Identify ``bag`` with the committed tree before and after the identify.py switch."""
    work = Path(tempfile.mkdtemp(prefix='bench_signal_tools_'))
    try:
        trees = {}
        for name in ('before', 'after'):
            tree = work / name
            tree.mkdir()
            archive = subprocess.run(['git', 'archive', 'HEAD', 'screw_calib'], cwd=ROOT,
                                     capture_output=True, check=True).stdout
            subprocess.run(['tar', '-x', '-C', str(tree)], input=archive, check=True)
            shutil.copy(ROOT / 'screw_calib' / 'core' / 'signal_tools.py',
                        tree / 'screw_calib' / 'core' / 'signal_tools.py')
            trees[name] = tree
        identify = trees['after'] / 'screw_calib' / 'core' / 'identify.py'
        source = identify.read_text(encoding='utf-8')
        if 'from scipy.interpolate import CubicSpline' not in source:
            return {'skipped': 'HEAD core/identify.py no longer imports scipy.interpolate'}
        for old, new in IDENTIFY_PATCH:
            if old not in source:
                return {'skipped': f'identify.py changed: {old!r} not found'}
            source = source.replace(old, new, 1)
        identify.write_text(source, encoding='utf-8')
        for tree in trees.values():
            where = subprocess.run(
                [sys.executable, '-c', 'import screw_calib; print(screw_calib.__file__)'],
                capture_output=True, text=True, check=True, cwd=tree,
                env=dict(os.environ, PYTHONPATH=str(tree))).stdout.strip()
            if not where.startswith(str(tree)):
                return {'skipped': f'PYTHONPATH did not take precedence: {where}'}
        result = {}
        tables = {}
        for name, tree in trees.items():
            times = []
            for _ in range(repeats):
                seconds, tables[name] = run_identify(tree, bag, work / f'{name}.yaml')
                times.append(seconds)
            result[f'{name}_s'] = min(times)
            result[f'{name}_all_s'] = times
        result['same_output'] = tables['before'] == tables['after']
        return result
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, write the JSON file."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--quick', action='store_true', help='fewer repeats, no 10^6 spline')
    parser.add_argument('--bag', type=Path, default=None,
                        help='also time `identify BAG` end to end before/after the switch')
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

    import_repeats = 3 if args.quick else 5
    ours_import = import_seconds('screw_calib.core.signals.primitives', import_repeats)
    scipy_import = import_seconds('scipy.interpolate, scipy.signal', import_repeats)
    rows.append(('import (fresh interpreter)', min(ours_import), min(scipy_import), 0.0))

    print(f'{"case":<34}{"ours [ms]":>12}{"reference [ms]":>16}{"speed-up":>10}'
          f'{"rel. diff":>11}')
    for name, ours_s, reference_s, difference in rows:
        print(f'{name:<34}{ours_s * 1e3:>12.3f}{reference_s * 1e3:>16.3f}'
              f'{reference_s / ours_s:>10.2f}{difference:>11.1e}')

    results = {
        'cases': [{'case': name, 'ours_s': ours_s, 'reference_s': reference_s,
                   'speedup': reference_s / ours_s, 'relative_difference': difference}
                  for name, ours_s, reference_s, difference in rows],
        'import_signal_tools_s': ours_import,
        'import_scipy_interpolate_signal_s': scipy_import,
    }
    if args.bag is not None:
        e2e = end_to_end(args.bag.resolve(), 2 if args.quick else 3)
        results['identify_end_to_end'] = e2e
        if 'skipped' in e2e:
            print(f'identify end to end: skipped ({e2e["skipped"]})')
        else:
            print(f'identify {args.bag} end to end: before {e2e["before_s"]:.2f} s, after '
                  f'{e2e["after_s"]:.2f} s (best of {len(e2e["before_all_s"])}), same printed '
                  f'table: {e2e["same_output"]}')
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
