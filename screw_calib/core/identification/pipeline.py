"""
Identification pipeline: joint screws, biases and gravity from one tip IMU plus encoders.

``identify_recording`` runs, in order:

0. Screening (``screening.screen_recording``): NaN/Inf rows and stray stamps are left out with
   a warning (more than ``MAX_LEFT_OUT_FRACTION`` of a stream: ``DataError``). Data checks
   (``checks.check_recording``): error-severity issues (clock jumps, streams on different
   clocks, implausible values) raise ``DataError``; warning-severity ones (stream gaps,
   clipping, narrowband vibration) open ``result.warnings``. Clipped IMU samples
   (``checks.clipped_samples``) are left out of every fit; a joint left with less than
   ``MIN_KEPT_FRACTION`` of its motion raises ``DataError`` naming it. The IMU stamps of a
   queued stream are moved onto the sensor's sample clock (``receipt_stamps``, a warning), so
   the IMU pass, both methods and the verification read one time base.
1. Preparation (``prepare.prepare``): validation, the IMU on a uniform grid (gaps excluded),
   segmentation of the encoder data into single-joint windows (``segmentation``), gravity
   detection from the rest-phase accelerometer magnitude (``gravity='auto'``).
2. IMU terms shared by all joints (``sensor_terms``: lag drift, accelerometer and gyro
   matrices), applied to the recording when significant; then clock alignment
   (``lag.estimate_lag``): a constant IMU-vs-encoder lag, removed; then the accelerometer's
   delay against the gyro (``accel_delay``), removed when significant.
3. Per joint, distal joints first, over all of its windows at once (``fit.fit_joint``): axis
   and gyro bias from the gyro, then point, accelerometer bias and gravity from the
   accelerometer; no measured signal is differentiated (modulating functions). Gyro runs
   clipped without holding one value (``noisy_clipping``: short of the encoder rate) are then
   left out of this and every later fit, and the joint is fitted again. The screw
   found in the IMU frame of the window is moved to the IMU-at-home frame with the already
   identified distal joints (``to_reference_frame``; proximal joints do not matter). Windows
   of a joint whose other joints stand elsewhere than in its longest window are skipped and
   reported (``select_windows``).
4. Gravity in the reference frame from every joint's perpendicular component
   (``solve_gravity``), then the accelerometer biases (``accel_bias``).
5. Quality (``quality``): covariances, residuals and the joint warnings.

Decisions on bad input: a chain joint that never moves alone, or whose largest arc sweeps
under a fifth of ``min_sweep_rad``, raises ``ObservabilityError`` naming it (no model with a
made-up screw is returned; leave the joint out of ``joint_order`` to identify the others).
All times in the result are seconds since the first IMU sample (``start_stamp_ns``: its stamp,
or where a queued stream's first sample was taken, ``receipt_stamps``).

``method='thesis'`` runs the published recipe instead (``thesis_method``) and returns the
same result type.
"""

from __future__ import annotations

from dataclasses import replace
import math
from typing import Sequence

import numpy as np

from screw_calib.core.errors import DataError, ObservabilityError
from screw_calib.core.identification.accel_delay import (
    AccelDelay, estimate_accel_delay, MAX_DELAY_S, shift_accelerometer)
from screw_calib.core.identification.arm_checks import (
    compliance_warning, joint_compliance, JointCompliance, sag_tip_mm)
from screw_calib.core.identification.checks import (
    check_recording, clipped_samples, raise_for_errors, reports_accelerometer_tone)
from screw_calib.core.identification.config import (
    IdentificationConfig, ProgressCallback, report_progress)
from screw_calib.core.identification.fit import fit_joint, JointFit
from screw_calib.core.identification.imu_calibration import (
    apply_imu_calibration, calibrate_imu, crop_recording, ImuCalibration)
from screw_calib.core.identification.lag import estimate_lag
from screw_calib.core.identification.noise_floor import rest_noise_floor
from screw_calib.core.identification.noisy_clipping import (
    clipped_by_scale, find_noisy_clipping, suspected_clipping, with_left_out)
from screw_calib.core.identification.order import discover_order
from screw_calib.core.identification.prepare import (
    encoder_at, prepare, PreparedRecording, rest_statistics, window_index_ranges)
from screw_calib.core.identification.quality import (
    arc_sweep, check_observable, joint_warnings, sensor_warnings, vibration_ratio)
