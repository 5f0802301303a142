"""Bag writer and reader: round trips in both storages, readability by other tools, bad inputs."""

from __future__ import annotations

import math
from pathlib import Path

from bag_support import rewrite_mcap
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from screw_calib.core.errors import BagError, DataError
from screw_calib.core.identification.checks import check_stream_gaps
from screw_calib.core.recording import Recording
from screw_calib.io.bag_reader import BagReadWarning, load_bag, read_recording
from screw_calib.io.bag_writer import BagWriter, write_recording
from screw_calib.io.mcap_reader import mcap_catalog, read_indexed, read_sequentially
from screw_calib.io.messages import (
    imu_to_message, jazzy_typestore, joint_state_to_message, rosbags_message_types)

JOINTS = ('j1', 'j2', 'j3')


def make_recording(seed: int = 0, n_imu: int = 400, n_joint: int = 97) -> Recording:
    """Seeded random recording with awkward stamps (not multiples of a period)."""
    rng = np.random.default_rng(seed)
    start = 1_765_000_000_123_456_789
    imu_stamp = start + np.cumsum(rng.integers(900_000, 1_100_000, n_imu))
    joint_stamp = start + 77 + np.cumsum(rng.integers(3_000_000, 5_000_000, n_joint))
    return Recording(imu_stamp, rng.normal(size=(n_imu, 3)), rng.normal(size=(n_imu, 3)) * 9.0,
                     joint_stamp, JOINTS, rng.normal(size=(n_joint, len(JOINTS))), 'imu_link')


def read_all(path: Path) -> dict[str, list[tuple[int, object]]]:
    """Every message per topic, deserialised by rosbags' generic deserialiser."""
    out: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
        for connection, stamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                (stamp, reader.deserialize(raw, connection.msgtype)))
    return out


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_write_recording_is_read_back_by_rosbags(tmp_path: Path, storage: str) -> None:
    recording = make_recording()
    counts = write_recording(recording, tmp_path / 'bag', storage=storage)
    assert counts == {'/imu/data_raw': 400, '/joint_states': 97}
    messages = read_all(tmp_path / 'bag')
    imu = messages['/imu/data_raw']
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in imu]
    np.testing.assert_array_equal(stamps, recording.imu_stamp_ns)
    gyro = [[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] for _, m in imu]
    np.testing.assert_array_equal(gyro, recording.gyro)
    assert all(m.orientation_covariance[0] == -1.0 for _, m in imu)
    assert {m.header.frame_id for _, m in imu} == {'imu_link'}
    # receive time = header stamp + the writer's small delay
    assert all(t - s == 150_000 for (t, _), s in zip(imu, stamps))
    joints = messages['/joint_states']
    np.testing.assert_array_equal([list(m.position) for _, m in joints],
                                  recording.joint_positions)
    assert {tuple(m.name) for _, m in joints} == {JOINTS}


def test_mcap_ros2_support_reads_our_bag(tmp_path: Path) -> None:
    from mcap_ros2.reader import read_ros2_messages

    recording = make_recording(1)
    write_recording(recording, tmp_path / 'bag')
    files = list((tmp_path / 'bag').glob('*.mcap'))
    assert len(files) == 1
    got = [(m.channel.topic, m.ros_msg) for m in read_ros2_messages(str(files[0]))]
    imu = [msg for topic, msg in got if topic == '/imu/data_raw']
    assert len(imu) == 400 and len(got) == 497
    np.testing.assert_array_equal([m.linear_acceleration.z for m in imu], recording.accel[:, 2])


def test_writer_closes_a_readable_bag_on_exception(tmp_path: Path) -> None:
    types = rosbags_message_types()
    with pytest.raises(RuntimeError, match='boom'):
        with BagWriter(tmp_path / 'bag') as writer:
            writer.add_topic('/imu', 'sensor_msgs/msg/Imu')
            for k in range(5):
                writer.write_message('/imu', 1000 + k,
                                     imu_to_message(k, [k, 0, 0], [0, 0, 9.8], 'imu',
                                                    types=types))
            raise RuntimeError('boom')
    assert not writer.is_open
    messages = read_all(tmp_path / 'bag')
    assert [m.angular_velocity.x for _, m in messages['/imu']] == [0, 1, 2, 3, 4]


