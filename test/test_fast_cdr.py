"""One-message CDR paths of the tip-pose stream: JointState decoder, PoseStamped encoder."""

from __future__ import annotations

import struct

from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from screw_calib.core.errors import DataError, ShapeError
from screw_calib.io.fast_cdr import FastPathError, JointStateDecoder, PoseStampedEncoder
from screw_calib.io.messages import (
    deserialize_cdr, jazzy_typestore, JOINT_STATE_TYPE, serialize_rclpy_message)
from sensor_msgs.msg import JointState


def joint_state(stamp_ns: int, names: list[str], positions: list[float],
                frame: str = '') -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = frame
    msg.name = names
    msg.position = positions
    return msg


def reference(raw: bytes) -> JointState:
    return deserialize_message(raw, JointState)


def test_decoder_equals_rclpy_for_random_layouts() -> None:
    rng = np.random.default_rng(11)
    decoder = JointStateDecoder(reference)
    for k in range(200):
        count = int(rng.integers(0, 9))
        names = [''.join(rng.choice(list('abcdefgh_'), int(rng.integers(1, 12))))
                 for _ in range(count)]
        positions = rng.normal(size=count).tolist()
        msg = joint_state(int(rng.integers(0, 2**31)) * 10**9 + int(rng.integers(0, 10**9)),
                          names, positions, frame='f' * int(rng.integers(0, 5)))
        if rng.random() < 0.5:
            msg.velocity = rng.normal(size=count).tolist()
        raw = serialize_message(msg)
        stamp_ns, got_names, got_positions = decoder.decode(raw)
        assert stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert got_names == tuple(names)
        assert list(got_positions) == positions


def test_cached_layout_reads_every_new_stamp_and_position() -> None:
    # The 1 kHz case: one layout, new numbers every message, negative seconds included.
    rng = np.random.default_rng(12)
    decoder = JointStateDecoder(reference)
    names = ['joint_1', 'joint_2', 'j3']
    for _ in range(500):
        stamp_ns = int(rng.integers(-2**31, 2**31)) * 10**9 + int(rng.integers(0, 10**9))
        positions = rng.normal(size=3).tolist()
        msg = joint_state(stamp_ns, names, positions)
        raw = serialize_message(msg)
        expected = (msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, tuple(names),
                    tuple(positions))
        assert decoder.decode(raw) == expected
    assert decoder._count == 1  # learnt once, then read from the cache


def test_decoder_tells_layouts_apart_when_lengths_agree() -> None:
    decoder = JointStateDecoder(reference)
    first = serialize_message(joint_state(5, ['ab', 'cd'], [1.0, 2.0]))
    second = serialize_message(joint_state(6, ['cd', 'ab'], [3.0, 4.0]))
    assert len(first) == len(second)
    assert decoder.decode(first) == (5, ('ab', 'cd'), (1.0, 2.0))
    assert decoder.decode(second) == (6, ('cd', 'ab'), (3.0, 4.0))
    assert decoder.decode(first) == (5, ('ab', 'cd'), (1.0, 2.0))
    assert decoder.decode(second) == (6, ('cd', 'ab'), (3.0, 4.0))


def test_decoder_reads_big_endian_and_rosbags_bytes() -> None:
    # Big endian written by hand, field by field, as CDR lays it out.
    rclpy_raw = serialize_message(joint_state(123_456_789_012, ['a', 'b'], [0.25, -1.5]))
    store = jazzy_typestore()
    rosbags_raw = bytes(store.serialize_cdr(deserialize_cdr(rclpy_raw, JOINT_STATE_TYPE),
                                            JOINT_STATE_TYPE))
    decoder = JointStateDecoder(reference)
    little = decoder.decode(rclpy_raw)
    sec, nanosec = divmod(123_456_789_012, 10**9)
    big = bytearray(b'\x00\x00\x00\x00')
    big += struct.pack('>iI', sec, nanosec) + struct.pack('>I', 1) + b'\x00'
    big += b'\x00' * 3 + struct.pack('>I', 2)
    big += struct.pack('>I', 2) + b'a\x00' + b'\x00\x00' + struct.pack('>I', 2) + b'b\x00'
    big += b'\x00\x00' + struct.pack('>I', 2)
    while (len(big) - 4) % 8:
        big += b'\x00'
    big += struct.pack('>2d', 0.25, -1.5) + struct.pack('>I', 0) + struct.pack('>I', 0)
    assert JointStateDecoder().decode(bytes(big)) == little
    assert JointStateDecoder(reference).decode(rosbags_raw) == little


def test_decoder_refuses_what_it_does_not_handle() -> None:
    decoder = JointStateDecoder(reference)
    bad = serialize_message(joint_state(1, ['a', 'b'], [1.0]))
    with pytest.raises(FastPathError, match='2 names but 1 positions'):
        decoder.decode(bad)
    with pytest.raises(FastPathError, match='encapsulation'):
        decoder.decode(b'\x00\x02' + bytes(30))
    with pytest.raises(FastPathError, match='16 bytes'):
        decoder.decode(b'\x00\x01\x00\x00')
    # A name that is not UTF-8 (rclpy replaces the bytes; we leave it to rclpy).
    good = serialize_message(joint_state(1, ['ab'], [1.0]))
    at = good.index(b'ab\x00')
    with pytest.raises(FastPathError, match='UTF-8'):
        decoder.decode(good[:at] + b'\xff' + good[at + 1:])
    # Cut short: the counts run past the end.
    with pytest.raises(FastPathError):
        JointStateDecoder().decode(good[:at - 2])


def test_decoder_self_check_catches_a_disagreeing_reference() -> None:
    def lying(raw: bytes) -> JointState:
        msg = reference(raw)
        msg.position = [9.0]
        return msg

    with pytest.raises(FastPathError, match='disagrees'):
        JointStateDecoder(lying).decode(serialize_message(joint_state(1, ['a'], [1.0])))


@pytest.mark.parametrize('frame', ['', 'w', 'ab', 'abc', 'abcd', 'abcde', 'abcdef', 'abcdefg',
                                   'imu_home', 'a_frame_name_of_odd_length'])
def test_pose_encoder_bytes_decode_to_the_pose(frame: str) -> None:
    rng = np.random.default_rng(len(frame))
    encoder = PoseStampedEncoder(frame)
    for _ in range(20):
        stamp_ns = int(rng.integers(0, 2**31)) * 10**9 + int(rng.integers(0, 10**9))
        position = rng.normal(size=3).tolist()
        quaternion = rng.normal(size=4)
        quaternion = (quaternion / np.linalg.norm(quaternion)).tolist()
        raw = encoder.encode(stamp_ns, position, quaternion)
        msg = deserialize_message(raw, PoseStamped)
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamp_ns
        assert msg.header.frame_id == frame
        p, o = msg.pose.position, msg.pose.orientation
        assert [p.x, p.y, p.z] == position
        assert [o.x, o.y, o.z, o.w] == quaternion
        # Same length as the message's own serialisation (cut to its true length).
        assert len(raw) == len(serialize_rclpy_message(msg, 'geometry_msgs/msg/PoseStamped'))


def test_pose_encoder_refuses_bad_lengths_and_stamps() -> None:
    encoder = PoseStampedEncoder('f')
    with pytest.raises(ShapeError, match='position, quaternion'):
        encoder.encode(0, (1.0, 2.0, 3.0, 4.0), (0.0, 0.0, 1.0))
    with pytest.raises(DataError, match='stamp_ns'):
        encoder.encode(2**31 * 10**9, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    raw = encoder.encode(-3 * 10**9 + 5, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    msg = deserialize_message(raw, PoseStamped)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (-3, 5)
