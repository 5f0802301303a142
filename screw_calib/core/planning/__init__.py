"""
Calibration motion planning within joint limits.

The IMU pass, single-joint arcs from rest to rest (``plan_calibration``), then the
verification motion: multi-joint moves through poses away from home with holds
(``plan_verification``); ``PlanSequence`` runs them back to back. ``plan_posed_arcs`` runs each
joint's arcs from a pose of its own, as a recording made elsewhere may hold.
"""

from screw_calib.core.planning.imu_pass import (
    DEFAULT_ORIENTATIONS, ImuPassPlan, MIN_ORIENTATIONS, MIN_SPREAD, orientation_spread,
    plan_imu_pass)
from screw_calib.core.planning.posed_arcs import plan_posed_arcs, PosedArcsPlan
from screw_calib.core.planning.sequence import PlanSequence
from screw_calib.core.planning.trajectory import (
    ArcProtocol, CalibrationPlan, JointLimits, plan_calibration)
from screw_calib.core.planning.verification import (
    plan_verification, VerificationPlan, VerificationProtocol)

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
    'plan_posed_arcs',
    'plan_verification',
    'PlanSequence',
    'PosedArcsPlan',
    'VerificationPlan',
    'VerificationProtocol',
]