def test_writer_accepts_raw_cdr_and_rclpy_messages(tmp_path: Path) -> None:
    from rclpy.serialization import serialize_message

    rclpy_msg = imu_to_message(5, [1, 2, 3], [4, 5, 6], 'imu_rclpy')
    with BagWriter(tmp_path / 'bag', storage='sqlite3', version=9) as writer:
        writer.add_topic('/imu', 'sensor_msgs/msg/Imu')
        writer.write('/imu', 10, serialize_message(rclpy_msg))
        writer.write_message('/imu', 11, rclpy_msg)
        assert writer.counts == {'/imu': 2}
    messages = read_all(tmp_path / 'bag')['/imu']
    assert [(t, m.header.frame_id, m.angular_velocity.z) for t, m in messages] == [
        (10, 'imu_rclpy', 3.0), (11, 'imu_rclpy', 3.0)]


def test_rclpy_joint_states_are_cut_to_their_true_length(tmp_path: Path) -> None:
    from rclpy.serialization import serialize_message

    msg = joint_state_to_message(42, ['a'], [1.5])
    assert len(serialize_message(msg)) == 60  # rclpy's buffer: 8 bytes past the message
    with BagWriter(tmp_path / 'bag') as writer:
        writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        writer.write_message('/joint_states', 1, msg)
    (stamp, got), = read_all(tmp_path / 'bag')['/joint_states']  # strict rosbags reader
    assert list(got.name) == ['a'] and list(got.position) == [1.5]


def test_writer_rejects_bad_use(tmp_path: Path) -> None:
    (tmp_path / 'exists').mkdir()
    with pytest.raises(BagError, match='exists'):
        BagWriter(tmp_path / 'exists')
    with pytest.raises(BagError, match='storage'):
        BagWriter(tmp_path / 'x', storage='rosbag1')
    with BagWriter(tmp_path / 'bag') as writer:
        writer.add_topic('/imu', 'sensor_msgs/msg/Imu')
        with pytest.raises(BagError, match='already added'):
            writer.add_topic('/imu', 'sensor_msgs/msg/Imu')
        with pytest.raises(BagError, match='known to the typestore'):
            writer.add_topic('/x', 'no_pkg/msg/Nothing')
        with pytest.raises(BagError, match="'/other': not added"):
            writer.write('/other', 1, b'\x00\x01\x00\x00')
        with pytest.raises(BagError, match='expected a sensor_msgs/msg/Imu message, got '
                                           'sensor_msgs/msg/JointState'):
            writer.write_message('/imu', 1, jazzy_typestore().types[
                'sensor_msgs/msg/JointState'](header=imu_to_message(
                    0, [0, 0, 0], [0, 0, 0], '', types=rosbags_message_types()).header,
                    name=[], position=np.zeros(0), velocity=np.zeros(0), effort=np.zeros(0)))
    with pytest.raises(BagError, match='already closed'):
        writer.write('/imu', 1, b'\x00\x01\x00\x00')


# --- reader --------------------------------------------------------------------------------------

def assert_same_recording(got: Recording, expected: Recording) -> None:
    np.testing.assert_array_equal(got.imu_stamp_ns, expected.imu_stamp_ns)
    np.testing.assert_array_equal(got.gyro, expected.gyro)
    np.testing.assert_array_equal(got.accel, expected.accel)
    np.testing.assert_array_equal(got.joint_stamp_ns, expected.joint_stamp_ns)
    np.testing.assert_array_equal(got.joint_positions, expected.joint_positions)
    assert got.joint_names == expected.joint_names
    assert got.imu_frame == expected.imu_frame


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_read_recording_round_trip_is_exact(tmp_path: Path, storage: str) -> None:
    recording = make_recording(2)
    write_recording(recording, tmp_path / 'bag', storage=storage)
    result = load_bag(tmp_path / 'bag')
    assert result.warnings == ()
    assert (result.imu_decoder, result.joint_decoder) == ('fast', 'fast')
    assert result.raw_reader == ('mcap-index' if storage == 'mcap' else 'rosbags')
    assert_same_recording(result.recording, recording)
    # independent path: rosbags' generic reader and deserialiser only
    generic = load_bag(tmp_path / 'bag', fast=False)
    assert (generic.imu_decoder, generic.raw_reader) == ('generic', 'rosbags')
    assert_same_recording(generic.recording, recording)
    assert_same_recording(read_recording(tmp_path / 'bag'), recording)


