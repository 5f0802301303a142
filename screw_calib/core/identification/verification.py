"""
Verification of an identified model against motion it was not fitted on.

``verify_model`` predicts what the IMU should read from the model and the encoders, and compares
it with what it read:

- at every hold away from home (all joints still, some joint displaced by more than
  ``HOLD_AWAY_RAD``): the direction of the specific force, which at rest is ``R(q)^T (-g)``,
  against the measured one (orientation error [deg]; needs gravity);
- along every multi-joint move: the angular rate and the specific force
  (``core.sensors.ideal_imu`` of the model), both sides smoothed by the same Savitzky-Golay
  filter (the encoder derivatives come from it, no measured signal is differentiated twice
  without it), as residual RMS [rad/s] and [m/s^2].

Times are seconds since the first IMU stamp, like ``IdentificationResult``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import DataError
from screw_calib.core.identification.prepare import GRAVITY_DETECT_THRESHOLD, resample_imu
from screw_calib.core.identification.segmentation import segment_motion
from screw_calib.core.kinematics import ArmModel, as_vector, FloatArray
from screw_calib.core.recording import Recording
from screw_calib.core.sensors import ideal_imu
from screw_calib.core.signals import CubicSpline, oaconvolve_valid, savgol_coeffs

#: A rest counts as a verification hold when some joint stands this far from home [rad].
HOLD_AWAY_RAD = math.radians(2.0)
#: Shortest hold used [s] (after the motion margins are taken off).
MIN_HOLD_S = 0.2
#: Shortest multi-joint move used [s].
MIN_MOVE_S = 0.3
#: Savitzky-Golay window applied to both the prediction's encoders and the measured IMU [s].
SMOOTHING_S = 0.1
#: Polynomial order of that filter (a cubic passes unchanged).
SMOOTHING_ORDER = 3
#: Rate of the predicted-vs-measured trace kept for plots [Hz].
TRACE_RATE_HZ = 50.0


@dataclass(frozen=True)
class VerificationHold:
    """
    One hold away from home: where gravity should point in the IMU frame, and where it did.

    Attributes
    ----------
    start_s, end_s : float
        Interval used [s].
    positions : numpy.ndarray, shape (n,)
        Mean joint positions, model order [rad].
    orientation_error_deg : float
        Angle between predicted and measured specific-force directions [deg] (NaN without
        gravity).
    predicted_direction, measured_direction : numpy.ndarray, shape (3,)
        Unit specific-force directions in the IMU frame (zeros without gravity).

    """

    start_s: float
    end_s: float
    positions: FloatArray
    orientation_error_deg: float
    predicted_direction: FloatArray
    measured_direction: FloatArray


@dataclass(frozen=True)
class VerificationMove:
    """
    One interval in which several joints move at once.

    Attributes
    ----------
    start_s, end_s : float
        Interval used [s].
    joints : tuple of str
        Joints that move in it.
    rate_residual_rms : float
        RMS of ``|gyro - bias - predicted|`` over the interval [rad/s].
    specific_force_residual_rms : float
        RMS of ``|accel - bias - predicted|`` over the interval [m/s^2].
    samples : int
        IMU samples in the interval.

    """

    start_s: float
    end_s: float
    joints: tuple[str, ...]
    rate_residual_rms: float
    specific_force_residual_rms: float
    samples: int


@dataclass(frozen=True)
class VerificationTrace:
    """
    Measured and predicted IMU along the moves and holds, decimated to ``TRACE_RATE_HZ``.

    Attributes
    ----------
    time_s : numpy.ndarray, shape (K,)
        Sample times [s].
    gyro, gyro_predicted : numpy.ndarray, shape (K, 3)
        Smoothed gyro minus its bias, and the model's angular rate [rad/s].
    accel, accel_predicted : numpy.ndarray, shape (K, 3)
        Smoothed specific force minus its bias, and the model's [m/s^2].

    """

    time_s: FloatArray
    gyro: FloatArray
    gyro_predicted: FloatArray
    accel: FloatArray
    accel_predicted: FloatArray


@dataclass(frozen=True)
class VerificationResult:
    """
    What ``verify_model`` returns.

    Attributes
    ----------
    holds : tuple of VerificationHold
        Holds away from home, time order.
    moves : tuple of VerificationMove
        Multi-joint moves, time order.
    gravity_modelled : bool
        Whether gravity was predicted (hold orientations need it).
    orientation_error_deg_rms, orientation_error_deg_max : float
        Over the holds [deg] (NaN without holds or gravity).
    rate_residual_rms : float
        Over all move samples [rad/s] (NaN without moves).
    specific_force_residual_rms : float
        Over all move samples [m/s^2] (NaN without moves).
    trace : VerificationTrace or None
        Measured and predicted signals (None when there is nothing to verify).
    warnings : tuple of str
        What could not be verified and why.

    """

    holds: tuple[VerificationHold, ...]
    moves: tuple[VerificationMove, ...]
    gravity_modelled: bool
    orientation_error_deg_rms: float
    orientation_error_deg_max: float
    rate_residual_rms: float
    specific_force_residual_rms: float
    trace: VerificationTrace | None = None
    warnings: tuple[str, ...] = ()

    @property
    def available(self) -> bool:
        """Return True when the recording held any hold or move to verify on."""
        return bool(self.holds or self.moves)

    def intervals(self) -> list[tuple[str, str, float, float]]:
        """``('verification', label, start_s, end_s)`` of every move and hold, for a timeline."""
        moves = [('verification', f'move {k + 1}', m.start_s, m.end_s)
                 for k, m in enumerate(self.moves)]
        holds = [('verification', f'hold {k + 1}', h.start_s, h.end_s)
                 for k, h in enumerate(self.holds)]
        return sorted(moves + holds, key=lambda i: i[2])

    def to_dict(self) -> dict:
        """Plain-type summary for the calibration file (no traces)."""
        def number(value: float, digits: int) -> float | None:
            return None if not math.isfinite(value) else round(float(value), digits)
        return {
            'holds': len(self.holds),
            'moves': len(self.moves),
            'gravity_modelled': bool(self.gravity_modelled),
            'orientation_error_deg_rms': number(self.orientation_error_deg_rms, 4),
            'orientation_error_deg_max': number(self.orientation_error_deg_max, 4),
            'rate_residual_rms': number(self.rate_residual_rms, 6),
            'specific_force_residual_rms': number(self.specific_force_residual_rms, 5),
            'per_hold': [{'start_s': number(h.start_s, 3), 'end_s': number(h.end_s, 3),
                          'orientation_error_deg': number(h.orientation_error_deg, 4)}
                         for h in self.holds],
            'per_move': [{'start_s': number(m.start_s, 3), 'end_s': number(m.end_s, 3),
                          'joints': list(m.joints),
                          'rate_residual_rms': number(m.rate_residual_rms, 6),
                          'specific_force_residual_rms': number(
                              m.specific_force_residual_rms, 5)}
                         for m in self.moves],
            'warnings': list(self.warnings),
        }


@dataclass(frozen=True)
class MotionOnGrid:
    """
    Encoders and IMU on one uniform grid, smoothed alike (shared with the order search).

    Attributes
    ----------
    time_s : numpy.ndarray, shape (N,)
        IMU grid times [s since the first IMU stamp].
    positions, velocities, accelerations : numpy.ndarray, shape (N, n)
        Encoder positions at ``time_s - lag_s`` and their smoothed derivatives, model order.
    gyro, accel : numpy.ndarray, shape (N, 3)
        IMU samples, smoothed by the same filter.
    valid : numpy.ndarray of bool, shape (N,)
        Inside the encoder span, away from IMU gaps and filter edges.
    encoder_time : numpy.ndarray, shape (M,)
        Encoder stamps on the IMU time base [s].

    """

    time_s: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    gyro: FloatArray
    accel: FloatArray
    valid: np.ndarray
    encoder_time: FloatArray


def smooth_columns(values: FloatArray, taps: FloatArray) -> FloatArray:
    """Convolve each column with ``taps`` (odd length), edges padded with the end values."""
    half = taps.size // 2
    padded = np.concatenate([np.repeat(values[:1], half, axis=0), values,
                             np.repeat(values[-1:], half, axis=0)])
    return np.stack([oaconvolve_valid(padded[:, c], taps) for c in range(values.shape[1])],
                    axis=1)


def motion_on_grid(recording: Recording, names: tuple[str, ...], lag_s: float = 0.0,
                   smoothing_s: float = SMOOTHING_S,
                   span_s: tuple[float, float] | None = None) -> MotionOnGrid:
    """
    Put encoders and IMU on the IMU's uniform grid and smooth both with one filter.

    ``span_s`` (seconds since the first IMU stamp) limits the grid to that interval plus one
    filter window either side.

    Raises
    ------
    DataError
        A joint of ``names`` is not in the recording.

    """
    missing = [n for n in names if n not in recording.joint_names]
    if missing:
        raise DataError(f'model joints: expected names found in the recording '
                        f'{list(recording.joint_names)}, got unknown {missing}')
    warnings: list[str] = []
    uniform, t, dt, valid, _ = resample_imu(recording, warnings)
    columns = [recording.joint_names.index(n) for n in names]
    t_enc = (recording.joint_stamp_ns - recording.imu_stamp_ns[0]) * 1e-9
    length = max(2 * (int(round(smoothing_s / dt)) // 2) + 1, SMOOTHING_ORDER + 2)
    length += 1 - length % 2
    gyro_raw, accel_raw = uniform.gyro, uniform.accel
    if span_s is not None:
        pad = length * dt + abs(lag_s)
        lo = int(np.searchsorted(t, span_s[0] - pad))
        hi = max(int(np.searchsorted(t, span_s[1] + pad, side='right')), lo + 1)
        t, valid, gyro_raw, accel_raw = t[lo:hi], valid[lo:hi], gyro_raw[lo:hi], accel_raw[lo:hi]
    inside_enc = (t_enc >= t[0] - lag_s - 1.0) & (t_enc <= t[-1] - lag_s + 1.0)
    if inside_enc.sum() < 2:
        inside_enc[:] = True
    spline = CubicSpline(t_enc[inside_enc], recording.joint_positions[inside_enc][:, columns])
    encoder_time = np.clip(t - lag_s, t_enc[0], t_enc[-1])
    raw = spline(encoder_time)
    smooth = [savgol_coeffs(length, SMOOTHING_ORDER, deriv=k, delta=dt) for k in range(3)]
    positions = smooth_columns(raw, smooth[0])
    velocities = smooth_columns(raw, smooth[1])
    accelerations = smooth_columns(raw, smooth[2])
    gyro = smooth_columns(gyro_raw, smooth[0])
    accel = smooth_columns(accel_raw, smooth[0])
    inside = (t - lag_s >= t_enc[0]) & (t - lag_s <= t_enc[-1])
    # A sample is usable when its whole filter window is inside the data and off any gap.
    bad = (~(inside & valid)).astype(float)
    near_bad = smooth_columns(bad[:, None], np.ones(length))[:, 0] > 0.0
    good = ~near_bad
    good[:length // 2] = False
    good[t.size - length // 2:] = False
    return MotionOnGrid(t, positions, velocities, accelerations, gyro, accel, good, t_enc)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``[a, b)`` of the True runs of a mask."""
    change = np.diff(mask.astype(np.int8), prepend=0, append=0)
    return list(zip(np.flatnonzero(change == 1).tolist(),
                    np.flatnonzero(change == -1).tolist()))


