"""
How far an identified arm model is from another (the truth): tip, axis and line errors.

These are the package's accuracy metrics: tests, benchmarks and ``calibrate --mock`` (against
the mock arm's ground truth) all report them.
"""

from __future__ import annotations

import math

import numpy as np

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics.chain import tip_pose_from_joints
from screw_calib.core.kinematics.lie import FloatArray
from screw_calib.core.kinematics.model import ArmModel


def _check_same_dof(estimated: ArmModel, truth: ArmModel) -> None:
    if estimated.dof != truth.dof:
        raise ShapeError(f'estimated: expected {truth.dof} joints like truth, '
                         f'got {estimated.dof}')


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
    _check_same_dof(estimated, truth)
    if isinstance(n_poses, bool) or not isinstance(n_poses, (int, np.integer)) or n_poses < 1:
        raise ShapeError(f'n_poses: expected an integer >= 1, got {n_poses!r}')
    try:
        spread = float(spread_rad)
    except (TypeError, ValueError) as err:
        raise ShapeError(f'spread_rad: expected a number >= 0, got {spread_rad!r}') from err
    if not (math.isfinite(spread) and spread >= 0.0):
        raise ShapeError(f'spread_rad: expected a finite number >= 0, got {spread_rad!r}')
    rng = np.random.default_rng(seed)
    q = truth.home + rng.uniform(-spread, spread, size=(int(n_poses), truth.dof))
    p_est = tip_pose_from_joints(estimated, q)[:, :3, 3]
    p_true = tip_pose_from_joints(truth, q)[:, :3, 3]
    return float(1e3 * np.sqrt(np.mean(np.sum((p_est - p_true) ** 2, axis=1))))


def axis_errors_deg(estimated: ArmModel, truth: ArmModel) -> FloatArray:
    """Angle between estimated and true joint axes [deg], shape (n,); a flipped axis gives 180."""
    _check_same_dof(estimated, truth)
    a = np.stack([j.axis for j in estimated.joints])
    b = np.stack([j.axis for j in truth.joints])
    sine = np.linalg.norm(np.cross(a, b), axis=1)
    cosine = np.sum(a * b, axis=1)
    return np.degrees(np.arctan2(sine, cosine))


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
    perpendicular = offset - axes * np.sum(offset * axes, axis=1, keepdims=True)
    return 1e3 * np.linalg.norm(perpendicular, axis=1)
