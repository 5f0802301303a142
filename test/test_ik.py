"""Damped-least-squares inverse kinematics: round trips, limits, unreachable targets."""

import dataclasses

import numpy as np
import pytest

from screw_calib.core.errors import ConvergenceError, ShapeError
from screw_calib.core.kinematics import (
    ArmModel, body_jacobian, invert_transform, ranger_mark1, seven_dof_arm, thesis_table_5_1_arm,
    tip_pose_from_joints)
from screw_calib.core.kinematics.ik import _error_jacobian, IkResult, pose_error, solve_ik


def check_reaches(model: ArmModel, result: IkResult, target: np.ndarray) -> None:
    """Check the returned positions really put the tip at the target (independent FK)."""
    assert result.converged, result.message
    reached = tip_pose_from_joints(model, result.positions)
    difference = invert_transform(reached) @ target
    assert np.linalg.norm(difference[:3, 3]) <= 1e-6
    np.testing.assert_allclose(difference[:3, :3], np.eye(3), atol=2e-6)
    assert result.position_error_m <= 1e-6 and result.orientation_error_rad <= 1e-6


@pytest.mark.parametrize('make', [lambda: ranger_mark1()[0], lambda: seven_dof_arm()[0]])
def test_round_trip_from_home(make):
    model = make()
    rng = np.random.default_rng(42)
    for _ in range(10):
        q = model.home + rng.uniform(-0.8, 0.8, model.dof)
        target = tip_pose_from_joints(model, q)
        result = solve_ik(model, target, restarts=3)
        check_reaches(model, result, target)
        assert 0 < result.iterations <= 4 * 200
        assert 'converged' in result.message


def test_round_trip_of_a_far_pose_with_restarts():
    model = ranger_mark1()[0]
    rng = np.random.default_rng(3)
    q = model.home + rng.uniform(-2.5, 2.5, model.dof)
    target = tip_pose_from_joints(model, q)
    check_reaches(model, solve_ik(model, target, restarts=8, seed=1), target)


def test_already_at_target_takes_no_iteration():
    model = ranger_mark1()[0]
    result = solve_ik(model, np.eye(4))
    assert result.converged and result.iterations == 0
    np.testing.assert_array_equal(result.positions, model.home)


def test_position_only_for_a_five_joint_arm():
    model = thesis_table_5_1_arm()
    rng = np.random.default_rng(5)
    for _ in range(5):
        target = tip_pose_from_joints(model, rng.uniform(-0.6, 0.6, 5))
        target[:3, :3] = np.eye(3)      # orientation not reachable in general, ignored
        result = solve_ik(model, target, orientation_weight=0.0, restarts=2)
        assert result.converged, result.message
        reached = tip_pose_from_joints(model, result.positions)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= 1e-6


def test_unreachable_target_is_a_clear_failure_result():
    model = ranger_mark1()[0]
    target = np.eye(4)
    target[:3, 3] = [5.0, 0.0, 0.0]            # far outside a ~1.5 m arm's reach
    result = solve_ik(model, target)
    assert not result.converged
    assert result.position_error_m > 3.0
    assert 'target not reached' in result.message
    reached = tip_pose_from_joints(model, result.positions)
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) == pytest.approx(
        result.position_error_m, rel=1e-9)
    with pytest.raises(ConvergenceError, match='target not reached'):
        solve_ik(model, target, raise_on_failure=True)


def test_joint_limits_are_respected_and_can_make_a_target_unreachable():
    model = ranger_mark1()[0]
    limited = ArmModel(tuple(dataclasses.replace(j, lower=j.home - 0.3, upper=j.home + 0.3)
                             for j in model.joints))
    inside = tip_pose_from_joints(limited, limited.home + 0.2)
    result = solve_ik(limited, inside)
    check_reaches(limited, result, inside)
    assert np.all(result.positions >= limited.lower) and np.all(result.positions <= limited.upper)
    outside = tip_pose_from_joints(limited, limited.home + np.array([1.0, 0, 0, 0, 0, 0]))
    result = solve_ik(limited, outside, restarts=2)
    assert not result.converged
    assert np.all(result.positions >= limited.lower - 1e-15)
    assert np.all(result.positions <= limited.upper + 1e-15)
    # Without the limits, the same target is reachable.
    check_reaches(model, solve_ik(model, outside), outside)


def test_bad_arguments():
    model = ranger_mark1()[0]
    with pytest.raises(ShapeError, match='target'):
        solve_ik(model, np.eye(3))
    with pytest.raises(ShapeError, match='target'):
        solve_ik(model, np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(ShapeError, match='initial'):
        solve_ik(model, np.eye(4), initial=[0.0] * 5)
    with pytest.raises(ValueError, match='damping'):
        solve_ik(model, np.eye(4), damping=0.0)
    with pytest.raises(ValueError, match='orientation_weight'):
        solve_ik(model, np.eye(4), orientation_weight=-1.0)


def test_pose_error_is_zero_at_the_target_and_first_order_in_the_body_twist():
    model = ranger_mark1()[0]
    q = model.home + 0.3
    pose = tip_pose_from_joints(model, q)
    np.testing.assert_allclose(pose_error(pose, pose), np.zeros(6), atol=1e-15)
    rng = np.random.default_rng(1)
    dq = rng.normal(size=6) * 1e-6
    predicted = body_jacobian(model, q) @ dq
    np.testing.assert_allclose(pose_error(pose, tip_pose_from_joints(model, q + dq)), predicted,
                               atol=1e-11)


def test_error_linearisation_matches_finite_differences():
    model = ranger_mark1()[0]
    rng = np.random.default_rng(12)
    goal = tip_pose_from_joints(model, model.home + rng.uniform(-1, 1, 6))
    q = model.home + rng.uniform(-1, 1, 6)
    error = pose_error(tip_pose_from_joints(model, q), goal)
    assert np.linalg.norm(error[:3]) > 0.3      # a large error: M differs from I
    step = 1e-6
    numeric = np.empty((6, 6))
    for i in range(6):
        delta = np.zeros(6)
        delta[i] = step
        numeric[:, i] = (pose_error(tip_pose_from_joints(model, q + delta), goal)
                         - pose_error(tip_pose_from_joints(model, q - delta), goal)) / (2 * step)
    np.testing.assert_allclose(-_error_jacobian(error) @ body_jacobian(model, q), numeric,
                               atol=1e-8)
