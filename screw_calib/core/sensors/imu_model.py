"""Exact rigid-body IMU signals of a tip-mounted IMU on a screw chain (the simulator's physics)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics import ArmModel, as_vector, FloatArray, skew

#: Samples per internal pass (bounds the memory of the batched arrays).
CHUNK_SAMPLES = 20000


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
    count = q.shape[0]
    gyro = np.empty((count, 3))
    accel = np.empty((count, 3))
    for start in range(0, count, CHUNK_SAMPLES):
        stop = min(start + CHUNK_SAMPLES, count)
        gyro[start:stop], accel[start:stop] = _ideal_imu_chunk(
            model, q[start:stop] - model.home, qd[start:stop], qdd[start:stop], g_ref)
    return gyro, accel


def _ideal_imu_chunk(model: ArmModel, dq: FloatArray, qd: FloatArray, qdd: FloatArray,
                     g_ref: FloatArray) -> tuple[FloatArray, FloatArray]:
    """
    ``ideal_imu`` for one chunk: a single forward pass over the joints.

    Along the chain it carries the prefix pose ``(R, p)`` of ``exp([S_1]dq_1) ...``, the
    spatial twist ``V = sum_j J_j qd_j`` and its derivative
    ``Vdot = sum_j (J_j qdd_j + ad(V_{<j}) J_j qd_j)`` with 3-vector algebra only (no 6x6
    adjoints), where ``J_j = Ad(prefix_j) S_j``.

    Parameters
    ----------
    model : ArmModel
        The chain.
    dq : numpy.ndarray, shape (N, n)
        Joint displacements from home.
    qd, qdd : numpy.ndarray, shape (N, n)
        Joint rates and accelerations.
    g_ref : numpy.ndarray, shape (3,)
        Gravity in the reference frame.

    Returns
    -------
    gyro, accel : numpy.ndarray, shape (N, 3)

    """
    count = dq.shape[0]
    rot = np.broadcast_to(np.eye(3), (count, 3, 3)).copy()
    pos = np.zeros((count, 3))
    w = np.zeros((count, 3))
    v = np.zeros((count, 3))
    wd = np.zeros((count, 3))
    vd = np.zeros((count, 3))
    for i, joint in enumerate(model.joints):
        screw = joint.screw
        axis, linear = screw[:3], screw[3:]
        rate = qd[:, i, None]
        acc = qdd[:, i, None]
        # Column J_i = Ad(R, p) S_i = (R axis, p x (R axis) + R linear).
        flat = rot.reshape(-1, 3)                       # rows of every R, (3N, 3)
        cw = (flat @ axis).reshape(count, 3)
        r_linear = (flat @ linear).reshape(count, 3)
        cv = np.cross(pos, cw) + r_linear
        # ad(V_prefix) J_i = (w x cw, v x cw + w x cv).
        wd += cw * acc + np.cross(w, cw) * rate
        vd += cv * acc + (np.cross(v, cw) + np.cross(w, cv)) * rate
        w += cw * rate
        v += cv * rate
        theta = dq[:, i]
        if joint.type == 'prismatic':
            pos += r_linear * theta[:, None]
            continue
        # exp([S] theta) = (I + s K + c' K^2, (theta I + c' K + (theta - s) K^2) linear).
        k = skew(axis)
        k2 = k @ k
        sin_t = np.sin(theta)
        one_minus_cos = 1.0 - np.cos(theta)
        rk = (flat @ k).reshape(count, 3, 3)
        rk2 = (flat @ k2).reshape(count, 3, 3)
        pos += (theta[:, None] * r_linear
                + one_minus_cos[:, None] * (flat @ (k @ linear)).reshape(count, 3)
                + (theta - sin_t)[:, None] * (flat @ (k2 @ linear)).reshape(count, 3))
        rot += sin_t[:, None, None] * rk + one_minus_cos[:, None, None] * rk2
    p_dot = v + np.cross(w, pos)
    p_ddot = vd + np.cross(wd, pos) + np.cross(w, p_dot)
    # R^T x for every sample: sum over the rows of R.
    gyro = np.einsum('nji,nj->ni', rot, w)
    accel = np.einsum('nji,nj->ni', rot, p_ddot - g_ref)
    return gyro, accel
