"""Identifier node over real DDS (loopback): tip poses, Jacobian layout, latched topics, errors."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import time
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from screw_calib.core.errors import ExitCode
from screw_calib.core.kinematics import (
    ArmModel, matrix_from_quaternion, ranger_mark1, space_jacobian, tip_pose_from_joints)
from screw_calib.io.calibration_file import loads_calibration, write_calibration
from screw_calib.io.messages import jacobian_from_message, pose_from_message
from screw_calib.nodes.identifier import IdentifierNode
from screw_calib.nodes.ros import latched_qos
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray

TIMEOUT_S = 20.0


@pytest.fixture()
def context() -> Any:
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture()
def calibration(tmp_path: Path) -> tuple[Path, Any]:
    model, _ = ranger_mark1()
    path = write_calibration(tmp_path / 'calibration.yaml', model)
    return Path(path), model


def spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool],
               timeout_s: float = TIMEOUT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if done():
            return True
        executor.spin_once(timeout_sec=0.05)
    return done()


def make_identifier(context: Any, path: Path, **params: Any) -> IdentifierNode:
    overrides = [Parameter('calibration_file', value=str(path))]
    overrides += [Parameter(name, value=value) for name, value in params.items()]
    return IdentifierNode(context=context, parameter_overrides=overrides)


def joint_state(stamp_ns: int, names: list[str], positions: np.ndarray) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.name = names
    msg.position = [float(v) for v in positions]
    return msg


def test_tip_poses_equal_core_fk_for_any_name_order(context: Any, calibration: Any) -> None:
    path, truth = calibration
    model = loads_calibration(path.read_text())
    identifier = make_identifier(context, path, publish_jacobian=True)
    client = rclpy.create_node('test_client', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(identifier)
    executor.add_node(client)
    poses: list[PoseStamped] = []
    jacobians: list[Float64MultiArray] = []
    client.create_subscription(PoseStamped, '/identifier/tip_pose', poses.append, 100)
    client.create_subscription(Float64MultiArray, '/identifier/jacobian', jacobians.append, 100)
    publisher = client.create_publisher(JointState, '/joint_states', 100)
    try:
        assert spin_until(executor, lambda: publisher.get_subscription_count() > 0
                          and identifier.count_publishers('/joint_states') > 0)
        assert spin_until(executor, lambda: client.count_publishers('/identifier/tip_pose') > 0)
        rng = np.random.default_rng(7)
        sent = []
        for k in range(12):
            q = model.home + rng.uniform(-0.5, 0.5, model.dof)
            order = rng.permutation(model.dof)
            names = [model.names[i] for i in order]
            stamp_ns = 1_700_000_000_000_000_000 + k * 1_000_000 + 17
            # Extra joints (a gripper) in the message are ignored.
            publisher.publish(joint_state(stamp_ns, names + ['gripper'],
                                          np.append(q[order], 0.3)))
            sent.append((stamp_ns, q))
            spin_until(executor, lambda: len(poses) > k, 2.0)
        assert spin_until(executor, lambda: len(poses) == len(sent) and len(jacobians) == len(
            sent))
        by_stamp = {p.header.stamp.sec * 1_000_000_000 + p.header.stamp.nanosec: p for p in poses}
        for (stamp_ns, q), jacobian_msg in zip(sent, jacobians):
            pose = by_stamp[stamp_ns]
            assert pose.header.frame_id == model.reference_frame
            expected = tip_pose_from_joints(truth, q)
            position = pose.pose.position
            np.testing.assert_allclose([position.x, position.y, position.z], expected[:3, 3],
                                       atol=1e-12)
            o = pose.pose.orientation
            rotation = matrix_from_quaternion([o.x, o.y, o.z, o.w])
            np.testing.assert_allclose(rotation, expected[:3, :3], atol=1e-12)
            np.testing.assert_allclose(pose_from_message(pose), expected, atol=1e-12)
            # Jacobian layout: 6 rows (twist), n columns (joints), row-major, labelled.
            dims = jacobian_msg.layout.dim
            assert [d.size for d in dims] == [6, model.dof]
            assert [d.stride for d in dims] == [6 * model.dof, model.dof]
            assert [d.label for d in dims] == ['twist', 'joint']
            matrix = np.asarray(jacobian_msg.data).reshape(6, model.dof)
            np.testing.assert_allclose(matrix, space_jacobian(truth, q), atol=1e-12)
            np.testing.assert_array_equal(jacobian_from_message(jacobian_msg), matrix)

        # A JointState lacking a model joint publishes nothing (and warns, throttled).
        count = len(poses)
        publisher.publish(joint_state(1_800_000_000_000_000_000, list(model.names[:-1]),
                                      model.home[:-1]))
        spin_until(executor, lambda: identifier.joint_states_received > len(sent), 5.0)
        assert identifier.joint_states_received == len(sent) + 1
        spin_until(executor, lambda: False, 0.3)
        assert len(poses) == count
    finally:
        executor.shutdown()
        identifier.destroy_node()
        client.destroy_node()


def test_latched_topics_reach_a_late_subscriber(context: Any, calibration: Any) -> None:
    path, truth = calibration
    identifier = make_identifier(context, path)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(identifier)
    spin_until(executor, lambda: False, 0.5)  # published long before anyone listens
    late = rclpy.create_node('late_subscriber', context=context)
    executor.add_node(late)
    got: dict[str, Any] = {}
    for topic, kind in (('screw_axes', MarkerArray), ('robot_description', String),
                        ('calibration', String), ('screws', Float64MultiArray)):
        late.create_subscription(kind, f'/identifier/{topic}',
                                 lambda msg, topic=topic: got.setdefault(topic, msg),
                                 latched_qos())
    try:
        assert spin_until(executor, lambda: len(got) == 4), f'received only {sorted(got)}'
        served = loads_calibration(got['calibration'].data, source='~/calibration')
        for a, b in zip(served.joints, truth.joints):
            assert a.name == b.name
            np.testing.assert_array_equal(a.axis, b.axis)
            np.testing.assert_array_equal(a.point, b.point)
        screws = got['screws']
        assert [d.size for d in screws.layout.dim] == [truth.dof, 6]
        assert screws.layout.dim[0].label == 'joint:' + ','.join(truth.names)
        np.testing.assert_array_equal(np.asarray(screws.data).reshape(truth.dof, 6),
                                      truth.screws)
        arrows = [m for m in got['screw_axes'].markers if m.type == m.ARROW]
        assert len(arrows) == truth.dof
        assert '<robot' in got['robot_description'].data
        for name in truth.names:
            assert f'"{name}"' in got['robot_description'].data
    finally:
        executor.shutdown()
        identifier.destroy_node()
        late.destroy_node()


def test_set_model_republishes(context: Any, calibration: Any) -> None:
    path, truth = calibration
    identifier = IdentifierNode(context=context)
    assert identifier.model is None
    listener = rclpy.create_node('listener', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(identifier)
    executor.add_node(listener)
    texts: list[str] = []
    listener.create_subscription(String, '/identifier/calibration', lambda m: texts.append(m.data),
                                 latched_qos())
    try:
        identifier.set_model(truth)
        assert spin_until(executor, lambda: len(texts) >= 1)
        assert loads_calibration(texts[-1]).names == truth.names
    finally:
        executor.shutdown()
        identifier.destroy_node()
        listener.destroy_node()


def run_identifier(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'screw_calib.nodes.identifier', *args],
                          capture_output=True, text=True, timeout=60, env=dict(os.environ))


def test_missing_calibration_file_exits_with_clear_error(tmp_path: Path) -> None:
    missing = tmp_path / 'nope.yaml'
    result = run_identifier('--ros-args', '-p', f'calibration_file:={missing}')
    assert result.returncode == ExitCode.MODEL, result.stderr
    assert str(missing) in result.stderr
    assert 'calibration' in result.stderr


def test_no_model_source_exits_with_clear_error() -> None:
    result = run_identifier()
    assert result.returncode == ExitCode.USAGE, result.stderr
    assert 'calibration_file' in result.stderr


def test_help_needs_no_ros_graph() -> None:
    result = run_identifier('--help')
    assert result.returncode == ExitCode.OK
    assert 'calibration_file' in result.stdout


def test_config_file_matches_declared_defaults(project_root: Path) -> None:
    import yaml

    from screw_calib.nodes.identifier import PARAMETERS

    data = yaml.safe_load((project_root / 'config' / 'identifier.yaml').read_text())
    values = data['identifier']['ros__parameters']
    assert values == {spec.name: spec.default for spec in PARAMETERS}
    for spec in PARAMETERS:
        assert spec.description


def _process_state(pid: int) -> tuple[str, int] | None:
    """(state letter, parent pid) of a process, None once it is gone."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except FileNotFoundError:
        return None
    return fields[0], int(fields[1])


