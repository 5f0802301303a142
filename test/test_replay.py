"""Replay: the sample bag through the live identifier over DDS, raw CDR, /clock, errors."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time
from typing import Any

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from screw_calib.core.errors import ExitCode
from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.live import (
    engine_from_identify, feed_recording, LiveArcDetector, LiveConfig, merge_joint)
from screw_calib.io.bag_reader import read_recording
from screw_calib.io.calibration_file import read_calibration
from screw_calib.nodes.replay import EXIT_CODES, ReplayNode, ReplayOptions
from screw_calib.nodes.ros import BackgroundExecutor, latched_qos
from sensor_msgs.msg import JointState
from std_msgs.msg import String

PROJECT = Path(__file__).resolve().parents[1]
SAMPLE_BAG = PROJECT / 'bags' / 'ranger_mark1_sample'
TIMEOUT_S = 120.0


def command(module: str, *args: str) -> list[str]:
    return [sys.executable, '-m', f'screw_calib.nodes.{module}', *args]


def read_status(context: Any, timeout_s: float) -> dict | None:
    node = rclpy.create_node('status_reader', context=context)
    got: list[str] = []
    node.create_subscription(String, '/identifier/live_status', lambda m: got.append(m.data),
                             latched_qos())
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout_s
    try:
        while not got and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
    return json.loads(got[-1]) if got else None


def test_sample_bag_through_live_identifier_matches_offline(tmp_path: Path) -> None:
    output = tmp_path / 'live.yaml'
    env = dict(os.environ)
    identifier = subprocess.Popen(
        command('identifier', '--live', '--reliable', '--ros-args', '-p',
                f'live.output_file:={output}'),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        replay = subprocess.run(
            command('replay', str(SAMPLE_BAG), '--rate', '4', '--wait-subscribers', '1'),
            capture_output=True, text=True, timeout=TIMEOUT_S, env=env)
        assert replay.returncode == 0, replay.stderr
        assert '/imu/data_raw: 6601' in replay.stdout and '/joint_states: 1651' in replay.stdout
        context = rclpy.context.Context()
        rclpy.init(context=context)
        try:
            deadline = time.monotonic() + TIMEOUT_S
            status = None
            while time.monotonic() < deadline:
                status = read_status(context, 5.0)
                if status and len(status['identified_joints']) == 6 and output.exists():
                    break
                time.sleep(1.0)
        finally:
            rclpy.try_shutdown(context=context)
    finally:
        identifier.terminate()
        log, _ = identifier.communicate(timeout=30)
    assert status is not None, log
    # Nothing lost or reordered on the way: every message of the bag reached the detector.
    assert (status['imu_samples'], status['joint_samples']) == (6601, 1651), status
    assert status['imu_out_of_order'] == status['joint_out_of_order'] == 0
    assert status['groups_completed'] == 6 and status['groups_skipped'] == 0, status
    live = read_calibration(output)

    # (1) Transport: the same detector and engine fed from the bag in-process give the same
    # screws bit for bit (stamps decide the windows, not arrival times).
    recording = read_recording(SAMPLE_BAG)
    engine = engine_from_identify()
    known: dict = {}
    reference = None
    for group in feed_recording(LiveArcDetector(LiveConfig(joint_names=recording.joint_names)),
                                recording):
        reference = merge_joint(None, engine(group.recording, group.joint_name),
                                recording.joint_names, known)
    assert reference is not None
    for a, b in zip(live.joints, reference.joints):
        np.testing.assert_allclose(a.axis, b.axis, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.point, b.point, rtol=0, atol=1e-12)

    # (2) Windowing: offline identify sees the whole bag, live sees one window per joint
    # (1 s of rest before, 1.5 s after, its own lag estimate). Same arcs, so the screws
    # agree far inside the reported one-sigma uncertainty (~0.012 deg, ~0.2 mm).
    offline = identify_recording(recording, IdentificationConfig()).model
    for a, b in zip(live.joints, offline.joints):
        assert a.name == b.name
        angle = math.degrees(math.acos(min(1.0, float(a.axis @ b.axis))))
        assert angle < 0.05 * b.quality.axis_std_deg, (a.name, angle)
        distance_mm = 1e3 * float(np.linalg.norm(a.point - b.point))
        assert distance_mm < 0.05 * b.quality.point_std_mm, (a.name, distance_mm)


def test_replay_sends_the_bag_bytes_and_drives_clock() -> None:
    from rosbags.rosbag2 import Reader

    with Reader(SAMPLE_BAG) as reader:
        connections = [c for c in reader.connections if c.topic == '/joint_states']
        messages = list(reader.messages(connections=connections))
    expected = [bytes(raw) for _, _, raw in messages]
    last_stamp_ns = messages[-1][1]
    context = rclpy.context.Context()
    rclpy.init(context=context)
    listener = rclpy.create_node('listener', context=context)
    received: list[bytes] = []
    clocks: list[int] = []
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = QoSProfile(depth=5000, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE)
    listener.create_subscription(JointState, '/joint_states', received.append, reliable,
                                 raw=True)
    listener.create_subscription(
        Clock, '/clock', lambda m: clocks.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec),
        10)
    # Spun in a thread and stopped in order (spin loop joined before shutdown): rclpy's own
    # Executor.shutdown from another thread races with the running callbacks.
    spinner = BackgroundExecutor(num_threads=1, context=context, prog='test_replay')
    spinner.add_node(listener)
    spinner.start()
    node = ReplayNode(ReplayOptions(bag=SAMPLE_BAG, rate=20.0, topics=('/joint_states',),
                                    clock=True, wait_subscribers=1, wait_timeout_s=30.0),
                      context=context)
    try:
        stats = node.play()
        deadline = time.monotonic() + 30.0
        while len(received) < len(expected) and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        node.destroy_node()
        spinner.stop()
        listener.destroy_node()
        rclpy.try_shutdown(context=context)
    assert stats.published == {'/joint_states': len(expected)}
    assert received == expected  # raw CDR, byte for byte, in order
    assert clocks and clocks == sorted(clocks)
    assert clocks[-1] == last_stamp_ns
    assert math.isclose(stats.bag_span_s, 33.0, abs_tol=0.1)


def test_missing_bag_and_topic_are_clear_errors(tmp_path: Path) -> None:
    missing = tmp_path / 'nothing_here'
    result = subprocess.run(command('replay', str(missing)), capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == ExitCode.BAG
    assert str(missing) in result.stderr and 'no such file' in result.stderr
    result = subprocess.run(command('replay', str(SAMPLE_BAG), '--topics', '/camera'),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == ExitCode.BAG
    assert "'/camera'" in result.stderr and '/imu/data_raw' in result.stderr
    result = subprocess.run(command('replay', str(SAMPLE_BAG), '--rate', '-1'),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == ExitCode.USAGE and '--rate' in result.stderr


def test_help_needs_no_ros_graph() -> None:
    result = subprocess.run(command('replay', '--help'), capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == ExitCode.OK and '--rate' in result.stdout
    assert '--clock' in result.stdout
    for exit_code in EXIT_CODES:
        assert f'  {int(exit_code):<4} ' in result.stdout


def test_rate_zero_loses_nothing_to_a_slower_reliable_subscriber() -> None:
    # rate 0 publishes as fast as flow control lets it: the replay process can publish this bag
    # in about 0.1 s with nobody listening, far faster than this Python subscriber takes
    # messages, so the reliable keep-all path is what keeps every message. Each payload must
    # arrive exactly once and in bag order on its topic.
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import Reader
    from sensor_msgs.msg import Imu

    with Reader(SAMPLE_BAG) as reader:
        expected: dict[str, list[bytes]] = {'/imu/data_raw': [], '/joint_states': []}
        for connection, _, raw in reader.messages():
            expected[connection.topic].append(bytes(raw))
    bag_counts = {topic: len(raws) for topic, raws in expected.items()}
    assert bag_counts == {'/imu/data_raw': 6601, '/joint_states': 1651}
    context = rclpy.context.Context()
    rclpy.init(context=context)
    listener = rclpy.create_node('rate_zero_listener', context=context)
    received: dict[str, list[bytes]] = {topic: [] for topic in expected}
    keep_all = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE)
    for topic, kind in (('/imu/data_raw', Imu), ('/joint_states', JointState)):
        listener.create_subscription(kind, topic, received[topic].append, keep_all, raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(listener)
    try:
        replay = subprocess.Popen(
            command('replay', str(SAMPLE_BAG), '--rate', '0', '--wait-subscribers', '1',
                    '--start-delay', '0.2'),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + TIMEOUT_S
        while replay.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        # The replay exits once everything is acknowledged; take what is still queued here.
        while (any(len(received[t]) < len(expected[t]) for t in expected)
               and time.monotonic() < deadline):
            executor.spin_once(timeout_sec=0.05)
        stdout, stderr = replay.communicate(timeout=30)
    finally:
        executor.shutdown()
        listener.destroy_node()
        rclpy.try_shutdown(context=context)
    assert replay.returncode == 0, stderr
    assert '/imu/data_raw: 6601' in stdout and '/joint_states: 1651' in stdout, stdout
    assert {topic: len(raws) for topic, raws in received.items()} == bag_counts
    assert received == expected
