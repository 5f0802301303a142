"""
How far an identified arm model is from another (the truth): tip, axis and line errors.

These are the package's accuracy measures: tests, benchmarks and ``calibrate --mock`` (against
the mock arm's ground truth) report them. ``tip_rms_error_mm``, ``axis_errors_deg`` and
``point_errors_mm`` compare in the shared reference frame. A sensor's sensing axes are not its
case, and on a real robot even the IMU's offset is unknown, so the others compare after the best
rigid alignment (``aligned_tip_rms_error_mm``, ``align_lines``) or use what no rigid motion
changes (``line_invariants``: angles and distances between the joint lines).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics.chain import tip_pose_from_joints
from screw_calib.core.kinematics.lie import as_nonnegative, FloatArray
from screw_calib.core.kinematics.model import ArmModel


def _check_same_dof(estimated: ArmModel, truth: ArmModel) -> None:
    if estimated.dof != truth.dof:
        raise ShapeError(f'estimated: expected {truth.dof} joints like truth, '
                         f'got {estimated.dof}')


def _tip_positions(estimated: ArmModel, truth: ArmModel, n_poses: int, spread_rad: float,
                   seed: int, least_poses: int = 1) -> tuple[FloatArray, FloatArray]:
    """Tip positions of both models at the same seeded random poses, each shape (n_poses, 3)."""
    _check_same_dof(estimated, truth)
    if (isinstance(n_poses, bool) or not isinstance(n_poses, (int, np.integer))
            or n_poses < least_poses):
        raise ShapeError(f'n_poses: expected an integer >= {least_poses}, got {n_poses!r}')
    spread = as_nonnegative(spread_rad, 'spread_rad')
    rng = np.random.default_rng(seed)
    q = truth.home + rng.uniform(-spread, spread, size=(int(n_poses), truth.dof))
    return (tip_pose_from_joints(estimated, q)[:, :3, 3],
            tip_pose_from_joints(truth, q)[:, :3, 3])


def _angles_deg(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle between the unit rows of ``a`` and ``b`` [deg], in [0, 180]."""
    sine = np.linalg.norm(np.cross(a, b), axis=1)
    cosine = np.clip(np.sum(a * b, axis=1), -1.0, 1.0)
    return np.degrees(np.arctan2(sine, cosine))


def tip_rms_error_mm(estimated: ArmModel, truth: ArmModel, n_poses: int = 200,
                     spread_rad: float = 0.5, seed: int = 0) -> float:
    """
    RMS tip (IMU origin) position error [mm] over random poses: the project's accuracy metric.

    Joint positions are drawn uniformly within ``truth.home +- spread_rad`` (seeded), and both
    models are evaluated at the same encoder readings.

    Parameters
    ----------
    estimated, truth : ArmModel
        Models with the same number of joints (both in the reference frame).
    n_poses : int
        Number of random poses.
    spread_rad : float
        Half-width of the uniform joint range about home [rad].
    seed : int
        Seed of the pose generator.

    Returns
    -------
    float
        ``sqrt(mean ||p_est - p_true||^2)`` [mm].

    Raises
    ------
    ShapeError
        If the models differ in joint count, ``n_poses`` is not an integer >= 1 or
        ``spread_rad`` is not a finite number >= 0.

    """
    p_est, p_true = _tip_positions(estimated, truth, n_poses, spread_rad, seed)
    return float(1e3 * np.sqrt(np.mean(np.sum((p_est - p_true) ** 2, axis=1))))


def aligned_tip_rms_error_mm(estimated: ArmModel, truth: ArmModel, n_poses: int = 200,
                             spread_rad: float = 0.5, seed: int = 0) -> float:
    """
    RMS tip error [mm] after the best rotation of the estimated reference frame onto the true.

    As ``tip_rms_error_mm`` (the same seeded poses within ``truth.home +- spread_rad``, both
    models at the same encoder readings), but the estimated tip positions, written in the
    identified frame (the IMU's sensing axes at home), are first rotated about the shared
    origin (the IMU at home) by the rotation that fits them best onto the true ones.

    """
    p_est, p_true = _tip_positions(estimated, truth, n_poses, spread_rad, seed, least_poses=2)
    rotation = best_rotation(p_est, p_true)
    error = p_est @ rotation.T - p_true
    return float(1e3 * np.sqrt(np.mean(np.sum(error ** 2, axis=1))))


