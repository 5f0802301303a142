"""
Both identification methods on the real ABB + consumer-IMU recordings in ``shared/``.

Each of the eight recordings of ``shared/real/abb_imu_dataset`` (README there) is converted by
``screw_calib.io.abb_imu_dataset`` (NaN rows and the stamp that goes back left out), written
as a bag and identified by ``run_identify``, as ``screw-calib identify BAG`` would, with the
screw engine and with ``--method thesis``. The IMU mount on the robot's tool is unknown, so the
identified lines are compared after the best rigid alignment onto the robot's (rotation from
the axes, translation from the lines) and by the mount-free invariants: the angles between
the three identified axes (truth 90 deg) and the distances between their lines (truth 0 mm).

Usage: ``python benchmarks/bench_real.py [--data DIR] [--methods screw,thesis]
[--output FILE] [--raw]``. Prints a table and writes ``bench-results/bench_real.json``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import tempfile
import time

import numpy as np

from screw_calib.commands.identify import run_identify
from screw_calib.core.kinematics import align_lines, line_invariants
from screw_calib.io.abb_imu_dataset import (
    dataset_files, DatasetRecording, JOINT_NAMES, load_dataset_file, locate_dataset)
from screw_calib.io.bag_writer import write_recording

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'bench-results' / 'bench_real.json'
#: ``bench_real.json`` of the engine before the real-sensor work, printed beside each run.
BASELINE = ROOT / 'benchmarks' / 'baselines' / 'bench_real_before.json'
METHODS = ('screw', 'thesis')
#: Pairs of joints whose invariants are reported (rot_y-rot_z, rot_y-rot_x, rot_z-rot_x).
PAIRS = ((0, 1), (0, 2), (1, 2))
GOALS = {'calibrated': 8, 'median_line_mm': 5.0, 'rot_y_rot_x_axis_deg': 0.5}


def identify_one(converted: DatasetRecording, bag: Path, method: str) -> dict:
    """Identify one converted recording with one method; the figures, or the error."""
    start = time.perf_counter()
    try:
        outcome = run_identify(bag, bag.parent / f'{method}.yaml', method=method)
    except Exception as err:  # noqa: B902 - every failure is a figure of this benchmark
        return {'calibrated': False, 'error': f'{type(err).__name__}: {err}',
                'seconds': time.perf_counter() - start}
    result = outcome.result
    model = result.model
    order = [model.names.index(name) for name in JOINT_NAMES]
    axes = np.array([model.joints[i].axis for i in order])
    points = np.array([model.joints[i].point for i in order])
    truth = converted.truth
    aligned = align_lines(axes, points, truth.axes, truth.points)
    angles, distances = line_invariants(axes, points)
    return {
        'calibrated': True,
        'seconds': time.perf_counter() - start,
        'lag_ms': 1e3 * result.lag_s,
        'axis_errors_deg': dict(zip(JOINT_NAMES, aligned.axis_errors_deg.tolist())),
        'line_errors_mm': dict(zip(JOINT_NAMES, aligned.line_errors_mm.tolist())),
        'axis_angles_deg': {f'{JOINT_NAMES[i]}-{JOINT_NAMES[j]}': float(angles[i, j])
                            for i, j in PAIRS},
        'line_distances_mm': {f'{JOINT_NAMES[i]}-{JOINT_NAMES[j]}': float(distances[i, j])
                              for i, j in PAIRS},
        'warnings': len(result.warnings),
    }


def run(data: Path, methods: tuple[str, ...], clean: bool = True) -> list[dict]:
    """Convert (``clean``: without NaN rows and stamps going back) and identify every file."""
    rows = []
    for path in dataset_files(data):
        converted = load_dataset_file(path, clean=clean)
        row = {'recording': converted.label,
               'imu_samples': int(converted.recording.imu_stamp_ns.size),
               'robot_reports': int(converted.recording.joint_stamp_ns.size),
               'nan_rows_left_out': int(converted.nonfinite_rows.size),
               'stamps_back_left_out': int(converted.nonincreasing_rows.size),
               'truth_fit_residual_mm': converted.truth.fit_residual_mm.tolist()}
        with tempfile.TemporaryDirectory(prefix='bench_real_') as folder:
            bag = Path(folder) / 'bag'
            write_recording(converted.recording, bag)
            for method in methods:
                row[method] = identify_one(converted, bag, method)
        rows.append(row)
    return rows


def summary(rows: list[dict], method: str) -> dict:
    """Calibrated count, median and worst line error, worst axis error per joint."""
    done = [r[method] for r in rows if r[method]['calibrated']]
    out: dict = {'calibrated': len(done), 'recordings': len(rows)}
    if not done:
        return out
    lines = [max(r['line_errors_mm'].values()) for r in done]
    out['median_worst_line_mm'] = float(np.median(lines))
    out['median_line_mm'] = float(np.median([v for r in done
                                             for v in r['line_errors_mm'].values()]))
    out['worst_line_mm'] = float(max(lines))
    out['worst_axis_deg'] = {name: float(max(r['axis_errors_deg'][name] for r in done))
                             for name in JOINT_NAMES}
    out['axis_deg_range'] = [float(min(min(r['axis_errors_deg'].values()) for r in done)),
                             float(max(max(r['axis_errors_deg'].values()) for r in done))]
    return out


def _round(value: object) -> object:
    """Round the floats of a figure for printing (dicts and lists of floats too)."""
    if isinstance(value, dict):
        return {k: _round(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_round(v) for v in value]
    return round(value, 2) if isinstance(value, float) else value


def print_table(rows: list[dict], methods: tuple[str, ...]) -> None:
    """One line per recording and method."""
    names = '/'.join(name.removeprefix('rot_') for name in JOINT_NAMES)
    header = (f"{'recording':22s} {'method':7s} {'axis err deg ' + names:>24s} "
              f"{'line err mm ' + names:>24s} {'angles deg yz/yx/zx':>22s} "
              f"{'dist mm yz/yx/zx':>20s} {'lag ms':>7s}")
    print(header)
    print('-' * len(header))
    for row in rows:
        for method in methods:
            cell = row[method]
            if not cell['calibrated']:
                print(f"{row['recording']:22s} {method:7s} FAILED: {cell['error'][:90]}")
                continue

            def triple(values: dict, digits: int) -> str:
                return ' '.join(f'{v:.{digits}f}' for v in values.values())
            print(f"{row['recording']:22s} {method:7s} "
                  f"{triple(cell['axis_errors_deg'], 2):>24s} "
                  f"{triple(cell['line_errors_mm'], 1):>24s} "
                  f"{triple(cell['axis_angles_deg'], 2):>22s} "
                  f"{triple(cell['line_distances_mm'], 1):>20s} {cell['lag_ms']:7.1f}")


def main() -> None:
    """Run, print the table and the goals, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--data', type=Path, default=None,
                        help='dataset folder (default: shared/real/abb_imu_dataset beside '
                             'the repository or a parent of it)')
    parser.add_argument('--methods', default=','.join(METHODS),
                        help='comma-separated methods (default: %(default)s)')
    parser.add_argument('--output', type=Path, default=RESULTS, help='JSON to write')
    parser.add_argument('--raw', action='store_true',
                        help='keep the NaN rows and the stamp that goes back, for the engine '
                             'to handle (default: the converter leaves them out)')
    args = parser.parse_args()
    data = args.data or locate_dataset(ROOT / 'benchmarks')
    if data is None:
        parser.error('shared/real/abb_imu_dataset not found beside the repository; pass --data')
    methods = tuple(m for m in args.methods.split(',') if m)
    rows = run(data, methods, clean=not args.raw)
    print(f'\nReal recordings ({data}): axis errors after the best rotation, line errors after '
          'the best rigid motion; truth: angles 90 deg, distances 0 mm\n')
    print_table(rows, methods)
    summaries = {method: summary(rows, method) for method in methods}
    # The baseline is of the cleaned conversion: compared only with cleaned runs.
    before = (json.loads(BASELINE.read_text())['summary']
              if BASELINE.is_file() and not args.raw else {})
    print()
    for method, figures in summaries.items():
        for label, values in (('now', figures), ('before', before.get(method))):
            if values is None:
                continue
            text = ', '.join(f'{k} {v:.2f}' if isinstance(v, float) else f'{k} {_round(v)}'
                             for k, v in values.items())
            print(f'{method:7s} {label:7s} {text}')
    checks = {}
    if 'screw' in summaries and summaries['screw']['calibrated']:
        screw = summaries['screw']
        checks = {
            '8 of 8 calibrate': screw['calibrated'] >= GOALS['calibrated'],
            'median (over recordings) of the worst line error <= 5 mm':
                screw['median_worst_line_mm'] <= GOALS['median_line_mm'],
            'rot_y / rot_x axes <= 0.5 deg': max(
                screw['worst_axis_deg']['rot_y'], screw['worst_axis_deg']['rot_x'])
            <= GOALS['rot_y_rot_x_axis_deg'],
        }
        print('\nGoals (screw engine):')
        for label, ok in checks.items():
            print(f"  [{'PASS' if ok else 'FAIL'}] {label}")
    args.output.parent.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()
    args.output.write_text(json.dumps({
        'raw': bool(args.raw), 'rows': rows, 'summary': summaries, 'goals': GOALS,
        'checks': {k: bool(v) for k, v in checks.items()}, 'load_average': load}, indent=2))
    print(f'\nwrote {args.output} (load average {load[0]:.2f})')


if __name__ == '__main__':
    main()
