"""
Mutated MCAP files: every read ends in a recording or a ``BagError``, never a crash or a hang.

Seeded mutations of two small bags (one written by rosbags, one by the ``mcap`` library with
small compressed chunks and CRCs): truncations, flipped bytes, and record length fields set to
out-of-range values. One worker process reads them all with ``load_bag``, reporting each outcome
on a line; the test gives every case its own deadline, so a hang or a dead worker names the case.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import select
import struct
import subprocess
import sys
import time

from bag_support import rewrite_mcap
from mcap.writer import CompressionType
import numpy as np
import pytest

from screw_calib.core.recording import Recording
from screw_calib.io.bag_writer import write_recording

CASE_TIMEOUT_S = 20.0
SEED = 14
CASES_PER_KIND = 60
MCAP_MAGIC = b'\x89MCAP0\r\n'
RECORD_HEAD = struct.Struct('<BQ')
OP_CHUNK = 0x06
OP_FOOTER = 0x02
#: Reads one bag path per input line and prints the outcome of ``load_bag`` as one JSON line.
#: A read that succeeds reports a digest of the recording.
WORKER = """
import hashlib, json, sys
from screw_calib.core.errors import BagError, DataError
from screw_calib.io.bag_reader import load_bag
print(json.dumps('ready'), flush=True)
for line in sys.stdin:
    path = line.rstrip('\\n')
    try:
        r = load_bag(path).recording
        digest = hashlib.sha256(repr((r.joint_names, r.imu_frame)).encode())
        for array in (r.imu_stamp_ns, r.gyro, r.accel, r.joint_stamp_ns, r.joint_positions):
            digest.update(array.tobytes())
        outcome = 'ok ' + digest.hexdigest()
    except BagError:
        outcome = 'BagError'
    except DataError as err:
        outcome = 'DataError: ' + str(err)
    except Exception as err:
        outcome = 'unexpected %s: %s' % (type(err).__name__, err)
    print(json.dumps([path, outcome]), flush=True)
