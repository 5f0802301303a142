"""
CDR codecs of the package, the only module that reads or writes CDR bytes itself.

``sensor_msgs/Imu`` and ``sensor_msgs/JointState`` are decoded and encoded in bulk with numpy;
``JointState`` and ``geometry_msgs/PoseStamped`` one at a time for the 1 kHz tip-pose path.

rosbags' generic deserialiser builds one Python object per message and field (about 3 s for a
100 s, 1 kHz bag here). The decoders group messages whose byte layout is identical (same
length, byte order, ``frame_id`` and, for JointState, joint names) and read every numeric field
of a group with one ``numpy`` view. The bulk encoders serialise one template message and patch
the stamps and numbers of every sample into copies of it (bag writing, simulated streams).

CDR (XCDR1, as rmw_fastrtps writes it): a 4-byte encapsulation header (``00 00`` big endian or
``00 01`` little endian, then 2 option bytes), then the body; primitives are aligned to their
size relative to the start of the body. A string is ``uint32`` length (with the terminating NUL)
then the bytes; a sequence is a ``uint32`` count then the elements.

Every decoder checks the first message of each layout group against a reference deserialiser
when one is given and raises ``FastPathError`` on any doubt, so the caller can fall back to the
generic path.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import struct
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from screw_calib.core.constants import NS_PER_S, split_stamp_ns, stamp_ns_from_time
from screw_calib.core.errors import BagError, DataError, ShapeError
from screw_calib.core.kinematics import FloatArray
from screw_calib.io.messages import (
    imu_to_message, IMU_TYPE, jazzy_typestore, joint_state_to_message, JOINT_STATE_TYPE,
    rosbags_message_types)

HEADER_BYTES = 4
#: Body offset of the first field after Header's stamp: the frame_id length.
FRAME_ID_OFFSET = 8
#: Imu doubles after the frame_id: orientation(4), covariance(9), angular velocity(3),
#: covariance(9), linear acceleration(3), covariance(9).
IMU_DOUBLES = 37
IMU_GYRO_COLUMN = 13
IMU_ACCEL_COLUMN = 25
IMU_ORIENTATION_COVARIANCE_COLUMN = 4
MAX_LAYOUTS = 256

Deserialize = Callable[[bytes], Any]


class FastPathError(BagError):
    """The bulk decoder met a layout it does not handle or disagreed with the reference."""


@dataclass(frozen=True)
class ImuBatch:
    """
    Decoded ``sensor_msgs/Imu`` messages, in input order.

    Attributes
    ----------
    stamp_ns : numpy.ndarray of int64, shape (N,)
        Header stamps [ns].
    gyro : numpy.ndarray, shape (N, 3)
        Angular velocity [rad/s].
    accel : numpy.ndarray, shape (N, 3)
        Linear acceleration (specific force) [m/s^2].
    orientation_covariance0 : numpy.ndarray, shape (N,)
        ``orientation_covariance[0]`` (-1 when the IMU gives no orientation).
    frame_ids : tuple of str
        Distinct ``header.frame_id`` values.
    frame_index : numpy.ndarray of int, shape (N,)
        Index into ``frame_ids`` per message.

    """

    stamp_ns: NDArray[np.int64]
    gyro: FloatArray
    accel: FloatArray
    orientation_covariance0: FloatArray
    frame_ids: tuple[str, ...]
    frame_index: NDArray[np.intp]


@dataclass(frozen=True)
class JointStateBatch:
    """
    Decoded ``sensor_msgs/JointState`` messages, grouped by joint-name list.

    Attributes
    ----------
    stamp_ns : numpy.ndarray of int64, shape (M,)
        Header stamps [ns], input order.
    layout_index : numpy.ndarray of int, shape (M,)
        Index into ``names`` / ``positions`` per message.
    names : tuple of tuple of str
        Distinct joint-name lists (in message order).
    positions : tuple of numpy.ndarray
        Per name list, positions of its messages in input order, shape (count, len(names)).

    """

    stamp_ns: NDArray[np.int64]
    layout_index: NDArray[np.intp]
    names: tuple[tuple[str, ...], ...]
    positions: tuple[FloatArray, ...]


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


def _group_by_length(raws: Sequence[bytes | memoryview]
                     ) -> list[tuple[NDArray[np.intp], NDArray[np.uint8]]]:
    """Split messages by byte length: (message indices, rows of shape (k, length)) per length."""
    lengths = np.array(list(map(len, raws)), dtype=np.int64).reshape(-1)
    groups = []
    for length in np.unique(lengths):
        index = np.flatnonzero(lengths == length)
        if index.size == lengths.size:
            data = b''.join(raws)
        else:
            data = b''.join([raws[i] for i in index])
        rows = np.frombuffer(data, dtype=np.uint8).reshape(index.size, int(length))
        groups.append((index, rows))
    return groups


def _little_endian(rows: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Byte order per row from the encapsulation header; FastPathError for non-XCDR1 data."""
    if rows.shape[1] < HEADER_BYTES + FRAME_ID_OFFSET + 4:
        raise FastPathError(f'CDR: expected at least 16 bytes, got {rows.shape[1]}')
    if (rows[:, 0] != 0).any() or (rows[:, 1] > 1).any():
        bad = int(np.flatnonzero((rows[:, 0] != 0) | (rows[:, 1] > 1))[0])
        raise FastPathError('CDR: expected plain CDR encapsulation 00 00 or 00 01, got '
                            f'{rows[bad, 0]:02x} {rows[bad, 1]:02x}')
    return rows[:, 1] == 1


