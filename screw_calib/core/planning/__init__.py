"""Calibration motion planning: single-joint arcs from rest to rest within joint limits."""

from screw_calib.core.planning.trajectory import (
    ArcProtocol, CalibrationPlan, JointLimits, plan_calibration)

__all__ = [
    'ArcProtocol',
    'CalibrationPlan',
    'JointLimits',
    'plan_calibration',
]
