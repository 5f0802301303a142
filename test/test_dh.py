"""Modified-DH table -> screws -> FK equals the DH chain's own FK (thesis table 6.3 arm)."""

import math

import numpy as np
import pytest

from screw_calib.core.errors import ModelError, ShapeError
from screw_calib.core.kinematics import (
    arm_from_modified_dh, DEG, dh_frames, imu_mount_transform, invert_transform, ModifiedDHRow,
    ranger_mark1, RANGER_MARK1_DH, RANGER_MARK1_HOME, seven_dof_arm, space_jacobian,
    tip_pose_from_joints)


def dh_tip(rows, mount: np.ndarray, q: np.ndarray) -> np.ndarray:
    """IMU pose in the DH base frame, straight from the table."""
    return dh_frames(rows, q)[-1] @ mount


def test_ranger_table_6_3_values():
    # Thesis table 6.3 (alpha_{i-1} deg, a_{i-1} m, d_i m) and table 6.4 home.
    table = [(0, 0, 0.2491), (90, 0, 0), (0, 0.5589, 0), (-90, 0.1514, 0.5388), (90, 0, 0),
             (90, 0, 0), (0, 0, 0.2666)]
    assert [(round(r.alpha / DEG, 9), r.a, r.d) for r in RANGER_MARK1_DH] == table
    assert RANGER_MARK1_DH[-1].type == 'fixed'
    assert RANGER_MARK1_HOME == (0.0, 0.63, 1.2109, 0.0, 2.2, 0.0)


@pytest.mark.parametrize('mount', [np.eye(4), imu_mount_transform()])
def test_ranger_screws_fk_equals_dh_fk(mount):
    model, base_to_reference = arm_from_modified_dh(RANGER_MARK1_DH, RANGER_MARK1_HOME,
                                                    imu_mount=mount)
    np.testing.assert_allclose(base_to_reference, dh_tip(RANGER_MARK1_DH, mount,
                                                         np.array(RANGER_MARK1_HOME)), atol=0)
    rng = np.random.default_rng(63)
    q = np.array(RANGER_MARK1_HOME) + rng.uniform(-math.pi, math.pi, (25, 6))
    poses = tip_pose_from_joints(model, q)
    for k in range(len(q)):
        expected = invert_transform(base_to_reference) @ dh_tip(RANGER_MARK1_DH, mount, q[k])
        np.testing.assert_allclose(poses[k], expected, atol=1e-12)


def test_ranger_reference_arm_is_the_dh_conversion():
    model, base_to_reference = ranger_mark1()
    rng = np.random.default_rng(1)
    mount = imu_mount_transform()
    for q in np.array(RANGER_MARK1_HOME) + rng.uniform(-1, 1, (10, 6)):
        np.testing.assert_allclose(
            base_to_reference @ tip_pose_from_joints(model, q),
            dh_tip(RANGER_MARK1_DH, mount, q), atol=1e-12)


def test_seven_dof_arm_screws_fk_equals_dh_fk():
    model, base_to_reference = seven_dof_arm()
    rows = RANGER_MARK1_DH[:-1] + (ModifiedDHRow(-90.0 * DEG, 0.05, 0.12),
                                   ModifiedDHRow(0.0, 0.0, 0.2, type='fixed'))
    rng = np.random.default_rng(7)
    for q in model.home + rng.uniform(-2, 2, (10, 7)):
        np.testing.assert_allclose(base_to_reference @ tip_pose_from_joints(model, q),
                                   dh_tip(rows, imu_mount_transform(), q), atol=1e-12)


def test_prismatic_dh_row():
    rows = (ModifiedDHRow(0.0, 0.0, 0.3), ModifiedDHRow(90 * DEG, 0.2, 0.1, type='prismatic'),
            ModifiedDHRow(-90 * DEG, 0.0, 0.0, theta=0.4),
            ModifiedDHRow(0.0, 0.1, 0.05, type='fixed'))
    home = np.array([0.2, 0.05, -0.3])
    model, base_to_reference = arm_from_modified_dh(rows, home)
    assert [j.type for j in model.joints] == ['revolute', 'prismatic', 'revolute']
    rng = np.random.default_rng(2)
    for q in home + rng.uniform(-0.5, 0.5, (10, 3)):
        np.testing.assert_allclose(base_to_reference @ tip_pose_from_joints(model, q),
                                   dh_tip(rows, np.eye(4), q), atol=1e-12)


def test_dh_screws_are_the_z_axes_of_the_dh_frames():
    model, base_to_reference = ranger_mark1()
    frames = dh_frames(RANGER_MARK1_DH, RANGER_MARK1_HOME)
    reference_rotation = base_to_reference[:3, :3]
    jacobian = space_jacobian(model, model.home)
    for i, joint in enumerate(model.joints):
        np.testing.assert_allclose(reference_rotation @ joint.axis, frames[i, :3, 2], atol=1e-12)
        point_in_base = reference_rotation @ joint.point + base_to_reference[:3, 3]
        # the DH origin lies on the axis through the point
        offset = frames[i, :3, 3] - point_in_base
        np.testing.assert_allclose(np.cross(offset, frames[i, :3, 2]), 0.0, atol=1e-12)
        np.testing.assert_allclose(jacobian[:, i], joint.screw, atol=1e-15)


def test_dh_errors():
    with pytest.raises(ShapeError, match='positions'):
        dh_frames(RANGER_MARK1_DH, [0.0] * 5)
    with pytest.raises(ModelError, match='names'):
        arm_from_modified_dh(RANGER_MARK1_DH, RANGER_MARK1_HOME, names=['a'])
    with pytest.raises(ShapeError, match='imu_mount'):
        arm_from_modified_dh(RANGER_MARK1_DH, RANGER_MARK1_HOME, imu_mount=np.eye(3))
