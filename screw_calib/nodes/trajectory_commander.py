"""
Executable ``trajectory_commander``: drives one joint at a time through calibration arcs.

``TrajectoryCommander`` (library class, usable in any process with a node) plans the motion
with ``screw_calib.core.planning.trajectory`` (``ArcProtocol`` from rest to rest, at every speed of
``periods_s``), refuses a plan that leaves the position, velocity or acceleration limits before
anything moves, then sends one ``trajectory_msgs/JointTrajectory`` per joint window to
``/joint_trajectory_controller/joint_trajectory`` and watches ``/joint_states`` (and
``/imu/data_raw``) while the arm moves:

- no JointState (or IMU) message for ``watchdog_timeout_s`` of wall time: abort, hold;
- measured position further than ``tracking_error_limit_rad`` from the plan: abort, hold;
- cancel (SIGINT/SIGTERM): hold.

Holding sends a single-point trajectory at the last measured position. Progress is logged as
"joint k of n, arc i of m". The outcome is an ``Outcome`` enum.

Time base: trajectory start stamps and plan times are taken from the arm's own JointState
header stamps (the controller's clock), so the commander works whether or not it runs with
``use_sim_time``; every wait and watchdog is measured on the wall (steady) clock, so a stopped
``/clock`` cannot freeze it.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import enum
import math
import sys
import threading
import time
from typing import Any, Sequence

from builtin_interfaces.msg import Duration
import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from screw_calib.core.constants import NS_PER_S, S_PER_NS, split_stamp_ns, stamp_ns_from_time
from screw_calib.core.errors import (
    exit_code_for, exit_code_help, ExitCode, HelpFormatter, PlanningError, ScrewCalibError,
    UsageError)
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.planning import ArcProtocol, CalibrationPlan, JointLimits, plan_calibration
from screw_calib.io import time_from_stamp_ns
from screw_calib.nodes.ros import (
    BackgroundExecutor, command_qos, declare_parameters, IMU_TOPIC, init_rclpy,
    JOINT_STATES_TOPIC, overrides_list, ParameterSpec, parse_cli, RawIntake, sensor_qos,
    TRAJECTORY_TOPIC)
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

NODE_NAME = 'trajectory_commander'
CONFIG_FILE = 'calibrate.yaml'
DEG = math.pi / 180.0
POLL_S = 0.01
#: Wall time allowed for a trajectory to reach the arm before its start stamp [s]; scaled by
#: the arm clock's observed rate (sim seconds per wall second) into the start lead.
#: 1 s covers the scheduling stalls seen on a loaded 2-core machine (0.8 s measured).
DELIVERY_MARGIN_S = 1.0
#: Wall time the arm's clock is watched before planning, to measure its rate [s].
CLOCK_WATCH_S = 0.5

PARAMETERS = (
    ParameterSpec('joints', [], 'Joints to calibrate, base first (empty: all, in JointState '
                  'order).', array_type='string'),
    ParameterSpec('home', [], 'Home positions [rad] (empty: current position at start).'),
    ParameterSpec('sweep_deg', 15.0, 'Arc amplitude [deg].', 0.1, 180.0),
    ParameterSpec('repeats', 6, 'Arcs per speed.', 1, 1000),
    ParameterSpec('periods_s', [1.0, 2.5], 'Out-and-back arc durations, one per speed [s].',
                  0.01, 1000.0),
    ParameterSpec('rest_s', 0.5, 'Rest at home between arcs [s].', 0.0, 1000.0),
    ParameterSpec('hold_s', 0.2, 'Hold at the arc extreme [s].', 0.0, 1000.0),
    ParameterSpec('settle_s', 1.0, 'Rest before the first and after the last arc [s].',
                  0.0, 1000.0),
    ParameterSpec('alternate', True, 'Alternate arc direction.'),
    ParameterSpec('profile', 'minimum_jerk', 'Arc profile: minimum_jerk or trapezoid.'),
    ParameterSpec('limits_lower', [], 'Lower position limits per joint [rad] (empty: none).'),
    ParameterSpec('limits_upper', [], 'Upper position limits per joint [rad] (empty: none).'),
    ParameterSpec('max_velocity', [], 'Velocity limits per joint [rad/s] (empty: none).'),
    ParameterSpec('max_acceleration', [], 'Acceleration limits per joint [rad/s^2] '
                  '(empty: none).'),
    ParameterSpec('limit_margin', 0.05,
                  "Fraction of the velocity/acceleration limits kept free for the servo's "
                  'tracking overshoot: plans must stay within (1 - margin) x limit.', 0.0, 0.9),
    ParameterSpec('joint_states_timeout_s', 10.0,
                  'Wall time to wait for the first JointState [s].', 0.1, 3600.0),
    ParameterSpec('watchdog_timeout_s', 2.0,
                  'Abort when no JointState/IMU message arrives for this long [s, wall].',
                  0.01, 3600.0),
    ParameterSpec('watch_imu', True, 'Also abort when the IMU stops.'),
    ParameterSpec('tracking_error_limit_rad', 0.05,
                  'Abort when a joint is further than this from the plan [rad].', 1e-6, 10.0),
    ParameterSpec('waypoint_rate_hz', 50.0, 'Trajectory point rate [Hz].', 1.0, 10000.0),
    ParameterSpec('start_lead_s', 0.2, 'Delay between sending and starting a window [s].',
                  0.0, 60.0),
    ParameterSpec('dry_run', False, 'Print the planned motion and move nothing.'),
    ParameterSpec('imu_topic', IMU_TOPIC, 'IMU topic watched by the watchdog.'),
    ParameterSpec('joint_states_topic', JOINT_STATES_TOPIC, 'JointState topic.'),
    ParameterSpec('trajectory_topic', TRAJECTORY_TOPIC, 'JointTrajectory command topic.'),
)


class Outcome(enum.Enum):
    """How a calibration motion ended."""

    SUCCEEDED = 'succeeded'
    DRY_RUN = 'dry_run'
    NO_ARM = 'no_arm'
    ABORTED_DATA_TIMEOUT = 'aborted_data_timeout'
    ABORTED_TRACKING_ERROR = 'aborted_tracking_error'
    REFUSED_LIMITS = 'refused_limits'
    CANCELLED = 'cancelled'


#: Process exit code per outcome (``calibrate`` exits with the same codes).
EXIT_CODE_BY_OUTCOME = {
    Outcome.SUCCEEDED: ExitCode.OK, Outcome.DRY_RUN: ExitCode.OK,
    Outcome.NO_ARM: ExitCode.NO_ARM, Outcome.REFUSED_LIMITS: ExitCode.PLAN_REFUSED,
    Outcome.ABORTED_DATA_TIMEOUT: ExitCode.DATA_STOPPED,
    Outcome.ABORTED_TRACKING_ERROR: ExitCode.TRACKING_ERROR,
    Outcome.CANCELLED: ExitCode.INTERRUPTED}


@dataclass(frozen=True)
class CommanderConfig:
    """Frozen commander settings (from ROS parameters or built directly)."""

    protocol: ArcProtocol
    joints: tuple[str, ...] = ()
    home: tuple[float, ...] = ()
    limits_lower: tuple[float, ...] = ()
    limits_upper: tuple[float, ...] = ()
    max_velocity: tuple[float, ...] = ()
    max_acceleration: tuple[float, ...] = ()
    limit_margin: float = 0.05
    joint_states_timeout_s: float = 10.0
    watchdog_timeout_s: float = 2.0
    watch_imu: bool = True
    tracking_error_limit_rad: float = 0.05
    waypoint_rate_hz: float = 50.0
    start_lead_s: float = 0.2
    dry_run: bool = False
    imu_topic: str = IMU_TOPIC
    joint_states_topic: str = JOINT_STATES_TOPIC
    trajectory_topic: str = TRAJECTORY_TOPIC

    def limits(self, n: int) -> JointLimits | None:
        """
        ``JointLimits`` for ``n`` joints (missing entries unlimited), or None when none given.

        Raises
        ------
        PlanningError
            If a limit list has a length other than 0 or ``n``.

        """
        lists = {'limits_lower': self.limits_lower, 'limits_upper': self.limits_upper,
                 'max_velocity': self.max_velocity, 'max_acceleration': self.max_acceleration}
        if not any(lists.values()):
            return None
        fill = {'limits_lower': -math.inf, 'limits_upper': math.inf,
                'max_velocity': math.inf, 'max_acceleration': math.inf}
        arrays = {}
        for name, values in lists.items():
            if values and len(values) != n:
                raise PlanningError(f'parameter {name}: expected {n} values (one per joint in '
                                    f'joints), got {len(values)}')
            arrays[name] = np.array(values, dtype=float) if values else np.full(n, fill[name])
        return JointLimits(arrays['limits_lower'], arrays['limits_upper'],
                           arrays['max_velocity'], arrays['max_acceleration'])


def config_from_parameters(values: dict[str, Any]) -> CommanderConfig:
    """
    Freeze parameter values into a ``CommanderConfig``.

    Raises
    ------
    UsageError
        Bad protocol values (message names the parameter).

    """
    try:
        protocol = ArcProtocol(sweep_rad=float(values['sweep_deg']) * DEG,
                               repeats=int(values['repeats']),
                               periods_s=tuple(float(p) for p in values['periods_s']),
                               rest_s=float(values['rest_s']), hold_s=float(values['hold_s']),
                               settle_s=float(values['settle_s']),
                               alternate=bool(values['alternate']),
                               profile=str(values['profile']))
    except PlanningError as err:
        raise UsageError(str(err)) from err
    floats = {name: tuple(float(v) for v in values[name])
              for name in ('home', 'limits_lower', 'limits_upper', 'max_velocity',
                           'max_acceleration')}
    return CommanderConfig(
        protocol=protocol, joints=tuple(str(j) for j in values['joints'] if str(j)),
        limit_margin=float(values['limit_margin']),
        joint_states_timeout_s=float(values['joint_states_timeout_s']),
        watchdog_timeout_s=float(values['watchdog_timeout_s']),
        watch_imu=bool(values['watch_imu']),
        tracking_error_limit_rad=float(values['tracking_error_limit_rad']),
        waypoint_rate_hz=float(values['waypoint_rate_hz']),
        start_lead_s=float(values['start_lead_s']), dry_run=bool(values['dry_run']),
        imu_topic=str(values['imu_topic']),
        joint_states_topic=str(values['joint_states_topic']),
        trajectory_topic=str(values['trajectory_topic']), **floats)


@dataclass(frozen=True)
class CommanderResult:
    """
    What a ``TrajectoryCommander.run`` did.

    Attributes
    ----------
    outcome : Outcome
    message : str
        Human-readable reason (the error for aborts and refusals).
    plan : CalibrationPlan or None
        The plan (None if it could not be made).
    joint_names : tuple of str
        Joints of the plan, in plan order.
    start_stamp_ns, end_stamp_ns : int
        Arm-clock stamps of the motion (0 if nothing moved).
    max_tracking_error_rad : float
        Largest measured deviation from the plan.

    """

    outcome: Outcome
    message: str
    plan: CalibrationPlan | None = None
    joint_names: tuple[str, ...] = ()
    start_stamp_ns: int = 0
    end_stamp_ns: int = 0
    max_tracking_error_rad: float = 0.0

    @property
    def exit_code(self) -> ExitCode:
        """Process exit code of the outcome."""
        return EXIT_CODE_BY_OUTCOME[self.outcome]


class _Abort(Exception):
    """Unwind the run with its outcome and a message."""

    def __init__(self, outcome: Outcome, message: str) -> None:
        super().__init__(message)
        self.outcome = outcome


def describe_plan(plan: CalibrationPlan, names: Sequence[str]) -> str:
    """Multi-line description of a plan (dry run and logs)."""
    low, high = plan.position_range()
    velocity = plan.peak_velocity()
    acceleration = plan.peak_acceleration()
    protocol = plan.protocol
    lines = [f'plan: {len(plan.joint_order)} joints, {len(plan.arcs)} arcs, '
             f'{plan.duration_s:.2f} s; sweep {protocol.sweep_rad / DEG:.2f} deg, '
             f'{protocol.repeats} repeats at periods {list(protocol.periods_s)} s, '
             f'profile {protocol.profile}']
    for j, start, end in plan.joint_windows:
        lines.append(f'  {names[j]}: t = {start:.2f}..{end:.2f} s, home {plan.home[j]:.4f} '
                     f'rad, range [{low[j]:.4f}, {high[j]:.4f}] rad, peak velocity '
                     f'{velocity[j]:.3f} rad/s, peak acceleration {acceleration[j]:.3f} '
                     'rad/s^2')
    return '\n'.join(lines)


class TrajectoryCommander:
    """
    Runs a calibration plan on an arm through a JointTrajectory topic, watching its sensors.

    Parameters
    ----------
    node : rclpy.node.Node
        Node used for the publisher and the logger (its executor may run in another thread).
    config : CommanderConfig

    """

    def __init__(self, node: Any, config: CommanderConfig) -> None:
        """Create the command publisher and the raw sensor subscriptions."""
        self.node = node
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
        self._latest_wall = 0.0
        self._imu_wall = 0.0
        self._max_error = 0.0
        # Read by progress displays (another thread): what runs, and the arm time of the plan.
        self.phase = 'waiting for the arm'
        self.arm_elapsed_s = 0.0
        self.arm_total_s = 0.0
        self._window_offset_s = 0.0

    # --- sensors ------------------------------------------------------------------------------

    def _poll(self) -> None:
        batch = self._intake.drain(self.config.joint_states_topic)
        now = time.monotonic()
        if batch:
            self._latest = deserialize_message(batch[-1][0], JointState)
            self._latest_wall = now
            stamp = self._latest.header.stamp
            self._clock_samples.append((now, stamp_ns_from_time(stamp)))
            while len(self._clock_samples) > 2 and now - self._clock_samples[1][0] > 1.0:
                self._clock_samples.pop(0)
        if self.config.watch_imu and self._intake.drain(self.config.imu_topic):
            self._imu_wall = now

    def _measured(self, names: Sequence[str]) -> tuple[int, FloatArray] | None:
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

        """
        deadline = time.monotonic() + self.config.joint_states_timeout_s
        while time.monotonic() < deadline:
            if cancel.is_set():
                raise _Abort(Outcome.CANCELLED, 'cancelled while waiting for joint states')
            self._poll()
            if self._latest is not None:
                names = self.config.joints or tuple(self._latest.name)
                measured = self._measured(names)
                # Watch the arm's clock for a moment first: the start lead scales with its rate.
                if measured is not None and self._clock_span_s() >= CLOCK_WATCH_S:
                    return (tuple(names),) + measured
            time.sleep(POLL_S)
        if self._latest is not None:
            missing = [n for n in self.config.joints if n not in self._latest.name]
            raise _Abort(Outcome.NO_ARM,
                         f'{self.config.joint_states_topic}: joints {missing} never reported '
                         f'(got {list(self._latest.name)})')
        raise _Abort(Outcome.NO_ARM,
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

    def _send(self, names: Sequence[str], start_ns: int, times_s: FloatArray, q: FloatArray,
              qd: FloatArray | None = None, qdd: FloatArray | None = None) -> None:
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
        measured = self._measured(names)
        if measured is None:
            return
        q = measured[1][None]
        self._send(names, 0, np.array([0.05]), q, np.zeros_like(q), np.zeros_like(q))
        time.sleep(0.2)     # let the reliable publisher deliver before a process exits
        self.logger.warning(f'holding position {np.round(measured[1], 4).tolist()}')

    # --- the run ------------------------------------------------------------------------------

    def plan(self, home: Sequence[float], names: Sequence[str]) -> CalibrationPlan:
        """
        Plan the calibration about ``home`` and check it against the limits.

        Raises
        ------
        PlanningError
            If the plan leaves a limit (nothing has moved).

        """
        limits = self.config.limits(len(names))
        if limits is not None and self.config.limit_margin > 0.0:
            keep = 1.0 - self.config.limit_margin
            limits = JointLimits(limits.lower, limits.upper, limits.max_velocity * keep,
                                 limits.max_acceleration * keep)
        try:
            return plan_calibration(np.asarray(home, dtype=float), self.config.protocol,
                                    limits=limits, joint_names=names)
        except PlanningError as err:
            if limits is None or not self.config.limit_margin:
                raise
            raise PlanningError(f'{err} (velocity/acceleration limits include the '
                                f'{self.config.limit_margin:.0%} limit_margin)') from err

    def run(self, cancel: threading.Event | None = None) -> CommanderResult:
        """
        Wait for the arm, plan, check limits, run every joint window, return the outcome.

        Parameters
        ----------
        cancel : threading.Event, optional
            Set it to stop (the arm is told to hold; outcome CANCELLED).

        """
        cancel = cancel if cancel is not None else threading.Event()
        names: tuple[str, ...] = self.config.joints
        plan = None
        start_ns = end_ns = 0
        try:
            names, stamp_ns, current = self.wait_for_joint_states(cancel)
            if self.config.home:
                if len(self.config.home) != len(names):
                    raise _Abort(Outcome.REFUSED_LIMITS,
                                 f'parameter home: expected {len(names)} positions (one per '
                                 f'joint {list(names)}), got {len(self.config.home)}')
                home = np.array(self.config.home)
            else:
                home = current
            try:
                plan = self.plan(home, names)
            except PlanningError as err:
                raise _Abort(Outcome.REFUSED_LIMITS, f'plan refused before motion: {err}') \
                    from err
            self.logger.info(describe_plan(plan, names))
            if self.config.dry_run:
                return CommanderResult(Outcome.DRY_RUN, 'dry run: nothing moved', plan, names)
            if np.max(np.abs(current - home)) > 1e-3:
                self._move_to(names, current, home, cancel, plan)
            start_ns, end_ns = self._run_plan(plan, names, cancel)
            message = (f'calibration motion done: {len(plan.joint_order)} joints, '
                       f'{len(plan.arcs)} arcs, max tracking error '
                       f'{self._max_error:.4g} rad')
            self.logger.info(message)
            return CommanderResult(Outcome.SUCCEEDED, message, plan, names, start_ns, end_ns,
                                   self._max_error)
        except _Abort as abort:
            if abort.outcome in (Outcome.ABORTED_DATA_TIMEOUT, Outcome.ABORTED_TRACKING_ERROR,
                                 Outcome.CANCELLED) and names:
                self.hold(names)
            log = self.logger.warning if abort.outcome == Outcome.CANCELLED else \
                self.logger.error
            log(f'{abort.outcome.name}: {abort}')
            return CommanderResult(abort.outcome, str(abort), plan, names, start_ns, end_ns,
                                   self._max_error)

    def _move_to(self, names: Sequence[str], start: FloatArray, goal: FloatArray,
                 cancel: threading.Event, plan: CalibrationPlan) -> None:
        """Minimum-jerk move from ``start`` to ``goal`` within the limits, then wait for it."""
        distance = np.abs(goal - start)
        limits = self.config.limits(len(names))
        duration = 1.0
        if limits is not None:
            with np.errstate(divide='ignore'):
                duration = max(duration, float(np.max(1.875 * distance / limits.max_velocity)),
                               float(np.max(np.sqrt(5.7735 * distance
                                                    / limits.max_acceleration))))
            if np.any(goal < limits.lower) or np.any(goal > limits.upper):
                raise _Abort(Outcome.REFUSED_LIMITS, f'home {goal.tolist()} is outside the '
                             'position limits')
        tau = np.linspace(0.0, 1.0, max(int(duration * self.config.waypoint_rate_hz), 2) + 1)
        s = 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5
        sd = (30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4) / duration
        sdd = (60 * tau - 180 * tau ** 2 + 120 * tau ** 3) / duration ** 2
        delta = (goal - start)[None]
        stamp_ns = self._measured(names)[0]
        lead_ns = self.start_lead_ns()
        self.phase = 'moving to home'
        self.logger.info(f'moving to home {np.round(goal, 4).tolist()} in {duration:.2f} s')
        self._send(names, stamp_ns + lead_ns, tau * duration, start[None] + s[:, None] * delta,
                   sd[:, None] * delta, sdd[:, None] * delta)

        def expected(t_s: float) -> FloatArray:
            x = min(max(t_s / duration, 0.0), 1.0)
            return start + (10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5) * (goal - start)

        self._follow(names, stamp_ns + lead_ns, duration, expected, cancel, None, '')

    def _run_plan(self, plan: CalibrationPlan, names: Sequence[str],
                  cancel: threading.Event) -> tuple[int, int]:
        times, q, qd, qdd = plan.waypoints(self.config.waypoint_rate_hz)
        n_windows = len(plan.joint_windows)
        self.arm_total_s = float(plan.duration_s)
        first_ns = 0
        last_ns = 0
        for k, (joint, window_start, window_end) in enumerate(plan.joint_windows):
            inside = (times >= window_start - 1e-9) & (times <= window_end + 1e-9)
            stamp_ns = self._measured(names)[0]
            start_ns = stamp_ns + self.start_lead_ns()
            first_ns = first_ns or start_ns
            arcs = [a for a in plan.arcs if a.joint_index == joint]
            self.phase = f'joint {k + 1} of {n_windows} ({names[joint]})'
            self._window_offset_s = float(window_start)
            self.logger.info(f'joint {k + 1} of {n_windows} ({names[joint]}): '
                             f'{len(arcs)} arcs, {window_end - window_start:.2f} s')
            self._send(names, start_ns, times[inside] - window_start, q[inside], qd[inside],
                       qdd[inside])

            def expected(t_s: float, offset: float = window_start) -> FloatArray:
                return plan.sample(np.array([t_s + offset]))[0][0]

            progress = [(a.start_s - window_start,
                         f'joint {k + 1} of {n_windows} ({names[joint]}), arc {i + 1} of '
                         f'{len(arcs)}') for i, a in enumerate(arcs)]
            self._follow(names, start_ns, window_end - window_start, expected, cancel,
                         progress, names[joint])
            last_ns = start_ns + int((window_end - window_start) * NS_PER_S)
        return first_ns, last_ns

    def _follow(self, names: Sequence[str], start_ns: int, duration_s: float,
                expected: Any, cancel: threading.Event,
                progress: list[tuple[float, str]] | None, label: str) -> None:
        """
        Watch the arm until its clock passes the end of a sent trajectory.

        Raises
        ------
        _Abort
            On cancel, a data timeout or a tracking error.

        """
        end_ns = start_ns + int(duration_s * NS_PER_S)
        pending = list(progress or [])
        now = time.monotonic()
        self._latest_wall = max(self._latest_wall, now)
        self._imu_wall = max(self._imu_wall, now)
        limit = self.config.tracking_error_limit_rad
        while True:
            if cancel.is_set():
                raise _Abort(Outcome.CANCELLED, 'cancelled during motion')
            self._poll()
            now = time.monotonic()
            timeout = self.config.watchdog_timeout_s
            if now - self._latest_wall > timeout:
                raise _Abort(Outcome.ABORTED_DATA_TIMEOUT,
                             f'{self.config.joint_states_topic}: no message for {timeout:g} s '
                             f'during motion of {label or "the move to home"}; the arm '
                             'stopped reporting (driver or arm down?)')
            if self.config.watch_imu and now - self._imu_wall > timeout:
                raise _Abort(Outcome.ABORTED_DATA_TIMEOUT,
                             f'{self.config.imu_topic}: no message for {timeout:g} s during '
                             f'motion of {label or "the move to home"}')
            measured = self._measured(names)
            if measured is not None:
                stamp_ns, q = measured
                t_s = (stamp_ns - start_ns) * S_PER_NS
                # Before its start the arm holds the previous command, which ended where this
                # trajectory begins; after its end it holds the last point.
                error = np.abs(q - expected(min(max(t_s, 0.0), duration_s)))
                worst = int(np.argmax(error))
                self._max_error = max(self._max_error, float(error[worst]))
                if error[worst] > limit:
                    raise _Abort(Outcome.ABORTED_TRACKING_ERROR,
                                 f'joint {names[worst]!r} is {error[worst]:.4g} rad from the '
                                 f'plan at t = {t_s:.3f} s (limit {limit:g} rad)')
                if progress is not None:
                    self.arm_elapsed_s = self._window_offset_s + min(max(t_s, 0.0), duration_s)
                while pending and t_s >= pending[0][0]:
                    self.phase = pending.pop(0)[1]
                    self.logger.info(self.phase)
                if stamp_ns >= end_ns:
                    return
            time.sleep(POLL_S)

    def destroy(self) -> None:
        """Release the raw subscriptions."""
        self._intake.destroy()


class TrajectoryCommanderNode(Node):
    """Node holding the commander's parameters and a ``TrajectoryCommander``."""

    def __init__(self, **overrides: Any) -> None:
        """Declare parameters (``overrides`` replace defaults) and build the commander."""
        super().__init__(NODE_NAME, parameter_overrides=overrides_list(overrides))
        self.config = config_from_parameters(declare_parameters(self, PARAMETERS))
        self.commander = TrajectoryCommander(self, self.config)

    def destroy_node(self) -> None:
        """Release the commander, then destroy."""
        self.commander.destroy()
        super().destroy_node()


#: Exit codes of ``trajectory_commander``.
EXIT_CODES = (ExitCode.OK, ExitCode.USAGE, ExitCode.NO_ARM, ExitCode.PLAN_REFUSED,
              ExitCode.DATA_STOPPED, ExitCode.TRACKING_ERROR, ExitCode.INTERRUPTED,
              ExitCode.INTERNAL)


def build_parser() -> argparse.ArgumentParser:
    """Command-line options (ROS parameters can also be given with ``--ros-args -p``)."""
    parser = argparse.ArgumentParser(
        prog='trajectory_commander', formatter_class=HelpFormatter,
        description='Drive one joint at a time through calibration arcs (parameters in '
        'config/calibrate.yaml, section trajectory_commander).',
        epilog=exit_code_help(EXIT_CODES, {ExitCode.OK: 'motion done, or dry run',
                                           ExitCode.INTERRUPTED: 'arm held'}))
    parser.add_argument('--dry-run', action='store_true', help='print the plan, move nothing')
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
    shutdown = init_rclpy(argv, CONFIG_FILE)
    node = None
    # Single-threaded: the node's only executor callbacks are its parameter services (the
    # sensors are drained raw by the commander's own loop).
    executor = BackgroundExecutor(num_threads=1, prog='trajectory_commander')
    try:
        node = TrajectoryCommanderNode(**({'dry_run': True} if options.dry_run else {}))
        executor.add_node(node)
        executor.start()
        result = node.commander.run(shutdown.event)
        print(f'trajectory_commander: {result.outcome.name}: {result.message}')
        if result.outcome == Outcome.DRY_RUN and result.plan is not None:
            print(describe_plan(result.plan, result.joint_names))
        return result.exit_code
    except ScrewCalibError as err:
        print(f'trajectory_commander: error: {err}', file=sys.stderr)
        return exit_code_for(err)
    finally:
        # Executor first (no callback may run on a destroyed node), then the node, then rclpy.
        executor.stop()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        shutdown.restore()


if __name__ == '__main__':
    sys.exit(main())
