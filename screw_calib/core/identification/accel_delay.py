"""
Accelerometer delay against the gyro: the two channels' internal filters delay them differently.

Sign: ``delay_s > 0`` means the accelerometer is late: its sample stamped ``t`` describes the
motion at gyro time ``t - delay_s``. The lag (``lag.estimate_lag``) aligns the encoders with
the gyro, so the gyro's own filter delay is part of the lag and only the difference is left.

Per joint, the filtered accelerometer is regressed on the rigid-body model with *free* 3-vector
coefficients (tangential ``h' * qdot``, centripetal ``h * qdot^2``, bias, its drift, and the
gravity rotation ``h * cos dq``, ``h * sin dq``; ``qdot`` from the gyro, ``dq`` from the
encoders): exact for any accelerometer matrix, lever arm and gravity. Shifting the
accelerometer by ``d`` changes its filtered rows by ``d (-h' * f)`` to first order, so the
shift that minimises the residual is a scalar Gauss-Newton step on the projected rows,
repeated on the re-shifted samples. The joints' estimates are combined with their information;
the standard deviation is the larger of the formal one (white accelerometer noise with the
kernel's row correlation) and the one the joints' scatter shows.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from screw_calib.core.errors import DataError, ObservabilityError
from screw_calib.core.identification.fit import filter_ranges, fit_axis
from screw_calib.core.identification.prepare import PreparedRecording, window_index_ranges
from screw_calib.core.identification.segmentation import JointWindow
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import Recording
from screw_calib.core.signals import banded_gram, cumulative_trapezoid, filter_rows, Kernel

#: The delay is applied when it exceeds this many standard deviations ...
DELAY_SIGMAS = 3.0
#: ... and this much [s]: below it the point moves by far less than its own uncertainty.
MIN_APPLIED_DELAY_S = 2e-4
#: Largest delay a pair of internal filters gives [s]: beyond it the accelerometer and gyro
#: streams are not one sensor's and the estimate is not applied.
MAX_DELAY_S = 0.05
#: Joints with an estimate needed. The joints' scatter is the check that they measure one
#: sensor delay and not each its own timing error; with 3 joints it has 2 degrees of freedom,
#: too few (the real recordings in shared/: 3 joints give -1 to -9 ms that make their lines
#: worse when removed).
MIN_DELAY_JOINTS = 4
#: Largest scatter of the joints' estimates about their mean (chi-square per degree of
#: freedom) at which they are taken to measure one delay.
MAX_SCATTER = 10.0
#: Gauss-Newton steps on the re-shifted samples (each step is one filtering of the ranges).
ITERATIONS = 3
#: Step below which the iteration stops [s].
CONVERGED_S = 1e-6
#: What makes the delay observable when it is not.
DELAY_MOTION_ADVICE = (f'fast arcs (joint accelerations of several rad/s^2) on '
                       f'{MIN_DELAY_JOINTS} or more joints make it observable')


@dataclass(frozen=True)
class AccelDelay:
    """
    Accelerometer delay against the gyro, estimated from one recording.

    Attributes
    ----------
    delay_s : float
        Accelerometer samples late against the gyro's by this much [s] (NaN: not estimated).
    delay_std_s : float
        Its standard deviation [s] (NaN: not estimated).
    applied : bool
        Whether the accelerometer was moved by ``delay_s`` before the fit.
    joints : int
        Joints with an estimate.
    note : str
        Why it is not observable or not applied ('' when applied or insignificant).

    """

    delay_s: float = math.nan
    delay_std_s: float = math.nan
    applied: bool = False
    joints: int = 0
    note: str = ''

    def to_dict(self) -> dict:
        """Return the ``imu:`` section's entries (delay, its std, whether applied)."""
        def number(value: float) -> float | None:
            return float(value) if math.isfinite(value) else None
        return {'accel_delay_s': number(self.delay_s),
                'accel_delay_std_s': number(self.delay_std_s),
                'accel_delay_applied': bool(self.applied)}

    @classmethod
    def from_dict(cls, section: dict) -> 'AccelDelay':
        """
        Read the entries of an ``imu:`` section back (missing: not estimated).

        Raises
        ------
        DataError
            If ``accel_delay_applied`` is true but ``accel_delay_s`` is not a finite number.

        """
        value = section.get('accel_delay_s')
        std = section.get('accel_delay_std_s')
        delay = cls(delay_s=math.nan if value is None else float(value),
                    delay_std_s=math.nan if std is None else float(std),
                    applied=bool(section.get('accel_delay_applied', False)))
        if delay.applied and not math.isfinite(delay.delay_s):
            raise DataError(f'imu.accel_delay_s: expected a finite number when '
                            f'accel_delay_applied is true, got {value!r}')
        return delay


