"""
Link sketch of an arm from its screws (thesis appendix B), for drawing the chain.

Screws carry no link geometry, but a plausible stick figure follows from the axes alone. For
consecutive joint axes ``i`` and ``i+1`` (moved to the pose ``q``), the common normal meets axis
``i`` at ``a_i`` and axis ``i+1`` at ``b_{i+1}``; the sketch is the polyline
``a_1, b_2, a_2, b_3, ..., b_n, tip``, the segments ``b_i -> a_i`` running along axis ``i``
(joint offsets) and ``a_i -> b_{i+1}`` along the common normals (links).

Parallel axes have no unique common normal; as in thesis appendix B (equations B.1-B.9), the
link then runs from the previous point perpendicular onto the next axis:
``L = s0_i + K s``, ``K = (P_prev - s0_i) . s / (s . s)``. Near-parallel axes (identified
parallel joints never are exactly parallel) do have a common normal, but its feet lie up to
``offset / sin(angle)`` away, kilometres for a thousandth of a degree; a common normal whose feet
leave the arm's extent (the largest distance between the joint lines' points and the tip) is
treated as parallel, so the link leaves from the foot nearest the previous link. Intersecting
axes give ``a_i = b_{i+1}``.
A prismatic joint has no line; it is drawn through the previous sketch point along its direction.
``method='thesis'`` applies the appendix-B projection at every joint (each point is the foot of
the perpendicular from the previous point onto the next axis), starting from joint 1's point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import ModelError
from screw_calib.core.kinematics import ArmModel, chain_for, FloatArray

#: Axes whose directions' cross product is below this are treated as parallel.
PARALLEL_TOLERANCE = 1e-9
METHODS = ('common_normal', 'thesis')


@dataclass(frozen=True)
class LinkSketch:
    """
    Points to draw an arm as a polyline, in the reference frame.

    Attributes
    ----------
    points : numpy.ndarray, shape (M, 3)
        Polyline from the base joint to the tip (IMU origin) [m].
    labels : tuple of str
        One label per point: ``'<joint> (from previous)'``/``'<joint> (to next)'`` for the two
        points on a joint axis, ``'tip'`` for the last.
    axis_points : numpy.ndarray, shape (n, 3)
        For each joint, the sketch point where the link towards the next joint leaves its axis
        (``a_i``; the tip's foot on the last axis for the last joint) [m].
    axes : numpy.ndarray, shape (n, 3)
        Joint directions at the pose.

    """

    points: FloatArray
    labels: tuple[str, ...]
    axis_points: FloatArray
    axes: FloatArray


def project_point_onto_line(point: ArrayLike, line_point: ArrayLike,
                            direction: ArrayLike) -> FloatArray:
    """
    Foot of the perpendicular from a point onto a line (thesis equations B.1-B.9).

    Parameters
    ----------
    point : array_like, shape (3,)
        The point (``P_prev``).
    line_point : array_like, shape (3,)
        Any point of the line (``s0``).
    direction : array_like, shape (3,)
        Direction of the line (``s``), not necessarily unit.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``s0 + K s`` with ``K = (P_prev - s0) . s / (s . s)``.

    """
    p = np.asarray(point, dtype=np.float64)
    s0 = np.asarray(line_point, dtype=np.float64)
    s = np.asarray(direction, dtype=np.float64)
    k = float((p - s0) @ s) / float(s @ s)
    return s0 + k * s


def common_normal_feet(point_a: ArrayLike, axis_a: ArrayLike, point_b: ArrayLike,
                       axis_b: ArrayLike) -> tuple[FloatArray, FloatArray] | None:
    """
    Where the common normal of two lines meets each of them.

    Parameters
    ----------
    point_a, point_b : array_like, shape (3,)
        A point of each line.
    axis_a, axis_b : array_like, shape (3,)
        Unit directions.

    Returns
    -------
    tuple of numpy.ndarray, shape (3,), or None
        ``(foot_on_a, foot_on_b)``; ``None`` if the lines are parallel (no unique normal).

    """
    pa = np.asarray(point_a, dtype=np.float64)
    pb = np.asarray(point_b, dtype=np.float64)
    da = np.asarray(axis_a, dtype=np.float64)
    db = np.asarray(axis_b, dtype=np.float64)
    cross = np.cross(da, db)
    denominator = float(cross @ cross)
    if denominator < PARALLEL_TOLERANCE ** 2:
        return None
    offset = pb - pa
    t_a = float(np.cross(offset, db) @ cross) / denominator
    t_b = float(np.cross(offset, da) @ cross) / denominator
    return pa + t_a * da, pb + t_b * db


def link_sketch(model: ArmModel, positions: ArrayLike | None = None,
                method: str = 'common_normal') -> LinkSketch:
    """
    Sketch points of the arm at a pose.

    Parameters
    ----------
    model : ArmModel
        The chain.
    positions : array_like, shape (n,), optional
        Joint positions (default: home).
    method : str
        ``'common_normal'`` (default) or ``'thesis'`` (appendix-B projection at every joint).

    Returns
    -------
    LinkSketch
        Polyline points in the reference frame, ending at the tip.

    Raises
    ------
    ModelError
        For an unknown method.

    """
    if method not in METHODS:
        raise ModelError(f'method: expected one of {METHODS}, got {method!r}')
    chain = chain_for(model)
    q = model.home if positions is None else chain.positions(positions)
    if q.ndim != 1:
        raise ModelError(f'positions: expected one pose of {model.dof} values, got {q.shape}')
    pose, jacobian = chain.pose_and_space_jacobian(q)
    tip = pose[:3, 3].copy()
    n = model.dof
    axes = np.empty((n, 3))
    line_points = np.full((n, 3), np.nan)
    for i, joint in enumerate(model.joints):
        w, v = jacobian[:3, i], jacobian[3:, i]
        if joint.type == 'revolute':
            axes[i] = w
            line_points[i] = np.cross(w, v)     # foot of the perpendicular from the origin
        else:
            axes[i] = v
    extent = _arm_extent(line_points, tip)
    points: list[FloatArray] = []
    labels: list[str] = []
    axis_points = np.empty((n, 3))
    previous = None
    names = model.names
    for i in range(n):
        if np.isnan(line_points[i, 0]):        # prismatic: through the previous point
            line_points[i] = previous if previous is not None else _first_point(
                line_points, i, tip)
        entry = line_points[i] if previous is None else project_point_onto_line(
            previous, line_points[i], axes[i])
        leave = None
        if method == 'common_normal' and i + 1 < n and not np.isnan(line_points[i + 1, 0]):
            feet = common_normal_feet(line_points[i], axes[i], line_points[i + 1], axes[i + 1])
            if feet is not None and _within(feet, entry, extent):
                leave = feet[0]
        if leave is None:
            leave = entry if i + 1 < n else project_point_onto_line(tip, line_points[i], axes[i])
        if previous is not None and not np.allclose(entry, leave, atol=1e-12, rtol=0):
            points.append(entry)
            labels.append(f'{names[i]} (from previous)')
        points.append(leave)
        labels.append(f'{names[i]} (to next)')
        axis_points[i] = leave
        previous = leave
    points.append(tip)
    labels.append('tip')
    return LinkSketch(np.array(points), tuple(labels), axis_points, axes)


def _first_point(line_points: FloatArray, index: int, tip: FloatArray) -> FloatArray:
    """Pick a point for a leading prismatic joint: the next revolute axis' point, else the tip."""
    for point in line_points[index + 1:]:
        if not np.isnan(point[0]):
            return point.copy()
    return tip.copy()


def _arm_extent(line_points: FloatArray, tip: FloatArray) -> float:
    """Largest distance between the revolute lines' points and the tip [m] (a size scale)."""
    known = np.vstack([line_points[~np.isnan(line_points[:, 0])], tip])
    spans = known[:, None, :] - known[None, :, :]
    return float(np.sqrt(np.max(np.einsum('ijk,ijk->ij', spans, spans))))


def _within(feet: tuple[FloatArray, FloatArray], entry: FloatArray, extent: float) -> bool:
    """Whether a common normal stays on the arm: its feet within ``extent`` of the entry point."""
    return (float(np.linalg.norm(feet[0] - entry)) <= extent
            and float(np.linalg.norm(feet[1] - feet[0])) <= extent)