from screw_calib.core.identification.receipt_stamps import on_sample_clock
from screw_calib.core.identification.results import (
    IdentificationResult, JointDiagnostics, labelled_intervals, LabelledInterval)
from screw_calib.core.identification.screening import screen_recording
from screw_calib.core.identification.segmentation import (
    ArcInterval, JointWindow, SkippedInterval)
from screw_calib.core.identification.sensor_terms import (
    apply_sensor_terms, estimate_sensor_terms, SensorTerms)
from screw_calib.core.identification.thesis_method import identify_thesis
from screw_calib.core.identification.verification import verify_model
from screw_calib.core.kinematics import (
    ArmModel, exp_twist, FloatArray, Joint, JointQuality, revolute)
from screw_calib.core.planning import MIN_ORIENTATIONS
from screw_calib.core.recording import Recording
from screw_calib.core.signals import make_kernel

#: Fraction of a joint's motion (encoder travel in its windows) that the samples left after
#: leaving out clipped ones must carry. On the 3-joint bad-input arm (BMI088 noise, 1 rad/s
#: peaks, clean 0.17 mm tip RMS) gyro ranges leaving 73/62/38/21/11 % gave 0.48/0.64/0.97/
#: 1.06/1.64 mm: below a quarter the error passes 1 mm and keeps growing.
MIN_KEPT_FRACTION = 0.25


def select_windows(prep: PreparedRecording, joint: int, tolerance: float
                   ) -> tuple[list[JointWindow], list[SkippedInterval]]:
    """Keep the joint's windows whose other joints stand where they stand in its largest window."""
    windows = list(prep.segmentation.windows_of(joint))
    if not windows:
        return [], []
    lengths = [w.end_s - w.start_s for w in windows]
    main = windows[int(np.argmax(lengths))]
    keep, skipped = [], []
    others = np.delete(np.arange(prep.columns.size), joint)
    for w in windows:
        diff = np.abs(w.others[others] - main.others[others])
        if diff.size and float(diff.max()) > tolerance:
            k = int(others[np.argmax(diff)])
            skipped.append(SkippedInterval(
                w.start_s, w.end_s, (prep.names[joint], prep.names[k]),
                f'joint {prep.names[k]!r} stands {math.degrees(float(diff.max())):.3f} deg '
                f'away from where it stands in the main window of {prep.names[joint]!r}'))
        else:
            keep.append(w)
    return keep, skipped


def window_offsets(windows: Sequence[JointWindow], home: FloatArray) -> FloatArray:
    """
    Where every joint stands during a joint's windows, relative to home [rad], shape (n,).

    The duration-weighted mean ``sum_w T_w q_w / sum_w T_w - home``.

    """
    lengths = np.array([w.end_s - w.start_s for w in windows])
    return (lengths[:, None] * np.stack([w.others for w in windows])).sum(axis=0) \
        / lengths.sum() - home


def to_reference_frame(fit: JointFit, joint: int, offsets: FloatArray,
                       screws_ref: FloatArray) -> None:
    """
    Move a joint's fit from the IMU frame of its windows to the IMU-at-home frame, in place.

    With ``[R p] = prod_{k > joint} exp([S_k] offset_k)`` (the distal joints, already in the
    reference frame): ``axis = R axis_w``, ``point = R point_w + p`` reduced to the foot of the
    perpendicular ``point - axis (axis . point)``; covariances ``R C R^T``.

    """
    suffix = np.eye(4)
    for k in range(joint + 1, offsets.size):
        if abs(offsets[k]) > 0.0:
            suffix = suffix @ exp_twist(screws_ref[k], offsets[k])
    rot = suffix[:3, :3]
    axis_ref = rot @ fit.axis
    point_ref = rot @ fit.point + suffix[:3, 3]
    fit.axis = axis_ref
    fit.point = point_ref - axis_ref * float(axis_ref @ point_ref)
    fit.axis_cov = rot @ fit.axis_cov @ rot.T
    fit.point_cov = rot @ fit.point_cov @ rot.T
    fit.offsets = offsets


def window_frames(fits: Sequence[JointFit], screws_ref: FloatArray) -> list[FloatArray]:
    """
    Orientation ``R_j`` of each joint's window IMU frame in the reference frame.

    ``R_j`` is the rotation of ``prod_{k != j} exp([S_k] offset_k)`` (the joint's own offset
    left out: its rotation is the motion being fitted).

    """
    frames = []
    for j in range(len(fits)):
        offsets = fits[j].offsets.copy()
        offsets[j] = 0.0
        pose = np.eye(4)
        for k in range(len(fits)):
            if offsets[k] != 0.0:
                pose = pose @ exp_twist(screws_ref[k], offsets[k])
        frames.append(pose[:3, :3])
    return frames


