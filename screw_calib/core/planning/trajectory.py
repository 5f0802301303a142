"""
Calibration motion plans: repeated single-joint rest-to-rest arcs about the home pose.

The plan is the commander's library (numpy only). One joint moves at a time; every other joint
stays at home. Each joint's window is::

    settle | arc | rest | arc | rest | ... | arc | settle

and one arc is ``home -> home + direction * sweep`` (half a period) ``-> hold ->`` back to home
(half a period). Both one-way moves are smooth rest-to-rest profiles: position, velocity and
acceleration are continuous, and velocity and acceleration are zero at both ends, so the arcs
start and end at rest (an arc that starts at full speed leaves filter transients in the
identification that cost millimetres).

Profiles (``s(tau)`` on ``tau in [0, 1]``, from 0 to 1):

- ``'minimum_jerk'``: ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``; peak ``s' = 1.875``, peak
  ``|s''| = 10 / sqrt(3)``.
- ``'trapezoid'``: acceleration ``A sin^2(pi tau / b)`` for ``tau < b`` (``b`` =
  ``ArcProtocol.blend_fraction``), a constant-velocity cruise, and the mirrored deceleration;
  ``A = 2 / (b (1 - b))``, peak ``s' = 1 / (1 - b)``, peak ``|s''| = A``. The cruise phase makes
  ``qddot`` not an affine function of ``q - home``, which separates the tangential acceleration
  term from gravity.

Sampling is exact (analytic) and vectorised over times.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import PlanningError, ShapeError
from screw_calib.core.kinematics import FloatArray

PROFILES = ('minimum_jerk', 'trapezoid')
DEG = math.pi / 180.0
#: Positions are compared with limits with this slack [rad] (rounding of degree conversions).
LIMIT_TOLERANCE = 1e-9


def _profile(kind: str, blend: float,
             tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """
    Normalised rest-to-rest profile ``s``, ``ds/dtau``, ``d2s/dtau2`` at ``tau`` in [0, 1].

    Parameters
    ----------
    kind : str
        One of ``PROFILES``.
    blend : float
        Acceleration fraction of the trapezoid (ignored for minimum jerk).
    tau : numpy.ndarray, shape (N,)
        Normalised times; clipped to [0, 1].

    Returns
    -------
    s, ds, dds : numpy.ndarray, shape (N,)
        Position (0 to 1), first and second derivative with respect to ``tau``.

    """
    tau = np.clip(tau, 0.0, 1.0)
    if kind == 'minimum_jerk':
        t2 = tau * tau
        t3 = t2 * tau
        s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
        ds = 30.0 * t2 * (1.0 - tau) ** 2
        dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2)
        return s, ds, dds
    b = blend
    gain = 2.0 / (b * (1.0 - b))
    cruise_velocity = gain * b / 2.0
    omega = math.pi / b
    # Acceleration phase on u in [0, b] (used for both ends by symmetry).
    mirrored = tau > 0.5
    u = np.where(mirrored, 1.0 - tau, tau)
    in_blend = u < b
    ub = np.minimum(u, b)
    s_b = gain * (ub * ub / 4.0 + (np.cos(2.0 * omega * ub) - 1.0) / (8.0 * omega * omega))
    ds_b = gain * (ub / 2.0 - np.sin(2.0 * omega * ub) / (4.0 * omega))
    dds_b = gain * np.sin(omega * ub) ** 2
    s_end = gain * b * b / 4.0
    s_u = np.where(in_blend, s_b, s_end + cruise_velocity * (u - b))
    ds_u = np.where(in_blend, ds_b, cruise_velocity)
    dds_u = np.where(in_blend, dds_b, 0.0)
    s = np.where(mirrored, 1.0 - s_u, s_u)
    ds = ds_u
    dds = np.where(mirrored, -dds_u, dds_u)
    return s, ds, dds


def _profile_peaks(kind: str, blend: float) -> tuple[float, float]:
    """Peak ``|ds/dtau|`` and ``|d2s/dtau2|`` of a normalised profile."""
    if kind == 'minimum_jerk':
        return 1.875, 10.0 / math.sqrt(3.0)
    return 1.0 / (1.0 - blend), 2.0 / (blend * (1.0 - blend))


def _check_positive(name: str, value: float, allow_zero: bool = False) -> None:
    """Raise ``PlanningError`` unless ``value`` is a finite positive (or non-negative) number."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        expected = 'a finite number >= 0' if allow_zero else 'a finite number > 0'
        raise PlanningError(f'ArcProtocol.{name}: expected {expected}, got {value!r}')


