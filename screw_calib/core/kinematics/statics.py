"""
Statics of a serial chain: the joint torques a tip load's weight exerts.

The compliance term of the simulator (``core.simulation``) and the engine's compliance check
(``core.identification.arm_checks``) share this one model of the gravity load.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.kinematics.chain import space_jacobian, tip_pose_from_joints
from screw_calib.core.kinematics.lie import FloatArray
from screw_calib.core.kinematics.model import ArmModel


def gravity_torques(model: ArmModel, positions: FloatArray, gravity_reference: ArrayLike,
                    mass_kg: float) -> FloatArray:
    """
    Torque [N m] about each joint axis of a tip point mass's weight, shape (M, n).

    The weight ``F = m g`` at the tip ``p`` is the spatial wrench ``[p x F; F]``; the load a
    joint's motor holds is its column of the space Jacobian against it, ``J_s(q)^T [p x F; F]``:
    the moment ``((p - p_j) x F) . w_j`` about a revolute joint's current axis, the force
    along a prismatic one's.

    Parameters
    ----------
    model : ArmModel
        The chain.
    positions : numpy.ndarray, shape (M, n)
        Joint positions [rad or m].
    gravity_reference : array_like, shape (3,)
        Gravity in the reference frame [m/s^2].
    mass_kg : float
        The tip mass [kg].

    """
    weight = mass_kg * np.asarray(gravity_reference, dtype=np.float64)
    tip = tip_pose_from_joints(model, positions)[:, :3, 3]
    wrench = np.concatenate([np.cross(tip, weight), np.broadcast_to(weight, tip.shape)], axis=1)
    return np.einsum('mkn,mk->mn', space_jacobian(model, positions), wrench)
