"""Simulated calibration recordings: arm, servo, IMU and encoders."""

from screw_calib.core.simulation.alignment import (
    align_lines, aligned_tip_rms_error_mm, best_rotation, line_invariants, LineAlignment)
from screw_calib.core.simulation.arm_errors import (
    ARM_TERMS, ArmErrorModel, backlash_offsets, gravity_torques)
from screw_calib.core.simulation.joint_tracker import SecondOrderJointTracker
from screw_calib.core.simulation.profiles import (
    ARM_TERM_MAGNITUDES, PROFILE_NAMES, sensor_profile, SensorProfile)
from screw_calib.core.simulation.simulate import (
    ImuNoiseProfile, quantise, simulate_recording, SimulationConfig, TRACKER_RATE_HZ)

__all__ = [
    'align_lines',
    'aligned_tip_rms_error_mm',
    'ARM_TERM_MAGNITUDES',
    'ARM_TERMS',
    'ArmErrorModel',
    'backlash_offsets',
    'best_rotation',
    'line_invariants',
    'LineAlignment',
    'gravity_torques',
    'ImuNoiseProfile',
    'PROFILE_NAMES',
    'quantise',
    'SecondOrderJointTracker',
    'sensor_profile',
    'SensorProfile',
    'simulate_recording',
    'SimulationConfig',
    'TRACKER_RATE_HZ',
]
