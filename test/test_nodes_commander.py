"""
Trajectory commander against a live mock arm: refusal before motion, dry run, hold on cancel.

Every run's output is also checked for exit noise ('never retrieved', 'Destroyable',
'Traceback'): rclpy 7.1.6 ``Executor.shutdown`` called from another thread while the executor
spins destroys the guard condition the spin loop and every callback handler use, without
waiting for them. ``test_sigint_while_parameter_services_are_busy_exits_quietly`` keeps the
commander's executor busy with parameter requests at the moment it stops.
"""

from __future__ import annotations

from pathlib import Path
import re
import signal
import subprocess
import sys
import threading
import time
from typing import Iterator

from live_support import (JointStateWatcher, node_env, PROJECT_ROOT, start, stop,
                          wait_for_text, wait_until)
import numpy as np
import pytest

from screw_calib.core.errors import ExitCode, PlanningError
from screw_calib.core.planning import ArcProtocol
from screw_calib.nodes.commander import CommanderConfig

COMMANDER = 'screw_calib.nodes.trajectory_commander'
NOISE = ('never retrieved', 'Destroyable', 'Traceback')


def noise(text: str) -> list[str]:
    """Return the lines of ``text`` that show exit noise: unretrieved task errors, tracebacks."""
    return [line for line in text.splitlines() if any(word in line for word in NOISE)]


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
    assert code == ExitCode.PLAN_REFUSED, text
    assert 'REFUSED_LIMITS' in text and 'plan refused before motion' in text
    assert "joint 0 ('joint_1') velocity: planned peak 3.92699 rad/s exceeds" in text
    assert positions.shape[0] > 50
    assert np.ptp(positions, axis=0).max() == 0.0          # the arm never moved
    assert not noise(text), text


def test_margin_refuses_a_plan_within_the_bare_limit(mock_arm: Path) -> None:
    # Plan peak 0.982 rad/s: inside 1.0 rad/s, but not inside 95 % of it.
    code, text, positions = run_commander(mock_arm, 'margin', [
        '--ros-args', '-p', 'max_velocity:=[1.0, 1.0, 1.0, 1.0, 1.0, 1.0]'])
    assert code == ExitCode.PLAN_REFUSED, text
    assert 'limit_margin' in text
    assert np.ptp(positions, axis=0).max() == 0.0


def test_dry_run_prints_the_plan_and_moves_nothing(mock_arm: Path) -> None:
    code, text, positions = run_commander(mock_arm, 'dry', ['--dry-run'])
    assert code == ExitCode.OK, text
    assert 'DRY_RUN' in text and 'plan: 6 joints, 72 arcs' in text
    assert 'joint_6: t = ' in text
    assert 'verification: 4 multi-joint moves' in text and 'to pose 4' in text
    assert positions.shape[0] > 50 and np.ptp(positions, axis=0).max() == 0.0
    assert not noise(text), text


def test_verification_moves_several_joints_away_from_home_within_the_limits(
        mock_arm: Path) -> None:
    # Joint 6 may rise only 0.1 rad above its home of 0: its poses go the other way or stay
    # within the room; the arcs are short so the run is mostly the verification motion.
    home = np.array([0.0, 0.63, 1.2109, 0.0, 2.2, 0.0])
    code, text, positions = run_commander(mock_arm, 'verification', [
        '--ros-args', '-p', 'repeats:=1', '-p', 'periods_s:=[1.0]', '-p', 'settle_s:=0.3',
        '-p', 'sweep_deg:=4.0', '-p', 'limits_upper:=[3.1, 1.8, 2.4, 3.1, 3.0, 0.1]'])
    assert code == ExitCode.OK, text
    assert 'verification: 4 multi-joint moves' in text and '4 verification moves' in text
    upper = np.array([3.1, 1.8, 2.4, 3.1, 3.0, 0.1])
    lower = np.array([-3.1, -0.5, 0.2, -3.1, 0.8, -3.1])
    assert np.all(positions.max(axis=0) <= upper) and np.all(positions.min(axis=0) >= lower)
    away = np.abs(positions - home) > np.radians(10.0)
    assert away.sum(axis=1).max() >= 5          # poses with most joints far from home
    assert positions[:, 5].min() < -np.radians(10.0)
    assert not noise(text), text


def test_missing_joint_states_time_out_with_the_topic_named(mock_arm: Path) -> None:
    log = mock_arm / 'timeout.log'
    process = start(COMMANDER, ['--ros-args', '-p', 'joint_states_topic:=/no_such_joint_states',
                                '-p', 'joint_states_timeout_s:=1.0'], log)
    code = process.wait(180)
    text = log.read_text(encoding='utf-8')
    assert code == ExitCode.NO_ARM, text
    assert 'NO_ARM' in text and 'no message on /no_such_joint_states within 1 s' in text
    assert not noise(text), text


