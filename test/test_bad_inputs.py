"""
Bad-input catalogue: every case a user can meet, through the surfaces users meet.

Each test builds its bad input in tmp_path (a simulated recording written as a rosbag2 bag by
``write_recording``, then corrupted) and checks what the user gets: the ``identify`` command's
exit code and message (in-process ``main(argv)``, and via ``.venv/bin/screw-calib`` for a few),
``read_recording``, ``identify_recording`` or ``read_calibration``. Either a clear error naming
the cause, or a result whose warning is checked and whose accuracy is checked against the
simulator's truth. ``docs/bad_inputs.md`` lists the cases with these test names.

Cases caught by ``core.data_checks`` (run by the engine first) assert the command's outcome and
the check itself; the docs mark them "data_checks".
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from screw_calib.commands.identify import main as identify_main
from screw_calib.core.description.schema import SCHEMA_VERSION
from screw_calib.core.errors import BagError, DataError, ExitCode, ModelError
from screw_calib.core.identification import (
    check_recording, DataIssue, IdentificationConfig, identify_recording, MAX_LEFT_OUT_FRACTION,
    MIN_JOINT_STEP_PERIODS)
from screw_calib.core.identification.checks import (
    GAP_PERIODS, MAX_ACCEL_M_S2, MAX_DROPPED_FRACTION)
from screw_calib.core.kinematics import tip_rms_error_mm
from screw_calib.core.planning import plan_calibration
from screw_calib.core.recording import Recording
from screw_calib.core.sensors import ideal_imu
from screw_calib.core.simulation import ArmErrorModel, simulate_recording
from screw_calib.io.bag_reader import BagReadWarning, read_recording
from screw_calib.io.bag_writer import BagWriter, write_recording
from screw_calib.io.calibration_file import dumps_calibration, loads_calibration, read_calibration
from screw_calib.io.messages import (
    header, imu_to_message, IMU_TYPE, joint_state_to_message, JOINT_STATE_TYPE,
    rosbags_message_types)
from test_data_checks import CONFIG, GRAVITY, MODEL, NOISE, PROTOCOL, simulate

PROJECT_ROOT = Path(__file__).resolve().parents[1]
SCREW_CALIB = PROJECT_ROOT / '.venv' / 'bin' / 'screw-calib'
#: Tip RMS [mm] results of clean and repaired inputs must stay below: measured 0.13-0.35 mm
#: over noise and simulation seeds 1-5 (0.17 mm at the seed used here).
ACCURATE_MM = 0.6
#: Tip RMS [mm] of arcs at 0.6 of the minimum sweep: measured 0.81-1.68 mm over seeds 1-5.
SMALL_ARCS_MM = 3.0
#: Tip RMS [mm] with the gyro clipped at 0.6 rad/s (samples left out): measured 0.45-0.64 mm
#: over simulation seeds 1-3.
CLIPPED_GYRO_MM = 0.9
#: Tip RMS [mm] with 13 Hz encoders: measured at most 0.38 mm (``test_a_13_hz_encoder``).
LOW_RATE_ENCODER_MM = 0.5


# --------------------------------------------------------------------------------- helpers

@pytest.fixture(scope='module')
def clean() -> Recording:
    """BMI088-class 3-joint recording without faults (26 s, 250 Hz IMU, 100 Hz encoders)."""
    return simulate()


@pytest.fixture(scope='module')
def clean_bags(tmp_path_factory: pytest.TempPathFactory, clean: Recording) -> dict[str, Path]:
    """Write the clean recording as MCAP and sqlite3 bags (copied, then corrupted, by tests)."""
    root = tmp_path_factory.mktemp('clean')
    return {storage: _written(clean, root / storage, storage) for storage in ('mcap', 'sqlite3')}


def _written(recording: Recording, path: Path, storage: str = 'mcap') -> Path:
    write_recording(recording, path, storage=storage)
    return path


def identify(tmp_path: Path, capsys: pytest.CaptureFixture[str], bag: Path | str,
             *options: str) -> tuple[int, str, str, Path]:
    """Run ``identify BAG -o tmp/out.yaml --quiet [options]`` in-process."""
    output = tmp_path / 'out.yaml'
    code = identify_main(['identify', str(bag), '-o', str(output), '--quiet', *options])
    out, err = capsys.readouterr()
    return code, out, err, output


def tip_error_mm(calibration: Path) -> float:
    """Tip RMS error [mm] of a written calibration against the simulated truth."""
    return tip_rms_error_mm(read_calibration(calibration), MODEL)


def copy_bag(bag: Path, destination: Path) -> tuple[Path, Path]:
    """Copy a bag folder; return the copy and its storage file."""
    shutil.copytree(bag, destination)
    storage = next(p for p in destination.iterdir() if p.suffix in ('.mcap', '.db3'))
    return destination, storage


def write_custom_bag(path: Path, recording: Recording,
                     joint_messages: list[tuple[int, list[str], list[float]]]) -> None:
    """Write a bag with the recording's IMU messages and explicit JointState messages."""
    types = rosbags_message_types()
    with BagWriter(path) as writer:
        serialize = writer.typestore.serialize_cdr
        writer.add_topic('/imu/data_raw', IMU_TYPE)
        writer.add_topic('/joint_states', JOINT_STATE_TYPE)
        for k in range(recording.imu_stamp_ns.size):
            stamp = int(recording.imu_stamp_ns[k])
            msg = imu_to_message(stamp, recording.gyro[k], recording.accel[k], 'imu_link',
                                 types=types)
            writer.write('/imu/data_raw', stamp, serialize(msg, IMU_TYPE))
        for stamp, names, positions in joint_messages:
            msg = joint_state_to_message(stamp, names, positions, types=types)
            writer.write('/joint_states', stamp, serialize(msg, JOINT_STATE_TYPE))


