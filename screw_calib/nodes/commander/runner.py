"""
``TrajectoryCommander``: the run, one phase after another, each watched while the arm moves.

Phases: wait for the arm, plan (refused before anything moves if it leaves a limit), move to
home, the IMU pass when ``imu_pass`` is set and the limits allow one (one trajectory; a pass
the limits refuse is logged and left out), then one trajectory per joint window, then the
verification motion (one trajectory of multi-joint moves and holds,
``core.planning.verification``) unless turned off. Each motion
phase sends a trajectory and follows it with ``follow``; a phase ends the run by raising
``MotionAbort``, after which the arm is told to hold.

Time base: trajectory start stamps and plan times are taken from the arm's own JointState
header stamps (the controller's clock), so the commander works whether or not it runs with
``use_sim_time``; every wait and watchdog is measured on the wall (steady) clock, so a stopped
``/clock`` cannot freeze it.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, Sequence

import numpy as np

from screw_calib.core.constants import NS_PER_S, S_PER_NS
from screw_calib.core.errors import PlanningError
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.planning import CalibrationPlan, ImuPassPlan, VerificationPlan
from screw_calib.nodes.commander.arm_link import ArmLink, POLL_S
from screw_calib.nodes.commander.config import CommanderConfig
from screw_calib.nodes.commander.outcome import (
    CommanderResult, HOLD_OUTCOMES, MotionAbort, Outcome)
from screw_calib.nodes.commander.plan import (
    describe_plan, home_move, pass_within_limits, plan_within_limits,
    verification_within_limits)
from screw_calib.report import RunProgress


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
        """Connect to the arm's topics."""
        self.node = node
        self.config = config
        self.logger = node.get_logger()
        self.arm = ArmLink(node, config)
        self._max_error = 0.0
        # Read by progress displays (another thread): the phase, its step, the arm time.
        self.progress = RunProgress()
        self._window_offset_s = 0.0

    def plan(self, home: Sequence[float], names: Sequence[str]) -> CalibrationPlan:
        """Plan about ``home`` within the limits (``plan_within_limits``)."""
        return plan_within_limits(self.config, home, names)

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
        verification = None
        start_ns = end_ns = 0
        try:
            names, _, current = self.arm.wait_for_joint_states(cancel)
            home = self._home(names, current)
            try:
                plan = self.plan(home, names)
                verification = verification_within_limits(self.config, home, names)
            except PlanningError as err:
                raise MotionAbort(Outcome.REFUSED_LIMITS, f'plan refused before motion: {err}') \
                    from err
            self.logger.info(describe_plan(plan, names, verification))
            self.progress.plan('arcs', float(plan.duration_s))
            if verification is not None:
                self.progress.plan('verification', float(verification.duration_s))
            imu_pass = self.plan_imu_pass(home, names) if self.config.imu_pass else None
            if imu_pass is not None:
                self.progress.plan('imu_pass', float(imu_pass.duration_s))
            if self.config.dry_run:
                return CommanderResult(Outcome.DRY_RUN, 'dry run: nothing moved', plan, names,
                                       verification=verification)
            if np.max(np.abs(current - home)) > 1e-3:
                self.move_to_home(names, current, home, cancel)
            pass_start_ns = self.run_imu_pass(imu_pass, names, cancel) if imu_pass else 0
            start_ns, end_ns = self.run_arcs(plan, names, cancel)
            start_ns = pass_start_ns or start_ns
            if verification is not None:
                end_ns = self.run_verification(verification, names, cancel)
            moves = f', {len(verification.poses)} verification moves' if verification else ''
            message = (f'calibration motion done: {len(plan.joint_order)} joints, '
                       f'{len(plan.arcs)} arcs{moves}, max tracking error '
                       f'{self._max_error:.4g} rad')
            self.logger.info(message)
            return CommanderResult(Outcome.SUCCEEDED, message, plan, names, start_ns, end_ns,
                                   self._max_error, verification)
        except MotionAbort as abort:
            if abort.outcome in HOLD_OUTCOMES and names:
                self.arm.hold(names)
            log = self.logger.warning if abort.outcome == Outcome.CANCELLED else \
                self.logger.error
            log(f'{abort.outcome.name}: {abort}')
            return CommanderResult(abort.outcome, str(abort), plan, names, start_ns, end_ns,
                                   self._max_error, verification)

    def _home(self, names: tuple[str, ...], current: FloatArray) -> FloatArray:
        """Return the configured home, or the current position when none is configured."""
        if not self.config.home:
            return current
        if len(self.config.home) != len(names):
            raise MotionAbort(Outcome.REFUSED_LIMITS,
                              f'parameter home: expected {len(names)} positions (one per '
                              f'joint {list(names)}), got {len(self.config.home)}')
        return np.array(self.config.home)

    def plan_imu_pass(self, home: FloatArray, names: Sequence[str]) -> ImuPassPlan | None:
        """Plan the IMU pass and log it; None (logged with the reason) when the limits refuse."""
        try:
            imu_pass = pass_within_limits(self.config, home, names)
        except PlanningError as err:
            self.logger.warning(f'{err}')
            return None
        self.logger.info('\n'.join(imu_pass.describe()))
        return imu_pass

    # --- motion phases ------------------------------------------------------------------------

    def run_imu_pass(self, imu_pass: ImuPassPlan, names: Sequence[str],
                     cancel: threading.Event) -> int:
        """Run the IMU pass as one trajectory, watched like the arcs; return its start [ns]."""
        rate = self.config.waypoint_rate_hz
        count = int(imu_pass.duration_s * rate)
        times = np.append(np.arange(count + 1) / rate, imu_pass.duration_s)
        times = times[np.concatenate([np.diff(times) > 1e-9, [True]])]
        q, qd, qdd = imu_pass.sample(times)
        q[-1], qd[-1], qdd[-1] = imu_pass.home, 0.0, 0.0
        start_ns = self.arm.measured(names)[0] + self.arm.start_lead_ns()
        self._window_offset_s = 0.0
        self.progress.begin('imu_pass', f'{imu_pass.orientations} orientations')
        self.logger.info(f'IMU pass, {imu_pass.orientations} orientations: '
                         f'{imu_pass.duration_s:.1f} s')
        self.arm.send(names, start_ns, times, q, qd, qdd)
        holds = [s for s in imu_pass.segments if s.kind == 'hold']
        progress = [(s.start_s, f'hold {i + 1} of {len(holds)}')
                    for i, s in enumerate(holds)]

        def expected(t_s: float) -> FloatArray:
            return imu_pass.sample(np.array([t_s]))[0][0]

        self.follow(names, start_ns, imu_pass.duration_s, expected, cancel, progress, 'IMU pass')
        return start_ns

    def move_to_home(self, names: Sequence[str], start: FloatArray, goal: FloatArray,
                     cancel: threading.Event) -> None:
        """Minimum-jerk move from ``start`` to ``goal`` within the limits, then wait for it."""
        try:
            move = home_move(start, goal, self.config.limits(len(names)),
                             self.config.waypoint_rate_hz)
        except PlanningError as err:
            raise MotionAbort(Outcome.REFUSED_LIMITS, str(err)) from err
        stamp_ns = self.arm.measured(names)[0]
        lead_ns = self.arm.start_lead_ns()
        self.progress.begin('home')
        self.logger.info(f'moving to home {np.round(goal, 4).tolist()} in '
                         f'{move.duration_s:.2f} s')
        self.arm.send(names, stamp_ns + lead_ns, move.times_s, move.q, move.qd, move.qdd)
        self.follow(names, stamp_ns + lead_ns, move.duration_s, move.expected, cancel, None, '')

    def run_arcs(self, plan: CalibrationPlan, names: Sequence[str],
                 cancel: threading.Event) -> tuple[int, int]:
        """Run the plan one joint window at a time; return its first and last stamp [ns]."""
        times, q, qd, qdd = plan.waypoints(self.config.waypoint_rate_hz)
        n_windows = len(plan.joint_windows)
        first_ns = 0
        last_ns = 0
        for k, (joint, window_start, window_end) in enumerate(plan.joint_windows):
            inside = (times >= window_start - 1e-9) & (times <= window_end + 1e-9)
            stamp_ns = self.arm.measured(names)[0]
            start_ns = stamp_ns + self.arm.start_lead_ns()
            first_ns = first_ns or start_ns
            arcs = [a for a in plan.arcs if a.joint_index == joint]
            self._window_offset_s = float(window_start)
            if k == 0:
                self.progress.begin('arcs')
            self.progress.step(f'joint {k + 1} of {n_windows} ({names[joint]})')
            self.logger.info(f'joint {k + 1} of {n_windows} ({names[joint]}): '
                             f'{len(arcs)} arcs, {window_end - window_start:.2f} s')
            self.arm.send(names, start_ns, times[inside] - window_start, q[inside], qd[inside],
                          qdd[inside])

            def expected(t_s: float, offset: float = window_start) -> FloatArray:
                return plan.sample(np.array([t_s + offset]))[0][0]

            progress = [(a.start_s - window_start,
                         f'joint {k + 1} of {n_windows} ({names[joint]}), arc {i + 1} of '
                         f'{len(arcs)}') for i, a in enumerate(arcs)]
            self.follow(names, start_ns, window_end - window_start, expected, cancel,
                        progress, names[joint])
            last_ns = start_ns + int((window_end - window_start) * NS_PER_S)
        return first_ns, last_ns

    def run_verification(self, plan: VerificationPlan, names: Sequence[str],
                         cancel: threading.Event) -> int:
        """Run the verification motion as one trajectory; return its last stamp [ns]."""
        times, q, qd, qdd = plan.waypoints(self.config.waypoint_rate_hz)
        start_ns = self.arm.measured(names)[0] + self.arm.start_lead_ns()
        count = len(plan.segments)
        self._window_offset_s = 0.0
        self.progress.begin('verification', f'move 1 of {count}')
        self.logger.info(f'verification: {len(plan.poses)} multi-joint moves with holds and '
                         f'the return home, {plan.duration_s:.2f} s')
        self.arm.send(names, start_ns, times, q, qd, qdd)

        def expected(t_s: float) -> FloatArray:
            return plan.sample(np.array([t_s]))[0][0]

        progress = [(start, f'move {k + 1} of {count}')
                    for k, (start, _, _, _) in enumerate(plan.segments)]
        self.follow(names, start_ns, plan.duration_s, expected, cancel, progress,
                    'the verification moves')
        return start_ns + int(plan.duration_s * NS_PER_S)

    def follow(self, names: Sequence[str], start_ns: int, duration_s: float,
               expected: Callable[[float], FloatArray], cancel: threading.Event,
               progress: list[tuple[float, str]] | None, label: str) -> None:
        """
        Watch the arm until its clock passes the end of a sent trajectory.

        Parameters
        ----------
        names : sequence of str
            Joints of the trajectory.
        start_ns : int
            Its start stamp [ns, arm clock].
        duration_s : float
            Its duration [s].
        expected : callable
            Planned positions [rad] at a time from the start [s].
        cancel : threading.Event
            Set: stop following (outcome CANCELLED).
        progress : list of (time from start [s], step text), or None
            Steps of the current phase (``RunProgress.step``, and a debug log line) as the arm
            passes their times; None: not part of the plan's arm time (``RunProgress.at`` is
            not called).
        label : str
            The joint in motion, for messages ('': the move to home).

        Raises
        ------
        MotionAbort
            On cancel, a data timeout or a tracking error.

        """
        end_ns = start_ns + int(duration_s * NS_PER_S)
        pending = list(progress or [])
        self.arm.restart_watchdog()
        limit = self.config.tracking_error_limit_rad
        while True:
            if cancel.is_set():
                raise MotionAbort(Outcome.CANCELLED, 'cancelled during motion')
            self.arm.poll()
            now = time.monotonic()
            timeout = self.config.watchdog_timeout_s
            if now - self.arm.joint_wall > timeout:
                raise MotionAbort(Outcome.ABORTED_DATA_TIMEOUT,
                                  f'{self.config.joint_states_topic}: no message for '
                                  f'{timeout:g} s during motion of '
                                  f'{label or "the move to home"}; the arm stopped reporting '
                                  '(driver or arm down?)')
            if self.config.watch_imu and now - self.arm.imu_wall > timeout:
                raise MotionAbort(Outcome.ABORTED_DATA_TIMEOUT,
                                  f'{self.config.imu_topic}: no message for {timeout:g} s '
                                  f'during motion of {label or "the move to home"}')
            measured = self.arm.measured(names)
            if measured is not None:
                stamp_ns, q = measured
                t_s = (stamp_ns - start_ns) * S_PER_NS
                # Before its start the arm holds the previous command, which ended where this
                # trajectory begins; after its end it holds the last point.
                error = np.abs(q - expected(min(max(t_s, 0.0), duration_s)))
                worst = int(np.argmax(error))
                self._max_error = max(self._max_error, float(error[worst]))
                if error[worst] > limit:
                    raise MotionAbort(Outcome.ABORTED_TRACKING_ERROR,
                                      f'joint {names[worst]!r} is {error[worst]:.4g} rad from '
                                      f'the plan at t = {t_s:.3f} s (limit {limit:g} rad)')
                if progress is not None:
                    self.progress.at(self._window_offset_s + min(max(t_s, 0.0), duration_s))
                while pending and t_s >= pending[0][0]:
                    step = pending.pop(0)[1]
                    self.progress.step(step)
                    self.logger.debug(step)
                if stamp_ns >= end_ns:
                    return
            time.sleep(POLL_S)

    def destroy(self) -> None:
        """Release the raw subscriptions."""
        self.arm.destroy()