def test_calibrate_names_a_missing_topic(tmp_path: Path) -> None:
    log = tmp_path / 'calibrate.log'
    process = start('screw_calib.nodes.calibrate',
                    ['--output', str(tmp_path / 'out'), '--exit-after-calibration',
                     '--topics-timeout', '2', '--ros-args', '-p', 'imu_topic:=/no_such_imu'],
                    log)
    code = process.wait(180)
    text = log.read_text(encoding='utf-8')
    assert code == ExitCode.NO_ARM, text
    assert 'no data on /no_such_imu' in text and 'within 2 s' in text


def test_sigint_during_motion_holds_the_arm(mock_arm: Path) -> None:
    log = mock_arm / 'cancel.log'
    watcher = JointStateWatcher()
    try:
        watcher.wait_for(50)
        process = start(COMMANDER, ['--ros-args', '-p', 'repeats:=1', '-p',
                                    'joint_states_timeout_s:=60.0'], log)
        # Interrupt once the arm is seen moving, so that 'held where it was' is distinguishable
        # from 'never left home'.
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState

        def moving() -> bool:
            raws = list(watcher.raw)
            return process.poll() is not None or bool(raws) and abs(
                deserialize_message(raws[-1], JointState).position[0]) > 3e-3

        wait_until(moving, 240.0, 'joint_1 to leave home by 3 mrad')
        assert process.poll() is None, log.read_text(encoding='utf-8')
        code = stop(process, signal.SIGINT)
        stopped = time.monotonic()
        # The 0.05 s hold settles within 1 s; then watch the arm for 1.5 s of messages.
        wait_until(lambda: bool(watcher.wall) and watcher.wall[-1] > stopped + 2.5, 60.0,
                   'joint states arriving 2.5 s after the stop')
    finally:
        watcher.close()
    text = log.read_text(encoding='utf-8')
    assert code == ExitCode.INTERRUPTED, text
    assert 'holding position' in text and 'CANCELLED' in text
    late = [deserialize_message(raw, JointState).position
            for raw, wall in zip(watcher.raw, watcher.wall) if wall > stopped + 1.0]
    positions = np.array(late)
    assert positions.shape[0] > 20
    assert np.ptp(positions, axis=0).max() < 1e-4     # held still
    # Where the commander said it holds (at 5x a signal can land between two arcs, at home).
    held = re.search(r'holding position \[([^\]]*)\]', text)
    assert held, text
    np.testing.assert_allclose(positions[-1], [float(v) for v in held.group(1).split(',')],
                               atol=1e-3)
    assert not noise(text), text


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
    assert code == ExitCode.DATA_STOPPED, text
    assert '/fault/imu: no message for 3 s during motion of joint_1' in text
    assert 'holding position' in text
    assert not noise(text), text


