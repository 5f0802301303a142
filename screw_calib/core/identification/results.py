"""What an identification returns: the result and the per-joint diagnostics."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Iterable, NamedTuple, Sequence

from screw_calib.core.errors import UsageError
from screw_calib.core.identification.order import OrderEvidence
from screw_calib.core.identification.segmentation import ArcInterval, SkippedInterval
from screw_calib.core.identification.verification import VerificationResult
from screw_calib.core.kinematics import ArmModel, FloatArray

#: Kinds of ``LabelledInterval``: a joint's single-joint window the fit used, an interval left
#: out, the IMU intrinsics pass, the verification moves.
INTERVAL_KINDS = ('window', 'excluded', 'imu_pass', 'verification')


class LabelledInterval(NamedTuple):
    """
    A labelled time interval of a recording (the report's timeline shades each one).

    Attributes
    ----------
    kind : str
        One of ``INTERVAL_KINDS``.
    label : str
        Short text shown with it (for ``'window'`` the joint's name).
    start_s, end_s : float
        Interval [s] on the result's time base (since ``start_stamp_ns``).

    """

    kind: str
    label: str
    start_s: float
    end_s: float


@dataclass(frozen=True)
class FitTrace:
    """
    One joint's filtered rows, measured and as the fitted model explains them.

    Attributes
    ----------
    time_s : numpy.ndarray, shape (K,)
        Time of each row's kernel centre [s] (result time base).
    gyro, gyro_model : numpy.ndarray, shape (K, 3)
        Filtered gyro and its model (encoder rate along the axis plus bias), IMU frame of the
        joint's windows [rad/s].
    accel, accel_model : numpy.ndarray, shape (K, 3)
        Filtered specific force and its model, same frame [m/s^2].
    body_axis : numpy.ndarray, shape (3,)
        Joint axis in that IMU frame.

    """

    time_s: FloatArray
    gyro: FloatArray
    gyro_model: FloatArray
    accel: FloatArray
    accel_model: FloatArray
    body_axis: FloatArray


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
    fit_trace : FitTrace or None
        The fit's rows (``IdentificationConfig.fit_traces``), else None.
    sag_kappa : float
        The joint's deflection per gravity torque of a 1 kg IMU load where it is significant
        (``arm_checks``) [rad/(N m) kg]; 0 otherwise.
    gyro_scale : float
        The gyro's turn per encoder turn about the axis, from the integrated gyro against the
        encoder angles, where it differs from 1 significantly (else 1): it divides the gyro
        rate in the lever-arm terms (the encoders are the scale reference).
    downweighted_rows, filtered_rows : int
        Filtered accelerometer rows of the point fit whose residual lay beyond the robust
        limit (``row_weights.ROBUST_ROW_LIMIT`` median row norms) and were down-weighted, and
        all its rows (0 and 0 for the thesis method).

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
    fit_trace: FitTrace | None = None
    sag_kappa: float = 0.0
    gyro_scale: float = 1.0
    downweighted_rows: int = 0
    filtered_rows: int = 0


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
        and ``accel_noise_rest`` [m/s^2] (sample to sample), ``gyro_noise_floor`` and
        ``accel_noise_floor`` (``noise_floor.rest_noise_floor``: the residual warnings'
        reference), mean ``accel_bias`` [m/s^2] and ``gyro_bias`` [rad/s] over the joints (IMU
        frame), ``rest_accel_magnitude`` [m/s^2].
    intervals : tuple of LabelledInterval
        Labelled intervals in time order: the joints' windows and the excluded intervals
        (``labelled_intervals``), plus any a caller adds with ``with_intervals`` (an IMU pass,
        the verification moves).
    order : OrderEvidence or None
        The chain order used, its source and confidence (None when not searched).
    verification : VerificationResult or None
        The model checked on the holds away from home and the multi-joint moves.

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
    intervals: tuple[LabelledInterval, ...] = ()
    order: OrderEvidence | None = None
    verification: VerificationResult | None = None

    def with_intervals(self, extra: Iterable[LabelledInterval]) -> 'IdentificationResult':
        """
        Return a copy with ``extra`` intervals added (kept in time order).

        Raises
        ------
        UsageError
            If an interval's kind is not in ``INTERVAL_KINDS`` or it ends before it starts.

        """
        added = tuple(LabelledInterval(*interval) for interval in extra)
        for interval in added:
            if interval.kind not in INTERVAL_KINDS:
                raise UsageError(f'interval kind: expected one of {INTERVAL_KINDS}, got '
                                 f'{interval.kind!r}')
            if not interval.end_s >= interval.start_s:
                raise UsageError(f'interval {interval.label!r}: end_s must be >= start_s, got '
                                 f'{interval.start_s} to {interval.end_s}')
        merged = sorted(self.intervals + added, key=lambda i: (i.start_s, i.end_s))
        return replace(self, intervals=tuple(merged))


def labelled_intervals(joints: Sequence[JointDiagnostics],
                       skipped: Iterable[SkippedInterval]) -> tuple[LabelledInterval, ...]:
    """
    Return the windows of every joint and the intervals left out, in time order.

    Parameters
    ----------
    joints : sequence of JointDiagnostics
        Their ``windows`` become ``'window'`` intervals labelled with the joint name.
    skipped : iterable of SkippedInterval
        Become ``'excluded'`` intervals labelled with their reason.

    """
    intervals = [LabelledInterval('window', joint.name, float(start), float(end))
                 for joint in joints for start, end in joint.windows]
    intervals += [LabelledInterval('excluded', s.reason, float(s.start_s), float(s.end_s))
                  for s in skipped]
    return tuple(sorted(intervals, key=lambda i: (i.start_s, i.end_s)))