def test_mcap_readers_match_rosbags(tmp_path: Path) -> None:
    from rosbags.rosbag2 import Reader

    write_recording(make_recording(3), tmp_path / 'bag')
    with Reader(tmp_path / 'bag') as reader:
        expected: dict[str, list[bytes]] = {'/imu/data_raw': [], '/joint_states': []}
        for connection, _, raw in reader.messages():
            expected[connection.topic].append(bytes(raw))
    (file,) = (tmp_path / 'bag').glob('*.mcap')
    for method in (read_indexed, read_sequentially):
        got: dict[str, list[bytes]] = {'/imu/data_raw': [], '/joint_states': []}
        method(file, got)
        # rosbags yields log-time order; both topics were written in that order too
        assert got == expected, method.__name__
    only_imu: dict[str, list[bytes]] = {'/imu/data_raw': []}
    read_indexed(file, only_imu)
    assert only_imu['/imu/data_raw'] == expected['/imu/data_raw']


@pytest.mark.parametrize('index_types', ['NONE', 'CHUNK', 'ALL'])
def test_mcap_without_message_indexes_is_read_in_file_order(tmp_path: Path,
                                                            index_types: str) -> None:
    from mcap.writer import CompressionType, IndexType

    recording = make_recording(9)
    write_recording(recording, tmp_path / 'bag')
    (file,) = (tmp_path / 'bag').glob('*.mcap')
    rewrite_mcap(file, tmp_path / 'single.mcap', chunk_size=8192,
                 compression=CompressionType.LZ4, index_types=IndexType[index_types])
    result = load_bag(tmp_path / 'single.mcap')
    assert result.raw_reader == ('mcap-index' if index_types == 'ALL' else 'mcap-library')
    assert_same_recording(result.recording, recording)


def test_joint_chain_order_from_argument_and_selection(tmp_path: Path) -> None:
    recording = make_recording(4)
    write_recording(recording, tmp_path / 'bag')
    got = read_recording(tmp_path / 'bag', joints=['j3', 'j1'])
    assert got.joint_names == ('j3', 'j1')
    np.testing.assert_array_equal(got.joint_positions, recording.joint_positions[:, [2, 0]])
    with pytest.raises(DataError, match=r"joints: \['nope'\] never appear on /joint_states; "
                                        r"joints present: \['j1', 'j2', 'j3'\]"):
        read_recording(tmp_path / 'bag', joints=['j1', 'nope'])


def write_messages(path: Path, imu: list[tuple[int, list[float], list[float], str]],
                   joint: list[tuple[int, list[str], list[float]]],
                   extra_topics: bool = False) -> None:
    """Write a bag from explicit Imu (stamp, gyro, accel, frame) and JointState tuples."""
    types = rosbags_message_types()
    with BagWriter(path) as writer:
        writer.add_topic('/imu/data_raw', 'sensor_msgs/msg/Imu')
        writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        if extra_topics:
            writer.add_topic('/imu2', 'sensor_msgs/msg/Imu')
            writer.add_topic('/chatter', 'std_msgs/msg/String')
        for k, (stamp, gyro, accel, frame) in enumerate(imu):
            writer.write_message('/imu/data_raw', 10**9 + k,
                                 imu_to_message(stamp, gyro, accel, frame, types=types))
        for k, (stamp, names, positions) in enumerate(joint):
            writer.write_message('/joint_states', 10**9 + k, joint_state_to_message(
                stamp, names, positions, types=types))


