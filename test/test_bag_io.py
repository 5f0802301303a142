"""
Bag writer and reader: round trips in both storages, readability by other tools, bad inputs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from screw_calib.core.errors import BagError
from screw_calib.core.recording import Recording
from screw_calib.io.bag_writer import BagWriter, write_recording
from screw_calib.io.messages import imu_to_message, jazzy_typestore, rosbags_message_types

JOINTS = ('j1', 'j2', 'j3')


def make_recording(seed: int = 0, n_imu: int = 400, n_joint: int = 97) -> Recording:
    """
    Seeded random recording with awkward stamps (not multiples of a period).

    """
    rng = np.random.default_rng(seed)
    start = 1_765_000_000_123_456_789
    imu_stamp = start + np.cumsum(rng.integers(900_000, 1_100_000, n_imu))
    joint_stamp = start + 77 + np.cumsum(rng.integers(3_000_000, 5_000_000, n_joint))
    return Recording(imu_stamp, rng.normal(size=(n_imu, 3)), rng.normal(size=(n_imu, 3)) * 9.0,
                     joint_stamp, JOINTS, rng.normal(size=(n_joint, len(JOINTS))), 'imu_link')


def read_all(path: Path) -> dict[str, list[tuple[int, object]]]:
    """
    Every message per topic, deserialised by rosbags' generic deserialiser.

    """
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
