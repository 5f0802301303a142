"""
Raw messages of chosen topics from MCAP storage files, through the ``mcap`` library.

The library parses the file structure: magic, footer, summary section (schemas, channels,
statistics, chunk indexes), chunk records and their decompression. Two readers share it:

- ``read_indexed`` (``'mcap-index'``): only the chunks that hold a wanted channel are read,
  and their payloads are cut out in bulk at the offsets of the chunk's message index records,
  with numpy;
- ``read_sequentially`` (``'mcap-library'``): the library's ``iter_messages`` in file order,
  one Python object per message; used when a file has no message indexes.

The first is the fast path: on the 100 s, 1 kHz benchmark bag it reads both topics several
times faster than the second (``benchmarks/bench_identify_speed.py`` prints the two side by
side). Both raise ``FastPathError`` for anything they do not handle, so the caller can fall back
to rosbags. Chunk CRCs are checked where the writer stored them (rosbags stores none; the
rosbag2 MCAP plugin does): a mismatch is a ``BagError``.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
import struct
from typing import BinaryIO, Protocol

from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Chunk, ChunkIndex
from mcap.stream_reader import CRCValidationError, get_chunk_data_stream, StreamReader
from mcap.summary import Summary
import numpy as np

from screw_calib.core.errors import BagError, ScrewCalibError
from screw_calib.io.fast_cdr import FastPathError
import yaml

#: Message record: opcode (1), record length (8), channel id (2), sequence (4), log time (8),
#: publish time (8), then the payload.
MESSAGE_PAYLOAD_OFFSET = 31
MESSAGE_CHANNEL_OFFSET = 9
#: Message index record: opcode (1), record length (8), channel id (2), length of the entries
#: (4), then (log time, offset in the chunk's records) uint64 pairs.
MESSAGE_INDEX_HEAD = struct.Struct('<BQHI')


class RawSink(Protocol):
    """Collector of one topic's raw messages (a list, or ``decoding.DecodingSink``)."""

    def append(self, raw: bytes) -> None:
        """Add one message."""

    def extend(self, raws: list[bytes]) -> None:
        """Add messages in order."""


@dataclass(frozen=True)
class McapCatalog:
    """
    Topics, types and message counts of a bag's MCAP files, from their summary sections.

    Attributes
    ----------
    files : tuple of Path
        The storage files, in ``metadata.yaml`` order.
    types : dict of str to set of str
        Message types per topic.
    counts : dict of str to int
        Messages per topic (summed over files).

    """

    files: tuple[Path, ...]
    types: dict[str, set[str]]
    counts: dict[str, int]


def mcap_catalog(storage: Path) -> McapCatalog:
    """
    Catalogue an MCAP bag from ``metadata.yaml`` and the files' summary sections.

    Parameters
    ----------
    storage : Path
        A rosbag2 folder or a single ``.mcap`` file (``resolve_bag_storage`` output).

    Raises
    ------
    FastPathError
        For anything else: sqlite3 storage, compressed files or messages, a file without
        summary or statistics, non-CDR channels, an unreadable summary. The caller then opens
        the bag with rosbags, which reports what is wrong.

    """
    files = _storage_files(storage)
    types: dict[str, set[str]] = {}
    counts: dict[str, int] = {}
    for file in files:
        summary = _summary(file)
        if summary.statistics is None:
            raise FastPathError(f'MCAP {file.name}: no statistics record')
        channel_counts = summary.statistics.channel_message_counts
        for channel_id, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            if channel.message_encoding != 'cdr' or schema is None:
                raise FastPathError(f'MCAP {file.name}: channel {channel.topic!r} is not CDR '
                                    'with a schema')
            types.setdefault(channel.topic, set()).add(schema.name)
            counts[channel.topic] = counts.get(channel.topic, 0) + int(
                channel_counts.get(channel_id, 0))
    return McapCatalog(files, types, counts)


def _storage_files(storage: Path) -> tuple[Path, ...]:
    """Return the MCAP files of a bag folder (``metadata.yaml`` order) or the file given."""
    if storage.suffix == '.mcap' and storage.is_file():
        return (storage,)
    if not storage.is_dir():
        raise FastPathError('bag: not MCAP')
    try:
        info = yaml.safe_load((storage / 'metadata.yaml').read_text(encoding='utf-8'))
        info = info['rosbag2_bagfile_information']
        if info.get('storage_identifier') != 'mcap' or info.get('compression_mode') or \
                info.get('compression_format'):
            raise FastPathError('bag: not uncompressed MCAP')
        return tuple(storage / Path(name).name for name in info['relative_file_paths'])
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError) as err:
        raise FastPathError(f'bag: metadata.yaml not as expected ({err})') from err


@contextmanager
def _library_errors(path: Path) -> Iterator[None]:
    """
    Turn what the library raises on a corrupt file into ``FastPathError``.

    Its readers raise ``McapError``, ``ValueError``, ``KeyError``, ``struct.error``, zstd/lz4
    errors and more on bad bytes; errors of this package (decoding in the sinks) pass through.
    A chunk whose CRC does not match is a ``BagError``: rosbags does not check CRCs and would
    read the corrupt bytes as data.

    """
    try:
        yield
    except ScrewCalibError:
        raise
    except CRCValidationError as err:  # the bytes are wrong: no other reader can do better
        raise BagError(f'bag {path}: a chunk fails its CRC check ({err}); the file is '
                       'corrupt') from err
    except Exception as err:
        raise FastPathError(f'MCAP {path.name}: {type(err).__name__}: {err}') from err


