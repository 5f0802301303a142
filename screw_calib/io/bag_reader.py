"""
Read a calibration ``Recording`` from a rosbag2 folder (MCAP or sqlite3) with rosbags.

Time base: message header stamps, not bag receive times. Only the two requested topics are read
(other topics' payloads are never decoded; MCAP chunks without them are not even read), and
messages are decoded in batches of ``DECODE_BATCH`` while reading, so memory follows the decoded
IMU and JointState samples, not the bag.

Speed (``fast=True``, the default):

1. Uncompressed MCAP bags are catalogued from ``metadata.yaml`` and the MCAP summary (topics,
   types, counts) and read through the chunk and message indexes (``raw_reader='mcap-index'``),
   or by a sequential scan if the indexes are missing (``'mcap-scan'``); anything else
   (sqlite3, compressed, no summary) goes through rosbags' Reader (``'rosbags'``).
2. Messages are decoded in bulk by ``screw_calib.io.fast_cdr``; the first message of every
   layout is also decoded by rosbags and compared; on any disagreement that batch is decoded
   by rosbags' generic deserialiser instead (``imu_decoder='generic'``).

Truncated MCAP files (no footer) fail the catalogue and are reported by rosbags as a
``BagError``.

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

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
import struct
from typing import Any, BinaryIO
import warnings

import numpy as np
from numpy.typing import NDArray

from screw_calib.core.errors import BagError, DataError, ScrewCalibError
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import Recording
from screw_calib.io.fast_cdr import (
    decode_imu, decode_joint_states, FastPathError, ImuBatch, JointStateBatch)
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
        ``'mcap-scan'`` (lean chunk reader) or ``'rosbags'``.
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

MCAP_MAGIC = b'\x89MCAP0\r\n'
FOOTER_BYTES = 37
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_STATISTICS = 0x0B
OP_DATA_END = 0x0F


_u16 = struct.Struct('<H').unpack_from
_u32 = struct.Struct('<I').unpack_from
_u64 = struct.Struct('<Q').unpack_from
_op_len = struct.Struct('<BQ').unpack_from


def _read_summary_section(stream: BinaryIO, size: int) -> bytes:
    """
    Check an open MCAP file's magic and footer and return its summary section.

    Parameters
    ----------
    stream : binary file
        The MCAP file, opened for reading; left positioned after the summary.
    size : int
        File size [bytes].

    Raises
    ------
    FastPathError
        Bad magic, no footer (truncated file) or no summary section.

    """
    if stream.read(8) != MCAP_MAGIC:
        raise FastPathError('MCAP: bad magic')
    stream.seek(size - FOOTER_BYTES)
    footer = stream.read(FOOTER_BYTES)
    if len(footer) != FOOTER_BYTES or footer[-8:] != MCAP_MAGIC or footer[0] != OP_FOOTER:
        raise FastPathError('MCAP: no footer (truncated?)')
    summary_start = _u64(footer, 9)[0]
    if not 8 < summary_start < size - FOOTER_BYTES:
        raise FastPathError('MCAP: no summary section')
    stream.seek(summary_start)
    return stream.read(size - FOOTER_BYTES - summary_start)


def _summary_records(summary: bytes) -> Iterator[tuple[int, int]]:
    """Yield ``(opcode, body offset)`` of every record in an MCAP summary section."""
    offset = 0
    while offset + 9 <= len(summary):
        op, length = _op_len(summary, offset)
        yield op, offset + 9
        offset += 9 + length


@dataclass(frozen=True)
class _McapCatalog:
    """Topics, types and message counts of MCAP storage files, read without rosbags."""

    files: tuple[Path, ...]
    types: dict[str, set[str]]
    counts: dict[str, int]


def _mcap_catalog(storage: Path) -> _McapCatalog:
    """
    Catalogue an MCAP bag from metadata.yaml and the files' summary sections.

    Raises ``FastPathError`` for anything else (sqlite3, compressed files or messages, no
    summary or statistics, non-CDR channels): the caller then opens the bag with rosbags.

    """
    if storage.is_dir():
        import yaml

        info = yaml.safe_load((storage / 'metadata.yaml').read_text(encoding='utf-8'))
        info = info['rosbag2_bagfile_information']
        if info.get('storage_identifier') != 'mcap' or info.get('compression_mode') or \
                info.get('compression_format'):
            raise FastPathError('bag: not uncompressed MCAP')
        files = tuple(storage / Path(name).name for name in info['relative_file_paths'])
    elif storage.suffix == '.mcap':
        files = (storage,)
    else:
        raise FastPathError('bag: not MCAP')
    types: dict[str, set[str]] = {}
    counts: dict[str, int] = {}
    for file in files:
        _mcap_summary(file, types, counts)
    return _McapCatalog(files, types, counts)


def _mcap_summary(path: Path, types: dict[str, set[str]], counts: dict[str, int]) -> None:
    """Add the topics, types and message counts of one MCAP file's summary section."""
    with path.open('rb') as stream:
        summary = _read_summary_section(stream, path.stat().st_size)

    def text(offset: int) -> tuple[str, int]:
        length = _u32(summary, offset)[0]
        return summary[offset + 4:offset + 4 + length].decode('utf-8'), offset + 4 + length

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int, str]] = {}
    channel_counts: dict[int, int] | None = None
    for op, body in _summary_records(summary):
        if op == OP_SCHEMA:
            schemas[_u16(summary, body)[0]] = text(body + 2)[0]
        elif op == OP_CHANNEL:
            topic, after = text(body + 4)
            encoding, _ = text(after)
            channels[_u16(summary, body)[0]] = (topic, _u16(summary, body + 2)[0], encoding)
        elif op == OP_STATISTICS:
            map_size = _u32(summary, body + 42)[0]
            channel_counts = {_u16(summary, k)[0]: _u64(summary, k + 2)[0]
                              for k in range(body + 46, body + 46 + map_size, 10)}
    if channel_counts is None:
        raise FastPathError('MCAP: no statistics record')
    for cid, (topic, schema_id, encoding) in channels.items():
        if encoding != 'cdr' or schema_id not in schemas:
            raise FastPathError(f'MCAP: channel {topic!r} is not CDR with a schema')
        types.setdefault(topic, set()).add(schemas[schema_id])
        counts[topic] = counts.get(topic, 0) + int(channel_counts.get(cid, 0))


