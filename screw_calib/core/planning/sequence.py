"""Plans run back to back (the IMU pass, then the arcs): one plan with the same sampling API."""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import PlanningError, ShapeError
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.planning.trajectory import JointLimits


class PlanSequence:
    """
    Plans that each start and end at rest at the same home, run one after the other.

    Parameters
    ----------
    parts : sequence of plans
        Each with ``home``, ``dof``, ``duration_s``, ``sample``, ``check_limits`` (a
        ``CalibrationPlan`` or an ``ImuPassPlan``), all with one home.

    Attributes
    ----------
    starts_s : numpy.ndarray, shape (P,)
        Start time of each part [s].

    """

    def __init__(self, parts: Sequence) -> None:
        """Check the parts share one home and lay them out back to back."""
        self.parts = tuple(parts)
        if not self.parts:
            raise PlanningError('parts: expected at least one plan, got none')
        self.home = np.asarray(self.parts[0].home, dtype=np.float64)
        for part in self.parts[1:]:
            if part.dof != self.home.size or not np.allclose(part.home, self.home):
                raise PlanningError(f'parts: expected one home {self.home.tolist()}, got '
                                    f'{np.asarray(part.home).tolist()}')
        durations = np.array([p.duration_s for p in self.parts])
        self.starts_s = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        self.duration_s = float(durations.sum())

    @property
    def dof(self) -> int:
        """Return the number of joints."""
        return int(self.home.size)

    def sample(self, times_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Exact positions, velocities and accelerations, each (N, n); home outside."""
        t = np.asarray(times_s, dtype=np.float64)
        if t.ndim != 1:
            raise ShapeError(f'times_s: expected shape (N,), got {t.shape}')
        positions = np.broadcast_to(self.home, (t.size, self.dof)).copy()
        velocities = np.zeros_like(positions)
        accelerations = np.zeros_like(positions)
        part_of = np.searchsorted(self.starts_s, t, side='right') - 1
        for k, part in enumerate(self.parts):
            rows = np.flatnonzero(part_of == k)
            if rows.size:
                q, qd, qdd = part.sample(t[rows] - self.starts_s[k])
                positions[rows], velocities[rows], accelerations[rows] = q, qd, qdd
        return positions, velocities, accelerations

    def peak_velocity(self) -> FloatArray:
        """Largest planned ``|velocity|`` per joint over the parts [rad/s]."""
        return np.max([p.peak_velocity() for p in self.parts], axis=0)

    def peak_acceleration(self) -> FloatArray:
        """Largest planned ``|acceleration|`` per joint over the parts [rad/s^2]."""
        return np.max([p.peak_acceleration() for p in self.parts], axis=0)

    def position_range(self) -> tuple[FloatArray, FloatArray]:
        """Lowest and highest planned position per joint over the parts [rad]."""
        ranges = [p.position_range() for p in self.parts]
        return (np.min([r[0] for r in ranges], axis=0), np.max([r[1] for r in ranges], axis=0))

    def check_limits(self, limits: JointLimits) -> None:
        """Raise ``PlanningError`` if any part breaks a limit (each part names its joint)."""
        for part in self.parts:
            part.check_limits(limits)

    def __repr__(self) -> str:
        """Short summary."""
        return f'PlanSequence({", ".join(repr(p) for p in self.parts)})'