def _summary(path: Path) -> Summary:
    """Return the summary section of an MCAP file; ``FastPathError`` if none or broken."""
    with _library_errors(path), path.open('rb') as stream:
        summary = _reader(stream, path).get_summary()
    if summary is None:
        raise FastPathError(f'MCAP {path.name}: no summary section')
    return summary


def _reader(stream: BinaryIO, path: Path) -> SeekingReader:
    """Open a seeking reader that checks chunk CRCs and refuses records longer than the file."""
    return SeekingReader(stream, validate_crcs=True, record_size_limit=path.stat().st_size)


def read_indexed(path: Path, sinks: Mapping[str, RawSink]) -> None:
    """
    Add the raw payloads of the ``sinks`` topics of one MCAP file, chunk by chunk.

    Only chunks holding a wanted channel are read; within a chunk, each wanted channel's
    payloads are cut out at the offsets of its message index record, in file order.

    Parameters
    ----------
    path : Path
        One MCAP file.
    sinks : mapping of str to RawSink
        Topic name to the collector of its raw CDR messages.

    Raises
    ------
    FastPathError
        No summary, chunk index or message index, or an index that does not point at what it
        should (the caller then tries ``read_sequentially`` or rosbags).

    """
    size = path.stat().st_size
    with _library_errors(path), path.open('rb') as stream:
        summary = _reader(stream, path).get_summary()
        if summary is None or not summary.chunk_indexes:
            raise FastPathError(f'MCAP {path.name}: no chunk index')
        wanted = {channel_id: sinks[channel.topic]
                  for channel_id, channel in summary.channels.items() if channel.topic in sinks}
        for chunk_index in summary.chunk_indexes:
            if not chunk_index.message_index_offsets:
                raise FastPathError(f'MCAP {path.name}: chunk without message index')
            used = sorted(set(chunk_index.message_index_offsets) & set(wanted))
            if not used:
                continue
            records = _chunk_records(stream, chunk_index, size)
            for channel_id in used:
                offsets = _message_offsets(stream, chunk_index.message_index_offsets[channel_id],
                                           channel_id)
                wanted[channel_id].extend(_payloads(records, offsets, channel_id))


def _chunk_records(stream: BinaryIO, chunk_index: ChunkIndex, size: int) -> bytes:
    """Return the decompressed records of the chunk a chunk index points at."""
    stream.seek(chunk_index.chunk_start_offset)
    record = next(StreamReader(stream, skip_magic=True, emit_chunks=True,
                               record_size_limit=size).records)
    if not isinstance(record, Chunk):
        raise FastPathError('MCAP: chunk index points at no chunk')
    data, length = get_chunk_data_stream(record, validate_crc=True)
    records = data.read(length) if length else b''
    if len(records) != record.uncompressed_size:
        raise FastPathError('MCAP: chunk size differs from its header')
    return records


def _message_offsets(stream: BinaryIO, offset: int, channel_id: int) -> np.ndarray:
    """Return the offsets (in the chunk's records, int64, file order) of a message index."""
    stream.seek(offset)
    head = stream.read(MESSAGE_INDEX_HEAD.size)
    if len(head) != MESSAGE_INDEX_HEAD.size:
        raise FastPathError('MCAP: message index past the end of the file')
    opcode, _, channel, entries_size = MESSAGE_INDEX_HEAD.unpack(head)
    if opcode != Opcode.MESSAGE_INDEX or channel != channel_id or entries_size % 16:
        raise FastPathError('MCAP: bad message index record')
    entries = stream.read(entries_size)
    if len(entries) != entries_size:
        raise FastPathError('MCAP: message index past the end of the file')
    return np.sort(np.frombuffer(entries, dtype='<u8').reshape(-1, 2)[:, 1].astype(np.int64))


def _payloads(records: bytes, offsets: np.ndarray, channel_id: int) -> list[bytes]:
    """Cut out the payloads of the message records at ``offsets`` of a chunk's records."""
    if offsets.size == 0:
        return []
    if offsets[0] < 0 or offsets[-1] + MESSAGE_PAYLOAD_OFFSET > len(records):
        raise FastPathError('MCAP: message index offset outside the chunk')
    heads = np.frombuffer(records, dtype=np.uint8)[
        offsets[:, None] + np.arange(MESSAGE_PAYLOAD_OFFSET)]
    lengths = np.ascontiguousarray(heads[:, 1:9]).view('<u8')[:, 0]
    channels = np.ascontiguousarray(
        heads[:, MESSAGE_CHANNEL_OFFSET:MESSAGE_CHANNEL_OFFSET + 2]).view('<u2')[:, 0]
    if (heads[:, 0] != Opcode.MESSAGE).any() or (channels != channel_id).any():
        raise FastPathError('MCAP: message index points at no message of its channel')
    if (lengths < MESSAGE_PAYLOAD_OFFSET - 9).any() or \
            (lengths > len(records)).any():
        raise FastPathError('MCAP: message length outside the chunk')
    ends = offsets + 9 + lengths.astype(np.int64)
    if ends.max() > len(records):
        raise FastPathError('MCAP: message past the end of the chunk')
    return [records[begin:end] for begin, end in
            zip((offsets + MESSAGE_PAYLOAD_OFFSET).tolist(), ends.tolist())]


def read_sequentially(path: Path, sinks: Mapping[str, RawSink]) -> None:
    """
    Add the raw payloads of the ``sinks`` topics of one MCAP file with ``iter_messages``.

    The library reads indexed and unindexed chunks alike, one Python object per message.

    Raises
    ------
    FastPathError
        If the library cannot read the file.

    """
    with _library_errors(path), path.open('rb') as stream:
        for _, channel, message in _reader(stream, path).iter_messages(
                topics=list(sinks), log_time_order=False):
            sinks[channel.topic].append(message.data)
