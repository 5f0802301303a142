"""
Conversions between ROS 2 messages and the numpy arrays of the core.

The builders construct messages by keyword, which both rclpy message classes and rosbags
typestore classes accept, so one function serves the nodes (rclpy, the default) and the bag
writer (``rosbags_message_types()``). The readers only read attributes and accept either kind.

Conventions: stamps are int64 nanoseconds, quaternions ``[x, y, z, w]``, twists ``[w; v]``
(see ``screw_calib.core``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import DataError, ShapeError
from screw_calib.core.lie import FloatArray

#: Resolves a message type name such as ``'sensor_msgs/msg/Imu'`` to its class.
MessageTypes = Callable[[str], Any]

IMU_TYPE = 'sensor_msgs/msg/Imu'
JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
NS_PER_S = 1_000_000_000


@lru_cache(maxsize=None)
def rclpy_message_types(msgtype: str) -> Any:
    """
    Return the rclpy (rosidl Python) class of ``msgtype``, e.g. ``'sensor_msgs/msg/Imu'``.

    """
    package, kind, name = _split_msgtype(msgtype)
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def rosbags_message_types(typestore: Any = None) -> MessageTypes:
    """
    Return a resolver to rosbags typestore classes (ROS 2 Jazzy store by default).

    """
    store = typestore if typestore is not None else jazzy_typestore()

    def resolve(msgtype: str) -> Any:
        return store.types[msgtype]

    return resolve


@lru_cache(maxsize=1)
def jazzy_typestore() -> Any:
    """
    Return the shared rosbags typestore for ROS 2 Jazzy.

    """
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _split_msgtype(msgtype: str) -> tuple[str, str, str]:
    parts = msgtype.split('/')
    if len(parts) != 3:
        raise ValueError(f"msgtype: expected 'package/msg/Name', got {msgtype!r}")
    return parts[0], parts[1], parts[2]


def _float_vector(value: ArrayLike, size: int, name: str) -> FloatArray:
    """
    Float64 vector of a fixed length; NaN/Inf pass through (a message may carry them).

    """
    try:
        array = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ShapeError(f'{name}: expected {size} numbers, got {value!r}') from err
    if array.shape != (size,):
        raise ShapeError(f'{name}: expected {size} numbers, got shape {np.shape(value)}')
    return array


# --- stamps ------------------------------------------------------------------------------------

def stamp_ns_from_time(stamp: Any) -> int:
    """
    Nanoseconds of a ``builtin_interfaces/Time`` (``sec``, ``nanosec``).

    """
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def time_from_stamp_ns(stamp_ns: int, types: MessageTypes = rclpy_message_types) -> Any:
    """
    ``builtin_interfaces/Time`` of an integer nanosecond stamp (floor division for sec).

    Raises
    ------
    DataError
        If the stamp is negative or beyond the int32 seconds range of ``Time``.

    """
    value = int(stamp_ns)
    sec, nanosec = divmod(value, NS_PER_S)
    if not 0 <= sec < 2**31:
        raise DataError(f'stamp_ns: expected 0 <= stamp < 2**31 s, got {value} ns')
    return types('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)


def header(stamp_ns: int, frame_id: str, types: MessageTypes = rclpy_message_types) -> Any:
    """
    ``std_msgs/Header`` with the given stamp [ns] and frame.

    """
    return types('std_msgs/msg/Header')(stamp=time_from_stamp_ns(stamp_ns, types),
                                        frame_id=str(frame_id))


# --- sensor_msgs/Imu -----------------------------------------------------------------------------

@dataclass(frozen=True)
class ImuSample:
    """
    One ``sensor_msgs/Imu`` as arrays.

    Attributes
    ----------
    stamp_ns : int
        Header stamp [ns].
    gyro : numpy.ndarray, shape (3,)
        Angular velocity [rad/s].
    accel : numpy.ndarray, shape (3,)
        Specific force (REP-145) [m/s^2].
    frame_id : str
        Header frame.

    """

    stamp_ns: int
    gyro: FloatArray
    accel: FloatArray
    frame_id: str


def imu_from_message(msg: Any) -> ImuSample:
    """
    Read the stamp, gyro, accelerometer and frame of a ``sensor_msgs/Imu``.

    """
    av = msg.angular_velocity
    la = msg.linear_acceleration
    return ImuSample(stamp_ns_from_time(msg.header.stamp),
                     np.array([av.x, av.y, av.z], dtype=np.float64),
                     np.array([la.x, la.y, la.z], dtype=np.float64),
                     str(msg.header.frame_id))


def _covariance(value: ArrayLike | float | None, name: str) -> FloatArray:
    """
    Row-major 3x3 covariance from None (unknown: zeros), a variance, a diagonal or a matrix.

    """
    if value is None:
        return np.zeros(9)
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0:
        return (np.eye(3) * float(array)).reshape(9)
    if array.shape == (3,):
        return np.diag(array).reshape(9)
    if array.shape in ((3, 3), (9,)):
        return array.reshape(9).copy()
    raise ShapeError(f'{name}: expected a variance, shape (3,), (3, 3) or (9,), '
                     f'got shape {array.shape}')


def imu_to_message(stamp_ns: int, gyro: ArrayLike, accel: ArrayLike, frame_id: str,
                   gyro_covariance: ArrayLike | float | None = None,
                   accel_covariance: ArrayLike | float | None = None,
                   types: MessageTypes = rclpy_message_types) -> Any:
    """
    Build a ``sensor_msgs/Imu`` without orientation (REP-145).

    Parameters
    ----------
    stamp_ns : int
        Header stamp [ns].
    gyro : array_like, shape (3,)
        Angular velocity [rad/s].
    accel : array_like, shape (3,)
        Specific force [m/s^2].
    frame_id : str
        Header frame.
    gyro_covariance, accel_covariance : float or array_like, optional
        Variance (scalar, diagonal (3,) or matrix (3, 3)) [(rad/s)^2], [(m/s^2)^2];
        None means unknown (all zeros, as REP-145 asks).
    types : callable
        Message class resolver (rclpy by default; ``rosbags_message_types()`` for bags).

    Returns
    -------
    sensor_msgs/Imu
        ``orientation_covariance[0] = -1`` marks the orientation as absent.

    """
    w = _float_vector(gyro, 3, 'gyro')
    f = _float_vector(accel, 3, 'accel')
    vector3 = types('geometry_msgs/msg/Vector3')
    orientation_covariance = np.zeros(9)
    orientation_covariance[0] = -1.0
    return types(IMU_TYPE)(
        header=header(stamp_ns, frame_id, types),
        orientation=types('geometry_msgs/msg/Quaternion')(x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=orientation_covariance,
        angular_velocity=vector3(x=float(w[0]), y=float(w[1]), z=float(w[2])),
        angular_velocity_covariance=_covariance(gyro_covariance, 'gyro_covariance'),
        linear_acceleration=vector3(x=float(f[0]), y=float(f[1]), z=float(f[2])),
        linear_acceleration_covariance=_covariance(accel_covariance, 'accel_covariance'))


# --- sensor_msgs/JointState ----------------------------------------------------------------------

@dataclass(frozen=True)
class JointStateSample:
    """
    One ``sensor_msgs/JointState`` as a name -> position mapping.

    Attributes
    ----------
    stamp_ns : int
        Header stamp [ns].
    positions : dict of str to float
        Position per joint name [rad or m].

    """

    stamp_ns: int
    positions: dict[str, float]


def joint_state_from_message(msg: Any) -> JointStateSample:
    """
    Read a ``sensor_msgs/JointState`` (any name order; velocity/effort ignored).

    Raises
    ------
    DataError
        If ``name`` and ``position`` differ in length or a name repeats.

    """
    names = [str(name) for name in msg.name]
    positions = [float(value) for value in msg.position]
    if len(names) != len(positions):
        raise DataError(f'JointState: expected as many positions as names ({len(names)}), '
                        f'got {len(positions)}')
    mapping = dict(zip(names, positions))
    if len(mapping) != len(names):
        raise DataError(f'JointState: expected unique joint names, got {names}')
    return JointStateSample(stamp_ns_from_time(msg.header.stamp), mapping)


def joint_state_to_message(stamp_ns: int, names: Sequence[str], positions: ArrayLike,
                           velocities: ArrayLike | None = None, frame_id: str = '',
                           types: MessageTypes = rclpy_message_types) -> Any:
    """
    Build a ``sensor_msgs/JointState``.

    Parameters
    ----------
    stamp_ns : int
        Header stamp [ns].
    names : sequence of str
        Joint names, shape (n,).
    positions : array_like, shape (n,)
        Positions [rad or m].
    velocities : array_like, shape (n,), optional
        Velocities [rad/s or m/s]; omitted (empty) when None.
    frame_id : str
        Header frame (usually empty for joint states).
    types : callable
        Message class resolver.

    """
    names = [str(name) for name in names]
    q = _float_vector(positions, len(names), 'positions')
    qd = (np.zeros(0) if velocities is None
          else _float_vector(velocities, len(names), 'velocities'))
    return types(JOINT_STATE_TYPE)(header=header(stamp_ns, frame_id, types), name=names,
                                   position=q.copy(), velocity=qd.copy(),
                                   effort=np.zeros(0))
