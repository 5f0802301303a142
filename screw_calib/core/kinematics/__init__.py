"""
Screw-chain kinematics.

SE(3) helpers, the arm model, PoE forward kinematics, Jacobians, inverse kinematics, modified DH,
the reference arms and the errors of one model against another.
"""

from screw_calib.core.kinematics.arms import (
    DEFAULT_IMU_MOUNT_RPY, DEFAULT_IMU_MOUNT_XYZ, DEG, gravity_in_reference, imu_mount_transform,
    modular_arm, panda, PANDA_DH, PANDA_HOME, ranger_mark1, RANGER_MARK1_DH, RANGER_MARK1_HOME,
    seven_dof_arm, thesis_table_5_1_arm, ur5e, UR5E_DH, UR5E_HOME)
from screw_calib.core.kinematics.chain import (
    body_jacobian, chain_for, KinematicChain, space_jacobian, tip_pose_from_joints)
from screw_calib.core.kinematics.compare import (
    align_lines, aligned_axis_errors_deg, aligned_tip_rms_error_mm, axis_errors_deg,
    best_rotation, line_invariants, LineAlignment, point_errors_mm, tip_rms_error_mm)
from screw_calib.core.kinematics.dh import arm_from_modified_dh, dh_frames, ModifiedDHRow
from screw_calib.core.kinematics.ik import solve_ik
from screw_calib.core.kinematics.lie import (
    adjoint, as_nonnegative, as_vector, cross, exp_twist, FloatArray, invert_transform,
    matrix_from_quaternion, matrix_from_rotation_vector, matrix_from_rpy, quaternion_from_matrix,
    rotation_about_axis,
    rotation_vector_from_matrix, rpy_from_matrix, skew, transform_from)
from screw_calib.core.kinematics.model import (
    ArmModel, Joint, JOINT_TYPES, JointQuality, revolute, UNIT_TOLERANCE)
from screw_calib.core.kinematics.statics import gravity_torques
from screw_calib.core.kinematics.uncertainty import (
    axis_orientation_jacobians, drawn_tip_rms_mm, joint_tip_covariances,
    tip_parameter_jacobians, tip_position_covariance, workspace_poses, workspace_uncertainty,
    WorkspaceUncertainty)

__all__ = [
    'adjoint',
    'align_lines',
    'aligned_axis_errors_deg',
    'aligned_tip_rms_error_mm',
    'arm_from_modified_dh',
    'ArmModel',
    'as_nonnegative',
    'as_vector',
    'axis_errors_deg',
    'axis_orientation_jacobians',
    'best_rotation',
    'body_jacobian',
    'chain_for',
    'cross',
    'DEFAULT_IMU_MOUNT_RPY',
    'DEFAULT_IMU_MOUNT_XYZ',
    'DEG',
    'drawn_tip_rms_mm',
    'dh_frames',
    'exp_twist',
    'FloatArray',
    'gravity_in_reference',
    'gravity_torques',
    'imu_mount_transform',
    'invert_transform',
    'Joint',
    'JOINT_TYPES',
    'JointQuality',
    'joint_tip_covariances',
    'KinematicChain',
    'line_invariants',
    'LineAlignment',
    'matrix_from_quaternion',
    'matrix_from_rotation_vector',
    'matrix_from_rpy',
    'ModifiedDHRow',
    'modular_arm',
    'panda',
    'PANDA_DH',
    'PANDA_HOME',
    'point_errors_mm',
    'quaternion_from_matrix',
    'ranger_mark1',
    'RANGER_MARK1_DH',
    'RANGER_MARK1_HOME',
    'revolute',
    'rotation_about_axis',
    'rotation_vector_from_matrix',
    'rpy_from_matrix',
    'seven_dof_arm',
    'skew',
    'solve_ik',
    'space_jacobian',
    'thesis_table_5_1_arm',
    'tip_parameter_jacobians',
    'tip_pose_from_joints',
    'tip_position_covariance',
    'tip_rms_error_mm',
    'transform_from',
    'UNIT_TOLERANCE',
    'ur5e',
    'UR5E_DH',
    'UR5E_HOME',
    'workspace_poses',
    'workspace_uncertainty',
    'WorkspaceUncertainty',
]