@dataclass(frozen=True)
class ArcProtocol:
    """
    How each joint is exercised: repeated out-and-back arcs at one or more speeds.

    Attributes
    ----------
    sweep_rad : float
        Arc amplitude [rad] (default 15 deg), > 0.
    repeats : int
        Arcs per period value, >= 1.
    periods_s : tuple of float
        One-way-and-back durations [s] excluding the hold; ``repeats`` arcs are run at each, in
        this order. Two or more speeds let the identifier separate dynamics from gravity.
    rest_s : float
        Rest at home between consecutive arcs [s].
    hold_s : float
        Hold at the arc's extreme [s].
    settle_s : float
        Rest at home before the first and after the last arc of each joint [s].
    alternate : bool
        True: arcs alternate ``+sweep``, ``-sweep``, ... (per joint); False: all ``+sweep``.
    profile : str
        ``'minimum_jerk'`` or ``'trapezoid'``.
    blend_fraction : float
        Trapezoid only: fraction of each one-way move spent accelerating (and the same
        decelerating), in (0, 0.5]; 0.5 leaves no cruise phase.

    """

    sweep_rad: float = 15.0 * DEG
    repeats: int = 6
    periods_s: tuple[float, ...] = (1.0, 2.5)
    rest_s: float = 0.5
    hold_s: float = 0.2
    settle_s: float = 1.0
    alternate: bool = True
    profile: str = 'minimum_jerk'
    blend_fraction: float = 0.25

    def __post_init__(self) -> None:
        """Validate every field; raise ``PlanningError`` naming the field."""
        _check_positive('sweep_rad', self.sweep_rad)
        if self.sweep_rad > math.pi:
            raise PlanningError(
                f'ArcProtocol.sweep_rad: expected at most pi rad, got {self.sweep_rad!r}')
        if isinstance(self.repeats, bool) or not isinstance(self.repeats, (int, np.integer)) \
                or self.repeats < 1:
            raise PlanningError(
                f'ArcProtocol.repeats: expected an integer >= 1, got {self.repeats!r}')
        try:
            periods = tuple(float(p) for p in self.periods_s)
        except (TypeError, ValueError) as err:
            raise PlanningError(
                f'ArcProtocol.periods_s: expected a sequence of numbers, '
                f'got {self.periods_s!r}') from err
        if not periods:
            raise PlanningError('ArcProtocol.periods_s: expected at least one period, got none')
        for period in periods:
            if not (math.isfinite(period) and period > 0.0):
                raise PlanningError(
                    f'ArcProtocol.periods_s: expected finite periods > 0, got {periods}')
        _check_positive('rest_s', self.rest_s, allow_zero=True)
        _check_positive('hold_s', self.hold_s, allow_zero=True)
        _check_positive('settle_s', self.settle_s, allow_zero=True)
        if not isinstance(self.alternate, (bool, np.bool_)):
            raise PlanningError(
                f'ArcProtocol.alternate: expected a bool, got {self.alternate!r}')
        if self.profile not in PROFILES:
            raise PlanningError(
                f'ArcProtocol.profile: expected one of {PROFILES}, got {self.profile!r}')
        blend = self.blend_fraction
        if not (isinstance(blend, (int, float)) and math.isfinite(blend)
                and 0.0 < blend <= 0.5):
            raise PlanningError(
                f'ArcProtocol.blend_fraction: expected a number in (0, 0.5], got {blend!r}')
        object.__setattr__(self, 'periods_s', periods)
        object.__setattr__(self, 'repeats', int(self.repeats))
        object.__setattr__(self, 'sweep_rad', float(self.sweep_rad))

    @property
    def arcs_per_joint(self) -> int:
        """Return the number of arcs each moved joint performs."""
        return self.repeats * len(self.periods_s)

    def joint_duration_s(self) -> float:
        """Length of one joint's window [s]: settles, arcs, holds and rests."""
        motion = sum(self.repeats * (p + self.hold_s) for p in self.periods_s)
        return 2.0 * self.settle_s + motion + (self.arcs_per_joint - 1) * self.rest_s