def _column(rows: NDArray[np.uint8], start: int, count: int, code: str, little: bool
            ) -> NDArray[Any]:
    """Read ``count`` values of numpy type ``code`` at byte ``start`` of each row, native order."""
    size = np.dtype(code).itemsize
    block = np.ascontiguousarray(rows[:, start:start + size * count])
    dtype = np.dtype(code).newbyteorder('<' if little else '>')
    return block.view(dtype).reshape(rows.shape[0], count).astype(np.dtype(code), copy=False)


def _stamps(rows: NDArray[np.uint8], little: bool) -> NDArray[np.int64]:
    sec = _column(rows, HEADER_BYTES, 1, 'i4', little)[:, 0].astype(np.int64)
    nanosec = _column(rows, HEADER_BYTES + 4, 1, 'u4', little)[:, 0].astype(np.int64)
    return sec * NS_PER_S + nanosec


def _uint32(raw: bytes | memoryview, body_offset: int, little: bool) -> int:
    try:
        return struct.unpack_from('<I' if little else '>I', raw, HEADER_BYTES + body_offset)[0]
    except struct.error as err:
        raise FastPathError(f'CDR: expected a uint32 at body offset {body_offset}, got the end '
                            f'of a {len(raw)}-byte message') from err


def _string(raw: bytes | memoryview, body_offset: int, little: bool) -> tuple[str, int]:
    """Read a CDR string at ``body_offset`` (4-aligned); return it and the offset after it."""
    offset = _align(body_offset, 4)
    size = _uint32(raw, offset, little)
    start = HEADER_BYTES + offset + 4
    if size < 1 or start + size > len(raw) or raw[start + size - 1] != 0:
        raise FastPathError(f'CDR string at body offset {offset}: bad length {size}')
    try:
        text = bytes(raw[start:start + size - 1]).decode('utf-8')
    except UnicodeDecodeError as err:
        raise FastPathError(f'CDR string at body offset {offset}: expected UTF-8, got '
                            f'{bytes(raw[start:start + size - 1])!r:.80}') from err
    return text, offset + 4 + size


def _same(a: float, b: float) -> bool:
    return a == b or (a != a and b != b)


