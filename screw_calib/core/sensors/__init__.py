"""IMU physics: the exact rigid-body gyro and specific-force signals of a tip IMU."""

from screw_calib.core.sensors.imu_model import ideal_imu, STANDARD_GRAVITY

__all__ = [
    'ideal_imu',
    'STANDARD_GRAVITY',
]