def solve_gravity(fits: Sequence[JointFit], frames: Sequence[FloatArray]) -> FloatArray:
    """
    Gravity in the reference frame from each joint's perpendicular component [m/s^2].

    Least squares over the joints of ``(I - a_j a_j^T) R_j^T g = g_perp_j`` (``a_j`` the axis
    and ``g_perp_j`` the gravity perpendicular to it, both in the joint's window frame).

    """
    rows = [(np.eye(3) - np.outer(f.body_axis, f.body_axis)) @ frames[j].T
            for j, f in enumerate(fits)]
    rhs = [f.gravity_perp for f in fits]
    gravity_ref, *_ = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)
    return gravity_ref


def accel_bias(fit: JointFit, gravity_body: FloatArray) -> FloatArray:
    """Accelerometer bias ``b_a = c + (a . g) a`` from the fitted constant ``c`` [m/s^2]."""
    return fit.constant + float(fit.body_axis @ gravity_body) * fit.body_axis


def imu_intrinsics(recording: Recording, config: IdentificationConfig
                   ) -> tuple[Recording, ImuCalibration | None, list[str]]:
    """
    Return the recording the screws are fitted on, its IMU calibration and the warnings.

    A loaded ``config.imu_calibration`` is applied to the whole recording. Otherwise, with
    ``config.imu_pass``, a pass found in the data calibrates the IMU and the longest part of
    the recording outside the pass (cut in the middle of its first and last holds, at rest)
    is kept for the arcs.
    """
    if config.imu_calibration is not None:
        if not isinstance(config.imu_calibration, ImuCalibration):
            raise DataError(f'IdentificationConfig.imu_calibration: expected ImuCalibration, '
                            f'got {type(config.imu_calibration).__name__}')
        return apply_imu_calibration(recording, config.imu_calibration), \
            config.imu_calibration, []
    if not config.imu_pass:
        return recording, None, []
    search = calibrate_imu(recording, config.gravity_magnitude)
    if search.calibration is None:
        # Only a recording that holds the IMU in many places was meant to carry a pass: more
        # distinct orientations than half a pass's (the verification motion holds 4 and home).
        meant = search.orientations > MIN_ORIENTATIONS // 2 if search.orientations \
            else search.holds >= MIN_ORIENTATIONS
        return recording, None, [f'IMU pass not used: {search.reason}'] if meant else []
    cut_start, cut_end = search.calibration.pass_interval_s
    duration = (recording.imu_stamp_ns[-1] - recording.imu_stamp_ns[0]) * 1e-9
    before = cut_start > duration - cut_end
    part = crop_recording(recording, -1.0, cut_start) if before \
        else crop_recording(recording, cut_end, math.inf)
    # The other side of the pass must hold no arcs: they would be lost with it.
    other = crop_recording(recording, cut_end, math.inf) if before \
        else crop_recording(recording, -1.0, cut_start)
    lost = [] if other.joint_stamp_ns.size < 2 else [
        name for name, sweep in zip(recording.joint_names, np.ptp(other.joint_positions, axis=0))
        if sweep > config.min_sweep_rad]
    if lost:
        return recording, None, [
            f'IMU pass not used: the holds found between {cut_start:.1f} and {cut_end:.1f} s '
            f'have arcs of {", ".join(lost)} on both sides (a pass belongs before or after '
            f'the arcs)']
    # A hold missed after the pass stretches it over the arcs that follow: a chain joint
    # whose motion would all be cut away keeps the whole recording.
    chain = config.joint_order or recording.joint_names
    left = np.ptp(part.joint_positions, axis=0) if part.joint_stamp_ns.size >= 2 \
        else np.zeros(len(recording.joint_names))
    swallowed = [name for name, whole, kept in zip(
        recording.joint_names, np.ptp(recording.joint_positions, axis=0), left)
        if name in chain and whole > config.min_sweep_rad >= kept]
    if swallowed:
        return recording, None, [
            f'IMU pass not used: the pass found between {cut_start:.1f} and {cut_end:.1f} s '
            f'would leave no motion of {", ".join(swallowed)} outside it (a still hold at '
            f'home after the pass ends it)']
    return apply_imu_calibration(part, search.calibration), search.calibration, []


