"""Message conversions (rclpy and rosbags flavours) and the bulk CDR decoders against rosbags."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from screw_calib.core.errors import DataError, ShapeError
from screw_calib.core.kinematics import exp_twist, matrix_from_rpy, ranger_mark1, transform_from
from screw_calib.io.fast_cdr import decode_imu, decode_joint_states, FastPathError
from screw_calib.io.messages import (
    deserialize_cdr, imu_from_message, imu_to_message, IMU_TYPE, jacobian_from_message,
    jacobian_to_message, jazzy_typestore, joint_state_from_message, joint_state_to_message,
    JOINT_STATE_TYPE, model_markers, pose_from_message, pose_stamped_to_message, pose_to_message,
    rosbags_message_types, stamp_ns_from_time, time_from_stamp_ns)

ROSBAGS = rosbags_message_types()
STORE = jazzy_typestore()


def test_stamp_conversions_are_exact() -> None:
    for stamp in (0, 1, 999_999_999, 10**9, 1_765_432_109_876_543_210, 2**31 * 10**9 - 1):
        time = time_from_stamp_ns(stamp)
        assert 0 <= time.nanosec < 10**9
        assert stamp_ns_from_time(time) == stamp
        assert stamp_ns_from_time(time_from_stamp_ns(stamp, ROSBAGS)) == stamp
    with pytest.raises(DataError, match='stamp_ns'):
        time_from_stamp_ns(-1)
    with pytest.raises(DataError, match='stamp_ns'):
        time_from_stamp_ns(2**31 * 10**9)


def test_imu_message_round_trip_and_rep145() -> None:
    msg = imu_to_message(1_234_567_890_123, [0.1, -0.2, 0.3], [0.0, 0.5, 9.81], 'imu_link',
                         gyro_covariance=2e-6, accel_covariance=[1e-4, 2e-4, 3e-4])
    assert msg.orientation_covariance[0] == -1.0
    assert list(msg.angular_velocity_covariance) == [2e-6, 0, 0, 0, 2e-6, 0, 0, 0, 2e-6]
    assert list(msg.linear_acceleration_covariance)[::4] == [1e-4, 2e-4, 3e-4]
    sample = imu_from_message(msg)
    assert sample.stamp_ns == 1_234_567_890_123 and sample.frame_id == 'imu_link'
    np.testing.assert_array_equal(sample.gyro, [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(sample.accel, [0.0, 0.5, 9.81])
    unknown = imu_to_message(0, [0, 0, 0], [0, 0, 0], '')
    assert not np.any(unknown.angular_velocity_covariance)
    with pytest.raises(ShapeError, match='gyro'):
        imu_to_message(0, [0, 0], [0, 0, 0], '')
    with pytest.raises(ShapeError, match='accel_covariance'):
        imu_to_message(0, [0, 0, 0], [0, 0, 0], '', accel_covariance=[1, 2])


def _same_message(a: object, b: object) -> bool:
    """Field-by-field equality of two rosbags messages (arrays compared by value)."""
    fields = [f for f in a.__dataclass_fields__ if f != '__msgtype__']
    for name in fields:
        x, y = getattr(a, name), getattr(b, name)
        if hasattr(x, '__dataclass_fields__'):
            if not _same_message(x, y):
                return False
        elif isinstance(x, np.ndarray):
            if not np.array_equal(x, y):
                return False
        elif isinstance(x, list) and x and hasattr(x[0], '__dataclass_fields__'):
            if len(x) != len(y) or not all(_same_message(p, q) for p, q in zip(x, y)):
                return False
        elif x != y:
            return False
    return True


def test_rclpy_and_rosbags_builders_build_the_same_messages() -> None:
    # rmw_fastrtps leaves alignment padding uninitialised, so compare decoded fields.
    args = (1_765_000_000_000_000_123, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0], 'odd_frame')
    cases = [
        (imu_to_message(*args), imu_to_message(*args, types=ROSBAGS), IMU_TYPE),
        (joint_state_to_message(42, ['b', 'a'], [1.5, -2.5], velocities=[0.1, 0.2]),
         joint_state_to_message(42, ['b', 'a'], [1.5, -2.5], velocities=[0.1, 0.2],
                                types=ROSBAGS), JOINT_STATE_TYPE),
    ]
    arm, _ = ranger_mark1()
    cases.append((model_markers(arm), model_markers(arm, types=ROSBAGS),
                  'visualization_msgs/msg/MarkerArray'))
    cases.append((jacobian_to_message(np.ones((6, 2))),
                  jacobian_to_message(np.ones((6, 2)), types=ROSBAGS),
                  'std_msgs/msg/Float64MultiArray'))
    for rclpy_msg, rosbags_msg, msgtype in cases:
        decoded = deserialize_cdr(serialize_message(rclpy_msg), msgtype)
        expected = deserialize_cdr(STORE.serialize_cdr(rosbags_msg, msgtype), msgtype)
        assert _same_message(decoded, expected), msgtype
    assert not _same_message(deserialize_cdr(serialize_message(cases[0][0]), IMU_TYPE),
                             imu_to_message(0, *args[1:], types=ROSBAGS))


def test_joint_state_round_trip_and_errors() -> None:
    msg = joint_state_to_message(7, ['j2', 'j1'], [0.25, -1.0])
    sample = joint_state_from_message(msg)
    assert sample.stamp_ns == 7 and sample.positions == {'j2': 0.25, 'j1': -1.0}
    assert len(msg.velocity) == 0 and len(msg.effort) == 0
    msg.position = [1.0]
    with pytest.raises(DataError, match='expected as many positions as names'):
        joint_state_from_message(msg)
    with pytest.raises(DataError, match='unique'):
        joint_state_from_message(joint_state_to_message(0, ['a', 'a'], [1, 2]))
    with pytest.raises(ShapeError, match='positions'):
        joint_state_to_message(0, ['a'], [1, 2])


def test_pose_messages_round_trip_and_quaternion_order() -> None:
    quarter_turn = transform_from(matrix_from_rpy(0.0, 0.0, math.pi / 2), [1.0, 2.0, 3.0])
    msg = pose_to_message(quarter_turn)
    np.testing.assert_allclose([msg.orientation.x, msg.orientation.y, msg.orientation.z,
                                msg.orientation.w], [0, 0, math.sqrt(0.5), math.sqrt(0.5)],
                               atol=1e-15)
    assert (msg.position.x, msg.position.y, msg.position.z) == (1.0, 2.0, 3.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        pose = transform_from(matrix_from_rpy(*rng.uniform(-3, 3, 3)), rng.normal(size=3))
        stamped = pose_stamped_to_message(pose, 5, 'imu_home', types=ROSBAGS)
        assert stamped.header.frame_id == 'imu_home'
        np.testing.assert_allclose(pose_from_message(stamped), pose, atol=1e-12)
    with pytest.raises(ShapeError, match='pose'):
        pose_to_message(np.eye(3))


def test_jacobian_message_layout() -> None:
    jacobian = np.arange(18.0).reshape(6, 3)
    msg = jacobian_to_message(jacobian)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [('twist', 6, 18),
                                                                     ('joint', 3, 3)]
    assert list(msg.data[:4]) == [0.0, 1.0, 2.0, 3.0]  # row-major: row wx first
    np.testing.assert_array_equal(jacobian_from_message(msg), jacobian)
    with pytest.raises(ShapeError, match=r'\(6, n\)'):
        jacobian_to_message(np.zeros((3, 6)))
    msg.layout.dim[0].label = 'rows'
    with pytest.raises(ShapeError, match='layout'):
        jacobian_from_message(msg)


def test_markers_lie_on_the_joint_axes_at_home_and_at_a_pose() -> None:
    arm, _ = ranger_mark1()
    home = model_markers(arm)
    assert [m.text for m in home.markers[1::2]] == list(arm.names)
    for joint, arrow in zip(arm.joints, home.markers[0::2]):
        start, end = (np.array([p.x, p.y, p.z]) for p in arrow.points)
        np.testing.assert_allclose((end - start) / 0.1, joint.axis, atol=1e-12)
        np.testing.assert_allclose((start + end) / 2, joint.point, atol=1e-12)
    q = arm.home + np.array([0.3, -0.2, 0.4, 0.1, -0.5, 0.2])[:arm.dof]
    moved = model_markers(arm, positions=q)
    prefix = np.eye(4)
    for i, (joint, arrow) in enumerate(zip(arm.joints, moved.markers[0::2])):
        # independent: move the home axis by the product of the preceding joint motions
        axis = prefix[:3, :3] @ joint.axis
        point = prefix[:3, :3] @ joint.point + prefix[:3, 3]
        start, end = (np.array([p.x, p.y, p.z]) for p in arrow.points)
        direction = (end - start) / 0.1
        np.testing.assert_allclose(direction, axis, atol=1e-12)
        centre = (start + end) / 2
        np.testing.assert_allclose(np.cross(centre - point, axis), 0.0, atol=1e-12)
        prefix = prefix @ exp_twist(joint.screw, q[i] - joint.home)


# --- bulk decoders -------------------------------------------------------------------------------

def _imu_raw(rng: np.random.Generator, frame: str, little: bool) -> tuple[bytes, object]:
    msg = imu_to_message(int(rng.integers(0, 2**31 * 10**9)), rng.normal(size=3),
                         rng.normal(size=3),
                         frame, gyro_covariance=rng.random(), types=ROSBAGS)
    return bytes(STORE.serialize_cdr(msg, IMU_TYPE, little_endian=little)), msg


def test_fast_imu_decoder_equals_rosbags_for_odd_frames_and_both_byte_orders() -> None:
    rng = np.random.default_rng(11)
    raws, msgs = [], []
    for k in range(300):
        frame = 'f' * int(rng.integers(0, 13)) if k % 7 else 'imu_link'
        raw, msg = _imu_raw(rng, frame, little=bool(k % 3))
        raws.append(raw)
        msgs.append(msg)
    nan_raw, nan_msg = _imu_raw(rng, 'imu_link', True)
    nan_msg.angular_velocity.y = math.nan
    raws.append(bytes(STORE.serialize_cdr(nan_msg, IMU_TYPE)))
    msgs.append(nan_msg)

    def reference(raw: bytes) -> object:
        return STORE.deserialize_cdr(raw, IMU_TYPE)

    batch = decode_imu(raws, reference=reference)
    expected = [reference(raw) for raw in raws]
    np.testing.assert_array_equal(batch.stamp_ns, [m.header.stamp.sec * 10**9 +
                                                   m.header.stamp.nanosec for m in expected])
    np.testing.assert_array_equal(batch.gyro, [[m.angular_velocity.x, m.angular_velocity.y,
                                                m.angular_velocity.z] for m in expected])
    np.testing.assert_array_equal(batch.accel, [[m.linear_acceleration.x,
                                                 m.linear_acceleration.y,
                                                 m.linear_acceleration.z] for m in expected])
    assert [batch.frame_ids[i] for i in batch.frame_index] == [m.header.frame_id
                                                               for m in expected]
    assert (batch.orientation_covariance0 == -1.0).all()
    assert len(batch.frame_ids) > 5


def test_fast_joint_state_decoder_equals_rosbags_for_varied_layouts() -> None:
    rng = np.random.default_rng(12)
    names = ['shoulder', 'e', 'wrist_pitch', 'j4']
    raws = []
    for k in range(200):
        count = int(rng.integers(0, 5))
        chosen = list(rng.permutation(names)[:count])
        velocities = rng.normal(size=count) if k % 2 else None
        msg = joint_state_to_message(int(rng.integers(0, 2**31 * 10**9)), chosen,
                                     rng.normal(size=count), velocities,
                                     frame_id='base' * (k % 3), types=ROSBAGS)
        raws.append(bytes(STORE.serialize_cdr(msg, JOINT_STATE_TYPE,
                                              little_endian=bool(k % 5))))

    def reference(raw: bytes) -> object:
        return STORE.deserialize_cdr(raw, JOINT_STATE_TYPE)

    batch = decode_joint_states(raws, reference=reference)
    expected = [reference(raw) for raw in raws]
    np.testing.assert_array_equal(batch.stamp_ns, [m.header.stamp.sec * 10**9 +
                                                   m.header.stamp.nanosec for m in expected])
    seen = {code: 0 for code in range(len(batch.names))}
    for i, msg in enumerate(expected):
        code = int(batch.layout_index[i])
        assert batch.names[code] == tuple(msg.name)
        np.testing.assert_array_equal(batch.positions[code][seen[code]], msg.position)
        seen[code] += 1
    assert len(batch.names) > 10


def test_fast_joint_state_decoder_ignores_garbage_padding() -> None:
    # frame '' and names a, bb, ccc: padding at raw bytes 17-19, 30-31 and 39
    rng = np.random.default_rng(14)
    raws = []
    for k in range(50):
        msg = joint_state_to_message(k, ['a', 'bb', 'ccc'], [k, 2.0 * k, 3.0 * k],
                                     types=ROSBAGS)
        raw = bytearray(STORE.serialize_cdr(msg, JOINT_STATE_TYPE))
        assert raw[17:20] == b'\0\0\0' and raw[39] == 0
        for i in (17, 18, 19, 30, 31, 39):
            raw[i] = int(rng.integers(0, 256))
        raws.append(bytes(raw))
    batch = decode_joint_states(raws, reference=lambda raw: STORE.deserialize_cdr(
        raw, JOINT_STATE_TYPE))
    assert batch.names == (('a', 'bb', 'ccc'),)
    np.testing.assert_array_equal(batch.positions[0][:, 2], 3.0 * np.arange(50))


def test_fast_decoders_refuse_what_they_do_not_understand() -> None:
    rng = np.random.default_rng(13)
    raw, _ = _imu_raw(rng, 'imu', True)
    xcdr2 = b'\x00\x07' + raw[2:]
    with pytest.raises(FastPathError, match='encapsulation'):
        decode_imu([xcdr2])
    other, _ = _imu_raw(rng, 'imu', True)
    with pytest.raises(FastPathError, match='disagrees'):
        decode_imu([raw], reference=lambda _: STORE.deserialize_cdr(other, IMU_TYPE))
    with pytest.raises(FastPathError):
        decode_imu([raw[:40]])
    joint = bytes(STORE.serialize_cdr(joint_state_to_message(1, ['a'], [1.0], types=ROSBAGS),
                                      JOINT_STATE_TYPE))
    with pytest.raises(FastPathError, match='disagrees'):
        decode_joint_states([joint], reference=lambda _: STORE.deserialize_cdr(
            STORE.serialize_cdr(joint_state_to_message(1, ['a'], [2.0], types=ROSBAGS),
                                JOINT_STATE_TYPE), JOINT_STATE_TYPE))


def test_reader_typestore_definitions_equal_rosbags_jazzy() -> None:
    from rosbags.typesys.stores import ros2_jazzy

    from screw_calib.io.messages import reader_fielddefs, reader_typestore

    definitions = reader_fielddefs()
    assert len(definitions) == 6
    for name, definition in definitions.items():
        assert definition == ros2_jazzy.FIELDDEFS[name], name
    raw = STORE.serialize_cdr(imu_to_message(3, [1, 2, 3], [4, 5, 6], 'imu', types=ROSBAGS),
                              IMU_TYPE)
    assert reader_typestore().deserialize_cdr(raw, IMU_TYPE).angular_velocity.z == 3.0


def test_bulk_encoders_are_byte_identical_to_rosbags() -> None:
    from screw_calib.io.fast_cdr import encode_imu, encode_joint_states

    rng = np.random.default_rng(15)
    stamps = np.sort(rng.integers(0, 2**31 * 10**9, 40))
    gyro, accel = rng.normal(size=(40, 3)), rng.normal(size=(40, 3))
    gyro[7, 1] = math.nan
    for frame in ('', 'imu', 'odd_frame_1'):
        messages = [imu_to_message(int(t), g, a, frame, gyro_covariance=1e-6, types=ROSBAGS)
                    for t, g, a in zip(stamps, gyro, accel)]
        expected = [bytes(STORE.serialize_cdr(m, IMU_TYPE)) for m in messages]
        rows = encode_imu(expected[0], stamps, gyro, accel)
        assert [row.tobytes() for row in rows] == expected
    names = ['shoulder', 'e', 'wrist_pitch']
    positions = rng.normal(size=(40, 3))
    messages = [joint_state_to_message(int(t), names, p, types=ROSBAGS)
                for t, p in zip(stamps, positions)]
    expected = [bytes(STORE.serialize_cdr(m, JOINT_STATE_TYPE)) for m in messages]
    rows = encode_joint_states(expected[0], stamps, positions)
    assert [row.tobytes() for row in rows] == expected
    with pytest.raises(FastPathError, match='3 names, 2 position columns'):
        encode_joint_states(expected[0], stamps, positions[:, :2])
