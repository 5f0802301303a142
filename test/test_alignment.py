"""Mount-free accuracy measures: best rotation, line alignment and invariants, aligned tip RMS."""

from __future__ import annotations

import numpy as np
import pytest

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics import (
    align_lines, aligned_axis_errors_deg, aligned_tip_rms_error_mm, ArmModel, axis_errors_deg,
    best_rotation, line_invariants, ranger_mark1, revolute, rotation_about_axis, tip_rms_error_mm)
from screw_calib.nodes.calibration.outputs import truth_errors

ROTATION = rotation_about_axis(np.array([1.0, 2.0, 2.0]) / 3.0, 0.4)


def _rotated(model: ArmModel, rotation: np.ndarray) -> ArmModel:
    """Write the same chain in a frame rotated by ``rotation^T`` about the origin."""
    joints = [revolute(j.name, rotation.T @ j.axis, rotation.T @ j.point, home=j.home)
              for j in model.joints]
    return ArmModel(joints)


def test_best_rotation_recovers_a_rotation_and_never_reflects() -> None:
    rng = np.random.default_rng(1)
    source = rng.standard_normal((6, 3))
    assert np.allclose(best_rotation(source, source @ ROTATION.T), ROTATION, atol=1e-12)
    mirrored = source * np.array([1.0, 1.0, -1.0])
    assert np.linalg.det(best_rotation(source, mirrored)) == pytest.approx(1.0)
    with pytest.raises(ShapeError, match='source, target'):
        best_rotation(source, source[:2])


def test_align_lines_undoes_a_rigid_motion_and_reports_what_is_left() -> None:
    true_axes = np.eye(3)[[1, 2, 0]]
    true_points = np.array([[0.85, 0.0, 1.45]] * 3)
    shift = np.array([0.03, -0.02, 0.05])
    axes = true_axes @ ROTATION
    points = (true_points - shift) @ ROTATION
    exact = align_lines(axes, points, true_axes, true_points)
    assert np.allclose(exact.rotation, ROTATION, atol=1e-12)  # rows a_i = ROTATION^T b_i
    assert np.allclose(exact.axis_errors_deg, 0.0, atol=1e-6)
    assert np.allclose(exact.line_errors_mm, 0.0, atol=1e-9)
    # Move one line 4 mm off the common point, perpendicular to its axis: the error shows there.
    moved = points.copy()
    moved[0] += 0.004 * (true_axes[1] @ ROTATION)
    off = align_lines(axes, moved, true_axes, true_points)
    assert off.line_errors_mm.max() > 1.0
    assert off.line_errors_mm.max() < 4.0 + 1e-9


def test_line_invariants_of_known_lines() -> None:
    axes = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    points = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.02], [0.0, 0.03, 0.04]])
    angles, distances = line_invariants(axes, points)
    assert angles[0, 1] == pytest.approx(90.0)
    assert angles[0, 2] == pytest.approx(0.0)
    assert distances[0, 1] == pytest.approx(20.0)
    assert distances[0, 2] == pytest.approx(50.0)
    assert distances[1, 2] == pytest.approx(20.0)
    # Unchanged by a rigid motion.
    moved = line_invariants(axes @ ROTATION.T, points @ ROTATION.T + 0.1)
    assert np.allclose(moved[0], angles) and np.allclose(moved[1], distances)


def test_aligned_tip_rms_ignores_a_rotated_reference_frame_but_not_a_wrong_point() -> None:
    truth, _ = ranger_mark1()
    rotated = _rotated(truth, rotation_about_axis(np.array([0.0, 0.0, 1.0]), 0.02))
    assert tip_rms_error_mm(rotated, truth) > 1.0
    assert aligned_tip_rms_error_mm(rotated, truth) < 1e-6
    joints = list(truth.joints)
    first = joints[1]
    perpendicular = np.cross(first.axis, [0.0, 0.0, 1.0])
    perpendicular /= np.linalg.norm(perpendicular)
    joints[1] = revolute(first.name, first.axis, first.point + 0.002 * perpendicular,
                         home=first.home)
    assert aligned_tip_rms_error_mm(ArmModel(joints), truth) > 0.2


def test_aligned_axis_errors_ignore_a_rotated_reference_frame_but_not_a_turned_axis() -> None:
    truth, _ = ranger_mark1()
    rotated = _rotated(truth, rotation_about_axis(np.array([0.0, 0.0, 1.0]), 0.02))
    # As identified every axis not along z is turned by up to the frame's 0.02 rad.
    assert axis_errors_deg(rotated, truth).max() > 0.5
    assert aligned_axis_errors_deg(rotated, truth).max() < 1e-6
    joints = list(truth.joints)
    turned = rotation_about_axis(np.cross(joints[3].axis, [1.0, 0.0, 0.0]), 0.01) @ joints[3].axis
    joints[3] = revolute(joints[3].name, turned, joints[3].point, home=joints[3].home)
    errors = aligned_axis_errors_deg(ArmModel(joints), truth)
    # One axis turned by 0.57 deg: the best frame rotation takes only part of it away.
    assert errors[3] > 0.2 and errors[3] == errors.max()


def test_calibrate_truth_errors_give_the_tip_error_before_and_after_the_frame_rotation() -> None:
    truth, _ = ranger_mark1()
    rotated = _rotated(truth, rotation_about_axis(np.array([0.0, 0.0, 1.0]), 0.02))
    errors = truth_errors(rotated, truth)
    assert errors['tip_rms_mm'] == pytest.approx(tip_rms_error_mm(rotated, truth))
    assert errors['tip_rms_mm'] > 1.0
    assert errors['aligned_tip_rms_mm'] < 1e-6