def clipped_in_windows(prep: PreparedRecording, joint: int, windows: Sequence[JointWindow],
                       ranges: Sequence[tuple[int, int]], lag_s: float) -> str | None:
    """
    Return the joint's warning for clipped samples in its windows; raise if too little is left.

    What is left is measured by the motion: the encoder travel (sum of ``|dq|``) over the
    samples the fit uses, against the travel over all of the joint's window samples (clipping
    takes the fast parts, rests keep their samples and carry nothing).

    Parameters
    ----------
    prep : PreparedRecording
        With ``left_out`` marking the clipped grid samples.
    joint : int
        Chain index of the joint.
    windows : sequence of JointWindow
        Its windows.
    ranges : sequence of (int, int)
        The IMU index ranges its fit uses (split at left-out samples, short pieces dropped).
    lag_s : float
        IMU lag [s] (windows are on the encoder clock).

    Returns
    -------
    str or None
        The warning, or None when nothing of its windows was clipped.

    Raises
    ------
    DataError
        If the samples left carry less than ``MIN_KEPT_FRACTION`` of the joint's motion.

    """
    t = prep.imu_time
    inside = np.zeros(t.size, dtype=bool)
    for w in windows:
        inside |= (t >= w.start_s + lag_s) & (t <= w.end_s + lag_s)
    clipped = int(np.count_nonzero(inside & prep.left_out))
    if clipped == 0:
        return None
    used = np.zeros(t.size, dtype=bool)
    for lo, hi in ranges:
        used[lo:hi] = True
    travel = np.abs(np.diff(encoder_at(prep, joint, t - lag_s), prepend=np.nan))
    travel[0] = 0.0
    total = float(travel[inside].sum())
    kept = float(travel[used].sum()) / total if total > 0 else 0.0
    name = prep.names[joint]
    counts = (f'{clipped} of its {int(inside.sum())} IMU samples are clipped (gyro or '
              f'accelerometer at full scale); the {int(used.sum())} used carry '
              f'{100 * kept:.0f}% of its motion')
    if kept < MIN_KEPT_FRACTION:
        raise DataError(f'joint {name!r}: {counts}, expected at least '
                        f'{100 * MIN_KEPT_FRACTION:g}%: record again with slower arcs or a '
                        'larger sensor range')
    return f'{counts}; the clipped ones are left out (slower arcs or a larger range keep them)'


def identify_recording(recording: Recording,
                       config: IdentificationConfig = IdentificationConfig(),
                       progress: ProgressCallback = None) -> IdentificationResult:
    """
    Identify every joint's screw from a recording of single-joint arcs.

    Parameters
    ----------
    recording : Recording
        IMU and encoder samples. Any commander: windows and arcs are found from the data.
    config : IdentificationConfig
        Settings.
    progress : callable, optional
        Called with the completed fraction in [0, 1].

    Returns
    -------
    IdentificationResult

    Raises
    ------
    DataError
        Too many NaN/Inf samples or stray stamps, bad stamps, unknown joints, encoders not in
        radians, a joint with too few samples left after clipping, or any error-severity
        ``check_recording`` issue (clock jump, streams on different clocks, implausible
        values), all named. The checks run first for both
        methods, so ``identify``, ``calibrate`` and the live identifier all get them.
    ObservabilityError
        A joint of the chain never moves alone, or its arcs are far too small.

    """
    if not isinstance(config, IdentificationConfig):
        raise DataError(f'config: expected IdentificationConfig, got {type(config).__name__}')
    result, measured = identify_screws(recording, config, progress)
    if config.discover_order:
        order = discover_order(measured, result.model, gravity_reference=result.gravity_reference,
                               gyro_bias=result.metadata.get('gyro_bias'),
                               accel_bias=result.metadata.get('accel_bias'),
                               lag_s=result.lag_s, given=config.joint_order,
                               window_offsets=result.metadata.get('window_offsets'))
        if order.source == 'data' and order.order != result.model.names:
            # The screws were moved to the reference frame along the assumed order.
            result, measured = identify_screws(
                recording, replace(config, joint_order=order.order), progress)
        result = replace(result, order=order, warnings=result.warnings + order.warnings)
    verification = verify_model(measured, result.model,
                                gravity_reference=result.gravity_reference,
                                gyro_bias=result.metadata.get('gyro_bias'),
                                accel_bias=result.metadata.get('accel_bias'),
                                lag_s=result.lag_s, keep_trace=config.fit_traces)
    result = replace(result, verification=verification)
    return result.with_intervals(verification.intervals())


