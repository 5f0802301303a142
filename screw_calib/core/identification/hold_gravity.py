"""
Gravity's magnitude at the holds of a recording away from home, for the sensor-terms fit.

Arcs about one home turn gravity by their amplitude only, so the accelerometer matrix they
see is weak (``sensor_terms``). A hold in another orientation (a verification motion's poses)
adds one exact relation: the corrected specific force there has the local gravity's magnitude,
``|M_a^-1 (f - b)| = g``, whatever the kinematics. The bias ``b`` is that of the joint moved
nearest in time (the all-joint fit estimates one per joint); the home rest is left out (every
joint's own model holds its magnitude already).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from screw_calib.core.identification.imu_calibration import find_holds
from screw_calib.core.identification.prepare import PreparedRecording
from screw_calib.core.kinematics import FloatArray

#: Holds whose gravity direction is at least this far from home's are used [rad].
HOLD_MIN_ANGLE_RAD = math.radians(10.0)
#: Length of the pieces of a hold whose means give the spread of its mean [s].
HOLD_PIECE_S = 0.05
#: Smallest standard deviation of a hold's magnitude [m/s^2] (noise-free simulations).
HOLD_SIGMA_FLOOR = 1e-6


@dataclass(frozen=True)
class HoldMagnitudes:
    """
    Holds away from home: gravity's magnitude in more orientations.

    Attributes
    ----------
    accel : numpy.ndarray, shape (K, 3)
        Mean raw accelerometer output of each hold [m/s^2].
    sigma : numpy.ndarray, shape (K,)
        Standard deviation of each mean's magnitude [m/s^2].
    joint : numpy.ndarray of int, shape (K,)
        Index into ``joint_times`` of ``hold_magnitudes``: the joint whose accelerometer bias
        each hold shares (moved nearest in time).

    """

    accel: FloatArray
    sigma: FloatArray
    joint: np.ndarray


def hold_magnitudes(prep: PreparedRecording, home_accel: FloatArray,
                    joint_times: FloatArray) -> HoldMagnitudes | None:
    """
    Find the holds at least ``HOLD_MIN_ANGLE_RAD`` from home and the noise of their means.

    Parameters
    ----------
    prep : PreparedRecording
        The prepared raw recording.
    home_accel : numpy.ndarray, shape (3,)
        Accelerometer output at the home rest (its direction is used).
    joint_times : numpy.ndarray, shape (J,)
        Time each fitted joint's accelerometer bias stands for [s] (``prep.imu_time``).

    Returns
    -------
    HoldMagnitudes or None
        None when no such hold is found or ``joint_times`` is empty.

    """
    if joint_times.size == 0:
        return None
    home = home_accel / max(float(np.linalg.norm(home_accel)), 1e-12)
    accel, time = prep.recording.accel, prep.imu_time
    means, sigmas, centres = [], [], []
    for hold in find_holds(prep.recording):
        if float(hold.accel @ home) > math.cos(HOLD_MIN_ANGLE_RAD) * float(
                np.linalg.norm(hold.accel)):
            continue
        inside = np.flatnonzero(prep.valid & (time >= hold.start_s) & (time <= hold.end_s))
        pieces = [part for part in np.array_split(
            inside, max(2, int((hold.end_s - hold.start_s) / HOLD_PIECE_S))) if part.size]
        if len(pieces) < 2:
            continue
        # The spread of the pieces' magnitudes: white noise, the sensor filter and slow drift.
        magnitudes = np.linalg.norm([accel[part].mean(axis=0) for part in pieces], axis=1)
        means.append(hold.accel)
        sigmas.append(max(float(np.std(magnitudes, ddof=1)) / math.sqrt(len(pieces)),
                          HOLD_SIGMA_FLOOR))
        centres.append(0.5 * (hold.start_s + hold.end_s))
    if not means:
        return None
    return HoldMagnitudes(accel=np.stack(means), sigma=np.array(sigmas),
                          joint=np.argmin(np.abs(np.array(centres)[:, None]
                                                 - joint_times[None, :]), axis=1))
