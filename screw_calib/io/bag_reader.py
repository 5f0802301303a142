"""
Assemble a calibration ``Recording`` from a rosbag2 bag (MCAP or sqlite3), reporting repairs.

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
- NaN/Inf in the used fields, and single stamps far out of order while their neighbours are
  in order (a zero, a garbage stamp): those messages are left out with a note, up to
  ``MAX_LEFT_OUT_FRACTION`` of a topic's messages (``core.identification.leave_out_bad_rows``);
  more is a ``DataError`` naming the topic and the counts.
- Several ``frame_id`` values on the IMU topic (two IMUs?): ``DataError``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
import warnings

import numpy as np
from numpy.typing import NDArray

from screw_calib.core.constants import S_PER_NS
from screw_calib.core.errors import BagError, DataError
from screw_calib.core.identification import leave_out_bad_rows, MAX_BACKWARD_STEP_NS
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import Recording
from screw_calib.io.decoding import DecodingSink
from screw_calib.io.fast_cdr import FastPathError, ImuBatch, JointStateBatch
from screw_calib.io.mcap_reader import (
    mcap_catalog, McapCatalog, read_indexed, read_sequentially)
from screw_calib.io.messages import IMU_TYPE, JOINT_STATE_TYPE
from screw_calib.io.rosbags_reader import read_with_rosbags
from screw_calib.io.storage import resolve_bag_storage
from screw_calib.io.topics import check_topics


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


def _mcap_raw(files: Sequence[Path], counts: dict[str, int], topics: dict[str, str],
              fast: bool) -> tuple[dict[str, DecodingSink], str] | None:
    """
    Decode the messages of ``topics`` (topic -> type) from MCAP files by index, else in order.

    Returns None if both readers fail or miss messages of the catalogue; decoding errors
    (``DataError``, ``BagError``) propagate.

    """
    for name, method in (('mcap-index', read_indexed), ('mcap-library', read_sequentially)):
        sinks = {topic: DecodingSink(msgtype, fast) for topic, msgtype in topics.items()}
        try:
            for file in files:
                method(file, sinks)
        except FastPathError:
            continue
        if all(len(sinks[t]) == counts[t] for t in topics):
            return sinks, name
    return None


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
            raise DataError(f'{topic}: header stamps jump back by {worst * S_PER_NS:.3f} s (first '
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


def _imu_arrays(topic: str, batch: ImuBatch, notes: list[str]
                ) -> tuple[NDArray[np.int64], FloatArray, FloatArray, str]:
    if len(batch.frame_ids) > 1:
        counts = np.bincount(batch.frame_index, minlength=len(batch.frame_ids))
        listing = ', '.join(f'{name!r} ({c})' for name, c in zip(batch.frame_ids, counts))
        raise DataError(f'{topic}: expected one IMU frame_id, got {listing}; '
                        'several IMUs on one topic?')
    values = np.hstack([batch.gyro, batch.accel])
    keep, left_out = leave_out_bad_rows(topic, batch.stamp_ns, values,
                                        'angular_velocity/linear_acceleration')
    notes += left_out
    kept = np.flatnonzero(keep)
    order = kept[_order_and_dedupe(topic, batch.stamp_ns[kept], values[kept], notes)]
    stamp = batch.stamp_ns[order]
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
    keep, left_out = leave_out_bad_rows(topic, stamp, positions, f'positions of {list(chain)}')
    notes += left_out
    stamp, positions = stamp[keep], positions[keep]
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
        More than ``MAX_LEFT_OUT_FRACTION`` NaN/Inf or stray-stamp samples on a topic, clock
        jumps, conflicting duplicates, joints never present, too few samples.

    """
    path = Path(bag_path)
    storage = resolve_bag_storage(path)
    wanted = {imu_topic: IMU_TYPE, joint_topic: JOINT_STATE_TYPE}
    sinks: dict[str, DecodingSink] | None = None
    if fast:
        try:
            catalog: McapCatalog | None = mcap_catalog(storage)
        except FastPathError:  # not uncompressed MCAP with a summary: rosbags reads it
            catalog = None
        if catalog is not None:
            check_topics(imu_topic, joint_topic, catalog.types, catalog.counts)
            topics = {t: ', '.join(sorted(kinds)) for t, kinds in catalog.types.items()}
            found = _mcap_raw(catalog.files, catalog.counts, wanted, fast)
            if found is not None:
                sinks, raw_reader = found
    if sinks is None:
        sinks, topics = read_with_rosbags(storage, wanted, fast)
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