def _mcap_indexed(path: Path, wanted: dict[str, list[bytes]]) -> None:
    """
    Collect raw payloads of the ``wanted`` topics through the MCAP summary and message indexes.

    Only chunks holding a wanted channel are read and decompressed; payload offsets come from
    the message index records, so no per-record Python loop runs. Raises ``FastPathError``
    when the file has no summary, chunk index or message index (the caller then scans).

    """
    size = path.stat().st_size
    with path.open('rb') as stream:
        summary = _read_summary_section(stream, size)
        channels: dict[int, list[bytes]] = {}
        chunks: list[tuple[int, int, dict[int, int], int]] = []
        for op, body in _summary_records(summary):
            if op == OP_CHANNEL:
                topic_size = _u32(summary, body + 4)[0]
                topic = summary[body + 8:body + 8 + topic_size].decode('utf-8')
                if topic in wanted:
                    channels[_u16(summary, body)[0]] = wanted[topic]
            elif op == OP_CHUNK_INDEX:
                start, length_ = _u64(summary, body + 16)[0], _u64(summary, body + 24)[0]
                map_size = _u32(summary, body + 32)[0]
                index_offsets = {}
                for k in range(body + 36, body + 36 + map_size, 10):
                    index_offsets[_u16(summary, k)[0]] = _u64(summary, k + 2)[0]
                index_length = _u64(summary, body + 36 + map_size)[0]
                chunks.append((start, length_, index_offsets, index_length))
        if not chunks:
            raise FastPathError('MCAP: no chunk index')
        for start, length, index_offsets, index_length in chunks:
            used = sorted(set(index_offsets) & set(channels))
            if not used:
                continue
            if index_length == 0:
                raise FastPathError('MCAP: chunk without message index')
            stream.seek(start)
            record = stream.read(length)
            if len(record) != length or record[0] != OP_CHUNK:
                raise FastPathError('MCAP: chunk index points at no chunk')
            holder: list[bytes | memoryview] = []

            def keep(buffer: bytes | memoryview, begin: int, end: int) -> None:
                holder.append(memoryview(buffer)[begin:end])

            _scan_chunk(record, 9, length, keep)
            records = bytes(holder[0])
            for cid in used:
                stream.seek(index_offsets[cid])
                head = stream.read(15)
                op, _ = _op_len(head, 0)
                if op != OP_MESSAGE_INDEX or _u16(head, 9)[0] != cid:
                    raise FastPathError('MCAP: bad message index record')
                entries = np.frombuffer(stream.read(_u32(head, 11)[0]), dtype='<u8')
                message_offsets = np.sort(entries.reshape(-1, 2)[:, 1].astype(np.int64))
                if message_offsets.size == 0:
                    continue
                if message_offsets[-1] + 31 > len(records):
                    raise FastPathError('MCAP: message index offset past the chunk')
                heads = np.frombuffer(records, dtype=np.uint8)[
                    message_offsets[:, None] + np.arange(9)]
                if (heads[:, 0] != OP_MESSAGE).any():
                    raise FastPathError('MCAP: message index points at no message')
                lengths = np.ascontiguousarray(heads[:, 1:9]).view('<u8')[:, 0].astype(
                    np.int64)
                begins = (message_offsets + 31).tolist()
                ends = (message_offsets + 9 + lengths).tolist()
                channels[cid].extend([records[a:b] for a, b in zip(begins, ends)])


