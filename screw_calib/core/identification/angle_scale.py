"""
A joint's gyro scale against its encoder, from angles rather than rates.

``fit.fit_axis`` regresses the filtered gyro on the filtered encoder rate; an encoder reported
at a low rate (12 Hz on the real ABB recordings) reaches the rows through its interpolation,
whose rate is smoothed at the starts and stops of the arcs, and the regression's ``scale`` is
attenuated (0.945-0.954 where the gyro turns 0.99 rad per robot radian). The angle through
which the gyro turns is free of that: integrated over a range, it ends where the encoder says,
however the encoder moved in between. The encoders are the scale reference: the gyro's turn
per encoder radian is the scale that divides the gyro rate in the lever-arm terms.

The integrated gyro noise is a random walk, and over a few arcs it leaves the estimate a few
1e-4 off (the simulator's BMI088-class noise): an ideal gyro's rate is better taken as it is.
``joint_gyro_scale`` keeps 1 unless the estimate differs from it by ``SCALE_SIGNIFICANCE``
standard deviations of that random walk (and ``MIN_SCALE_CHANGE``). The rate regression's
``scale`` keeps its own use: the check for encoders not in radians and the clip searches,
which compare rates.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from screw_calib.core.constants import S_PER_NS
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import Recording
from screw_calib.core.signals import cumulative_trapezoid

#: The angle scale is used when it differs from 1 by more than this many standard deviations
#: of its random-walk noise (a 1 in 15,000 chance for an ideal gyro) ...
SCALE_SIGNIFICANCE = 4.0
#: ... and by more than this: noise-free simulations at 100-200 Hz leave the trapezoid
#: integral up to a few 1e-4 off, and a consumer gyro's scale tolerance is 1-3 %.
MIN_SCALE_CHANGE = 1e-3


class AngleScale(NamedTuple):
    """Gyro radian per encoder radian and its standard deviation from the gyro white noise."""

    scale: float
    std: float


def gyro_angle_scale(recording: Recording, ranges: Sequence[tuple[int, int]],
                     positions: Sequence[FloatArray], axis: FloatArray, gyro_bias: FloatArray,
                     gyro_noise_variance: float) -> AngleScale:
    """
    Return the gyro's angle about ``axis`` per encoder radian over a joint's IMU ranges.

    Per range, the projected rate ``axis . (gyro - gyro_bias)`` integrated (trapezoid, on the
    recording's stamps) is regressed on the encoder position with the range's own offset and
    time slope (``[q, 1, t]`` per range, one shared ``q`` coefficient): the offset ties the
    integral to the encoder, the slope takes up the gyro bias the rate fit left. The standard
    deviation is the sandwich of the integrated white noise (``Cov(A_i, A_j) = sigma^2 dt^2
    min(i, j)`` within a range).

    Parameters
    ----------
    recording : Recording
        The prepared recording.
    ranges : sequence of (int, int)
        IMU index ranges ``[a, b)`` of the joint.
    positions : sequence of numpy.ndarray, shape (b - a,)
        Encoder position at the IMU samples of each range (lag applied) [rad].
    axis : numpy.ndarray, shape (3,)
        Unit axis in the IMU frame.
    gyro_bias : numpy.ndarray, shape (3,)
        Gyro bias [rad/s].
    gyro_noise_variance : float
        Gyro white-noise variance per sample [rad^2/s^2].

    Returns
    -------
    AngleScale
        1 for an ideal gyro and encoders in radians; NaN (both) when the encoder does not move
        in the ranges.

    """
    count = len(ranges)
    designs, targets, walks = [], [], []
    for k, ((a, b), q) in enumerate(zip(ranges, positions)):
        t = (recording.imu_stamp_ns[a:b] - recording.imu_stamp_ns[a]) * S_PER_NS
        rate = (recording.gyro[a:b] - gyro_bias) @ axis
        step = np.diff(t)
        angle = cumulative_trapezoid(rate, t)
        design = np.zeros((b - a, 1 + 2 * count))
        design[:, 0] = q - q[0]
        design[:, 1 + 2 * k] = 1.0
        design[:, 2 + 2 * k] = t
        designs.append(design)
        targets.append(angle)
        # min(i, j) = sum over k of [k <= i][k <= j]: the walk's gram from reverse sums.
        tails = np.cumsum(design[:0:-1], axis=0) * step[::-1, None]
        walks.append(tails.T @ tails)
    design = np.concatenate(designs)
    solution, _, rank, _ = np.linalg.lstsq(design, np.concatenate(targets), rcond=None)
    if rank < design.shape[1]:
        return AngleScale(float('nan'), float('nan'))
    inverse = np.linalg.inv(design.T @ design)
    variance = gyro_noise_variance * float((inverse @ sum(walks) @ inverse)[0, 0])
    return AngleScale(float(solution[0]), float(np.sqrt(max(variance, 0.0))))


def joint_gyro_scale(estimate: AngleScale) -> float:
    """Return the scale the lever-arm terms use: the estimate where it is significant, else 1."""
    if not np.isfinite(estimate.scale) or estimate.scale <= 0.0:
        return 1.0
    if abs(estimate.scale - 1.0) <= max(SCALE_SIGNIFICANCE * estimate.std, MIN_SCALE_CHANGE):
        return 1.0
    return estimate.scale