class ParameterRequests:
    """
    Keeps requests to a node's ``get_parameters`` service in flight, from a thread.

    Own rclpy context, so the test process's other nodes are not involved. Each answered
    request is counted; once the server is gone the outstanding requests simply stay open.

    """

    def __init__(self, node_name: str, in_flight: int = 4) -> None:
        """Start requesting."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rcl_interfaces.srv import GetParameters

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(node_env()['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('test_parameter_requests', context=self.context,
                                      start_parameter_services=False)
        self.client = self.node.create_client(GetParameters, f'/{node_name}/get_parameters')
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.request = GetParameters.Request(names=['sweep_deg', 'repeats'])
        self.in_flight = in_flight
        self.answered = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        pending: list = []
        while not self._stop.is_set():
            if self.client.service_is_ready():
                while len(pending) < self.in_flight:
                    pending.append(self.client.call_async(self.request))
            # Spun and shut down in this one thread: no executor race on the test side.
            self.executor.spin_once(timeout_sec=0.005)
            done = [future for future in pending if future.done()]
            self.answered += len(done)
            pending = [future for future in pending if not future.done()]

    def close(self) -> None:
        """Stop requesting and release the context."""
        self._stop.set()
        self._thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


#: Rounds of the busy-exit test; each is one commander process stopped by SIGINT.
BUSY_ROUNDS = 4


def start_commander_switching_fast(args: list[str], log: Path) -> subprocess.Popen:
    """
    Run the commander's ``main`` in a child whose interpreter switches threads every 1 us.

    Only the child's GIL switch interval changes (default 5 ms): the executor thread is then
    preempted between its shutdown check and its use of the guard often enough that the old
    stop order showed the race in about 1 of 5 exits (0 of 20 at the default interval).

    """
    launch = ('import sys; sys.setswitchinterval(1e-6); '
              f'from {COMMANDER} import main; sys.exit(main(sys.argv))')
    stream = open(log, 'w', encoding='utf-8')
    return subprocess.Popen([sys.executable, '-c', launch, *args], stdout=stream,
                            stderr=subprocess.STDOUT, env=node_env(), cwd=PROJECT_ROOT)


def test_sigint_while_parameter_services_are_busy_exits_quietly(tmp_path: Path) -> None:
    # The commander waits for joint states that never come while parameter requests keep its
    # executor handling service callbacks; SIGINT then ends main (CANCELLED, 130) with the
    # executor busy. The old stop (Executor.shutdown from the main thread while the executor
    # spun) destroyed the guard under the spinning thread: 'Exception in thread ros-executor',
    # InvalidHandle 'cannot use Destroyable' or AttributeError on the guard set to None.
    for round_index in range(BUSY_ROUNDS):
        log = tmp_path / f'busy_{round_index}.log'
        process = start_commander_switching_fast(
            ['--ros-args', '-p', 'joint_states_topic:=/no_joint_states', '-p',
             'joint_states_timeout_s:=600.0'], log)
        requests = ParameterRequests('trajectory_commander', in_flight=16)
        try:
            def busy() -> bool:
                assert process.poll() is None, log.read_text(encoding='utf-8')
                return requests.answered >= 200

            wait_until(busy, 120.0, lambda: f'200 parameter requests answered '
                       f'({requests.answered} were)')
            code = stop(process, signal.SIGINT)
        finally:
            requests.close()
            stop(process, signal.SIGKILL)
        text = log.read_text(encoding='utf-8')
        assert code == ExitCode.INTERRUPTED, text
        assert 'CANCELLED' in text and 'cancelled while waiting for joint states' in text
        assert not noise(text), f'round {round_index + 1}:\n{text}'


def test_limit_lists_must_match_the_joints() -> None:
    config = CommanderConfig(ArcProtocol(), max_velocity=(1.0, 2.0))
    with pytest.raises(PlanningError, match='max_velocity: expected 3 values'):
        config.limits(3)
    limits = CommanderConfig(ArcProtocol(), limits_lower=(-1.0, -2.0)).limits(2)
    assert limits.upper.tolist() == [np.inf, np.inf]


#: The commander's limits in config/calibrate.yaml (the Ranger mock arm's).
YAML_LOWER = np.array([-3.1, -0.5, 0.2, -3.1, 0.8, -3.1])
YAML_UPPER = np.array([3.1, 1.8, 2.4, 3.1, 3.0, 3.1])
YAML_VELOCITY = np.array([1.5, 1.5, 1.5, 2.0, 2.0, 2.0])


def test_imu_pass_runs_within_the_limits_before_the_arcs(mock_arm: Path) -> None:
    log = mock_arm / 'imu_pass.log'
    watcher = JointStateWatcher()
    try:
        watcher.wait_for(50)
        process = start(COMMANDER, ['--ros-args', '-p', 'imu_pass:=true', '-p', 'repeats:=1',
                                    '-p', 'periods_s:=[1.0]', '-p', 'settle_s:=0.5',
                                    '-p', 'joint_states_timeout_s:=60.0'], log)
        code = process.wait(300)
    finally:
        _, names, positions, velocities = watcher.close()
    text = log.read_text(encoding='utf-8')
    assert code == ExitCode.OK, text[-3000:]
    assert 'IMU pass: ' in text and 'orientation spread' in text
    assert text.index('IMU pass, ') < text.index('joint 1 of 6 (joint_1)')
    order = list(names[0])
    columns = [order.index(f'joint_{k + 1}') for k in range(6)]
    q = np.array(positions)[:, columns]
    qd = np.array(velocities)[:, columns]
    # Watched from outside: within the position and velocity limits all the way.
    assert np.all(q >= YAML_LOWER - 1e-9) and np.all(q <= YAML_UPPER + 1e-9)
    assert np.all(np.abs(qd) <= YAML_VELOCITY)
    # The wrist reoriented the IMU; one wrist joint turned by at least half a turn.
    assert np.ptp(q[:, 3:], axis=0).max() >= np.pi - 1e-3
    assert not noise(text), text


def test_imu_pass_the_limits_refuse_is_left_out_with_the_reason(mock_arm: Path) -> None:
    code, text, positions = run_commander(mock_arm, 'pass_refused', [
        '--dry-run', '--ros-args', '-p', 'imu_pass:=true', '-p',
        'limits_lower:=[-3.1, -0.5, 0.2, -0.3, 1.9, -0.3]', '-p',
        'limits_upper:=[3.1, 1.8, 2.4, 0.3, 2.5, 0.3]'])
    assert code == ExitCode.OK, text
    assert 'IMU pass: the joint limits reach an orientation spread of only' in text
    assert 'DRY_RUN' in text and np.ptp(positions, axis=0).max() == 0.0