def decode_imu(raws: Sequence[bytes | memoryview],
               reference: Deserialize | None = None) -> ImuBatch:
    """
    Decode ``sensor_msgs/Imu`` CDR messages in bulk.

    Parameters
    ----------
    raws : sequence of bytes
        Serialised messages (with encapsulation header), N of them.
    reference : callable, optional
        Generic deserialiser ``raw -> message``; when given, the first message of every layout
        group is decoded both ways and compared.

    Returns
    -------
    ImuBatch

    Raises
    ------
    FastPathError
        On an unexpected layout or a disagreement with ``reference``.

    """
    n = len(raws)
    stamp = np.empty(n, dtype=np.int64)
    gyro = np.empty((n, 3))
    accel = np.empty((n, 3))
    cov0 = np.empty(n)
    frame_index = np.empty(n, dtype=np.intp)
    frames: dict[str, int] = {}
    for index, rows in _group_by_length(raws):
        little = _little_endian(rows)
        frame_len = np.where(little, _column(rows, 12, 1, 'u4', True)[:, 0],
                             _column(rows, 12, 1, 'u4', False)[:, 0]).astype(np.int64)
        key = frame_len * 2 + little
        for value in np.unique(key):
            select = np.flatnonzero(key == value)
            sub = rows if select.size == rows.shape[0] else rows[select]
            size = int(value // 2)
            is_little = bool(value % 2)
            data_offset = HEADER_BYTES + _align(FRAME_ID_OFFSET + 4 + size, 8)
            if size < 1 or data_offset + 8 * IMU_DOUBLES > rows.shape[1]:
                raise FastPathError(f'Imu CDR: frame_id length {size} does not fit a '
                                    f'{rows.shape[1]}-byte message')
            target = index[select]
            stamp[target] = _stamps(sub, is_little)
            gyro[target] = _column(sub, data_offset + 8 * IMU_GYRO_COLUMN, 3, 'f8', is_little)
            accel[target] = _column(sub, data_offset + 8 * IMU_ACCEL_COLUMN, 3, 'f8',
                                    is_little)
            cov0[target] = _column(sub, data_offset + 8 * IMU_ORIENTATION_COVARIANCE_COLUMN, 1,
                                   'f8', is_little)[:, 0]
            if (sub[:, 16 + size - 1] != 0).any():
                raise FastPathError('Imu CDR: frame_id is not NUL-terminated')
            names = sub[:, 16:16 + size - 1]
            if size == 1 or (names == names[0]).all():
                unique, inverse = names[:1], np.zeros(select.size, dtype=np.intp)
            else:
                unique, inverse = np.unique(names, axis=0, return_inverse=True)
            codes = []
            for row in unique:
                text = row.tobytes().decode('utf-8', errors='replace')
                codes.append(frames.setdefault(text, len(frames)))
            frame_index[target] = np.asarray(codes, dtype=np.intp)[inverse.reshape(-1)]
            if reference is not None:
                _check_imu(raws[int(target[0])], reference, stamp[target[0]],
                           gyro[target[0]], accel[target[0]],
                           list(frames)[frame_index[target[0]]])
    return ImuBatch(stamp, gyro, accel, cov0, tuple(frames), frame_index)


def _check_imu(raw: bytes | memoryview, reference: Deserialize, stamp_ns: int,
               gyro: FloatArray, accel: FloatArray, frame_id: str) -> None:
    msg = reference(bytes(raw))
    expected = [msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z,
                msg.linear_acceleration.x, msg.linear_acceleration.y,
                msg.linear_acceleration.z]
    got = list(gyro) + list(accel)
    ref_stamp = stamp_ns_from_time(msg.header.stamp)
    if (ref_stamp != stamp_ns or msg.header.frame_id != frame_id
            or not all(_same(a, b) for a, b in zip(expected, got))):
        raise FastPathError('Imu CDR: bulk decoder disagrees with the generic deserialiser '
                            f'(stamp {stamp_ns} vs {ref_stamp}, frame {frame_id!r} vs '
                            f'{msg.header.frame_id!r})')


def _joint_state_spans(raw: bytes | memoryview, little: bool
                       ) -> tuple[tuple[str, ...], list[tuple[int, int]], int]:
    """
    Names, the body-offset spans of the bytes that fix the layout, body offset of positions.

    The significant spans are the frame_id, the name strings with their lengths and counts
    and the position count; alignment padding is left out because rmw_fastrtps leaves it
    uninitialised (it differs between otherwise identical messages).

    """
    spans = []
    start = FRAME_ID_OFFSET
    _, offset = _string(raw, FRAME_ID_OFFSET, little)
    spans.append((start, offset))
    offset = _align(offset, 4)
    count = _uint32(raw, offset, little)
    spans.append((offset, offset + 4))
    offset += 4
    if count > len(raw):
        raise FastPathError(f'JointState CDR: name count {count} exceeds the message')
    names = []
    for _ in range(count):
        start = _align(offset, 4)
        name, offset = _string(raw, offset, little)
        spans.append((start, offset))
        names.append(name)
    offset = _align(offset, 4)
    n_position = _uint32(raw, offset, little)
    spans.append((offset, offset + 4))
    if n_position != count:
        raise FastPathError(f'JointState CDR: {count} names but {n_position} positions')
    data = _align(offset + 4, 8) if count else offset + 4
    if HEADER_BYTES + data + 8 * count > len(raw):
        raise FastPathError('JointState CDR: positions exceed the message')
    return tuple(names), spans, data


def _joint_state_layout(raw: bytes | memoryview, little: bool
                        ) -> tuple[tuple[str, ...], NDArray[np.intp], int]:
    """Names, the significant byte columns (message offsets), body offset of the positions."""
    names, spans, data = _joint_state_spans(raw, little)
    columns = np.concatenate([np.arange(a, b) for a, b in spans]) + HEADER_BYTES
    return names, columns, data


def decode_joint_states(raws: Sequence[bytes | memoryview],
                        reference: Deserialize | None = None) -> JointStateBatch:
    """
    Decode ``sensor_msgs/JointState`` CDR messages in bulk (positions only).

    Parameters
    ----------
    raws : sequence of bytes
        Serialised messages, M of them; any name order, velocity/effort present or not.
    reference : callable, optional
        Generic deserialiser for the self-check of the first message of every layout.

    Returns
    -------
    JointStateBatch

    Raises
    ------
    FastPathError
        On an unexpected layout, too many distinct layouts, or a disagreement with
        ``reference``.

    """
    m = len(raws)
    stamp = np.empty(m, dtype=np.int64)
    layout_index = np.empty(m, dtype=np.intp)
    layouts: dict[tuple[str, ...], list[tuple[NDArray[np.intp], FloatArray]]] = {}
    n_groups = 0
    for index, rows in _group_by_length(raws):
        little_rows = _little_endian(rows)
        remaining = np.arange(index.size)
        while remaining.size:
            n_groups += 1
            if n_groups > MAX_LAYOUTS:
                raise FastPathError(f'JointState CDR: more than {MAX_LAYOUTS} layouts')
            first = int(remaining[0])
            little = bool(little_rows[first])
            raw = rows[first].tobytes()
            names, columns, data_offset = _joint_state_layout(raw, little)
            match = ((rows[remaining][:, columns] == rows[first, columns]).all(axis=1)
                     & (little_rows[remaining] == little))
            select = remaining[match]
            remaining = remaining[~match]
            sub = rows if select.size == rows.shape[0] else rows[select]
            target = index[select]
            stamp[target] = _stamps(sub, little)
            positions = _column(sub, HEADER_BYTES + data_offset, len(names), 'f8', little)
            if reference is not None:
                _check_joint_state(raw, reference, int(stamp[target[0]]), names, positions[0])
            layouts.setdefault(names, []).append((target, positions))
    names_list = tuple(layouts)
    positions_list = []
    for code, names in enumerate(names_list):
        parts = layouts[names]
        target = np.concatenate([t for t, _ in parts])
        values = np.concatenate([p for _, p in parts]).reshape(target.size, len(names))
        order = np.argsort(target, kind='stable')
        layout_index[target] = code
        positions_list.append(values[order])
    return JointStateBatch(stamp, layout_index, names_list, tuple(positions_list))


def _check_joint_state(raw: bytes, reference: Deserialize, stamp_ns: int,
                       names: tuple[str, ...], positions: FloatArray) -> None:
    msg = reference(raw)
    ref_stamp = stamp_ns_from_time(msg.header.stamp)
    if (ref_stamp != stamp_ns or tuple(msg.name) != names
            or len(msg.position) != len(positions)
            or not all(_same(a, b) for a, b in zip(msg.position, positions))):
        raise FastPathError('JointState CDR: bulk decoder disagrees with the generic '
                            f'deserialiser (stamp {stamp_ns} vs {ref_stamp}, names {names} '
                            f'vs {tuple(msg.name)})')


# --- bulk encoders -------------------------------------------------------------------------------

def _patch_stamps(rows: NDArray[np.uint8], stamp_ns: NDArray[np.int64]) -> None:
    sec, nanosec = np.divmod(np.asarray(stamp_ns, dtype=np.int64), NS_PER_S)
    if sec.size and (sec.min() < 0 or sec.max() >= 2**31):
        raise BagError('stamp_ns: expected 0 <= stamp < 2**31 s for builtin_interfaces/Time')
    rows[:, HEADER_BYTES:HEADER_BYTES + 4] = sec.astype('<i4').view(np.uint8).reshape(-1, 4)
    rows[:, HEADER_BYTES + 4:HEADER_BYTES + 8] = nanosec.astype('<u4').view(
        np.uint8).reshape(-1, 4)


def _patch_doubles(rows: NDArray[np.uint8], start: int, values: FloatArray) -> None:
    count = values.shape[1]
    rows[:, start:start + 8 * count] = np.ascontiguousarray(values, dtype='<f8').view(
        np.uint8).reshape(rows.shape[0], 8 * count)


def encode_imu(template: bytes, stamp_ns: NDArray[np.int64], gyro: FloatArray,
               accel: FloatArray) -> NDArray[np.uint8]:
    """
    Little-endian ``sensor_msgs/Imu`` CDR for many samples from one serialised template.

    Parameters
    ----------
    template : bytes
        One message as rosbags serialises it (little endian); its frame_id, orientation and
        covariances are kept, its stamp and vectors replaced.
    stamp_ns : numpy.ndarray of int64, shape (N,)
        Header stamps [ns].
    gyro, accel : numpy.ndarray, shape (N, 3)
        Angular velocity [rad/s] and specific force [m/s^2].

    Returns
    -------
    numpy.ndarray of uint8, shape (N, len(template))
        Row ``i`` is message ``i``, byte for byte what rosbags would write.

    """
    raw = bytes(template)
    if raw[:2] != b'\x00\x01':
        raise FastPathError('Imu template: expected little-endian CDR')
    _, after_frame = _string(raw, FRAME_ID_OFFSET, True)
    data_offset = HEADER_BYTES + _align(after_frame, 8)
    if data_offset + 8 * IMU_DOUBLES != len(raw):
        raise FastPathError('Imu template: unexpected length')
    rows = np.tile(np.frombuffer(raw, dtype=np.uint8), (len(stamp_ns), 1))
    _patch_stamps(rows, stamp_ns)
    _patch_doubles(rows, data_offset + 8 * IMU_GYRO_COLUMN, np.asarray(gyro, dtype=float))
    _patch_doubles(rows, data_offset + 8 * IMU_ACCEL_COLUMN, np.asarray(accel, dtype=float))
    return rows


def encode_joint_states(template: bytes, stamp_ns: NDArray[np.int64], positions: FloatArray,
                        velocities: FloatArray | None = None) -> NDArray[np.uint8]:
    """
    Little-endian ``sensor_msgs/JointState`` CDR for many samples with the template's names.

    Parameters
    ----------
    template : bytes
        One message as rosbags serialises it; names, frame and effort are kept, and the
        velocities too unless ``velocities`` is given.
    stamp_ns : numpy.ndarray of int64, shape (M,)
        Header stamps [ns].
    positions : numpy.ndarray, shape (M, n)
        Positions in the template's name order.
    velocities : numpy.ndarray, shape (M, n), optional
        Velocities in the same order; the template must then hold n velocities.

    Returns
    -------
    numpy.ndarray of uint8, shape (M, len(template))

    """
    raw = bytes(template)
    if raw[:2] != b'\x00\x01':
        raise FastPathError('JointState template: expected little-endian CDR')
    names, _, data_offset = _joint_state_layout(raw, True)
    values = np.asarray(positions, dtype=float).reshape(len(stamp_ns), -1)
    if values.shape[1] != len(names):
        raise FastPathError(f'JointState template: {len(names)} names, '
                            f'{values.shape[1]} position columns')
    velocity_offset = 0
    if velocities is not None and names:
        # position doubles, then the velocity count (4-aligned) and doubles (8-aligned)
        count_offset = data_offset + 8 * len(names)
        if _uint32(raw, count_offset, True) != len(names):
            raise FastPathError(f'JointState template: expected {len(names)} velocities, got '
                                f'{_uint32(raw, count_offset, True)}')
        velocity_offset = _align(count_offset + 4, 8)
    rows = np.tile(np.frombuffer(raw, dtype=np.uint8), (len(stamp_ns), 1))
    _patch_stamps(rows, stamp_ns)
    if names:
        _patch_doubles(rows, HEADER_BYTES + data_offset, values)
    if velocity_offset:
        _patch_doubles(rows, HEADER_BYTES + velocity_offset,
                       np.asarray(velocities, dtype=float).reshape(values.shape))
    return rows


class ImuBatchEncoder:
    """
    ``sensor_msgs/Imu`` CDR of many samples of one IMU (REP-145: no orientation).

    For publishers of simulated or recorded streams (``Publisher.publish(bytes)``): the template
    is serialised once, each batch is patched in with numpy (``encode_imu``).

    Parameters
    ----------
    frame_id : str
        ``header.frame_id`` of every message.
    gyro_covariance, accel_covariance : float or array_like
        Variance (scalar, diagonal (3,) or matrix (3, 3)) [(rad/s)^2], [(m/s^2)^2].

    """

    def __init__(self, frame_id: str, gyro_covariance: ArrayLike | float,
                 accel_covariance: ArrayLike | float) -> None:
        """Serialise the template message."""
        store = jazzy_typestore()
        message = imu_to_message(0, np.zeros(3), np.zeros(3), frame_id, gyro_covariance,
                                 accel_covariance, types=rosbags_message_types(store))
        self._template = bytes(store.serialize_cdr(message, IMU_TYPE))

    def encode(self, stamp_ns: NDArray[np.int64], gyro: FloatArray,
               accel: FloatArray) -> list[bytes]:
        """
        Return one CDR message per sample.

        Parameters
        ----------
        stamp_ns : numpy.ndarray of int64, shape (N,)
            Header stamps [ns].
        gyro, accel : numpy.ndarray, shape (N, 3)
            Angular velocity [rad/s] and specific force [m/s^2].

        """
        return [row.tobytes() for row in encode_imu(self._template, stamp_ns, gyro, accel)]


class JointStateBatchEncoder:
    """
    ``sensor_msgs/JointState`` CDR of many samples of one chain (positions and velocities).

    Parameters
    ----------
    names : sequence of str
        Joint names, in message order.

    """

    def __init__(self, names: Sequence[str]) -> None:
        """Serialise the template message."""
        store = jazzy_typestore()
        zeros = np.zeros(len(names))
        message = joint_state_to_message(0, names, zeros, zeros,
                                         types=rosbags_message_types(store))
        self._template = bytes(store.serialize_cdr(message, JOINT_STATE_TYPE))

    def encode(self, stamp_ns: NDArray[np.int64], positions: FloatArray,
               velocities: FloatArray) -> list[bytes]:
        """
        Return one CDR message per sample.

        Parameters
        ----------
        stamp_ns : numpy.ndarray of int64, shape (M,)
            Header stamps [ns].
        positions, velocities : numpy.ndarray, shape (M, n)
            Joint positions [rad or m] and velocities [rad/s or m/s], in name order.

        """
        rows = encode_joint_states(self._template, stamp_ns, positions, velocities)
        return [row.tobytes() for row in rows]


def stamp_ns_from_cdr(raw: bytes | memoryview) -> int:
    """
    Header stamp [ns] of a serialised message whose first field is ``std_msgs/Header``.

    Reads the CDR encapsulation (byte 1: 0 big endian, 1 little endian) then
    ``int32 sec, uint32 nanosec``.

    Raises
    ------
    FastPathError
        If ``raw`` is shorter than the encapsulation and the stamp (12 bytes).

    """
    if len(raw) < HEADER_BYTES + 8:
        raise FastPathError(f'raw message: expected at least 12 bytes of CDR, got {len(raw)}')
    sec, nanosec = struct.unpack_from('<iI' if raw[1] & 1 else '>iI', raw, HEADER_BYTES)
    return sec * NS_PER_S + nanosec


# --- one message at a time (the identifier's 1 kHz tip-pose path) -------------------------------

class JointStateDecoder:
    """
    Decode one ``sensor_msgs/JointState`` CDR message at a time, layouts cached.

    A stream's messages share one layout (frame_id, names, counts); only the stamp and the
    numbers change. The first message of each layout is parsed in full (and checked against
    ``reference`` when given); later ones are recognised by comparing the layout's
    significant bytes and read with ``struct``, about 3 us instead of rclpy's ~30 us.

    Parameters
    ----------
    reference : callable, optional
        Generic deserialiser (``raw -> message``) for the self-check of each new layout.

    """

    def __init__(self, reference: Deserialize | None = None) -> None:
        """Start with no known layout."""
        self._reference = reference
        self._layouts: dict[tuple[int, bool], list[tuple[tuple[tuple[int, int, bytes], ...],
                                                         tuple[str, ...], str, int]]] = {}
        self._count = 0

    def decode(self, raw: bytes) -> tuple[int, tuple[str, ...], tuple[float, ...]]:
        """
        Return ``(stamp_ns, names, positions)`` of one serialised JointState.

        Parameters
        ----------
        raw : bytes
            One CDR message (XCDR1, either byte order).

        Returns
        -------
        stamp_ns : int
            Header stamp [ns] (negative seconds allowed, as ``builtin_interfaces/Time``).
        names : tuple of str
            Joint names, in message order.
        positions : tuple of float
            Positions, same order and length as ``names``.

        Raises
        ------
        FastPathError
            On a layout the decoder does not handle (names and positions of different
            lengths, big-endian cross-check failure, too many layouts...) or a disagreement
            with ``reference``; the caller falls back to the generic deserialiser.

        """
        if len(raw) < HEADER_BYTES + FRAME_ID_OFFSET + 4 or raw[0] != 0 or raw[1] > 1:
            raise FastPathError('JointState CDR: expected plain CDR encapsulation and at least '
                                f'16 bytes, got {bytes(raw[:2]).hex()} and {len(raw)} bytes')
        little = raw[1] == 1
        key = (len(raw), little)
        for checks, names, code, offset in self._layouts.get(key, ()):
            if all(raw[a:b] == ref for a, b, ref in checks):
                break
        else:
            checks, names, code, offset = self._learn(raw, little)
        values = struct.unpack_from(code, raw, 4)
        sec, nanosec = values[0], values[1]
        return sec * NS_PER_S + nanosec, names, values[2:]

    def _learn(self, raw: bytes, little: bool
               ) -> tuple[tuple[tuple[int, int, bytes], ...], tuple[str, ...], str, int]:
        if self._count >= MAX_LAYOUTS:
            raise FastPathError(f'JointState CDR: more than {MAX_LAYOUTS} layouts')
        names, spans, data = _joint_state_spans(raw, little)
        merged: list[list[int]] = []
        for a, b in spans:
            if merged and merged[-1][1] == a:
                merged[-1][1] = b
            else:
                merged.append([a, b])
        checks = tuple((a + HEADER_BYTES, b + HEADER_BYTES,
                        bytes(raw[a + HEADER_BYTES:b + HEADER_BYTES])) for a, b in merged)
        endian = '<' if little else '>'
        # From byte 4 (the body): int32 sec, uint32 nanosec, skip to the positions, n doubles.
        code = f'{endian}iI{data - 8}x{len(names)}d'
        if self._reference is not None:
            sec, nanosec, *positions = struct.unpack_from(code, raw, 4)
            _check_joint_state(bytes(raw), self._reference, sec * NS_PER_S + nanosec,
                               names, np.asarray(positions, dtype=np.float64))
        entry = (checks, names, code, data)
        self._layouts.setdefault((len(raw), little), []).append(entry)
        self._count += 1
        return entry


class PoseStampedEncoder:
    """
    Serialise ``geometry_msgs/PoseStamped`` to little-endian CDR with one ``struct`` call.

    About 2 us per message instead of ~35 us for building the message object and letting
    rclpy serialise it; the bytes are published with ``Publisher.publish(raw)``.

    Parameters
    ----------
    frame_id : str
        ``header.frame_id`` of every message.

    """

    def __init__(self, frame_id: str) -> None:
        """Precompute the layout for ``frame_id``."""
        encoded = frame_id.encode('utf-8') + b'\0'
        after_frame = FRAME_ID_OFFSET + 4 + len(encoded)
        padding = _align(after_frame, 8) - after_frame
        self.frame_id = frame_id
        self._prefix = encoded
        self._struct = struct.Struct(f'<4siII{len(encoded)}s{padding}x7d')

    def encode(self, stamp_ns: int, position: Sequence[float],
               quaternion: Sequence[float]) -> bytes:
        """
        Return the CDR bytes of one pose.

        Parameters
        ----------
        stamp_ns : int
            Header stamp [ns]; its seconds must fit int32.
        position : sequence of float, length 3
            Position [m].
        quaternion : sequence of float, length 4
            Orientation ``[x, y, z, w]``.

        Returns
        -------
        bytes
            The CDR message, ready for ``Publisher.publish``.

        Raises
        ------
        ShapeError
            If ``position`` or ``quaternion`` has the wrong length.
        DataError
            If ``stamp_ns`` does not fit ``builtin_interfaces/Time`` (int32 seconds).

        """
        if len(position) != 3 or len(quaternion) != 4:
            raise ShapeError(f'position, quaternion: expected lengths 3 and 4, got '
                             f'{len(position)} and {len(quaternion)}')
        sec, nanosec = split_stamp_ns(stamp_ns)
        if not -2**31 <= sec < 2**31:
            raise DataError(f'stamp_ns: expected int32 seconds for builtin_interfaces/Time, got '
                            f'{sec} s')
        return self._struct.pack(b'\x00\x01\x00\x00', sec, nanosec, len(self._prefix),
                                 self._prefix, *position, *quaternion)
