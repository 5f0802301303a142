"""
The joint angle the point fit's gravity terms read: the encoder's, with the gyro's fast detail.

The encoder is read at the IMU times through a cubic spline of its reports
(``prepare.encoder_at``). Reports at 13 Hz (a robot controller's position feed) leave the
spline unable to follow a speed-up or a slow-down between them, and the point fit turns
gravity, 40-50 times the lever-arm signal at such arcs, by that angle error. The gyro sees
every turn at the IMU rate, but its integral drifts and carries its scale.

``fused_angle`` is a complementary filter: below a corner of ``FUSION_ENCODER_PERIODS``
encoder periods the angle is the encoder's (its level, its scale and any drift of the
integral), above it the gyro's. With encoders at the IMU rate the corner falls below one IMU
step and the angle is the encoder's to round-off.
"""

from __future__ import annotations

import numpy as np

from screw_calib.core.kinematics import FloatArray
from screw_calib.core.signals import cumulative_trapezoid

#: Length of each of the two moving averages of the low-pass, in encoder report periods: the
#: spline follows the joint over four reports; the gyro supplies what changes faster.
FUSION_ENCODER_PERIODS = 4.0


def fusion_samples(encoder_period_s: float, imu_period_s: float) -> int:
    """
    Return the moving-average length of ``fused_angle`` in IMU samples (1: the encoder alone).

    Parameters
    ----------
    encoder_period_s : float
        Median interval of the encoder reports [s].
    imu_period_s : float
        IMU sample interval [s].

    """
    if not imu_period_s > 0.0 or not encoder_period_s > 0.0:
        return 1
    return max(int(round(FUSION_ENCODER_PERIODS * encoder_period_s / imu_period_s)), 1)


def fused_angle(rate: FloatArray, times: FloatArray, positions: FloatArray,
                samples: int) -> FloatArray:
    """
    Return the joint angle with the encoder's slow part and the integrated gyro's fast part.

    ``angle = integral(rate) - L(integral(rate) - positions)``, ``L`` two moving averages of
    ``samples`` IMU samples each (mirrored at the ends).

    Parameters
    ----------
    rate : numpy.ndarray, shape (K,)
        Joint rate from the gyro (bias removed, over the gyro's scale) [rad/s].
    times : numpy.ndarray, shape (K,)
        IMU sample times [s].
    positions : numpy.ndarray, shape (K,)
        Encoder angle at the same times [rad].
    samples : int
        Moving-average length (``fusion_samples``); 1 returns ``positions``.

    Returns
    -------
    numpy.ndarray, shape (K,)
        The fused angle [rad].

    """
    positions = np.asarray(positions, dtype=np.float64)
    if samples <= 1 or positions.size < 2:
        return positions
    samples = min(samples, positions.size)
    integral = cumulative_trapezoid(np.asarray(rate, dtype=np.float64),
                                    np.asarray(times, dtype=np.float64))
    difference = integral - positions
    pad = min(samples, positions.size - 1)
    low = np.pad(difference, pad, mode='reflect')
    box = np.full(samples, 1.0 / samples)
    for _ in range(2):
        low = np.convolve(low, box, mode='same')
    return integral - low[pad:pad + positions.size]
