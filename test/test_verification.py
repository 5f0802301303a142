"""Verification of a model on multi-joint moves and holds (core.identification.verify_model)."""

import math

import numpy as np
import pytest

from screw_calib.core.errors import DataError
from screw_calib.core.identification import verify_model
from screw_calib.core.kinematics import (
    ArmModel, gravity_in_reference, Joint, ranger_mark1, rotation_about_axis,
    tip_pose_from_joints)
from screw_calib.core.recording import Recording
from screw_calib.core.sensors import ideal_imu

RATE_HZ = 400.0


def minimum_jerk(t, t0, duration, start, end):
    """Rest-to-rest minimum-jerk move of every column from ``start`` to ``end``."""
    tau = np.clip((t - t0) / duration, 0.0, 1.0)[:, None]
    s = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
    ds = 30 * tau ** 2 * (1 - tau) ** 2 / duration
    dds = 60 * tau * (1 - 3 * tau + 2 * tau ** 2) / duration ** 2
    span = (end - start)[None, :]
    return start + s * span, ds * span, dds * span


def multi_joint_recording(model, gravity, poses, move_s=1.5, hold_s=1.0):
    """Home rest, then moves through ``poses`` (offsets from home) with holds, back home."""
    home = model.home
    targets = [home] + [home + np.asarray(p) for p in poses] + [home]
    duration = 1.0 + (len(targets) - 1) * (move_s + hold_s)
    t = np.arange(int(duration * RATE_HZ)) / RATE_HZ
    q = np.tile(home, (t.size, 1))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    for k in range(1, len(targets)):
        t0 = 1.0 + (k - 1) * (move_s + hold_s)
        rows = t >= t0
        q[rows], qd[rows], qdd[rows] = minimum_jerk(t[rows], t0, move_s, targets[k - 1],
                                                    targets[k])
    gyro, accel = ideal_imu(model, q, qd, qdd, gravity)
    stamps = (1_000_000_000 + np.round(t * 1e9)).astype(np.int64)
    return Recording(stamps, gyro, accel, stamps, model.names, q)


@pytest.fixture(scope='module')
def ranger():
    model, base_to_reference = ranger_mark1()
    gravity = gravity_in_reference(base_to_reference)
    poses = [np.array([0.4, -0.3, 0.3, 0.5, -0.4, 0.6]),
             np.array([-0.5, 0.2, -0.35, -0.4, 0.5, -0.5])]
    return model, gravity, poses, multi_joint_recording(model, gravity, poses)


def tilted(model, index, angle_rad):
    """Return the model with joint ``index``'s axis turned by ``angle_rad``."""
    joints = list(model.joints)
    joint = joints[index]
    perpendicular = np.cross(joint.axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(perpendicular) < 0.1:
        perpendicular = np.cross(joint.axis, [1.0, 0.0, 0.0])
    perpendicular /= np.linalg.norm(perpendicular)
    axis = rotation_about_axis(perpendicular, angle_rad) @ joint.axis
    joints[index] = Joint(name=joint.name, type='revolute', axis=axis, point=joint.point,
                          home=joint.home)
    return ArmModel(tuple(joints))


def test_true_model_verifies_at_every_hold_and_move(ranger):
    model, gravity, poses, recording = ranger
    result = verify_model(recording, model, gravity_reference=gravity)
    assert len(result.holds) == len(poses)
    assert len(result.moves) == len(poses) + 1
    assert set(result.moves[0].joints) == set(model.names)
    assert result.orientation_error_deg_max < 0.01
    assert result.rate_residual_rms < 1e-3
    assert result.specific_force_residual_rms < 0.02
    for hold, pose in zip(result.holds, poses):
        np.testing.assert_allclose(hold.positions, model.home + pose, atol=1e-6)


def test_hold_error_is_the_gravity_direction_error_of_the_wrong_model(ranger):
    model, gravity, poses, recording = ranger
    wrong = tilted(model, 0, math.radians(1.5))
    result = verify_model(recording, wrong, gravity_reference=gravity)
    for hold, pose in zip(result.holds, poses):
        q = model.home + pose
        # Independent of the IMU prediction: gravity turned back by each model's FK rotation.
        down_true = tip_pose_from_joints(model, q)[:3, :3].T @ gravity
        down_wrong = tip_pose_from_joints(wrong, q)[:3, :3].T @ gravity
        expected = math.degrees(math.acos(np.clip(
            down_true @ down_wrong / np.linalg.norm(down_true) / np.linalg.norm(down_wrong),
            -1.0, 1.0)))
        assert expected > 0.2
        assert hold.orientation_error_deg == pytest.approx(expected, rel=0.02, abs=0.005)
    assert result.rate_residual_rms > 5 * verify_model(
        recording, model, gravity_reference=gravity).rate_residual_rms


def test_gravity_from_the_home_rest_when_not_given(ranger):
    model, gravity, _, recording = ranger
    result = verify_model(recording, model)
    assert result.gravity_modelled
    assert result.orientation_error_deg_max < 0.01


def test_arcs_at_home_only_give_nothing_to_verify_and_say_so(ranger):
    model, gravity, _, _ = ranger
    recording = multi_joint_recording(model, gravity, [])
    result = verify_model(recording, model, gravity_reference=gravity)
    assert not result.holds
    assert math.isnan(result.orientation_error_deg_rms)
    assert any('hold away from home' in w for w in result.warnings)


def test_model_joint_missing_from_the_recording_is_named(ranger):
    model, gravity, _, recording = ranger
    renamed = Recording(recording.imu_stamp_ns, recording.gyro, recording.accel,
                        recording.joint_stamp_ns, ('a',) + recording.joint_names[1:],
                        recording.joint_positions)
    with pytest.raises(DataError, match=model.names[0]):
        verify_model(renamed, model)


def test_summary_is_plain_types(ranger):
    model, gravity, _, recording = ranger
    summary = verify_model(recording, model, gravity_reference=gravity).to_dict()
    assert summary['holds'] == 2 and summary['moves'] == 3
    assert all(isinstance(h['orientation_error_deg'], float) for h in summary['per_hold'])