def motion_intervals(recording: Recording, names: tuple[str, ...], home: FloatArray,
                     motion_threshold_rad_s: float = 0.01, margin_s: float = 0.1
                     ) -> tuple[list[tuple[float, float, tuple[str, ...]]],
                                list[tuple[float, float]]]:
    """
    Multi-joint moves and holds away from home, on the encoder time base [s since first IMU].

    Returns
    -------
    moves : list of (start_s, end_s, joints)
        Intervals in which two or more joints of ``names`` move at once.
    holds : list of (start_s, end_s)
        Rests (no joint moving, margins included) with some joint farther than
        ``HOLD_AWAY_RAD`` from ``home``, at least ``MIN_HOLD_S`` long.

    """
    columns = [recording.joint_names.index(n) for n in names]
    t = (recording.joint_stamp_ns - recording.imu_stamp_ns[0]) * 1e-9
    seg = segment_motion(t, recording.joint_positions, recording.joint_names,
                         motion_threshold_rad_s=motion_threshold_rad_s, margin_s=margin_s)
    moving = seg.moving[:, columns]
    moves = []
    for a, b in _runs(moving.sum(axis=1) >= 2):
        if t[b - 1] - t[a] >= MIN_MOVE_S:
            involved = tuple(names[k] for k in np.flatnonzero(moving[a:b].any(axis=0)))
            moves.append((float(t[a]), float(t[b - 1]), involved))
    away = np.abs(recording.joint_positions[:, columns] - home).max(axis=1) > HOLD_AWAY_RAD
    holds = [(float(t[a]), float(t[b - 1])) for a, b in _runs(seg.rest & away)
             if t[b - 1] - t[a] >= MIN_HOLD_S]
    return moves, holds


