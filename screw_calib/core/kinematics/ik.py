"""
Damped-least-squares (Levenberg-Marquardt) inverse kinematics with joint limits.

The error of a pose ``T(q) = (R, p)`` against a target ``(R_d, p_d)`` is taken in the tip (body)
frame, ``e = [log(R^T R_d); R^T (p_d - p)]``, whose first-order change is ``-M(e) J_b(q) dq``
(``M`` = identity at zero error). Each iteration solves ``(J^T W J + lambda^2 I) dq = J^T W e``
with ``J = M J_b`` and ``W = diag(w_o, w_o, w_o, 1, 1, 1)``, raises the damping while any joint
would move more than ``max_step``, clamps the positions into the joint limits, and keeps the step
only if the weighted error decreased (damping then adapted by the gain ratio, Nielsen's rule;
otherwise it grows). An unreachable target is not an exception: the result says
``converged=False`` and why, with the best positions found.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import ConvergenceError, ShapeError
from screw_calib.core.kinematics.chain import chain_for, KinematicChain
from screw_calib.core.kinematics.lie import FloatArray, rotation_vector_from_matrix, skew
from screw_calib.core.kinematics.model import ArmModel

MIN_DAMPING = 1e-9
MAX_DAMPING = 1e6


@dataclass(frozen=True)
class IkResult:
    """
    Outcome of ``solve_ik``.

    Attributes
    ----------
    positions : numpy.ndarray, shape (n,)
        Best joint positions found [rad or m], inside the joint limits.
    converged : bool
        True if both errors are within their tolerances.
    iterations : int
        Iterations used (accepted and rejected steps), summed over restarts.
    position_error_m : float
        Distance between the reached and the target tip position [m].
    orientation_error_rad : float
        Angle of the rotation between the reached and the target orientation [rad].
    message : str
        What happened, in words (why it failed, if it did).

    """

    positions: FloatArray
    converged: bool
    iterations: int
    position_error_m: float
    orientation_error_rad: float
    message: str


def pose_error(pose: FloatArray, target: FloatArray) -> FloatArray:
    """
    Body-frame error ``[log(R^T R_d); R^T (p_d - p)]`` of a pose against a target.

    Parameters
    ----------
    pose, target : numpy.ndarray, shape (4, 4)
        Current and desired tip poses.

    Returns
    -------
    numpy.ndarray, shape (6,)
        Rotation vector [rad] and position difference [m], both in the current tip frame.

    """
    rotation_t = pose[:3, :3].T
    error = np.empty(6)
    error[:3] = rotation_vector_from_matrix(rotation_t @ target[:3, :3])
    error[3:] = rotation_t @ (target[:3, 3] - pose[:3, 3])
    return error


def solve_ik(model: ArmModel, target: ArrayLike, initial: ArrayLike | None = None, *,
             position_tolerance_m: float = 1e-6, orientation_tolerance_rad: float = 1e-6,
             orientation_weight: float = 1.0, max_iterations: int = 200,
             damping: float = 1e-3, max_step: float = 0.5, restarts: int = 0, seed: int = 0,
             raise_on_failure: bool = False) -> IkResult:
    """
    Joint positions that put the tip at ``target``, within the joint limits.

    Parameters
    ----------
    model : ArmModel
        The chain.
    target : array_like, shape (4, 4)
        Desired tip pose in the reference frame.
    initial : array_like, shape (n,), optional
        Starting joint positions (default: home), clamped into the limits.
    position_tolerance_m, orientation_tolerance_rad : float
        Convergence thresholds on the position [m] and orientation [rad] errors.
    orientation_weight : float
        Weight ``w_o`` of the orientation error [m/rad]; 0 solves for position only (the
        orientation tolerance is then ignored), e.g. for arms with fewer than 6 joints.
    max_iterations : int
        Iteration budget per start.
    damping : float
        Initial damping ``lambda``; adapted every iteration.
    max_step : float
        Largest change of any joint in one iteration [rad or m].
    restarts : int
        Extra starts from random positions (seeded by ``seed``, inside the limits or within
        +-pi of home) if the first start does not converge.
    seed : int
        Seed of the restart positions.
    raise_on_failure : bool
        Raise ``ConvergenceError`` instead of returning a non-converged result.

    Returns
    -------
    IkResult
        The best solution found; ``converged`` says whether it meets the tolerances.

    Raises
    ------
    ShapeError
        If ``target`` or ``initial`` has the wrong shape or is not finite.
    ValueError
        If a tolerance, weight or budget is out of range.
    ConvergenceError
        Only with ``raise_on_failure=True`` and no converged solution.

    """
    chain = chain_for(model)
    goal = np.asarray(target, dtype=np.float64)
    if goal.shape != (4, 4) or not np.all(np.isfinite(goal)):
        raise ShapeError(f'target: expected a finite (4, 4) transform, got shape {goal.shape}')
    rotation = goal[:3, :3]
    if np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-6 or np.linalg.det(rotation) <= 0:
        raise ShapeError('target: expected a rotation matrix in the upper-left 3x3 block, got '
                         'a matrix that is not orthonormal with determinant +1')
    for label, value in (('position_tolerance_m', position_tolerance_m),
                         ('orientation_tolerance_rad', orientation_tolerance_rad),
                         ('damping', damping), ('max_step', max_step)):
        if not value > 0.0 or not math.isfinite(value):
            raise ValueError(f'{label}: expected a positive number, got {value!r}')
    if not orientation_weight >= 0.0 or not math.isfinite(orientation_weight):
        raise ValueError(f'orientation_weight: expected a number >= 0, got {orientation_weight!r}')
    if int(max_iterations) < 1 or int(restarts) < 0:
        raise ValueError(f'max_iterations, restarts: expected >= 1 and >= 0, got '
                         f'{max_iterations!r}, {restarts!r}')
    lower, upper = model.lower, model.upper
    if initial is None:
        start = model.home.copy()
    else:
        start = np.asarray(initial, dtype=np.float64)
        if start.shape != (model.dof,) or not np.all(np.isfinite(start)):
            raise ShapeError(f'initial: expected {model.dof} finite positions, got '
                             f'shape {start.shape}')
    starts = [np.clip(start, lower, upper)]
    rng = np.random.default_rng(seed)
    for _ in range(int(restarts)):
        low = np.where(np.isfinite(lower), lower, model.home - math.pi)
        high = np.where(np.isfinite(upper), upper, model.home + math.pi)
        starts.append(rng.uniform(low, high))
    weights = np.array([orientation_weight] * 3 + [1.0] * 3)
    best = None
    iterations = 0
    for begin in starts:
        result = _solve_from(chain, goal, begin, lower, upper, weights, position_tolerance_m,
                             orientation_tolerance_rad, orientation_weight > 0.0,
                             int(max_iterations), damping, max_step)
        iterations += result.iterations
        if best is None or _rank(result) < _rank(best):
            best = result
        if result.converged:
            break
    best = IkResult(best.positions, best.converged, iterations, best.position_error_m,
                    best.orientation_error_rad, best.message)
    if raise_on_failure and not best.converged:
        raise ConvergenceError(f'inverse kinematics: {best.message}')
    return best


def _rank(result: IkResult) -> tuple[bool, float]:
    """Sort key: converged first, then the smaller total error."""
    return (not result.converged, result.position_error_m + result.orientation_error_rad)


def _solve_from(chain: KinematicChain, goal: FloatArray, start: FloatArray, lower: FloatArray,
                upper: FloatArray, weights: FloatArray, position_tolerance: float,
                orientation_tolerance: float, use_orientation: bool, max_iterations: int,
                damping: float, max_step: float) -> IkResult:
    """One Levenberg-Marquardt run from ``start``."""
    n = chain.dof
    q = start.copy()
    pose, jacobian_s = chain.pose_and_space_jacobian(q)
    error = pose_error(pose, goal)
    cost = float(error @ (weights * error))
    lam = damping
    reason = f'iteration limit ({max_iterations}) reached'
    iteration = 0
    while iteration < max_iterations:
        if _within(error, position_tolerance, orientation_tolerance, use_orientation):
            break
        iteration += 1
        jacobian_b = _error_jacobian(error) @ _body_from_space(pose, jacobian_s)
        weighted = jacobian_b.T * weights
        normal = weighted @ jacobian_b
        gradient = weighted @ error
        step = np.linalg.solve(normal + (lam * lam) * np.eye(n), gradient)
        if float(np.abs(step).max()) > max_step:
            # Too long for the linearisation: more damping (trust region) rather than a
            # shortened step, which near singularities points along the poorly observed
            # directions and crawls.
            lam = max(lam * 4.0, 1e-3)
            if lam > MAX_DAMPING:
                break
            continue
        candidate = np.clip(q + step, lower, upper)
        if np.array_equal(candidate, q):
            lam *= 4.0
        else:
            new_pose, new_jacobian = chain.pose_and_space_jacobian(candidate)
            new_error = pose_error(new_pose, goal)
            new_cost = float(new_error @ (weights * new_error))
            residual = error - jacobian_b @ (candidate - q)
            predicted = cost - float(residual @ (weights * residual))
            if new_cost < cost:
                # Nielsen's update: damping follows how well the linear model predicted.
                ratio = (cost - new_cost) / predicted if predicted > 0.0 else 0.0
                lam = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * ratio - 1.0) ** 3), MIN_DAMPING)
                q, pose, jacobian_s, error, cost = (candidate, new_pose, new_jacobian,
                                                    new_error, new_cost)
            else:
                lam *= 4.0
        if lam > MAX_DAMPING:
            reason = ('no further progress (stalled at a joint limit, a singularity or the '
                      'edge of the workspace: the target is probably unreachable)')
            break
    position_error = float(np.linalg.norm(error[3:]))
    orientation_error = float(np.linalg.norm(error[:3]))
    converged = _within(error, position_tolerance, orientation_tolerance, use_orientation)
    if converged:
        message = f'converged in {iteration} iterations'
    else:
        message = (f'target not reached: {reason}; best position error {position_error:.3g} m '
                   f'(tolerance {position_tolerance:g}), orientation error '
                   f'{orientation_error:.3g} rad (tolerance {orientation_tolerance:g}'
                   f'{"" if use_orientation else ", not used"})')
    return IkResult(q, converged, iteration, position_error, orientation_error, message)


def _within(error: FloatArray, position_tolerance: float, orientation_tolerance: float,
            use_orientation: bool) -> bool:
    """Tell whether the error meets the tolerances."""
    if float(np.linalg.norm(error[3:])) > position_tolerance:
        return False
    return not use_orientation or float(np.linalg.norm(error[:3])) <= orientation_tolerance


def _error_jacobian(error: FloatArray) -> FloatArray:
    """
    Map from the body twist to the change of the error ``[log(R^T R_d); R^T (p_d - p)]``.

    To first order ``e(q + dq) = e(q) - M J_b dq`` with
    ``M = [[I - [e_R]x / 2 + k(|e_R|) [e_R]x^2, 0], [-[e_p]x, I]]`` (the inverse Jacobian of the
    SO(3) logarithm, checked against finite differences in the tests); at zero error ``M = I``.

    """
    out = np.eye(6)
    rotation = error[:3]
    angle = float(np.linalg.norm(rotation))
    hat = skew(rotation)
    if angle < 1e-6:
        factor = 1.0 / 12.0
    else:
        factor = (1.0 / angle ** 2
                  - (1.0 + math.cos(angle)) / (2.0 * angle * math.sin(angle)))
    out[:3, :3] = np.eye(3) - 0.5 * hat + factor * (hat @ hat)
    out[3:, :3] = -skew(error[3:])
    return out


def _body_from_space(pose: FloatArray, jacobian_s: FloatArray) -> FloatArray:
    """``J_b = Ad(T^-1) J_s`` for one pose, shape (6, n)."""
    rotation_t = pose[:3, :3].T
    position = pose[:3, 3]
    angular = rotation_t @ jacobian_s[:3]
    linear = rotation_t @ (jacobian_s[3:] - np.cross(position, jacobian_s[:3], axis=0))
    return np.vstack([angular, linear])
