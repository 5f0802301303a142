"""
Verification motion: a few multi-joint moves through poses away from home, with holds.

It runs after the arcs. The identified model is checked on it (``core.identification.
verify_model``: gravity direction at the holds, angular rate and specific force along the
moves), and it shows the chain order (``core.identification.order``: under multi-joint motion
the IMU readings depend on the order of the joints). Layout::

    home -> pose 1 | hold | -> pose 2 | hold | ... -> pose K | hold | -> home | settle

Each pose puts every joint at ``home +- amplitude`` (signs from a seeded pattern, flipped or
shrunk where a position limit is closer), so in each move every joint whose sign changes
travels the same distance: their encoder rates cross the motion threshold together and the
segmentation sees one multi-joint interval, never a single-joint arc. Moves are minimum-jerk
rest-to-rest, stretched where a velocity or acceleration limit needs it.

``core.planning.PlanSequence`` runs it after the arcs.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import PlanningError, ShapeError
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.planning.trajectory import JointLimits, LIMIT_TOLERANCE, waypoint_times

#: Peak ``ds/dtau`` and ``|d2s/dtau2|`` of the minimum-jerk profile.
PEAK_RATE = 1.875
PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
#: Fraction of the room between home and a limit a pose may use.
LIMIT_ROOM = 0.9


@dataclass(frozen=True)
class VerificationProtocol:
    """
    Settings of the verification motion.

    Attributes
    ----------
    moves : int
        Poses visited (each followed by a hold), >= 1; one more move returns home.
    amplitude_rad : float
        Offset of every joint from home at each pose [rad], > 0.
    move_s : float
        Shortest duration of each move [s], > 0.
    hold_s : float
        Hold at each pose [s], > 0.
    settle_s : float
        Rest at home after the return [s], >= 0.
    seed : int
        Seed of the sign pattern.

    """

    moves: int = 4
    amplitude_rad: float = math.radians(20.0)
    move_s: float = 2.0
    hold_s: float = 1.0
    settle_s: float = 0.5
    seed: int = 0

    def __post_init__(self) -> None:
        """Validate every field; raise ``PlanningError`` naming it."""
        if isinstance(self.moves, bool) or not isinstance(self.moves, (int, np.integer)) \
                or not 1 <= self.moves <= 100:
            raise PlanningError(f'VerificationProtocol.moves: expected an integer in [1, 100], '
                                f'got {self.moves!r}')
        for label, low, allow_zero in (('amplitude_rad', 0.0, False), ('move_s', 0.0, False),
                                       ('hold_s', 0.0, False), ('settle_s', 0.0, True)):
            value = getattr(self, label)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) \
                and math.isfinite(value) and (value >= low if allow_zero else value > low)
            if not ok:
                bound = '>= 0' if allow_zero else '> 0'
                raise PlanningError(f'VerificationProtocol.{label}: expected a finite number '
                                    f'{bound}, got {value!r}')
        if self.amplitude_rad > math.pi / 2:
            raise PlanningError(f'VerificationProtocol.amplitude_rad: expected at most pi/2, '
                                f'got {self.amplitude_rad!r}')
        object.__setattr__(self, 'moves', int(self.moves))

    def duration_s(self) -> float:
        """Shortest total duration (moves not stretched by limits) [s]."""
        return (self.moves + 1) * self.move_s + self.moves * self.hold_s + self.settle_s


def sign_pattern(moves: int, dof: int, seed: int) -> np.ndarray:
    """
    Signs of each joint at each pose, shape (moves, dof).

    Consecutive poses differ in at least half the joints (at least two when ``dof >= 2``), so
    every move is a multi-joint move; pose 1 leaves home with every joint.

    """
    rng = np.random.default_rng(seed)
    need = max(min(2, dof), math.ceil(dof / 2))
    rows = [rng.choice([-1.0, 1.0], size=dof)]
    while len(rows) < moves:
        candidate = rng.choice([-1.0, 1.0], size=dof)
        if int(np.sum(candidate != rows[-1])) >= need:
            rows.append(candidate)
    return np.array(rows)


class VerificationPlan:
    """
    Planned verification motion: poses, holds, exact sampling.

    Attributes
    ----------
    home : numpy.ndarray, shape (n,)
        Start and end pose [rad].
    poses : numpy.ndarray, shape (K, n)
        Positions at the holds [rad].
    segments : tuple of (float, float, numpy.ndarray, numpy.ndarray)
        Moves ``(start_s, end_s, from, to)``.
    holds : tuple of (float, float)
        Hold intervals [s from plan start].
    duration_s : float
        Total length [s]; rest at home at both ends.
    protocol : VerificationProtocol

    """

    def __init__(self, home: FloatArray, poses: FloatArray, protocol: VerificationProtocol,
                 durations: Sequence[float]) -> None:
        """Lay out the moves and holds (use ``plan_verification``)."""
        self.home = np.array(home, dtype=float)
        self.home.setflags(write=False)
        self.poses = np.array(poses, dtype=float)
        self.protocol = protocol
        targets = [self.home] + list(self.poses) + [self.home]
        segments = []
        holds = []
        t = 0.0
        for k in range(len(targets) - 1):
            end = t + float(durations[k])
            segments.append((t, end, targets[k], targets[k + 1]))
            t = end
            if k < len(self.poses):
                holds.append((t, t + protocol.hold_s))
                t += protocol.hold_s
        self.segments = tuple(segments)
        self.holds = tuple(holds)
        self.duration_s = t + protocol.settle_s
        self._start = np.array([s[0] for s in segments])

    @property
    def dof(self) -> int:
        """Return the number of joints."""
        return int(self.home.size)

    def sample(self, times_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Exact positions [rad], velocities [rad/s] and accelerations [rad/s^2], (N, n) each."""
        t = np.asarray(times_s, dtype=float)
        if t.ndim != 1:
            raise ShapeError(f'times_s: expected shape (N,), got {t.shape}')
        if not np.all(np.isfinite(t)):
            raise PlanningError('times_s: expected finite times, got NaN/Inf')
        q = np.broadcast_to(self.home, (t.size, self.dof)).copy()
        qd = np.zeros_like(q)
        qdd = np.zeros_like(q)
        index = np.clip(np.searchsorted(self._start, t, side='right') - 1, 0, None)
        for k, (start, end, source, target) in enumerate(self.segments):
            mine = index == k
            if not mine.any():
                continue
            duration = end - start
            tau = np.clip((t[mine] - start) / duration, 0.0, 1.0)
            moving = (t[mine] >= start) & (t[mine] <= end)
            s = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)
            ds = np.where(moving, 30.0 * tau ** 2 * (1.0 - tau) ** 2 / duration, 0.0)
            dds = np.where(moving, 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * tau ** 2)
                           / duration ** 2, 0.0)
            delta = target - source
            before = t[mine] < start
            q[mine] = np.where(before[:, None], self.home, source + s[:, None] * delta)
            qd[mine] = ds[:, None] * delta
            qdd[mine] = dds[:, None] * delta
        return q, qd, qdd

    def position_range(self) -> tuple[FloatArray, FloatArray]:
        """Lowest and highest planned position per joint [rad]."""
        every = np.vstack([self.home, self.poses])
        return every.min(axis=0), every.max(axis=0)

    def peak_velocity(self) -> FloatArray:
        """Largest planned ``|velocity|`` per joint [rad/s]."""
        return np.max([PEAK_RATE * np.abs(b - a) / (e - s) for s, e, a, b in self.segments],
                      axis=0)

    def peak_acceleration(self) -> FloatArray:
        """Largest planned ``|acceleration|`` per joint [rad/s^2]."""
        return np.max([PEAK_ACCELERATION * np.abs(b - a) / (e - s) ** 2
                       for s, e, a, b in self.segments], axis=0)

    def check_limits(self, limits: JointLimits) -> None:
        """Raise ``PlanningError`` naming the joint if any planned value breaks a limit."""
        if limits.dof != self.dof:
            raise ShapeError(f'limits: expected {self.dof} joints, got {limits.dof}')
        low, high = self.position_range()
        velocity, acceleration = self.peak_velocity(), self.peak_acceleration()
        for j in range(self.dof):
            if low[j] < limits.lower[j] - LIMIT_TOLERANCE or \
                    high[j] > limits.upper[j] + LIMIT_TOLERANCE:
                raise PlanningError(
                    f'verification joint {j}: positions [{low[j]:.6g}, {high[j]:.6g}] rad '
                    f'leave the limits [{limits.lower[j]:.6g}, {limits.upper[j]:.6g}] rad')
            if velocity[j] > limits.max_velocity[j] * (1 + 1e-9):
                raise PlanningError(f'verification joint {j} velocity: planned peak '
                                    f'{velocity[j]:.6g} rad/s exceeds the limit '
                                    f'{limits.max_velocity[j]:.6g} rad/s')
            if acceleration[j] > limits.max_acceleration[j] * (1 + 1e-9):
                raise PlanningError(f'verification joint {j} acceleration: planned peak '
                                    f'{acceleration[j]:.6g} rad/s^2 exceeds the limit '
                                    f'{limits.max_acceleration[j]:.6g} rad/s^2')

    def waypoints(self, rate_hz: float) -> tuple[FloatArray, FloatArray, FloatArray,
                                                 FloatArray]:
        """Uniform trajectory points ``times_s, q, qd, qdd`` ending exactly at ``duration_s``."""
        times = waypoint_times(self.duration_s, rate_hz)
        return (times, *self.sample(times))

    def describe(self, names: Sequence[str]) -> str:
        """Multi-line description (dry run and logs)."""
        low, high = self.position_range()
        lines = [f'verification: {len(self.poses)} multi-joint moves with '
                 f'{self.protocol.hold_s:.2f} s holds and the return home, '
                 f'{self.duration_s:.2f} s']
        for k, (start, end, _, target) in enumerate(self.segments):
            label = f'pose {k + 1}' if k < len(self.poses) else 'home'
            lines.append(f'  t = {start:.2f}..{end:.2f} s to {label} '
                         f'{np.round(target, 4).tolist()} rad')
        lines.append('  range per joint: ' + ', '.join(
            f'{name} [{lo:.4f}, {hi:.4f}]' for name, lo, hi in zip(names, low, high)) + ' rad')
        return '\n'.join(lines)


