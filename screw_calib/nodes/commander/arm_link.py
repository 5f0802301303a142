"""
The commander's topics: the arm's JointState (and IMU) in, JointTrajectory commands out.

Sensors are drained raw (depth 1: only the latest sample matters), the arm's clock rate is
watched from the JointState stamps, and every wait is measured on the wall (steady) clock.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Sequence

from builtin_interfaces.msg import Duration
import numpy as np
from rclpy.duration import Duration as RosDuration
from rclpy.serialization import deserialize_message

from screw_calib.core.constants import NS_PER_S, S_PER_NS, split_stamp_ns, stamp_ns_from_time
from screw_calib.core.kinematics import FloatArray
from screw_calib.io import time_from_stamp_ns
from screw_calib.nodes.commander.config import CommanderConfig
from screw_calib.nodes.commander.outcome import MotionAbort, Outcome
from screw_calib.nodes.ros import command_qos, RawIntake, sensor_qos
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

POLL_S = 0.01
#: Longest wait for the arm to acknowledge a hold command before the process goes on [s].
HOLD_ACK_TIMEOUT_S = 2.0
#: Wall time allowed for a trajectory to reach the arm before its start stamp [s]; scaled by
#: the arm clock's observed rate (sim seconds per wall second) into the start lead.
#: 1 s covers the scheduling stalls seen on a loaded 2-core machine (0.8 s measured).
DELIVERY_MARGIN_S = 1.0
#: Wall time the arm's clock is watched before planning, to measure its rate [s].
CLOCK_WATCH_S = 0.5


class ArmLink:
    """
    The arm as the commander sees it: latest joint positions, sensor ages, command output.

    Parameters
    ----------
    node : rclpy.node.Node
        Node used for the publisher and the logger (its executor may run in another thread).
    config : CommanderConfig

    """

    def __init__(self, node: Any, config: CommanderConfig) -> None:
        """Create the command publisher and the raw sensor subscriptions."""
        self.config = config
        self.logger = node.get_logger()
        self._publisher = node.create_publisher(JointTrajectory, config.trajectory_topic,
                                                command_qos())
        self._intake = RawIntake(f'{node.get_name()}_intake', context=node.context)
        # Only the latest sample matters here: depth 1 keeps the Python-side cost near zero.
        self._intake.subscribe(config.joint_states_topic, JointState, sensor_qos(1))
        if config.watch_imu:
            self._intake.subscribe(config.imu_topic, Imu, sensor_qos(1))
        self._latest: Any = None
        self._clock_samples: list[tuple[float, int]] = []
        #: Wall times of the last JointState and the last IMU message [s, monotonic].
        self.joint_wall = 0.0
        self.imu_wall = 0.0

    # --- sensors ------------------------------------------------------------------------------

    def poll(self) -> None:
        """Take what arrived: the latest JointState, and whether the IMU still talks."""
        batch = self._intake.drain(self.config.joint_states_topic)
        now = time.monotonic()
        if batch:
            self._latest = deserialize_message(batch[-1][0], JointState)
            self.joint_wall = now
            stamp = self._latest.header.stamp
            self._clock_samples.append((now, stamp_ns_from_time(stamp)))
            while len(self._clock_samples) > 2 and now - self._clock_samples[1][0] > 1.0:
                self._clock_samples.pop(0)
        if self.config.watch_imu and self._intake.drain(self.config.imu_topic):
            self.imu_wall = now

    def restart_watchdog(self) -> None:
        """Count the sensors' silence from now at the latest (a new trajectory starts)."""
        now = time.monotonic()
        self.joint_wall = max(self.joint_wall, now)
        self.imu_wall = max(self.imu_wall, now)

    def measured(self, names: Sequence[str]) -> tuple[int, FloatArray] | None:
        """Stamp [ns, arm clock] and positions of ``names`` of the latest JointState, or None."""
        msg = self._latest
        if msg is None:
            return None
        mapping = dict(zip(msg.name, msg.position))
        if any(name not in mapping for name in names):
            return None
        stamp = stamp_ns_from_time(msg.header.stamp)
        return stamp, np.array([mapping[name] for name in names], dtype=float)

    def wait_for_joint_states(self, cancel: threading.Event) -> tuple[tuple[str, ...], int,
                                                                      FloatArray]:
        """
        Wait (wall clock, ``joint_states_timeout_s``) for a JointState with every joint.

        Returns
        -------
        names : tuple of str
            Joints of the plan (``config.joints`` or all names of the message).
        stamp_ns : int
            Header stamp of that message.
        positions : numpy.ndarray, shape (n,)

        Raises
        ------
        MotionAbort
            ``NO_ARM`` on timeout, ``CANCELLED`` on cancel.

        """
        deadline = time.monotonic() + self.config.joint_states_timeout_s
        while time.monotonic() < deadline:
            if cancel.is_set():
                raise MotionAbort(Outcome.CANCELLED, 'cancelled while waiting for joint states')
            self.poll()
            if self._latest is not None:
                names = self.config.joints or tuple(self._latest.name)
                measured = self.measured(names)
                # Watch the arm's clock for a moment first: the start lead scales with its rate.
                if measured is not None and self._clock_span_s() >= CLOCK_WATCH_S:
                    return (tuple(names),) + measured
            time.sleep(POLL_S)
        if self._latest is not None:
            missing = [n for n in self.config.joints if n not in self._latest.name]
            raise MotionAbort(Outcome.NO_ARM,
                              f'{self.config.joint_states_topic}: joints {missing} never '
                              f'reported (got {list(self._latest.name)})')
        raise MotionAbort(Outcome.NO_ARM,
                          f'no message on {self.config.joint_states_topic} within '
                          f'{self.config.joint_states_timeout_s:g} s')

    def _clock_span_s(self) -> float:
        if len(self._clock_samples) < 2:
            return 0.0
        return self._clock_samples[-1][0] - self._clock_samples[0][0]

    def clock_rate(self) -> float:
        """Observed arm-clock seconds per wall second (1.0 until measurable)."""
        if len(self._clock_samples) < 2:
            return 1.0
        (wall0, stamp0), (wall1, stamp1) = self._clock_samples[0], self._clock_samples[-1]
        if wall1 - wall0 < 0.2:
            return 1.0
        return max((stamp1 - stamp0) * S_PER_NS / (wall1 - wall0), 0.0)

    def start_lead_ns(self) -> int:
        """
        Delay between the last measured stamp and a trajectory start [ns, arm clock].

        ``start_lead_s`` plus ``DELIVERY_MARGIN_S`` of wall time at the observed clock rate,
        so a trajectory never starts in the arm's past when simulated time runs fast.

        """
        rate = max(self.clock_rate(), 1.0)
        return int((self.config.start_lead_s + rate * DELIVERY_MARGIN_S) * NS_PER_S)

    # --- commands -----------------------------------------------------------------------------

    def send(self, names: Sequence[str], start_ns: int, times_s: FloatArray, q: FloatArray,
             qd: FloatArray | None = None, qdd: FloatArray | None = None) -> None:
        """Publish one JointTrajectory starting at ``start_ns`` (0: now) on the arm's clock."""
        msg = JointTrajectory()
        msg.header.stamp = time_from_stamp_ns(start_ns) if start_ns else msg.header.stamp
        msg.joint_names = list(names)
        points = []
        for k, t in enumerate(times_s):
            sec, nanosec = split_stamp_ns(round(float(t) * NS_PER_S))
            point = JointTrajectoryPoint(positions=q[k].tolist(),
                                         time_from_start=Duration(sec=sec, nanosec=nanosec))
            if qd is not None:
                point.velocities = qd[k].tolist()
            if qdd is not None:
                point.accelerations = qdd[k].tolist()
            points.append(point)
        msg.points = points
        self._publisher.publish(msg)

    def hold(self, names: Sequence[str]) -> None:
        """Command the arm to stay at its last measured position (start now)."""
        measured = self.measured(names)
        if measured is None:
            return
        q = measured[1][None]
        self.send(names, 0, np.array([0.05]), q, np.zeros_like(q), np.zeros_like(q))
        # The command is reliable: wait for the arm's acknowledgement before a process exits.
        acknowledged = self._publisher.wait_for_all_acked(RosDuration(seconds=HOLD_ACK_TIMEOUT_S))
        self.logger.warning(f'holding position {np.round(measured[1], 4).tolist()}'
                            + ('' if acknowledged else
                               f' (not acknowledged by every subscriber of '
                               f'{self._publisher.topic_name} within {HOLD_ACK_TIMEOUT_S:g} s)'))

    def destroy(self) -> None:
        """Release the raw subscriptions."""
        self._intake.destroy()
