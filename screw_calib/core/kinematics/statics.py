"""
Statics of a serial chain: the joint torques a tip load's weight exerts.

The compliance term of the simulator (``core.simulation``) and the engine's compliance check
(``core.identification.arm_checks``) share this one model of the gravity load.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.kinematics.chain import tip_pose_from_joints
from screw_calib.core.kinematics.lie import FloatArray
from screw_calib.core.kinematics.model import ArmModel


def gravity_torques(model: ArmModel, positions: FloatArray, gravity_reference: ArrayLike,
                    mass_kg: float) -> FloatArray:
    """
    Torque [N m] about each joint axis of a tip point mass's weight, shape (M, n).

    The weight ``m g`` acts at the tip; the load a joint's motor holds is the moment about the
    joint's current axis, ``((p_tip - p_j) x m g) . w_j``. Revolute joints only (prismatic
    columns get the force along the axis).
    """
    g = np.asarray(gravity_reference, dtype=np.float64)
    tip = tip_pose_from_joints(model, positions)[:, :3, 3]
    weight = mass_kg * g
    torques = np.empty(positions.shape)
    # Current joint axes: the prefix exp([S_1] dq_1) ... exp([S_{j-1}] dq_{j-1}) moves joint j.
    for j, joint in enumerate(model.joints):
        if j == 0:
            rotation = np.broadcast_to(np.eye(3), (positions.shape[0], 3, 3))
            origin = np.zeros((positions.shape[0], 3))
        else:
            prefix = ArmModel(model.joints[:j])
            pose = tip_pose_from_joints(prefix, positions[:, :j])
            rotation, origin = pose[:, :3, :3], pose[:, :3, 3]
        axis = rotation @ joint.axis
        point = np.einsum('nij,j->ni', rotation, joint.point) + origin
        if joint.type == 'prismatic':
            torques[:, j] = axis @ weight
            continue
        torques[:, j] = np.sum(np.cross(tip - point, weight) * axis, axis=1)
    return torques