def shift_accelerometer(recording: Recording, delay_s: float) -> Recording:
    """
    Remove an accelerometer delay ``delay_s`` against the gyro.

    The delay is taken as the group delay of a first-order low-pass (time constant
    ``delay_s``) the accelerometer has beyond the gyro's, and removed with its inverse,
    ``f = y + delay_s dy/dt``: exact for a first-order filter, where a pure time shift leaves
    the filter's second-order error on every change of the joint acceleration. The derivative
    is a central difference over ``+-w``, ``w = max(|delay_s|, median sample interval)``, so
    the correction adds little sample noise. A negative delay (a gyro filtered more) gets the
    same operator: the gyro's extra filter to first order.

    Parameters
    ----------
    recording : Recording
        Recording with the accelerometer late by ``delay_s`` [s].
    delay_s : float
        Accelerometer delay against the gyro [s].

    Returns
    -------
    Recording
        A copy with the corrected accelerometer (the input itself when ``delay_s`` is 0).

    """
    if delay_s == 0.0:
        return recording
    t = recording.imu_time
    half = max(abs(delay_s), float(np.median(np.diff(t))) if t.size > 1 else 0.0)
    accel = recording.accel
    # One-sided at the ends: a window cut from a stream has no samples beyond its own.
    later, earlier = np.minimum(t + half, t[-1]), np.maximum(t - half, t[0])
    span = np.maximum(later - earlier, 1e-12)[:, None]
    slope = np.stack([np.interp(later, t, accel[:, c]) - np.interp(earlier, t, accel[:, c])
                      for c in range(3)], axis=1) / span
    return Recording(imu_stamp_ns=recording.imu_stamp_ns, gyro=recording.gyro,
                     accel=accel + delay_s * slope, joint_stamp_ns=recording.joint_stamp_ns,
                     joint_names=recording.joint_names,
                     joint_positions=recording.joint_positions, imu_frame=recording.imu_frame)


@dataclass
class _JointRegression:
    """One joint's filtered ranges, with the free-coefficient regressors' orthonormal basis."""

    ranges: list[tuple[int, int]]
    rows: list[int]
    basis: FloatArray        # (R, p): orthonormal columns spanning the regressors


def _gyro_angle(rate: FloatArray, positions: FloatArray, dt_s: float) -> FloatArray:
    """
    Return the joint angle on the gyro's time base: its rate integrated, tied to the encoders.

    The integral starts at the first encoder position and a ramp in time makes it end at the
    last, so neither the gyro bias left nor a slow encoder's interpolation between its reports
    (the timing the delay is measured against) reaches the gravity terms.
    """
    angle = cumulative_trapezoid(rate, dx=dt_s)
    ramp = np.linspace(0.0, 1.0, rate.size)
    return positions[0] + angle + ramp * (positions[-1] - positions[0] - angle[-1])


def _joint_regression(prep: PreparedRecording, joint: int, ranges: list[tuple[int, int]],
                      kernel: Kernel, lag_s: float) -> _JointRegression | None:
    """Regressors of the free-coefficient accelerometer model of one joint (None: singular)."""
    pieces = filter_ranges(prep, joint, ranges, kernel, lag_s)
    try:
        axis_fit = fit_axis(pieces, kernel, prep.names[joint])
    except ObservabilityError:
        return None
    h, h1, stride = kernel.weights, kernel.first_derivative, kernel.stride
    gyro = prep.recording.gyro
    home = float(prep.segmentation.home[joint])
    middle = 0.5 * (prep.imu_time[ranges[0][0]] + prep.imu_time[ranges[-1][1] - 1])
    columns, rows = [], []
    for piece in pieces:
        a, b = piece.start, piece.end
        qd = (gyro[a:b] - axis_fit.gyro_bias) @ axis_fit.axis
        dq = _gyro_angle(qd, piece.positions, prep.dt_s) - home
        columns.append(np.stack([filter_rows(qd, -h1, stride), filter_rows(qd * qd, h, stride),
                                 np.ones(piece.rate.size), filter_rows(np.cos(dq), h, stride),
                                 filter_rows(np.sin(dq), h, stride),
                                 filter_rows(prep.imu_time[a:b] - middle, h, stride)], axis=1))
        rows.append(piece.rate.size)
    design = np.concatenate(columns)
    basis, upper = np.linalg.qr(design)
    diagonal = np.abs(np.diag(upper))
    if diagonal.size == 0 or diagonal.min() < 1e-9 * diagonal.max():
        return None
    return _JointRegression(ranges=list(ranges), rows=rows, basis=basis)


def _filtered_accel(prep: PreparedRecording, regression: _JointRegression, kernel: Kernel,
                    shift_s: float) -> tuple[FloatArray, FloatArray]:
    """``h * f`` and ``-h' * f`` of the accelerometer shifted by ``shift_s``, rows (R, 3)."""
    t, accel = prep.imu_time, prep.recording.accel
    pad = int(math.ceil(abs(shift_s) / prep.dt_s)) + 2
    values, slopes = [], []
    for a, b in regression.ranges:
        lo, hi = max(a - pad, 0), min(b + pad, t.size)
        samples = np.stack([np.interp(t[a:b] + shift_s, t[lo:hi], accel[lo:hi, c])
                            for c in range(3)], axis=1)
        values.append(filter_rows(samples, kernel.weights, kernel.stride))
        slopes.append(filter_rows(samples, -kernel.first_derivative, kernel.stride))
    return np.concatenate(values), np.concatenate(slopes)