def home_rest_specific_force(recording: Recording, names: tuple[str, ...],
                             home: FloatArray) -> FloatArray | None:
    """Median accelerometer at rest at home [m/s^2], shape (3,), or None without such rest."""
    columns = [recording.joint_names.index(n) for n in names]
    t = (recording.joint_stamp_ns - recording.imu_stamp_ns[0]) * 1e-9
    seg = segment_motion(t, recording.joint_positions, recording.joint_names)
    at_home = seg.rest & (np.abs(recording.joint_positions[:, columns] - home).max(axis=1)
                          <= HOLD_AWAY_RAD)
    if not at_home.any():
        return None
    index = np.clip(np.searchsorted(t, recording.imu_time), 0, t.size - 1)
    rows = at_home[index] & (recording.imu_time >= t[0]) & (recording.imu_time <= t[-1])
    if rows.sum() < 10:
        return None
    return np.median(recording.accel[rows], axis=0)


def _unit(vector: FloatArray) -> FloatArray:
    norm = float(np.linalg.norm(vector))
    return vector / norm if norm > 0.0 else np.zeros(3)


def verify_model(recording: Recording, model: ArmModel, *,
                 gravity_reference: ArrayLike | None = None,
                 gyro_bias: ArrayLike | None = None, accel_bias: ArrayLike | None = None,
                 lag_s: float = 0.0, motion_threshold_rad_s: float = 0.01,
                 margin_s: float = 0.1, keep_trace: bool = True) -> VerificationResult:
    """
    Compare the IMU the model predicts with the IMU measured, at holds and multi-joint moves.

    Parameters
    ----------
    recording : Recording
        Encoders and IMU (any order of JointState names; the model's names are looked up).
    model : ArmModel
        Identified chain in the IMU-at-home frame.
    gravity_reference : array_like, shape (3,), optional
        Gravity in the reference frame [m/s^2] (``IdentificationResult.gravity_reference``).
        Default: minus the median specific force at rest at home (zeros when it is below
        the gravity detection threshold).
    gyro_bias, accel_bias : array_like, shape (3,), optional
        IMU-frame biases subtracted from the measurement [rad/s], [m/s^2]. Default: the
        median gyro at rest, and no accelerometer bias.
    lag_s : float
        IMU stamps lag behind the encoder stamps by this [s].
    motion_threshold_rad_s, margin_s : float
        As in ``segment_motion``.
    keep_trace : bool
        Keep the decimated measured and predicted signals.

    Returns
    -------
    VerificationResult

    Raises
    ------
    DataError
        A model joint missing from the recording, or bad samples (``Recording.validate``).

    """
    if not isinstance(recording, Recording):
        raise DataError(f'recording: expected a Recording, got {type(recording).__name__}')
    if not isinstance(model, ArmModel):
        raise DataError(f'model: expected an ArmModel, got {type(model).__name__}')
    recording.validate()
    names = model.names
    home = model.home
    missing = [n for n in names if n not in recording.joint_names]
    if missing:
        raise DataError(f'model joints: expected names found in the recording '
                        f'{list(recording.joint_names)}, got unknown {missing}')
    moves_at, holds_at = motion_intervals(recording, names, home, motion_threshold_rad_s,
                                          margin_s)
    if not moves_at and not holds_at:
        return VerificationResult(
            holds=(), moves=(), gravity_modelled=False, orientation_error_deg_rms=math.nan,
            orientation_error_deg_max=math.nan, rate_residual_rms=math.nan,
            specific_force_residual_rms=math.nan,
            warnings=('no multi-joint move and no hold away from home: nothing verified',))
    spans = [(a, b) for a, b, _ in moves_at] + holds_at
    grid = motion_on_grid(recording, names, lag_s,
                          span_s=(min(a for a, _ in spans), max(b for _, b in spans)))
    warnings: list[str] = []
    if gravity_reference is None:
        rest_force = home_rest_specific_force(recording, names, home)
        if rest_force is None:
            warnings.append('no rest at home: gravity taken as absent, hold orientations '
                            'not verified')
            gravity = np.zeros(3)
        else:
            bias = np.zeros(3) if accel_bias is None else as_vector(accel_bias, 3, 'accel_bias')
            force = rest_force - bias
            gravity = -force if np.linalg.norm(force) > GRAVITY_DETECT_THRESHOLD else np.zeros(3)
    else:
        gravity = as_vector(gravity_reference, 3, 'gravity_reference')
    gravity_on = bool(np.linalg.norm(gravity) > 0.0)
    if gyro_bias is None:
        rest = grid.valid & (np.abs(grid.velocities).max(axis=1) < motion_threshold_rad_s)
        gyro_bias_vec = np.median(grid.gyro[rest], axis=0) if rest.any() else np.zeros(3)
    else:
        gyro_bias_vec = as_vector(gyro_bias, 3, 'gyro_bias')
    accel_bias_vec = np.zeros(3) if accel_bias is None else as_vector(accel_bias, 3,
                                                                      'accel_bias')
    keep = np.zeros(grid.time_s.size, dtype=bool)
    for a, b in spans:
        keep |= (grid.time_s - lag_s >= a) & (grid.time_s - lag_s <= b)
    keep &= grid.valid
    rows = np.flatnonzero(keep)
    gyro_pred = np.zeros((grid.time_s.size, 3))
    accel_pred = np.zeros((grid.time_s.size, 3))
    if rows.size:
        gyro_pred[rows], accel_pred[rows] = ideal_imu(
            model, grid.positions[rows], grid.velocities[rows], grid.accelerations[rows],
            gravity)
    gyro_meas = grid.gyro - gyro_bias_vec
    accel_meas = grid.accel - accel_bias_vec
    moves = []
    for a, b, joints in moves_at:
        inside = keep & (grid.time_s - lag_s >= a) & (grid.time_s - lag_s <= b)
        if inside.sum() < 3:
            continue
        rate = np.linalg.norm(gyro_meas[inside] - gyro_pred[inside], axis=1)
        force = np.linalg.norm(accel_meas[inside] - accel_pred[inside], axis=1)
        moves.append(VerificationMove(a, b, joints, float(np.sqrt(np.mean(rate ** 2))),
                                      float(np.sqrt(np.mean(force ** 2))), int(inside.sum())))
    holds = []
    for a, b in holds_at:
        inside = keep & (grid.time_s - lag_s >= a) & (grid.time_s - lag_s <= b)
        if inside.sum() < 3:
            continue
        measured = _unit(accel_meas[inside].mean(axis=0)) if gravity_on else np.zeros(3)
        predicted = _unit(accel_pred[inside].mean(axis=0)) if gravity_on else np.zeros(3)
        error = math.degrees(math.acos(min(1.0, max(-1.0, float(measured @ predicted))))) \
            if gravity_on else math.nan
        holds.append(VerificationHold(a, b, grid.positions[inside].mean(axis=0), error,
                                      predicted, measured))
    if not moves:
        warnings.append('no multi-joint move: rate and specific force not verified')
    if not holds:
        warnings.append(f'no hold away from home (a rest with a joint more than '
                        f'{math.degrees(HOLD_AWAY_RAD):.0f} deg from home): orientation '
                        f'not verified')
    errors = np.array([h.orientation_error_deg for h in holds if math.isfinite(
        h.orientation_error_deg)])
    move_rows = np.zeros(grid.time_s.size, dtype=bool)
    for move in moves:
        move_rows |= keep & (grid.time_s - lag_s >= move.start_s) \
            & (grid.time_s - lag_s <= move.end_s)
    rate_all = np.linalg.norm(gyro_meas[move_rows] - gyro_pred[move_rows], axis=1)
    force_all = np.linalg.norm(accel_meas[move_rows] - accel_pred[move_rows], axis=1)
    trace = None
    if keep_trace and rows.size:
        dt = float(grid.time_s[1] - grid.time_s[0]) if grid.time_s.size > 1 else 1.0
        step = max(1, int(round(1.0 / (TRACE_RATE_HZ * dt))))
        picked = rows[::step]
        trace = VerificationTrace(grid.time_s[picked], gyro_meas[picked], gyro_pred[picked],
                                  accel_meas[picked], accel_pred[picked])
    return VerificationResult(
        holds=tuple(holds), moves=tuple(moves), gravity_modelled=gravity_on,
        orientation_error_deg_rms=float(np.sqrt(np.mean(errors ** 2))) if errors.size
        else math.nan,
        orientation_error_deg_max=float(errors.max()) if errors.size else math.nan,
        rate_residual_rms=float(np.sqrt(np.mean(rate_all ** 2))) if rate_all.size
        else math.nan,
        specific_force_residual_rms=float(np.sqrt(np.mean(force_all ** 2))) if force_all.size
        else math.nan,
        trace=trace, warnings=tuple(warnings))