@dataclass(frozen=True)
class JointLimits:
    """
    Joint limits checked before any motion is commanded.

    Attributes
    ----------
    lower, upper : numpy.ndarray, shape (n,)
        Position limits [rad]; ``-inf``/``inf`` allowed.
    max_velocity : numpy.ndarray, shape (n,)
        Speed limits [rad/s], > 0; ``inf`` allowed.
    max_acceleration : numpy.ndarray, shape (n,)
        Acceleration limits [rad/s^2], > 0; ``inf`` allowed.

    """

    lower: FloatArray
    upper: FloatArray
    max_velocity: FloatArray
    max_acceleration: FloatArray

    def __post_init__(self) -> None:
        """Convert to float arrays of one common shape (n,) and validate."""
        arrays = {}
        for label in ('lower', 'upper', 'max_velocity', 'max_acceleration'):
            try:
                value = np.array(getattr(self, label), dtype=np.float64)
            except (TypeError, ValueError) as err:
                raise ShapeError(f'JointLimits.{label}: expected numbers, '
                                 f'got {getattr(self, label)!r}') from err
            if value.ndim != 1 or value.size == 0:
                raise ShapeError(f'JointLimits.{label}: expected shape (n,), got {value.shape}')
            if np.isnan(value).any():
                raise PlanningError(f'JointLimits.{label}: expected numbers, got NaN in '
                                    f'{value.tolist()}')
            arrays[label] = value
        n = arrays['lower'].size
        for label, value in arrays.items():
            if value.shape != (n,):
                raise ShapeError(f'JointLimits.{label}: expected shape ({n},) like lower, '
                                 f'got {value.shape}')
        bad = np.flatnonzero(arrays['lower'] > arrays['upper'])
        if bad.size:
            i = int(bad[0])
            raise PlanningError(f'JointLimits joint {i}: expected lower <= upper, got '
                                f'{arrays["lower"][i]} > {arrays["upper"][i]}')
        for label in ('max_velocity', 'max_acceleration'):
            bad = np.flatnonzero(~(arrays[label] > 0.0))
            if bad.size:
                i = int(bad[0])
                raise PlanningError(f'JointLimits.{label} joint {i}: expected > 0, '
                                    f'got {arrays[label][i]}')
        for label, value in arrays.items():
            value.setflags(write=False)
            object.__setattr__(self, label, value)

    @property
    def dof(self) -> int:
        """Return the number of joints."""
        return int(self.lower.size)

    @classmethod
    def from_model(cls, model: object, max_velocity: ArrayLike = np.inf,
                   max_acceleration: ArrayLike = np.inf) -> 'JointLimits':
        """
        Position limits of an ``ArmModel`` (``model.lower``, ``model.upper``) with rate limits.

        Parameters
        ----------
        model : ArmModel
            Anything with ``lower`` and ``upper`` arrays of shape (n,) [rad].
        max_velocity, max_acceleration : float or array_like, shape (n,)
            [rad/s], [rad/s^2]; scalars apply to every joint.

        """
        lower = np.asarray(model.lower, dtype=np.float64)
        n = lower.size
        return cls(lower, np.asarray(model.upper, dtype=np.float64),
                   np.broadcast_to(np.asarray(max_velocity, dtype=np.float64), (n,)),
                   np.broadcast_to(np.asarray(max_acceleration, dtype=np.float64), (n,)))

    @classmethod
    def unlimited(cls, n: int) -> 'JointLimits':
        """Limits that accept any motion of ``n`` joints."""
        inf = np.full(n, np.inf)
        return cls(-inf, inf, inf, inf)


@dataclass(frozen=True)
class Arc:
    """
    One out-and-back arc of one joint.

    Attributes
    ----------
    joint_index : int
        Index of the moving joint (chain order).
    start_s, end_s : float
        Motion start (leaving home) and end (back at home) [s from plan start].
    direction : int
        +1 or -1: sign of the excursion.
    period_s : float
        Out-and-back duration excluding the hold [s].
    sweep_rad : float
        Amplitude [rad].
    hold_s : float
        Hold at the extreme [s].

    """

    joint_index: int
    start_s: float
    end_s: float
    direction: int
    period_s: float
    sweep_rad: float
    hold_s: float

    @property
    def peak_time_s(self) -> float:
        """Time the arc reaches its extreme [s]."""
        return self.start_s + 0.5 * self.period_s


