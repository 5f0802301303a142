"""
Identification engine: joint screws, biases and gravity from one tip IMU plus encoders.

Pipeline (``identify_recording``; the method digest is ``METHOD.md`` of the project notes):

0. Data checks (``core.data_checks.check_recording``): error-severity issues (clock jumps,
   streams on different clocks, clipped channels, implausible values) raise ``DataError``;
   warning-severity ones (stream gaps, narrowband vibration) open ``result.warnings``. The
   data checks own saturation (an error) and steady narrowband vibration (a warning); the
   engine adds only what needs its segmentation: per joint, high-frequency accelerometer
   content that grows with that joint's speed without a steady tone (``vibration_ratio``).
1. Validate the recording (NaN/Inf or bad stamps: ``DataError``); put the IMU on a uniform
   grid if its stamps are irregular (dropped messages; long gaps are excluded); segment the
   encoder data into single-joint windows (``core.segmentation``, every recorded joint takes
   part, so motion of a joint left out of the chain still disqualifies an interval); detect
   gravity from the rest-phase accelerometer magnitude (``gravity='auto'``).
2. Clock alignment: encoder positions are interpolated (cubic spline) at the IMU stamps; a
   constant lag is estimated by matching the kernel-filtered gyro magnitude with the
   kernel-filtered encoder rate magnitude (grid search, then Gauss-Newton), and removed.
   Sign: ``lag_s > 0`` means the IMU stamps are late (``SimulationConfig.imu_lag_s``).
3. Per joint, distal joints first, over all of its windows at once:

   - axis and gyro bias: regress the filtered gyro on the filtered encoder rate
     (``h * gyro = axis (-h' * q) + b_g``); the sign comes from the encoder, and the norm of
     the regression vector checks that encoder units are radians (off by > 20 %:
     ``DataError``; by > 2 %: warning);
   - joint rate ``qdot = axis . (gyro - b_g)`` from the gyro;
   - point, accelerometer bias and gravity from one linear solve of the filtered model
     ``h * f = (-h' * qdot) axis x r - (h * qdot^2) r + c - (h * cos dq) g_perp
     + (h * sin dq) axis x g_perp`` with ``r = -point`` and ``c = b_a - (axis . g) axis``.
     No measured signal is differentiated (modulating functions, ``core.modulating``).

   The screw found in the IMU frame of the window is moved to the IMU-at-home frame with the
   already identified distal joints (exact when those were not at home during the window;
   proximal joints do not matter). Windows of a joint whose other joints stand elsewhere
   than in its longest window are skipped and reported.
4. Quality: ``residual_rms`` is the accelerometer residual of the filtered fit expressed as a
   white-noise level per raw sample, after removing the share the gyro noise explains
   (comparable with the IMU's per-sample accelerometer noise); axis and point standard
   deviations come from a sandwich covariance with the kernel's known noise correlation
   between filtered rows, for the accelerometer noise (through h) and the gyro noise (through
   h', in the tangential regressor) separately (checked against errors over seeds in tests).

Decisions on bad input: a chain joint that never moves alone, or whose largest arc sweeps
under a fifth of ``min_sweep_rad``, raises ``ObservabilityError`` naming it (no model with a
made-up screw is returned; leave the joint out of ``joint_order`` to identify the others);
sweeps under ``min_sweep_rad``, fewer than 3 arcs, a lever arm under 2 cm, vibration excited
by a joint's motion (unless the data checks already reported a steady accelerometer tone: one
warning per cause) and residuals far above the rest noise give warnings. All times in
the result are seconds since the first IMU stamp (``start_stamp_ns``).

``method='thesis'`` runs the published recipe instead (``core.thesis_method``) and returns the
same result type.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Callable, Sequence

import numpy as np

from screw_calib.core.constants import GRAVITY_MODES, NS_PER_S, S_PER_NS, STANDARD_GRAVITY
from screw_calib.core.errors import DataError, ObservabilityError
from screw_calib.core.identification.checks import (
    check_recording, GAP_PERIODS, raise_for_errors, reports_accelerometer_tone)
from screw_calib.core.identification.segmentation import (
    ArcInterval, JointWindow, segment_motion, Segmentation, SkippedInterval)
from screw_calib.core.identification.sensor_terms import (
    apply_sensor_terms, estimate_sensor_terms, MATRIX_MOTION_ADVICE, MATRIX_WARNING_F,
    SensorTerms)
from screw_calib.core.kinematics import ArmModel, exp_twist, FloatArray, Joint, JointQuality
from screw_calib.core.recording import Recording
from screw_calib.core.signals import (
    banded_gram, CubicSpline, filter_rows, Kernel, make_kernel, oaconvolve_valid, savgol_coeffs)

METHODS = ('screw', 'thesis')
#: Rest accelerometer magnitude above which 'auto' decides gravity is present [m/s^2].
GRAVITY_DETECT_THRESHOLD = 2.0
#: Lever arm below which the point is flagged as poorly observable [m].
SMALL_LEVER_ARM_M = 0.02
#: Fewest arcs per joint without a warning.
MIN_ARCS = 3
#: Encoder-scale deviation (|regression vector| - 1) that warns, and that is an error.
SCALE_WARN = 0.02
SCALE_ERROR = 0.2
#: Deviation of the accelerometer's gravity magnitude from ``gravity_magnitude`` that warns.
ACCEL_SCALE_WARN = 0.01
#: Residual / rest-noise ratio above which the mount is flagged as non-rigid.
RIGIDITY_RATIO = 4.0
#: High-frequency accelerometer RMS in motion / at rest above which motion-excited vibration
#: is flagged (when ``core.data_checks`` found no steady accelerometer tone).
VIBRATION_RATIO = 2.0
#: The vibration test looks at motion faster than this fraction of the joint's peak rate.
VIBRATION_SPEED_FRACTION = 0.5
#: Smallest rest-phase high-frequency accelerometer RMS assumed by that test [m/s^2].
VIBRATION_FLOOR = 0.01


@dataclass(frozen=True)
class IdentificationConfig:
    """
    Settings of the identification.

    Attributes
    ----------
    gravity : str
        ``'auto'`` (detect from the rest accelerometer magnitude), ``'on'`` or ``'off'``
        (microgravity: no gravity terms).
    method : str
        ``'screw'`` (this package's estimator) or ``'thesis'`` (the published recipe).
    kernel_width_s : float
        Support of the modulating kernel [s]; 0.15-0.3 s works best on 1 s arcs.
    estimate_lag : bool
        Estimate and remove a constant IMU-vs-encoder clock lag.
    max_lag_s : float
        Largest lag magnitude searched [s].
    motion_threshold_rad_s : float
        Encoder rate above which a joint counts as moving [rad/s].
    min_sweep_rad : float
        Joints whose largest arc sweeps less get a warning [rad]; below a fifth of it the
        joint is unobservable (``ObservabilityError``).
    joint_order : tuple of str or None
        Chain order, base first; default: the recording's joint order.
    reference_frame : str
        Name of the reference frame of the result (the IMU frame at home).
    imu_frame : str or None
        IMU frame name; default: the recording's, or ``'imu_link'``.
    margin_s : float
        Motion masks are grown by this on both sides [s].
    still_tolerance_rad : float
        Largest range a non-moving joint may show inside a window [rad].
    thesis_smoothing_s : float
        ``method='thesis'`` only: centred moving-average window applied to gyro and
        accelerometer [s] (appendix E: 8 samples at 100 Hz = 0.08 s); 0 = none.
    gravity_magnitude : float
        Local gravity [m/s^2]: the accelerometer's scale reference (warned about when the
        gravity the accelerometer measures differs by more than ``ACCEL_SCALE_WARN``).
    estimate_sensor_terms : bool
        Estimate the IMU terms shared by all joints (``core.identification.sensor_terms``:
        lag drift, accelerometer and gyro matrices) and fit the corrected recording.

    """

    gravity: str = 'auto'
    method: str = 'screw'
    kernel_width_s: float = 0.2
    estimate_lag: bool = True
    max_lag_s: float = 0.05
    motion_threshold_rad_s: float = 0.01
    min_sweep_rad: float = math.radians(5.0)
    joint_order: tuple[str, ...] | None = None
    reference_frame: str = 'imu_home'
    imu_frame: str | None = None
    margin_s: float = 0.1
    still_tolerance_rad: float = 2e-3
    thesis_smoothing_s: float = 0.08
    gravity_magnitude: float = STANDARD_GRAVITY
    estimate_sensor_terms: bool = True

    def __post_init__(self) -> None:
        """Validate every field; raise ``ValueError`` (``DataError``) naming it."""
        if self.gravity not in GRAVITY_MODES:
            raise DataError(f'IdentificationConfig.gravity: expected one of {GRAVITY_MODES}, '
                            f'got {self.gravity!r}')
        if self.method not in METHODS:
            raise DataError(f'IdentificationConfig.method: expected one of {METHODS}, '
                            f'got {self.method!r}')
        for label, low, high in (('kernel_width_s', 0.01, 5.0), ('max_lag_s', 0.0, 1.0),
                                 ('motion_threshold_rad_s', 1e-6, 10.0),
                                 ('min_sweep_rad', 0.0, math.pi), ('margin_s', 0.0, 5.0),
                                 ('still_tolerance_rad', 1e-6, 1.0),
                                 ('thesis_smoothing_s', 0.0, 5.0),
                                 ('gravity_magnitude', 0.1, 30.0)):
            value = getattr(self, label)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or not low <= value <= high:
                raise DataError(f'IdentificationConfig.{label}: expected a number in '
                                f'[{low}, {high}], got {value!r}')
        for label in ('estimate_lag', 'estimate_sensor_terms'):
            if not isinstance(getattr(self, label), (bool, np.bool_)):
                raise DataError(f'IdentificationConfig.{label}: expected a bool, '
                                f'got {getattr(self, label)!r}')
        if self.joint_order is not None:
            order = tuple(self.joint_order)
            if not order or not all(isinstance(n, str) and n for n in order):
                raise DataError(f'IdentificationConfig.joint_order: expected non-empty joint '
                                f'names, got {self.joint_order!r}')
            if len(set(order)) != len(order):
                raise DataError(f'IdentificationConfig.joint_order: expected unique names, '
                                f'got {list(order)}')
            object.__setattr__(self, 'joint_order', order)
        for label in ('reference_frame', 'imu_frame'):
            value = getattr(self, label)
            if value is None and label == 'imu_frame':
                continue
            if not isinstance(value, str) or not value:
                raise DataError(f'IdentificationConfig.{label}: expected a non-empty frame '
                                f'name, got {value!r}')


@dataclass(frozen=True)
class JointDiagnostics:
    """
    Per-joint details of an identification.

    Attributes
    ----------
    name : str
        Joint name.
    sweep_rad : float
        Largest arc sweep [rad].
    arcs : tuple of ArcInterval
        Arcs used (times on the result's time base).
    windows : tuple of (float, float)
        Windows used, ``(start_s, end_s)``.
    samples : int
        IMU samples in the windows.
    gyro_bias : numpy.ndarray, shape (3,)
        Gyro bias estimated in this joint's windows [rad/s].
    accel_bias : numpy.ndarray, shape (3,) or None
        Accelerometer bias, when separable from gravity (microgravity, or with gravity the
        component perpendicular to the axis only is exact) [m/s^2].
    gravity_perp : numpy.ndarray, shape (3,)
        Gravity component perpendicular to the axis, in the reference frame [m/s^2].
    encoder_scale : float
        Gyro rate / encoder rate along the axis (1 for encoders in radians).
    lever_arm_m : float
        Distance from the axis to the IMU [m].
    residual_rms : float
        Accelerometer residual RMS, white-noise equivalent per sample, gyro-noise share
        removed [m/s^2].
    gyro_residual_rms : float
        Gyro residual RMS, white-noise equivalent per sample [rad/s].
    point_covariance : numpy.ndarray, shape (3, 3)
        Covariance of the point in the reference frame [m^2].
    axis_covariance : numpy.ndarray, shape (3, 3)
        Covariance of the unit axis in the reference frame [rad^2].
    warnings : tuple of str
        The joint's warnings.

    """

    name: str
    sweep_rad: float
    arcs: tuple[ArcInterval, ...]
    windows: tuple[tuple[float, float], ...]
    samples: int
    gyro_bias: FloatArray
    accel_bias: FloatArray | None
    gravity_perp: FloatArray
    encoder_scale: float
    lever_arm_m: float
    residual_rms: float
    gyro_residual_rms: float
    point_covariance: FloatArray
    axis_covariance: FloatArray
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class IdentificationResult:
    """
    What ``identify_recording`` returns.

    Attributes
    ----------
    model : ArmModel
        Identified chain (each joint with a ``JointQuality``), in the IMU-at-home frame.
    lag_s : float
        Estimated lag of the IMU stamps behind the encoder stamps [s]: the IMU sample stamped
        ``t`` was taken at encoder time ``t - lag_s``. 0 when not estimated.
    gravity_detected : bool
        Whether gravity terms were modelled.
    gravity_magnitude : float
        Magnitude of the estimated gravity [m/s^2] (0 in microgravity).
    gravity_reference : numpy.ndarray, shape (3,)
        Gravity estimated in the reference frame [m/s^2] (zeros in microgravity).
    home : numpy.ndarray, shape (n,)
        Home positions, chain order [rad].
    skipped_intervals : tuple of SkippedInterval
        Intervals not used and why (times in s since the first IMU stamp).
    warnings : tuple of str
        All warnings (joint warnings prefixed with the joint name).
    joints : tuple of JointDiagnostics
        Per-joint diagnostics, chain order.
    method : str
        ``'screw'`` or ``'thesis'``.
    start_stamp_ns : int
        First IMU stamp: the zero of every time in this result.
    metadata : dict
        Free-form figures: ``kernel_width_s``, rest noise levels ``gyro_noise_rest`` [rad/s]
        and ``accel_noise_rest`` [m/s^2], mean ``accel_bias`` [m/s^2] and ``gyro_bias``
        [rad/s] over the joints (IMU frame), ``rest_accel_magnitude`` [m/s^2].

    """

    model: ArmModel
    lag_s: float
    gravity_detected: bool
    gravity_magnitude: float
    gravity_reference: FloatArray
    home: FloatArray
    skipped_intervals: tuple[SkippedInterval, ...]
    warnings: tuple[str, ...]
    joints: tuple[JointDiagnostics, ...]
    method: str
    start_stamp_ns: int
    metadata: dict = field(default_factory=dict, compare=False)


ProgressCallback = Callable[[float], None] | None


# --------------------------------------------------------------------------------------------
# Shared preparation (also used by the thesis method)
# --------------------------------------------------------------------------------------------

@dataclass
class PreparedRecording:
    """Validated, time-based view of a recording, shared by both methods (internal)."""

    recording: Recording
    names: tuple[str, ...]
    columns: np.ndarray
    imu_time: FloatArray
    dt_s: float
    encoder_time: FloatArray
    encoder_positions: FloatArray
    segmentation: Segmentation
    imu_rest: np.ndarray
    gravity_on: bool
    rest_accel_magnitude: float
    warnings: list[str]
    valid: np.ndarray
    splines: dict = field(default_factory=dict)


def _report(progress: ProgressCallback, fraction: float) -> None:
    if progress is not None:
        progress(float(min(max(fraction, 0.0), 1.0)))


def prepare(recording: Recording, config: IdentificationConfig) -> PreparedRecording:
    """
    Validate the recording, pick the joints, segment the motion and detect gravity.

    Raises
    ------
    DataError
        NaN/Inf samples, bad stamps, unknown joint names.

    """
    if not isinstance(recording, Recording):
        raise DataError(f'recording: expected a Recording, got {type(recording).__name__}')
    recording.validate()
    available = recording.joint_names
    names = config.joint_order if config.joint_order is not None else available
    missing = [n for n in names if n not in available]
    if missing:
        raise DataError(f'joint_order: expected names found in the recording {list(available)}, '
                        f'got unknown {missing}')
    columns = np.array([available.index(n) for n in names], dtype=np.intp)
    warnings: list[str] = []
    recording, t_imu, dt, valid = _uniform_imu(recording, warnings)
    t_enc = (recording.joint_stamp_ns - recording.imu_stamp_ns[0]) * S_PER_NS
    positions = recording.joint_positions[:, columns]
    # Segment on every recorded joint, so that motion of a joint left out of the chain still
    # disqualifies the interval; then keep the chain's columns.
    seg_all = segment_motion(t_enc, recording.joint_positions, available,
                             motion_threshold_rad_s=config.motion_threshold_rad_s,
                             margin_s=config.margin_s,
                             still_tolerance_rad=config.still_tolerance_rad)
    segmentation = _restrict_segmentation(seg_all, columns)
    rest_index = np.clip(np.searchsorted(t_enc, t_imu), 0, t_enc.size - 1)
    imu_rest = segmentation.rest[rest_index] & (t_imu >= t_enc[0]) & (t_imu <= t_enc[-1]) \
        & valid
    if imu_rest.sum() >= 10:
        rest_mag = float(np.median(np.linalg.norm(recording.accel[imu_rest], axis=1)))
    else:
        rest_mag = float(np.median(np.linalg.norm(recording.accel, axis=1)))
        warnings.append('no rest phase found: gravity detection and noise levels use all data')
    detected = rest_mag > GRAVITY_DETECT_THRESHOLD
    if config.gravity == 'auto':
        gravity_on = detected
    else:
        gravity_on = config.gravity == 'on'
        if config.gravity == 'off' and detected:
            warnings.append(f"gravity='off' but the accelerometer reads {rest_mag:.2f} m/s^2 "
                            f'at rest: gravity terms are not modelled, results will be biased')
    return PreparedRecording(recording=recording, names=tuple(names), columns=columns,
                             imu_time=t_imu, dt_s=dt, encoder_time=t_enc,
                             encoder_positions=positions, segmentation=segmentation,
                             imu_rest=imu_rest, gravity_on=gravity_on,
                             rest_accel_magnitude=rest_mag, warnings=warnings, valid=valid)


#: IMU stamp steps off the median by more than this fraction trigger resampling.
JITTER_TOLERANCE = 0.02


def _uniform_imu(recording: Recording, warnings: list[str]
                 ) -> tuple[Recording, FloatArray, float, np.ndarray]:
    """
    Put the IMU samples on a uniform time grid (the kernel filters assume one).

    Uniform streams pass through untouched. Otherwise gyro and accelerometer are linearly
    interpolated on the grid of the median interval; grid samples inside a stream gap (a step
    longer than ``GAP_PERIODS`` intervals, reported by ``check_stream_gaps``) are marked invalid
    (windows are split there). Jittered stamps (steps off the median, shorter than a gap) add
    one warning that the stream was resampled.

    Returns
    -------
    recording : Recording
        The input, or a resampled copy.
    imu_time : numpy.ndarray, shape (N,)
        Sample times [s] since the first IMU stamp.
    dt : float
        Sample interval [s].
    valid : numpy.ndarray of bool, shape (N,)
        False inside gaps.

    """
    t = recording.imu_time
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not dt > 0:
        raise DataError('imu_stamp_ns: expected a positive median sample interval')
    off = np.abs(steps - dt) > JITTER_TOLERANCE * dt
    if not off.any():
        return recording, t, dt, np.ones(t.size, dtype=bool)
    grid = np.arange(int(np.floor(t[-1] / dt + 1e-9)) + 1) * dt
    after = np.clip(np.searchsorted(t, grid, side='right'), 1, t.size - 1)
    gap = t[after] - t[after - 1]
    valid = gap <= GAP_PERIODS * dt + 1e-12
    gyro = np.stack([np.interp(grid, t, recording.gyro[:, c]) for c in range(3)], axis=1)
    accel = np.stack([np.interp(grid, t, recording.accel[:, c]) for c in range(3)], axis=1)
    stamps = recording.imu_stamp_ns[0] + np.round(grid * NS_PER_S).astype(np.int64)
    resampled = Recording(imu_stamp_ns=stamps, gyro=gyro, accel=accel,
                          joint_stamp_ns=recording.joint_stamp_ns,
                          joint_names=recording.joint_names,
                          joint_positions=recording.joint_positions,
                          imu_frame=recording.imu_frame)
    jitter = off & (steps <= GAP_PERIODS * dt + 1e-12)
    if jitter.any():
        warnings.append(f'IMU stamps irregular ({int(jitter.sum())} of {steps.size} intervals '
                        f'off the median {dt * 1e3:.3f} ms, largest '
                        f'{steps[jitter].max() * 1e3:.2f} ms): resampled on a uniform grid')
    return resampled, grid, dt, valid


def _restrict_segmentation(seg: Segmentation, columns: np.ndarray) -> Segmentation:
    """Re-index a segmentation of all recorded joints to the chain's columns."""
    position = {int(c): k for k, c in enumerate(columns)}
    windows = []
    for w in seg.windows:
        if w.joint in position:
            windows.append(JointWindow(joint=position[w.joint], start_s=w.start_s,
                                       end_s=w.end_s, arcs=w.arcs, others=w.others[columns],
                                       drift_rad=w.drift_rad))
    return Segmentation(joint_names=tuple(seg.joint_names[c] for c in columns),
                        home=seg.home[columns], windows=tuple(windows), skipped=seg.skipped,
                        moving=seg.moving[:, columns], rest=seg.rest)


def window_index_ranges(prep: PreparedRecording, window: JointWindow, lag_s: float,
                        min_length: int) -> list[tuple[int, int]]:
    """
    IMU index ranges ``[a, b)`` covering a window (encoder times shifted by the lag).

    Ranges are split at IMU gaps (``PreparedRecording.valid``) and dropped when shorter than
    ``min_length``.

    """
    t = prep.imu_time
    a = int(np.searchsorted(t, window.start_s + lag_s, side='left'))
    b = int(np.searchsorted(t, window.end_s + lag_s, side='right'))
    # Stay where encoder data exist on both sides.
    a = max(a, int(np.searchsorted(t, prep.encoder_time[0] + lag_s, side='left')))
    b = min(b, int(np.searchsorted(t, prep.encoder_time[-1] + lag_s, side='right')))
    if b - a < min_length:
        return []
    breaks = np.flatnonzero(np.diff(prep.valid[a:b].astype(np.int8)) != 0) + a + 1
    bounds = [a] + breaks.tolist() + [b]
    return [(lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:])
            if hi - lo >= min_length and prep.valid[lo]]


