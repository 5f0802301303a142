"""
Reference arms used by the simulator, the mock arm, tests and benchmarks.

- Ranger Mark I: modified-DH table 6.3 and home pose table 6.4 of the thesis.
- The 5-DOF simulated arm of thesis table 5.1 (screws given directly).
- A 7-DOF arm (Ranger-like chain with an extra wrist roll) for redundancy tests.
- Seeded modular arms of any length (``modular_arm``: random modified-DH modules).
- Universal Robots UR5e (nominal DH parameters published by Universal Robots; joints 2, 3 and
  4 parallel) and Franka Emika Panda (modified DH of Franka's documentation, 7 joints), each
  at a home pose away from singularities, with their joint names.
"""

from __future__ import annotations

import math

import numpy as np

from screw_calib.core.constants import STANDARD_GRAVITY
from screw_calib.core.kinematics.dh import arm_from_modified_dh, ModifiedDHRow
from screw_calib.core.kinematics.lie import FloatArray, matrix_from_rpy, transform_from
from screw_calib.core.kinematics.model import ArmModel, Joint

DEG = math.pi / 180.0

#: Thesis table 6.3 (alpha_{i-1} [deg], a_{i-1} [m], d_i [m]); last row is the tool frame T.
RANGER_MARK1_DH = (
    ModifiedDHRow(0.0, 0.0, 0.2491),
    ModifiedDHRow(90.0 * DEG, 0.0, 0.0),
    ModifiedDHRow(0.0, 0.5589, 0.0),
    ModifiedDHRow(-90.0 * DEG, 0.1514, 0.5388),
    ModifiedDHRow(90.0 * DEG, 0.0, 0.0),
    ModifiedDHRow(90.0 * DEG, 0.0, 0.0),
    ModifiedDHRow(0.0, 0.0, 0.2666, type='fixed'),
)

#: Thesis table 6.4 home pose [rad].
RANGER_MARK1_HOME = (0.0, 0.63, 1.2109, 0.0, 2.2, 0.0)

#: Default IMU mount on the tool frame: an arbitrary rotation and a few centimetres of offset.
DEFAULT_IMU_MOUNT_XYZ = (0.021, -0.014, 0.032)
DEFAULT_IMU_MOUNT_RPY = (0.35, -0.6, 1.2)

#: Gravity in the DH base frame (z up) [m/s^2].
BASE_GRAVITY = (0.0, 0.0, -STANDARD_GRAVITY)


def imu_mount_transform(xyz: tuple[float, float, float] = DEFAULT_IMU_MOUNT_XYZ,
                        rpy: tuple[float, float, float] = DEFAULT_IMU_MOUNT_RPY) -> FloatArray:
    """
    IMU pose in the tool frame from translation [m] and fixed-axis roll-pitch-yaw [rad].

    Returns
    -------
    numpy.ndarray, shape (4, 4)
        ``T_tool_imu``.

    """
    return transform_from(matrix_from_rpy(*rpy), xyz)


def ranger_mark1(imu_mount: FloatArray | None = None) -> tuple[ArmModel, FloatArray]:
    """
    Ranger Mark I (thesis tables 6.3 and 6.4) with a tip IMU, in the IMU-at-home frame.

    Parameters
    ----------
    imu_mount : numpy.ndarray, shape (4, 4), optional
        IMU pose in the tool frame (default ``imu_mount_transform()``).

    Returns
    -------
    model : ArmModel
        Six revolute screws.
    base_to_reference : numpy.ndarray, shape (4, 4)
        Reference frame in the arm's base frame (for gravity: ``R^T g_base``).

    """
    mount = imu_mount_transform() if imu_mount is None else imu_mount
    return arm_from_modified_dh(RANGER_MARK1_DH, RANGER_MARK1_HOME, imu_mount=mount)


def seven_dof_arm(imu_mount: FloatArray | None = None) -> tuple[ArmModel, FloatArray]:
    """
    Build a 7-DOF chain: Ranger Mark I with an extra wrist roll before the tool.

    Returns
    -------
    model : ArmModel
        Seven revolute screws.
    base_to_reference : numpy.ndarray, shape (4, 4)
        Reference frame in the base frame.

    """
    rows = RANGER_MARK1_DH[:-1] + (
        ModifiedDHRow(-90.0 * DEG, 0.05, 0.12),
        ModifiedDHRow(0.0, 0.0, 0.2, type='fixed'),
    )
    mount = imu_mount_transform() if imu_mount is None else imu_mount
    return arm_from_modified_dh(rows, RANGER_MARK1_HOME + (0.4,), imu_mount=mount)


