"""Trajectory commander against a live mock arm: refusal before motion, dry run, hold on cancel."""

from __future__ import annotations

from pathlib import Path
import signal
import time
from typing import Iterator

from live_support import JointStateWatcher, start, stop, wait_for_text
import numpy as np
import pytest

from screw_calib.core.errors import PlanningError
from screw_calib.core.trajectory import ArcProtocol
from screw_calib.nodes.trajectory_commander import CommanderConfig

COMMANDER = 'screw_calib.nodes.trajectory_commander'


@pytest.fixture(scope='module')
def mock_arm(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    folder = tmp_path_factory.mktemp('mock')
    log = folder / 'mock.log'
    process = start('screw_calib.nodes.mock_arm', ['--ros-args', '-p', 'time_scale:=5.0'], log)
    wait_for_text(log, 'mock arm: 6 joints', 120, process)
    yield folder
    stop(process)


def run_commander(folder: Path, name: str, args: list[str]) -> tuple[int, str, np.ndarray]:
    """Run the commander to completion while watching the joint states from outside."""
    log = folder / f'{name}.log'
    watcher = JointStateWatcher()
    if '--ros-args' not in args:
        args = args + ['--ros-args']
    args = args + ['-p', 'joint_states_timeout_s:=60.0']      # discovery on a busy machine
    try:
        watcher.wait_for(50)
        process = start(COMMANDER, args, log)
        code = process.wait(120)
    finally:
        _, _, positions, _ = watcher.close()
    return code, log.read_text(encoding='utf-8'), np.array(positions)


def test_limits_refusal_happens_before_any_motion(mock_arm: Path) -> None:
    code, text, positions = run_commander(mock_arm, 'refused', [
        '--ros-args', '-p', 'sweep_deg:=60.0'])
    assert code == 4, text
    assert 'REFUSED_LIMITS' in text and 'plan refused before motion' in text
    assert "joint 0 ('joint_1') velocity: planned peak 3.92699 rad/s exceeds" in text
    assert positions.shape[0] > 50
    assert np.ptp(positions, axis=0).max() == 0.0          # the arm never moved


def test_margin_refuses_a_plan_within_the_bare_limit(mock_arm: Path) -> None:
    # Plan peak 0.982 rad/s: inside 1.0 rad/s, but not inside 95 % of it.
    code, text, positions = run_commander(mock_arm, 'margin', [
        '--ros-args', '-p', 'max_velocity:=[1.0, 1.0, 1.0, 1.0, 1.0, 1.0]'])
    assert code == 4, text
    assert 'limit_margin' in text
    assert np.ptp(positions, axis=0).max() == 0.0


def test_dry_run_prints_the_plan_and_moves_nothing(mock_arm: Path) -> None:
    code, text, positions = run_commander(mock_arm, 'dry', ['--dry-run'])
    assert code == 0, text
    assert 'DRY_RUN' in text and 'plan: 6 joints, 72 arcs' in text
    assert 'joint_6: t = ' in text
    assert positions.shape[0] > 50 and np.ptp(positions, axis=0).max() == 0.0


def test_missing_joint_states_time_out_with_the_topic_named(mock_arm: Path) -> None:
    log = mock_arm / 'timeout.log'
    process = start(COMMANDER, ['--ros-args', '-p', 'joint_states_topic:=/no_such_joint_states',
                                '-p', 'joint_states_timeout_s:=1.0'], log)
    code = process.wait(180)
    text = log.read_text(encoding='utf-8')
    assert code == 5, text
    assert 'no message on /no_such_joint_states within 1 s' in text


def test_calibrate_names_a_missing_topic(tmp_path: Path) -> None:
    log = tmp_path / 'calibrate.log'
    process = start('screw_calib.nodes.calibrate',
                    ['--output', str(tmp_path / 'out'), '--exit-after-calibration',
                     '--topics-timeout', '2', '--ros-args', '-p', 'imu_topic:=/no_such_imu'],
                    log)
    code = process.wait(180)
    text = log.read_text(encoding='utf-8')
    assert code == 3, text
    assert 'no data on /no_such_imu' in text and 'within 2 s' in text


def test_sigint_during_motion_holds_the_arm(mock_arm: Path) -> None:
    log = mock_arm / 'cancel.log'
    watcher = JointStateWatcher()
    try:
        watcher.wait_for(50)
        process = start(COMMANDER, ['--ros-args', '-p', 'repeats:=1', '-p',
                                    'joint_states_timeout_s:=60.0'], log)
        wait_for_text(log, 'joint 1 of 6 (joint_1), arc 1 of 2', 180, process)
        # Interrupt once the arm is seen moving (a fixed delay raced the settle phase on a
        # loaded machine), so 'held where it was' is distinguishable from 'never left home'.
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState

        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            raws = list(watcher.raw)
            if raws and abs(deserialize_message(raws[-1], JointState).position[0]) > 3e-3:
                break
            time.sleep(0.01)
        code = stop(process, signal.SIGINT)
        stopped = time.monotonic()
        time.sleep(2.5)                                 # the 0.05 s hold settles, then watch
    finally:
        watcher.close()
    text = log.read_text(encoding='utf-8')
    assert code == 130, text
    assert 'holding position' in text and 'CANCELLED' in text
    late = [deserialize_message(raw, JointState).position
            for raw, wall in zip(watcher.raw, watcher.wall) if wall > stopped + 1.0]
    positions = np.array(late)
    assert positions.shape[0] > 20
    assert np.ptp(positions, axis=0).max() < 1e-4     # held still
    assert abs(positions[-1, 0]) > 1e-3               # where it was, not back home


def test_imu_silence_alone_aborts_and_holds(tmp_path: Path, mock_arm: Path) -> None:
    # A second arm on its own topics (no /clock: the module's mock owns it), whose IMU goes
    # quiet 2 s after the motion starts while its joint states keep coming.
    arm_log = tmp_path / 'fault_mock.log'
    topics = ['-p', 'imu_topic:=/fault/imu', '-p', 'joint_states_topic:=/fault/joint_states',
              '-p', 'trajectory_topic:=/fault/command']
    arm = start('screw_calib.nodes.mock_arm', ['--ros-args', '-p', 'publish_clock:=false',
                                               '-p', 'fault_imu_stop_after_s:=2.0', *topics],
                arm_log)
    try:
        wait_for_text(arm_log, 'mock arm: 6 joints', 120, arm)
        log = tmp_path / 'commander.log'
        process = start(COMMANDER, ['--ros-args', '-p', 'repeats:=1', '-p',
                                    'watchdog_timeout_s:=3.0', '-p',
                                    'joint_states_timeout_s:=30.0', *topics], log)
        code = process.wait(180)
    finally:
        stop(arm)
    text = log.read_text(encoding='utf-8')
    assert code == 5, text
    assert '/fault/imu: no message for 3 s during motion of joint_1' in text
    assert 'holding position' in text


def test_limit_lists_must_match_the_joints() -> None:
    config = CommanderConfig(ArcProtocol(), max_velocity=(1.0, 2.0))
    with pytest.raises(PlanningError, match='max_velocity: expected 3 values'):
        config.limits(3)
    limits = CommanderConfig(ArcProtocol(), limits_lower=(-1.0, -2.0)).limits(2)
    assert limits.upper.tolist() == [np.inf, np.inf]
