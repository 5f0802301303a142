"""
Preparation shared by both methods: validation, a uniform IMU grid, segmentation, gravity.

``prepare`` turns a ``Recording`` into a ``PreparedRecording``: the chain's joint columns, the
IMU on a uniform time grid (the kernel filters assume one), the encoder data segmented into
single-joint windows, the IMU samples at rest, and whether gravity is modelled. The helpers
here read that view: IMU index ranges of a window, encoder positions at IMU times, and the
rest-phase noise levels.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from screw_calib.core.constants import NS_PER_S, S_PER_NS
from screw_calib.core.errors import DataError
from screw_calib.core.identification.checks import GAP_PERIODS
from screw_calib.core.identification.config import IdentificationConfig
from screw_calib.core.identification.segmentation import JointWindow, segment_motion, Segmentation
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import Recording
from screw_calib.core.signals import CubicSpline

#: Rest accelerometer magnitude above which 'auto' decides gravity is present [m/s^2].
GRAVITY_DETECT_THRESHOLD = 2.0
#: IMU stamp steps off the median by more than this fraction trigger resampling.
JITTER_TOLERANCE = 0.02


@dataclass
class PreparedRecording:
    """
    Validated, time-based view of a recording, shared by both methods.

    Attributes
    ----------
    recording : Recording
        The input, or its copy with the IMU resampled on a uniform grid.
    names : tuple of str
        Chain joints, base first.
    columns : numpy.ndarray of int, shape (n,)
        Their columns in ``recording.joint_positions``.
    imu_time : numpy.ndarray, shape (N,)
        IMU sample times [s] since the first IMU stamp (uniform).
    dt_s : float
        IMU sample interval [s].
    encoder_time : numpy.ndarray, shape (M,)
        Encoder sample times [s] on the same time base.
    encoder_positions : numpy.ndarray, shape (M, n)
        Chain joint positions [rad].
    segmentation : Segmentation
        Single-joint windows of the chain joints.
    imu_rest : numpy.ndarray of bool, shape (N,)
        IMU samples in a rest phase (no joint moving).
    gravity_on : bool
        Gravity terms are modelled.
    rest_accel_magnitude : float
        Median accelerometer magnitude at rest [m/s^2].
    warnings : list of str
        Warnings of the preparation.
    valid : numpy.ndarray of bool, shape (N,)
        False for IMU grid samples inside a stream gap (not interpolated) or made from a
        left-out (clipped) sample.
    left_out : numpy.ndarray of bool, shape (N,)
        Grid samples made from a left-out sample (``prepare``'s ``left_out``).
    splines : dict
        Encoder splines by chain column, built on first use (``encoder_at``).

    """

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
    left_out: np.ndarray
    splines: dict = field(default_factory=dict)


def prepare(recording: Recording, config: IdentificationConfig,
            left_out: np.ndarray | None = None) -> PreparedRecording:
    """
    Validate the recording, pick the joints, segment the motion and detect gravity.

    Parameters
    ----------
    recording : Recording
        The samples.
    config : IdentificationConfig
        Settings.
    left_out : numpy.ndarray of bool, shape (N,), optional
        IMU samples not to use (clipped): grid samples made from them are not valid.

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
    if left_out is None:
        left_out = np.zeros(recording.imu_stamp_ns.size, dtype=bool)
    elif np.shape(left_out) != recording.imu_stamp_ns.shape:
        raise DataError(f'left_out: expected shape {recording.imu_stamp_ns.shape}, got '
                        f'{np.shape(left_out)}')
    recording, t_imu, dt, valid, left_out = resample_imu(recording, warnings, left_out)
    t_enc = (recording.joint_stamp_ns - recording.imu_stamp_ns[0]) * S_PER_NS
    positions = recording.joint_positions[:, columns]
    # Segment on every recorded joint, so that motion of a joint left out of the chain still
    # disqualifies the interval; then keep the chain's columns.
    seg_all = segment_motion(t_enc, recording.joint_positions, available,
                             motion_threshold_rad_s=config.motion_threshold_rad_s,
                             margin_s=config.margin_s,
                             still_tolerance_rad=config.still_tolerance_rad)
    segmentation = restrict_segmentation(seg_all, columns)
    rest_index = np.clip(np.searchsorted(t_enc, t_imu), 0, t_enc.size - 1)
    imu_rest = segmentation.rest[rest_index] & (t_imu >= t_enc[0]) & (t_imu <= t_enc[-1]) \
        & valid
    if imu_rest.sum() >= 10:
        rest_mag = float(np.median(np.linalg.norm(recording.accel[imu_rest], axis=1)))
    else:
        rest_mag = float(np.median(np.linalg.norm(recording.accel, axis=1)))
        warnings.append('no rest phase found: gravity detection and noise levels use all data')
    gravity_on = gravity_modelled(config.gravity, rest_mag, warnings)
    return PreparedRecording(recording=recording, names=tuple(names), columns=columns,
                             imu_time=t_imu, dt_s=dt, encoder_time=t_enc,
                             encoder_positions=positions, segmentation=segmentation,
                             imu_rest=imu_rest, gravity_on=gravity_on,
                             rest_accel_magnitude=rest_mag, warnings=warnings, valid=valid,
                             left_out=left_out)


def gravity_modelled(mode: str, rest_accel_magnitude: float, warnings: list[str]) -> bool:
    """
    Decide whether gravity terms are modelled: ``|f_rest| > GRAVITY_DETECT_THRESHOLD``.

    ``mode='auto'`` takes that test; ``'on'``/``'off'`` override it (``'off'`` while the rest
    accelerometer reads gravity appends a warning to ``warnings``).

    """
    detected = rest_accel_magnitude > GRAVITY_DETECT_THRESHOLD
    if mode == 'auto':
        return detected
    if mode == 'off' and detected:
        warnings.append(f"gravity='off' but the accelerometer reads {rest_accel_magnitude:.2f} "
                        f'm/s^2 at rest: gravity terms are not modelled, results will be biased')
    return mode == 'on'


def resample_imu(recording: Recording, warnings: list[str],
                 left_out: np.ndarray | None = None
                 ) -> tuple[Recording, FloatArray, float, np.ndarray, np.ndarray]:
    """
    Put the IMU samples on a uniform time grid (the kernel filters assume one).

    The stamps are sample times (``identify_screws`` moves those of a queued stream onto the
    sensor's clock first, ``receipt_stamps.on_sample_clock``). Uniform streams pass through
    untouched. Otherwise gyro and accelerometer are linearly
    interpolated on the grid of the median interval; grid samples inside a stream gap (a step
    longer than ``GAP_PERIODS`` intervals, reported by ``check_stream_gaps``) are marked invalid
    (windows are split there). Jittered stamps (steps off the median, shorter than a gap) add
    one warning that the stream was resampled. Grid samples interpolated from a ``left_out``
    sample are left out (and invalid) too.

    Returns
    -------
    recording : Recording
        The input, or a resampled copy.
    imu_time : numpy.ndarray, shape (N,)
        Sample times [s] since the first IMU sample (the first stamp of the returned recording).
    dt : float
        Sample interval [s].
    valid : numpy.ndarray of bool, shape (N,)
        False inside gaps and where left out.
    left_out : numpy.ndarray of bool, shape (N,)
        Grid samples made from a left-out sample.

    """
    t = recording.imu_time
    origin_ns = int(recording.imu_stamp_ns[0])
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not dt > 0:
        raise DataError('imu_stamp_ns: expected a positive median sample interval')
    if left_out is None:
        left_out = np.zeros(t.size, dtype=bool)
    off = np.abs(steps - dt) > JITTER_TOLERANCE * dt
    if not off.any():
        return recording, t, dt, ~left_out, left_out.copy()
    grid = np.arange(int(np.floor(t[-1] / dt + 1e-9)) + 1) * dt
    after = np.clip(np.searchsorted(t, grid, side='right'), 1, t.size - 1)
    gap = t[after] - t[after - 1]
    grid_left_out = left_out[after] | left_out[after - 1]
    valid = (gap <= GAP_PERIODS * dt + 1e-12) & ~grid_left_out
    gyro = np.stack([np.interp(grid, t, recording.gyro[:, c]) for c in range(3)], axis=1)
    accel = np.stack([np.interp(grid, t, recording.accel[:, c]) for c in range(3)], axis=1)
    stamps = origin_ns + np.round(grid * NS_PER_S).astype(np.int64)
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
    return resampled, grid, dt, valid, grid_left_out


def restrict_segmentation(seg: Segmentation, columns: np.ndarray) -> Segmentation:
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


def rest_statistics(prep: PreparedRecording) -> tuple[FloatArray, float, float]:
    """
    Gyro bias and white-noise levels measured in the rest phases.

    The per-sample noise comes from consecutive differences at rest:
    ``sigma = sqrt(mean((x[k+1] - x[k])^2) / 2)``.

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
