"""Calibration motion planning: single-joint arcs and the IMU pass, within joint limits."""

from screw_calib.core.planning.imu_pass import (
    DEFAULT_ORIENTATIONS, ImuPassPlan, MIN_ORIENTATIONS, MIN_SPREAD, orientation_spread,
    plan_imu_pass)
from screw_calib.core.planning.sequence import PlanSequence
from screw_calib.core.planning.trajectory import (
    ArcProtocol, CalibrationPlan, JointLimits, plan_calibration)

__all__ = [
    'ArcProtocol',
    'CalibrationPlan',
    'DEFAULT_ORIENTATIONS',
    'ImuPassPlan',
    'JointLimits',
    'MIN_ORIENTATIONS',
    'MIN_SPREAD',
    'orientation_spread',
    'plan_calibration',
    'plan_imu_pass',
    'PlanSequence',
]