def encoder_at(prep: PreparedRecording, column: int, times_s: FloatArray) -> FloatArray:
    """
    Interpolate the encoder position of chain joint ``column`` at ``times_s`` (cubic spline).

    Linear interpolation would bias the position by ``-qddot dt^2 / 12`` on average, a term
    proportional to the joint acceleration that leaks into the point through gravity.

    """
    spline = prep.splines.get(column)
    if spline is None:
        spline = CubicSpline(prep.encoder_time, prep.encoder_positions[:, column])
        prep.splines[column] = spline
    t = np.clip(times_s, prep.encoder_time[0], prep.encoder_time[-1])
    return spline(t)


# --------------------------------------------------------------------------------------------
# Clock lag
# --------------------------------------------------------------------------------------------

def estimate_lag(prep: PreparedRecording, kernel: Kernel, max_lag_s: float,
                 gyro_bias: FloatArray) -> float:
    """
    Constant IMU-vs-encoder lag: match ``|h * (gyro - b)|`` with ``|-h' * q(t - lag)|``.

    Uses the single-joint windows only (there ``|omega| = |qdot|`` exactly). The filtered
    encoder rate is computed once on the IMU grid and interpolated at shifted times; a coarse
    grid search at 1 ms (with a parabolic step) is refined by Gauss-Newton with the filtered
    encoder acceleration.

    Returns
    -------
    float
        Lag [s] (IMU stamps late by this much); 0 when there is too little motion.

    """
    rec = prep.recording
    gyro_mag, centers, fine_t, fine_rate, fine_acc = [], [], [], [], []
    for window in prep.segmentation.windows:
        for a, b in window_index_ranges(prep, window, 0.0, kernel.length + 1):
            t = prep.imu_time[a:b]
            # Only the window's joint moves: the other joints' rates are zero there.
            q = encoder_at(prep, window.joint, t)
            rate = oaconvolve_valid(q, -kernel.first_derivative[::-1])
            acc = oaconvolve_valid(q, kernel.second_derivative[::-1])
            t_fine = t[0] + (np.arange(rate.shape[0]) + kernel.center_offset) * prep.dt_s
            g = filter_rows(rec.gyro[a:b] - gyro_bias, kernel.weights, kernel.stride)
            c = t[0] + (np.arange(g.shape[0]) * kernel.stride + kernel.center_offset) * prep.dt_s
            keep = (c - max_lag_s >= t_fine[0]) & (c + max_lag_s <= t_fine[-1])
            if keep.sum() < 4:
                continue
            segment = len(fine_t)
            fine_t.append(t_fine)
            fine_rate.append(rate)
            fine_acc.append(acc)
            gyro_mag.append(np.linalg.norm(g[keep], axis=1))
            centers.append((segment, c[keep]))
    if not gyro_mag:
        return 0.0
    observed = np.concatenate(gyro_mag)
    if float(np.max(observed)) < 1e-3:
        return 0.0

    def encoder(lag: float, derivative: bool) -> tuple[FloatArray, FloatArray | None]:
        rate = np.empty(observed.size)
        acc = np.empty(observed.size) if derivative else None
        row = 0
        for segment, c in centers:
            shifted = c - lag
            rate[row:row + c.size] = np.interp(shifted, fine_t[segment], fine_rate[segment])
            if derivative:
                acc[row:row + c.size] = np.interp(shifted, fine_t[segment], fine_acc[segment])
            row += c.size
        return rate, acc

    def cost(lag: float) -> float:
        rate, _ = encoder(lag, False)
        return float(np.sum((observed - np.abs(rate)) ** 2))

    # Coarse search every 1 ms (the cost varies on the scale of the arcs, tens of ms),
    # parabola through the best three, then Gauss-Newton on all rows.
    grid = np.arange(-max_lag_s, max_lag_s + 1e-12, 1e-3)
    costs = np.array([cost(lag) for lag in grid])
    best = int(np.argmin(costs))
    lag = float(grid[best])
    if 0 < best < grid.size - 1:
        c0, c1, c2 = costs[best - 1:best + 2]
        curvature = c0 - 2.0 * c1 + c2
        if curvature > 0:
            lag += 0.5e-3 * (c0 - c2) / curvature
    for _ in range(8):
        rate, acc = encoder(lag, True)
        mag = np.abs(rate)
        ok = mag > 1e-3
        if ok.sum() < 10:
            break
        # d|rate(t - lag)|/dlag = -sign(rate) acc
        slope = -np.sign(rate[ok]) * acc[ok]
        resid = observed[ok] - mag[ok]
        denom = float(slope @ slope)
        if denom <= 0:
            break
        step = float(np.clip(float(slope @ resid) / denom, -1e-3, 1e-3))
        lag = float(np.clip(lag + step, -max_lag_s, max_lag_s))
        if abs(step) < 1e-8:
            break
    return lag