def waypoint_times(duration_s: float, rate_hz: float) -> FloatArray:
    """
    Return uniformly spaced point times ``0, 1/rate, ...``, ending exactly at ``duration_s``.

    Parameters
    ----------
    duration_s : float
        Length of the motion [s].
    rate_hz : float
        Point rate [Hz], > 0.

    Returns
    -------
    numpy.ndarray, shape (K,)
        ``time_from_start`` of each point [s].

    Raises
    ------
    PlanningError
        If ``rate_hz`` is not a finite number > 0.

    """
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) \
            or not math.isfinite(rate_hz) or rate_hz <= 0.0:
        raise PlanningError(f'rate_hz: expected a finite number > 0, got {rate_hz!r}')
    count = int(math.floor(duration_s * rate_hz + 1e-9))
    times = np.arange(count + 1) / float(rate_hz)
    if duration_s - times[-1] > 1e-9:
        times = np.append(times, duration_s)
    else:
        times[-1] = duration_s
    return times


class CalibrationPlan:
    """
    A planned calibration motion: home pose, joint windows and arcs, exact sampling.

    Attributes
    ----------
    home : numpy.ndarray, shape (n,)
        Home positions [rad]; every joint not in motion stays here.
    joint_order : tuple of int
        Indices of the moved joints, in order.
    duration_s : float
        Total plan length [s]; t = 0 and t = duration_s are at rest at home.
    joint_windows : tuple of (int, float, float)
        ``(joint_index, start_s, end_s)`` per moved joint; windows tile ``[0, duration_s]`` and
        include the settle phases.
    arcs : tuple of Arc
        Every arc in time order.
    protocol : ArcProtocol
        The protocol the plan was built from.
    joint_names : tuple of str or None
        Joint names (chain order) used in error messages, if given.

    """

    def __init__(self, home: ArrayLike, protocol: ArcProtocol, joint_order: Sequence[int],
                 joint_names: Sequence[str] | None = None) -> None:
        """Lay out the arcs of ``joint_order`` back to back (use ``plan_calibration``)."""
        home = np.array(home, dtype=np.float64)
        if home.ndim != 1 or home.size == 0:
            raise ShapeError(f'home: expected shape (n,), got {home.shape}')
        if not np.all(np.isfinite(home)):
            raise PlanningError(f'home: expected finite positions, got {home.tolist()}')
        n = home.size
        order = tuple(int(j) for j in joint_order)
        if not order:
            raise PlanningError('joints: expected at least one joint index, got none')
        for j in order:
            if not 0 <= j < n:
                raise PlanningError(f'joints: expected indices in [0, {n}), got {list(order)}')
        if len(set(order)) != len(order):
            raise PlanningError(f'joints: expected unique indices, got {list(order)}')
        if joint_names is not None:
            joint_names = tuple(str(name) for name in joint_names)
            if len(joint_names) != n:
                raise ShapeError(f'joint_names: expected {n} names, got {len(joint_names)}')
        home.setflags(write=False)
        self.home = home
        self.protocol = protocol
        self.joint_order = order
        self.joint_names = joint_names
        arcs: list[Arc] = []
        windows = []
        t = 0.0
        for j in order:
            window_start = t
            t += protocol.settle_s
            k = 0
            for period in protocol.periods_s:
                for _ in range(protocol.repeats):
                    if k:
                        t += protocol.rest_s
                    direction = -1 if (protocol.alternate and k % 2) else 1
                    end = t + period + protocol.hold_s
                    arcs.append(Arc(j, t, end, direction, period, protocol.sweep_rad,
                                    protocol.hold_s))
                    t = end
                    k += 1
            t += protocol.settle_s
            windows.append((j, window_start, t))
        self.arcs = tuple(arcs)
        self.joint_windows = tuple(windows)
        self.duration_s = t
        self._start = np.array([a.start_s for a in arcs])
        self._end = np.array([a.end_s for a in arcs])
        self._joint = np.array([a.joint_index for a in arcs], dtype=np.intp)
        self._amplitude = np.array([a.direction * a.sweep_rad for a in arcs])
        self._half = np.array([0.5 * a.period_s for a in arcs])

    @property
    def dof(self) -> int:
        """Return the number of joints of the arm (moved or not)."""
        return int(self.home.size)

    def _joint_label(self, j: int) -> str:
        """Return a ``"joint 2 ('elbow')"``-style label for messages."""
        if self.joint_names is None:
            return f'joint {j}'
        return f'joint {j} ({self.joint_names[j]!r})'

    def sample(self, times_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """
        Exact positions, velocities and accelerations of the plan.

        Parameters
        ----------
        times_s : array_like, shape (N,)
            Times [s] from plan start, any order; outside ``[0, duration_s]`` the arm rests
            at home.

        Returns
        -------
        positions : numpy.ndarray, shape (N, n)
            [rad].
        velocities : numpy.ndarray, shape (N, n)
            [rad/s].
        accelerations : numpy.ndarray, shape (N, n)
            [rad/s^2].

        """
        t = np.asarray(times_s, dtype=np.float64)
        if t.ndim != 1:
            raise ShapeError(f'times_s: expected shape (N,), got {t.shape}')
        if not np.all(np.isfinite(t)):
            raise PlanningError('times_s: expected finite times, got NaN/Inf')
        count = t.size
        positions = np.broadcast_to(self.home, (count, self.dof)).copy()
        velocities = np.zeros((count, self.dof))
        accelerations = np.zeros((count, self.dof))
        index = np.searchsorted(self._start, t, side='right') - 1
        inside = index >= 0
        inside[inside] &= t[inside] < self._end[index[inside]]
        rows = np.flatnonzero(inside)
        if rows.size == 0:
            return positions, velocities, accelerations
        arc = index[rows]
        local = t[rows] - self._start[arc]
        half = self._half[arc]
        hold = self.protocol.hold_s
        back = local > half + hold
        # Outbound: s(local / half); hold: 1; inbound: 1 - s((local - half - hold) / half).
        tau = np.where(back, (local - half - hold) / half, local / half)
        s, ds, dds = _profile(self.protocol.profile, self.protocol.blend_fraction, tau)
        sign = np.where(back, -1.0, 1.0)
        s = np.where(back, 1.0 - s, s)
        amplitude = self._amplitude[arc]
        column = self._joint[arc]
        positions[rows, column] += amplitude * s
        velocities[rows, column] = sign * amplitude * ds / half
        accelerations[rows, column] = sign * amplitude * dds / (half * half)
        return positions, velocities, accelerations

    def peak_velocity(self) -> FloatArray:
        """Largest planned ``|velocity|`` per joint [rad/s], shape (n,) (0 for unmoved joints)."""
        peak_ds, _ = _profile_peaks(self.protocol.profile, self.protocol.blend_fraction)
        result = np.zeros(self.dof)
        for arc in self.arcs:
            value = arc.sweep_rad * peak_ds / (0.5 * arc.period_s)
            result[arc.joint_index] = max(result[arc.joint_index], value)
        return result

    def peak_acceleration(self) -> FloatArray:
        """Largest planned ``|acceleration|`` per joint [rad/s^2], shape (n,)."""
        _, peak_dds = _profile_peaks(self.protocol.profile, self.protocol.blend_fraction)
        result = np.zeros(self.dof)
        for arc in self.arcs:
            value = arc.sweep_rad * peak_dds / (0.5 * arc.period_s) ** 2
            result[arc.joint_index] = max(result[arc.joint_index], value)
        return result

    def position_range(self) -> tuple[FloatArray, FloatArray]:
        """Lowest and highest planned position per joint [rad], each shape (n,)."""
        low = self.home.copy()
        high = self.home.copy()
        for arc in self.arcs:
            extreme = self.home[arc.joint_index] + arc.direction * arc.sweep_rad
            low[arc.joint_index] = min(low[arc.joint_index], extreme)
            high[arc.joint_index] = max(high[arc.joint_index], extreme)
        return low, high

    def check_limits(self, limits: JointLimits) -> None:
        """
        Raise ``PlanningError`` if any planned position, speed or acceleration breaks a limit.

        Call before commanding any motion.

        Parameters
        ----------
        limits : JointLimits
            Limits of all ``n`` joints.

        Raises
        ------
        PlanningError
            Naming the joint, the quantity, the planned value and the limit.
        ShapeError
            If ``limits`` is for a different number of joints.

        """
        if not isinstance(limits, JointLimits):
            raise PlanningError(
                f'limits: expected JointLimits, got {type(limits).__name__}')
        if limits.dof != self.dof:
            raise ShapeError(f'limits: expected {self.dof} joints, got {limits.dof}')
        low, high = self.position_range()
        velocity = self.peak_velocity()
        acceleration = self.peak_acceleration()
        for j in range(self.dof):
            label = self._joint_label(j)
            if low[j] < limits.lower[j] - LIMIT_TOLERANCE:
                raise PlanningError(
                    f'{label} position: planned minimum {low[j]:.6g} rad is below the lower '
                    f'limit {limits.lower[j]:.6g} rad')
            if high[j] > limits.upper[j] + LIMIT_TOLERANCE:
                raise PlanningError(
                    f'{label} position: planned maximum {high[j]:.6g} rad is above the upper '
                    f'limit {limits.upper[j]:.6g} rad')
            if velocity[j] > limits.max_velocity[j]:
                raise PlanningError(
                    f'{label} velocity: planned peak {velocity[j]:.6g} rad/s exceeds the limit '
                    f'{limits.max_velocity[j]:.6g} rad/s')
            if acceleration[j] > limits.max_acceleration[j]:
                raise PlanningError(
                    f'{label} acceleration: planned peak {acceleration[j]:.6g} rad/s^2 exceeds '
                    f'the limit {limits.max_acceleration[j]:.6g} rad/s^2')

    def waypoints(self, rate_hz: float) -> tuple[FloatArray, FloatArray, FloatArray,
                                                 FloatArray]:
        """
        Uniformly spaced trajectory points for a ``trajectory_msgs/JointTrajectory``.

        Parameters
        ----------
        rate_hz : float
            Point rate [Hz], > 0.

        Returns
        -------
        times_s : numpy.ndarray, shape (K,)
            ``time_from_start`` of each point [s]: ``0, 1/rate, ...`` and always ending exactly
            at ``duration_s`` (the first point is the home pose at t = 0).
        positions, velocities, accelerations : numpy.ndarray, shape (K, n)
            Exact plan values at those times.

        """
        times = waypoint_times(self.duration_s, rate_hz)
        positions, velocities, accelerations = self.sample(times)
        return times, positions, velocities, accelerations

    def moving_joint(self, times_s: ArrayLike) -> np.ndarray:
        """
        Index of the joint whose window contains each time (-1 outside the plan).

        Parameters
        ----------
        times_s : array_like, shape (N,)
            Times [s].

        Returns
        -------
        numpy.ndarray of int, shape (N,)

        """
        t = np.asarray(times_s, dtype=np.float64)
        starts = np.array([w[1] for w in self.joint_windows])
        ends = np.array([w[2] for w in self.joint_windows])
        joints = np.array([w[0] for w in self.joint_windows], dtype=np.intp)
        index = np.searchsorted(starts, t, side='right') - 1
        valid = (index >= 0) & (t <= ends[np.clip(index, 0, None)])
        return np.where(valid, joints[np.clip(index, 0, None)], -1)

    def __repr__(self) -> str:
        """Short summary."""
        return (f'CalibrationPlan(joints={list(self.joint_order)}, arcs={len(self.arcs)}, '
                f'duration_s={self.duration_s:.3f}, profile={self.protocol.profile!r})')


def plan_calibration(home: ArrayLike, protocol: ArcProtocol | None = None,
                     joints: Sequence[int] | None = None, limits: JointLimits | None = None,
                     joint_names: Sequence[str] | None = None) -> CalibrationPlan:
    """
    Plan the calibration motion: each joint in turn runs the protocol's arcs about home.

    Parameters
    ----------
    home : array_like, shape (n,)
        Home positions [rad].
    protocol : ArcProtocol, optional
        Arc protocol (default ``ArcProtocol()``).
    joints : sequence of int, optional
        Joint indices to move, in order (default all, base first).
    limits : JointLimits, optional
        When given, the plan is checked against them (``CalibrationPlan.check_limits``).
    joint_names : sequence of str, optional
        Names used in error messages.

    Returns
    -------
    CalibrationPlan

    Raises
    ------
    PlanningError
        Bad protocol or joint indices, or a limit violation.

    """
    protocol = ArcProtocol() if protocol is None else protocol
    if not isinstance(protocol, ArcProtocol):
        raise PlanningError(f'protocol: expected ArcProtocol, got {type(protocol).__name__}')
    home_array = np.asarray(home, dtype=np.float64)
    order = tuple(range(home_array.size)) if joints is None else tuple(joints)
    plan = CalibrationPlan(home_array, protocol, order, joint_names=joint_names)
    if limits is not None:
        plan.check_limits(limits)
    return plan
