"""
Helpers for the tests that start real nodes in subprocesses over loopback DDS.

Every child inherits the environment set by ``conftest.py`` (loopback Fast DDS profile, the
session's ROS_DOMAIN_ID, ``SCREW_CALIB_TEST_DOMAIN_ID`` when set), which checks it.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Callable, Sequence

import numpy as np

PROJECT_ROOT = Path(__file__).resolve().parents[1]


def node_env() -> dict[str, str]:
    """Environment of a node subprocess: the session's (loopback profile, test domain)."""
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def start(module: str, args: Sequence[str], log: Path) -> subprocess.Popen:
    """Start ``python -m module args...`` with stdout and stderr in ``log``."""
    stream = open(log, 'w', encoding='utf-8')
    return subprocess.Popen([sys.executable, '-m', module, *args], stdout=stream,
                            stderr=subprocess.STDOUT, env=node_env(), cwd=PROJECT_ROOT)


def stop(process: subprocess.Popen, sig: int = signal.SIGINT, timeout_s: float = 20.0) -> int:
    """Send ``sig`` and wait; kill after ``timeout_s``. Returns the exit code."""
    if process.poll() is None:
        process.send_signal(sig)
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout_s)
    return process.returncode


def wait_until(predicate: Callable[[], bool], timeout_s: float, what: str | Callable[[], str],
               poll_s: float = 0.02) -> None:
    """
    Poll ``predicate`` until it returns True; after ``timeout_s`` fail naming ``what``.

    ``what`` may be a callable, evaluated at the failure, to report the state reached.

    """
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            detail = what() if callable(what) else what
            raise AssertionError(f'timed out after {timeout_s:g} s waiting for {detail}')
        time.sleep(poll_s)


def wait_for_text(log: Path, text: str, timeout_s: float, process: subprocess.Popen) -> None:
    """Wait until ``text`` appears in ``log`` (fails if the process exits first)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        content = log.read_text(encoding='utf-8', errors='replace') if log.exists() else ''
        if text in content:
            return
        if process.poll() is not None:
            raise AssertionError(f'process exited ({process.returncode}) before printing '
                                 f'{text!r}:\n{content[-3000:]}')
        time.sleep(0.1)
    raise AssertionError(f'{text!r} not in {log} after {timeout_s} s:\n'
                         f'{log.read_text(encoding="utf-8", errors="replace")[-3000:]}')


def bag_counts(bag: Path) -> dict[str, int]:
    """Messages per topic of a rosbag2 folder, read with rosbags."""
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        counts = {c.topic: 0 for c in reader.connections}
        for connection, _, _ in reader.messages():
            counts[connection.topic] += 1
    return counts


def mcap_counts(bag: Path) -> dict[str, int]:
    """Messages per topic read with the mcap reader; every 500th decoded with mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts: dict[str, int] = {}
    factory = DecoderFactory()
    decoders: dict[int, object] = {}
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as stream:
            reader = make_reader(stream)
            for schema, channel, message in reader.iter_messages():
                count = counts.get(channel.topic, 0)
                if count % 500 == 0:
                    if channel.id not in decoders:
                        decoders[channel.id] = factory.decoder_for(channel.message_encoding,
                                                                   schema)
                    decoded = decoders[channel.id](message.data)
                    stamp = decoded.header.stamp.sec * 1_000_000_000 + decoded.header.stamp.nanosec
                    if stamp != message.log_time:
                        raise AssertionError(f'{channel.topic}: header stamp {stamp} differs '
                                             f'from log time {message.log_time}')
                counts[channel.topic] = count + 1
    return counts