def identify_screws(recording: Recording, config: IdentificationConfig,
                    progress: ProgressCallback = None) -> tuple[IdentificationResult, Recording]:
    """
    ``identify_recording`` in the order of ``config`` (no order search, no verification).

    Returns
    -------
    result : IdentificationResult
    measured : Recording
        The recording as fitted (IMU terms applied), for the verification.

    """
    recording, screen_warnings = screen_recording(recording)
    issues = check_recording(recording)
    check_warnings = screen_warnings + raise_for_errors(issues)
    recording, queue = on_sample_clock(recording)
    if queue is not None:
        check_warnings.append(queue.describe())
    clipped = clipped_samples(recording)
    # A steady accelerometer tone is the data checks' warning; the per-joint motion-excited
    # vibration test would report the same cause again.
    tone_reported = reports_accelerometer_tone(issues)
    if config.method == 'thesis':
        result = identify_thesis(recording, config, progress, clipped)
        return replace(result, warnings=tuple(check_warnings) + result.warnings), recording
    original_start_ns = int(recording.imu_stamp_ns[0])
    # Clipping is found on the samples as recorded (an IMU calibration mixes the axes of a
    # plateau); the pass may crop the recording, so the mask follows the stamps.
    clipped_stamps = recording.imu_stamp_ns[clipped]
    recording, imu_calibration, pass_warnings = imu_intrinsics(recording, config)
    left_out = np.isin(recording.imu_stamp_ns, clipped_stamps)
    prep = prepare(recording, config, left_out)
    report_progress(progress, 0.1)
    kernel = make_kernel(config.kernel_width_s, prep.dt_s)
    warnings = check_warnings + pass_warnings + list(prep.warnings)
    n = prep.columns.size
    names = prep.names
    check_observable(prep, config)
    gyro_rest, gyro_noise, accel_noise = rest_statistics(prep)
    sensor_terms = SensorTerms()
    if config.estimate_sensor_terms:
        sensor_terms = estimate_sensor_terms(prep, kernel, config.max_lag_s,
                                             config.still_tolerance_rad,
                                             config.gravity_magnitude, gyro_rest,
                                             estimate_matrices=imu_calibration is None)
        if sensor_terms.changes_recording:
            prep = prepare(apply_sensor_terms(prep.recording, sensor_terms), config,
                           prep.left_out)
            gyro_rest, gyro_noise, accel_noise = rest_statistics(prep)
        warnings.extend(sensor_warnings(sensor_terms, prep.gravity_on))
    lag = estimate_lag(prep, kernel, config.max_lag_s, gyro_rest) if config.estimate_lag \
        else 0.0
    if config.estimate_sensor_terms:
        # The recording's stamps carry the drift already; the constant lag is the engine's.
        sensor_terms = replace(sensor_terms, lag_offset_s=lag)
    if config.estimate_lag and abs(lag) >= config.max_lag_s - 1e-4:
        warnings.append(f'estimated lag {lag * 1e3:.2f} ms sits at the search limit '
                        f'max_lag_s={config.max_lag_s}: the true lag may be larger')
    selected = [select_windows(prep, j, config.still_tolerance_rad) for j in range(n)]
    accel_delay = AccelDelay()
    estimate_delay = config.estimate_sensor_terms and config.estimate_accel_delay
    if estimate_delay:
        accel_delay = estimate_accel_delay(prep, kernel, lag, [w for w, _ in selected])
        if accel_delay.applied:
            # On the samples as recorded, as the live identifier applies it to its windows
            # (the correction is a time-domain operator: it does not commute with resampling).
            corrected = shift_accelerometer(recording, accel_delay.delay_s)
            if sensor_terms.changes_recording:
                corrected = apply_sensor_terms(corrected, sensor_terms)
            prep = prepare(corrected, config, left_out)
        if accel_delay.note:
            sensor_terms = replace(sensor_terms,
                                   unobservable=sensor_terms.unobservable + (accel_delay.note,))
        if abs(accel_delay.delay_s) > MAX_DELAY_S:
            warnings.append(accel_delay.note)
    report_progress(progress, 0.25)
    # The residual warnings' reference: the noise at rest in the band the fit sees, where a
    # sample-to-sample difference misses what an IMU's internal low-pass removed.
    gyro_floor, accel_floor = (floor if math.isfinite(floor) else noise for floor, noise in zip(
        rest_noise_floor(prep, kernel), (gyro_noise, accel_noise)))
    home = prep.segmentation.home
    skipped = list(prep.segmentation.skipped)
    min_length = kernel.length + 4 * kernel.stride
    fits: list[JointFit | None] = [None] * n
    screws_ref = np.zeros((n, 6))
    warnings_of: list[list[str]] = [[] for _ in range(n)]
    used: list[tuple[list[JointWindow], tuple[ArcInterval, ...], float] | None] = [None] * n
    compliance: list[JointCompliance] = [None] * n  # type: ignore[list-item]
    for j in reversed(range(n)):
        windows, extra = selected[j]
        skipped.extend(extra)
        ranges = [r for w in windows for r in window_index_ranges(prep, w, lag, min_length)]
        if not ranges:
            raise ObservabilityError(
                f'joint {names[j]!r}: no single-joint window long enough for the kernel '
                f'({kernel.length * prep.dt_s:.2f} s plus margins)')
        clip_warning = clipped_in_windows(prep, j, windows, ranges, lag)
        fit = fit_joint(prep, j, ranges, kernel, lag, prep.gravity_on,
                        keep_trace=config.fit_traces, keep_rows=prep.gravity_on)
        noisy, clips = find_noisy_clipping(prep, j, ranges, kernel, lag, gyro_noise)
        if not clips:
            noisy, clips = clipped_by_scale(prep, j, ranges, fit.scale, kernel, lag,
                                            gyro_noise, min_length, windows)
        if clips:
            # Left out for every later fit too: a clip belongs to the channel, not the joint.
            prep = with_left_out(prep, noisy)
            skipped.extend(SkippedInterval(start, end, (names[j],),
                                           f'gyro axis {"xyz"[c.axis]} clipped')
                           for c in clips for start, end in c.intervals_s)
            ranges = [r for w in windows for r in window_index_ranges(prep, w, lag, min_length)]
            clip_warning = clipped_in_windows(prep, j, windows, ranges, lag)
            fit = fit_joint(prep, j, ranges, kernel, lag, prep.gravity_on,
                            keep_trace=config.fit_traces, keep_rows=prep.gravity_on)
        vibration = vibration_ratio(prep, j, ranges)
        compliance[j] = joint_compliance(prep, j, ranges, kernel, lag, fit)
        fit.pieces = fit.point_rows = None
        arcs, sweep = arc_sweep(windows)
        used[j] = (windows, arcs, sweep)
        to_reference_frame(fit, j, window_offsets(windows, home), screws_ref)
        fits[j] = fit
        screws_ref[j] = np.concatenate([fit.axis, np.cross(fit.point, fit.axis)])
        try:
            warnings_of[j] = joint_warnings(names[j], fit, vibration, arcs, sweep, config,
                                            gyro_floor, accel_floor, tone_reported)
        except DataError as err:
            if clip_warning is None:
                hint = suspected_clipping(prep, ranges, fit.scale, gyro_noise)
                if hint is None:
                    raise
                raise DataError(f'{err}; {hint}') from err
            # What is left after clipping is the cause, not the encoder units.
            raise DataError(f'joint {names[j]!r}: {clip_warning.split(";")[0]}; the rest does '
                            f'not fit ({err}): too little unclipped motion is left, record '
                            'again with slower arcs or a larger sensor range') from err
        if clip_warning is not None:
            warnings_of[j].insert(0, clip_warning)
        warnings_of[j][:0] = [f'{c.describe()}; left out' for c in clips]
        report_progress(progress, 0.25 + 0.7 * (n - j) / n)
    frames = window_frames(fits, screws_ref)
    gravity_ref = solve_gravity(fits, frames) if prep.gravity_on else np.zeros(3)
    if prep.gravity_on:
        rigid = ArmModel(tuple(revolute(names[j], fits[j].axis, fits[j].point, float(home[j]))
                               for j in range(n)))
        compliance = sag_tip_mm(rigid, gravity_ref, compliance)
        for j in range(n):
            if compliance[j].significant:
                warnings_of[j].append(compliance_warning(compliance[j]))
    diagnostics = []
    joints = []
    accel_biases = []
    for j in range(n):
        fit = fits[j]
        windows, arcs, sweep = used[j]
        bias = accel_bias(fit, frames[j].T @ gravity_ref)
        accel_biases.append(bias)
        quality = JointQuality(
            axis_std_deg=math.degrees(math.sqrt(max(float(np.trace(fit.axis_cov)), 0.0))),
            point_std_mm=1e3 * math.sqrt(max(float(np.trace(fit.point_cov)), 0.0)),
            residual_rms=fit.residual_rms, arcs=len(arcs), samples=fit.samples,
            warnings=tuple(warnings_of[j]), gyro_scale=fit.gyro_scale,
            downweighted_rows=fit.downweighted_rows)
        joints.append(Joint(name=names[j], type='revolute', axis=fit.axis, point=fit.point,
                            home=float(home[j]), quality=quality))
        diagnostics.append(JointDiagnostics(
            name=names[j], sweep_rad=sweep, arcs=arcs,
            windows=tuple((w.start_s, w.end_s) for w in windows), samples=fit.samples,
            gyro_bias=fit.gyro_bias, accel_bias=bias,
            gravity_perp=frames[j] @ fit.gravity_perp if prep.gravity_on else np.zeros(3),
            encoder_scale=fit.scale, lever_arm_m=fit.lever_arm_m,
            residual_rms=fit.residual_rms, gyro_residual_rms=fit.gyro_residual_rms,
            point_covariance=fit.point_cov, axis_covariance=fit.axis_cov,
            warnings=tuple(warnings_of[j]), fit_trace=fit.trace,
            sag_kappa=compliance[j].kappa if compliance[j].significant else 0.0,
            gyro_scale=fit.gyro_scale, downweighted_rows=fit.downweighted_rows,
            filtered_rows=fit.filtered_rows))
        warnings.extend(f'{names[j]}: {text}' for text in warnings_of[j])
    imu_frame = config.imu_frame or recording.imu_frame or 'imu_link'
    imu_terms = sensor_terms.to_dict() | (accel_delay.to_dict() if estimate_delay else {})
    if imu_calibration is not None:
        imu_terms['calibration'] = imu_calibration.to_dict()
    model = ArmModel(tuple(joints), reference_frame=config.reference_frame, imu_frame=imu_frame,
                     metadata={'lag_s': lag, 'method': 'screw', 'imu': imu_terms})
    report_progress(progress, 1.0)
    skipped_sorted = tuple(sorted(skipped, key=lambda s: s.start_s))
    return IdentificationResult(
        model=model, lag_s=lag, gravity_detected=prep.gravity_on,
        gravity_magnitude=float(np.linalg.norm(gravity_ref)), gravity_reference=gravity_ref,
        home=home.copy(), skipped_intervals=skipped_sorted,
        warnings=tuple(warnings), joints=tuple(diagnostics), method='screw',
        start_stamp_ns=int(prep.recording.imu_stamp_ns[0]),
        metadata={'kernel_width_s': config.kernel_width_s, 'gyro_noise_rest': gyro_noise,
                  'accel_noise_rest': accel_noise, 'gyro_noise_floor': gyro_floor,
                  'accel_noise_floor': accel_floor,
                  'accel_bias': np.mean(accel_biases, axis=0),
                  'gyro_bias': np.mean([f.gyro_bias for f in fits], axis=0),
                  'rest_accel_magnitude': prep.rest_accel_magnitude,
                  'imu': imu_terms, 'imu_calibration': imu_calibration,
                  'window_offsets': np.stack([f.offsets for f in fits]),
                  'compliance': {c.name: c.to_dict() for c in compliance}},
        intervals=labelled_intervals(diagnostics, skipped_sorted) + pass_interval(
            imu_calibration, (int(prep.recording.imu_stamp_ns[0]) - original_start_ns) * 1e-9)), \
        prep.recording


def pass_interval(calibration: ImuCalibration | None,
                  offset_s: float) -> tuple[LabelledInterval, ...]:
    """
    Return the IMU pass as a timeline interval on the result's time base, or none.

    The screws are fitted on the recording without the pass, whose first stamp is the result's
    origin: a pass before the arcs has negative times (``offset_s`` is the cropped start
    against the recording's).
    """
    if calibration is None or not math.isfinite(calibration.pass_interval_s[0]):
        return ()
    start, end = calibration.pass_interval_s
    return (LabelledInterval('imu_pass', f'IMU pass ({calibration.orientations} orientations)',
                             start - offset_s, end - offset_s),)