def simple_imu(n: int = 50, step: int = 1_000_000) -> list[tuple[int, list[float], list[float],
                                                                 str]]:
    return [(10**12 + k * step, [0.01 * k, 0.0, 0.0], [0.0, 0.0, 9.81], 'imu') for k in range(n)]


def simple_joints(n: int = 20, step: int = 2_500_000, names: tuple[str, ...] = ('a', 'b')
                  ) -> list[tuple[int, list[str], list[float]]]:
    return [(10**12 + k * step, list(names), [0.1 * k, -0.1 * k][:len(names)])
            for k in range(n)]


def test_missing_topic_names_it_and_suggests_present_ones(tmp_path: Path) -> None:
    write_messages(tmp_path / 'bag', simple_imu(), simple_joints(), extra_topics=True)
    with pytest.raises(BagError) as info:
        read_recording(tmp_path / 'bag', imu_topic='/imu/data')
    text = str(info.value)
    assert "topic '/imu/data' not found" in text
    assert '/chatter (std_msgs/msg/String)' in text
    assert "sensor_msgs/msg/Imu topics present: ['/imu/data_raw', '/imu2'] (choose one with " \
           '--imu-topic)' in text


def test_wrong_type_names_expected_and_got(tmp_path: Path) -> None:
    write_messages(tmp_path / 'bag', simple_imu(), simple_joints(), extra_topics=True)
    with pytest.raises(BagError, match="topic '/chatter': expected type "
                                       'sensor_msgs/msg/JointState, got std_msgs/msg/String'):
        read_recording(tmp_path / 'bag', joint_topic='/chatter')