def _mcap_scan(path: Path, wanted: dict[str, list[bytes]]) -> None:
    """
    Collect raw payloads of the ``wanted`` topics from an MCAP file in file order.

    Streams the data section record by record: channel and message records, inside chunks
    (uncompressed, zstd or lz4) or outside; other records are skipped with a seek, so memory
    holds one chunk at a time plus the wanted payloads. Raises ``FastPathError`` on anything it
    does not expect, so the caller can use rosbags instead.

    """
    channel_topic: dict[int, list[bytes]] = {}
    unpack_op = struct.Struct('<BQ').unpack_from
    unpack_u16 = struct.Struct('<H').unpack_from
    unpack_u32 = struct.Struct('<I').unpack_from

    def scan(buffer: bytes | memoryview, start: int, end: int) -> None:
        offset = start
        while offset < end:
            if offset + 9 > end:
                raise FastPathError('MCAP: record header past the end of a chunk')
            op, length = unpack_op(buffer, offset)
            body = offset + 9
            offset = body + length
            if offset > end:
                raise FastPathError('MCAP: record past the end of a chunk')
            if op == OP_MESSAGE:
                sink = channel_topic.get(unpack_u16(buffer, body)[0])
                if sink is not None:
                    sink.append(bytes(buffer[body + 22:offset]))
            elif op == OP_CHANNEL:
                register(buffer, body)

    def register(buffer: bytes | memoryview, body: int) -> None:
        cid = unpack_u16(buffer, body)[0]
        size = unpack_u32(buffer, body + 4)[0]
        topic = bytes(buffer[body + 8:body + 8 + size]).decode('utf-8')
        if topic in wanted:
            channel_topic[cid] = wanted[topic]

    size = path.stat().st_size
    with path.open('rb') as stream:
        if stream.read(8) != MCAP_MAGIC:
            raise FastPathError('MCAP: bad magic')
        position = 8
        while True:
            head = stream.read(9)
            if len(head) < 9:
                raise FastPathError('MCAP: file ends inside the data section (truncated)')
            op, length = unpack_op(head, 0)
            position += 9 + length
            if position > size:
                raise FastPathError('MCAP: record past the end of the file (truncated)')
            if op in (OP_MESSAGE, OP_CHANNEL, OP_CHUNK):
                body = stream.read(length)
                if op == OP_CHUNK:
                    _scan_chunk(body, 0, length, scan)
                else:
                    scan(head + body, 0, 9 + length)
            elif op in (OP_DATA_END, OP_FOOTER):
                return
            else:
                stream.seek(length, 1)


def _scan_chunk(buffer: bytes | memoryview, body: int, end: int,
                scan: Callable[[bytes | memoryview, int, int], None]) -> None:
    """Decompress one MCAP chunk record and scan its records."""
    uncompressed_size = struct.unpack_from('<Q', buffer, body + 16)[0]
    offset = body + 28
    size = struct.unpack_from('<I', buffer, offset)[0]
    compression = bytes(buffer[offset + 4:offset + 4 + size]).decode()
    offset += 4 + size
    records_size = struct.unpack_from('<Q', buffer, offset)[0]
    offset += 8
    if offset + records_size > end:
        raise FastPathError('MCAP: chunk records past the chunk')
    records: bytes | memoryview
    if compression == '':
        records = memoryview(buffer)[offset:offset + records_size]
    elif compression == 'zstd':
        try:
            from compression import zstd  # type: ignore[import-not-found]
        except ImportError:
            from backports import zstd  # type: ignore[no-redef]
        records = zstd.decompress(bytes(buffer[offset:offset + records_size]))
    elif compression == 'lz4':
        import lz4.frame

        records = lz4.frame.decompress(bytes(buffer[offset:offset + records_size]))
    else:
        raise FastPathError(f'MCAP: unknown chunk compression {compression!r}')
    if len(records) != uncompressed_size:
        raise FastPathError('MCAP: chunk size mismatch')
    scan(records, 0, len(records))


#: Raw messages buffered per topic before they are decoded (bounds memory to decoded arrays).
DECODE_BATCH = 16384


class _DecodingSink:
    """
    List-like collector of one topic's raw messages that decodes them in batches.

    The scanners only ``append``/``extend``; every ``DECODE_BATCH`` messages the raw bytes are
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
    Decode the messages of ``topics`` (topic -> type) from MCAP files by index, else by scan.

    Returns None if both fail; decoding errors (``DataError``, ``BagError``) propagate.

    """
    for name, method in (('mcap-index', _mcap_indexed), ('mcap-scan', _mcap_scan)):
        sinks = {topic: _DecodingSink(msgtype, fast) for topic, msgtype in topics.items()}
        try:
            for file in files:
                method(file, sinks)  # type: ignore[arg-type]
        except FastPathError:
            continue
        except ScrewCalibError:
            raise
        except (struct.error, UnicodeDecodeError, ImportError, OSError, IndexError,
                ValueError):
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
        Use the bulk decoder and MCAP scanner (False: rosbags' generic path only).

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
            catalog: _McapCatalog | None = _mcap_catalog(storage)
        except Exception:  # FastPathError, or metadata/summary not as expected: use rosbags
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