# --------------------------------------------------------------------------------------------
# One joint
# --------------------------------------------------------------------------------------------

@dataclass
class _JointFit:
    """Body-frame fit of one joint (internal)."""

    axis: FloatArray
    point: FloatArray
    axis_cov: FloatArray
    point_cov: FloatArray
    gyro_bias: FloatArray
    constant: FloatArray
    gravity_perp: FloatArray
    scale: float
    residual_rms: float
    gyro_residual_rms: float
    samples: int
    offsets: FloatArray
    body_axis: FloatArray
    lever_arm_m: float
    vibration_ratio: float


def vibration_ratio(prep: PreparedRecording, joint: int,
                    ranges: Sequence[tuple[int, int]]) -> float:
    """
    RMS of the accelerometer above ~15 Hz while the joint moves fast, over the same at rest.

    The high-pass is the residual of a local cubic fit over ~51 ms (the same span in seconds at
    every IMU rate). A smooth arc is not free of content there: every start, stop and hold of a
    minimum-jerk arc is a step in jerk, whose high-pass residual grows as ``1 / period^3``
    (0.1-0.5 m/s^2 for 0.5 s arcs of 15 deg at 0.3 m lever arms). Against white noise of
    ``density * sqrt(rate / 2)`` per sample it was hidden at 1 kHz and raised false alarms at
    200 Hz. Those steps happen where the joint is slow, so the moving side uses only the
    samples where the joint turns faster than ``VIBRATION_SPEED_FRACTION`` of its peak rate
    (gyro speed, bias removed): there the arc is smooth (ratio ~1 for white noise at any rate),
    while a mount that rings or motors that shake with the speed are seen in full.

    Returns
    -------
    float
        The ratio (about 1 for a rigid mount); NaN without rests or motion.

    """
    rec = prep.recording
    length = max(7, int(round(0.051 / prep.dt_s)) | 1)
    half = length // 2
    coeffs = savgol_coeffs(length, 3)
    rest_gyro = rec.gyro[prep.imu_rest]
    gyro_bias = np.median(rest_gyro, axis=0) if rest_gyro.shape[0] else np.zeros(3)
    pieces = []
    for a, b in ranges:
        if b - a <= length:
            continue
        x = rec.accel[a:b]
        high = x[half:x.shape[0] - half] - np.stack(
            [np.convolve(x[:, c], coeffs, 'valid') for c in range(3)], axis=1)
        speed = np.linalg.norm(rec.gyro[a + half:b - half] - gyro_bias, axis=1)
        pieces.append((np.sum(high ** 2, axis=1), speed, prep.imu_rest[a + half:b - half]))
    if not pieces:
        return math.nan
    peak = max(float(speed.max()) for _, speed, _ in pieces)
    sums = np.zeros(2)
    counts = np.zeros(2)
    for power, speed, rest in pieces:
        fast = speed > VIBRATION_SPEED_FRACTION * peak
        sums += [power[fast].sum(), power[rest].sum()]
        counts += [fast.sum(), rest.sum()]
    if counts.min() < 50:
        return math.nan
    # Floor the rest level (10 mm/s^2 RMS) for noise-free or coarsely quantised IMUs.
    rest_power = max(sums[1] / counts[1], VIBRATION_FLOOR ** 2)
    return float(math.sqrt((sums[0] / counts[0]) / rest_power))


