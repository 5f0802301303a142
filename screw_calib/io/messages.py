"""
Conversions between ROS 2 messages and the numpy arrays of the core.

The builders construct messages by keyword, which both rclpy message classes and rosbags
typestore classes accept, so one function serves the nodes (rclpy, the default) and the bag
writer (``rosbags_message_types()``). The readers only read attributes and accept either kind.

Conventions: stamps are int64 nanoseconds, quaternions ``[x, y, z, w]``, twists ``[w; v]``
(see ``screw_calib.core``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
import importlib
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from rosbags.interfaces import Nodetype
from rosbags.serde import SerdeError
from rosbags.typesys import get_typestore, Stores

from screw_calib.core.constants import split_stamp_ns, stamp_ns_from_time
from screw_calib.core.errors import DataError, ShapeError
from screw_calib.core.kinematics import (
    ArmModel, FloatArray, matrix_from_quaternion, quaternion_from_matrix, space_jacobian)
import yaml

#: Resolves a message type name such as ``'sensor_msgs/msg/Imu'`` to its class.
MessageTypes = Callable[[str], Any]

IMU_TYPE = 'sensor_msgs/msg/Imu'
JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'


@lru_cache(maxsize=None)
def rclpy_message_types(msgtype: str) -> Any:
    """Return the rclpy (rosidl Python) class of ``msgtype``, e.g. ``'sensor_msgs/msg/Imu'``."""
    package, kind, name = _split_msgtype(msgtype)
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def rosbags_message_types(typestore: Any = None) -> MessageTypes:
    """Return a resolver to rosbags typestore classes (ROS 2 Jazzy store by default)."""
    store = typestore if typestore is not None else jazzy_typestore()

    def resolve(msgtype: str) -> Any:
        return store.types[msgtype]

    return resolve


@lru_cache(maxsize=1)
def jazzy_typestore() -> Any:
    """Return the shared rosbags typestore for ROS 2 Jazzy."""
    return get_typestore(Stores.ROS2_JAZZY)


def deserialize_cdr(raw: bytes | memoryview, msgtype: str, typestore: Any = None) -> Any:
    """
    Deserialise CDR with rosbags, tolerating trailing bytes after the last field.

    rclpy's ``serialize_message`` (rmw_fastrtps) can return a buffer a few bytes longer than
    the message (seen: 8 bytes after an empty trailing sequence), which rosbags'
    ``deserialize_cdr`` rejects with 'CDR message size mismatch'; the fields themselves are
    complete, so they are read without the length check.

    """
    store = typestore if typestore is not None else jazzy_typestore()
    try:
        return store.deserialize_cdr(raw, msgtype)
    except SerdeError as err:
        if 'size mismatch' not in str(err):
            raise
    msgdef = store.get_msgdef(msgtype)
    func = msgdef.deserialize_cdr_le if raw[1] else msgdef.deserialize_cdr_be
    return func(memoryview(raw)[4:], 0, msgdef.cls, store)[0]


def serialize_rclpy_message(msg: Any, msgtype: str, typestore: Any = None) -> bytes:
    """
    CDR of an rclpy message, cut to its true length.

    ``rclpy.serialization.serialize_message`` can return a few bytes more than the message
    (seen: 8 after an empty trailing sequence of a JointState), which rosbags and other strict
    readers reject; what DDS puts on the wire (and raw subscriptions deliver) is exact. The
    length is found by deserialising with rosbags.

    """
    # rclpy is imported here only: identify imports io and runs without a ROS runtime
    from rclpy.serialization import serialize_message

    raw = serialize_message(msg)
    store = typestore if typestore is not None else jazzy_typestore()
    msgdef = store.get_msgdef(msgtype)
    func = msgdef.deserialize_cdr_le if raw[1] else msgdef.deserialize_cdr_be
    _, end = func(memoryview(raw)[4:], 0, msgdef.cls, store)
    return bytes(raw[:4 + end])


def reader_fielddefs() -> dict[str, Any]:
    """
    Return the rosbags field definitions of Jazzy Imu, JointState and the types inside them.

    Written out (test_messages checks they equal rosbags' Jazzy store) because importing the
    Jazzy store module imports every older store too.

    """
    def base(kind: str) -> tuple[Any, tuple[str, int]]:
        return (Nodetype.BASE, (kind, 0))

    def name(kind: str) -> tuple[Any, str]:
        return (Nodetype.NAME, kind)

    covariance = (Nodetype.ARRAY, (base('float64'), 9))
    doubles = (Nodetype.SEQUENCE, (base('float64'), 0))
    vector3 = name('geometry_msgs/msg/Vector3')
    return {
        'builtin_interfaces/msg/Time': ([], [('sec', base('int32')),
                                             ('nanosec', base('uint32'))]),
        'std_msgs/msg/Header': ([], [('stamp', name('builtin_interfaces/msg/Time')),
                                     ('frame_id', base('string'))]),
        'geometry_msgs/msg/Quaternion': ([], [(axis, base('float64')) for axis in 'xyzw']),
        'geometry_msgs/msg/Vector3': ([], [(axis, base('float64')) for axis in 'xyz']),
        IMU_TYPE: ([], [('header', name('std_msgs/msg/Header')),
                        ('orientation', name('geometry_msgs/msg/Quaternion')),
                        ('orientation_covariance', covariance),
                        ('angular_velocity', vector3),
                        ('angular_velocity_covariance', covariance),
                        ('linear_acceleration', vector3),
                        ('linear_acceleration_covariance', covariance)]),
        JOINT_STATE_TYPE: ([], [('header', name('std_msgs/msg/Header')),
                                ('name', (Nodetype.SEQUENCE, (base('string'), 0))),
                                ('position', doubles), ('velocity', doubles),
                                ('effort', doubles)]),
    }


@lru_cache(maxsize=1)
def reader_typestore() -> Any:
    """
    Return a small rosbags typestore with only the Jazzy Imu and JointState types.

    Building it takes an order of magnitude less time than rosbags' full Jazzy store, which
    every ``identify`` run would pay at start-up (``make bench-identify`` times both).

    """
    store = get_typestore(Stores.EMPTY)
    store.register(reader_fielddefs())
    return store


def _split_msgtype(msgtype: str) -> tuple[str, str, str]:
    parts = msgtype.split('/')
    if len(parts) != 3:
        raise ValueError(f"msgtype: expected 'package/msg/Name', got {msgtype!r}")
    return parts[0], parts[1], parts[2]


def _float_vector(value: ArrayLike, size: int, name: str) -> FloatArray:
    """Float64 vector of a fixed length; NaN/Inf pass through (a message may carry them)."""
    try:
        array = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ShapeError(f'{name}: expected {size} numbers, got {value!r}') from err
    if array.shape != (size,):
        raise ShapeError(f'{name}: expected {size} numbers, got shape {np.shape(value)}')
    return array


# --- stamps ------------------------------------------------------------------------------------

def time_from_stamp_ns(stamp_ns: int, types: MessageTypes = rclpy_message_types) -> Any:
    """
    ``builtin_interfaces/Time`` of an integer nanosecond stamp (floor division for sec).

    Raises
    ------
    DataError
        If the stamp is negative or beyond the int32 seconds range of ``Time``.

    """
    value = int(stamp_ns)
    sec, nanosec = split_stamp_ns(value)
    if not 0 <= sec < 2**31:
        raise DataError(f'stamp_ns: expected 0 <= stamp < 2**31 s, got {value} ns')
    return types('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)


def header(stamp_ns: int, frame_id: str, types: MessageTypes = rclpy_message_types) -> Any:
    """``std_msgs/Header`` with the given stamp [ns] and frame."""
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
    """Read the stamp, gyro, accelerometer and frame of a ``sensor_msgs/Imu``."""
    av = msg.angular_velocity
    la = msg.linear_acceleration
    return ImuSample(stamp_ns_from_time(msg.header.stamp),
                     np.array([av.x, av.y, av.z], dtype=np.float64),
                     np.array([la.x, la.y, la.z], dtype=np.float64),
                     str(msg.header.frame_id))


def _covariance(value: ArrayLike | float | None, name: str) -> FloatArray:
    """Row-major 3x3 covariance from None (unknown: zeros), a variance, a diagonal or a matrix."""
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


# --- poses ---------------------------------------------------------------------------------------

def _transform(pose: ArrayLike) -> FloatArray:
    array = np.asarray(pose, dtype=np.float64)
    if array.shape != (4, 4):
        raise ShapeError(f'pose: expected shape (4, 4), got {array.shape}')
    if not np.isfinite(array).all():
        raise ShapeError('pose: expected finite values, got NaN/Inf')
    return array


def pose_to_message(pose: ArrayLike, types: MessageTypes = rclpy_message_types) -> Any:
    """
    ``geometry_msgs/Pose`` of a 4x4 homogeneous transform (quaternion ``x, y, z, w``).

    Parameters
    ----------
    pose : array_like, shape (4, 4)
        Transform; position in m.
    types : callable
        Message class resolver.

    """
    transform = _transform(pose)
    q = quaternion_from_matrix(transform[:3, :3])
    p = transform[:3, 3]
    return types('geometry_msgs/msg/Pose')(
        position=types('geometry_msgs/msg/Point')(x=float(p[0]), y=float(p[1]), z=float(p[2])),
        orientation=types('geometry_msgs/msg/Quaternion')(x=float(q[0]), y=float(q[1]),
                                                          z=float(q[2]), w=float(q[3])))


def pose_stamped_to_message(pose: ArrayLike, stamp_ns: int, frame_id: str,
                            types: MessageTypes = rclpy_message_types) -> Any:
    """``geometry_msgs/PoseStamped`` of a 4x4 transform expressed in ``frame_id``."""
    return types('geometry_msgs/msg/PoseStamped')(header=header(stamp_ns, frame_id, types),
                                                  pose=pose_to_message(pose, types))


def pose_from_message(msg: Any) -> FloatArray:
    """
    4x4 transform of a ``geometry_msgs/Pose`` (or the ``pose`` of a ``PoseStamped``).

    Raises
    ------
    DataError
        If the quaternion has zero or non-finite norm.

    """
    pose = getattr(msg, 'pose', msg)
    o = pose.orientation
    q = np.array([o.x, o.y, o.z, o.w], dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if not np.isfinite(norm) or norm < 1e-9:
        raise DataError(f'pose.orientation: expected a unit quaternion, got {q.tolist()}')
    out = np.eye(4)
    out[:3, :3] = matrix_from_quaternion(q / norm)
    out[:3, 3] = [pose.position.x, pose.position.y, pose.position.z]
    return out


# --- Jacobians -----------------------------------------------------------------------------------

JACOBIAN_ROW_LABEL = 'twist'
JACOBIAN_COLUMN_LABEL = 'joint'


def jacobian_to_message(jacobian: ArrayLike, types: MessageTypes = rclpy_message_types) -> Any:
    """
    ``std_msgs/Float64MultiArray`` of a Jacobian, row-major with a labelled layout.

    Parameters
    ----------
    jacobian : array_like, shape (6, n)
        Rows ``[wx wy wz vx vy vz]`` (angular first, rad/s and m/s per unit joint rate),
        one column per joint in chain order.
    types : callable
        Message class resolver.

    Returns
    -------
    std_msgs/Float64MultiArray
        ``layout.dim[0]`` = ('twist', 6, 6 n), ``layout.dim[1]`` = ('joint', n, n).

    """
    array = np.asarray(jacobian, dtype=np.float64)
    if array.ndim != 2 or array.shape[0] != 6:
        raise ShapeError(f'jacobian: expected shape (6, n), got {array.shape}')
    n = array.shape[1]
    dim = types('std_msgs/msg/MultiArrayDimension')
    layout = types('std_msgs/msg/MultiArrayLayout')(
        dim=[dim(label=JACOBIAN_ROW_LABEL, size=6, stride=6 * n),
             dim(label=JACOBIAN_COLUMN_LABEL, size=n, stride=n)],
        data_offset=0)
    return types('std_msgs/msg/Float64MultiArray')(layout=layout,
                                                   data=np.ascontiguousarray(array).reshape(-1))


def jacobian_from_message(msg: Any) -> FloatArray:
    """
    Jacobian, shape (6, n), of a ``Float64MultiArray`` written by ``jacobian_to_message``.

    Raises
    ------
    ShapeError
        If the layout is not ('twist', 6) x ('joint', n) or the data length differs.

    """
    dims = list(msg.layout.dim)
    labels = [(d.label, int(d.size)) for d in dims]
    if len(dims) != 2 or labels[0] != (JACOBIAN_ROW_LABEL, 6) or dims[1].label != \
            JACOBIAN_COLUMN_LABEL:
        raise ShapeError(f"jacobian layout: expected [('twist', 6), ('joint', n)], got {labels}")
    n = labels[1][1]
    data = np.asarray(msg.data, dtype=np.float64)[int(msg.layout.data_offset):]
    if data.size != 6 * n:
        raise ShapeError(f'jacobian data: expected {6 * n} values, got {data.size}')
    return data.reshape(6, n).copy()


# --- markers -------------------------------------------------------------------------------------

def model_markers(model: ArmModel, stamp_ns: int = 0, positions: ArrayLike | None = None,
                  axis_length_m: float = 0.1, namespace: str = 'screw_axes',
                  types: MessageTypes = rclpy_message_types) -> Any:
    """
    ``visualization_msgs/MarkerArray``: an arrow along every joint axis and its name.

    Parameters
    ----------
    model : ArmModel
        Arm whose axes are drawn, in ``model.reference_frame``.
    stamp_ns : int
        Header stamp [ns]; 0 means "latest" for RViz.
    positions : array_like, shape (n,), optional
        Joint positions; the axes are drawn where they are at this pose (columns of the
        space Jacobian). Default: home.
    axis_length_m : float
        Arrow length [m]; revolute arrows are centred on the axis point.
    namespace : str
        Marker namespace.
    types : callable
        Message class resolver.

    Returns
    -------
    visualization_msgs/MarkerArray
        Markers ``2 i`` (ARROW) and ``2 i + 1`` (TEXT_VIEW_FACING) for joint ``i``.

    """
    if not (np.isfinite(axis_length_m) and axis_length_m > 0.0):
        raise ValueError(f'axis_length_m: expected > 0, got {axis_length_m}')
    q = model.home if positions is None else model.positions_vector(positions)
    screws = space_jacobian(model, q).T
    marker = types('visualization_msgs/msg/Marker')
    point = types('geometry_msgs/msg/Point')
    vector3 = types('geometry_msgs/msg/Vector3')
    color = types('std_msgs/msg/ColorRGBA')
    duration = types('builtin_interfaces/msg/Duration')
    identity = pose_to_message(np.eye(4), types)
    markers = []
    for i, (joint, screw) in enumerate(zip(model.joints, screws)):
        if joint.type == 'revolute':
            axis = screw[:3]
            centre = np.cross(axis, screw[3:])
        else:
            axis = screw[3:]
            centre = np.zeros(3)
        start = centre - 0.5 * axis_length_m * axis
        end = centre + 0.5 * axis_length_m * axis
        common = {'header': header(stamp_ns, model.reference_frame, types), 'ns': namespace,
                  'action': 0, 'pose': identity, 'lifetime': duration(sec=0, nanosec=0),
                  'frame_locked': False, 'mesh_resource': '',
                  'mesh_use_embedded_materials': False,
                  'mesh_file': types('visualization_msgs/msg/MeshFile')(
                      filename='', data=np.zeros(0, dtype=np.uint8))}
        shade = color(r=0.1, g=0.4, b=1.0, a=1.0) if joint.type == 'revolute' else \
            color(r=1.0, g=0.5, b=0.0, a=1.0)
        markers.append(marker(
            id=2 * i, type=0, scale=vector3(x=0.005, y=0.012, z=0.02), color=shade,
            points=[point(x=float(v[0]), y=float(v[1]), z=float(v[2])) for v in (start, end)],
            colors=[], text='', texture_resource='', texture=_empty_image(types),
            uv_coordinates=[], **common))
        label = dict(common)
        label['pose'] = pose_to_message(np.block([[np.eye(3), end[:, None]],
                                                  [np.zeros((1, 3)), np.ones((1, 1))]]), types)
        markers.append(marker(
            id=2 * i + 1, type=9, scale=vector3(x=0.0, y=0.0, z=0.02),
            color=color(r=1.0, g=1.0, b=1.0, a=1.0), points=[], colors=[],
            text=joint.name, texture_resource='', texture=_empty_image(types),
            uv_coordinates=[], **label))
    return types('visualization_msgs/msg/MarkerArray')(markers=markers)


def _empty_image(types: MessageTypes) -> Any:
    return types('sensor_msgs/msg/CompressedImage')(
        header=header(0, '', types), format='', data=np.zeros(0, dtype=np.uint8))


#: ``diagnostic_msgs/DiagnosticStatus`` levels of the accuracy status.
DIAGNOSTIC_OK, DIAGNOSTIC_WARN = 0, 1


def accuracy_to_message(section: dict, name: str, stamp_ns: int = 0,
                        types: MessageTypes = rclpy_message_types) -> Any:
    """
    Build a ``diagnostic_msgs/DiagnosticArray`` of a calibration's ``accuracy`` section.

    One status named ``name`` (hardware id ``screw_calib``): level WARN when the verification
    failed (``misfit_joints`` named), else OK; the message gives ``tip_rms_mm``; every key of
    the section is a key-value pair (lists and mappings as YAML flow text), so
    ``rqt_runtime_monitor`` and the diagnostic aggregator show it like any health figure.

    Parameters
    ----------
    section : dict
        The ``accuracy`` section (``AccuracyEstimate.to_dict`` or the file's).
    name : str
        Status name, e.g. the node's fully qualified name.
    stamp_ns : int
        Header stamp [ns].
    types : callable
        Message class resolver (rclpy by default, ``rosbags_message_types()`` for bags).

    """
    values = []
    for key, value in section.items():
        text = value if isinstance(value, str) else yaml.safe_dump(
            value, default_flow_style=True, width=10 ** 6).strip().removesuffix('...').strip()
        values.append(types('diagnostic_msgs/msg/KeyValue')(key=str(key), value=text))
    failed = bool(section.get('misfit_joints'))
    status = types('diagnostic_msgs/msg/DiagnosticStatus')(
        level=bytes([DIAGNOSTIC_WARN if failed else DIAGNOSTIC_OK]), name=name,
        message=(f"estimated tip RMS error {float(section['tip_rms_mm']):.3f} mm"
                 + ('; verification misfit at ' + ', '.join(section['misfit_joints'])
                    if failed else '')),
        hardware_id='screw_calib', values=values)
    return types('diagnostic_msgs/msg/DiagnosticArray')(
        header=header(stamp_ns, '', types), status=[status])
