"""
Executable ``recorder``: records ``sensor_msgs/Imu`` and ``sensor_msgs/JointState`` to rosbag2.

Messages are taken raw (CDR as received, never deserialised) in batches from sensor-data QoS
subscriptions with a deep queue (``RawIntake``), and written unchanged to an MCAP rosbag2
folder with ``BagWriter``, so the original header stamps are preserved byte for byte. The bag's
log time of each message is its header stamp (not the receive time as ``ros2 bag record``
uses): the bag timeline is then the sensor timeline, in simulated time when a mock arm runs
faster than real time. Readers (rosbags, mcap-ros2-support, ``identify``) use header stamps.

Counted per topic: messages received and written, gaps (header-stamp steps over
``gap_factor`` times the nominal step; the nominal step is the ``*_rate_hz`` parameter, or the
median of the first steps when 0), samples missing in those gaps, and stamps that did not
increase.

Bag life cycle: the bag is opened at start (``output`` parameter; ``autostart``) or by
``start()`` in-process. The ``~/save`` service (``std_srvs/Trigger``) and ``stop()`` take every
queued message, close the bag (readable from then on) and reply with the counts; after
``~/save`` the recorder starts the next bag ``<output>_1``, ``<output>_2``, ... when
``save_then`` is ``'rotate'`` (default) or stays idle when ``'stop'``. At shutdown, SIGINT and
SIGTERM included, the queue is drained and the bag closed before the process exits: nothing
received is lost.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import datetime
from pathlib import Path
import sys
import threading
from typing import Any

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from screw_calib.core.constants import NS_PER_S
from screw_calib.core.errors import (
    BagError, exit_code_for, exit_code_help, ExitCode, HelpFormatter, ScrewCalibError)
from screw_calib.io import BagWriter, stamp_ns_from_cdr
from screw_calib.nodes.ros import (
    declare_parameters, IMU_TOPIC, JOINT_STATES_TOPIC, overrides_list, ParameterSpec, parse_cli,
    RawIntake, run_node, sensor_qos)
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

NODE_NAME = 'recorder'
CONFIG_FILE = None
IMU_MSGTYPE = 'sensor_msgs/msg/Imu'
JOINT_STATE_MSGTYPE = 'sensor_msgs/msg/JointState'
NOMINAL_FROM_STEPS = 50

PARAMETERS = (
    ParameterSpec('output', '', 'Bag folder to write (empty: recording_<UTC timestamp>).'),
    ParameterSpec('autostart', True, 'Open the bag at start-up (else wait for start()).'),
    ParameterSpec('imu_topic', IMU_TOPIC, 'sensor_msgs/Imu topic.'),
    ParameterSpec('joint_states_topic', JOINT_STATES_TOPIC, 'sensor_msgs/JointState topic.'),
    ParameterSpec('storage', 'mcap', 'rosbag2 storage: mcap or sqlite3.'),
    ParameterSpec('drain_rate_hz', 100.0, 'How often queued messages are written [Hz, wall].',
                  1.0, 2000.0),
    ParameterSpec('queue_depth', 30000, 'Subscription queue depth (messages).', 10, 1_000_000),
    ParameterSpec('imu_rate_hz', 0.0, 'Nominal IMU rate for gap counting [Hz] (0: measure).',
                  0.0, 100000.0),
    ParameterSpec('joint_state_rate_hz', 0.0,
                  'Nominal JointState rate for gap counting [Hz] (0: measure).', 0.0, 100000.0),
    ParameterSpec('gap_factor', 1.5, 'A stamp step over this many nominal steps is a gap.',
                  1.01, 1000.0),
    ParameterSpec('reliability', 'auto', "Subscription reliability: 'auto' (reliable when "
                  "every publisher is, checked at each bag start), 'reliable' or "
                  "'best_effort'.", choices=('auto', 'reliable', 'best_effort')),
    ParameterSpec('save_then', 'rotate', "After ~/save: 'rotate' (open the next bag) or "
                  "'stop'.", choices=('rotate', 'stop')),
)


@dataclass
class TopicStats:
    """
    Counters of one recorded topic.

    Attributes
    ----------
    received : int
        Messages taken from the middleware.
    written : int
        Messages written to the bag.
    gaps : int
        Header-stamp steps longer than ``gap_factor`` nominal steps.
    missing : int
        Samples estimated missing in those gaps (``round(step / nominal) - 1`` each).
    non_increasing : int
        Stamps equal to or earlier than the previous one.
    first_stamp_ns, last_stamp_ns : int
        Header stamps of the first and last message (0 if none).
    nominal_step_ns : float
        Nominal stamp step used for gap counting (0 until known).

    """

    received: int = 0
    written: int = 0
    gaps: int = 0
    missing: int = 0
    non_increasing: int = 0
    first_stamp_ns: int = 0
    last_stamp_ns: int = 0
    nominal_step_ns: float = 0.0
    _steps: list[int] = field(default_factory=list, repr=False)

    def update(self, stamps_ns: list[int], gap_factor: float) -> None:
        """Account for a batch of header stamps [ns] in arrival order."""
        for stamp in stamps_ns:
            if self.received:
                step = stamp - self.last_stamp_ns
                if step <= 0:
                    self.non_increasing += 1
                else:
                    if not self.nominal_step_ns:
                        self._steps.append(step)
                        if len(self._steps) >= NOMINAL_FROM_STEPS:
                            self.nominal_step_ns = float(np.median(self._steps))
                    if self.nominal_step_ns and step > gap_factor * self.nominal_step_ns:
                        self.gaps += 1
                        self.missing += max(int(round(step / self.nominal_step_ns)) - 1, 0)
            else:
                self.first_stamp_ns = stamp
            if not self.received or stamp > self.last_stamp_ns:
                self.last_stamp_ns = stamp
            self.received += 1

    def as_dict(self) -> dict[str, Any]:
        """Counters as a plain dict (for logs, reports and the ~/save reply)."""
        return {'received': self.received, 'written': self.written, 'gaps': self.gaps,
                'missing': self.missing, 'non_increasing': self.non_increasing,
                'duration_s': round((self.last_stamp_ns - self.first_stamp_ns) / NS_PER_S, 6)}


@dataclass(frozen=True)
class RecordingSummary:
    """
    What one closed bag holds.

    Attributes
    ----------
    path : pathlib.Path
        The bag folder.
    topics : dict of str to dict
        ``TopicStats.as_dict()`` per topic.
    bag_counts : dict of str to int
        Messages per topic as counted by the bag writer.

    """

    path: Path
    topics: dict[str, dict[str, Any]]
    bag_counts: dict[str, int]

    def line(self) -> str:
        """One-line human summary."""
        parts = [f'{topic}: {s["received"]} received, {s["written"]} written, {s["gaps"]} gaps, '
                 f'{s["missing"]} missing' for topic, s in self.topics.items()]
        return f'bag {self.path}: ' + '; '.join(parts)


def default_bag_path() -> Path:
    """``recording_<UTC timestamp>`` in the working directory."""
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    return Path(f'recording_{stamp}')


class RecorderNode(Node):
    """Drains raw Imu/JointState messages into a rosbag2 folder; ``~/save`` closes it."""

    def __init__(self, **overrides: Any) -> None:
        """Declare parameters (``overrides`` replace defaults), subscribe, maybe start."""
        super().__init__(NODE_NAME, parameter_overrides=overrides_list(overrides))
        values = declare_parameters(self, PARAMETERS)
        self.values = values
        self.imu_topic = str(values['imu_topic'])
        self.joint_topic = str(values['joint_states_topic'])
        self._rates = {self.imu_topic: float(values['imu_rate_hz']),
                       self.joint_topic: float(values['joint_state_rate_hz'])}
        self._lock = threading.RLock()
        self._intake = RawIntake(f'{self.get_name()}_intake', context=self.context)
        self._reliable: dict[str, bool] = {}
        self._subscribe()
        self._writer: Any = None
        self._base_path: Path | None = None
        self._rotation = 0
        self.stats: dict[str, TopicStats] = {}
        self.summaries: list[RecordingSummary] = []
        self.create_service(Trigger, '~/save', self._on_save)
        self.create_timer(1.0 / float(values['drain_rate_hz']), self.drain,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        if values['autostart']:
            self.start(Path(values['output']) if values['output'] else default_bag_path())

    def _subscribe(self) -> None:
        """(Re)create the subscriptions with the reliability the publishers allow."""
        setting = self.values['reliability']
        depth = int(self.values['queue_depth'])
        for topic, msg_type in ((self.imu_topic, Imu), (self.joint_topic, JointState)):
            if setting == 'auto':
                reliable = bool(self._intake.publishers_reliable(topic))
            else:
                reliable = setting == 'reliable'
            if self._reliable.get(topic) == reliable:
                continue
            self._intake.unsubscribe(topic)
            self._intake.subscribe(topic, msg_type, sensor_qos(depth, reliable))
            self._reliable[topic] = reliable

    @property
    def recording(self) -> bool:
        """Return True while a bag is open."""
        return self._writer is not None

    @property
    def path(self) -> Path | None:
        """Folder of the open (or last) bag."""
        return self._writer.path if self._writer is not None else self._base_path

    def start(self, path: Path) -> Path:
        """
        Open a new bag at ``path`` (must not exist); messages queued before are discarded.

        Raises
        ------
        BagError
            If a bag is already open or the folder cannot be created.

        """
        with self._lock:
            if self._writer is not None:
                raise BagError(f'bag {self._writer.path}: already recording; stop it first')
            self._subscribe()
            for topic in (self.imu_topic, self.joint_topic):
                self._intake.drain(topic)
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            writer = BagWriter(path, storage=str(self.values['storage']))
            writer.add_topic(self.imu_topic, IMU_MSGTYPE)
            writer.add_topic(self.joint_topic, JOINT_STATE_MSGTYPE)
            self._writer = writer
            if self._base_path is None:
                self._base_path = path
            self.stats = {self.imu_topic: TopicStats(), self.joint_topic: TopicStats()}
            for topic, rate in self._rates.items():
                if rate > 0:
                    self.stats[topic].nominal_step_ns = NS_PER_S / rate
        modes = ', '.join(f'{t} {"reliable" if r else "best effort"}'
                          for t, r in self._reliable.items())
        self.get_logger().info(f'recording to {path} ({modes})')
        return path

    def drain(self) -> int:
        """Write every queued message to the open bag; returns how many were written."""
        with self._lock:
            writer = self._writer
            if writer is None:
                return 0
            written = 0
            gap_factor = float(self.values['gap_factor'])
            for topic in (self.imu_topic, self.joint_topic):
                batch = self._intake.drain(topic)
                if not batch:
                    continue
                stamps = [stamp_ns_from_cdr(raw) for raw, _ in batch]
                stats = self.stats[topic]
                stats.update(stamps, gap_factor)
                for (raw, received_ns), stamp in zip(batch, stamps):
                    writer.write(topic, stamp if stamp > 0 else received_ns, raw)
                    stats.written += 1
                    written += 1
            return written

    def stop(self) -> RecordingSummary | None:
        """Drain, close the bag (readable from now on) and return what it holds."""
        with self._lock:
            if self._writer is None:
                return None
            try:
                self.drain()
            finally:
                writer, self._writer = self._writer, None
                writer.close()
            summary = RecordingSummary(writer.path,
                                       {t: s.as_dict() for t, s in self.stats.items()},
                                       writer.counts)
            self.summaries.append(summary)
        self.get_logger().info('closed ' + summary.line())
        return summary

    def _on_save(self, _request: Any, response: Any) -> Any:
        try:
            summary = self.stop()
            if summary is None:
                response.success = False
                response.message = 'not recording'
                return response
            response.success = True
            response.message = summary.line()
            if self.values['save_then'] == 'rotate' and self._base_path is not None:
                self._rotation += 1
                base = self._base_path
                self.start(base.with_name(f'{base.name}_{self._rotation}'))
        except (ScrewCalibError, OSError) as err:
            response.success = False
            response.message = f'save failed: {err}'
        return response

    def destroy_node(self) -> None:
        """Close the bag with everything received, then destroy the node."""
        try:
            self.stop()
        finally:
            self._intake.destroy()
            super().destroy_node()


#: Exit codes of ``recorder`` (SIGINT/SIGTERM is its normal stop).
EXIT_CODES = (ExitCode.OK, ExitCode.USAGE, ExitCode.BAG, ExitCode.OUTPUT, ExitCode.INTERNAL)


def build_parser() -> argparse.ArgumentParser:
    """Command-line options (ROS parameters can also be given with ``--ros-args -p``)."""
    parser = argparse.ArgumentParser(
        prog='recorder', description=f'Record {IMU_TOPIC} and {JOINT_STATES_TOPIC} (raw CDR, '
        'header stamps as bag time) to a rosbag2 MCAP folder. ~/save (std_srvs/Trigger) '
        'closes the bag; SIGINT/SIGTERM close it too. Parameters: --ros-args -p '
        'output:=DIR ...', formatter_class=HelpFormatter,
        epilog=exit_code_help(EXIT_CODES, {ExitCode.OK: 'stopped by SIGINT/SIGTERM; the bag '
                                                        'is closed and readable'}))
    parser.add_argument('--output', help='bag folder (same as -p output:=DIR)')
    return parser


def main(args: list[str] | None = None) -> int:
    """
    Entry point; ``args`` is the full argument vector including the program name.

    Returns
    -------
    int
        Exit code (``EXIT_CODES``, listed by ``--help``).

    """
    argv = list(sys.argv if args is None else args)
    options = parse_cli(build_parser(), argv)
    overrides = {'output': options.output} if options.output else {}
    try:
        return run_node(lambda: RecorderNode(**overrides), argv, CONFIG_FILE)
    except (ScrewCalibError, OSError) as err:
        print(f'recorder: error: {err}', file=sys.stderr)
        return exit_code_for(err)


if __name__ == '__main__':
    sys.exit(main())