def _basis(axis: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors with ``e1 x e2 = axis``."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    return e1, e2


def _sandwich(normal: FloatArray, middle: FloatArray, variance: float) -> FloatArray:
    """``variance * B^-1 M B^-1`` (pseudo-inverse when singular)."""
    inv = np.linalg.pinv(normal)
    return variance * inv @ middle @ inv


def fit_joint(prep: PreparedRecording, joint: int, ranges: Sequence[tuple[int, int]],
              kernel: Kernel, lag_s: float, gravity_on: bool,
              rate_source: str = 'gyro') -> _JointFit:
    """
    Axis, gyro bias, point, accelerometer bias and gravity of one joint over its IMU ranges.

    Parameters
    ----------
    prep : PreparedRecording
        The prepared recording.
    joint : int
        Chain index of the joint.
    ranges : sequence of (int, int)
        IMU index ranges ``[a, b)`` in which only this joint moves.
    kernel : Kernel
        Modulating kernel.
    lag_s : float
        IMU lag [s] (encoders are read at ``t - lag_s``).
    gravity_on : bool
        Model gravity.
    rate_source : str
        ``'gyro'``: tangential term from ``-h' * (axis . gyro)``; ``'encoder'``: ``h'' * q``.

    Returns
    -------
    _JointFit
        Everything in the IMU frame of the joint's windows.

    """
    rec = prep.recording
    h, h1, h2, stride = (kernel.weights, kernel.first_derivative, kernel.second_derivative,
                         kernel.stride)
    rho0 = float(kernel.autocorrelation[0])
    home = float(prep.segmentation.home[joint])
    pieces = []
    for a, b in ranges:
        t = prep.imu_time[a:b]
        q = encoder_at(prep, joint, t - lag_s)
        pieces.append((a, b, q, filter_rows(rec.gyro[a:b], h, stride),
                       filter_rows(q, -h1, stride)))
    # Axis and gyro bias: h * gyro = w_raw (-h' * q) + b_g.
    rate = np.concatenate([p[4] for p in pieces])
    gyro_f = np.concatenate([p[3] for p in pieces])
    design = np.stack([rate, np.ones_like(rate)], axis=1)
    normal = design.T @ design
    solution = np.linalg.solve(normal, design.T @ gyro_f)
    w_raw, gyro_bias = solution[0], solution[1]
    gyro_resid = gyro_f - design @ solution
    scale = float(np.linalg.norm(w_raw))
    if scale < 1e-9:
        raise ObservabilityError(f'joint {prep.names[joint]!r}: the gyro does not follow the '
                                 f'encoder (regression vector {w_raw.tolist()})')
    axis = w_raw / scale
    sigma_g2 = float(np.mean(gyro_resid ** 2)) / rho0
    middle = sum(banded_gram(np.stack([p[4], np.ones_like(p[4])], axis=1)[:, None, :], kernel)
                 for p in pieces)
    var_w = _sandwich(normal, middle, sigma_g2)[0, 0]
    perp = np.eye(3) - np.outer(axis, axis)
    axis_cov = perp * var_w / scale ** 2

    # Point, accelerometer constant and gravity.
    e1, e2 = _basis(axis)
    eye = np.eye(3)
    blocks_all, y_all, block_list = [], [], []
    for a, b, q, _, _ in pieces:
        qd = (rec.gyro[a:b] - gyro_bias) @ axis
        if rate_source == 'gyro':
            tang = filter_rows(qd, -h1, stride)
        else:
            tang = filter_rows(q, h2, stride)
        cent = filter_rows(qd * qd, h, stride)
        cols = [tang[:, None] * e2 - cent[:, None] * e1,
                -tang[:, None] * e1 - cent[:, None] * e2]
        cols += [np.broadcast_to(eye[c], (tang.size, 3)) for c in range(3)]
        if gravity_on:
            dq = q - home
            cos_f = filter_rows(np.cos(dq), h, stride)
            sin_f = filter_rows(np.sin(dq), h, stride)
            cols += [-cos_f[:, None] * e1 + sin_f[:, None] * e2,
                     -cos_f[:, None] * e2 - sin_f[:, None] * e1]
        blocks = np.stack(cols, axis=2)                       # (K, 3, p)
        block_list.append(blocks)
        blocks_all.append(blocks.reshape(-1, blocks.shape[2]))
        y_all.append(filter_rows(rec.accel[a:b], h, stride).reshape(-1))
    big = np.concatenate(blocks_all)
    y = np.concatenate(y_all)
    normal = big.T @ big
    try:
        theta = np.linalg.solve(normal, big.T @ y)
    except np.linalg.LinAlgError:
        theta = np.linalg.lstsq(big, y, rcond=None)[0]
    resid = y - big @ theta
    basis = np.stack([e1, e2], axis=1)                        # (3, 2)
    r = basis @ theta[:2]
    # Two white noises reach the filtered rows: the accelerometer's through h, and the gyro's
    # through the tangential regressor, -h' * n_g times (axis x r). Their shares of the
    # residual and their different correlations both enter the covariance.
    tangential = np.cross(axis, r)
    gyro_share = sigma_g2 * float(tangential @ tangential) * float(
        kernel.derivative_autocorrelation[0]) / 3.0
    sigma_a2 = max(float(np.mean(resid ** 2)) - gyro_share, 0.1 * float(np.mean(resid ** 2)))
    sigma_a2 /= rho0
    middle = sigma_a2 * sum(banded_gram(blocks, kernel) for blocks in block_list)
    middle += sigma_g2 * sum(
        banded_gram((blocks.transpose(0, 2, 1) @ tangential)[:, None, :], kernel,
                    kernel.derivative_autocorrelation) for blocks in block_list)
    cov = _sandwich(normal, middle, 1.0)
    point_cov = basis @ cov[:2, :2] @ basis.T
    constant = theta[2:5]
    gravity_perp = basis @ theta[5:7] if gravity_on else np.zeros(3)
    samples = int(sum(b - a for a, b in ranges))
    return _JointFit(vibration_ratio=vibration_ratio(prep, joint, ranges),
                     axis=axis, point=-r, axis_cov=axis_cov, point_cov=point_cov,
                     gyro_bias=gyro_bias, constant=constant, gravity_perp=gravity_perp,
                     scale=scale, residual_rms=math.sqrt(sigma_a2),
                     gyro_residual_rms=math.sqrt(sigma_g2), samples=samples,
                     offsets=np.zeros(0), body_axis=axis.copy(),
                     lever_arm_m=float(np.linalg.norm(r)))


# --------------------------------------------------------------------------------------------
# Orchestration
# --------------------------------------------------------------------------------------------

def rest_statistics(prep: PreparedRecording) -> tuple[FloatArray, float, float]:
    """
    Gyro bias and white-noise levels measured in the rest phases.

    Returns
    -------
    gyro_rest : numpy.ndarray, shape (3,)
        Median gyro at rest [rad/s] (zeros without rests).
    gyro_noise : float
        Per-sample gyro noise [rad/s] (NaN without rests).
    accel_noise : float
        Per-sample accelerometer noise [m/s^2] (NaN without rests).

    """
    rec = prep.recording
    rest = prep.imu_rest
    if rest.sum() < 10:
        return np.zeros(3), math.nan, math.nan
    pair = rest[1:] & rest[:-1]
    dg = np.diff(rec.gyro, axis=0)[pair]
    da = np.diff(rec.accel, axis=0)[pair]
    gyro_noise = float(np.sqrt(np.mean(dg ** 2) / 2.0))
    accel_noise = float(np.sqrt(np.mean(da ** 2) / 2.0))
    return np.median(rec.gyro[rest], axis=0), gyro_noise, accel_noise


def _select_windows(prep: PreparedRecording, joint: int, tolerance: float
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


def _arc_sweep(windows: Sequence[JointWindow]) -> tuple[tuple[ArcInterval, ...], float]:
    arcs = tuple(a for w in windows for a in w.arcs)
    sweep = max((a.sweep_rad for a in arcs), default=0.0)
    return arcs, sweep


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
        NaN/Inf samples, bad stamps, unknown joints, encoders not in radians, or any
        error-severity ``core.data_checks`` issue (clock jump, streams on different clocks,
        clipped channels, implausible values), all named. The checks run first for both
        methods (about 20 ms on a 185 s 1 kHz recording), so ``identify``, ``calibrate`` and
        the live identifier all get them.
    ObservabilityError
        A joint of the chain never moves alone, or its arcs are far too small.

    """
    if not isinstance(config, IdentificationConfig):
        raise DataError(f'config: expected IdentificationConfig, got {type(config).__name__}')
    issues = check_recording(recording)
    check_warnings = raise_for_errors(issues)
    # A steady accelerometer tone is the data checks' warning; the engine's motion-excited
    # vibration test would report the same cause again.
    tone_reported = reports_accelerometer_tone(issues)
    if config.method == 'thesis':
        from screw_calib.core.identification.thesis_method import identify_thesis
        result = identify_thesis(recording, config, progress)
        return replace(result, warnings=tuple(check_warnings) + result.warnings)
    prep = prepare(recording, config)
    _report(progress, 0.1)
    kernel = make_kernel(config.kernel_width_s, prep.dt_s)
    warnings = check_warnings + list(prep.warnings)
    n = prep.columns.size
    names = prep.names
    check_observable(prep, config)
    gyro_rest, gyro_noise, accel_noise = rest_statistics(prep)
    sensor_terms = SensorTerms()
    if config.estimate_sensor_terms:
        sensor_terms = estimate_sensor_terms(prep, kernel, config.max_lag_s,
                                             config.still_tolerance_rad,
                                             config.gravity_magnitude, gyro_rest)
        if sensor_terms.changes_recording:
            prep = prepare(apply_sensor_terms(prep.recording, sensor_terms), config)
            gyro_rest, gyro_noise, accel_noise = rest_statistics(prep)
        warnings.extend(_sensor_warnings(sensor_terms, prep.gravity_on))
    lag = estimate_lag(prep, kernel, config.max_lag_s, gyro_rest) if config.estimate_lag \
        else 0.0
    if config.estimate_sensor_terms:
        # The recording's stamps carry the drift already; the constant lag is the engine's.
        sensor_terms = replace(sensor_terms, lag_offset_s=lag)
    if config.estimate_lag and abs(lag) >= config.max_lag_s - 1e-4:
        warnings.append(f'estimated lag {lag * 1e3:.2f} ms sits at the search limit '
                        f'max_lag_s={config.max_lag_s}: the true lag may be larger')
    _report(progress, 0.25)
    home = prep.segmentation.home
    skipped = list(prep.segmentation.skipped)
    min_length = kernel.length + 4 * kernel.stride
    fits: list[_JointFit | None] = [None] * n
    screws_ref = np.zeros((n, 6))
    joint_warnings: list[list[str]] = [[] for _ in range(n)]
    used: list[tuple[list[JointWindow], tuple[ArcInterval, ...], float] | None] = [None] * n
    for j in reversed(range(n)):
        windows, extra = _select_windows(prep, j, config.still_tolerance_rad)
        skipped.extend(extra)
        ranges = [r for w in windows for r in window_index_ranges(prep, w, lag, min_length)]
        if not ranges:
            raise ObservabilityError(
                f'joint {names[j]!r}: no single-joint window long enough for the kernel '
                f'({kernel.length * prep.dt_s:.2f} s plus margins)')
        fit = fit_joint(prep, j, ranges, kernel, lag, prep.gravity_on)
        arcs, sweep = _arc_sweep(windows)
        used[j] = (windows, arcs, sweep)
        lengths = np.array([w.end_s - w.start_s for w in windows])
        offsets = (lengths[:, None] * np.stack([w.others for w in windows])).sum(axis=0) \
            / lengths.sum() - home
        suffix = np.eye(4)
        for k in range(j + 1, n):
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
        fits[j] = fit
        screws_ref[j] = np.concatenate([fit.axis, np.cross(fit.point, fit.axis)])
        joint_warnings[j] = _joint_warnings(names[j], fit, arcs, sweep, config, gyro_noise,
                                            accel_noise, tone_reported)
        _report(progress, 0.25 + 0.7 * (n - j) / n)
    # Orientation of each joint's window frame in the reference frame (needs all screws).
    gravity_ref = np.zeros(3)
    frames = []
    for j in range(n):
        offsets = fits[j].offsets.copy()
        offsets[j] = 0.0
        pose = np.eye(4)
        for k in range(n):
            if offsets[k] != 0.0:
                pose = pose @ exp_twist(screws_ref[k], offsets[k])
        frames.append(pose[:3, :3])
    if prep.gravity_on:
        # Each joint saw the gravity component perpendicular to its axis, in its window frame.
        rows = [(np.eye(3) - np.outer(f.body_axis, f.body_axis)) @ frames[j].T
                for j, f in enumerate(fits)]
        rhs = [f.gravity_perp for f in fits]
        gravity_ref, *_ = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs),
                                          rcond=None)
    diagnostics = []
    joints = []
    accel_biases = []
    for j in range(n):
        fit = fits[j]
        windows, arcs, sweep = used[j]
        g_body = frames[j].T @ gravity_ref
        accel_bias = fit.constant + float(fit.body_axis @ g_body) * fit.body_axis
        accel_biases.append(accel_bias)
        quality = JointQuality(
            axis_std_deg=math.degrees(math.sqrt(max(float(np.trace(fit.axis_cov)), 0.0))),
            point_std_mm=1e3 * math.sqrt(max(float(np.trace(fit.point_cov)), 0.0)),
            residual_rms=fit.residual_rms, arcs=len(arcs), samples=fit.samples,
            warnings=tuple(joint_warnings[j]))
        joints.append(Joint(name=names[j], type='revolute', axis=fit.axis, point=fit.point,
                            home=float(home[j]), quality=quality))
        diagnostics.append(JointDiagnostics(
            name=names[j], sweep_rad=sweep, arcs=arcs,
            windows=tuple((w.start_s, w.end_s) for w in windows), samples=fit.samples,
            gyro_bias=fit.gyro_bias, accel_bias=accel_bias,
            gravity_perp=frames[j] @ fit.gravity_perp if prep.gravity_on else np.zeros(3),
            encoder_scale=fit.scale, lever_arm_m=fit.lever_arm_m,
            residual_rms=fit.residual_rms, gyro_residual_rms=fit.gyro_residual_rms,
            point_covariance=fit.point_cov, axis_covariance=fit.axis_cov,
            warnings=tuple(joint_warnings[j])))
        warnings.extend(f'{names[j]}: {text}' for text in joint_warnings[j])
    imu_frame = config.imu_frame or recording.imu_frame or 'imu_link'
    model = ArmModel(tuple(joints), reference_frame=config.reference_frame, imu_frame=imu_frame,
                     metadata={'lag_s': lag, 'method': 'screw', 'imu': sensor_terms.to_dict()})
    _report(progress, 1.0)
    return IdentificationResult(
        model=model, lag_s=lag, gravity_detected=prep.gravity_on,
        gravity_magnitude=float(np.linalg.norm(gravity_ref)), gravity_reference=gravity_ref,
        home=home.copy(), skipped_intervals=tuple(sorted(skipped, key=lambda s: s.start_s)),
        warnings=tuple(warnings), joints=tuple(diagnostics), method='screw',
        start_stamp_ns=int(recording.imu_stamp_ns[0]),
        metadata={'kernel_width_s': config.kernel_width_s, 'gyro_noise_rest': gyro_noise,
                  'accel_noise_rest': accel_noise,
                  'accel_bias': np.mean(accel_biases, axis=0),
                  'gyro_bias': np.mean([f.gyro_bias for f in fits], axis=0),
                  'rest_accel_magnitude': prep.rest_accel_magnitude,
                  'imu': sensor_terms.to_dict()})


def _sensor_warnings(terms: SensorTerms, gravity_on: bool) -> list[str]:
    """Warnings about the IMU terms: a scale off the gravity reference, weak observability."""
    out = []
    scale = terms.accel_scale_from_gravity
    if gravity_on and math.isfinite(scale) and abs(scale - 1.0) > ACCEL_SCALE_WARN:
        out.append(f'the accelerometer measures gravity {scale:.4f} x gravity_magnitude: '
                   f'accelerometer scale error (corrected only where the matrices are '
                   f'applied), or set gravity_magnitude to the local value')
    if not terms.matrices_applied and terms.significance_f > MATRIX_WARNING_F:
        out.append(f'IMU distortion (scale, cross-axis, triad misalignment) is visible '
                   f'(F = {terms.significance_f:.1f}) but too weakly observable to correct: '
                   f'{MATRIX_MOTION_ADVICE}')
    return out


def check_observable(prep: PreparedRecording, config: IdentificationConfig) -> None:
    """
    Raise ``ObservabilityError`` for a chain joint that never moves alone or barely moves.

    A joint requested in the chain but never moving cannot be identified; it is an error
    rather than a warning, so no model with a made-up screw is ever returned. Leave the joint
    out of ``joint_order`` to identify the others.

    """
    for j, name in enumerate(prep.names):
        windows = prep.segmentation.windows_of(j)
        if not windows:
            column = prep.encoder_positions[:, j]
            span = float(column.max() - column.min())
            alone = 'never moves' if span < config.still_tolerance_rad else \
                'never moves alone (only together with other joints)'
            raise ObservabilityError(
                f'joint {name!r}: {alone} (position range {math.degrees(span):.3f} deg); '
                f'its screw cannot be identified. Move it alone through arcs of at least '
                f'{math.degrees(config.min_sweep_rad):.0f} deg, or leave it out of joint_order')
        _, sweep = _arc_sweep(windows)
        if sweep < config.min_sweep_rad / 5.0:
            raise ObservabilityError(
                f'joint {name!r}: arcs too small to observe (largest sweep '
                f'{math.degrees(sweep):.3f} deg, expected at least '
                f'{math.degrees(config.min_sweep_rad):.1f} deg)')


def _joint_warnings(name: str, fit: _JointFit, arcs: Sequence[ArcInterval], sweep: float,
                    config: IdentificationConfig, gyro_noise: float, accel_noise: float,
                    tone_reported: bool = False) -> list[str]:
    """
    Observability and data-quality warnings of one joint.

    ``tone_reported``: ``core.data_checks`` already warned about a steady accelerometer tone,
    so the motion-excited vibration test stays quiet (one warning per cause).

    """
    out = []
    if abs(fit.scale - 1.0) > SCALE_ERROR:
        raise DataError(
            f'joint {name!r} encoder scale: the gyro turns {fit.scale:.4g} rad per encoder unit '
            f'about '
            f'the axis (expected 1: encoder positions in radians). Degrees would give 0.01745')
    if abs(fit.scale - 1.0) > SCALE_WARN:
        out.append(f'gyro rate is {fit.scale:.4f} x the encoder rate (expected 1): encoder '
                   f'scale, gear ratio or gyro scale error')
    if sweep < config.min_sweep_rad:
        out.append(f'largest arc sweeps {math.degrees(sweep):.2f} deg, below '
                   f'{math.degrees(config.min_sweep_rad):.1f} deg: point poorly observable')
    if len(arcs) < MIN_ARCS:
        out.append(f'only {len(arcs)} arcs (>= {MIN_ARCS} recommended, 6 or more ideal)')
    if fit.lever_arm_m < SMALL_LEVER_ARM_M:
        out.append(f'IMU is {fit.lever_arm_m * 1e3:.1f} mm from the axis: small lever arm, '
                   f'the point is poorly observable')
    if math.isfinite(accel_noise) and accel_noise > 0:
        ratio = fit.residual_rms / accel_noise
        if ratio > RIGIDITY_RATIO:
            out.append(f'accelerometer residual {fit.residual_rms:.4g} m/s^2 is {ratio:.1f} x '
                       f'the rest noise: non-rigid IMU mount, vibration or unmodelled motion')
    if fit.vibration_ratio > VIBRATION_RATIO and not tone_reported:
        out.append(f'motion-excited vibration: accelerometer content above 15 Hz is '
                   f'{fit.vibration_ratio:.1f} x higher while this joint moves fast than at '
                   f'rest, with no steady tone: its motor or gears shake the IMU, or the mount '
                   f'rings when the joint moves (check the mount and the drive)')
    if math.isfinite(gyro_noise) and gyro_noise > 0:
        ratio = fit.gyro_residual_rms / gyro_noise
        if ratio > RIGIDITY_RATIO:
            out.append(f'gyro residual {fit.gyro_residual_rms:.4g} rad/s is {ratio:.1f} x the '
                       f'rest noise: the IMU turns in a way the encoder does not explain')
    return out