def live_identifier(context: Any, overrides: list[Any]
                    ) -> tuple[IdentifierNode, Any, SingleThreadedExecutor, list[dict]]:
    """Start an identifier and a client node on one executor; collect live_status messages."""
    identifier = IdentifierNode(context=context, parameter_overrides=overrides)
    client = rclpy.create_node('status_client', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(identifier)
    executor.add_node(client)
    statuses: list[dict] = []
    client.create_subscription(String, '/identifier/live_status',
                               lambda msg: statuses.append(json.loads(msg.data)), latched_qos())
    return identifier, client, executor, statuses


@pytest.mark.parametrize('in_process', [False, True])
def test_live_engine_is_a_child_process_that_ends_with_the_node(context: Any,
                                                                in_process: bool) -> None:
    overrides = [Parameter('live_identification', value=True)]
    if in_process:
        overrides.append(Parameter('live.engine_process', value=False))
    identifier, client, executor, statuses = live_identifier(context, overrides)
    try:
        assert spin_until(executor, lambda: bool(statuses))
        status = statuses[-1]
        if in_process:
            assert status['engine'] == 'thread' and 'engine_pid' not in status
            return
        assert status['engine'] == 'process' and status['engine_restarts'] == 0
        pid = status['engine_pid']
        assert _process_state(pid)[1] == os.getpid()
    finally:
        executor.shutdown()
        identifier.destroy_node()
        client.destroy_node()
    # destroy_node closes the child's stdin and reaps it.
    assert _process_state(pid) is None, f'engine process {pid} outlived its node'


def test_imu_before_the_first_joint_state_is_kept(context: Any) -> None:
    # Live identification from scratch learns its chain from the first JointState; IMU
    # samples that come earlier must wait for the detector, not be dropped.
    from sensor_msgs.msg import Imu

    identifier, client, executor, statuses = live_identifier(context, [
        Parameter('live_identification', value=True), Parameter('reliable_input', value=True),
        Parameter('live.engine_process', value=False)])
    imu_pub = client.create_publisher(Imu, '/imu/data_raw', 1000)
    joint_pub = client.create_publisher(JointState, '/joint_states', 1000)
    try:
        assert spin_until(executor, lambda: imu_pub.get_subscription_count() > 0
                          and joint_pub.get_subscription_count() > 0)
        base_ns = 1_700_000_000_000_000_000
        for k in range(300):
            msg = Imu()
            stamp_ns = base_ns + k * 1_000_000
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            msg.header.frame_id = 'imu_link'
            msg.linear_acceleration.z = 9.81 if k != 7 else float('nan')
            imu_pub.publish(msg)
        # Drained into the backlog before any JointState (so that path is what is tested).
        assert spin_until(executor, lambda: identifier._imu_backlog_samples == 299)
        assert identifier._live is None
        for k in range(5):
            joint_pub.publish(joint_state(base_ns + 300_000_000 + k * 1_000_000, ['a', 'b'],
                                          np.zeros(2)))
        assert spin_until(executor, lambda: bool(statuses)
                          and statuses[-1].get('joint_samples') == 5)
        status = statuses[-1]
        assert status['imu_samples'] == 299 and status['imu_non_finite'] == 1
        assert status['imu_dropped_before_joints'] == 0
    finally:
        executor.shutdown()
        identifier.destroy_node()
        client.destroy_node()


def test_malformed_joint_states_do_not_stop_the_pose_stream(context: Any,
                                                            calibration: Any) -> None:
    from rclpy.serialization import serialize_message

    path, truth = calibration
    identifier = make_identifier(context, path)
    client = rclpy.create_node('malformed_client', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(identifier)
    executor.add_node(client)
    poses: list[PoseStamped] = []
    client.create_subscription(PoseStamped, '/identifier/tip_pose', poses.append, 100)
    publisher = client.create_publisher(JointState, '/joint_states', 100)
    try:
        assert spin_until(executor, lambda: publisher.get_subscription_count() > 0
                          and client.count_publishers('/identifier/tip_pose') > 0)
        good = serialize_message(joint_state(1_000, list(truth.names), truth.home))
        at = good.index(truth.names[0].encode())
        bad_name = good[:at] + b'\xff' + good[at + 1:]  # not UTF-8
        truncated = good[:at + 2]  # the name list runs past the end
        for raw in (bad_name, truncated, good):
            publisher.publish(raw)
        assert spin_until(executor, lambda: len(poses) == 1)
        assert identifier.joint_states_received >= 2
        assert poses[0].header.stamp.nanosec == 1_000
        assert identifier._joint_thread.is_alive()
    finally:
        executor.shutdown()
        identifier.destroy_node()
        client.destroy_node()


def test_live_windows_get_the_served_calibrations_imu_terms(context: Any, tmp_path: Path) -> None:
    """The node hands the engine each window corrected by the served model's IMU matrices."""
    from screw_calib.core.identification import SensorTerms
    from screw_calib.core.live import ArcGroup
    from screw_calib.core.recording import Recording

    model, _ = ranger_mark1()
    gyro_matrix = np.array([[1.01, 0.004, -0.002], [0.0, 0.995, 0.006], [0.003, -0.001, 1.0]])
    accel_matrix = np.array([[0.99, 0.002, 0.0], [0.002, 1.008, -0.003], [0.0, -0.003, 1.0]])
    section = SensorTerms(gyro_matrix=gyro_matrix, accel_matrix=accel_matrix,
                          matrices_applied=True).to_dict()
    served = ArmModel(model.joints, reference_frame=model.reference_frame,
                      imu_frame=model.imu_frame, metadata={'imu': section})
    given: list[Recording] = []

    def engine(window: Recording, joint_name: str) -> Any:
        given.append(window)
        return served.joint(joint_name)

    identifier = IdentifierNode(model=served, engine=engine, context=context,
                                parameter_overrides=[Parameter('live_identification', value=True)])
    try:
        rng = np.random.default_rng(4)
        stamps = 1_700_000_000_000_000_000 + np.arange(50) * 5_000_000
        window = Recording(stamps, rng.normal(size=(50, 3)), rng.normal(size=(50, 3)),
                           stamps[::5], (model.names[2],), rng.normal(size=(10, 1)))
        identifier._identify_group(ArcGroup(model.names[2], 2, int(stamps[0]), int(stamps[-1]),
                                            2, 0.5, np.zeros(model.dof), window))
        assert len(given) == 1
        np.testing.assert_allclose(given[0].gyro @ gyro_matrix.T, window.gyro, atol=1e-12)
        np.testing.assert_allclose(given[0].accel @ accel_matrix.T, window.accel, atol=1e-12)
        assert identifier.model.metadata['imu'] == section
    finally:
        identifier.destroy_node()
    # An imu_calibration_file replaces the served terms (its engine applies it): not both.
    from screw_calib.core.identification import ImuCalibration
    earlier = ImuCalibration(accel_matrix=np.eye(3), gyro_matrix=np.eye(3),
                             accel_bias=np.zeros(3), gyro_bias=np.zeros(3))
    path = write_calibration(tmp_path / 'imu.yaml', served, metadata={
        'imu': dict(section, calibration=earlier.to_dict())})
    given.clear()
    identifier = IdentifierNode(model=served, engine=engine, context=context,
                                parameter_overrides=[Parameter('live_identification', value=True),
                                                     Parameter('imu_calibration_file',
                                                               value=str(path))])
    try:
        identifier._identify_group(ArcGroup(model.names[2], 2, int(stamps[0]), int(stamps[-1]),
                                            2, 0.5, np.zeros(model.dof), window))
        np.testing.assert_array_equal(given[0].gyro, window.gyro)
    finally:
        identifier.destroy_node()


def test_accuracy_section_is_published_latched_as_diagnostics(context: Any,
                                                              tmp_path: Path) -> None:
    model, _ = ranger_mark1()
    section = {'tip_rms_mm': 0.41, 'basis': ['propagated covariance'], 'tip_sigma_rms_mm': 0.2,
               'tip_sigma_p95_mm': 0.33, 'per_joint_mm': {'joint_1': 0.41}, 'poses': 200,
               'spread_rad': 0.5, 'residual_inflation': 2.05, 'verification_ratio': 7.5,
               'misfit_joints': ['joint_4']}
    path = write_calibration(tmp_path / 'calibration.yaml', model, {'accuracy': section})
    identifier = make_identifier(context, Path(path))
    late = rclpy.create_node('late_accuracy', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(identifier)
    executor.add_node(late)
    got: list[DiagnosticArray] = []
    late.create_subscription(DiagnosticArray, '/identifier/accuracy', got.append, latched_qos())
    try:
        assert spin_until(executor, lambda: bool(got))
        status = got[0].status[0]
        assert status.level == DiagnosticStatus.WARN       # the verification named a joint
        assert status.name == identifier.get_fully_qualified_name()
        values = {pair.key: pair.value for pair in status.values}
        assert set(values) == set(section)
        assert float(values['tip_rms_mm']) == 0.41
        assert 'joint_4' in values['misfit_joints'] and 'joint_4' in status.message
    finally:
        executor.shutdown()
        identifier.destroy_node()
        late.destroy_node()
