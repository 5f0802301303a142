"""
Time and size of report.html for a 100 s, 1 kHz IMU + 250 Hz JointState, 6-joint bag.

Writes the bag with the simulator (Ranger Mark I, BMI088 noise, 9 arcs of 15 deg per joint, as
``bench_identify_speed``) in a temporary folder, then measures:

- ``screw-calib identify BAG -o c.yaml`` as a process, without and with ``--report`` (wall and
  CPU time): the difference is what the report costs a user;
- in-process CPU time: ``render_report`` (figures + page) on an already identified result, cold
  (first call) and warm, split into the workspace sample and each figure;
- why the figures are SVG written by ``report.svg`` and not by matplotlib (a declared dependency
  that could draw them): in a fresh process, the CPU time of ``import matplotlib.figure`` alone,
  and in process the CPU time of the smallest matplotlib panel (one Axes, one 1 400-point line,
  saved as SVG), times the report's panel count, a lower bound of its drawing cost;
- the size of report.html and of each figure.

Prints a table and writes ``bench-results/report.json``. Wall times are on a shared machine; the
load average is recorded with them.

Usage: ``python benchmarks/bench_report.py [--repeats 3] [--keep DIR]``
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import re
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

from bench_identify_speed import run_process
from screw_calib.core.kinematics import gravity_in_reference, ranger_mark1
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'bench-results' / 'report.json'
#: Plot panels in the report (timeline 3, fit 3, chain 1, uncertainty 2 + colour bar, IMU
#: terms 3 + 2 matrices): what matplotlib would draw as Axes.
REPORT_PANELS = 15
MATPLOTLIB_IMPORT = ('import time, numpy; start = time.process_time(); import matplotlib.figure; '
                     'print(time.process_time() - start)')


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--keep', type=Path, default=None,
                        help='folder to keep the bag and reports in (default: a temporary one)')
    options = parser.parse_args(argv)
    if options.keep is not None:
        options.keep.mkdir(parents=True, exist_ok=True)
        figures = run(options.keep, options.repeats)
    else:
        with tempfile.TemporaryDirectory() as folder:
            figures = run(Path(folder), options.repeats)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(figures, indent=2) + '\n', encoding='utf-8')
    print_table(figures)
    print(f'wrote {RESULTS}')
    return 0


def run(folder: Path, repeats: int) -> dict[str, Any]:
    """Make the bag and take every measurement."""
    from screw_calib.core.identification import IdentificationConfig, identify_recording
    from screw_calib.io.bag_reader import load_bag
    from screw_calib.io.bag_writer import write_recording
    from screw_calib.report import ReportInputs

    model, base = ranger_mark1()
    plan = plan_calibration(model.home, ArcProtocol(repeats=9, periods_s=(1.0,)))
    recording = simulate_recording(model, gravity_in_reference(base), plan,
                                   ImuNoiseProfile.bmi088(7),
                                   SimulationConfig(imu_rate_hz=1000.0, joint_rate_hz=250.0,
                                                    seed=7))
    bag = folder / 'bench_report_100s'
    if not bag.exists():
        write_recording(recording, bag)
    command = [sys.executable, '-m', 'screw_calib.cli', 'identify', str(bag), '-o',
               str(folder / 'c.yaml'), '--quiet']
    without: list[tuple[float, float]] = []
    with_report: list[tuple[float, float]] = []
    report_option = ['--report', str(folder / 'report.html')]
    for _ in range(repeats):
        for runs, extra in ((without, []), (with_report, report_option)):
            wall, _, code, stderr, cpu = run_process(command + extra)
            if code != 0:
                raise RuntimeError(f'identify exited {code}: {stderr[-2000:]}')
            runs.append((wall, cpu))
    html = (folder / 'report.html').read_text(encoding='utf-8')
    figure_sizes = {number: len(body.encode()) for number, body in re.findall(
        r'<figure data-figure="(\d)"[^>]*>(.*?)</figure>', html, re.S)}

    read = load_bag(bag)
    result = identify_recording(read.recording, IdentificationConfig(fit_traces=True))
    inputs = ReportInputs(result, read.recording, str(bag), 'bench',
                          tuple(read.warnings) + tuple(result.warnings))
    from screw_calib.report import render_report
    from screw_calib.report.figures_model import chain_svg, imu_terms_svg, uncertainty_svg
    from screw_calib.report.figures_time import fit_svg, timeline_svg

    render_times = []
    for _ in range(repeats + 1):
        start = time.process_time()
        render_report(inputs)
        render_times.append(time.process_time() - start)
    parts: dict[str, float] = {}
    start = time.process_time()
    workspace = inputs.workspace()
    parts['workspace sample'] = time.process_time() - start
    for name, draw in (('1 timeline', lambda: timeline_svg(inputs)),
                       ('2 fit', lambda: fit_svg(inputs)), ('3 chain', lambda: chain_svg(inputs)),
                       ('4 uncertainty', lambda: uncertainty_svg(inputs, workspace)),
                       ('5 IMU terms', lambda: imu_terms_svg(inputs))):
        start = time.process_time()
        draw()
        parts[name] = time.process_time() - start
    imports = [float(subprocess.run([sys.executable, '-c', MATPLOTLIB_IMPORT], check=True,
                                    capture_output=True, text=True).stdout)
               for _ in range(repeats)]
    return {
        'bag': {'duration_s': float(plan.duration_s), 'imu_samples': int(
            recording.imu_stamp_ns.size), 'joint_samples': int(recording.joint_stamp_ns.size)},
        'identify_process_s': {'without_report': without, 'with_report': with_report},
        'render_report_cpu_s': {'cold': render_times[0], 'warm': render_times[1:]},
        'render_parts_cpu_s': parts,
        'matplotlib_import_cpu_s': imports,
        'matplotlib_panel_cpu_s': smallest_matplotlib_panel(repeats),
        'report_panels': REPORT_PANELS,
        'report_bytes': len(html.encode()),
        'figure_bytes': figure_sizes,
        'load_average': os.getloadavg(),
    }


def smallest_matplotlib_panel(repeats: int) -> float:
    """Return the median CPU time [s] of one Axes with one 1 400-point line saved as SVG."""
    import io

    import matplotlib
    from matplotlib.figure import Figure
    import numpy as np

    times = []
    x = np.linspace(0.0, 100.0, 1400)
    for _ in range(repeats + 1):
        start = time.process_time()
        with matplotlib.rc_context({'svg.fonttype': 'none'}):
            figure = Figure(figsize=(11.0, 1.5))
            axes = figure.add_subplot()
            axes.plot(x, np.sin(x))
            figure.savefig(io.StringIO(), format='svg')
        times.append(time.process_time() - start)
    return statistics.median(times[1:])


def print_table(figures: dict[str, Any]) -> None:
    """Print the measurements as a table."""
    runs = figures['identify_process_s']
    without = [w for w, _ in runs['without_report']]
    with_report = [w for w, _ in runs['with_report']]
    cpu_without = [c for _, c in runs['without_report']]
    cpu_with = [c for _, c in runs['with_report']]
    render = figures['render_report_cpu_s']
    imports = figures['matplotlib_import_cpu_s']
    panel = figures['matplotlib_panel_cpu_s']
    rows = [
        ('bag', f'{figures["bag"]["duration_s"]:.1f} s, {figures["bag"]["imu_samples"]} IMU, '
                f'{figures["bag"]["joint_samples"]} joint samples'),
        ('identify process, no report (median wall / CPU)',
         f'{statistics.median(without):.2f} s / {statistics.median(cpu_without):.2f} s'),
        ('identify process, --report (median wall / CPU)',
         f'{statistics.median(with_report):.2f} s / {statistics.median(cpu_with):.2f} s'),
        ('report cost in the process (median wall / CPU)',
         f'{statistics.median(with_report) - statistics.median(without):.2f} s / '
         f'{statistics.median(cpu_with) - statistics.median(cpu_without):.2f} s'),
        ('render_report CPU, cold / warm median',
         f'{render["cold"]:.3f} s / {statistics.median(render["warm"]):.3f} s'),
        ('  of which (CPU)', ', '.join(f'{name} {value * 1e3:.0f} ms'
                                       for name, value in figures['render_parts_cpu_s'].items())),
        ('matplotlib instead: import matplotlib.figure (CPU, fresh process, median)',
         f'{statistics.median(imports):.2f} s'),
        ('matplotlib instead: smallest panel to SVG (CPU) x panels',
         f'{panel * 1e3:.0f} ms x {figures["report_panels"]} = '
         f'{panel * figures["report_panels"]:.2f} s'),
        ('report.html size', f'{figures["report_bytes"] / 1e6:.2f} MB'),
        ('figure sizes [kB]', ', '.join(f'{k}: {v / 1e3:.0f}'
                                        for k, v in sorted(figures['figure_bytes'].items()))),
        ('load average (1, 5, 15 min)', ', '.join(f'{v:.2f}' for v in figures['load_average'])),
    ]
    width = max(len(label) for label, _ in rows)
    for label, value in rows:
        print(f'{label:<{width}}  {value}')


if __name__ == '__main__':
    sys.exit(main())