def test_empty_topics_and_empty_bag(tmp_path: Path) -> None:
    write_messages(tmp_path / 'bag', [], [])
    with pytest.raises(BagError, match="topic '/imu/data_raw': the bag has no messages on it"):
        read_recording(tmp_path / 'bag')
    with BagWriter(tmp_path / 'nothing'):
        pass
    with pytest.raises(BagError, match='the bag has no topics'):
        read_recording(tmp_path / 'nothing')
    with pytest.raises(BagError, match='no such file or folder'):
        read_recording(tmp_path / 'absent')
    (tmp_path / 'plain').mkdir()
    with pytest.raises(BagError, match='expected a rosbag2 folder with metadata.yaml'):
        read_recording(tmp_path / 'plain')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_truncated_or_corrupt_bag_is_a_bag_error(tmp_path: Path, storage: str) -> None:
    write_recording(make_recording(5), tmp_path / 'bag', storage=storage)
    (file,) = [p for p in (tmp_path / 'bag').iterdir() if p.suffix in ('.mcap', '.db3')]
    data = file.read_bytes()
    file.write_bytes(data[:len(data) // 2])
    with pytest.raises(BagError, match='truncated or corrupt'):
        read_recording(tmp_path / 'bag')
    file.write_bytes(b'garbage' * 100)
    with pytest.raises(BagError, match='truncated or corrupt'):
        read_recording(tmp_path / 'bag')


def test_nan_samples_are_counted_per_topic(tmp_path: Path) -> None:
    imu = simple_imu()
    for k in (3, 7, 9):
        imu[k] = (imu[k][0], [math.nan, 0.0, 0.0], imu[k][2], 'imu')
    write_messages(tmp_path / 'bag', imu, simple_joints())
    with pytest.raises(DataError, match='/imu/data_raw: 3 of 50 messages have NaN/Inf '
                                        r'angular_velocity/linear_acceleration \(first at '
                                        r'message 3\)'):
        read_recording(tmp_path / 'bag')
    joints = simple_joints()
    joints[5] = (joints[5][0], ['a', 'b'], [math.inf, 0.0])
    write_messages(tmp_path / 'bag2', simple_imu(), joints)
    with pytest.raises(DataError, match=r'/joint_states: 1 of 20 messages have NaN/Inf '
                                        r"positions of \['a', 'b'\]"):
        read_recording(tmp_path / 'bag2')


def test_joint_missing_from_some_messages_drops_them_with_a_warning(tmp_path: Path) -> None:
    joints = simple_joints()
    for k in (4, 5, 11):
        joints[k] = (joints[k][0], ['a'], [0.1 * k])
    write_messages(tmp_path / 'bag', simple_imu(), joints)
    with pytest.warns(BagReadWarning, match=r'dropped 3 of 20 messages that lack a requested '
                                            r'joint \(b missing from 3\)'):
        got = read_recording(tmp_path / 'bag')
    assert got.joint_stamp_ns.size == 17
    assert 10**12 + 4 * 2_500_000 not in got.joint_stamp_ns
    result = load_bag(tmp_path / 'bag', joints=['a'])
    assert result.recording.joint_stamp_ns.size == 20
    only_a = [(s, ['a'], [0.0]) for s, _, _ in simple_joints()]
    write_messages(tmp_path / 'bag2', simple_imu(), only_a)
    with pytest.raises(DataError, match=r"joints: \['b'\] never appear"):
        read_recording(tmp_path / 'bag2', joints=['a', 'b'])


def test_name_order_changing_between_messages_is_matched_by_name(tmp_path: Path) -> None:
    joints = []
    for stamp, names, positions in simple_joints():
        if (stamp // 2_500_000) % 2:
            names, positions = names[::-1], positions[::-1]
        joints.append((stamp, names, positions))
    write_messages(tmp_path / 'bag', simple_imu(), joints)
    result = load_bag(tmp_path / 'bag')
    assert result.recording.joint_names == ('a', 'b')
    np.testing.assert_allclose(result.recording.joint_positions[:, 0], 0.1 * np.arange(20))
    np.testing.assert_allclose(result.recording.joint_positions[:, 1], -0.1 * np.arange(20))
    assert any('name order changes' in note for note in result.warnings)


def test_out_of_order_and_duplicate_stamps(tmp_path: Path) -> None:
    imu = simple_imu()
    imu[10], imu[11] = imu[11], imu[10]
    imu.insert(20, imu[20])
    write_messages(tmp_path / 'bag', imu, simple_joints())
    result = load_bag(tmp_path / 'bag')
    np.testing.assert_array_equal(result.recording.imu_stamp_ns,
                                  [s for s, _, _, _ in simple_imu()])
    np.testing.assert_array_equal(result.recording.gyro[:, 0], 0.01 * np.arange(50))
    assert any('1 messages out of stamp order' in note for note in result.warnings)
    assert any('1 duplicate messages' in note for note in result.warnings)
    conflict = simple_imu()
    conflict.insert(20, (conflict[20][0], [9.0, 9.0, 9.0], [0.0, 0.0, 0.0], 'imu'))
    write_messages(tmp_path / 'bag2', conflict, simple_joints())
    with pytest.raises(DataError, match='share a header stamp but differ'):
        read_recording(tmp_path / 'bag2')


def test_clock_jump_and_two_frames_are_refused(tmp_path: Path) -> None:
    imu = simple_imu()
    imu[30:] = [(s - 5 * 10**9, g, a, f) for s, g, a, f in imu[30:]]
    write_messages(tmp_path / 'bag', imu, simple_joints())
    with pytest.raises(DataError, match=r'jump back by 4\.9\d+ s'):
        read_recording(tmp_path / 'bag')
    imu = simple_imu()
    imu[40:] = [(s, g, a, 'imu_other') for s, g, a, _ in imu[40:]]
    write_messages(tmp_path / 'bag2', imu, simple_joints())
    with pytest.raises(DataError, match=r"expected one IMU frame_id, got 'imu' \(40\), "
                                        r"'imu_other' \(10\)"):
        read_recording(tmp_path / 'bag2')


def test_gap_in_imu_stream_is_left_to_the_data_checks(tmp_path: Path) -> None:
    """The reader repairs and reports bag faults; stream gaps are check_stream_gaps' alone."""
    imu = simple_imu(100)
    del imu[40:60]                      # 20 % missing: a gap, not too many dropped
    write_messages(tmp_path / 'bag', imu, simple_joints())
    result = load_bag(tmp_path / 'bag')
    assert not any('gap' in note for note in result.warnings)
    issues = check_stream_gaps(result.recording)
    steps = np.diff(result.recording.imu_stamp_ns)
    assert [issue.code for issue in issues] == ['stream_gap']
    assert issues[0].message.startswith('imu: 1 gap longer than 5 sample periods')
    assert f'longest {steps.max() * 1e-9:.3f} s' in issues[0].message


def test_bag_folder_without_metadata_yaml_is_read_from_its_storage_file(tmp_path: Path) -> None:
    recording = make_recording(6)
    write_recording(recording, tmp_path / 'bag')
    (tmp_path / 'bag' / 'metadata.yaml').unlink()
    assert_same_recording(read_recording(tmp_path / 'bag'), recording)


@pytest.mark.parametrize('compression, raw_reader', [
    ('storage', 'mcap-index'), ('file', 'rosbags'), ('message', 'rosbags')])
def test_compressed_bags_read_exactly(tmp_path: Path, compression: str, raw_reader: str
                                      ) -> None:
    recording = make_recording(7)
    write_recording(recording, tmp_path / 'bag', compression=compression)
    result = load_bag(tmp_path / 'bag')
    assert result.raw_reader == raw_reader
    assert_same_recording(result.recording, recording)


def test_mcap_catalog_matches_rosbags(tmp_path: Path) -> None:
    from rosbags.rosbag2 import Reader

    write_messages(tmp_path / 'bag', simple_imu(), simple_joints(), extra_topics=True)
    catalog = mcap_catalog(tmp_path / 'bag')
    with Reader(tmp_path / 'bag') as reader:
        assert catalog.types == {c.topic: {c.msgtype} for c in reader.connections}
        assert catalog.counts == {c.topic: c.msgcount for c in reader.connections}
    assert catalog.counts['/imu/data_raw'] == 50 and catalog.counts['/chatter'] == 0


def test_messages_with_trailing_bytes_are_read_by_both_paths(tmp_path: Path) -> None:
    # what rclpy.serialize_message (and so a publisher of its output) produces
    from rclpy.serialization import serialize_message

    with BagWriter(tmp_path / 'bag') as writer:
        writer.add_topic('/imu/data_raw', 'sensor_msgs/msg/Imu')
        writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for stamp, gyro, accel, frame in simple_imu():
            writer.write('/imu/data_raw', stamp, serialize_message(
                imu_to_message(stamp, gyro, accel, frame)) + b'\0' * 8)
        for stamp, names, positions in simple_joints():
            raw = serialize_message(joint_state_to_message(stamp, names, positions))
            writer.write('/joint_states', stamp, raw)
    for fast in (True, False):
        result = load_bag(tmp_path / 'bag', fast=fast)
        np.testing.assert_array_equal(result.recording.joint_positions[:, 0],
                                      0.1 * np.arange(20))
        np.testing.assert_array_equal(result.recording.gyro[:, 0], 0.01 * np.arange(50))


def test_decoding_in_small_batches_gives_the_same_result(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    import screw_calib.io.decoding as decoding

    joints = []
    for stamp, names, positions in simple_joints(40):
        k = (stamp - 10**12) // 2_500_000
        if k % 3 == 1:
            names, positions = names[::-1], positions[::-1]
        if k % 11 == 5:
            names, positions = names[:1], positions[:1]
        joints.append((stamp, names, positions))
    imu = simple_imu(100)
    imu[10], imu[11] = imu[11], imu[10]
    write_messages(tmp_path / 'bag', imu, joints)
    write_recording(make_recording(8), tmp_path / 'sql', storage='sqlite3')
    whole = [load_bag(tmp_path / 'bag'), load_bag(tmp_path / 'sql', fast=False)]
    monkeypatch.setattr(decoding, 'DECODE_BATCH', 7)
    batched = [load_bag(tmp_path / 'bag'), load_bag(tmp_path / 'sql', fast=False)]
    for a, b in zip(whole, batched):
        assert_same_recording(b.recording, a.recording)
        assert b.warnings == a.warnings
    assert whole[0].recording.joint_stamp_ns.size == 36
