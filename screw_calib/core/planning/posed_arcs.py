"""
Single-joint arcs run away from home: each joint's arcs from a pose of its own.

What a recording made elsewhere may hold (an arm jogged joint by joint from wherever it stood,
a commander that keeps clear of home): joint ``j`` moves to its pose with the other joints, runs
the protocol's arcs there with the others still, then the next joint's pose follows; the plan
starts and ends at rest at home. The moves between poses are minimum-jerk, several joints at
once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import PlanningError, ShapeError
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.planning.trajectory import (
    _profile, ArcProtocol, CalibrationPlan, plan_calibration)


class PosedArcsPlan:
    """
    Arcs of every joint, each about its own pose, with moves between the poses.

    Attributes
    ----------
    home : numpy.ndarray, shape (n,)
        Start and end pose [rad].
    poses : numpy.ndarray, shape (n, n)
        Row ``j``: where the joints stand for joint ``j``'s arcs [rad].
    parts : tuple
        ``('move', start_s, end_s, from, to)`` and ``('arcs', start_s, end_s, plan)``.
    duration_s : float
        Total length [s].

    """

    def __init__(self, home: ArrayLike, poses: ArrayLike, protocol: ArcProtocol,
                 move_s: float) -> None:
        """Lay out the moves and the arcs (use ``plan_posed_arcs``)."""
        self.home = np.array(home, dtype=float)
        self.home.setflags(write=False)
        self.poses = np.array(poses, dtype=float)
        n = self.home.size
        if self.poses.shape != (n, n):
            raise ShapeError(f'poses: expected shape ({n}, {n}), got {self.poses.shape}')
        if not np.all(np.isfinite(self.poses)):
            raise PlanningError('poses: expected finite positions, got NaN/Inf')
        if not move_s > 0.0:
            raise PlanningError(f'move_s: expected a duration > 0, got {move_s!r}')
        parts: list[tuple] = []
        t = 0.0
        previous = self.home
        for j in range(n):
            parts.append(('move', t, t + move_s, previous, self.poses[j]))
            t += move_s
            arcs: CalibrationPlan = plan_calibration(self.poses[j], protocol, joints=[j])
            parts.append(('arcs', t, t + arcs.duration_s, arcs))
            t += arcs.duration_s
            previous = self.poses[j]
        parts.append(('move', t, t + move_s, previous, self.home))
        self.parts = tuple(parts)
        self.duration_s = t + move_s

    @property
    def dof(self) -> int:
        """Return the number of joints."""
        return int(self.home.size)

    def sample(self, times_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Exact positions [rad], velocities [rad/s] and accelerations [rad/s^2], (N, n) each."""
        t = np.asarray(times_s, dtype=float)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise PlanningError(f'times_s: expected finite times of shape (N,), got {t.shape}')
        q = np.broadcast_to(self.home, (t.size, self.dof)).copy()
        qd = np.zeros_like(q)
        qdd = np.zeros_like(q)
        for part in self.parts:
            rows = np.flatnonzero((t >= part[1]) & (t < part[2]))
            if not rows.size:
                continue
            if part[0] == 'arcs':
                q[rows], qd[rows], qdd[rows] = part[3].sample(t[rows] - part[1])
                continue
            length = part[2] - part[1]
            s, ds, dds = _profile('minimum_jerk', 0.5, (t[rows] - part[1]) / length)
            delta = part[4] - part[3]
            q[rows] = part[3] + s[:, None] * delta
            qd[rows] = ds[:, None] * delta / length
            qdd[rows] = dds[:, None] * delta / length ** 2
        return q, qd, qdd


def plan_posed_arcs(home: ArrayLike, poses: ArrayLike, protocol: ArcProtocol | None = None,
                    move_s: float = 2.0) -> PosedArcsPlan:
    """
    Plan every joint's arcs about its own pose (joint ``j``'s arcs about ``poses[j]``).

    Parameters
    ----------
    home : array_like, shape (n,)
        Start and end pose [rad].
    poses : array_like, shape (n, n)
        Row ``j``: the pose of joint ``j``'s arcs [rad].
    protocol : ArcProtocol, optional
        Arcs per joint (default ``ArcProtocol()``).
    move_s : float
        Duration of each move between poses [s].

    Raises
    ------
    ShapeError, PlanningError
        Poses of the wrong shape or not finite, a bad protocol or move duration.

    """
    return PosedArcsPlan(home, poses, ArcProtocol() if protocol is None else protocol, move_s)