def number_in(pattern: str, text: str) -> float:
    """Return the number the one group of ``pattern`` captures in ``text`` (must match)."""
    match = re.search(pattern, text)
    assert match, f'{pattern!r} not in {text!r}'
    return float(match[1])


def gap_facts(stamps: np.ndarray) -> tuple[str, str]:
    """Return what check_stream_gaps says of these stamps [ns]: the gap count, the longest."""
    steps = np.diff(stamps)
    gaps = int(np.sum(steps > GAP_PERIODS * float(np.median(steps))))
    return (f'{gaps} gap{"s" if gaps > 1 else ""}', f'longest {steps.max() * 1e-9:.3f} s')


def clipped_axes(values: np.ndarray, limit: float, unit: str) -> str:
    """Return what a saturation warning says of each axis at +-``limit``: samples and runs."""
    parts = []
    for axis in range(3):
        for level in (limit, -limit):
            at_limit = values[:, axis] == level
            if at_limit.any():
                runs = int(np.sum(np.diff(at_limit.astype(np.int8)) == 1) + at_limit[0])
                parts.append(f'axis {"xyz"[axis]} at {level:+.4g} {unit} '
                             f'({int(at_limit.sum())} samples in {runs} runs)')
    return '; '.join(parts)


def issue_codes(issues: list[DataIssue]) -> list[tuple[str, str]]:
    """(code, severity) of data_checks issues."""
    return [(issue.code, issue.severity) for issue in issues]


def test_clean_bag_is_accurate_and_silent(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          clean_bags: dict[str, Path]) -> None:
    """Reference point of the catalogue: the clean bag gives exit 0, no warning, accurate."""
    code, _, err, output = identify(tmp_path, capsys, clean_bags['mcap'])
    assert (code, err) == (ExitCode.OK, '')
    assert tip_error_mm(output) < ACCURATE_MM


# ------------------------------------------------------------------------- files and bags

def test_nonexistent_bag_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Exit 3 naming the path; read_recording raises BagError."""
    code, _, err, output = identify(tmp_path, capsys, tmp_path / 'no_such_bag')
    assert code == ExitCode.BAG
    assert f'bag {tmp_path / "no_such_bag"}: no such file or folder' in err
    assert not output.exists()
    with pytest.raises(BagError, match='no such file or folder'):
        read_recording(tmp_path / 'no_such_bag')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_truncated_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                       clean_bags: dict[str, Path], storage: str) -> None:
    """The storage file cut in half (recorder killed, copy interrupted): exit 3."""
    bag, file = copy_bag(clean_bags[storage], tmp_path / 'bag')
    data = file.read_bytes()
    file.write_bytes(data[:len(data) // 2])
    code, _, err, output = identify(tmp_path, capsys, bag)
    assert code == ExitCode.BAG
    assert 'is it truncated or corrupt?' in err
    assert not output.exists()


def test_corrupt_mcap_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                          clean_bags: dict[str, Path]) -> None:
    """50 flipped bytes across an MCAP file: framing or a message breaks, exit 3."""
    bag, file = copy_bag(clean_bags['mcap'], tmp_path / 'bag')
    data = bytearray(file.read_bytes())
    for k in np.random.default_rng(0).integers(100, len(data) - 100, 50):
        data[k] ^= 0xFF
    file.write_bytes(bytes(data))
    code, _, err, output = identify(tmp_path, capsys, bag)
    assert code == ExitCode.BAG
    assert err.startswith('identify: bag error: ') and 'corrupt?' in err
    assert not output.exists()


def test_corrupt_sqlite3_payload(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                 clean: Recording, clean_bags: dict[str, Path]) -> None:
    """
    64 random bytes inside one sqlite3 message blob (no checksum there).

    The payload decodes to a finite accelerometer sample of ~1e286 m/s^2 that the bag reader
    accepts; data_checks (run by the engine) refuses it: exit 4, no calibration written.

    """
    bag, file = copy_bag(clean_bags['sqlite3'], tmp_path / 'bag')
    data = bytearray(file.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 64] = np.random.default_rng(0).integers(0, 256, 64,
                                                                 dtype=np.uint8).tobytes()
    file.write_bytes(bytes(data))
    code, _, err, output = identify(tmp_path, capsys, bag)
    assert code == ExitCode.DATA
    assert not output.exists()
    recording = read_recording(bag)
    changed = np.flatnonzero((recording.accel != clean.accel).any(axis=1))
    assert changed.size == 1 and np.abs(recording.accel[changed[0]]).max() > 1e100
    beyond = f'imu linear_acceleration: {changed.size} samples beyond {MAX_ACCEL_M_S2:g} m/s^2'
    assert beyond in err
    issues = check_recording(recording)
    assert issue_codes(issues) == [('implausible_values', 'error')]
    assert issues[0].message.startswith(f'{beyond} (first at sample {changed[0]}')


def test_empty_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Topics declared but no messages, and a bag with no topics at all: exit 3."""
    with BagWriter(tmp_path / 'topics_only') as writer:
        writer.add_topic('/imu/data_raw', IMU_TYPE)
        writer.add_topic('/joint_states', JOINT_STATE_TYPE)
    code, _, err, _ = identify(tmp_path, capsys, tmp_path / 'topics_only')
    assert code == ExitCode.BAG
    assert "topic '/imu/data_raw': the bag has no messages on it" in err
    with BagWriter(tmp_path / 'nothing'):
        pass
    code, _, err, _ = identify(tmp_path, capsys, tmp_path / 'nothing')
    assert code == ExitCode.BAG
    assert 'the bag has no topics' in err


def test_missing_topic(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                       clean_bags: dict[str, Path]) -> None:
    """The IMU on another topic name: exit 3 naming the topic and what the bag has."""
    code, _, err, _ = identify(tmp_path, capsys, clean_bags['mcap'], '--imu-topic', '/imu/data')
    assert code == ExitCode.BAG
    assert "topic '/imu/data' not found in the bag" in err
    assert "sensor_msgs/msg/Imu topics present: ['/imu/data_raw'] (choose one with " \
           '--imu-topic)' in err


