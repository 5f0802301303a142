"""Per-joint quality: observability, the motion-excited vibration test, and the joint warnings."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from screw_calib.core.errors import DataError, ObservabilityError
from screw_calib.core.identification.config import IdentificationConfig
from screw_calib.core.identification.fit import JointFit
from screw_calib.core.identification.prepare import PreparedRecording
from screw_calib.core.identification.row_weights import ROBUST_ROW_LIMIT
from screw_calib.core.identification.segmentation import ArcInterval, JointWindow
from screw_calib.core.identification.sensor_terms import (
    MATRIX_MOTION_ADVICE, MATRIX_WARNING_F, SensorTerms)
from screw_calib.core.signals import savgol_coeffs

#: Lever arm below which the point is flagged as poorly observable [m].
SMALL_LEVER_ARM_M = 0.02
#: Fewest arcs per joint without a warning.
MIN_ARCS = 3
#: Deviation of the gyro's turn per encoder radian from 1 that warns (``JointFit.gyro_scale``),
#: and of the rate regression's ``|w_raw|`` that is an error (``JointFit.scale``).
SCALE_WARN = 0.02
SCALE_ERROR = 0.2
#: Deviation of the accelerometer's gravity magnitude from ``gravity_magnitude`` that warns.
ACCEL_SCALE_WARN = 0.01
#: Share of the point fit's filtered rows down-weighted (``row_weights.ROBUST_ROW_LIMIT``)
#: above which a joint warns: white noise down-weights none, the real ABB recordings on their
#: stamps as received 0-4.9 % (0-5 % on the sample clock), the simulated hobby profile (gear
#: play, a 100 Hz position loop) up to 12.5 %.
DOWNWEIGHTED_SHARE_WARN = 0.05
#: The down-weighted rows warn too when one plain solve would put the point this many of its
#: 1-sigma away, and at least ``PLAIN_SHIFT_MIN_M`` (the 150 mm/s MPU6050 of the real
#: recordings on its stamps as received: 4.9 % of its rows, a plain solve 150 mm off its y
#: point).
PLAIN_SHIFT_SIGMA = 3.0
PLAIN_SHIFT_MIN_M = 1e-3
#: Residual / rest-noise-floor ratio (``noise_floor.rest_noise_floor``) above which a joint's
#: accelerometer or gyro misfit is flagged: simulated Ranger recordings on a rigid mount read
#: 0.8-1.3 (ideal, industrial and consumer profiles, internal low-pass included, seed 0; none
#: of seeds 0-4 reaches 4), a 5 Hz wobble of 0.3 m/s^2 RMS 33-35, a 125 Hz position loop 5.5-18.
RIGIDITY_RATIO = 4.0
#: High-frequency accelerometer RMS in motion / at rest above which motion-excited vibration
#: is flagged (when ``check_vibration`` found no steady accelerometer tone).
VIBRATION_RATIO = 2.0
#: The vibration test looks at motion faster than this fraction of the joint's peak rate.
VIBRATION_SPEED_FRACTION = 0.5
#: Smallest rest-phase high-frequency accelerometer RMS assumed by that test [m/s^2].
VIBRATION_FLOOR = 0.01


def arc_sweep(windows: Sequence[JointWindow]) -> tuple[tuple[ArcInterval, ...], float]:
    """Return the arcs of ``windows`` and the largest sweep among them [rad] (0 without arcs)."""
    arcs = tuple(a for w in windows for a in w.arcs)
    sweep = max((a.sweep_rad for a in arcs), default=0.0)
    return arcs, sweep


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
        _, sweep = arc_sweep(windows)
        if sweep < config.min_sweep_rad / 5.0:
            raise ObservabilityError(
                f'joint {name!r}: arcs too small to observe (largest sweep '
                f'{math.degrees(sweep):.3f} deg, expected at least '
                f'{math.degrees(config.min_sweep_rad):.1f} deg)')


def vibration_ratio(prep: PreparedRecording, joint: int,
                    ranges: Sequence[tuple[int, int]]) -> float:
    """
    RMS of the accelerometer above ~15 Hz while the joint moves fast, over the same at rest.

    The high-pass is the residual of a local cubic fit over ~51 ms (the same span in seconds at
    every IMU rate). A smooth arc is not free of content there: every start, stop and hold of a
    minimum-jerk arc is a step in jerk, whose high-pass residual grows as ``1 / period^3``
    (0.1-0.5 m/s^2 for 0.5 s arcs of 15 deg at 0.3 m lever arms). Against white noise of
    ``density * sqrt(rate / 2)`` per sample that content lies below the white noise at 1 kHz
    and above it at 200 Hz. Those steps happen where the joint is slow, so the moving side uses
    only the samples where the joint turns faster than ``VIBRATION_SPEED_FRACTION`` of its
    peak rate (gyro speed, bias removed): there the arc is smooth (ratio ~1 for white noise at
    any rate), while a mount that rings or motors that shake with the speed are seen in full.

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


