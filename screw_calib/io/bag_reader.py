"""
Read a calibration ``Recording`` from a rosbag2 folder (MCAP or sqlite3) with rosbags.

Time base: message header stamps, not bag receive times. Only the two requested topics are read
(other topics' payloads are never decoded; MCAP chunks without them are not even read), and
messages are decoded in batches of ``DECODE_BATCH`` while reading, so memory follows the decoded
IMU and JointState samples, not the bag.

Speed (``fast=True``, the default):

1. Uncompressed MCAP bags are catalogued from ``metadata.yaml`` and the MCAP summary (topics,
   types, counts) and read with the ``mcap`` library through the chunk and message indexes
   (``raw_reader='mcap-index'``), or with its ``iter_messages`` if the indexes are missing
   (``'mcap-library'``; see ``screw_calib.io.mcap_reader``); anything else (sqlite3,
   compressed, no summary) goes through rosbags' Reader (``'rosbags'``).
2. Messages are decoded in bulk by ``screw_calib.io.fast_cdr``; the first message of every
   layout is also decoded by rosbags and compared; on any disagreement that batch is decoded
   by rosbags' generic deserialiser instead (``imu_decoder='generic'``).

Truncated MCAP files (no footer) fail the catalogue and are reported by rosbags as a
``BagError``. An MCAP chunk that fails its CRC check is a ``BagError`` too (test/test_bag_fuzz.py
reads a few hundred mutated files).

Decisions on imperfect data (each reported in ``BagReadResult.warnings``, never silent):

- Header stamps out of order: the samples are sorted by stamp (bags store receive order).
  A backward step larger than ``MAX_BACKWARD_STEP_NS`` is a clock jump: ``DataError``.
- Exact duplicate messages (same stamp, same values): the copies are dropped. The same stamp
  with different values is ambiguous: ``DataError``.
- JointState: any name order, which may change between messages; velocity/effort ignored;
  joints not requested ignored. A requested joint missing from some messages: those messages
  are dropped (interpolation needs full rows) and counted; missing from all: ``DataError``.
- NaN/Inf in the used fields: ``DataError`` naming the topic and the count.
- Several ``frame_id`` values on the IMU topic (two IMUs?): ``DataError``.
- IMU gaps longer than ``GAP_FACTOR`` median periods: a warning with the count and the longest.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
import warnings

import numpy as np
from numpy.typing import NDArray

from screw_calib.core.errors import BagError, DataError, ScrewCalibError
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import Recording
from screw_calib.io.fast_cdr import (
    decode_imu, decode_joint_states, FastPathError, ImuBatch, JointStateBatch)
from screw_calib.io.mcap_reader import (
    mcap_catalog, McapCatalog, read_indexed, read_sequentially)
from screw_calib.io.messages import deserialize_cdr, IMU_TYPE, JOINT_STATE_TYPE, reader_typestore

MAX_BACKWARD_STEP_NS = 100_000_000
GAP_FACTOR = 10.0


class BagReadWarning(UserWarning):
    """Something in the bag was repaired or dropped while reading (see the message)."""


@dataclass(frozen=True)
class BagReadResult:
    """
    A recording read from a bag, with what was done to it.

    Attributes
    ----------
    recording : Recording
        IMU and joint samples on header stamps, sorted, deduplicated, complete rows.
    warnings : tuple of str
        Human-readable notes on repaired or dropped data.
    topics : dict of str to str
        Every topic of the bag with its message type.
    imu_decoder, joint_decoder : str
        ``'fast'`` (bulk numpy decoder) or ``'generic'`` (rosbags deserialiser).
    raw_reader : str
        ``'mcap-index'``, ``'mcap-library'`` (see ``screw_calib.io.mcap_reader``) or
        ``'rosbags'``.
    message_counts : dict of str to int
        Messages read per topic before any repair.

    """

    recording: Recording
    warnings: tuple[str, ...]
    topics: dict[str, str]
    imu_decoder: str
    joint_decoder: str
    raw_reader: str
    message_counts: dict[str, int] = field(default_factory=dict)


# --- opening -----------------------------------------------------------------------------------

def resolve_bag_storage(bag_path: str | Path) -> Path:
    """
    Return the path rosbags opens for a bag.

    Parameters
    ----------
    bag_path : str or Path
        A rosbag2 folder with ``metadata.yaml``, a folder holding exactly one ``.mcap`` or
        ``.db3`` file without metadata, or a single storage file.

    Returns
    -------
    Path
        The folder itself, or its one storage file when it has no ``metadata.yaml``.
        Resolving an already resolved path returns it unchanged.

    Raises
    ------
    BagError
        If the path does not exist, or a folder without metadata holds no or several storage
        files.

    """
    bag_path = Path(bag_path)
    if not bag_path.exists():
        raise BagError(f'bag {bag_path}: no such file or folder')
    if bag_path.is_dir() and not (bag_path / 'metadata.yaml').exists():
        files = sorted(bag_path.glob('*.mcap')) + sorted(bag_path.glob('*.db3'))
        if len(files) == 1:
            return files[0]
        raise BagError(f'bag {bag_path}: expected a rosbag2 folder with metadata.yaml or one '
                       f'.mcap/.db3 file, got {[p.name for p in bag_path.iterdir()]}')
    return bag_path


def open_bag(bag_path: str | Path) -> Any:
    """
    Open a bag with rosbags' ``Reader`` (MCAP or sqlite3 storage).

    Parameters
    ----------
    bag_path : str or Path
        Anything ``resolve_bag_storage`` accepts.

    Returns
    -------
    rosbags.rosbag2.Reader
        The opened reader; the caller closes it (``reader.close()``).

    Raises
    ------
    BagError
        If the path does not resolve (see ``resolve_bag_storage``) or rosbags cannot open it
        (truncated, corrupt, unknown storage).

    """
    from rosbags.rosbag2 import Reader

    path = resolve_bag_storage(bag_path)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:  # rosbags raises ReaderError, OSError, sqlite3, yaml, struct ...
        raise BagError(f'bag {path}: cannot open it ({type(err).__name__}: {err}); '
                       'is it truncated or corrupt?') from err
    return reader


def describe_topics(topics: Mapping[str, str]) -> str:
    """
    List a bag's topics for an error message.

    Parameters
    ----------
    topics : mapping of str to str
        Topic name to message type (several types joined by ``', '``).

    Returns
    -------
    str
        ``'topics in the bag: /a (pkg/msg/A), /b (pkg/msg/B)'`` sorted by name, or
        ``'the bag has no topics'``.

    """
    if not topics:
        return 'the bag has no topics'
    return 'topics in the bag: ' + ', '.join(f'{name} ({kind})' for name, kind in
                                             sorted(topics.items()))


def _check_topic(topic: str, msgtype: str, option: str, types: dict[str, set[str]],
                 counts: dict[str, int]) -> None:
    """Raise ``BagError`` unless ``topic`` exists with type ``msgtype`` and has messages."""
    listing = {name: ', '.join(sorted(kinds)) for name, kinds in types.items()}
    if topic not in types:
        same_type = sorted(name for name, kinds in types.items() if msgtype in kinds)
        hint = (f'; {msgtype} topics present: {same_type} (choose one with {option})'
                if same_type else f'; no {msgtype} topic in the bag')
        raise BagError(f'topic {topic!r} not found in the bag; {describe_topics(listing)}{hint}')
    if types[topic] != {msgtype}:
        raise BagError(f'topic {topic!r}: expected type {msgtype}, got {listing[topic]}')
    if counts.get(topic, 0) == 0:
        raise BagError(f'topic {topic!r}: the bag has no messages on it; '
                       f'{describe_topics(listing)}')


def _check_topics(imu_topic: str, joint_topic: str, types: dict[str, set[str]],
                  counts: dict[str, int]) -> None:
    if imu_topic == joint_topic:
        raise BagError(f'imu_topic and joint_topic: expected different topics, got '
                       f'{imu_topic!r} twice')
    _check_topic(imu_topic, IMU_TYPE, '--imu-topic', types, counts)
    _check_topic(joint_topic, JOINT_STATE_TYPE, '--joint-topic', types, counts)


# --- raw message access --------------------------------------------------------------------------

#: Raw messages buffered per topic before they are decoded (bounds memory to decoded arrays).
DECODE_BATCH = 16384


class _DecodingSink:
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
            batch, decoder = _decode(self.pending, self.msgtype, self.fast)
            self.batches.append(batch)
            self.decoders.add(decoder)
            self.pending = []

    def result(self) -> tuple[Any, str]:
        """All messages as one ``ImuBatch`` / ``JointStateBatch`` and the decoder(s) used."""
        self.flush()
        merge = _merge_imu if self.msgtype == IMU_TYPE else _merge_joint_states
        if not self.batches:
            return _decode([], self.msgtype, self.fast)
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


def _mcap_raw(files: Sequence[Path], counts: dict[str, int], topics: dict[str, str],
              fast: bool) -> tuple[dict[str, _DecodingSink], str] | None:
    """
    Decode the messages of ``topics`` (topic -> type) from MCAP files by index, else in order.

    Returns None if both readers fail or miss messages of the catalogue; decoding errors
    (``DataError``, ``BagError``) propagate.

    """
    for name, method in (('mcap-index', read_indexed), ('mcap-library', read_sequentially)):
        sinks = {topic: _DecodingSink(msgtype, fast) for topic, msgtype in topics.items()}
        try:
            for file in files:
                method(file, sinks)
        except FastPathError:
            continue
        if all(len(sinks[t]) == counts[t] for t in topics):
            return sinks, name
    return None


def _rosbags_raw(storage: Path, topics: dict[str, str], fast: bool
                 ) -> tuple[dict[str, _DecodingSink], dict[str, str]]:
    """Check the topics and read and decode their messages with rosbags (any storage)."""
    imu_topic, joint_topic = topics
    reader = open_bag(storage)
    try:
        types: dict[str, set[str]] = {}
        counts: dict[str, int] = {}
        for c in reader.connections:
            types.setdefault(c.topic, set()).add(c.msgtype)
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        _check_topics(imu_topic, joint_topic, types, counts)
        wanted = [c for c in reader.connections if c.topic in topics]
        sinks = {topic: _DecodingSink(msgtype, fast) for topic, msgtype in topics.items()}
        try:
            for connection, _, raw in reader.messages(connections=wanted):
                sinks[connection.topic].append(raw)
        except ScrewCalibError:
            raise
        except Exception as err:  # rosbags' storage readers raise many types on bad data
            raise BagError(f'bag {storage}: cannot read messages ({type(err).__name__}: '
                           f'{err}); is it truncated or corrupt?') from err
    finally:
        reader.close()
    return sinks, {topic: ', '.join(sorted(kinds)) for topic, kinds in types.items()}


# --- decoding ------------------------------------------------------------------------------------

def _generic_imu(raws: Sequence[bytes], deserialize: Callable[[bytes], Any]) -> ImuBatch:
    n = len(raws)
    stamp = np.empty(n, dtype=np.int64)
    values = np.empty((n, 7))
    frames: dict[str, int] = {}
    frame_index = np.empty(n, dtype=np.intp)
    for i, raw in enumerate(raws):
        msg = deserialize(raw)
        stamp[i] = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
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
        stamp[i] = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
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


def _decode(raws: Sequence[bytes], msgtype: str, fast: bool) -> tuple[Any, str]:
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


# --- repairs -------------------------------------------------------------------------------------

def _order_and_dedupe(topic: str, stamp: NDArray[np.int64], values: FloatArray,
                      notes: list[str]) -> NDArray[np.intp]:
    """Return indices that sort ``stamp`` and drop exact duplicates; raise on jumps/conflicts."""
    steps = np.diff(stamp)
    backward = np.flatnonzero(steps < 0)
    if backward.size:
        worst = int(-steps.min())
        if worst > MAX_BACKWARD_STEP_NS:
            first = int(backward[0])
            raise DataError(f'{topic}: header stamps jump back by {worst * 1e-9:.3f} s (first '
                            f'backward step after message {first}); a clock jump, not '
                            'reordering: cut the bag or fix the clock')
        notes.append(f'{topic}: {backward.size} messages out of stamp order (by up to '
                     f'{worst * 1e-6:.3f} ms); sorted by header stamp')
    order = np.argsort(stamp, kind='stable')
    sorted_stamp = stamp[order]
    same = np.flatnonzero(np.diff(sorted_stamp) == 0)
    if same.size:
        a = values[order[same]]
        b = values[order[same + 1]]
        identical = ((a == b) | (np.isnan(a) & np.isnan(b))).all(axis=1)
        if not identical.all():
            k = int(same[~identical][0])
            raise DataError(f'{topic}: {int((~identical).sum())} pairs of messages share a '
                            f'header stamp but differ (first at stamp {int(sorted_stamp[k])} '
                            'ns); two publishers on one topic?')
        notes.append(f'{topic}: {same.size} duplicate messages (same stamp and values) '
                     'dropped')
        keep = np.ones(order.size, dtype=bool)
        keep[same + 1] = False
        order = order[keep]
    return order


def _check_finite(topic: str, label: str, values: FloatArray) -> None:
    bad = ~np.isfinite(values).all(axis=1)
    if bad.any():
        raise DataError(f'{topic}: {int(bad.sum())} of {bad.size} messages have NaN/Inf '
                        f'{label} (first at message {int(np.flatnonzero(bad)[0])})')


def _imu_arrays(topic: str, batch: ImuBatch, notes: list[str]
                ) -> tuple[NDArray[np.int64], FloatArray, FloatArray, str]:
    if len(batch.frame_ids) > 1:
        counts = np.bincount(batch.frame_index, minlength=len(batch.frame_ids))
        listing = ', '.join(f'{name!r} ({c})' for name, c in zip(batch.frame_ids, counts))
        raise DataError(f'{topic}: expected one IMU frame_id, got {listing}; '
                        'several IMUs on one topic?')
    values = np.hstack([batch.gyro, batch.accel])
    _check_finite(topic, 'angular_velocity/linear_acceleration', values)
    order = _order_and_dedupe(topic, batch.stamp_ns, values, notes)
    stamp = batch.stamp_ns[order]
    if stamp.size >= 3:
        steps = np.diff(stamp)
        period = float(np.median(steps))
        gaps = steps > GAP_FACTOR * period
        if gaps.any():
            notes.append(f'{topic}: {int(gaps.sum())} gaps longer than {GAP_FACTOR:g} sample '
                         f'periods (longest {steps.max() * 1e-9:.3f} s)')
    frame = batch.frame_ids[0] if batch.frame_ids else ''
    return stamp, batch.gyro[order], batch.accel[order], frame


def _joint_arrays(topic: str, batch: JointStateBatch, joints: Sequence[str] | None,
                  notes: list[str]) -> tuple[NDArray[np.int64], tuple[str, ...], FloatArray]:
    if not batch.names:
        raise DataError(f'{topic}: no JointState messages')
    available: list[str] = []
    for names in batch.names:
        available += [n for n in names if n not in available]
    if joints is None:
        chain = batch.names[int(batch.layout_index[0])]
        if not chain:
            raise DataError(f'{topic}: the first JointState message names no joints')
    else:
        chain = tuple(joints)
        if len(set(chain)) != len(chain):
            raise DataError(f'joints: expected unique names, got {list(chain)}')
        missing = [n for n in chain if n not in available]
        if missing:
            raise DataError(f'joints: {missing} never appear on {topic}; joints present: '
                            f'{available}')
    m = batch.stamp_ns.size
    positions = np.full((m, len(chain)), np.nan)
    complete = np.zeros(m, dtype=bool)
    for code, names in enumerate(batch.names):
        rows = np.flatnonzero(batch.layout_index == code)
        if all(n in names for n in chain):
            columns = [names.index(n) for n in chain]
            positions[rows] = batch.positions[code][:, columns]
            complete[rows] = True
    incomplete = int((~complete).sum())
    if incomplete == m:
        raise DataError(f'{topic}: no message carries all of the joints {list(chain)}')
    if incomplete:
        absent = {n: 0 for n in chain}
        for code, names in enumerate(batch.names):
            count = int((batch.layout_index == code).sum())
            for n in chain:
                if n not in names:
                    absent[n] += count
        detail = ', '.join(f'{n} missing from {c}' for n, c in absent.items() if c)
        notes.append(f'{topic}: dropped {incomplete} of {m} messages that lack a requested '
                     f'joint ({detail})')
    if len(batch.names) > 1:
        notes.append(f'{topic}: joint name order changes between messages '
                     f'({len(batch.names)} different name lists); matched by name')
    stamp = batch.stamp_ns[complete]
    positions = positions[complete]
    _check_finite(topic, f'positions of {list(chain)}', positions)
    order = _order_and_dedupe(topic, stamp, positions, notes)
    return stamp[order], chain, positions[order]


# --- public API ----------------------------------------------------------------------------------

def load_bag(bag_path: str | Path, imu_topic: str = '/imu/data_raw',
             joint_topic: str = '/joint_states', joints: Sequence[str] | None = None,
             fast: bool = True) -> BagReadResult:
    """
    Read IMU and joint samples from a rosbag2 bag, reporting every repair.

    Parameters
    ----------
    bag_path : str or Path
        rosbag2 folder (MCAP or sqlite3), or a single ``.mcap`` / ``.db3`` file.
    imu_topic : str
        ``sensor_msgs/msg/Imu`` topic.
    joint_topic : str
        ``sensor_msgs/msg/JointState`` topic.
    joints : sequence of str, optional
        Joint chain order, base first; default: the names of the first JointState message.
    fast : bool
        Use the bulk decoder and MCAP readers (False: rosbags' generic path only).

    Returns
    -------
    BagReadResult

    Raises
    ------
    BagError
        Missing/unreadable/truncated/corrupt bag, missing topic, wrong type, no messages.
    DataError
        NaN/Inf samples, clock jumps, conflicting duplicates, joints never present, too few
        samples.

    """
    path = Path(bag_path)
    storage = resolve_bag_storage(path)
    wanted = {imu_topic: IMU_TYPE, joint_topic: JOINT_STATE_TYPE}
    sinks: dict[str, _DecodingSink] | None = None
    if fast:
        try:
            catalog: McapCatalog | None = mcap_catalog(storage)
        except FastPathError:  # not uncompressed MCAP with a summary: rosbags reads it
            catalog = None
        if catalog is not None:
            _check_topics(imu_topic, joint_topic, catalog.types, catalog.counts)
            topics = {t: ', '.join(sorted(kinds)) for t, kinds in catalog.types.items()}
            found = _mcap_raw(catalog.files, catalog.counts, wanted, fast)
            if found is not None:
                sinks, raw_reader = found
    if sinks is None:
        sinks, topics = _rosbags_raw(storage, wanted, fast)
        raw_reader = 'rosbags'
    counts = {topic: len(sink) for topic, sink in sinks.items()}
    for topic, count in counts.items():
        if count == 0:
            raise BagError(f'topic {topic!r}: no messages could be read')
    imu_batch, imu_decoder = sinks[imu_topic].result()
    joint_batch, joint_decoder = sinks[joint_topic].result()
    del sinks
    notes: list[str] = []
    imu_stamp, gyro, accel, frame = _imu_arrays(imu_topic, imu_batch, notes)
    joint_stamp, names, positions = _joint_arrays(joint_topic, joint_batch, joints, notes)
    recording = Recording(imu_stamp, gyro, accel, joint_stamp, names, positions, frame)
    recording.validate()
    return BagReadResult(recording, tuple(notes), topics, imu_decoder, joint_decoder,
                         raw_reader, counts)


def read_recording(bag_path: str | Path, imu_topic: str = '/imu/data_raw',
                   joint_topic: str = '/joint_states',
                   joints: Sequence[str] | None = None) -> Recording:
    """
    Read a ``Recording`` from a rosbag2 bag; repairs are emitted as ``BagReadWarning``.

    Parameters and errors as ``load_bag``.

    """
    result = load_bag(bag_path, imu_topic, joint_topic, joints)
    for note in result.warnings:
        warnings.warn(note, BagReadWarning, stacklevel=2)
    return result.recording
