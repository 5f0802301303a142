"""
Exact rigid-body IMU signals of a tip-mounted IMU on a screw chain (the simulator's physics).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics import space_jacobian, tip_pose_from_joints
from screw_calib.core.lie import ad_twist, as_vector, FloatArray
from screw_calib.core.model import ArmModel

STANDARD_GRAVITY = 9.80665


def ideal_imu(model: ArmModel, positions: ArrayLike, velocities: ArrayLike,
              accelerations: ArrayLike, gravity_reference: ArrayLike) -> tuple[FloatArray,
                                                                               FloatArray]:
    """
    Noise-free gyro and accelerometer output of the IMU for a joint-space motion.

    Parameters
    ----------
    model : ArmModel
        Chain written in the reference frame (the IMU frame at home).
    positions, velocities, accelerations : array_like, shape (N, n)
        Joint positions [rad], rates [rad/s] and accelerations [rad/s^2].
    gravity_reference : array_like, shape (3,)
        Gravitational acceleration written in the reference frame [m/s^2], e.g.
        ``R_world_ref^T [0, 0, -9.81]``; zeros for microgravity.

    Returns
    -------
    gyro : numpy.ndarray, shape (N, 3)
        Angular rate of the IMU in the IMU frame [rad/s].
    accel : numpy.ndarray, shape (N, 3)
        Specific force ``R^T (p_ddot - g)`` in the IMU frame [m/s^2].

    """
    q = np.atleast_2d(model.positions_vector(positions))
    qd = np.atleast_2d(np.asarray(velocities, dtype=np.float64))
    qdd = np.atleast_2d(np.asarray(accelerations, dtype=np.float64))
    if qd.shape != q.shape or qdd.shape != q.shape:
        raise ShapeError(f'velocities/accelerations: expected shape {q.shape}, '
                         f'got {qd.shape} and {qdd.shape}')
    g_ref = as_vector(gravity_reference, 3, 'gravity_reference')
    pose = tip_pose_from_joints(model, q)
    jac = space_jacobian(model, q)                      # (N, 6, n)
    columns = jac * qd[:, None, :]                      # J_i qd_i, (N, 6, n)
    twist = columns.sum(axis=-1)                        # spatial twist V_s, (N, 6)
    # dJ_i/dt = ad(sum_{j<i} J_j qd_j) J_i  (prefix twist before joint i).
    prefix = np.cumsum(columns, axis=-1) - columns      # (N, 6, n)
    jdot_qd = np.zeros_like(twist)
    for i in range(model.dof):
        jdot_qd += (ad_twist(prefix[:, :, i]) @ columns[:, :, i, None])[..., 0]
    twist_dot = (jac @ qdd[..., None])[..., 0] + jdot_qd
    w, v = twist[:, :3], twist[:, 3:]
    wd, vd = twist_dot[:, :3], twist_dot[:, 3:]
    p = pose[:, :3, 3]
    p_dot = v + np.cross(w, p)
    p_ddot = vd + np.cross(wd, p) + np.cross(w, p_dot)
    rot_t = np.swapaxes(pose[:, :3, :3], -1, -2)
    gyro = (rot_t @ w[..., None])[..., 0]
    accel = (rot_t @ (p_ddot - g_ref)[..., None])[..., 0]
    return gyro, accel
