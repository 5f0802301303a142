"""The commander's motion before it moves: the plans within the limits, the move to home."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from screw_calib.core.errors import PlanningError
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.planning import (
    CalibrationPlan, ImuPassPlan, JointLimits, plan_calibration, plan_imu_pass,
    plan_verification, VerificationPlan)
from screw_calib.nodes.commander.config import CommanderConfig, DEG


def describe_plan(plan: CalibrationPlan, names: Sequence[str],
                  verification: VerificationPlan | None = None) -> str:
    """Multi-line description of a plan and its verification motion (dry run and logs)."""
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
    lines.append(verification.describe(names) if verification is not None else
                 'verification: off')
    return '\n'.join(lines)


def margin_limits(config: CommanderConfig, n: int) -> JointLimits | None:
    """Return the limits with the rate limits less ``limit_margin`` (None: no limits)."""
    limits = config.limits(n)
    if limits is not None and config.limit_margin > 0.0:
        keep = 1.0 - config.limit_margin
        limits = JointLimits(limits.lower, limits.upper, limits.max_velocity * keep,
                             limits.max_acceleration * keep)
    return limits


def pass_within_limits(config: CommanderConfig, home: Sequence[float],
                       names: Sequence[str]) -> ImuPassPlan:
    """
    Plan the IMU pass about ``home`` within the limits less the margin (no model: a guessed wrist).

    Raises
    ------
    PlanningError
        When the limits allow no pass (the message says why).

    """
    return plan_imu_pass(np.asarray(home, dtype=float), margin_limits(config, len(names)),
                         orientations=config.imu_pass_orientations,
                         hold_s=config.imu_pass_hold_s, max_duration_s=config.imu_pass_max_s,
                         joint_names=names)


def verification_within_limits(config: CommanderConfig, home: Sequence[float],
                               names: Sequence[str]) -> VerificationPlan | None:
    """
    Plan the verification motion about ``home`` within the limits less the margin.

    Returns None when ``config.verification`` is None (turned off).

    Raises
    ------
    PlanningError
        If it leaves a limit (nothing has moved).

    """
    if config.verification is None:
        return None
    return plan_verification(np.asarray(home, dtype=float), config.verification,
                             margin_limits(config, len(names)))


def plan_within_limits(config: CommanderConfig, home: Sequence[float],
                       names: Sequence[str]) -> CalibrationPlan:
    """
    Plan the calibration about ``home`` and check it against the limits less the margin.

    Raises
    ------
    PlanningError
        If the plan leaves a limit (nothing has moved).

    """
    limits = margin_limits(config, len(names))
    try:
        return plan_calibration(np.asarray(home, dtype=float), config.protocol,
                                limits=limits, joint_names=names)
    except PlanningError as err:
        if limits is None or not config.limit_margin:
            raise
        raise PlanningError(f'{err} (velocity/acceleration limits include the '
                            f'{config.limit_margin:.0%} limit_margin)') from err


@dataclass(frozen=True)
class HomeMove:
    """
    A minimum-jerk move of every joint from ``start`` to ``goal``.

    Attributes
    ----------
    start, goal : numpy.ndarray, shape (n,)
        Joint positions [rad].
    duration_s : float
    times_s : numpy.ndarray, shape (m,)
        Waypoint times from the move's start [s].
    q, qd, qdd : numpy.ndarray, shape (m, n)
        Waypoint positions [rad], velocities [rad/s], accelerations [rad/s^2].

    """

    start: FloatArray
    goal: FloatArray
    duration_s: float
    times_s: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray

    def expected(self, t_s: float) -> FloatArray:
        """Planned positions at ``t_s`` after the start (clamped to the move) [rad]."""
        x = min(max(t_s / self.duration_s, 0.0), 1.0)
        return self.start + (10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5) * (self.goal - self.start)


def home_move(start: FloatArray, goal: FloatArray, limits: JointLimits | None,
              waypoint_rate_hz: float) -> HomeMove:
    """
    Plan the move to home: 1 s, or longer where the velocity or acceleration limits need it.

    Raises
    ------
    PlanningError
        If ``goal`` is outside the position limits.

    """
    distance = np.abs(goal - start)
    duration = 1.0
    if limits is not None:
        # Peak velocity and acceleration of the minimum-jerk profile per unit distance.
        with np.errstate(divide='ignore'):
            duration = max(duration, float(np.max(1.875 * distance / limits.max_velocity)),
                           float(np.max(np.sqrt(5.7735 * distance
                                                / limits.max_acceleration))))
        if np.any(goal < limits.lower) or np.any(goal > limits.upper):
            raise PlanningError(f'home {goal.tolist()} is outside the position limits')
    tau = np.linspace(0.0, 1.0, max(int(duration * waypoint_rate_hz), 2) + 1)
    s = 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5
    sd = (30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4) / duration
    sdd = (60 * tau - 180 * tau ** 2 + 120 * tau ** 3) / duration ** 2
    delta = (goal - start)[None]
    return HomeMove(start, goal, duration, tau * duration, start[None] + s[:, None] * delta,
                    sd[:, None] * delta, sdd[:, None] * delta)