def test_wrong_message_type_on_topic(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                     clean: Recording) -> None:
    """/joint_states carries std_msgs/String: exit 3 with expected and got types."""
    types = rosbags_message_types()
    with BagWriter(tmp_path / 'bag') as writer:
        writer.add_topic('/imu/data_raw', IMU_TYPE)
        writer.add_topic('/joint_states', 'std_msgs/msg/String')
        for k in range(100):
            stamp = int(clean.imu_stamp_ns[k])
            writer.write_message('/imu/data_raw', stamp, imu_to_message(
                stamp, clean.gyro[k], clean.accel[k], 'imu_link', types=types))
            writer.write_message('/joint_states', stamp,
                                 types('std_msgs/msg/String')(data='j1 0.1'))
    code, _, err, _ = identify(tmp_path, capsys, tmp_path / 'bag')
    assert code == ExitCode.BAG
    assert "topic '/joint_states': expected type sensor_msgs/msg/JointState, got " \
           'std_msgs/msg/String' in err


# ------------------------------------------------------------------------------- samples

@pytest.mark.parametrize('field, label', [('accel', 'angular_velocity/linear_acceleration'),
                                          ('joint_positions', 'positions of')])
def test_nan_inf_samples(tmp_path: Path, capsys: pytest.CaptureFixture[str], clean: Recording,
                         field: str, label: str) -> None:
    """
    Three IMU samples with NaN / two encoder samples with Inf: left out with a warning.

    More than ``MAX_LEFT_OUT_FRACTION`` of a topic's messages: exit 4 stating the threshold.

    """
    values = getattr(clean, field).copy()
    bad = [5, 900, 1800] if field == 'accel' else [40, 41]
    values[bad, 1] = math.nan if field == 'accel' else math.inf
    bag = _written(dataclasses.replace(clean, **{field: values}), tmp_path / 'bag')
    code, _, err, output = identify(tmp_path, capsys, bag)
    assert code == ExitCode.OK
    topic = '/imu/data_raw' if field == 'accel' else '/joint_states'
    count = values.shape[0]
    assert f'{topic}: {len(bad)} of {count} messages have NaN/Inf {label}' in err
    assert f'(first at message {bad[0]}): left out' in err
    assert tip_error_mm(output) < ACCURATE_MM
    too_many = int(MAX_LEFT_OUT_FRACTION * count) + 1
    values[np.arange(too_many) * (count // too_many), 0] = math.nan
    bag = _written(dataclasses.replace(clean, **{field: values}), tmp_path / 'bag2')
    output.unlink()
    code, _, err, output = identify(tmp_path, capsys, bag)
    assert code == ExitCode.DATA
    left_out = int((~np.isfinite(values)).any(axis=1).sum())
    assert f'{topic}: {left_out} of {count} messages have NaN/Inf' in err
    assert f'{left_out} bad samples, expected at most {100 * MAX_LEFT_OUT_FRACTION:g}% of ' \
           f'{count}' in err
    assert not output.exists()


def test_a_stamp_that_goes_back_once(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                     clean: Recording) -> None:
    """
    One IMU message stamped 0 (a driver glitch) mid-stream: left out with a warning naming it.

    The stream resumes its order after it, so it is no clock jump. The same goes for the
    engine given a ``Recording`` directly (the live path, converters).

    """
    stamps = clean.imu_stamp_ns.copy()
    k = stamps.size // 3
    stamps[k] = 0
    write_custom_bag(tmp_path / 'bag', dataclasses.replace(clean, imu_stamp_ns=stamps), [
        (int(t), list(clean.joint_names), list(q))
        for t, q in zip(clean.joint_stamp_ns, clean.joint_positions)])
    code, _, err, output = identify(tmp_path, capsys, tmp_path / 'bag')
    assert code == ExitCode.OK
    back_s = -clean.imu_stamp_ns[k - 1] * 1e-9
    assert f'/imu/data_raw: 1 of {stamps.size} messages have a stamp far out of order (first ' \
           f'at message {k}: {back_s:+.3f} s off its neighbour' in err
    assert tip_error_mm(output) < ACCURATE_MM
    with pytest.warns(BagReadWarning, match='stamp far out of order'):
        read = read_recording(tmp_path / 'bag')
    assert np.array_equal(read.imu_stamp_ns, np.delete(clean.imu_stamp_ns, k))
    direct = identify_recording(dataclasses.replace(clean, imu_stamp_ns=stamps))
    assert any('1 of' in text and 'stamp far out of order' in text for text in direct.warnings)


def test_duplicated_stamps(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                           clean: Recording) -> None:
    """
    1% of IMU messages recorded twice: copies dropped with a warning; still accurate.

    The same stamp with different values is ambiguous (two publishers?): exit 4.

    """
    copies = np.arange(0, clean.imu_stamp_ns.size, 100)
    rows = np.sort(np.concatenate([np.arange(clean.imu_stamp_ns.size), copies]))
    doubled = Recording(clean.imu_stamp_ns[rows], clean.gyro[rows], clean.accel[rows],
                        clean.joint_stamp_ns, clean.joint_names, clean.joint_positions)
    code, _, err, output = identify(tmp_path, capsys, _written(doubled, tmp_path / 'bag'))
    assert code == ExitCode.OK
    assert f'/imu/data_raw: {copies.size} duplicate messages (same stamp and values) ' \
           'dropped' in err
    assert tip_error_mm(output) < ACCURATE_MM
    gyro = doubled.gyro.copy()
    gyro[1] += 0.01                                       # row 1 repeats row 0's stamp
    conflicting = dataclasses.replace(doubled, gyro=gyro)
    code, _, err, _ = identify(tmp_path, capsys, _written(conflicting, tmp_path / 'bag2'))
    assert code == ExitCode.DATA
    assert 'pairs of messages share a header stamp but differ' in err


def test_joint_states_stamped_nearly_together(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], clean: Recording) -> None:
    """
    Receipt-time JointState stamps 1 us after the previous one (a jittered driver): averaged.

    A cubic spline through two knots 1 us apart among 10 ms steps rings by orders of magnitude
    and swamps the lag search; averaged with their predecessor (warned), the samples serve.

    """
    stamps = clean.joint_stamp_ns.copy()
    piled = np.arange(50, stamps.size - 1, 97)
    stamps[piled] = stamps[piled - 1] + 1_000
    piled_up = dataclasses.replace(clean, joint_stamp_ns=stamps)
    code, _, err, output = identify(tmp_path, capsys, _written(piled_up, tmp_path / 'bag'))
    assert code == ExitCode.OK, err
    assert f'joint_states: {piled.size} of {stamps.size} samples stamped within ' \
           f'{MIN_JOINT_STEP_PERIODS:g} of a sample period of the previous one were averaged' \
           in err
    assert tip_error_mm(output) < ACCURATE_MM
    assert read_calibration(output).metadata['lag_s'] == pytest.approx(0.0, abs=2e-3)


def test_an_80_ms_imu_lag(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                          clean: Recording) -> None:
    """IMU stamps 80 ms late (a wireless IMU): found by the default search, silent, accurate."""
    late = dataclasses.replace(clean, imu_stamp_ns=clean.imu_stamp_ns + 80_000_000)
    code, _, err, output = identify(tmp_path, capsys, _written(late, tmp_path / 'late'))
    assert (code, err) == (ExitCode.OK, '')
    assert read_calibration(output).metadata['lag_s'] == pytest.approx(0.08, abs=2e-4)
    assert tip_error_mm(output) < ACCURATE_MM


def test_out_of_order_stamps(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                             clean: Recording) -> None:
    """Every 50th pair of IMU messages swapped (receive order): sorted with a warning."""
    rows = np.arange(clean.imu_stamp_ns.size)
    swapped = np.arange(10, rows.size - 1, 50)
    rows[swapped], rows[swapped + 1] = rows[swapped + 1], rows[swapped].copy()
    # Each swap is one backward step, as long as one sample period of the clean stamps.
    worst_ns = int(np.max(clean.imu_stamp_ns[swapped + 1] - clean.imu_stamp_ns[swapped]))
    # Recording requires increasing stamps: write the swapped order as raw messages.
    types = rosbags_message_types()
    with BagWriter(tmp_path / 'swapped') as writer:
        serialize = writer.typestore.serialize_cdr
        writer.add_topic('/imu/data_raw', IMU_TYPE)
        writer.add_topic('/joint_states', JOINT_STATE_TYPE)
        for k in rows:
            stamp = int(clean.imu_stamp_ns[k])
            writer.write('/imu/data_raw', stamp, serialize(imu_to_message(
                stamp, clean.gyro[k], clean.accel[k], 'imu_link', types=types), IMU_TYPE))
        for stamp, positions in zip(clean.joint_stamp_ns, clean.joint_positions):
            writer.write('/joint_states', int(stamp), serialize(joint_state_to_message(
                int(stamp), clean.joint_names, positions, types=types), JOINT_STATE_TYPE))
    code, _, err, output = identify(tmp_path, capsys, tmp_path / 'swapped')
    assert code == ExitCode.OK
    assert f'/imu/data_raw: {swapped.size} messages out of stamp order (by up to ' \
           f'{worst_ns * 1e-6:.3f} ms); sorted by header stamp' in err
    assert tip_error_mm(output) < ACCURATE_MM


def test_imu_gaps_dropped_messages(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                   clean: Recording) -> None:
    """3% of IMU messages dropped at random plus one 0.8 s hole: warnings, still accurate."""
    keep = np.random.default_rng(5).random(clean.imu_stamp_ns.size) > 0.03
    keep[3000:3200] = False
    lossy = Recording(clean.imu_stamp_ns[keep], clean.gyro[keep], clean.accel[keep],
                      clean.joint_stamp_ns, clean.joint_names, clean.joint_positions)
    code, _, err, output = identify(tmp_path, capsys, _written(lossy, tmp_path / 'bag'))
    assert code == ExitCode.OK
    gap_lines = [line for line in err.splitlines() if 'gap' in line]
    assert len(gap_lines) == 1, gap_lines                 # one warning for the one hole
    count, longest = gap_facts(lossy.imu_stamp_ns)
    assert f'imu: {count} longer than' in gap_lines[0] and longest in gap_lines[0]
    assert 'irregular' in err
    assert tip_error_mm(output) < ACCURATE_MM


def test_too_many_dropped_imu_samples(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      clean: Recording) -> None:
    """40 % of the IMU messages dropped at random: exit 4 stating the threshold."""
    keep = np.random.default_rng(6).random(clean.imu_stamp_ns.size) > 0.4
    lossy = Recording(clean.imu_stamp_ns[keep], clean.gyro[keep], clean.accel[keep],
                      clean.joint_stamp_ns, clean.joint_names, clean.joint_positions)
    code, _, err, output = identify(tmp_path, capsys, _written(lossy, tmp_path / 'bag'))
    assert code == ExitCode.DATA
    expected = int(round((lossy.imu_stamp_ns[-1] - lossy.imu_stamp_ns[0])
                         / np.median(np.diff(lossy.imu_stamp_ns)))) + 1
    assert f'imu: {expected - keep.sum()} of the {expected} samples' in err
    assert f'expected at most {100 * MAX_DROPPED_FRACTION:g}%' in err
    assert not output.exists()


def test_clock_jump_backward(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                             clean: Recording) -> None:
    """Encoder (JointState) stamps jump back 5 s halfway (clock reset): exit 4 naming the jump."""
    half = clean.joint_stamp_ns.size // 2
    stamps = clean.joint_stamp_ns.copy()
    stamps[half:] -= 5_000_000_000
    write_custom_bag(tmp_path / 'bag', clean, [
        (int(s), list(clean.joint_names), list(p)) for s, p in zip(stamps,
                                                                   clean.joint_positions)])
    code, _, err, _ = identify(tmp_path, capsys, tmp_path / 'bag')
    assert code == ExitCode.DATA
    back_s = (stamps[half - 1] - stamps[half]) * 1e-9
    assert f'/joint_states: header stamps jump back by {back_s:.3f} s (first backward step ' \
           f'after message {half - 1})' in err
    assert 'a clock jump, not reordering' in err


def test_clock_jump_forward(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                            clean: Recording) -> None:
    """
    IMU stamps jump forward 3 s halfway: every later sample pairs with the wrong encoder.

    Exit 4 naming the clock jump (data_checks, run by the engine before the fit, which would
    otherwise blame the encoder scale).

    """
    stamps = clean.imu_stamp_ns.copy()
    half = stamps.size // 2
    stamps[half:] += 3_000_000_000
    jump_s = (stamps[half] - stamps[half - 1]) * 1e-9
    jump = f'imu: header stamps jump forward by {jump_s:.3f} s after sample {half - 1}'
    jumped = dataclasses.replace(clean, imu_stamp_ns=stamps)
    code, _, err, output = identify(tmp_path, capsys, _written(jumped, tmp_path / 'bag'))
    assert code == ExitCode.DATA
    assert not output.exists()
    assert jump in err and 'a clock jump' in err
    assert 'encoder scale' not in err
    recording = read_recording(tmp_path / 'bag')
    issues = check_recording(recording)
    assert issue_codes(issues)[0] == ('clock_jump', 'error')
    assert issues[0].message.startswith(jump)


def test_streams_on_different_clocks(clean: Recording) -> None:
    """IMU stamped in another time base (20 s off): data_checks 'stream_overlap' error."""
    late = dataclasses.replace(clean, imu_stamp_ns=clean.imu_stamp_ns + 20_000_000_000)
    issues = check_recording(late)
    assert issue_codes(issues) == [('stream_overlap', 'error')]
    assert 'different clocks' in issues[0].message
    with pytest.raises(DataError):          # the engine refuses too, under another name
        identify_recording(late)


# ------------------------------------------------------------------------------- motion

def test_joint_never_moves(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """j2 never moves: exit 4 naming it; with --joints j1,j3 the others are identified."""
    plan = plan_calibration(MODEL.home, PROTOCOL, joints=(0, 2))
    recording = simulate_recording(MODEL, GRAVITY, plan, NOISE, CONFIG)
    bag = _written(recording, tmp_path / 'bag')
    code, _, err, output = identify(tmp_path, capsys, bag)
    assert code == ExitCode.DATA
    j2_range_deg = math.degrees(np.ptp(recording.joint_positions[:, 1]))
    assert f"joint 'j2': never moves (position range {j2_range_deg:.3f} deg)" in err
    assert not output.exists()
    code, _, _, output = identify(tmp_path, capsys, bag, '--joints', 'j1,j3')
    assert code == ExitCode.OK
    assert [j.name for j in read_calibration(output).joints] == ['j1', 'j3']


def test_two_joints_moving_together_throughout(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """Every arc moves all three joints at once: exit 4, 'never moves alone'."""
    single = plan_calibration(MODEL.home[:1], PROTOCOL)
    rate = CONFIG.imu_rate_hz
    t = np.arange(int(single.duration_s * rate) + 1) / rate
    q1, qd1, qdd1 = single.sample(t)
    q = MODEL.home + (q1 - MODEL.home[0]) * np.array([1.0, 0.7, -0.5])
    qd = qd1 * np.array([1.0, 0.7, -0.5])
    qdd = qdd1 * np.array([1.0, 0.7, -0.5])
    gyro, accel = ideal_imu(MODEL, q, qd, qdd, GRAVITY)
    gyro, accel = NOISE.apply(gyro, accel, rate, np.random.default_rng(3))
    stamps = CONFIG.start_stamp_ns + np.round(t * 1e9).astype(np.int64)
    recording = Recording(stamps, gyro, accel, stamps[::2], MODEL.names, q[::2])
    code, _, err, output = identify(tmp_path, capsys, _written(recording, tmp_path / 'bag'))
    assert code == ExitCode.DATA
    assert re.search(r"joint 'j\d': never moves alone \(only together with other joints\)",
                     err)
    assert not output.exists()


def test_arcs_too_small_to_observe(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Arcs of a tenth of ``min_sweep_rad``: exit 4; of 0.6 of it: a warning on every joint."""
    minimum_deg = math.degrees(IdentificationConfig().min_sweep_rad)
    tiny = simulate(protocol=dataclasses.replace(PROTOCOL,
                                                 sweep_rad=math.radians(0.1 * minimum_deg)))
    code, _, err, _ = identify(tmp_path, capsys, _written(tiny, tmp_path / 'tiny'))
    assert code == ExitCode.DATA
    assert "joint 'j1': arcs too small to observe" in err
    # The sweep seen on the encoders: the commanded one (measured 0.500 deg for 0.5 deg).
    assert abs(number_in(r"'j1': arcs too small to observe \(largest sweep ([0-9.]+) deg", err)
               - 0.1 * minimum_deg) < 0.01 * minimum_deg
    small = simulate(protocol=dataclasses.replace(PROTOCOL,
                                                  sweep_rad=math.radians(0.6 * minimum_deg)))
    code, _, err, output = identify(tmp_path, capsys, _written(small, tmp_path / 'small'))
    assert code == ExitCode.OK
    below = f'below {minimum_deg:.1f} deg'
    for name in MODEL.names:
        swept = number_in(f'{name}: largest arc sweeps ([0-9.]+) deg, {below}: point poorly '
                          'observable', err)
        assert abs(swept - 0.6 * minimum_deg) < 0.01 * minimum_deg, (name, swept)
    model = read_calibration(output)
    assert all(below in ' '.join(j.quality.warnings) for j in model.joints)
    assert tip_error_mm(output) < SMALL_ARCS_MM           # poorer, and said so


# ------------------------------------------------------------------------------- sensors

def test_saturated_gyro(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """
    Gyro range 0.6 rad/s below the arcs' 1 rad/s peaks: clipped samples left out, per joint.

    Each axis clips at both signs; the warning names them, and each joint's warning how many of
    its samples were clipped. A range of 0.25 rad/s leaves a joint too little: exit 4 naming
    the joint, the count and the minimum.

    """
    limit = 0.6
    clipped = simulate(dataclasses.replace(NOISE, gyro_range=limit))
    code, _, err, output = identify(tmp_path, capsys, _written(clipped, tmp_path / 'bag'))
    assert code == ExitCode.OK
    assert f'gyro saturates: {clipped_axes(clipped.gyro, limit, "rad/s")}; ' in err
    assert tip_error_mm(output) < CLIPPED_GYRO_MM
    at_limit = (np.abs(clipped.gyro) >= limit).any(axis=1)
    model = read_calibration(output)
    for joint in model.joints:
        text = ' '.join(joint.quality.warnings)
        count = int(number_in(r'(\d+) of its \d+ IMU samples are clipped', text))
        assert 0 < count <= at_limit.sum()
    issues = check_recording(clipped)
    assert issue_codes(issues) == [('saturation', 'warning')]
    too_low = simulate(dataclasses.replace(NOISE, gyro_range=0.25))
    output.unlink()
    code, _, err, output = identify(tmp_path, capsys, _written(too_low, tmp_path / 'bag2'))
    assert code == ExitCode.DATA
    assert re.search(r"joint 'j\d': \d+ of its \d+ IMU samples are clipped .*; the \d+ used "
                     r'carry \d+% of its motion, expected at least 25%', err), err
    assert not output.exists()


def test_saturated_accelerometer(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Accelerometer range 11 m/s^2, just above gravity: clipped at arc peaks, left out."""
    limit = 11.0
    clipped = simulate(dataclasses.replace(NOISE, accel_range=limit))
    code, _, err, output = identify(tmp_path, capsys, _written(clipped, tmp_path / 'bag'))
    assert code == ExitCode.OK
    assert f'accelerometer saturates: {clipped_axes(clipped.accel, limit, "m/s^2")}; ' in err
    count = int(np.sum(np.abs(clipped.accel) >= limit))
    assert f'j1: {count} of its ' in err                # all in j1's arcs
    assert tip_error_mm(output) < ACCURATE_MM
    issues = check_recording(clipped)
    assert issue_codes(issues) == [('saturation', 'warning')]


def test_a_13_hz_encoder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """
    Encoders at 13 Hz (the real ABB recordings) against a 250 Hz and a 1 kHz IMU: accurate.

    Stamped on receipt with 1 ms jitter. Measured over simulation seeds 1-5: 0.14-0.32 mm
    (250 Hz IMU) and 0.12-0.37 mm (1 kHz), as with 100 Hz encoders (0.14-0.32 and 0.12-0.37 mm).

    """
    plan = plan_calibration(MODEL.home, PROTOCOL)
    arm = ArmErrorModel(joint_rate_hz=13.0, joint_stamp_jitter_s=1e-3)
    for rate in (250.0, 1000.0):
        recording = simulate_recording(MODEL, GRAVITY, plan, NOISE,
                                       dataclasses.replace(CONFIG, imu_rate_hz=rate),
                                       arm_errors=arm)
        interval_s = float(np.median(np.diff(recording.joint_stamp_ns))) * 1e-9
        assert interval_s == pytest.approx(1 / 13.0, rel=0.05)
        code, _, err, output = identify(tmp_path, capsys,
                                        _written(recording, tmp_path / f'bag{rate:g}'))
        assert code == ExitCode.OK, err
        assert tip_error_mm(output) < LOW_RATE_ENCODER_MM


def test_joint_angles_in_degrees(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                 clean: Recording) -> None:
    """Encoders published in degrees (gyro rate / encoder rate = 0.01745): exit 4."""
    degrees = dataclasses.replace(clean, joint_positions=np.degrees(clean.joint_positions))
    code, _, err, output = identify(tmp_path, capsys, _written(degrees, tmp_path / 'bag'))
    assert code == ExitCode.DATA
    scale = number_in(r'the gyro turns ([0-9.e-]+) rad per encoder unit about the axis '
                      r'\(expected 1: encoder positions in radians\)', err)
    assert math.isclose(scale, math.radians(1.0), rel_tol=1e-3), scale
    assert not output.exists()


def test_imu_not_rigidly_mounted_vibration(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """30 Hz mount vibration (0.3 m/s^2 RMS): result still accurate, data_checks warns."""
    rms, frequency_hz = 0.3, 30.0
    shaken = simulate(dataclasses.replace(NOISE, vibration_accel_rms=rms,
                                          vibration_frequency_hz=frequency_hz))
    code, _, err, output = identify(tmp_path, capsys, _written(shaken, tmp_path / 'bag'))
    assert code == ExitCode.OK
    assert tip_error_mm(output) < ACCURATE_MM
    tone = r'accelerometer axis [xyz]: narrowband vibration at ([0-9.]+) Hz'
    assert abs(number_in('identify: warning: ' + tone, err) - frequency_hz) < 0.5
    assert math.isclose(number_in(r'vibration at [0-9.]+ Hz, ([0-9.]+) m/s\^2 RMS', err), rms,
                        rel_tol=0.05)
    issues = check_recording(shaken)
    assert issue_codes(issues) == [('vibration', 'warning')]
    assert abs(number_in(tone, issues[0].message) - frequency_hz) < 0.5


def test_motor_vibration_following_the_speed(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str],
                                             clean: Recording) -> None:
    """
    A vibration whose frequency follows the joint speed (20-60 Hz, 0.5 m/s^2 at full speed).

    No steady tone, so the data checks stay quiet; the engine warns per joint that moving
    that joint shakes the IMU, and the result is still accurate (the kernel filters it out).
    """
    rate = np.linalg.norm(clean.gyro, axis=1)
    speed = np.convolve(rate, np.ones(25) / 25, 'same')
    speed /= speed.max()
    dt_s = float(np.median(np.diff(clean.imu_stamp_ns))) * 1e-9
    motor = 0.5 * np.sin(2 * math.pi * np.cumsum(20.0 + 40.0 * speed) * dt_s) * speed
    shaken = dataclasses.replace(clean, accel=clean.accel + motor[:, None] * [1.0, 0.5, -0.7])
    assert check_recording(shaken) == []
    code, _, err, output = identify(tmp_path, capsys, _written(shaken, tmp_path / 'bag'))
    assert code == ExitCode.OK
    assert tip_error_mm(output) < ACCURATE_MM
    for name in MODEL.names:
        assert re.search(f'identify: warning: {name}: motion-excited vibration: accelerometer '
                         r'content above [0-9.]+ Hz is [0-9.]+ x higher while this joint moves '
                         'fast than at rest, with no steady tone', err), err
    assert 'narrowband vibration' not in err


def test_imu_wobbling_at_low_frequency(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """A 5 Hz wobble of 3 m/s^2 RMS passes the kernel: a wrong result, warned per joint."""
    wobbly = simulate(dataclasses.replace(NOISE, vibration_accel_rms=3.0,
                                          vibration_frequency_hz=5.0))
    code, _, err, output = identify(tmp_path, capsys, _written(wobbly, tmp_path / 'bag'))
    assert code == ExitCode.OK
    for name in MODEL.names:
        assert f'identify: warning: {name}: accelerometer residual' in err
    assert 'non-rigid IMU mount, vibration or unmodelled motion' in err
    assert tip_error_mm(output) > ACCURATE_MM


# ---------------------------------------------------------------------- JointState layout

def test_joint_missing_from_some_messages(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          clean: Recording) -> None:
    """Every 10th JointState lacks j2: those messages dropped with a count; still accurate."""
    messages = []
    for k, (stamp, positions) in enumerate(zip(clean.joint_stamp_ns, clean.joint_positions)):
        names, values = list(clean.joint_names), list(positions)
        if k % 10 == 5:
            del names[1], values[1]
        messages.append((int(stamp), names, values))
    write_custom_bag(tmp_path / 'bag', clean, messages)
    code, _, err, output = identify(tmp_path, capsys, tmp_path / 'bag')
    assert code == ExitCode.OK
    dropped = sum(1 for k in range(len(messages)) if k % 10 == 5)
    assert f'/joint_states: dropped {dropped} of {len(messages)} messages that lack a ' \
           f'requested joint (j2 missing from {dropped})' in err
    assert tip_error_mm(output) < ACCURATE_MM


def test_name_order_changing_between_messages(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str],
                                              clean: Recording) -> None:
    """Name order rotates every message (a driver iterating a dict): matched by name."""
    messages = []
    for k, (stamp, positions) in enumerate(zip(clean.joint_stamp_ns, clean.joint_positions)):
        order = np.roll(np.arange(3), k % 3)
        messages.append((int(stamp), [clean.joint_names[i] for i in order],
                         list(positions[order])))
    write_custom_bag(tmp_path / 'bag', clean, messages)
    code, _, err, output = identify(tmp_path, capsys, tmp_path / 'bag', '--joints', 'j1,j2,j3')
    assert code == ExitCode.OK
    layouts = len({tuple(names) for _, names, _ in messages})
    assert f'/joint_states: joint name order changes between messages ({layouts} different ' \
           'name lists); matched by name' in err
    assert tip_error_mm(output) < ACCURATE_MM
    with pytest.warns(BagReadWarning, match='matched by name'):
        recording = read_recording(tmp_path / 'bag', joints=('j1', 'j2', 'j3'))
    np.testing.assert_array_equal(recording.joint_positions, clean.joint_positions)


# --------------------------------------------------------------------------- calibration

@pytest.fixture()
def calibration_text() -> str:
    """Return a valid calibration YAML of the test arm."""
    return dumps_calibration(MODEL)


def test_calibration_yaml_non_unit_axis(tmp_path: Path, calibration_text: str) -> None:
    """An axis of norm 2 (hand-edited file): ModelError naming the file, joint and field."""
    model = loads_calibration(calibration_text)
    axis = [float(v) for v in model.joints[1].axis]
    edited = calibration_text.replace(
        f'axis: [{axis[0]!r}, {axis[1]!r}, {axis[2]!r}]',
        f'axis: [{2 * axis[0]!r}, {2 * axis[1]!r}, {2 * axis[2]!r}]')
    assert edited != calibration_text
    path = tmp_path / 'calibration.yaml'
    path.write_text(edited)
    with pytest.raises(ModelError) as info:
        read_calibration(path)
    text = str(info.value)
    assert text.startswith(str(path)) and "'j2'" in text and 'field axis: expected a unit ' \
        'vector' in text


def test_calibration_yaml_unknown_version(tmp_path: Path, calibration_text: str) -> None:
    """version: 2 (a newer writer): ModelError saying which versions this reader knows."""
    path = tmp_path / 'calibration.yaml'
    newer = SCHEMA_VERSION + 1
    edited = calibration_text.replace(f'version: {SCHEMA_VERSION}', f'version: {newer}')
    assert edited != calibration_text
    path.write_text(edited)
    with pytest.raises(ModelError, match=rf'field screw_calib.version: expected {SCHEMA_VERSION} '
                                         rf'\(the only schema this reader knows\), got {newer}'):
        read_calibration(path)


# ------------------------------------------------------------------------- subprocesses

def run_screw_calib(*args: str) -> subprocess.CompletedProcess[str]:
    """``.venv/bin/screw-calib ARGS`` in a subprocess (the executable users run)."""
    return subprocess.run([str(SCREW_CALIB), *args], capture_output=True, text=True,
                          timeout=120, check=False)


def test_subprocess_exit_codes(tmp_path: Path, clean_bags: dict[str, Path]) -> None:
    """The installed executable: usage error 2, missing bag 3, clean bag 0 (accurate)."""
    usage = run_screw_calib('identify', str(clean_bags['mcap']), '-o', str(tmp_path / 'a.yaml'),
                            '--gravity', 'sideways')
    assert usage.returncode == ExitCode.USAGE
    assert "argument --gravity: invalid choice: 'sideways'" in usage.stderr
    missing = run_screw_calib('identify', str(tmp_path / 'absent'), '-o',
                              str(tmp_path / 'b.yaml'))
    assert missing.returncode == ExitCode.BAG
    assert missing.stderr.startswith('identify: bag error: bag ')
    assert 'Traceback' not in missing.stderr
    ok = run_screw_calib('identify', str(clean_bags['mcap']), '-o', str(tmp_path / 'c.yaml'))
    assert ok.returncode == ExitCode.OK, ok.stderr
    assert tip_error_mm(tmp_path / 'c.yaml') < ACCURATE_MM


PEAK_RSS_SCRIPT = """
import resource, subprocess, sys
code = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL).returncode
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
sys.exit(code)
"""


def peak_rss_kib(*args: str) -> int:
    """Peak RSS [KiB] of ``screw-calib ARGS`` run as a child of a fresh Python process."""
    done = subprocess.run([sys.executable, '-c', PEAK_RSS_SCRIPT, str(SCREW_CALIB), *args],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == ExitCode.OK, done.stderr
    return int(done.stdout.split()[-1])


def test_large_extra_topic_memory_stays_bounded(tmp_path: Path, clean: Recording) -> None:
    """
    192 MB of 3 MB camera images interleaved with the IMU: memory does not follow them.

    The same recording with and without the images: both identify to the same screws, and
    the peak RSS of the identify process grows by less than a quarter of the images' size
    (structural bound: the reader skips other topics' messages; MCAP chunks are read one at a
    time).

    """
    plain = _written(clean, tmp_path / 'plain')
    types = rosbags_message_types()
    image_bytes = 1000 * 1000 * 3
    pixels = np.random.default_rng(0).integers(0, 256, image_bytes, dtype=np.uint8)
    count = 64
    with BagWriter(tmp_path / 'camera') as writer:
        serialize = writer.typestore.serialize_cdr
        writer.add_topic('/imu/data_raw', IMU_TYPE)
        writer.add_topic('/joint_states', JOINT_STATE_TYPE)
        writer.add_topic('/camera/image_raw', 'sensor_msgs/msg/Image')
        image_stamps = np.linspace(clean.imu_stamp_ns[0], clean.imu_stamp_ns[-1], count)
        image = None
        next_image = 0
        joint = 0
        for k in range(clean.imu_stamp_ns.size):
            stamp = int(clean.imu_stamp_ns[k])
            while next_image < count and image_stamps[next_image] <= stamp:
                if image is None:
                    image = serialize(types('sensor_msgs/msg/Image')(
                        header=header(stamp, 'camera', types), height=1000, width=1000,
                        encoding='rgb8', is_bigendian=0, step=3000, data=pixels),
                        'sensor_msgs/msg/Image')
                writer.write('/camera/image_raw', stamp, image)
                next_image += 1
            writer.write('/imu/data_raw', stamp, serialize(imu_to_message(
                stamp, clean.gyro[k], clean.accel[k], 'imu_link', types=types), IMU_TYPE))
            while joint < clean.joint_stamp_ns.size and clean.joint_stamp_ns[joint] <= stamp:
                js = int(clean.joint_stamp_ns[joint])
                writer.write('/joint_states', js, serialize(joint_state_to_message(
                    js, clean.joint_names, clean.joint_positions[joint], types=types),
                    JOINT_STATE_TYPE))
                joint += 1
        assert writer.counts['/camera/image_raw'] == count
    extra_bytes = count * image_bytes
    bag_bytes = sum(p.stat().st_size for p in (tmp_path / 'camera').iterdir())
    assert bag_bytes > extra_bytes
    rss_plain = peak_rss_kib('identify', str(plain), '-o', str(tmp_path / 'plain.yaml'))
    rss_camera = peak_rss_kib('identify', str(tmp_path / 'camera'), '-o',
                              str(tmp_path / 'camera.yaml'))
    growth_bytes = (rss_camera - rss_plain) * 1024
    assert growth_bytes < 0.25 * extra_bytes, (rss_plain, rss_camera)
    plain_model = read_calibration(tmp_path / 'plain.yaml')
    camera_model = read_calibration(tmp_path / 'camera.yaml')
    for a, b in zip(plain_model.joints, camera_model.joints):
        np.testing.assert_array_equal(a.axis, b.axis)
        np.testing.assert_array_equal(a.point, b.point)


def test_catalogue_is_documented(project_root: Path) -> None:
    """Every test of this file appears in docs/bad_inputs.md, and the table has >= 20 rows."""
    text = (project_root / 'docs' / 'bad_inputs.md').read_text()
    names = [name for name in globals() if name.startswith('test_')
             and name != 'test_catalogue_is_documented']
    missing = [name for name in names if f'`{name}`' not in text]
    assert missing == []
    rows = [line for line in text.splitlines() if line.startswith('| ') and '`test_' in line]
    assert len(rows) >= 20
