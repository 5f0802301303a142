"""
Simulated arms: whole calibration recordings offline, or an arm following commands live.

Both share the servo (``SecondOrderJointTracker``), the exact IMU kinematics, the noise
profiles (``ImuNoiseProfile``) and the datasheet sensor and arm error terms (``sensor_profile``).
"""

from screw_calib.core.simulation.arm_errors import (
    ARM_TERMS, ArmErrorModel, backlash_offsets)
from screw_calib.core.simulation.commanded_arm import (
    ArmSimulator, ArmSimulatorConfig, CommandTrajectory, SampleBatch)
from screw_calib.core.simulation.joint_tracker import SecondOrderJointTracker
from screw_calib.core.simulation.profiles import (
    ARM_TERM_MAGNITUDES, PROFILE_NAMES, sensor_profile, SensorProfile)
from screw_calib.core.simulation.simulate import (
    ImuNoiseProfile, quantise, simulate_recording, SimulationConfig)

__all__ = [
    'ARM_TERM_MAGNITUDES',
    'ARM_TERMS',
    'ArmErrorModel',
    'ArmSimulator',
    'ArmSimulatorConfig',
    'backlash_offsets',
    'CommandTrajectory',
    'ImuNoiseProfile',
    'PROFILE_NAMES',
    'quantise',
    'SampleBatch',
    'SecondOrderJointTracker',
    'sensor_profile',
    'SensorProfile',
    'simulate_recording',
    'SimulationConfig',
]