"""


def small_recording() -> Recording:
    """Seeded 0.3 s recording: 300 IMU samples, 75 joint samples of 2 joints."""
    rng = np.random.default_rng(SEED)
    start = 1_765_000_000_000_000_000
    imu_stamp = start + np.arange(300, dtype=np.int64) * 1_000_000
    joint_stamp = start + np.arange(75, dtype=np.int64) * 4_000_000
    return Recording(imu_stamp, rng.normal(size=(300, 3)), rng.normal(size=(300, 3)),
                     joint_stamp, ('j1', 'j2'), rng.normal(size=(75, 2)), 'imu_link')


def length_fields(data: bytes) -> list[int]:
    """
    File offsets of the length field of every record (top level and inside uncompressed chunks).

    The walk follows the record lengths of the intact file from the magic to the footer.

    """
    fields = []
    offset = len(MCAP_MAGIC)
    while offset + RECORD_HEAD.size <= len(data):
        opcode, length = RECORD_HEAD.unpack_from(data, offset)
        fields.append(offset + 1)
        body = offset + RECORD_HEAD.size
        if opcode == OP_CHUNK:
            compression_size = struct.unpack_from('<I', data, body + 28)[0]
            compression = data[body + 32:body + 32 + compression_size]
            records = body + 32 + compression_size + 8
            end = body + length
            inner = records
            while compression == b'' and inner + RECORD_HEAD.size <= end:
                fields.append(inner + 1)
                inner += RECORD_HEAD.size + RECORD_HEAD.unpack_from(data, inner)[1]
        if opcode == OP_FOOTER:
            break
        offset = body + length
    return fields


def mutations(data: bytes, rng: np.random.Generator) -> list[tuple[str, bytes]]:
    """Named mutated copies of one MCAP file: truncations, flipped bytes, bad lengths."""
    out = []
    for _ in range(CASES_PER_KIND):
        cut = int(rng.integers(0, len(data)))
        out.append((f'truncated to {cut} bytes', data[:cut]))
    for _ in range(CASES_PER_KIND):
        mutated = bytearray(data)
        where = rng.integers(0, len(data), int(rng.integers(1, 9)))
        for k in where:
            mutated[k] ^= int(rng.integers(1, 256))
        out.append((f'bytes flipped at {sorted(where.tolist())}', bytes(mutated)))
    fields = length_fields(data)
    for _ in range(CASES_PER_KIND):
        field = int(fields[int(rng.integers(0, len(fields)))])
        values = (0, 1, 8, len(data), 2**32 - 1, 2**63, 2**64 - 1,
                  int(rng.integers(0, len(data))))
        value = values[int(rng.integers(0, len(values)))]
        mutated = bytearray(data)
        mutated[field:field + 8] = value.to_bytes(8, 'little')
        out.append((f'record length at {field} set to {value}', bytes(mutated)))
    return out


def read_outcomes(paths: list[Path]) -> dict[str, str]:
    """``load_bag`` outcome per path, from one worker process with a deadline per case."""
    worker = subprocess.Popen([sys.executable, '-c', WORKER], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env=dict(os.environ))
    outcomes: dict[str, str] = {}
    try:
        assert read_line(worker, 60.0, 'worker start-up') == 'ready'
        for path in paths:
            worker.stdin.write(f'{path}\n')
            worker.stdin.flush()
            got, outcome = read_line(worker, CASE_TIMEOUT_S, path.name)
            assert got == str(path)
            outcomes[path.name] = outcome
    finally:
        worker.kill()
        worker.wait(timeout=10.0)
    return outcomes


def read_line(worker: subprocess.Popen, timeout_s: float, case: str) -> object:
    """One JSON line from the worker; fail naming ``case`` on a timeout or a dead worker."""
    deadline = time.monotonic() + timeout_s
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            pytest.fail(f'{case}: no answer within {timeout_s:g} s (hang)')
        ready, _, _ = select.select([worker.stdout], [], [], left)
        if ready:
            line = worker.stdout.readline()
            if not line:
                pytest.fail(f'{case}: the worker died (exit code {worker.wait(timeout=10.0)})')
            return json.loads(line)


def test_mutated_mcap_files_give_a_bag_error_never_a_crash_or_hang(tmp_path: Path) -> None:
    write_recording(small_recording(), tmp_path / 'bag')
    (rosbags_file,) = (tmp_path / 'bag').glob('*.mcap')
    library_file = tmp_path / 'library.mcap'  # 4 kB zstd chunks with CRCs
    rewrite_mcap(rosbags_file, library_file, chunk_size=4096, compression=CompressionType.ZSTD)
    rng = np.random.default_rng(SEED)
    cases: dict[str, tuple[Path, str]] = {}
    paths = [rosbags_file, library_file]
    for source in (rosbags_file, library_file):
        for name, data in mutations(source.read_bytes(), rng):
            path = tmp_path / f'case_{len(cases):03d}.mcap'
            path.write_bytes(data)
            cases[path.name] = (source, name)
            paths.append(path)
    outcomes = read_outcomes(paths)
    intact = outcomes.pop(rosbags_file.name)
    assert intact.startswith('ok ') and outcomes.pop(library_file.name) == intact
    assert len(outcomes) == 6 * CASES_PER_KIND

    def allowed(source: Path, mutation: str) -> set[str]:
        if mutation.startswith('truncated'):
            return {'BagError'}
        if mutation.startswith('bytes') and source == rosbags_file:
            # rosbags stores no chunk CRC: a flipped stamp or frame_id reads as data, which the
            # reader's checks refuse (DataError), or as other values (a changed recording)
            return {'BagError', 'DataError', 'intact', 'changed'}
        # a flip the library file's chunk CRCs catch, or a length field nothing depends on
        return {'BagError', 'intact'}

    def kind(outcome: str) -> str:
        if outcome.startswith('ok '):
            return 'intact' if outcome == intact else 'changed'
        return outcome.split(':')[0]

    unexpected = {f'{name} ({cases[name][0].name}, {cases[name][1]})': outcome
                  for name, outcome in outcomes.items()
                  if kind(outcome) not in allowed(*cases[name])}
    assert unexpected == {}
    # the mutations reach the reader: most of them break the file
    errors = sum(outcome == 'BagError' for outcome in outcomes.values())
    assert errors > 3 * CASES_PER_KIND
