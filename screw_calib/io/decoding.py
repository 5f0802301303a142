"""
Decoding raw CDR messages of a topic into arrays, in batches while a bag is read.

``DecodingSink`` collects one topic's raw messages and decodes every ``DECODE_BATCH`` of them
with the bulk numpy decoders of ``screw_calib.io.fast_cdr`` (checked against rosbags on the first
message of every layout), or with rosbags' generic deserialiser when the bulk decoder declines.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from screw_calib.core.constants import stamp_ns_from_time
from screw_calib.core.errors import BagError, DataError
from screw_calib.core.kinematics import FloatArray
from screw_calib.io.fast_cdr import decode_imu, decode_joint_states, ImuBatch, JointStateBatch
from screw_calib.io.messages import deserialize_cdr, IMU_TYPE, reader_typestore

#: Raw messages buffered per topic before they are decoded (bounds memory to decoded arrays).
DECODE_BATCH = 16384


class DecodingSink:
    """
    List-like collector of one topic's raw messages that decodes them in batches.

    The raw readers only ``append``/``extend``; every ``DECODE_BATCH`` messages the raw bytes are
    decoded into arrays and dropped, so memory follows the decoded samples (about 56 bytes per
    IMU sample) rather than the serialised messages.

    """

    def __init__(self, msgtype: str, fast: bool) -> None:
        """Collect messages of ``msgtype``, decoded with the bulk decoder when ``fast``."""
        self.msgtype = msgtype
        self.fast = fast
        self.pending: list[bytes] = []
        self.batches: list[Any] = []
        self.decoders: set[str] = set()
        self.count = 0

    def __len__(self) -> int:
        """Messages received so far."""
        return self.count

    def append(self, raw: bytes) -> None:
        """Add one message."""
        self.pending.append(raw)
        self.count += 1
        if len(self.pending) >= DECODE_BATCH:
            self.flush()

    def extend(self, raws: Sequence[bytes]) -> None:
        """Add messages."""
        self.pending.extend(raws)
        self.count += len(raws)
        if len(self.pending) >= DECODE_BATCH:
            self.flush()

    def flush(self) -> None:
        """Decode the buffered messages."""
        if self.pending:
            batch, decoder = decode_messages(self.pending, self.msgtype, self.fast)
            self.batches.append(batch)
            self.decoders.add(decoder)
            self.pending = []

    def result(self) -> tuple[Any, str]:
        """All messages as one ``ImuBatch`` / ``JointStateBatch`` and the decoder(s) used."""
        self.flush()
        merge = _merge_imu if self.msgtype == IMU_TYPE else _merge_joint_states
        if not self.batches:
            return decode_messages([], self.msgtype, self.fast)
        return merge(self.batches), '+'.join(sorted(self.decoders))


def _merge_imu(batches: Sequence[ImuBatch]) -> ImuBatch:
    if len(batches) == 1:
        return batches[0]
    frames: dict[str, int] = {}
    index = []
    for batch in batches:
        codes = np.array([frames.setdefault(f, len(frames)) for f in batch.frame_ids],
                         dtype=np.intp)
        index.append(codes[batch.frame_index] if codes.size else batch.frame_index)
    return ImuBatch(np.concatenate([b.stamp_ns for b in batches]),
                    np.concatenate([b.gyro for b in batches]),
                    np.concatenate([b.accel for b in batches]),
                    np.concatenate([b.orientation_covariance0 for b in batches]),
                    tuple(frames), np.concatenate(index))


def _merge_joint_states(batches: Sequence[JointStateBatch]) -> JointStateBatch:
    if len(batches) == 1:
        return batches[0]
    layouts: dict[tuple[str, ...], int] = {}
    parts: list[list[FloatArray]] = []
    index = []
    for batch in batches:
        codes = []
        for names, positions in zip(batch.names, batch.positions):
            code = layouts.setdefault(names, len(layouts))
            if code == len(parts):
                parts.append([])
            parts[code].append(positions)
            codes.append(code)
        index.append(np.asarray(codes, dtype=np.intp)[batch.layout_index]
                     if codes else batch.layout_index)
    return JointStateBatch(np.concatenate([b.stamp_ns for b in batches]), np.concatenate(index),
                           tuple(layouts), tuple(np.concatenate(p) for p in parts))


def _generic_imu(raws: Sequence[bytes], deserialize: Callable[[bytes], Any]) -> ImuBatch:
    n = len(raws)
    stamp = np.empty(n, dtype=np.int64)
    values = np.empty((n, 7))
    frames: dict[str, int] = {}
    frame_index = np.empty(n, dtype=np.intp)
    for i, raw in enumerate(raws):
        msg = deserialize(raw)
        stamp[i] = stamp_ns_from_time(msg.header.stamp)
        av, la = msg.angular_velocity, msg.linear_acceleration
        values[i] = (av.x, av.y, av.z, la.x, la.y, la.z, msg.orientation_covariance[0])
        frame_index[i] = frames.setdefault(msg.header.frame_id, len(frames))
    return ImuBatch(stamp, values[:, :3].copy(), values[:, 3:6].copy(), values[:, 6].copy(),
                    tuple(frames), frame_index)


def _generic_joint_states(raws: Sequence[bytes], deserialize: Callable[[bytes], Any]
                          ) -> JointStateBatch:
    m = len(raws)
    stamp = np.empty(m, dtype=np.int64)
    layout_index = np.empty(m, dtype=np.intp)
    layouts: dict[tuple[str, ...], list[list[float]]] = {}
    codes: dict[tuple[str, ...], int] = {}
    for i, raw in enumerate(raws):
        msg = deserialize(raw)
        stamp[i] = stamp_ns_from_time(msg.header.stamp)
        names = tuple(msg.name)
        if len(msg.position) != len(names):
            raise DataError(f'JointState: a message has {len(names)} names but '
                            f'{len(msg.position)} positions')
        layout_index[i] = codes.setdefault(names, len(codes))
        layouts.setdefault(names, []).append(list(msg.position))
    names_list = tuple(codes)
    positions = tuple(np.asarray(layouts[n], dtype=np.float64).reshape(-1, len(n))
                      for n in names_list)
    return JointStateBatch(stamp, layout_index, names_list, positions)


def decode_messages(raws: Sequence[bytes], msgtype: str, fast: bool) -> tuple[Any, str]:
    """
    Decode raw CDR messages of one type into an ``ImuBatch`` or ``JointStateBatch``.

    Parameters
    ----------
    raws : sequence of bytes
        Serialised ``sensor_msgs/msg/Imu`` or ``sensor_msgs/msg/JointState`` messages.
    msgtype : str
        Their type.
    fast : bool
        Try the bulk decoder first (False: rosbags' generic deserialiser only).

    Returns
    -------
    batch : ImuBatch or JointStateBatch
    decoder : str
        ``'fast'`` or ``'generic'``.

    Raises
    ------
    BagError
        If the generic deserialiser cannot read a message.
    DataError
        If a JointState has more names than positions.

    """
    store = reader_typestore()

    def deserialize(raw: bytes) -> Any:
        return deserialize_cdr(raw, msgtype, store)

    if fast:
        try:
            if msgtype == IMU_TYPE:
                return decode_imu(raws, reference=deserialize), 'fast'
            return decode_joint_states(raws, reference=deserialize), 'fast'
        except Exception:  # FastPathError, or the reference deserialiser failed: go generic
            pass
    try:
        if msgtype == IMU_TYPE:
            return _generic_imu(raws, deserialize), 'generic'
        return _generic_joint_states(raws, deserialize), 'generic'
    except DataError:
        raise
    except Exception as err:  # the generic deserialiser raises several types on bad bytes
        raise BagError(f'{msgtype}: cannot deserialise a message ({type(err).__name__}: '
                       f'{err}); is the bag corrupt?') from err
