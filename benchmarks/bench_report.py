"""
Time and size of report.html for a 100 s, 1 kHz IMU + 250 Hz JointState, 6-joint bag.

Writes the bag with the simulator (Ranger Mark I, BMI088 noise, 9 arcs of 15 deg per joint, as
``bench_identify_speed``) in a temporary folder, then measures:

- ``screw-calib identify BAG -o c.yaml`` as a process, without and with ``--report`` (wall and
  CPU time): the difference is what the report costs a user, plotting-library import included;
- in-process: the plotting-library import alone, and ``render_report`` (figures + page) on an
  already identified result, cold (first call) and warm;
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
GOAL_S = 1.0
GOAL_MB = 3.0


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
    result = identify_recording(read.recording, IdentificationConfig())
    inputs = ReportInputs(result, read.recording, str(bag), 'bench',
                          tuple(read.warnings) + tuple(result.warnings))
    start = time.perf_counter()
    import matplotlib.figure  # noqa: F401  (the import the report pays once)
    import_s = time.perf_counter() - start
    from screw_calib.report import render_report

    render_times = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        render_report(inputs)
        render_times.append(time.perf_counter() - start)
    return {
        'bag': {'duration_s': float(plan.duration_s), 'imu_samples': int(
            recording.imu_stamp_ns.size), 'joint_samples': int(recording.joint_stamp_ns.size)},
        'identify_process_s': {'without_report': without, 'with_report': with_report},
        'matplotlib_import_s': import_s,
        'render_report_s': {'cold': render_times[0], 'warm': render_times[1:]},
        'report_bytes': len(html.encode()),
        'figure_bytes': figure_sizes,
        'load_average': os.getloadavg(),
        'goal': {'report_s': GOAL_S, 'report_mb': GOAL_MB},
    }


def print_table(figures: dict[str, Any]) -> None:
    """Print the measurements as a table."""
    runs = figures['identify_process_s']
    without = [w for w, _ in runs['without_report']]
    with_report = [w for w, _ in runs['with_report']]
    cpu_without = [c for _, c in runs['without_report']]
    cpu_with = [c for _, c in runs['with_report']]
    render = figures['render_report_s']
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
        ('matplotlib import (in process)', f'{figures["matplotlib_import_s"]:.2f} s'),
        ('render_report cold / warm median',
         f'{render["cold"]:.2f} s / {statistics.median(render["warm"]):.2f} s '
         f'(goal {figures["goal"]["report_s"]:.1f} s)'),
        ('report.html size', f'{figures["report_bytes"] / 1e6:.2f} MB '
                             f'(goal < {figures["goal"]["report_mb"]:.0f} MB)'),
        ('figure sizes [kB]', ', '.join(f'{k}: {v / 1e3:.0f}'
                                        for k, v in sorted(figures['figure_bytes'].items()))),
        ('load average (1, 5, 15 min)', ', '.join(f'{v:.2f}' for v in figures['load_average'])),
    ]
    width = max(len(label) for label, _ in rows)
    for label, value in rows:
        print(f'{label:<{width}}  {value}')


if __name__ == '__main__':
    sys.exit(main())
