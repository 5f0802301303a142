"""
Product-of-exponentials forward kinematics and Jacobians of an ``ArmModel``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.lie import adjoint, exp_twist, FloatArray, invert_transform
from screw_calib.core.model import ArmModel


def tip_pose_from_joints(model: ArmModel, positions: ArrayLike) -> FloatArray:
    """
    Forward kinematics ``T(q)``: IMU (tip) pose in the reference frame.

    Parameters
    ----------
    model : ArmModel
        The chain.
    positions : array_like, shape (n,) or (N, n)
        Joint positions [rad or m], chain order.

    Returns
    -------
    numpy.ndarray, shape (4, 4) or (N, 4, 4)
        ``exp([S_1](q_1-h_1)) ... exp([S_n](q_n-h_n))``.

    """
    q = model.positions_vector(positions)
    dq = q - model.home
    result = None
    for i, joint in enumerate(model.joints):
        factor = exp_twist(joint.screw, dq[..., i])
        result = factor if result is None else result @ factor
    return result


def space_jacobian(model: ArmModel, positions: ArrayLike) -> FloatArray:
    """
    Space Jacobian: column i is ``Ad(exp([S_1]dq_1) ... exp([S_{i-1}]dq_{i-1})) S_i``.

    Parameters
    ----------
    model : ArmModel
        The chain.
    positions : array_like, shape (n,) or (N, n)
        Joint positions.

    Returns
    -------
    numpy.ndarray, shape (6, n) or (N, 6, n)
        Maps joint rates to the spatial twist ``[w_s; v_s]`` of the tip in the reference frame.

    """
    q = model.positions_vector(positions)
    dq = q - model.home
    batch = dq.shape[:-1]
    prefix = np.broadcast_to(np.eye(4), batch + (4, 4)).copy()
    columns = []
    for i, joint in enumerate(model.joints):
        screw = joint.screw
        columns.append(adjoint(prefix) @ screw)
        prefix = prefix @ exp_twist(screw, dq[..., i])
    return np.stack(columns, axis=-1)


def body_jacobian(model: ArmModel, positions: ArrayLike) -> FloatArray:
    """
    Body Jacobian ``J_b = Ad(T(q)^-1) J_s``: joint rates to the tip twist in the tip frame.

    Parameters
    ----------
    model : ArmModel
        The chain.
    positions : array_like, shape (n,) or (N, n)
        Joint positions.

    Returns
    -------
    numpy.ndarray, shape (6, n) or (N, 6, n)
        Body Jacobian.

    """
    pose = tip_pose_from_joints(model, positions)
    return adjoint(invert_transform(pose)) @ space_jacobian(model, positions)
