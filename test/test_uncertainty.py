"""First-order tip uncertainty against a Monte-Carlo of perturbed models."""

import dataclasses

import numpy as np
import pytest
from scipy import stats

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics import (
    aligned_tip_rms_error_mm, ArmModel, axis_orientation_jacobians, drawn_tip_rms_mm,
    joint_tip_covariances, ranger_mark1, revolute, rotation_vector_from_matrix,
    tip_pose_from_joints, tip_position_covariance, workspace_poses, workspace_uncertainty)

AXIS_STD_RAD = np.radians(0.05)
POINT_STD_M = 0.5e-3


def joint_covariances(model: ArmModel, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis covariances perpendicular to each axis, isotropic point covariances (per joint)."""
    axis_cov, point_cov = [], []
    for joint, factor in zip(model.joints, scale):
        across = np.eye(3) - np.outer(joint.axis, joint.axis)
        axis_cov.append((factor * AXIS_STD_RAD) ** 2 * across / 2.0)
        point_cov.append((factor * POINT_STD_M) ** 2 * np.eye(3) / 3.0)
    return np.array(axis_cov), np.array(point_cov)


def drawn_model(model, axis_cov, point_cov, rng: np.random.Generator) -> ArmModel:
    """One model with every joint's axis and point drawn from its covariance."""
    joints = []
    for joint, c_axis, c_point in zip(model.joints, axis_cov, point_cov):
        axis = joint.axis + rng.multivariate_normal(np.zeros(3), c_axis)
        point = joint.point + rng.multivariate_normal(np.zeros(3), c_point)
        joints.append(dataclasses.replace(joint, axis=axis / np.linalg.norm(axis),
                                          point=point))
    return ArmModel(tuple(joints), reference_frame=model.reference_frame,
                    imu_frame=model.imu_frame)


def monte_carlo_rms_mm(model, q, axis_cov, point_cov, draws: int, seed: int) -> np.ndarray:
    """RMS tip displacement [mm] per pose over models drawn from the covariances."""
    rng = np.random.default_rng(seed)
    nominal = tip_pose_from_joints(model, q)[:, :3, 3]
    squared = np.zeros(q.shape[0])
    for _ in range(draws):
        drawn = drawn_model(model, axis_cov, point_cov, rng)
        squared += np.sum((tip_pose_from_joints(drawn, q)[:, :3, 3] - nominal) ** 2, axis=1)
    return 1e3 * np.sqrt(squared / draws)


def test_first_order_sigma_matches_a_monte_carlo_of_perturbed_models():
    model = ranger_mark1()[0]
    # Unequal joints, so that a sigma summing the wrong joints' terms would be seen.
    axis_cov, point_cov = joint_covariances(model, np.array([1.0, 3.0, 0.5, 2.0, 1.0, 0.2]))
    sample = workspace_uncertainty(model, axis_cov, point_cov, n_poses=12, seed=4)
    expected = monte_carlo_rms_mm(model, sample.positions, axis_cov, point_cov, 600, seed=5)
    np.testing.assert_allclose(sample.sigma_mm, expected, rtol=0.12)   # 600 draws: 3 % RMS noise
    assert sample.sigma_mm.min() > 0.1     # a pose away from home moves the tip by > 0.1 mm
    np.testing.assert_allclose(sample.tip_positions,
                               tip_pose_from_joints(model, sample.positions)[:, :3, 3])
    assert np.all(np.abs(sample.positions - model.home) <= 0.5)


def test_point_and_axis_terms_both_count():
    model = ranger_mark1()[0]
    axis_cov, point_cov = joint_covariances(model, np.ones(model.dof))
    q = model.home + np.full((1, model.dof), 0.4)
    both = np.trace(tip_position_covariance(model, q, axis_cov, point_cov)[0])
    axis_only = np.trace(tip_position_covariance(model, q, axis_cov, 0 * point_cov)[0])
    point_only = np.trace(tip_position_covariance(model, q, 0 * axis_cov, point_cov)[0])
    assert axis_only > 0.1 * both and point_only > 0.1 * both
    assert both == pytest.approx(axis_only + point_only, rel=1e-9)
    # At home the tip is the reference origin whatever the screws: no uncertainty.
    at_home = tip_position_covariance(model, model.home[None, :], axis_cov, point_cov)
    assert np.abs(at_home).max() < 1e-18


def test_bad_shapes_are_named():
    model = ranger_mark1()[0]
    axis_cov, point_cov = joint_covariances(model, np.ones(model.dof))
    with pytest.raises(ShapeError, match='axis_covariances'):
        tip_position_covariance(model, model.home[None, :], axis_cov[:2], point_cov)
    with pytest.raises(ShapeError, match='positions'):
        tip_position_covariance(model, model.home, axis_cov, point_cov)
    with pytest.raises(ShapeError, match='n_poses'):
        workspace_uncertainty(model, axis_cov, point_cov, n_poses=0)


def test_orientation_jacobian_predicts_the_rotation_of_a_tilted_axis():
    model = ranger_mark1()[0]
    q = model.home + np.array([[0.3, -0.2, 0.4, 0.1, -0.3, 0.5],
                               [-0.4, 0.3, -0.2, 0.2, 0.1, -0.3]])
    jacobians = axis_orientation_jacobians(model, q)
    assert jacobians.shape == (model.dof, 2, 3, 3)
    for index in (0, 2, 4):
        joint = model.joints[index]
        tilted = joint.axis + 1e-4 * np.cross(joint.axis, [0.3, 0.5, 0.8])
        tilted /= np.linalg.norm(tilted)
        joints = list(model.joints)
        joints[index] = dataclasses.replace(joint, axis=tilted)
        moved = ArmModel(tuple(joints), reference_frame=model.reference_frame,
                         imu_frame=model.imu_frame)
        before = tip_pose_from_joints(model, q)[:, :3, :3]
        after = tip_pose_from_joints(moved, q)[:, :3, :3]
        for k in range(q.shape[0]):
            actual = rotation_vector_from_matrix(after[k] @ before[k].T)
            predicted = jacobians[index, k] @ (tilted - joint.axis)
            assert np.linalg.norm(actual) > 1e-6          # the tilt turns the tip
            np.testing.assert_allclose(predicted, actual, atol=1e-3 * np.linalg.norm(actual))


def test_joint_terms_add_up_to_the_tip_covariance_and_the_sample_is_the_metrics():
    model = ranger_mark1()[0]
    axis_cov, point_cov = joint_covariances(model, np.array([1.0, 3.0, 0.5, 2.0, 1.0, 0.2]))
    q = workspace_poses(model, 5, 0.5, seed=3)
    terms = joint_tip_covariances(model, q, axis_cov, point_cov)
    assert terms.shape == (model.dof, 2, 5, 3, 3)
    np.testing.assert_allclose(terms.sum(axis=(0, 1)),
                               tip_position_covariance(model, q, axis_cov, point_cov))
    assert np.array_equal(q, workspace_uncertainty(model, axis_cov, point_cov, n_poses=5,
                                                   seed=3).positions)


def test_drawn_tip_rms_of_an_isotropic_point_follows_the_chi_distribution():
    # One joint about z through c, turned by pi: the tip (the origin) moves by (I - R) dc =
    # 2 (dc_x, dc_y, 0), so with dc ~ N(0, s^2 I) the tip error is 2 s times chi with 2 dof.
    model = ArmModel((revolute('j', [0.0, 0.0, 1.0], [0.3, 0.1, 0.0]),))
    std_m = 1e-3
    drawn = drawn_tip_rms_mm(model, [[np.pi]], np.zeros((1, 3, 3)),
                             std_m ** 2 * np.eye(3)[None], draws=4000, seed=2, aligned=False)
    assert drawn.shape == (4000,)
    scale_mm = 2e3 * std_m
    assert stats.kstest(drawn, stats.chi(2, scale=scale_mm).cdf).pvalue > 1e-3
    # Neither three dof (the component along the axis moves nothing) nor a wrong scale fits.
    assert stats.kstest(drawn, stats.chi(3, scale=scale_mm).cdf).pvalue < 1e-6
    assert stats.kstest(drawn, stats.chi(2, scale=1.2 * scale_mm).cdf).pvalue < 1e-6


def test_drawn_tip_rms_matches_models_drawn_and_compared_as_the_truth_is():
    model = ranger_mark1()[0]
    axis_cov, point_cov = joint_covariances(model, np.array([1.0, 3.0, 0.5, 2.0, 1.0, 0.2]))
    poses, pose_seed = 60, 3
    rng = np.random.default_rng(5)
    compared = []
    for _ in range(300):
        drawn = drawn_model(model, axis_cov, point_cov, rng)
        compared.append(aligned_tip_rms_error_mm(model, drawn, poses, 0.5, pose_seed))
    compared = np.array(compared)
    q = workspace_poses(model, poses, 0.5, pose_seed)
    aligned = drawn_tip_rms_mm(model, q, axis_cov, point_cov, draws=4000, seed=1)
    unaligned = drawn_tip_rms_mm(model, q, axis_cov, point_cov, draws=4000, seed=1,
                                 aligned=False)
    # 300 exact comparisons: about 3 % scatter on the mean square, 5 % on the deciles.
    assert np.mean(aligned ** 2) == pytest.approx(np.mean(compared ** 2), rel=0.1)
    np.testing.assert_allclose(np.percentile(aligned, [10, 50, 90]),
                               np.percentile(compared, [10, 50, 90]), rtol=0.12)
    # The frame rotation the alignment takes off is seen (about 25 % of the mean square) ...
    assert np.mean(unaligned ** 2) > 1.15 * np.mean(compared ** 2)
    # ... and without it the mean square is the first-order tip covariance's trace.
    expected = np.mean(np.trace(tip_position_covariance(model, q, axis_cov, point_cov),
                                axis1=1, axis2=2))
    assert np.mean(unaligned ** 2) == pytest.approx(1e6 * expected, rel=0.05)
    with pytest.raises(ShapeError, match='draws'):
        drawn_tip_rms_mm(model, q, axis_cov, point_cov, draws=0)
