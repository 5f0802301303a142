"""
Tip position uncertainty from the joints' axis and point covariances (first order).

Each joint contributes six parameters, its axis direction ``w`` and its point ``p`` (for a
prismatic joint the direction only). The tip position's sensitivity to each is a central
difference of the forward kinematics over all poses at once, and with the joints independent
``C_tip(q) = sum_i J_w,i C_w,i J_w,i^T + J_p,i C_p,i J_p,i^T``. The components of ``C_w`` along
the axis and of ``C_p`` along the axis have no first-order effect (a unit axis stays unit, a
point slides along its line).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics.chain import tip_pose_from_joints
from screw_calib.core.kinematics.compare import best_rotation
from screw_calib.core.kinematics.lie import FloatArray
from screw_calib.core.kinematics.model import ArmModel

#: Central-difference step of the axis direction [rad] and of the point [m].
DIFFERENCE_STEP = 1e-6


@dataclass(frozen=True)
class WorkspaceUncertainty:
    """
    Tip position 1-sigma over a sample of the workspace.

    Attributes
    ----------
    positions : numpy.ndarray, shape (N, n)
        Joint positions of the sample [rad or m].
    tip_positions : numpy.ndarray, shape (N, 3)
        Tip (IMU origin) positions in the reference frame [m].
    sigma_mm : numpy.ndarray, shape (N,)
        ``sqrt(trace C_tip)``: the RMS 3D tip position error expected at each pose [mm].
    spread_rad : float
        Half-width of the uniform joint range about home [rad].

    """

    positions: FloatArray
    tip_positions: FloatArray
    sigma_mm: FloatArray
    spread_rad: float


def _covariance_stack(values: ArrayLike, dof: int, label: str) -> FloatArray:
    stack = np.asarray(values, dtype=np.float64)
    if stack.shape != (dof, 3, 3) or not np.all(np.isfinite(stack)):
        raise ShapeError(f'{label}: expected finite shape ({dof}, 3, 3), got {stack.shape}')
    return stack


def tip_position_covariance(model: ArmModel, positions: ArrayLike, axis_covariances: ArrayLike,
                            point_covariances: ArrayLike) -> FloatArray:
    """
    First-order covariance of the tip position at each pose.

    Parameters
    ----------
    model : ArmModel
        The identified chain.
    positions : array_like, shape (N, n)
        Joint positions [rad or m].
    axis_covariances : array_like, shape (n, 3, 3)
        Covariance of each unit axis in the reference frame [rad^2].
    point_covariances : array_like, shape (n, 3, 3)
        Covariance of each point in the reference frame [m^2] (ignored for prismatic joints).

    Returns
    -------
    numpy.ndarray, shape (N, 3, 3)
        Tip position covariance in the reference frame [m^2].

    Raises
    ------
    ShapeError
        If a covariance stack or the positions do not match the chain.

    """
    return joint_tip_covariances(model, positions, axis_covariances,
                                 point_covariances).sum(axis=(0, 1))


def joint_tip_covariances(model: ArmModel, positions: ArrayLike, axis_covariances: ArrayLike,
                          point_covariances: ArrayLike) -> FloatArray:
    """
    Each joint's axis and point terms of the tip position covariance, kept apart.

    Parameters
    ----------
    model, positions, axis_covariances, point_covariances
        As in ``tip_position_covariance``.

    Returns
    -------
    numpy.ndarray, shape (n, 2, N, 3, 3)
        ``[i, 0]`` the term of joint ``i``'s axis, ``[i, 1]`` of its point (zero for a
        prismatic joint) [m^2]; their sum over ``i`` and the kind is the tip covariance.

    Raises
    ------
    ShapeError
        If a covariance stack or the positions do not match the chain.

    """
    q = model.positions_rows(positions)
    axis_cov = _covariance_stack(axis_covariances, model.dof, 'axis_covariances')
    point_cov = _covariance_stack(point_covariances, model.dof, 'point_covariances')
    jacobians = tip_parameter_jacobians(model, q)
    return jacobians @ np.stack([axis_cov, point_cov], axis=1)[:, :, None] \
        @ jacobians.transpose(0, 1, 2, 4, 3)


def tip_parameter_jacobians(model: ArmModel, positions: ArrayLike) -> FloatArray:
    """
    Sensitivity of the tip position to each joint's axis direction and point.

    Parameters
    ----------
    model : ArmModel
        The chain.
    positions : array_like, shape (N, n)
        Joint positions [rad or m].

    Returns
    -------
    numpy.ndarray, shape (n, 2, N, 3, 3)
        ``[i, 0, k]`` maps a change of joint ``i``'s axis (reference frame) to the tip
        position change at pose ``k`` [m/rad], ``[i, 1, k]`` a change of its point [m/m]
        (zero for a prismatic joint).

    Raises
    ------
    ShapeError
        If the positions do not match the chain.

    """
    q = model.positions_rows(positions)
    jacobians = np.zeros((model.dof, 2, q.shape[0], 3, 3))
    for i, joint in enumerate(model.joints):
        kinds = ((0, 'axis'), (1, 'point')) if joint.type == 'revolute' else ((0, 'axis'),)
        for slot, kind in kinds:
            for k in range(3):
                jacobians[i, slot, :, :, k] = _tip_derivative(model, i, kind, k, q)
    return jacobians


def drawn_tip_rms_mm(model: ArmModel, positions: ArrayLike, axis_covariances: ArrayLike,
                     point_covariances: ArrayLike, draws: int = 500, seed: int = 0,
                     aligned: bool = True) -> FloatArray:
    """
    RMS tip position error over the poses of models drawn from the joints' covariances.

    Each draw displaces every joint's axis and point by an independent normal draw of its
    covariance (as ``tip_position_covariance`` assumes), the tip error at each pose to first
    order (``tip_parameter_jacobians``). It is the spread of the tip RMS error a model
    identified with these covariances would show against its truth, one recording at a time.

    Parameters
    ----------
    model, positions, axis_covariances, point_covariances
        As in ``tip_position_covariance``.
    draws : int
        Number of drawn models (>= 1).
    seed : int
        Seed of the draws.
    aligned : bool
        Take each draw's error after the best rotation of the model's tip positions onto the
        drawn ones about the reference origin, as ``aligned_tip_rms_error_mm`` compares.

    Returns
    -------
    numpy.ndarray, shape (draws,)
        ``sqrt(mean over the poses of |error|^2)`` of each draw [mm].

    Raises
    ------
    ShapeError
        If a covariance stack or the positions do not match the chain, or ``draws`` is not
        an integer >= 1.

    """
    if isinstance(draws, bool) or not isinstance(draws, (int, np.integer)) or draws < 1:
        raise ShapeError(f'draws: expected an integer >= 1, got {draws!r}')
    q = model.positions_rows(positions)
    covariances = np.stack([_covariance_stack(axis_covariances, model.dof, 'axis_covariances'),
                            _covariance_stack(point_covariances, model.dof,
                                              'point_covariances')], axis=1)
    # Square roots of the (n, 2) parameter covariances; round-off negatives count as zero.
    values, vectors = np.linalg.eigh(0.5 * (covariances + covariances.transpose(0, 1, 3, 2)))
    roots = vectors * np.sqrt(np.maximum(values, 0.0))[..., None, :]
    normal = np.random.default_rng(seed).standard_normal((int(draws),) + covariances.shape[:3])
    steps = np.einsum('ikab,dikb->dika', roots, normal)             # (D, n, 2, 3)
    jacobians = tip_parameter_jacobians(model, q)                  # (n, 2, N, 3, 3)
    errors = np.einsum('ikpab,dikb->dpa', jacobians, steps)         # (D, N, 3)
    if aligned:
        tips = tip_pose_from_joints(model, q)[:, :3, 3]
        errors = tips @ np.swapaxes(best_rotation(tips, tips + errors), -1, -2) - tips - errors
    return 1e3 * np.sqrt(np.mean(np.sum(errors ** 2, axis=2), axis=1))


def _tip_derivative(model: ArmModel, joint_index: int, kind: str, component: int,
                    q: FloatArray) -> FloatArray:
    """Central difference of the tip positions, shape (N, 3), in one parameter of one joint."""
    return _pose_derivative(model, joint_index, kind, component, q)[0]


def _pose_derivative(model: ArmModel, joint_index: int, kind: str, component: int,
                     q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """
    Central differences of the tip pose in one parameter of one joint.

    Returns the position derivative and the orientation derivative (rotation vector of the
    left perturbation ``R(+) R(-)^T``, reference frame), each shape (N, 3).

    """
    poses = []
    for sign in (1.0, -1.0):
        joint = model.joints[joint_index]
        step = np.zeros(3)
        step[component] = sign * DIFFERENCE_STEP
        if kind == 'axis':
            axis = joint.axis + step
            moved = replace(joint, axis=axis / np.linalg.norm(axis))
        else:
            moved = replace(joint, point=joint.point + step)
        joints = list(model.joints)
        joints[joint_index] = moved
        shifted = ArmModel(tuple(joints), reference_frame=model.reference_frame,
                           imu_frame=model.imu_frame)
        poses.append(tip_pose_from_joints(shifted, q))
    position = (poses[0][:, :3, 3] - poses[1][:, :3, 3]) / (2.0 * DIFFERENCE_STEP)
    relative = poses[0][:, :3, :3] @ poses[1][:, :3, :3].transpose(0, 2, 1)
    # Small rotation: the rotation vector is the skew part of the relative rotation.
    skew_part = 0.5 * (relative - relative.transpose(0, 2, 1))
    rotation = np.stack([skew_part[:, 2, 1], skew_part[:, 0, 2], skew_part[:, 1, 0]], axis=1)
    return position, rotation / (2.0 * DIFFERENCE_STEP)


def axis_orientation_jacobians(model: ArmModel, positions: ArrayLike) -> FloatArray:
    """
    Sensitivity of the tip orientation to each joint's axis direction.

    Parameters
    ----------
    model : ArmModel
        The identified chain.
    positions : array_like, shape (N, n)
        Joint positions [rad or m].

    Returns
    -------
    numpy.ndarray, shape (n, N, 3, 3)
        ``[i, k]`` maps a change of joint ``i``'s axis (reference frame) to the rotation vector
        of the tip orientation's left perturbation at pose ``k`` (reference frame) [rad/rad].

    Raises
    ------
    ShapeError
        If the positions do not match the chain.

    """
    q = model.positions_rows(positions)
    jacobians = np.empty((model.dof, q.shape[0], 3, 3))
    for i in range(model.dof):
        for k in range(3):
            jacobians[i, :, :, k] = _pose_derivative(model, i, 'axis', k, q)[1]
    return jacobians


def workspace_poses(model: ArmModel, n_poses: int = 200, spread_rad: float = 0.5,
                    seed: int = 0) -> FloatArray:
    """
    Joint positions drawn uniformly within ``home +- spread_rad`` (seeded), shape (N, n).

    The same draw as the project's accuracy metric (``tip_rms_error_mm``) for the same seed.

    Raises
    ------
    ShapeError
        If ``n_poses`` is not an integer >= 1 or ``spread_rad`` not a finite number >= 0.

    """
    if isinstance(n_poses, bool) or not isinstance(n_poses, (int, np.integer)) or n_poses < 1:
        raise ShapeError(f'n_poses: expected an integer >= 1, got {n_poses!r}')
    if not np.isfinite(spread_rad) or spread_rad < 0.0:
        raise ShapeError(f'spread_rad: expected a finite value >= 0, got {spread_rad!r}')
    rng = np.random.default_rng(seed)
    return model.home + rng.uniform(-spread_rad, spread_rad, size=(int(n_poses), model.dof))


def workspace_uncertainty(model: ArmModel, axis_covariances: ArrayLike,
                          point_covariances: ArrayLike, n_poses: int = 200,
                          spread_rad: float = 0.5, seed: int = 0) -> WorkspaceUncertainty:
    """
    Tip 1-sigma over poses drawn uniformly within ``home +- spread_rad`` (seeded).

    Parameters
    ----------
    model : ArmModel
        The identified chain.
    axis_covariances, point_covariances : array_like, shape (n, 3, 3)
        As in ``tip_position_covariance``.
    n_poses : int
        Sample size.
    spread_rad : float
        Half-width of the joint range about home [rad], the same sample as the project's
        accuracy metric (``tip_rms_error_mm``).
    seed : int
        Seed of the pose generator.

    Returns
    -------
    WorkspaceUncertainty

    """
    q = workspace_poses(model, n_poses, spread_rad, seed)
    covariance = tip_position_covariance(model, q, axis_covariances, point_covariances)
    sigma = 1e3 * np.sqrt(np.maximum(np.trace(covariance, axis1=1, axis2=2), 0.0))
    return WorkspaceUncertainty(q, tip_pose_from_joints(model, q)[:, :3, 3], sigma,
                                float(spread_rad))
