"""
Rotation and rigid-motion primitives: skew matrices, exponentials, adjoints, quaternions.

All functions accept single items; functions documented as batched accept leading dimensions.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from screw_calib.core.errors import ShapeError

FloatArray = NDArray[np.float64]


def as_vector(value: ArrayLike, size: int, name: str) -> FloatArray:
    """
    Convert ``value`` to a finite float vector of a fixed size.

    Parameters
    ----------
    value : array_like, shape (size,)
        The input.
    size : int
        Expected length.
    name : str
        Argument name used in the error message.

    Returns
    -------
    numpy.ndarray, shape (size,)
        Float64 copy of the input.

    Raises
    ------
    ShapeError
        If the shape is wrong or a value is not finite.

    """
    try:
        array = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ShapeError(f'{name}: expected {size} numbers, got {value!r}') from err
    if array.shape != (size,):
        raise ShapeError(f'{name}: expected {size} numbers, got shape {np.shape(value)}')
    if not np.all(np.isfinite(array)):
        raise ShapeError(f'{name}: expected finite numbers, got {array.tolist()}')
    return array


def as_nonnegative(value: float, name: str) -> float:
    """
    Convert ``value`` to a finite float ``>= 0``.

    Parameters
    ----------
    value : float
        The input.
    name : str
        Argument name used in the error message.

    Returns
    -------
    float
        The value as a float.

    Raises
    ------
    ShapeError
        If the value is not a number, not finite or negative.

    """
    try:
        number = float(value)
    except (TypeError, ValueError) as err:
        raise ShapeError(f'{name}: expected a number >= 0, got {value!r}') from err
    if not (math.isfinite(number) and number >= 0.0):
        raise ShapeError(f'{name}: expected a finite number >= 0, got {value!r}')
    return number


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """
    Cross products of 3-vectors along the last axis: ``np.cross``'s arithmetic, to the bit.

    ``np.cross`` spends ~20 us per call on axis handling; chain builds (one screw per joint)
    and the all-joint sensor fit's residuals call this hundreds of times per identification.

    Parameters
    ----------
    a, b : numpy.ndarray, shape (..., 3)
        float64 vectors of the same shape.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``a x b``.

    """
    if a.ndim == 1:
        return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                         a[0] * b[1] - a[1] * b[0]])
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def skew(vector: ArrayLike) -> FloatArray:
    """
    Return the skew-symmetric matrix ``[v]x`` of 3-vectors (batched).

    Parameters
    ----------
    vector : array_like, shape (..., 3)
        Vectors.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        Matrices with ``skew(a) @ b == cross(a, b)``.

    """
    v = np.asarray(vector, dtype=np.float64)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def rotation_about_axis(axis: ArrayLike, angle: ArrayLike) -> FloatArray:
    """
    Rodrigues rotation matrices about a unit axis (batched over angles).

    Parameters
    ----------
    axis : array_like, shape (3,)
        Unit rotation axis.
    angle : array_like, shape (...)
        Rotation angles [rad], right-handed about ``axis``.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        Rotation matrices.

    """
    w = np.asarray(axis, dtype=np.float64)
    theta = np.asarray(angle, dtype=np.float64)[..., None, None]
    k = skew(w)
    return np.eye(3) + np.sin(theta) * k + (1.0 - np.cos(theta)) * (k @ k)


def exp_twist(screw: ArrayLike, theta: ArrayLike) -> FloatArray:
    """
    Matrix exponential ``exp([S] theta)`` of a unit screw (batched over ``theta``).

    Parameters
    ----------
    screw : array_like, shape (6,)
        Unit screw ``[w; v]``: ``|w| = 1`` (revolute) or ``w = 0, |v| = 1`` (prismatic).
    theta : array_like, shape (...)
        Joint displacement [rad or m].

    Returns
    -------
    numpy.ndarray, shape (..., 4, 4)
        Homogeneous transforms.

    """
    s = np.asarray(screw, dtype=np.float64)
    th = np.asarray(theta, dtype=np.float64)
    w, v = s[:3], s[3:]
    out = np.zeros(th.shape + (4, 4))
    out[..., 3, 3] = 1.0
    if np.dot(w, w) < 1e-24:
        out[..., :3, :3] = np.eye(3)
        out[..., :3, 3] = th[..., None] * v
        return out
    k = skew(w)
    k2 = k @ k
    sin_t = np.sin(th)[..., None, None]
    one_minus_cos = (1.0 - np.cos(th))[..., None, None]
    out[..., :3, :3] = np.eye(3) + sin_t * k + one_minus_cos * k2
    g = th[..., None, None] * np.eye(3) + one_minus_cos * k + (th[..., None, None] - sin_t) * k2
    out[..., :3, 3] = g @ v
    return out


def adjoint(transform: ArrayLike) -> FloatArray:
    """
    Adjoint representation ``Ad_T`` of rigid transforms (batched).

    Parameters
    ----------
    transform : array_like, shape (..., 4, 4)
        Homogeneous transforms ``T = (R, p)``.

    Returns
    -------
    numpy.ndarray, shape (..., 6, 6)
        ``[[R, 0], [[p]x R, R]]``, mapping twists ``[w; v]`` from the moving to the fixed frame.

    """
    t = np.asarray(transform, dtype=np.float64)
    rot = t[..., :3, :3]
    out = np.zeros(t.shape[:-2] + (6, 6))
    out[..., :3, :3] = rot
    out[..., 3:, 3:] = rot
    out[..., 3:, :3] = skew(t[..., :3, 3]) @ rot
    return out


def invert_transform(transform: ArrayLike) -> FloatArray:
    """
    Invert rigid transforms (batched) without a general matrix inverse.

    Parameters
    ----------
    transform : array_like, shape (..., 4, 4)
        Homogeneous transforms.

    Returns
    -------
    numpy.ndarray, shape (..., 4, 4)
        Inverse transforms.

    """
    t = np.asarray(transform, dtype=np.float64)
    out = np.zeros_like(t)
    rot_t = np.swapaxes(t[..., :3, :3], -1, -2)
    out[..., :3, :3] = rot_t
    out[..., :3, 3] = -(rot_t @ t[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def quaternion_from_matrix(rotation: ArrayLike) -> FloatArray:
    """
    Return the unit quaternion ``[x, y, z, w]`` (ROS order, ``w >= 0``) of rotations (batched).

    Parameters
    ----------
    rotation : array_like, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Quaternions.

    """
    r = np.asarray(rotation, dtype=np.float64)
    flat = r.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    # Plain floats (not numpy scalars): a single rotation costs ~3 us, which the 1 kHz tip-pose
    # path of the identifier node needs.
    for i, ((m00, m01, m02), (m10, m11, m12), (m20, m21, m22)) in enumerate(flat.tolist()):
        trace = m00 + m11 + m22
        if trace > 0.0:
            s = 2.0 * math.sqrt(trace + 1.0)
            x, y, z, w = (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s
        elif m00 > m11 and m00 > m22:
            s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
            x, y, z, w = 0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s
        elif m11 > m22:
            s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
            x, y, z, w = (m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s
        else:
            s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
            x, y, z, w = (m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s
        norm = math.sqrt(x * x + y * y + z * z + w * w)
        if w < 0.0:
            norm = -norm
        out[i] = (x / norm, y / norm, z / norm, w / norm)
    return out.reshape(r.shape[:-2] + (4,))


def rotation_vector_from_matrix(rotation: ArrayLike) -> FloatArray:
    """
    Return the rotation vector ``log(R)`` (axis times angle, angle in [0, pi]) of rotations.

    Computed from the ``w >= 0`` quaternion, ``2 atan2(|v|, w) v / |v|``, which is accurate near
    0 and near pi alike (the inverse of ``exp_twist`` / ``rotation_about_axis``).

    Parameters
    ----------
    rotation : array_like, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Rotation vectors [rad].

    """
    quaternion = quaternion_from_matrix(rotation)
    vector, w = quaternion[..., :3], quaternion[..., 3]
    sine_half = np.linalg.norm(vector, axis=-1)
    angle = 2.0 * np.arctan2(sine_half, w)
    # angle / sin(angle / 2) -> 2 as the angle -> 0 (w -> 1).
    scale = np.where(sine_half > 1e-12, angle / np.maximum(sine_half, 1e-300), 2.0 / w)
    return vector * scale[..., None]


def matrix_from_rotation_vector(vector: ArrayLike) -> FloatArray:
    """
    Return the rotation ``exp([v])`` of a rotation vector: ``rotation_vector_from_matrix`` undone.

    Parameters
    ----------
    vector : array_like, shape (3,)
        Axis times angle [rad].

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        The rotation matrix; the identity for a vector shorter than 1e-15 rad.

    """
    v = np.asarray(vector, dtype=np.float64)
    angle = math.sqrt(float(v @ v))
    if angle < 1e-15:
        return np.eye(3)
    return rotation_about_axis(v / angle, angle)


def matrix_from_quaternion(quaternion: ArrayLike) -> FloatArray:
    """
    Rotation matrices of quaternions ``[x, y, z, w]`` (batched; normalised first).

    Parameters
    ----------
    quaternion : array_like, shape (..., 4)
        Quaternions in ROS order.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        Rotation matrices.

    """
    q = np.asarray(quaternion, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_from_rpy(roll: float, pitch: float, yaw: float) -> FloatArray:
    """
    Return the fixed-axis roll-pitch-yaw rotation (URDF, REP-103): ``Rz(yaw) Ry(pitch) Rx(roll)``.

    Parameters
    ----------
    roll, pitch, yaw : float
        Angles [rad].

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        Rotation matrix.

    """
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def rpy_from_matrix(rotation: ArrayLike) -> FloatArray:
    """
    Fixed-axis roll, pitch, yaw of a rotation matrix (inverse of ``matrix_from_rpy``).

    URDF convention ``R = Rz(yaw) Ry(pitch) Rx(roll)``; the pitch comes from ``atan2``, so it
    stays accurate close to +-90 degrees.

    Parameters
    ----------
    rotation : array_like, shape (3, 3)
        Rotation matrix.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``[roll, pitch, yaw]`` [rad].

    """
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape != (3, 3):
        raise ShapeError(f'rotation: expected shape (3, 3), got {r.shape}')
    cos_pitch = math.hypot(r[0, 0], r[1, 0])
    pitch = math.atan2(-r[2, 0], cos_pitch)
    if cos_pitch > 1e-12:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:
        roll = math.atan2(-r[1, 2], r[1, 1])
        yaw = 0.0
    return np.array([roll, pitch, yaw])


def transform_from(rotation: ArrayLike, translation: ArrayLike) -> FloatArray:
    """
    Homogeneous transform from a rotation and a translation.

    Parameters
    ----------
    rotation : array_like, shape (3, 3)
        Rotation matrix.
    translation : array_like, shape (3,)
        Translation [m].

    Returns
    -------
    numpy.ndarray, shape (4, 4)
        Transform.

    """
    out = np.eye(4)
    out[:3, :3] = np.asarray(rotation, dtype=np.float64)
    out[:3, 3] = np.asarray(translation, dtype=np.float64)
    return out
