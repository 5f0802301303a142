"""Mock arm without a ROS graph: trajectory interpolation, simulator physics, batch CDR."""

from __future__ import annotations

import math

import numpy as np
import pytest

from screw_calib.core.kinematics import gravity_in_reference, ranger_mark1, tip_pose_from_joints
from screw_calib.core.sensors import ideal_imu
from screw_calib.core.simulation import ArmSimulator, CommandTrajectory
from screw_calib.nodes.mock_arm import (
    build_model, command_from_message, config_from_parameters, PARAMETERS,
    trajectory_from_message)

NS = 1_000_000_000


def default_values(**changes: object) -> dict:
    """Parameter values as the node would declare them, with changes."""
    values = {spec.name: spec.default for spec in PARAMETERS}
    values.update(changes)
    return values


def trajectory_msg(names, times, positions, velocities=None, accelerations=None, stamp_ns=0):
    """Build a trajectory_msgs/JointTrajectory."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS)
    msg.joint_names = list(names)
    for k, t in enumerate(times):
        sec, nanosec = divmod(int(round(t * NS)), NS)
        point = JointTrajectoryPoint(positions=[float(v) for v in positions[k]],
                                     time_from_start=Duration(sec=sec, nanosec=nanosec))
        if velocities is not None:
            point.velocities = [float(v) for v in velocities[k]]
        if accelerations is not None:
            point.accelerations = [float(v) for v in accelerations[k]]
        msg.points.append(point)
    return msg


def test_quintic_segments_pass_through_points_with_their_derivatives() -> None:
    rng = np.random.default_rng(3)
    times = np.array([0.0, 0.3, 0.7, 1.2])
    q, qd, qdd = rng.normal(size=(3, 4, 2))
    trajectory = CommandTrajectory(5 * NS, times, q, qd, qdd)
    stamps = 5 * NS + np.round(times[:-1] * NS).astype(np.int64)
    got_q, got_qd, got_qdd = trajectory.sample(stamps)
    np.testing.assert_allclose(got_q, q[:-1], atol=1e-9)
    np.testing.assert_allclose(got_qd, qd[:-1], atol=1e-9)
    np.testing.assert_allclose(got_qdd, qdd[:-1], atol=1e-7)
    # Just before the end of each segment the polynomial reaches the next point.
    ends = 5 * NS + np.round(times[1:] * NS).astype(np.int64) - 1
    end_q, end_qd, end_qdd = trajectory.sample(ends)
    np.testing.assert_allclose(end_q, q[1:], atol=1e-7)
    np.testing.assert_allclose(end_qd, qd[1:], atol=1e-6)
    np.testing.assert_allclose(end_qdd, qdd[1:], atol=1e-4)
    # After the last point: hold, at rest.
    held_q, held_qd, held_qdd = trajectory.sample(np.array([10 * NS]))
    np.testing.assert_allclose(held_q[0], q[-1])
    assert not held_qd.any() and not held_qdd.any()


def test_quintic_reproduces_a_quintic_polynomial_exactly() -> None:
    def poly(t):
        return 0.1 + 0.2 * t - 0.3 * t ** 2 + 0.4 * t ** 3 - 0.5 * t ** 4 + 0.6 * t ** 5

    def dpoly(t):
        return 0.2 - 0.6 * t + 1.2 * t ** 2 - 2.0 * t ** 3 + 3.0 * t ** 4

    def ddpoly(t):
        return -0.6 + 2.4 * t - 6.0 * t ** 2 + 12.0 * t ** 3

    times = np.array([0.0, 1.0])
    trajectory = CommandTrajectory(0, times, poly(times)[:, None], dpoly(times)[:, None],
                                   ddpoly(times)[:, None])
    t = np.linspace(0.0, 0.99, 17)
    q, qd, qdd = trajectory.sample(np.round(t * NS).astype(np.int64))
    np.testing.assert_allclose(q[:, 0], poly(t), atol=1e-9)
    np.testing.assert_allclose(qd[:, 0], dpoly(t), atol=1e-8)
    np.testing.assert_allclose(qdd[:, 0], ddpoly(t), atol=1e-7)


def test_positions_only_interpolate_linearly() -> None:
    trajectory = CommandTrajectory(0, np.array([0.0, 2.0]), np.array([[0.0], [1.0]]))
    q, qd, _ = trajectory.sample(np.array([NS // 2, NS]))
    np.testing.assert_allclose(q[:, 0], [0.25, 0.5])
    np.testing.assert_allclose(qd[:, 0], [0.5, 0.5])


def test_message_maps_names_and_holds_unnamed_joints() -> None:
    names = ('a', 'b', 'c')
    current = (np.array([1.0, 2.0, 3.0]), np.zeros(3), np.zeros(3))
    msg = trajectory_msg(['c', 'a'], [1.0], [[30.0, 10.0]], [[0.0, 0.0]], [[0.0, 0.0]])
    trajectory = trajectory_from_message(msg, names, 7 * NS, current)
    assert trajectory.start_ns == 7 * NS            # stamp zero: start now
    q, _, _ = trajectory.sample(np.array([7 * NS, 8 * NS + 1]))
    np.testing.assert_allclose(q[0], [1.0, 2.0, 3.0])   # starts from the current command
    np.testing.assert_allclose(q[1], [10.0, 2.0, 30.0])
    with pytest.raises(ValueError, match="'z'"):
        trajectory_from_message(trajectory_msg(['z'], [1.0], [[0.0]]), names, 0, current)
    with pytest.raises(ValueError, match='positions'):
        trajectory_from_message(trajectory_msg(['a', 'b'], [1.0], [[0.0]]), names, 0, current)


def test_simulator_at_rest_reads_gravity_and_bias_and_exact_encoders() -> None:
    config = config_from_parameters(default_values(noise_profile='ideal',
                                                   encoder_resolution_rad=0.0))
    sim = ArmSimulator(config, 100 * NS)
    batch = sim.advance(100 * NS + NS // 10)
    assert batch.imu_stamp_ns.size == 101 and batch.joint_stamp_ns.size == 26
    assert np.all(np.diff(batch.imu_stamp_ns) == NS // 1000)
    model, base_to_ref = ranger_mark1()
    g_ref = gravity_in_reference(base_to_ref)
    np.testing.assert_allclose(batch.accel, np.repeat(-g_ref[None], 101, axis=0), atol=1e-12)
    np.testing.assert_allclose(batch.gyro, 0.0, atol=1e-12)
    np.testing.assert_allclose(batch.joint_positions, np.repeat(model.home[None], 26, axis=0))
    assert math.isclose(np.linalg.norm(batch.accel[0]), 9.80665, rel_tol=1e-12)


def test_simulator_follows_a_command_with_lag_and_exact_imu_of_the_tracked_state() -> None:
    config = config_from_parameters(default_values(noise_profile='ideal',
                                                   encoder_resolution_rad=1e-4))
    sim = ArmSimulator(config, 0)
    home = config.model.home
    goal = home.copy()
    goal[2] += 0.2
    msg = trajectory_msg(config.model.names, [0.5], [goal], [np.zeros(6)], [np.zeros(6)],
                         stamp_ns=NS // 10)
    sim.accept(command_from_message(sim, msg))
    batch = sim.advance(2 * NS)
    encoders = batch.joint_positions[:, 2]
    times = (batch.joint_stamp_ns - NS // 10) * 1e-9
    # Encoders are quantised, start at home, end at the goal, and lag the command.
    np.testing.assert_allclose(encoders / 1e-4, np.round(encoders / 1e-4), atol=1e-9)
    assert encoders[0] == pytest.approx(home[2], abs=1e-4)
    assert encoders[-1] == pytest.approx(goal[2], abs=2e-4)
    commanded = sim.active.sample(batch.joint_stamp_ns)[0][:, 2]
    accelerating = (times > 0.02) & (times < 0.12)
    lag = commanded[accelerating] - encoders[accelerating]
    assert np.all(lag > 1e-4) and np.all(lag < 5e-3)      # behind the command, but close
    # Gyro equals the exact IMU of the tracked state: joint 3 only, about its axis.
    moving = np.linalg.norm(batch.gyro, axis=1) > 1e-3
    axis = config.model.joints[2].axis
    directions = batch.gyro[moving] / np.linalg.norm(batch.gyro[moving], axis=1)[:, None]
    np.testing.assert_allclose(np.abs(directions @ axis), 1.0, atol=1e-9)
    # The last sample is at rest at the goal: specific force is gravity seen from there.
    pose = tip_pose_from_joints(config.model, batch.joint_positions[-1])
    _, accel = ideal_imu(config.model, sim._tracker.positions[None], np.zeros((1, 6)),
                         np.zeros((1, 6)), config.gravity_reference)
    np.testing.assert_allclose(batch.accel[-1], accel[0], atol=1e-6)
    np.testing.assert_allclose(pose[:3, :3].T @ -config.gravity_reference, accel[0], atol=2e-3)


def test_noise_profile_adds_bias_and_noise() -> None:
    config = config_from_parameters(default_values(noise_profile='bmi088', seed=4))
    batch = ArmSimulator(config, 0).advance(NS)
    at_rest = -config.gravity_reference
    mean_error = batch.accel.mean(axis=0) - at_rest
    np.testing.assert_allclose(mean_error, config.noise.accel_bias, atol=1e-2)  # 6 sigma
    np.testing.assert_allclose(batch.gyro.mean(axis=0), config.noise.gyro_bias, atol=1.5e-3)
    assert batch.gyro.std(axis=0).min() > 0.5 * config.noise.noise_std(1000.0)[0]


def test_imu_profile_applies_the_datasheet_terms() -> None:
    config = config_from_parameters(default_values(imu_profile='consumer', seed=4))
    errors = config.sensor_errors.imu
    simulator = ArmSimulator(config, 0)
    first = simulator.advance(NS // 2)
    second = simulator.advance(NS)
    accel = np.concatenate([first.accel, second.accel])
    stamps = np.concatenate([first.imu_stamp_ns, second.imu_stamp_ns])
    # At rest: scale and cross-axis act on the specific force, plus the (warming) bias.
    at_rest = -config.gravity_reference
    expected = errors.accel_matrix() @ at_rest + errors.accel_bias
    np.testing.assert_allclose(accel.mean(axis=0), expected, atol=2e-3)
    assert np.abs(accel.mean(axis=0) - at_rest - errors.accel_bias).max() > 5e-3
    # Receipt-time stamps: later than the sample, in order across batches, 300 ppm stretched.
    assert (np.diff(stamps) > 0).all()
    assert stamps[-1] - NS == pytest.approx(300e-6 * NS, abs=2e5)
    with pytest.raises(ValueError, match='imu_profile'):
        config_from_parameters(default_values(imu_profile='military'))


def test_model_from_screws_and_bad_parameters() -> None:
    values = default_values(model='screws', screw_axes=[0.0, 0.0, 1.0, 1.0, 0.0, 0.0],
                            screw_points=[0.1, 0.0, 0.0, 0.0, 0.2, 0.0],
                            joint_names=['j1', 'j2'], gravity=[0.0, 0.0, 0.0])
    model, gravity = build_model(values)
    assert model.names == ('j1', 'j2') and not gravity.any()
    np.testing.assert_allclose(model.joints[1].point, [0.0, 0.2, 0.0])
    with pytest.raises(ValueError, match='joint_state_rate_hz'):
        config_from_parameters(default_values(joint_state_rate_hz=300.0))
    with pytest.raises(ValueError, match='noise_profile'):
        config_from_parameters(default_values(noise_profile='fancy'))
    with pytest.raises(ValueError, match='time_scale'):
        config_from_parameters(default_values(publish_clock=False, time_scale=2.0))


def test_batch_cdr_matches_rclpy_serialisation() -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu, JointState

    from rosbags.typesys import get_typestore, Stores

    from screw_calib.io.messages import imu_to_message, joint_state_to_message
    from screw_calib.io.fast_cdr import ImuBatchEncoder, JointStateBatchEncoder, stamp_ns_from_cdr

    # rosbags' strict deserialiser rejects trailing bytes ('CDR message size mismatch').
    strict = get_typestore(Stores.ROS2_JAZZY)

    rng = np.random.default_rng(1)
    stamps = np.array([0, 1_700_000_000_123_456_789, 2 ** 31 * NS - 1], dtype=np.int64)
    gyro, accel = rng.normal(size=(2, 3, 3))
    gyro_cov, accel_cov = np.diag([1e-6, 2e-6, 3e-6]), np.diag([4e-4, 5e-4, 6e-4])
    raws = ImuBatchEncoder('imu_link', gyro_cov, accel_cov).encode(stamps, gyro, accel)
    for k, raw in enumerate(raws):
        reference = imu_to_message(int(stamps[k]), gyro[k], accel[k], 'imu_link',
                                   gyro_cov, accel_cov)
        # Compare decoded messages: CDR alignment padding bytes are not initialised by rclpy.
        assert len(raw) == len(serialize_message(reference))
        assert deserialize_message(raw, Imu) == reference
        assert stamp_ns_from_cdr(raw) == stamps[k]
        assert deserialize_message(raw, Imu).orientation_covariance[0] == -1.0
        assert strict.deserialize_cdr(raw, 'sensor_msgs/msg/Imu').header.stamp.nanosec == (
            stamps[k] % NS)
    names = ['j1', 'joint_two', 'j3']
    q, qd = rng.normal(size=(2, 3, 3))
    raws = JointStateBatchEncoder(names).encode(stamps, q, qd)
    for k, raw in enumerate(raws):
        reference = joint_state_to_message(int(stamps[k]), names, q[k], qd[k])
        assert deserialize_message(raw, JointState) == reference
        strict_msg = strict.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
        assert list(strict_msg.name) == names
        assert np.array_equal(strict_msg.position, q[k])


def test_servo_is_stepped_finer_than_the_imu_grid() -> None:
    """The mock's joint acceleration equals a servo stepped 40x finer (no IMU-grid kinks)."""
    from screw_calib.core.simulation import SecondOrderJointTracker

    config = config_from_parameters(default_values(noise_profile='ideal', imu_rate_hz=200.0,
                                                   joint_state_rate_hz=50.0))
    home = config.initial_positions.copy()
    sim = ArmSimulator(config, 0)
    goal = home.copy()
    goal[1] += 0.25
    sim.accept(command_from_message(sim, trajectory_msg(config.model.names, [0.6], [goal],
                                                        [np.zeros(6)], [np.zeros(6)])))
    sim.advance(15 * NS // 100)                # the joint accelerates here
    # The same command through a servo stepped at 8 kHz up to the same instant.
    fine_rate = 8000.0
    stamps = np.arange(1, int(0.15 * fine_rate) + 1) * (NS // int(fine_rate))
    reference = SecondOrderJointTracker(config.model.dof, config.tracker_natural_frequency_hz,
                                        config.tracker_damping, home)
    _, _, qdd = reference.track(1.0 / fine_rate, *sim.active.sample(stamps))
    assert abs(qdd[-1][1]) > 0.5
    np.testing.assert_allclose(sim._tracker.accelerations, qdd[-1], atol=2e-3)
    np.testing.assert_allclose(sim._tracker.positions, reference.positions, atol=1e-6)