def modular_arm(dof: int, seed: int = 0,
                imu_mount: FloatArray | None = None) -> tuple[ArmModel, FloatArray]:
    """
    Build a seeded chain of ``dof`` revolute modules, as a reconfigurable arm may be assembled.

    Each module's modified-DH row has a twist of -90, 0 or +90 deg (0: an axis parallel to the
    previous one), a link length in [0.05, 0.3] m and an offset in [0, 0.25] m; the home pose
    is drawn within +-0.8 rad; a 0.1 m tool row ends the chain.

    Returns
    -------
    model : ArmModel
        ``dof`` revolute screws, joints ``module_1 ... module_<dof>``.
    base_to_reference : numpy.ndarray, shape (4, 4)
        Reference frame in the base frame.

    """
    rng = np.random.default_rng(seed)
    twists = rng.choice([-90.0, 0.0, 90.0], dof) * DEG
    twists[0] = 0.0
    rows = tuple(ModifiedDHRow(float(alpha), float(a), float(d)) for alpha, a, d in zip(
        twists, rng.uniform(0.05, 0.3, dof), rng.uniform(0.0, 0.25, dof)))
    rows += (ModifiedDHRow(0.0, 0.0, 0.1, type='fixed'),)
    mount = imu_mount_transform() if imu_mount is None else imu_mount
    return arm_from_modified_dh(rows, rng.uniform(-0.8, 0.8, dof), imu_mount=mount,
                                names=[f'module_{k + 1}' for k in range(dof)])


#: UR5e nominal DH (standard convention: d_i, a_i, alpha_i) in modified-DH rows.
UR5E_DH = (
    ModifiedDHRow(0.0, 0.0, 0.1625),
    ModifiedDHRow(90.0 * DEG, 0.0, 0.0),
    ModifiedDHRow(0.0, -0.425, 0.0),
    ModifiedDHRow(0.0, -0.3922, 0.1333),
    ModifiedDHRow(90.0 * DEG, 0.0, 0.0997),
    ModifiedDHRow(-90.0 * DEG, 0.0, 0.0996),
)
UR5E_HOME = (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0)
UR5E_JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
               'wrist_2_joint', 'wrist_3_joint')

#: Franka Emika Panda modified DH (alpha_{i-1}, a_{i-1}, d_i); the last row is the flange.
PANDA_DH = (
    ModifiedDHRow(0.0, 0.0, 0.333),
    ModifiedDHRow(-90.0 * DEG, 0.0, 0.0),
    ModifiedDHRow(90.0 * DEG, 0.0, 0.316),
    ModifiedDHRow(90.0 * DEG, 0.0825, 0.0),
    ModifiedDHRow(-90.0 * DEG, -0.0825, 0.384),
    ModifiedDHRow(90.0 * DEG, 0.0, 0.0),
    ModifiedDHRow(90.0 * DEG, 0.088, 0.0),
    ModifiedDHRow(0.0, 0.0, 0.107, type='fixed'),
)
#: Panda 'ready' pose [rad].
PANDA_HOME = (0.0, -0.7854, 0.0, -2.3562, 0.0, 1.5708, 0.7854)
PANDA_JOINTS = tuple(f'panda_joint{k}' for k in range(1, 8))


def ur5e(imu_mount: FloatArray | None = None) -> tuple[ArmModel, FloatArray]:
    """UR5e with a tip IMU, in the IMU-at-home frame; returns ``(model, base_to_reference)``."""
    mount = imu_mount_transform() if imu_mount is None else imu_mount
    return arm_from_modified_dh(UR5E_DH, UR5E_HOME, imu_mount=mount, names=UR5E_JOINTS)


def panda(imu_mount: FloatArray | None = None) -> tuple[ArmModel, FloatArray]:
    """Panda with a tip IMU, in the IMU-at-home frame; returns ``(model, base_to_reference)``."""
    mount = imu_mount_transform() if imu_mount is None else imu_mount
    return arm_from_modified_dh(PANDA_DH, PANDA_HOME, imu_mount=mount, names=PANDA_JOINTS)


def gravity_in_reference(base_to_reference: FloatArray,
                         base_gravity: tuple[float, float, float] = BASE_GRAVITY) -> FloatArray:
    """Gravity written in the reference frame, ``R_base_ref^T g_base``, shape (3,)."""
    return np.asarray(base_to_reference)[:3, :3].T @ np.asarray(base_gravity, dtype=float)


def thesis_table_5_1_arm() -> ArmModel:
    """Build the 5-DOF simulated arm of thesis table 5.1 (axes, points in the reference frame)."""
    axes = ((0, 1, 0), (1, 0, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1))
    points = ((1.2, 0, 0), (0, 0, 0), (0.7, 0, 0), (0.6, 0, 0), (0.3, 0, 0))
    joints = tuple(Joint(name=f'joint_{i + 1}', type='revolute', axis=np.array(a, float),
                         point=np.array(p, float)) for i, (a, p) in enumerate(zip(axes, points)))
    return ArmModel(joints)
