"""
IMU error terms shared by every joint: clock lag drift, accelerometer and gyro 3x3 matrices.

A single-joint fit cannot see a distorted sensor: each joint's fit absorbs the distortion into
its own screw. The terms here are shared by every joint while each joint has its own screw, so
a fit over all joints at once sees them:

- **Lag = offset + drift.** The IMU-vs-encoder lag is estimated per joint (its windows only)
  and a line through those lags against time gives the offset and the clock-rate error.
- **Accelerometer and gyro matrices**, fitted over all joints by
  ``sensor_matrices.fit_sensor_matrices`` (the nested models and their tests are described
  there).

``apply_sensor_terms`` turns the raw recording into a corrected one (encoder stamps moved by the
lag line, IMU samples through the inverse matrices); the engine then fits the corrected
recording, and the live identifier applies the same terms to its windows.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

import numpy as np

from screw_calib.core.errors import DataError
from screw_calib.core.identification.hold_gravity import hold_magnitudes
from screw_calib.core.identification.lag import estimate_lag
from screw_calib.core.identification.prepare import (
    encoder_at, PreparedRecording, window_index_ranges)
from screw_calib.core.identification.sensor_matrices import (
    fit_sensor_matrices, free_joint_statistics, MATRIX_SIGNIFICANCE_F)
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import Recording
from screw_calib.core.signals import Kernel

#: Lag change over the recording below which the drift is not applied [s].
MIN_LAG_CHANGE_S = 3e-4
#: The lag drift is applied when it exceeds this many standard deviations.
LAG_DRIFT_SIGMAS = 3.0
#: Per-joint lags needed for the drift (a line through 3 leaves one degree of freedom).
MIN_LAG_JOINTS = 4
#: Joints needed for the matrices: with 3 the gyro matrix fits their gyro axes exactly and the
#: accelerometer matrix has no check left against unmodelled motion.
MIN_MATRIX_JOINTS = 4
#: Largest plausible IMU clock-rate error [s/s] (crystal oscillators: tens to hundreds of ppm).
MAX_LAG_DRIFT = 1e-3


@dataclass(frozen=True)
class SensorTerms:
    """
    IMU error terms estimated from one recording (all in the accelerometer's frame).

    Attributes
    ----------
    lag_offset_s : float
        IMU lag at the first IMU stamp [s] (IMU stamps late by this much).
    lag_drift : float
        Lag growth per second of recording (IMU clock-rate error) [s/s].
    lag_drift_std : float
        Standard deviation of ``lag_drift`` [s/s] (NaN when not observable).
    accel_matrix : numpy.ndarray, shape (3, 3)
        ``accel_raw = accel_matrix @ f + bias`` (symmetric); identity when not applied.
    accel_matrix_std : numpy.ndarray, shape (3, 3)
        Standard deviations of its entries (NaN when not estimated).
    gyro_matrix : numpy.ndarray, shape (3, 3)
        ``gyro_raw = gyro_matrix @ omega + bias``, omega in the accelerometer frame.
    gyro_matrix_std : numpy.ndarray, shape (3, 3)
        Standard deviations of its entries (NaN when not estimated).
    matrices_applied : bool
        Whether any matrix term is applied (``matrix_terms``).
    matrix_terms : tuple of str
        The matrix terms applied (of ``MATRIX_TERM_SLICES``: the largest nested model the data
        support); every other part of the matrices is identity.
    drift_applied : bool
        Whether the lag drift is applied.
    significance_f : float
        F statistic of the matrix terms left unapplied, together: the variance they would
        explain per parameter over the residual variance (NaN when not estimated or all
        applied).
    accel_scale_from_gravity : float
        Gravity magnitude the accelerometer reports (identity matrices, biases separated by
        the gravity rotation of every joint) over ``gravity_magnitude``; NaN when not
        estimated.
    unobservable : tuple of str
        Terms the recorded motion leaves unobservable, each with the motion that would fix it.

    """

    lag_offset_s: float = 0.0
    lag_drift: float = 0.0
    lag_drift_std: float = math.nan
    accel_matrix: FloatArray = field(default_factory=lambda: np.eye(3))
    accel_matrix_std: FloatArray = field(default_factory=lambda: np.full((3, 3), math.nan))
    gyro_matrix: FloatArray = field(default_factory=lambda: np.eye(3))
    gyro_matrix_std: FloatArray = field(default_factory=lambda: np.full((3, 3), math.nan))
    matrices_applied: bool = False
    matrix_terms: tuple[str, ...] = ()
    drift_applied: bool = False
    significance_f: float = math.nan
    accel_scale_from_gravity: float = math.nan
    unobservable: tuple[str, ...] = ()

    @property
    def changes_recording(self) -> bool:
        """Whether ``apply_sensor_terms`` changes anything."""
        return self.matrices_applied or self.drift_applied

    def to_dict(self) -> dict:
        """Plain-type form for the calibration file's ``imu:`` section."""
        def matrix(value: FloatArray) -> list:
            return [[None if not math.isfinite(x) else float(x) for x in row] for row in value]
        return {
            'lag_offset_s': float(self.lag_offset_s),
            'lag_drift': float(self.lag_drift),
            'lag_drift_std': None if not math.isfinite(self.lag_drift_std)
            else float(self.lag_drift_std),
            'drift_applied': bool(self.drift_applied),
            'accel_matrix': matrix(self.accel_matrix),
            'accel_matrix_std': matrix(self.accel_matrix_std),
            'gyro_matrix': matrix(self.gyro_matrix),
            'gyro_matrix_std': matrix(self.gyro_matrix_std),
            'matrices_applied': bool(self.matrices_applied),
            'matrix_terms': list(self.matrix_terms),
            'significance_f': None if not math.isfinite(self.significance_f)
            else float(self.significance_f),
            'accel_scale_from_gravity': None if not math.isfinite(self.accel_scale_from_gravity)
            else float(self.accel_scale_from_gravity),
            'unobservable': list(self.unobservable),
        }

    @classmethod
    def from_dict(cls, data: dict) -> 'SensorTerms':
        """
        Read the ``to_dict`` form back (a calibration file's ``imu:`` section).

        Missing entries take the defaults (identity matrices, no lag); null numbers are NaN.

        Raises
        ------
        DataError
            If a matrix is not 3x3, or an applied matrix is not finite.

        """
        def number(key: str, default: float) -> float:
            value = data.get(key, default)
            return math.nan if value is None else float(value)

        def matrix(key: str, default: FloatArray) -> FloatArray:
            value = data.get(key)
            if value is None:
                return default
            array = np.array([[math.nan if x is None else x for x in row] for row in value],
                             dtype=float)
            if array.shape != (3, 3):
                raise DataError(f'imu.{key}: expected a 3x3 matrix, got shape {array.shape}')
            return array
        terms = cls(lag_offset_s=number('lag_offset_s', 0.0),
                    lag_drift=number('lag_drift', 0.0),
                    lag_drift_std=number('lag_drift_std', math.nan),
                    accel_matrix=matrix('accel_matrix', np.eye(3)),
                    accel_matrix_std=matrix('accel_matrix_std', np.full((3, 3), math.nan)),
                    gyro_matrix=matrix('gyro_matrix', np.eye(3)),
                    gyro_matrix_std=matrix('gyro_matrix_std', np.full((3, 3), math.nan)),
                    matrices_applied=bool(data.get('matrices_applied', False)),
                    matrix_terms=tuple(data.get('matrix_terms') or ()),
                    drift_applied=bool(data.get('drift_applied', False)),
                    significance_f=number('significance_f', math.nan),
                    accel_scale_from_gravity=number('accel_scale_from_gravity', math.nan),
                    unobservable=tuple(data.get('unobservable') or ()))
        if terms.matrices_applied and not (np.isfinite(terms.accel_matrix).all()
                                           and np.isfinite(terms.gyro_matrix).all()):
            raise DataError('imu: matrices_applied is true but a matrix is not finite')
        return terms


def apply_sensor_terms(recording: Recording, terms: SensorTerms) -> Recording:
    """
    Return the recording as an ideal IMU on the encoder clock would have given it.

    Encoder stamps move by the lag line (so the engine's own lag estimate is left with a
    constant remainder), and gyro and accelerometer samples go through the inverse matrices
    (biases stay: the engine estimates them per joint).

    Parameters
    ----------
    recording : Recording
        Raw recording.
    terms : SensorTerms
        Estimated terms.

    Returns
    -------
    Recording
        A corrected copy (the input itself when nothing applies).

    """
    if not terms.changes_recording:
        return recording
    joint_stamps = recording.joint_stamp_ns
    if terms.drift_applied:
        # Only the drift: the engine's constant-lag estimate takes the offset.
        since = (joint_stamps - recording.imu_stamp_ns[0]) * 1e-9
        joint_stamps = joint_stamps + np.round(terms.lag_drift * since * 1e9).astype(np.int64)
    gyro, accel = recording.gyro, recording.accel
    if terms.matrices_applied:
        gyro = gyro @ np.linalg.inv(terms.gyro_matrix).T
        accel = accel @ np.linalg.inv(terms.accel_matrix).T
    return Recording(imu_stamp_ns=recording.imu_stamp_ns, gyro=gyro, accel=accel,
                     joint_stamp_ns=joint_stamps, joint_names=recording.joint_names,
                     joint_positions=recording.joint_positions, imu_frame=recording.imu_frame)


# --------------------------------------------------------------------------------------------
# Lag line
# --------------------------------------------------------------------------------------------

def lag_line(prep, kernel: Kernel, max_lag_s: float, gyro_rest: FloatArray,
             estimate_lag) -> tuple[float, float, float, int]:
    """
    Offset and drift of the lag from one lag estimate per joint (its own windows).

    Parameters
    ----------
    prep : PreparedRecording
        The prepared recording.
    kernel : Kernel
        Modulating kernel.
    max_lag_s : float
        Search range of each per-joint lag [s].
    gyro_rest : numpy.ndarray, shape (3,)
        Gyro bias at rest [rad/s].
    estimate_lag : callable
        The engine's constant-lag estimator ``(prep, kernel, max_lag_s, gyro_bias) -> lag``.

    Returns
    -------
    offset : float
        Lag at time 0 [s].
    drift : float
        Lag per second [s/s] (0 with fewer than 3 joints).
    drift_std : float
        Its standard deviation (NaN with fewer than 3 joints).
    joints : int
        Joints with a lag estimate.

    """
    rows = []
    segmentation = prep.segmentation
    for joint in range(prep.columns.size):
        windows = segmentation.windows_of(joint)
        if not windows:
            continue
        own = replace(prep, segmentation=replace(segmentation, windows=windows))
        lag = estimate_lag(own, kernel, max_lag_s, gyro_rest)
        weight = sum(w.end_s - w.start_s for w in windows)
        centre = sum(0.5 * (w.start_s + w.end_s) * (w.end_s - w.start_s)
                     for w in windows) / weight
        rows.append((centre, lag, weight))
    if not rows:
        return 0.0, 0.0, math.nan, 0
    table = np.array(rows)
    if len(rows) < 3 or np.ptp(table[:, 0]) <= 0.0:
        return float(np.average(table[:, 1], weights=table[:, 2])), 0.0, math.nan, len(rows)
    root = np.sqrt(table[:, 2])
    design = np.stack([np.ones(len(rows)), table[:, 0]], axis=1) * root[:, None]
    target = table[:, 1] * root
    coef, *_ = np.linalg.lstsq(design, target, rcond=None)
    resid = target - design @ coef
    variance = float(resid @ resid) / max(len(rows) - 2, 1)
    cov = variance * np.linalg.inv(design.T @ design)
    return float(coef[0]), float(coef[1]), float(math.sqrt(max(cov[1, 1], 0.0))), len(rows)


#: F statistic above which an unapplied matrix estimate still earns a warning.
MATRIX_WARNING_F = 5.0
MATRIX_MOTION_ADVICE = ('arcs of 45 deg or more about horizontal axes, or holds of the IMU in '
                        'several orientations, make them observable')


def estimate_sensor_terms(prep: PreparedRecording, kernel: Kernel, max_lag_s: float,
                          still_tolerance_rad: float, gravity_magnitude: float,
                          gyro_rest: FloatArray, estimate_matrices: bool = True) -> SensorTerms:
    """
    Estimate the lag line and the accelerometer and gyro matrices of a prepared recording.

    Parameters
    ----------
    prep : PreparedRecording
        The prepared raw recording.
    kernel : Kernel
        Modulating kernel.
    max_lag_s : float
        Lag search range [s].
    still_tolerance_rad : float
        A window is "at home" when every other joint stands within this of home [rad].
    gravity_magnitude : float
        Local gravity [m/s^2] (the accelerometer's scale reference).
    gyro_rest : numpy.ndarray, shape (3,)
        Gyro bias at rest [rad/s].
    estimate_matrices : bool
        False: only the lag line (the IMU is calibrated already, ``imu_calibration``).

    Returns
    -------
    SensorTerms

    """
    notes = []
    offset, drift, drift_std, lag_joints = lag_line(
        prep, kernel, max_lag_s, gyro_rest, estimate_lag)
    duration = float(prep.imu_time[-1] - prep.imu_time[0])
    drift_applied = bool(lag_joints >= MIN_LAG_JOINTS and math.isfinite(drift_std)
                         and abs(drift) * duration > MIN_LAG_CHANGE_S
                         and abs(drift) > LAG_DRIFT_SIGMAS * drift_std
                         and abs(drift) <= MAX_LAG_DRIFT)
    if lag_joints < MIN_LAG_JOINTS:
        notes.append(f'lag drift (IMU clock rate): needs {MIN_LAG_JOINTS} or more joints moved '
                     f'at different times; move more joints, or the same joint early and late')
    elif abs(drift) > MAX_LAG_DRIFT:
        notes.append(f'lag drift: the per-joint lags change by {drift * 1e6:.0f} ppm, beyond '
                     f'any IMU clock ({MAX_LAG_DRIFT * 1e6:.0f} ppm): not applied; the lag '
                     f'varies for another reason (wireless link, buffering)')
    rest = prep.imu_rest
    terms = {'lag_offset_s': offset, 'lag_drift': drift if drift_applied else 0.0,
             'lag_drift_std': drift_std, 'drift_applied': drift_applied}
    if not estimate_matrices:
        return SensorTerms(**terms, unobservable=tuple(notes))
    if not prep.gravity_on or rest.sum() < 10:
        notes.append('accelerometer and gyro matrices: need gravity and a rest at home (the '
                     'local gravity magnitude is the scale reference)')
        return SensorTerms(**terms, unobservable=tuple(notes))

    def lag_at(t: FloatArray | float) -> FloatArray | float:
        return offset + (drift if drift_applied else 0.0) * t

    def shifted(prep_, column, times):
        return encoder_at(prep_, column, times - lag_at(times))

    min_length = kernel.length + 4 * kernel.stride
    home = prep.segmentation.home
    stats = []
    for joint in range(prep.columns.size):
        others = np.delete(np.arange(prep.columns.size), joint)
        ranges = []
        for window in prep.segmentation.windows_of(joint):
            if others.size and float(np.max(np.abs(window.others[others] - home[others]))) \
                    > still_tolerance_rad:
                continue
            centre = 0.5 * (window.start_s + window.end_s)
            ranges.extend(window_index_ranges(prep, window, float(lag_at(centre)), min_length))
        if ranges:
            found = free_joint_statistics(prep, joint, ranges, kernel, shifted)
            if found is not None:
                stats.append(found)
    gravity_guess = -np.median(prep.recording.accel[rest], axis=0)
    gravity_guess *= gravity_magnitude / max(float(np.linalg.norm(gravity_guess)), 1e-9)
    fit = fit_sensor_matrices(stats, gravity_guess, gravity_magnitude,
                              hold_magnitudes(prep, -gravity_guess,
                                              np.array([j.bias_time_s for j in stats]))) \
        if len(stats) >= MIN_MATRIX_JOINTS else None
    if fit is None:
        notes.append(f'accelerometer and gyro matrices: need {MIN_MATRIX_JOINTS} or more joints '
                     f'with non-coplanar axes, each moved alone from home')
        return SensorTerms(**terms, unobservable=tuple(notes))
    selected = fit['model']
    unapplied = fit['unapplied']
    if fit['hold_misfit'] > fit['hold_limit']:
        notes.append(f'accelerometer matrix: the fitted one misses the gravity magnitude at the '
                     f'holds away from home beyond their noise (chi-square '
                     f'{fit["hold_misfit"]:.1f}, limit {fit["hold_limit"]:.1f}), so it is not '
                     f'applied; the arcs turn in a way a rigid arm does not (a joint giving '
                     f'under gravity)')
        unapplied = tuple(t for t in unapplied if t != 'accelerometer matrix')
    if unapplied:
        notes.append(f'{", ".join(unapplied)}: weakly observable from these arcs '
                     f'(F = {fit["significance_f"]:.1f} together, a step applied above '
                     f'{MATRIX_SIGNIFICANCE_F:g}); {MATRIX_MOTION_ADVICE}')
    applied = selected.parameters > 0
    return SensorTerms(**terms, accel_scale_from_gravity=fit['accel_scale'],
                       accel_matrix=fit['accel_matrix'], accel_matrix_std=fit['accel_matrix_std'],
                       gyro_matrix=fit['gyro_matrix'], gyro_matrix_std=fit['gyro_matrix_std'],
                       matrices_applied=applied, matrix_terms=selected.terms,
                       significance_f=fit['significance_f'], unobservable=tuple(notes))
