"""
The IMU intrinsics pass: the arm holds the IMU still in well-spread orientations.

A multi-position calibration needs gravity seen from many directions in the IMU frame (the
accelerometer's scale, cross-axis and bias from the gravity magnitude at every hold) and large
rotations between the holds (the gyro's matrix from the integrated rate against the rotation
the gravity directions and the encoders report). The plan::

    hold home | move | hold | move | hold | ... | one large single-joint rotation | hold | home

Orientations are chosen greedily (D-optimal for the accelerometer model: per hold the row
``[d_x^2, d_y^2, d_z^2, 2 d_x d_y, 2 d_x d_z, 2 d_y d_z, d_x, d_y, d_z]`` of the gravity
direction ``d``) from a grid over the distal (wrist) joints; more proximal joints join the grid
only when the wrist alone cannot reach ``MIN_SPREAD``. Every move is a minimum-jerk rest-to-rest
profile of all its joints at once, as slow as the limits and the pass speed caps ask.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import PlanningError, ShapeError
from screw_calib.core.kinematics import ArmModel, FloatArray, tip_pose_from_joints
from screw_calib.core.planning.trajectory import (
    _profile, _profile_peaks, JointLimits, LIMIT_TOLERANCE)

#: Default number of held orientations (home included; the rotation's end hold comes extra).
DEFAULT_ORIENTATIONS = 14
#: Fewest held orientations a pass may have: the accelerometer model has 9 unknowns.
MIN_ORIENTATIONS = 10
#: Smallest acceptable spread (``orientation_spread``; isotropic directions give 1/sqrt(3)).
MIN_SPREAD = 0.25
#: Pass speed caps [rad/s], [rad/s^2] (the joint limits apply too, whichever is lower).
PASS_MAX_VELOCITY = 2.0
PASS_MAX_ACCELERATION = 5.0
#: Distance kept from the position limits [rad] (the servo's tracking overshoot).
POSITION_MARGIN_RAD = 0.03
#: Shortest move [s] (the joints' controllers follow a gentle profile best).
MIN_MOVE_S = 0.8
#: Grid values per joint of the orientation search.
GRID_VALUES = 9
#: Most candidate poses of one search (fewer grid values per joint as joints join): planning
#: stays well under a second.
MAX_CANDIDATES = 5000
#: Joints of the first search (the wrist); more join one at a time.
WRIST_JOINTS = 3
#: Guessed wrist when no model is given: the last three joints about IMU z, y and x, gravity -z.
GUESSED_WRIST_AXES = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def orientation_spread(directions: ArrayLike) -> float:
    """
    Smallest singular value of the stacked unit gravity directions over ``sqrt(K)``.

    Parameters
    ----------
    directions : array_like, shape (K, 3)
        Gravity directions in the IMU frame (any length; normalised here).

    Returns
    -------
    float
        0 when all directions lie in a plane (or there are fewer than 3);
        ``1/sqrt(3) = 0.577`` for isotropic ones.

    """
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3 or d.shape[0] == 0:
        raise ShapeError(f'directions: expected shape (K, 3), got {d.shape}')
    if d.shape[0] < 3:
        return 0.0
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    return float(np.linalg.svd(d, compute_uv=False)[-1] / math.sqrt(d.shape[0]))


def _accel_rows(d: FloatArray) -> FloatArray:
    """Linearised gravity-magnitude rows of the accelerometer model, shape (K, 9)."""
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    return np.stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z, x, y, z], axis=1)


@dataclass(frozen=True)
class PassSegment:
    """One piece of the pass: a move from ``start`` to ``end`` pose (equal for a hold)."""

    start_s: float
    end_s: float
    start: FloatArray
    end: FloatArray
    kind: str


class ImuPassPlan:
    """
    A planned IMU pass: holds in spread orientations and one large rotation, exact sampling.

    Attributes
    ----------
    home : numpy.ndarray, shape (n,)
        Start and end pose [rad].
    poses : numpy.ndarray, shape (K, n)
        Held poses in time order (home first, the rotation's end last).
    gravity_directions : numpy.ndarray, shape (K, 3)
        Unit gravity direction in the IMU frame at each hold (from the model or the guess).
    spread : float
        ``orientation_spread(gravity_directions)``.
    rotation_joint : int
        Joint of the large single-joint rotation.
    rotation_rad : float
        Its signed angle [rad].
    segments : tuple of PassSegment
        Holds and moves in time order, tiling ``[0, duration_s]``.
    notes : tuple of str
        What the limits reduced (fewer orientations, a smaller rotation, a guessed model).

    """

    def __init__(self, home: FloatArray, poses: FloatArray, directions: FloatArray,
                 rotation_joint: int, hold_s: float, max_velocity: FloatArray,
                 max_acceleration: FloatArray, notes: Sequence[str] = (),
                 joint_names: Sequence[str] | None = None) -> None:
        """Lay out holds and moves (use ``plan_imu_pass``)."""
        self.home = np.array(home, dtype=np.float64)
        self.home.setflags(write=False)
        self.poses = np.array(poses, dtype=np.float64)
        self.gravity_directions = np.array(directions, dtype=np.float64)
        self.spread = orientation_spread(directions)
        self.rotation_joint = int(rotation_joint)
        self.rotation_rad = float(poses[-1, rotation_joint] - poses[-2, rotation_joint])
        self.hold_s = float(hold_s)
        self.notes = tuple(notes)
        self.joint_names = None if joint_names is None else tuple(joint_names)
        segments: list[PassSegment] = []
        t = 0.0
        previous = self.home
        for index, pose in enumerate(list(self.poses) + [self.home]):
            if index:
                length = move_duration(previous, pose, max_velocity, max_acceleration)
                kind = 'rotation' if index == len(self.poses) - 1 else 'move'
                segments.append(PassSegment(t, t + length, previous, pose, kind))
                t += length
            segments.append(PassSegment(t, t + self.hold_s, pose, pose, 'hold'))
            t += self.hold_s
            previous = pose
        self.segments = tuple(segments)
        self.duration_s = t
        self._starts = np.array([s.start_s for s in segments])

    @property
    def dof(self) -> int:
        """Return the number of joints."""
        return int(self.home.size)

    @property
    def orientations(self) -> int:
        """Count the held orientations, home and the end of the rotation included."""
        return int(self.poses.shape[0])

    def sample(self, times_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """
        Exact positions, velocities and accelerations, each shape (N, n) (home outside).

        Parameters
        ----------
        times_s : array_like, shape (N,)
            Times [s] from the pass start.

        """
        t = np.asarray(times_s, dtype=np.float64)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise PlanningError(f'times_s: expected finite times of shape (N,), got {t.shape}')
        positions = np.broadcast_to(self.home, (t.size, self.dof)).copy()
        velocities = np.zeros_like(positions)
        accelerations = np.zeros_like(positions)
        index = np.clip(np.searchsorted(self._starts, t, side='right') - 1, 0, None)
        inside = (t >= 0.0) & (t < self.duration_s)
        for k in np.unique(index[inside]):
            seg = self.segments[int(k)]
            rows = np.flatnonzero(inside & (index == k))
            length = seg.end_s - seg.start_s
            s, ds, dds = _profile('minimum_jerk', 0.5, (t[rows] - seg.start_s) / length)
            delta = seg.end - seg.start
            positions[rows] = seg.start + s[:, None] * delta
            velocities[rows] = ds[:, None] * delta / length
            accelerations[rows] = dds[:, None] * delta / (length * length)
        return positions, velocities, accelerations

    def peak_velocity(self) -> FloatArray:
        """Largest planned ``|velocity|`` per joint [rad/s], shape (n,)."""
        peak_ds, _ = _profile_peaks('minimum_jerk', 0.5)
        return np.max([np.abs(s.end - s.start) * peak_ds / (s.end_s - s.start_s)
                       for s in self.segments], axis=0)

    def peak_acceleration(self) -> FloatArray:
        """Largest planned ``|acceleration|`` per joint [rad/s^2], shape (n,)."""
        _, peak_dds = _profile_peaks('minimum_jerk', 0.5)
        return np.max([np.abs(s.end - s.start) * peak_dds / (s.end_s - s.start_s) ** 2
                       for s in self.segments], axis=0)

    def position_range(self) -> tuple[FloatArray, FloatArray]:
        """Lowest and highest planned position per joint [rad], each shape (n,)."""
        return self.poses.min(axis=0), self.poses.max(axis=0)

    def check_limits(self, limits: JointLimits) -> None:
        """Raise ``PlanningError`` naming the joint if a position or rate breaks a limit."""
        if limits.dof != self.dof:
            raise ShapeError(f'limits: expected {self.dof} joints, got {limits.dof}')
        low, high = self.position_range()
        checks = (('minimum position', low, limits.lower, -1.0, 'rad'),
                  ('maximum position', high, limits.upper, 1.0, 'rad'),
                  ('peak velocity', self.peak_velocity(), limits.max_velocity, 1.0, 'rad/s'),
                  ('peak acceleration', self.peak_acceleration(), limits.max_acceleration, 1.0,
                   'rad/s^2'))
        for label, planned, limit, sign, unit in checks:
            bad = np.flatnonzero(sign * (planned - limit) > LIMIT_TOLERANCE)
            if bad.size:
                j = int(bad[0])
                name = f' ({self.joint_names[j]!r})' if self.joint_names else ''
                raise PlanningError(f'IMU pass, joint {j}{name} {label}: planned '
                                    f'{planned[j]:.6g} {unit}, limit {limit[j]:.6g} {unit}')

    def describe(self) -> list[str]:
        """Lines for ``dry_run``: the holds, the rotation, the duration and the spread."""
        lines = [f'IMU pass: {self.orientations} held orientations of {self.hold_s:.1f} s, '
                 f'rotation of joint {self.rotation_joint} by '
                 f'{math.degrees(self.rotation_rad):.0f} deg, {self.duration_s:.1f} s, '
                 f'orientation spread {self.spread:.3f} (isotropic 0.577, minimum {MIN_SPREAD})']
        for k, (pose, d) in enumerate(zip(self.poses, self.gravity_directions)):
            moved = np.flatnonzero(np.abs(pose - self.home) > 1e-9)
            joints = ', '.join(f'{j}: {math.degrees(pose[j] - self.home[j]):+.0f}'
                               for j in moved) or 'home'
            lines.append(f'  hold {k:2d}: gravity in IMU ({d[0]:+.2f}, {d[1]:+.2f}, '
                         f'{d[2]:+.2f}), joints from home [deg] {joints}')
        lines.extend(f'  note: {note}' for note in self.notes)
        return lines

    def __repr__(self) -> str:
        """Short summary."""
        return (f'ImuPassPlan(orientations={self.orientations}, duration_s='
                f'{self.duration_s:.1f}, spread={self.spread:.3f})')


def move_duration(start: FloatArray, end: FloatArray, max_velocity: FloatArray,
                  max_acceleration: FloatArray) -> float:
    """Shortest minimum-jerk move [s] within the rate limits, at least ``MIN_MOVE_S``."""
    peak_ds, peak_dds = _profile_peaks('minimum_jerk', 0.5)
    delta = np.abs(np.asarray(end) - np.asarray(start))
    by_velocity = np.max(delta * peak_ds / max_velocity)
    by_acceleration = math.sqrt(float(np.max(delta * peak_dds / max_acceleration)))
    return max(MIN_MOVE_S, float(by_velocity), by_acceleration)


def _gravity_directions(model: ArmModel | None, gravity: FloatArray, home: FloatArray,
                        poses: FloatArray) -> FloatArray:
    """Return the unit gravity direction in the IMU frame at each pose, shape (K, 3)."""
    if model is None:
        rotations = np.broadcast_to(np.eye(3), (poses.shape[0], 3, 3)).copy()
        wrist = GUESSED_WRIST_AXES[:min(3, home.size)]
        for k, axis in enumerate(wrist):
            angle = poses[:, home.size - len(wrist) + k] - home[home.size - len(wrist) + k]
            c, s = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
            skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                             [-axis[1], axis[0], 0.0]])
            step = np.eye(3) + s * skew + (1.0 - c) * (skew @ skew)
            rotations = rotations @ step
    else:
        rotations = tip_pose_from_joints(model, poses).reshape(-1, 4, 4)[:, :3, :3]
    d = np.einsum('kji,j->ki', rotations, gravity)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _search(joints: Sequence[int], home: FloatArray, low: FloatArray, high: FloatArray,
            count: int, directions_of) -> tuple[FloatArray, FloatArray]:
    """Greedy D-optimal choice of ``count - 1`` poses after home; poses and directions."""
    values = max(3, min(GRID_VALUES, int(MAX_CANDIDATES ** (1.0 / max(len(joints), 1)))))
    axes = [np.linspace(low[j], high[j], values) for j in joints]
    grid = np.stack(np.meshgrid(*axes, indexing='ij'), axis=-1).reshape(-1, len(joints))
    candidates = np.broadcast_to(home, (grid.shape[0], home.size)).copy()
    candidates[:, list(joints)] = grid
    directions = directions_of(candidates)
    rows = _accel_rows(directions)
    chosen_poses = [home]
    chosen = [directions_of(home[None])[0]]
    info = 1e-6 * np.eye(9) + np.outer(_accel_rows(np.array(chosen))[0],
                                       _accel_rows(np.array(chosen))[0])
    for _ in range(count - 1):
        inverse = np.linalg.inv(info)
        # det(I + x^T M^-1 x) gain of adding each candidate; nearer poses win ties.
        gain = np.einsum('ki,ij,kj->k', rows, inverse, rows)
        travel = np.max(np.abs(candidates - chosen_poses[-1]), axis=1)
        best = int(np.argmax(gain - 1e-3 * travel))
        chosen_poses.append(candidates[best])
        chosen.append(directions[best])
        info += np.outer(rows[best], rows[best])
    return np.array(chosen_poses), np.array(chosen)


def _rotation_end(pose: FloatArray, low: FloatArray, high: FloatArray,
                  rotation_rad: float) -> tuple[int, FloatArray, str]:
    """Pick the large rotation from ``pose`` (most distal joint with the most room); its end."""
    best = None
    for j in reversed(range(pose.size)):
        up, down = high[j] - pose[j], pose[j] - low[j]
        room = max(up, down)
        if best is None or min(room, rotation_rad) > min(best[1], rotation_rad) + 1e-9:
            best = (j, room, 1.0 if up >= down else -1.0)
    joint, room, sign = best
    angle = min(rotation_rad, room)
    end = pose.copy()
    end[joint] += sign * angle
    note = '' if angle >= rotation_rad - 1e-9 else (
        f'large rotation limited to {math.degrees(angle):.0f} deg by the limits of joint {joint}')
    return joint, end, note


def plan_imu_pass(home: ArrayLike, limits: JointLimits | None = None,
                  model: ArmModel | None = None, gravity_reference: ArrayLike | None = None,
                  orientations: int = DEFAULT_ORIENTATIONS, hold_s: float = 1.2,
                  rotation_rad: float = math.pi, max_duration_s: float = 60.0,
                  joint_names: Sequence[str] | None = None) -> ImuPassPlan:
    """
    Plan an IMU pass within the joint limits.

    Parameters
    ----------
    home : array_like, shape (n,)
        Home pose [rad]; the pass starts and ends there.
    limits : JointLimits, optional
        Position and rate limits (default: home +- pi, the pass speed caps).
    model : ArmModel, optional
        Nominal or guessed chain (reference = IMU at home) for the gravity directions; without
        one, a spherical wrist about the IMU axes is assumed (a note says so).
    gravity_reference : array_like, shape (3,), optional
        Gravity in the reference frame (default ``-z``).
    orientations : int
        Held orientations, home included (the rotation's end hold comes extra).
    hold_s : float
        Hold at each orientation [s].
    rotation_rad : float
        Target of the large single-joint rotation [rad] (less where the limits stop it).
    max_duration_s : float
        Longest acceptable pass [s]: fewer orientations are planned to stay within it.
    joint_names : sequence of str, optional
        Names for messages.

    Returns
    -------
    ImuPassPlan

    Raises
    ------
    PlanningError
        When the limits allow no pass: fewer than ``MIN_ORIENTATIONS`` holds within
        ``max_duration_s``, or an orientation spread under ``MIN_SPREAD`` with every joint.

    """
    home = np.asarray(home, dtype=np.float64)
    n = home.size
    if home.ndim != 1 or n == 0 or not np.all(np.isfinite(home)):
        raise PlanningError(f'home: expected finite positions of shape (n,), got {home!r}')
    if not (isinstance(orientations, (int, np.integer)) and orientations >= MIN_ORIENTATIONS):
        raise PlanningError(f'orientations: expected an integer >= {MIN_ORIENTATIONS}, got '
                            f'{orientations!r}')
    if not (math.isfinite(hold_s) and hold_s > 0.0):
        raise PlanningError(f'hold_s: expected a number > 0, got {hold_s!r}')
    limits = JointLimits.unlimited(n) if limits is None else limits
    if limits.dof != n:
        raise ShapeError(f'limits: expected {n} joints like home, got {limits.dof}')
    gravity = np.array([0.0, 0.0, -9.80665]) if gravity_reference is None \
        else np.asarray(gravity_reference, dtype=np.float64)
    if gravity.shape != (3,) or not np.linalg.norm(gravity) > 0.0:
        raise PlanningError(f'gravity_reference: expected a non-zero 3-vector (the pass needs '
                            f'gravity), got {gravity_reference!r}')
    notes = [] if model is not None else [
        'no model: gravity directions from a guessed spherical wrist (IMU z, y, x axes)']
    low = np.minimum(np.maximum(limits.lower + POSITION_MARGIN_RAD, home - math.pi), home)
    high = np.maximum(np.minimum(limits.upper - POSITION_MARGIN_RAD, home + math.pi), home)
    velocity = np.minimum(limits.max_velocity, PASS_MAX_VELOCITY)
    acceleration = np.minimum(limits.max_acceleration, PASS_MAX_ACCELERATION)

    def directions_of(poses: FloatArray) -> FloatArray:
        return _gravity_directions(model, gravity, home, poses)

    joints: list[int] = list(range(max(0, n - WRIST_JOINTS), n))
    while True:
        movable = [j for j in joints if high[j] - low[j] > 1e-6]
        poses, directions = _search(movable, home, low, high, orientations, directions_of) \
            if movable else (home[None], directions_of(home[None]))
        if orientation_spread(directions) >= MIN_SPREAD or len(joints) == n:
            break
        joints.insert(0, joints[0] - 1)
    spread = orientation_spread(directions)
    if spread < MIN_SPREAD:
        raise PlanningError(f'IMU pass: the joint limits reach an orientation spread of only '
                            f'{spread:.3f} (needed {MIN_SPREAD}; gravity must be seen from '
                            f'well-spread directions): no pass, calibrate with the arcs alone')
    # Visit the poses in a short order (nearest next, home first).
    order, left = [0], list(range(1, poses.shape[0]))
    while left:
        last = poses[order[-1]]
        nearest = min(left, key=lambda k: float(np.max(np.abs(poses[k] - last))))
        order.append(nearest)
        left.remove(nearest)
    poses, directions = poses[order], directions[order]
    plan = None
    for count in range(orientations, MIN_ORIENTATIONS - 1, -1):
        joint, end, note = _rotation_end(poses[count - 1], low, high, rotation_rad)
        kept = np.concatenate([poses[:count], end[None]])
        kept_directions = np.concatenate([directions[:count], directions_of(end[None])])
        plan = ImuPassPlan(home, kept, kept_directions, joint, hold_s, velocity, acceleration,
                           notes + ([note] if note else []), joint_names)
        if plan.duration_s <= max_duration_s:
            if count < orientations:
                plan.notes = plan.notes + (
                    f'{count} orientations instead of {orientations}: the rate limits make a '
                    f'longer pass than {max_duration_s:.0f} s',)
            break
    else:
        raise PlanningError(
            f'IMU pass: even {MIN_ORIENTATIONS} orientations take {plan.duration_s:.0f} s under '
            f'the rate limits, more than max_duration_s={max_duration_s:.0f}: no pass, '
            f'calibrate with the arcs alone (or raise the limits)')
    plan.check_limits(limits)
    return plan