def _joint_delay(prep: PreparedRecording, regression: _JointRegression,
                 kernel: Kernel) -> tuple[float, float] | None:
    """Return a joint's delay [s] and its formal variance [s^2] (None: no motion)."""
    basis = regression.basis
    delay = 0.0
    information = 0.0
    for _ in range(ITERATIONS):
        values, slopes = _filtered_accel(prep, regression, kernel, delay)
        resid = values - basis @ (basis.T @ values)
        direction = slopes - basis @ (basis.T @ slopes)
        information = float(np.sum(direction * direction))
        if not information > 0.0:
            return None
        step = -float(np.sum(direction * resid)) / information
        delay += step
        if abs(delay) > MAX_DELAY_S or abs(step) < CONVERGED_S:
            break
    rho0 = float(kernel.autocorrelation[0])
    dof = max(resid.size - 3 * basis.shape[1] - 1, 1)
    white = float(np.sum(resid * resid)) / dof / rho0
    # Row correlation of filtered white noise, piece by piece.
    middle, start = 0.0, 0
    for count in regression.rows:
        block = direction[start:start + count][:, :, None]
        middle += float(banded_gram(block, kernel)[0, 0])
        start += count
    return delay, white * middle / information ** 2


def estimate_accel_delay(prep: PreparedRecording, kernel: Kernel, lag_s: float,
                         windows: Sequence[Sequence[JointWindow]]) -> AccelDelay:
    """
    Estimate the accelerometer delay against the gyro from every joint's windows.

    Parameters
    ----------
    prep : PreparedRecording
        The prepared recording (sensor terms applied).
    kernel : Kernel
        Modulating kernel.
    lag_s : float
        IMU lag against the encoders [s] (``lag.estimate_lag``).
    windows : sequence of sequences of JointWindow
        Per chain joint, the windows its fit uses (the other joints standing still in all).

    Returns
    -------
    AccelDelay
        Applied when ``|delay| > DELAY_SIGMAS`` standard deviations, ``> MIN_APPLIED_DELAY_S``
        and ``<= MAX_DELAY_S``, from ``MIN_DELAY_JOINTS`` or more joints that agree (chi-square
        per degree of freedom at most ``MAX_SCATTER``); with gravity off as well (the dynamic
        terms carry it). ``note`` says why when it is not observable or not applied.

    """
    min_length = kernel.length + 4 * kernel.stride
    estimates = []
    for joint, own in enumerate(windows):
        ranges = [r for w in own for r in window_index_ranges(prep, w, lag_s, min_length)]
        if not ranges:
            continue
        regression = _joint_regression(prep, joint, ranges, kernel, lag_s)
        found = None if regression is None else _joint_delay(prep, regression, kernel)
        if found is not None and math.isfinite(found[0]) and found[1] > 0.0:
            estimates.append(found)
    if len(estimates) < MIN_DELAY_JOINTS:
        return AccelDelay(joints=len(estimates), note=(
            f'accelerometer delay against the gyro: needs {MIN_DELAY_JOINTS} or more joints '
            f'moved alone with arcs long enough for the kernel ({len(estimates)} here); '
            f'{DELAY_MOTION_ADVICE}'))
    delays = np.array([d for d, _ in estimates])
    weights = 1.0 / np.array([v for _, v in estimates])
    delay = float(delays @ weights / weights.sum())
    formal = 1.0 / float(weights.sum())
    # Scatter beyond the formal variances (unmodelled motion) widens the uncertainty.
    birge = float(weights @ (delays - delay) ** 2) / (delays.size - 1)
    std = math.sqrt(formal * max(birge, 1.0))
    joints = int(delays.size)
    if birge > MAX_SCATTER:
        return AccelDelay(delay, std, False, joints, (
            f'accelerometer delay against the gyro: the joints disagree '
            f'({np.min(delays) * 1e3:.1f} to {np.max(delays) * 1e3:.1f} ms, chi-square per '
            f'degree of freedom {birge:.0f}, agreement below {MAX_SCATTER:g}): not applied; '
            f'the accelerometer does not follow the rigid-body model of the arcs (clipping, a '
            f'loose mount, vibration)'))
    if abs(delay) > MAX_DELAY_S:
        return AccelDelay(delay, std, False, joints, (
            f'accelerometer delay against the gyro: {delay * 1e3:.1f} ms is beyond any pair of '
            f'internal filters ({MAX_DELAY_S * 1e3:.0f} ms): not applied; check that the '
            f'accelerometer and gyro stamps come from one clock'))
    if std > MIN_APPLIED_DELAY_S and abs(delay) <= DELAY_SIGMAS * std:
        return AccelDelay(delay, std, False, joints, (
            f'accelerometer delay against the gyro: weakly observable ({delay * 1e3:.2f} '
            f'+- {std * 1e3:.2f} ms, applied beyond {DELAY_SIGMAS:g} sigma); '
            f'{DELAY_MOTION_ADVICE}'))
    applied = abs(delay) > max(DELAY_SIGMAS * std, MIN_APPLIED_DELAY_S)
    return AccelDelay(delay, std, applied, joints)
