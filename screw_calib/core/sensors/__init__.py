"""IMU physics: exact rigid-body gyro and specific-force signals of a tip IMU, and its errors."""

from screw_calib.core.sensors.imu_errors import (
    first_order_lowpass, FirstOrderLowpass, IMU_TERMS, ImuErrorModel, ImuErrorStream,
    SwitchableTerms)
from screw_calib.core.sensors.imu_model import ideal_imu

__all__ = [
    'first_order_lowpass',
    'FirstOrderLowpass',
    'ideal_imu',
    'IMU_TERMS',
    'ImuErrorModel',
    'ImuErrorStream',
    'SwitchableTerms',
]