def joint_warnings(name: str, fit: JointFit, vibration: float, arcs: Sequence[ArcInterval],
                   sweep: float, config: IdentificationConfig, gyro_noise: float,
                   accel_noise: float, tone_reported: bool = False) -> list[str]:
    """
    Observability and data-quality warnings of one joint.

    ``vibration`` is the joint's ``vibration_ratio``. ``gyro_noise`` [rad/s] and
    ``accel_noise`` [m/s^2] are the white-noise levels per sample the residuals are compared
    with (``noise_floor.rest_noise_floor``: what the fit's band holds at rest, which a
    sample-to-sample difference underestimates behind an IMU's internal low-pass).
    ``tone_reported``: ``check_vibration`` already warned about a steady accelerometer tone,
    so the motion-excited vibration test stays quiet (one warning per cause).

    Raises
    ------
    DataError
        If the encoder scale is off 1 by more than ``SCALE_ERROR`` (encoders not in radians).

    """
    out = []
    if abs(fit.scale - 1.0) > SCALE_ERROR:
        raise DataError(
            f'joint {name!r} encoder scale: the gyro turns {fit.scale:.4g} rad per encoder unit '
            f'about '
            f'the axis (expected 1: encoder positions in radians). Degrees would give 0.01745')
    if abs(fit.gyro_scale - 1.0) > SCALE_WARN:
        out.append(f'the gyro turns {fit.gyro_scale:.4f} rad per encoder radian (expected 1): '
                   f'encoder scale, gear ratio or gyro scale error (the lever arm is fitted '
                   f'with the encoder as the reference)')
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
    point_sigma_m = math.sqrt(max(float(np.trace(fit.point_cov)), 0.0))
    shifted = fit.plain_point_shift_m > max(PLAIN_SHIFT_SIGMA * point_sigma_m, PLAIN_SHIFT_MIN_M)
    if fit.filtered_rows and fit.downweighted_rows and (
            shifted or fit.downweighted_rows > DOWNWEIGHTED_SHARE_WARN * fit.filtered_rows):
        out.append(f'{fit.downweighted_rows} of {fit.filtered_rows} filtered accelerometer rows '
                   f'({100.0 * fit.downweighted_rows / fit.filtered_rows:.0f} %) lie beyond '
                   f'{ROBUST_ROW_LIMIT:g} median residuals and were down-weighted in the point '
                   f'fit: bursts the rigid-body model does not explain, often at the starts and '
                   f'stops of the arcs (a mount that rings or slips, gear play, an encoder that '
                   f'lags the motion); the point rests on the rest of the rows (with them it '
                   f'would move {1e3 * fit.plain_point_shift_m:.1f} mm, '
                   f'{fit.plain_point_shift_m / max(point_sigma_m, 1e-12):.0f} x its 1-sigma)')
    if vibration > VIBRATION_RATIO and not tone_reported:
        out.append(f'motion-excited vibration: accelerometer content above 15 Hz is '
                   f'{vibration:.1f} x higher while this joint moves fast than at '
                   f'rest, with no steady tone: its motor or gears shake the IMU, or the mount '
                   f'rings when the joint moves (check the mount and the drive)')
    if math.isfinite(gyro_noise) and gyro_noise > 0:
        ratio = fit.gyro_residual_rms / gyro_noise
        if ratio > RIGIDITY_RATIO:
            out.append(f'gyro residual {fit.gyro_residual_rms:.4g} rad/s is {ratio:.1f} x the '
                       f'rest noise: the IMU turns in a way the encoder does not explain')
    return out


def sensor_warnings(terms: SensorTerms, gravity_on: bool) -> list[str]:
    """Warnings about the IMU terms: a scale off the gravity reference, weak observability."""
    out = []
    scale = terms.accel_scale_from_gravity
    if gravity_on and math.isfinite(scale) and abs(scale - 1.0) > ACCEL_SCALE_WARN:
        out.append(f'the accelerometer measures gravity {scale:.4f} x gravity_magnitude: '
                   f'accelerometer scale error (corrected only where the matrices are '
                   f'applied), or set gravity_magnitude to the local value')
    if terms.significance_f > MATRIX_WARNING_F:
        applied = ', '.join(terms.matrix_terms) or 'none'
        out.append(f'IMU distortion (scale, cross-axis, triad misalignment) beyond the terms '
                   f'applied ({applied}) is visible (F = {terms.significance_f:.1f}) but too '
                   f'weakly observable to correct: {MATRIX_MOTION_ADVICE}')
    return out
