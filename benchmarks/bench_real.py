"""
Both identification methods on the real ABB + consumer-IMU recordings in ``shared/``.

Each of the eight recordings of ``shared/real/abb_imu_dataset`` (README there) is converted by
``screw_calib.io.abb_imu_dataset`` (NaN rows and the stamp that goes back left out), written
as a bag and identified by ``run_identify``, as ``screw-calib identify BAG`` would, with the
screw engine and with ``--method thesis``. The IMU mount on the robot's tool is unknown, so the
identified lines are compared after the best rigid alignment onto the robot's (rotation from
the axes, translation from the lines) and by the mount-free invariants: the angles between
the three identified axes (truth 90 deg) and the distances between their lines (truth 0 mm).
A second table (``data_limits``) measures what each recording allows: the accelerometer
magnitude's spread over orientations beside the centripetal term the lines are read from; a
last one (``noise_floor``) what the screw engine's own covariances give in the same comparison,
and what the covariances of the calibration file's accuracy estimate give (``accuracy`` of
``run_identify``'s outcome: the propagated ones grown by the misfit the data show): where the
true worst line falls among the worst lines drawn from them (uniform over 0-1 if honest).

Usage: ``python benchmarks/bench_real.py [--data DIR] [--methods screw,thesis]
[--output FILE] [--raw]``. Prints a table and writes ``bench-results/bench_real.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import tempfile
import time

import numpy as np

from screw_calib.commands.identify_run import run_identify
from screw_calib.core.constants import STANDARD_GRAVITY
from screw_calib.core.kinematics import align_lines, line_invariants
from screw_calib.io.abb_imu_dataset import (
    dataset_files, DatasetRecording, JOINT_NAMES, load_dataset_file, locate_dataset, phase_turn)
from screw_calib.io.bag_writer import write_recording

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'bench-results' / 'bench_real.json'
#: ``bench_real.json`` of the engine before the real-sensor work, printed beside each run.
BASELINE = ROOT / 'benchmarks' / 'baselines' / 'bench_real_before.json'
METHODS = ('screw', 'thesis')
#: Pairs of joints whose invariants are reported (rot_y-rot_z, rot_y-rot_x, rot_z-rot_x).
PAIRS = ((0, 1), (0, 2), (1, 2))
#: The joints' short names as the tables' column groups print them (y/z/x).
JOINT_LABELS = '/'.join(name.removeprefix('rot_') for name in JOINT_NAMES)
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
    angles, distances = line_invariants(axes, points)
    aligned = align_lines(axes, points, truth.axes, truth.points)
    floor = noise_floor(axes, points, [result.joints[i].axis_covariance for i in order],
                        [result.joints[i].point_covariance for i in order])
    accuracy = outcome.accuracy
    claimed = noise_floor(axes, points, [accuracy.axis_covariances[i] for i in order],
                          [accuracy.point_covariances[i] for i in order],
                          float(aligned.line_errors_mm.max()))
    # The z line's offset at the truth point from its axis error alone: the distance along
    # the axis from the aligned identified point to the truth point, times the angle.
    z_index = JOINT_NAMES.index('rot_z')
    aligned_point = aligned.rotation @ points[z_index] + aligned.translation
    along = abs(float((aligned_point - truth.points[z_index]) @ truth.axes[z_index]))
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
        'point_std_mm': dict(zip(JOINT_NAMES, [result.model.joints[i].quality.point_std_mm
                                               for i in order])),
        'noise_only_worst_line_mm': floor[0], 'noise_only_within_goal': floor[1],
        'estimate_worst_line_mm': claimed[0], 'estimate_truth_quantile': claimed[2],
        'estimate_tip_rms_mm': accuracy.tip_rms_mm,
        'estimate_verification_ratio': accuracy.verification_ratio,
        'z_axis_tilt_mm': 1e3 * along * math.sin(math.radians(
            float(aligned.axis_errors_deg[z_index]))),
        'z_truth_point_along_axis_mm': 1e3 * along,
    }


#: Draws of the noise-only comparison (``noise_floor``) and its seed.
NOISE_DRAWS = 1000
NOISE_SEED = 0


def noise_floor(axes: np.ndarray, points: np.ndarray, axis_covariances: list,
                point_covariances: list, true_worst_mm: float = math.nan
                ) -> tuple[float, float, float]:
    """
    Return what the given covariances alone give in this benchmark's comparison.

    ``NOISE_DRAWS`` draws of the three lines, each joint's point and axis from a normal with
    the joint's covariance about the identified one, aligned onto the identified lines with
    ``align_lines`` as the truth comparison is: the median of each draw's worst line error
    [mm], the fraction of draws whose worst line is within ``GOALS['median_line_mm']`` and
    the fraction below ``true_worst_mm`` (the truth's quantile among the draws; NaN without).
    """
    rng = np.random.default_rng(NOISE_SEED)

    def drawn(means: np.ndarray, covariances: list) -> np.ndarray:
        # (NOISE_DRAWS, n, 3): each row's mean plus its covariance's square root times N(0, I).
        roots = []
        for covariance in covariances:
            values, vectors = np.linalg.eigh(covariance)
            roots.append(vectors * np.sqrt(np.clip(values, 0.0, None)))
        normal = rng.standard_normal((NOISE_DRAWS, len(roots), 3))
        return means[None] + np.einsum('kij,nkj->nki', np.array(roots), normal)
    drawn_axes = drawn(axes, axis_covariances)
    drawn_axes /= np.linalg.norm(drawn_axes, axis=2)[:, :, None]
    drawn_points = drawn(points, point_covariances)
    worst = np.array([align_lines(a, p, axes, points).line_errors_mm.max()
                      for a, p in zip(drawn_axes, drawn_points)])
    return (float(np.median(worst)), float(np.mean(worst <= GOALS['median_line_mm'])),
            float(np.mean(worst < true_worst_mm)) if math.isfinite(true_worst_mm) else math.nan)


#: Gyro magnitude below which IMU samples count as quasi-static for the magnitude spread [rad/s].
QUASI_STATIC_RAD_S = 0.3
#: Largest change of the gyro magnitude over the averaging window of a quasi-static sample
#: [rad/s].
STEADY_RATE_CHANGE_RAD_S = 0.05
#: Moving-average length of the accelerometer for the magnitude spread [samples].
SMOOTHING_SAMPLES = 21
#: Rate above which a phase's gyro samples define its rotation direction [rad/s].
PHASE_RATE_RAD_S = 0.3
#: Gyro samples with a component above this fraction of its channel's peak count as clipped.
UNCLIPPED_FRACTION = 0.9
#: Gauss-Newton iterations of the bias-only sphere fit (converged to 1e-9 m/s^2 within 5).
SPHERE_ITERATIONS = 10
#: Lever signals below this are not compared with the spread (a line through the tool) [m/s^2].
MIN_LEVER_SIGNAL = 0.01


def sphere_bias(samples: np.ndarray, radius: float = STANDARD_GRAVITY) -> np.ndarray:
    """
    Return the bias ``b`` of the sphere ``|f - b| = radius`` nearest accelerometer samples.

    Gauss-Newton on ``|f - b| - radius`` from the start ``b = 0``: the bias alone,
    the scale held at the gravity magnitude the engine takes as the accelerometer's reference.

    Parameters
    ----------
    samples : numpy.ndarray, shape (N, 3)
        Quasi-static specific forces [m/s^2].
    radius : float
        Gravity magnitude [m/s^2].

    Returns
    -------
    numpy.ndarray, shape (3,)
        The bias [m/s^2].

    """
    bias = np.zeros(3)
    for _ in range(SPHERE_ITERATIONS):
        offset = samples - bias
        norms = np.linalg.norm(offset, axis=1)
        jacobian = -offset / norms[:, None]
        bias = bias - np.linalg.lstsq(jacobian, norms - radius, rcond=None)[0]
    return bias


def data_limits(converted: DatasetRecording) -> dict:
    """
    Measure what the data itself allows, from the recording and the robot's truth alone.

    - ``accel_magnitude_spread``: 5-95 % range of ``|f|`` (averaged over ``SMOOTHING_SAMPLES``)
      over quasi-static IMU samples [m/s^2]: the orientation-dependent accelerometer error
      (scale, cross-axis, bias) that a gravity model of fixed magnitude leaves in every fit.
    - ``accel_spread_after_bias``: the same range of ``|f - b|`` after the bias-only sphere fit
      ``b`` of those samples (``sphere_bias``, radius ``STANDARD_GRAVITY``) [m/s^2]: what is
      left once each joint's constant has taken a bias, the part the fits cannot absorb.
    - ``lever_signal``: per joint, ``omega_peak^2 d`` with ``omega_peak`` the 99th percentile
      of ``|gyro|`` in the joint's phase and ``d`` the distance from the tool centre point to
      the joint's line [m/s^2]: the centripetal term the line position is read from.
    - ``robot_report_hz``: the rate of the robot's own reports (the "encoder").
    - ``gyro_peak_rad_s``: the largest ``|gyro|`` component of the recording [rad/s] (where it
      clips, the clipping level).
    - ``phase_turn``: per joint (``abb_imu_dataset.phase_turn``), the gyro's angle per radian of
      robot travel over its phase (the gyro scale; a clip would cut it short), the peak rate
      [rad/s] and the samples within 1 % of it (a flat top).
    - ``raw_gyro_acute_deg``: per joint pair, the acute angle between the principal rotation
      directions of the raw gyro in the two phases [deg], from samples turning faster than
      ``PHASE_RATE_RAD_S`` with every component under ``UNCLIPPED_FRACTION`` of its channel's
      peak: the gyro triad's own account of the angle, free of the engine and of clipping.

    """
    recording = converted.recording
    truth = converted.truth
    speed = np.linalg.norm(recording.gyro, axis=1)
    # Averaged over SMOOTHING_SAMPLES (about 0.2 s) so white noise does not widen the range;
    # quasi-static where the rate stays low and steady over that window (centripetal and
    # tangential terms under 0.03 and 0.07 m/s^2 at 0.285 m).
    windows = np.lib.stride_tricks.sliding_window_view(speed, SMOOTHING_SAMPLES)
    steady = (windows.max(axis=1) < QUASI_STATIC_RAD_S) \
        & (np.ptp(windows, axis=1) < STEADY_RATE_CHANGE_RAD_S)
    box = np.ones(SMOOTHING_SAMPLES) / SMOOTHING_SAMPLES
    smooth = np.stack([np.convolve(recording.accel[:, c], box, mode='valid') for c in range(3)],
                      axis=1)
    magnitude = np.linalg.norm(smooth, axis=1)[steady]
    low, high = np.percentile(magnitude, [5.0, 95.0])
    centred = np.linalg.norm(smooth[steady] - sphere_bias(smooth[steady]), axis=1)
    low_b, high_b = np.percentile(centred, [5.0, 95.0])
    joint_time = recording.joint_stamp_ns * 1e-9
    imu_time = recording.imu_stamp_ns * 1e-9
    signal, directions = {}, {}
    channel_peak = np.abs(recording.gyro).max(axis=0)
    unclipped = (np.abs(recording.gyro) < UNCLIPPED_FRACTION * channel_peak).all(axis=1)
    for k, name in enumerate(JOINT_NAMES):
        offset = truth.tool_start - truth.points[k]
        distance = float(np.linalg.norm(offset - truth.axes[k] * float(offset @ truth.axes[k])))
        moving = np.flatnonzero(np.abs(recording.joint_positions[:, k]) > 0.05)
        phase = (imu_time >= joint_time[moving[0]]) & (imu_time <= joint_time[moving[-1]])
        peak = float(np.percentile(speed[phase], 99.0))
        signal[name] = peak ** 2 * distance
        turning = phase & (speed > PHASE_RATE_RAD_S) & unclipped
        directions[name] = np.linalg.svd(recording.gyro[turning], full_matrices=False)[2][0]
    duration = float(joint_time[-1] - joint_time[0])
    acute = {f'{a.removeprefix("rot_")}{b.removeprefix("rot_")}': float(np.degrees(np.arccos(
        min(1.0, abs(float(directions[a] @ directions[b]))))))
        for i, a in enumerate(JOINT_NAMES) for b in JOINT_NAMES[i + 1:]}
    turns = {name: phase_turn(recording, k) for k, name in enumerate(JOINT_NAMES)}
    return {'accel_magnitude_spread': float(high - low),
            'accel_spread_after_bias': float(high_b - low_b), 'lever_signal': signal,
            'phase_turn': {name: {'gyro_per_robot_radian': turn.gyro_per_robot_radian,
                                  'peak_rad_s': turn.peak_rad_s,
                                  'flat_top_samples': turn.flat_top_samples}
                           for name, turn in turns.items()},
            'robot_report_hz': (joint_time.size - 1) / duration,
            'gyro_peak_rad_s': float(channel_peak.max()), 'raw_gyro_acute_deg': acute}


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
               'truth_fit_residual_mm': converted.truth.fit_residual_mm.tolist(),
               # What the data allow is read from the rows a sensor can have measured.
               'limits': data_limits(converted if clean
                                     else load_dataset_file(path, clean=True))}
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
    if all('noise_only_worst_line_mm' in r for r in done):
        out['median_noise_only_worst_line_mm'] = float(np.median(
            [r['noise_only_worst_line_mm'] for r in done]))
    if all('estimate_worst_line_mm' in r for r in done):
        out['median_estimate_over_true_worst_line'] = float(np.median(
            [r['estimate_worst_line_mm'] / max(r['line_errors_mm'].values()) for r in done]))
        out['estimate_truth_quantiles'] = [r['estimate_truth_quantile'] for r in done]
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


def print_header(header: str) -> None:
    """Print a table's header line and the rule under it."""
    print(header)
    print('-' * len(header))


def print_table(rows: list[dict], methods: tuple[str, ...]) -> None:
    """One line per recording and method."""
    header = (f"{'recording':22s} {'method':7s} {'axis err deg ' + JOINT_LABELS:>24s} "
              f"{'line err mm ' + JOINT_LABELS:>24s} {'angles deg yz/yx/zx':>22s} "
              f"{'dist mm yz/yx/zx':>20s} {'lag ms':>7s}")
    print_header(header)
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


def print_limits(rows: list[dict]) -> None:
    """One line per recording: the accelerometer magnitude spread (raw, after the bias), signal."""
    header = (f"{'recording':22s} {'robot Hz':>8s} {'|f| spread m/s2':>15s} "
              f"{'after bias':>10s} {'omega^2 d m/s2 ' + JOINT_LABELS:>28s} "
              f"{'after bias / signal ' + JOINT_LABELS:>26s} "
              f"{'gyro peak rad/s':>14s} {'raw gyro deg yz/yx/zx':>22s}")
    print_header(header)

    def ratio(spread: float, signal: float) -> str:
        return f'{spread / signal:.2f}' if signal > MIN_LEVER_SIGNAL else '-'
    for row in rows:
        limits = row['limits']
        spread = limits['accel_magnitude_spread']
        left = limits['accel_spread_after_bias']
        signal = limits['lever_signal']
        print(f"{row['recording']:22s} {limits['robot_report_hz']:8.1f} {spread:15.3f} "
              f'{left:10.3f} '
              f"{' '.join(f'{v:.3f}' for v in signal.values()):>28s} "
              f"{' '.join(ratio(left, v) for v in signal.values()):>26s} "
              f"{limits['gyro_peak_rad_s']:14.2f} "
              f"{' '.join(f'{v:.2f}' for v in limits['raw_gyro_acute_deg'].values()):>22s}")


def print_turns(rows: list[dict]) -> None:
    """One line per recording: each phase's gyro angle per robot radian, peak and flat top."""
    header = (f"{'recording':22s} {'gyro rad per robot rad ' + JOINT_LABELS:>34s} "
              f"{'peak rad/s ' + JOINT_LABELS:>24s} {'samples within 1 % ' + JOINT_LABELS:>30s}")
    print_header(header)
    for row in rows:
        turns = list(row['limits']['phase_turn'].values())
        ratios = ' '.join(f"{t['gyro_per_robot_radian']:.4f}" for t in turns)
        peaks = ' '.join(f"{t['peak_rad_s']:.2f}" for t in turns)
        tops = ' '.join(str(t['flat_top_samples']) for t in turns)
        print(f"{row['recording']:22s} {ratios:>34s} {peaks:>24s} {tops:>30s}")


def print_noise(rows: list[dict]) -> None:
    """One line per recording: the fit's own 1-sigma per line, the noise-only worst line."""
    header = (f"{'recording':22s} {'line err mm ' + JOINT_LABELS:>24s} "
              f"{'1-sigma mm ' + JOINT_LABELS:>23s} "
              f"{'noise-only worst mm':>19s} {'within 5 mm':>11s} "
              f"{'estimate worst mm':>17s} {'truth q':>7s} "
              f"{'z: along mm x axis err = mm':>28s}")
    print_header(header)
    for row in rows:
        cell = row['screw']
        if not cell['calibrated']:
            continue
        errors = ' '.join(f'{v:.1f}' for v in cell['line_errors_mm'].values())
        sigmas = ' '.join(f'{v:.1f}' for v in cell['point_std_mm'].values())
        tilt = (f"{cell['z_truth_point_along_axis_mm']:.0f} x "
                f"{cell['axis_errors_deg']['rot_z']:.2f} = {cell['z_axis_tilt_mm']:.1f}")
        print(f"{row['recording']:22s} {errors:>24s} {sigmas:>23s} "
              f"{cell['noise_only_worst_line_mm']:19.1f} {cell['noise_only_within_goal']:11.2f} "
              f"{cell['estimate_worst_line_mm']:17.1f} {cell['estimate_truth_quantile']:7.2f} "
              f'{tilt:>28s}')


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
    print('\nWhat the data allows: the accelerometer magnitude over quasi-static samples (5-95 % '
          'range; truth: one g everywhere), also after the bias of a 1 g sphere fit, beside the '
          "centripetal term the lines are read from (omega_peak^2 times the tool centre point's "
          'distance to the line)\n')
    print_limits(rows)
    print('\nThe gyro against the robot per phase: its angle per radian of robot travel (the gyro '
          'scale; a clip would cut it short of the same sensor at the other speed), its peak '
          'rate and the samples within 1 % of that peak (a flat top)\n')
    print_turns(rows)
    if 'screw' in methods:
        print("\nThe screw engine's own noise per line: the point's 1-sigma (point_std_mm), the "
              "median worst line and the fraction within 5 mm of lines drawn from each joint's "
              'point and axis covariance and aligned as above (noise only), and the offset of '
              'the z line at the truth point from its axis error alone (its distance along '
              'the axis from the aligned identified point, times the angle); beside it the '
              "median worst line of draws from the accuracy estimate's covariances and where "
              'the true worst line falls among them (truth q)\n')
        print_noise(rows)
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