def aligned_axis_errors_deg(estimated: ArmModel, truth: ArmModel, n_poses: int = 200,
                            spread_rad: float = 0.5, seed: int = 0) -> FloatArray:
    """
    Axis errors [deg] after the rotation ``aligned_tip_rms_error_mm`` applies, shape (n,).

    The estimated axes are turned by the best rotation of the estimated tip positions onto the
    true ones over the same seeded poses, then compared as ``axis_errors_deg`` does.
    """
    p_est, p_true = _tip_positions(estimated, truth, n_poses, spread_rad, seed, least_poses=2)
    rotation = best_rotation(p_est, p_true)
    return _angles_deg(np.stack([j.axis for j in estimated.joints]) @ rotation.T,
                       np.stack([j.axis for j in truth.joints]))


def axis_errors_deg(estimated: ArmModel, truth: ArmModel) -> FloatArray:
    """Angle between estimated and true joint axes [deg], shape (n,); a flipped axis gives 180."""
    _check_same_dof(estimated, truth)
    return _angles_deg(np.stack([j.axis for j in estimated.joints]),
                       np.stack([j.axis for j in truth.joints]))


def point_errors_mm(estimated: ArmModel, truth: ArmModel) -> FloatArray:
    """
    Distance [mm] from each true axis foot point to the estimated axis line, shape (n,).

    The true ``point`` is the foot of the perpendicular from the reference origin (the IMU at
    home), so this is the estimated line's offset where it matters most for the tip.

    """
    _check_same_dof(estimated, truth)
    axes = np.stack([j.axis for j in estimated.joints])
    offset = (np.stack([j.point for j in truth.joints])
              - np.stack([j.point for j in estimated.joints]))
    return 1e3 * np.linalg.norm(_perpendicular(offset, axes), axis=1)


# --- after the best rigid alignment ----------------------------------------------------------

def best_rotation(source: ArrayLike, target: ArrayLike,
                  weights: ArrayLike | None = None) -> FloatArray:
    """
    Rotation ``R`` minimising ``sum_k w_k |R source_k - target_k|^2`` (Kabsch, no reflection).

    Parameters
    ----------
    source, target : array_like, shape (..., K, 3)
        Vectors to align (K >= 2, not all parallel); leading dimensions (a stack of problems)
        broadcast against each other.
    weights : array_like, shape (K,), optional
        Non-negative weights (default 1).

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)

    """
    a = np.asarray(source, dtype=np.float64)
    b = np.asarray(target, dtype=np.float64)
    if a.ndim < 2 or a.shape[-1] != 3 or b.ndim < 2 or b.shape[-2:] != a.shape[-2:]:
        raise ShapeError(f'source, target: expected two arrays of shape (..., K, 3), got '
                         f'{a.shape} and {b.shape}')
    w = np.ones(a.shape[-2]) if weights is None else np.asarray(weights, dtype=np.float64)
    u, _, vt = np.linalg.svd(np.swapaxes(b * w[:, None], -1, -2) @ a)
    sign = np.sign(np.linalg.det(u @ vt))
    flip = np.ones(sign.shape + (3,))
    flip[..., 2] = np.where(sign == 0.0, 1.0, sign)
    return (u * flip[..., None, :]) @ vt


def _perpendicular(vectors: FloatArray, axes: FloatArray) -> FloatArray:
    """Rows of ``vectors`` minus their components along the unit rows of ``axes``."""
    return vectors - axes * np.sum(vectors * axes, axis=1, keepdims=True)


