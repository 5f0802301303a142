"""Settings of the identification (``IdentificationConfig``) and the progress callback."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable

import numpy as np

from screw_calib.core.constants import GRAVITY_MODES, STANDARD_GRAVITY
from screw_calib.core.errors import DataError

#: Estimators: this package's (``'screw'``) and the published recipe (``'thesis'``).
METHODS = ('screw', 'thesis')

#: Called with the completed fraction in [0, 1], or None for no progress reports.
ProgressCallback = Callable[[float], None] | None


def report_progress(progress: ProgressCallback, fraction: float) -> None:
    """Call ``progress`` (if any) with ``fraction`` clipped to [0, 1]."""
    if progress is not None:
        progress(float(min(max(fraction, 0.0), 1.0)))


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
    estimate_accel_delay : bool
        With ``estimate_sensor_terms``: estimate the accelerometer's delay against the gyro
        (``core.identification.accel_delay``) and remove it when significant.
    fit_traces : bool
        Keep each joint's filtered measured and modelled signals (``JointDiagnostics.
        fit_trace``, for plots) and the verification's (``VerificationResult.trace``); off by
        default, they cost memory.
    imu_pass : bool
        Look for an IMU pass (holds in spread orientations, ``imu_calibration``) in the
        recording; when found, the IMU is calibrated from it and the screws are fitted on the
        corrected rest of the recording.
    imu_calibration : ImuCalibration or None
        An earlier IMU calibration to apply instead (no pass is looked for, no matrices are
        estimated).
    discover_order : bool
        Find the chain order from the data (``core.identification.order``) where the
        recording holds motion that reveals it. Without ``joint_order`` the order found is
        used; with it, a contradiction is a warning and the given order is kept.

    """

    gravity: str = 'auto'
    method: str = 'screw'
    kernel_width_s: float = 0.2
    estimate_lag: bool = True
    max_lag_s: float = 0.5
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
    estimate_accel_delay: bool = True
    fit_traces: bool = False
    imu_pass: bool = True
    imu_calibration: object | None = None
    discover_order: bool = True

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
        for label in ('estimate_lag', 'estimate_sensor_terms', 'estimate_accel_delay',
                      'fit_traces', 'imu_pass', 'discover_order'):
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
