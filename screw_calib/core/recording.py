"""In-memory form of a calibration recording, shared by the simulator, bag reader and engine."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from screw_calib.core.constants import S_PER_NS
from screw_calib.core.errors import DataError, ShapeError
from screw_calib.core.kinematics import FloatArray


def median_step_ns(stamp_ns: NDArray[np.int64]) -> float:
    """
    Median step between successive stamps of a stream.

    Parameters
    ----------
    stamp_ns : numpy.ndarray of int64, shape (M,)
        Stamps, increasing [ns].

    Returns
    -------
    float
        The median step [ns]; 0 for fewer than 2 stamps.

    """
    if stamp_ns.size < 2:
        return 0.0
    return float(np.median(np.diff(stamp_ns)))


def median_period_s(stamp_ns: NDArray[np.int64]) -> float:
    """Median sample interval [s] of stamps ``(M,)`` [ns] (``median_step_ns``); 0 below 2."""
    return median_step_ns(stamp_ns) * S_PER_NS


@dataclass(frozen=True)
class Recording:
    """
    IMU and joint-encoder samples on their own clocks.

    Attributes
    ----------
    imu_stamp_ns : numpy.ndarray of int64, shape (N,)
        IMU sample times [ns], strictly increasing.
    gyro : numpy.ndarray, shape (N, 3)
        Angular rate in the IMU frame [rad/s].
    accel : numpy.ndarray, shape (N, 3)
        Specific force in the IMU frame [m/s^2] (REP-145: +g upward at rest).
    joint_stamp_ns : numpy.ndarray of int64, shape (M,)
        Encoder sample times [ns], strictly increasing.
    joint_names : tuple of str
        Names of the columns of ``joint_positions``.
    joint_positions : numpy.ndarray, shape (M, n)
        Encoder positions [rad or m].
    imu_frame : str
        ``header.frame_id`` of the IMU messages ('' if unknown).

    """

    imu_stamp_ns: NDArray[np.int64]
    gyro: FloatArray
    accel: FloatArray
    joint_stamp_ns: NDArray[np.int64]
    joint_names: tuple[str, ...]
    joint_positions: FloatArray
    imu_frame: str = ''

    def __post_init__(self) -> None:
        """Check shapes; leave value checks (NaN, order) to ``validate``."""
        n_imu = np.shape(self.imu_stamp_ns)[0] if np.ndim(self.imu_stamp_ns) == 1 else -1
        if n_imu < 0:
            raise ShapeError('imu_stamp_ns: expected shape (N,), got '
                             f'{np.shape(self.imu_stamp_ns)}')
        for label in ('gyro', 'accel'):
            shape = np.shape(getattr(self, label))
            if shape != (n_imu, 3):
                raise ShapeError(f'{label}: expected shape ({n_imu}, 3), got {shape}')
        if np.ndim(self.joint_stamp_ns) != 1:
            raise ShapeError(
                f'joint_stamp_ns: expected shape (M,), got {np.shape(self.joint_stamp_ns)}')
        n_joint = np.shape(self.joint_stamp_ns)[0]
        names = tuple(self.joint_names)
        shape = np.shape(self.joint_positions)
        if shape != (n_joint, len(names)):
            raise ShapeError(
                f'joint_positions: expected shape ({n_joint}, {len(names)}), got {shape}')
        object.__setattr__(self, 'joint_names', names)
        object.__setattr__(self, 'imu_stamp_ns', np.asarray(self.imu_stamp_ns, dtype=np.int64))
        object.__setattr__(self, 'joint_stamp_ns',
                           np.asarray(self.joint_stamp_ns, dtype=np.int64))
        object.__setattr__(self, 'gyro', np.asarray(self.gyro, dtype=np.float64))
        object.__setattr__(self, 'accel', np.asarray(self.accel, dtype=np.float64))
        object.__setattr__(self, 'joint_positions',
                           np.asarray(self.joint_positions, dtype=np.float64))

    @property
    def imu_time(self) -> FloatArray:
        """IMU times [s] relative to the first IMU stamp, shape (N,)."""
        return (self.imu_stamp_ns - self.imu_stamp_ns[0]) * S_PER_NS

    def validate(self) -> None:
        """Raise ``DataError`` naming the first problem: too few samples, NaN/Inf, bad stamps."""
        if self.imu_stamp_ns.size < 2:
            raise DataError(f'imu: expected at least 2 samples, got {self.imu_stamp_ns.size}')
        if self.joint_stamp_ns.size < 2:
            raise DataError(
                f'joint_states: expected at least 2 samples, got {self.joint_stamp_ns.size}')
        for label in ('gyro', 'accel', 'joint_positions'):
            values = getattr(self, label)
            bad = ~np.isfinite(values)
            if bad.any():
                rows = np.flatnonzero(bad.any(axis=1))
                raise DataError(
                    f'{label}: expected finite samples, got {rows.size} with NaN/Inf '
                    f'(first at sample {rows[0]})')
        for label in ('imu_stamp_ns', 'joint_stamp_ns'):
            steps = np.diff(getattr(self, label))
            if (steps <= 0).any():
                first = int(np.flatnonzero(steps <= 0)[0])
                raise DataError(
                    f'{label}: expected strictly increasing stamps, got a step of '
                    f'{steps[first]} ns after sample {first}')