@dataclass(frozen=True)
class LineAlignment:
    """
    Identified joint lines after the best rigid motion onto the true ones.

    Attributes
    ----------
    rotation : numpy.ndarray, shape (3, 3)
        Best rotation of the identified axes onto the true ones.
    translation : numpy.ndarray, shape (3,)
        Then the translation bringing the rotated lines nearest the true lines [m].
    axis_errors_deg : numpy.ndarray, shape (n,)
        Angle between each aligned and true axis [deg].
    line_errors_mm : numpy.ndarray, shape (n,)
        Distance from each true point to the aligned identified line [mm].

    """

    rotation: FloatArray
    translation: FloatArray
    axis_errors_deg: FloatArray
    line_errors_mm: FloatArray


def align_lines(axes: ArrayLike, points: ArrayLike, true_axes: ArrayLike,
                true_points: ArrayLike) -> LineAlignment:
    """
    Best rigid motion of identified joint lines onto the true ones, and what is left.

    The rotation comes from the axes alone (``best_rotation``); the translation then minimises
    the summed squared distances of the rotated identified points from the true lines (one
    3x3 solve; needs at least two non-parallel axes).

    Parameters
    ----------
    axes, points : array_like, shape (n, 3)
        Identified unit axes and a point on each line [m], in the identified frame.
    true_axes, true_points : array_like, shape (n, 3)
        True unit axes and points [m], in the true frame.

    Returns
    -------
    LineAlignment

    """
    a, p, b, c = (np.asarray(x, dtype=np.float64)
                  for x in (axes, points, true_axes, true_points))
    if not a.shape == p.shape == b.shape == c.shape or a.ndim != 2 or a.shape[1] != 3:
        raise ShapeError(f'axes, points, true_axes, true_points: expected four arrays of one '
                         f'shape (n, 3), got {a.shape}, {p.shape}, {b.shape}, {c.shape}')
    rotation = best_rotation(a, b)
    rotated_axes = a @ rotation.T
    rotated_points = p @ rotation.T
    # sum_i P_i (R p_i + t - c_i) = 0 with P_i = I - b_i b_i^T.
    projectors = np.eye(3)[None] - b[:, :, None] * b[:, None, :]
    translation = np.linalg.lstsq(projectors.sum(axis=0), np.einsum(
        'nij,nj->i', projectors, c - rotated_points), rcond=None)[0]
    offset = c - (rotated_points + translation)
    line_errors = 1e3 * np.linalg.norm(_perpendicular(offset, rotated_axes), axis=1)
    return LineAlignment(rotation, translation, _angles_deg(rotated_axes, b), line_errors)


def line_invariants(axes: ArrayLike, points: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """
    Angles and distances between every pair of joint lines (unchanged by any rigid motion).

    Parameters
    ----------
    axes, points : array_like, shape (n, 3)
        Unit axes and a point on each line [m].

    Returns
    -------
    angles_deg : numpy.ndarray, shape (n, n)
        Angle between the axes of lines i and j [deg], in [0, 180].
    distances_mm : numpy.ndarray, shape (n, n)
        Shortest distance between lines i and j [mm] (for parallel lines, between the lines).

    """
    a = np.asarray(axes, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or p.shape != a.shape:
        raise ShapeError(f'axes, points: expected two arrays of shape (n, 3), got {a.shape} '
                         f'and {p.shape}')
    count = a.shape[0]
    angles = np.zeros((count, count))
    distances = np.zeros((count, count))
    for i in range(count):
        for j in range(count):
            normal = np.cross(a[i], a[j])
            size = np.linalg.norm(normal)
            angles[i, j] = np.degrees(np.arctan2(size, np.dot(a[i], a[j])))
            gap = p[j] - p[i]
            if size > 1e-9:
                distances[i, j] = abs(np.dot(gap, normal)) / size
            else:
                distances[i, j] = np.linalg.norm(gap - a[i] * np.dot(gap, a[i]))
    return angles, 1e3 * distances