def plan_verification(home: ArrayLike, protocol: VerificationProtocol | None = None,
                      limits: JointLimits | None = None) -> VerificationPlan:
    """
    Plan the verification motion about ``home`` within the limits.

    A joint whose limit is closer than the amplitude on one side goes to the other side, or
    shrinks to ``LIMIT_ROOM`` of the room there is; moves are stretched until every joint's
    peak velocity and acceleration fit.

    Raises
    ------
    PlanningError
        Bad protocol, home outside the limits, or the plan still leaves a limit.

    """
    protocol = VerificationProtocol() if protocol is None else protocol
    if not isinstance(protocol, VerificationProtocol):
        raise PlanningError(f'protocol: expected VerificationProtocol, '
                            f'got {type(protocol).__name__}')
    home_q = np.asarray(home, dtype=float).reshape(-1)
    if home_q.size == 0 or not np.all(np.isfinite(home_q)):
        raise PlanningError(f'home: expected finite positions, got {home_q.tolist()}')
    n = home_q.size
    if limits is not None and limits.dof != n:
        raise ShapeError(f'limits: expected {n} joints, got {limits.dof}')
    up = np.full(n, protocol.amplitude_rad)
    down = np.full(n, protocol.amplitude_rad)
    if limits is not None:
        if np.any(home_q < limits.lower - LIMIT_TOLERANCE) or \
                np.any(home_q > limits.upper + LIMIT_TOLERANCE):
            raise PlanningError(f'home {home_q.tolist()} is outside the position limits')
        up = np.minimum(up, LIMIT_ROOM * np.maximum(limits.upper - home_q, 0.0))
        down = np.minimum(down, LIMIT_ROOM * np.maximum(home_q - limits.lower, 0.0))
    signs = sign_pattern(protocol.moves, n, protocol.seed)
    offsets = np.empty_like(signs)
    for k in range(signs.shape[0]):
        for j in range(n):
            wanted, other = (up[j], down[j]) if signs[k, j] > 0 else (down[j], up[j])
            if wanted >= protocol.amplitude_rad - 1e-12 or wanted >= other:
                offsets[k, j] = signs[k, j] * wanted
            else:
                offsets[k, j] = -signs[k, j] * other
    poses = home_q + offsets
    targets = [home_q] + list(poses) + [home_q]
    durations = []
    for a, b in zip(targets[:-1], targets[1:]):
        duration = protocol.move_s
        if limits is not None:
            distance = np.abs(b - a)
            with np.errstate(divide='ignore', invalid='ignore'):
                duration = max(duration,
                               float(np.max(PEAK_RATE * distance / limits.max_velocity)),
                               float(np.max(np.sqrt(PEAK_ACCELERATION * distance
                                                    / limits.max_acceleration))))
        durations.append(duration)
    plan = VerificationPlan(home_q, poses, protocol, durations)
    if limits is not None:
        plan.check_limits(limits)
    return plan