class JointStateWatcher:
    """Collects every ``/joint_states`` message in a background thread (own rclpy context)."""

    def __init__(self, topic: str = '/joint_states') -> None:
        """Start watching."""
        import threading

        import rclpy
        from sensor_msgs.msg import JointState

        from screw_calib.nodes.ros import RawIntake

        self.topic = topic
        self.context = rclpy.Context()
        rclpy.init(context=self.context,
                   domain_id=int(node_env()['ROS_DOMAIN_ID']))
        self.intake = RawIntake('test_joint_state_watcher', context=self.context)
        self.intake.subscribe(topic, JointState)
        self.raw: list[bytes] = []
        self.wall: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            batch = [raw for raw, _ in self.intake.drain(self.topic)]
            self.raw += batch
            self.wall += [time.monotonic()] * len(batch)
            time.sleep(0.01)

    def wait_for(self, count: int, timeout_s: float = 120.0) -> None:
        """Wait until ``count`` messages arrived (discovery can take seconds on a busy machine)."""
        wait_until(lambda: len(self.raw) >= count, timeout_s,
                   lambda: f'{count} messages on {self.topic} ({len(self.raw)} arrived)')

    def close(self) -> tuple[list[int], list[list[str]], list[list[float]], list[list[float]]]:
        """Stop and decode: stamps [ns], names, positions, velocities per message."""
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState

        self._stop.set()
        self._thread.join(5.0)
        self.raw += [raw for raw, _ in self.intake.drain(self.topic)]
        self.intake.destroy()
        self.context.try_shutdown()
        stamps, names, positions, velocities = [], [], [], []
        for raw in self.raw:
            msg = deserialize_message(raw, JointState)
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            names.append(list(msg.name))
            positions.append(list(msg.position))
            velocities.append(list(msg.velocity))
        return stamps, names, positions, velocities


# --- one reduced calibrate --mock run, served, shared by the tests that judge it -------------

#: The mock arm's home and the arcs' sweep.
HOME = np.array([0.0, 0.63, 1.2109, 0.0, 2.2, 0.0])
SWEEP = np.radians(15.0)
#: 3 repeats; a generous watchdog and start lead so a loaded CI machine does not trip the
#: safety stops on the success paths (the kill test keeps the default 2 s watchdog).
REDUCED = ['--set', 'repeats=3', '--set', 'watchdog_timeout_s=10.0', '--set',
           'start_lead_s=2.0']
#: Limits just around the reduced plan (peak 0.982 rad/s, 6.05 rad/s^2, +-15 deg), with the
#: commander's 5 % limit margin for the servo's overshoot: 0.982 / 0.95 = 1.034.
LOWER = HOME - SWEEP - np.radians(0.5)
UPPER = HOME + SWEEP + np.radians(0.5)
MAX_VELOCITY = 1.04
MAX_ACCELERATION = 6.4
TIGHT_LIMITS = ['--set', f'limits_lower={LOWER.tolist()}', '--set',
                f'limits_upper={UPPER.tolist()}', '--set', f'max_velocity={[MAX_VELOCITY] * 6}',
                '--set', f'max_acceleration={[MAX_ACCELERATION] * 6}']
#: JointState messages the watcher must see while the calibration serves tip poses, before
#: SIGINT (its JointState callbacks keep running meanwhile): 1 s of the mock arm's 250 Hz.
SERVED_MESSAGES = 250


@dataclass(frozen=True)
class ServedCalibration:
    """A finished ``calibrate --mock`` run: calibrated, served, stopped by SIGINT."""

    code: int
    log: Path
    output: Path
    stamps: list[int]
    names: list[list[str]]
    positions: list[list[float]]
    velocities: list[list[float]]


def calibrate_serve_and_interrupt(folder: Path) -> ServedCalibration:
    """
    Run ``calibrate --mock`` (reduced plan, tight limits) until it serves, then SIGINT it.

    Its joint states are watched from outside the pipeline for the whole run; stdout and
    stderr go to one log.
    """
    output = folder / 'out'
    log = folder / 'calibrate.log'
    watcher = JointStateWatcher()
    try:
        process = start('screw_calib.nodes.calibrate',
                        ['--mock', '--output', str(output), *REDUCED, *TIGHT_LIMITS], log)
        try:
            wait_for_text(log, 'serving tip poses', 400.0, process)
            watcher.wait_for(len(watcher.raw) + SERVED_MESSAGES, timeout_s=60.0)
            code = stop(process, signal.SIGINT, timeout_s=60.0)
        finally:
            stop(process, signal.SIGKILL)
    finally:
        stamps, names, positions, velocities = watcher.close()
    return ServedCalibration(code, log, output, stamps, names, positions, velocities)
