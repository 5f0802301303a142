"""Link sag under gravity is found in the arcs, named, and grows the accuracy estimate."""

import math

import numpy as np
import pytest

from screw_calib.core.identification import (
    estimate_accuracy, IdentificationConfig, identify_recording)
from screw_calib.core.identification.arm_checks import sag_harmonics
from screw_calib.core.kinematics import (
    ArmModel, best_rotation, gravity_in_reference, gravity_torques, invert_transform, Joint,
    ranger_mark1, revolute, tip_pose_from_joints, workspace_poses)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import (
    ArmErrorModel, sensor_profile, simulate_recording, SimulationConfig)

#: Compliance planted [rad/(N m)] under a 1 kg load: the hobby profile's.
COMPLIANCE = 2e-3
#: The Ranger's most loaded joint: 8-12 sigma on seed 0-1 recordings, its estimate 0-27 % low
#: (joint_2, at 5-8 sigma, sits too near the threshold for a test).
LOADED = ('joint_3',)
KAPPA_TOLERANCE = 0.4


@pytest.fixture(scope='module')
def arm():
    model, base = ranger_mark1()
    return model, gravity_in_reference(base)


def _identify(arm, arm_errors: ArmErrorModel) -> tuple:
    model, gravity = arm
    recording = simulate_recording(model, gravity, plan_calibration(model.home, ArcProtocol()),
                                   config=SimulationConfig(seed=0),
                                   imu_errors=sensor_profile('ideal', 0).imu,
                                   arm_errors=arm_errors)
    config = IdentificationConfig(estimate_sensor_terms=False, discover_order=False)
    return recording, config, identify_recording(recording, config)


@pytest.fixture(scope='module')
def rigid(arm):
    return _identify(arm, ArmErrorModel())


@pytest.fixture(scope='module')
def sagging(arm):
    return _identify(arm, ArmErrorModel(compliance_rad_per_nm=COMPLIANCE, tip_mass_kg=1.0))


def test_gravity_torques_are_the_moments_about_the_current_axes_and_the_slide_force() -> None:
    # A revolute base about z, a prismatic slide along its x, an elbow about y: the torque of
    # each revolute joint from the moment about its moved axis, the slide's from the force.
    model = ArmModel([revolute('base', [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]),
                      Joint(name='slide', type='prismatic', axis=np.array([1.0, 0.0, 0.0]),
                            point=np.zeros(3), home=0.0),
                      revolute('elbow', [0.0, 1.0, 0.0], [0.3, 0.0, 0.1])])
    gravity = np.array([0.2, -0.5, -9.8])
    q = np.random.default_rng(5).uniform(-1.0, 1.0, size=(20, 3))
    torques = gravity_torques(model, q, gravity, 1.5)
    weight = 1.5 * gravity
    for row, position in zip(torques, q):
        tip = tip_pose_from_joints(model, position[None, :])[0, :3, 3]
        base_turn = tip_pose_from_joints(ArmModel(model.joints[:1]), position[None, :1])[0]
        slide = base_turn[:3, :3] @ model.joints[1].axis
        moved = tip_pose_from_joints(ArmModel(model.joints[:2]), position[None, :2])[0]
        elbow_axis = moved[:3, :3] @ model.joints[2].axis
        elbow_point = moved[:3, :3] @ model.joints[2].point + moved[:3, 3]
        expected = [np.cross(tip, weight)[2], slide @ weight,
                    np.cross(tip - elbow_point, weight) @ elbow_axis]
        np.testing.assert_allclose(row, expected, atol=1e-12)


def test_sag_harmonics_are_the_specific_force_change_of_the_deflection() -> None:
    # One horizontal joint, the IMU 0.4 m off the axis; gravity across it.
    axis = np.array([0.0, 1.0, 0.0])
    point = np.array([-0.4, 0.0, 0.05])
    gravity = np.array([0.0, 0.0, -9.81])
    model = ArmModel([revolute('j', axis, point)])
    dq = np.linspace(-0.3, 0.3, 7)
    kappa = 1e-5
    torque = gravity_torques(model, dq[:, None], gravity, 1.0)[:, 0]

    # The IMU frame at home is the reference: the specific force of gravity at link angle q.
    def specific_force(q):
        rotation = tip_pose_from_joints(model, q[:, None])[:, :3, :3]
        return -np.einsum('kji,j->ki', rotation, gravity)
    # The encoder reads dq; the link is at dq - kappa tau.
    change = specific_force(dq - kappa * torque) - specific_force(dq)
    constant, cos2, sin2 = sag_harmonics(axis, point, gravity)
    column = constant + np.outer(np.cos(2.0 * dq), cos2) + np.outer(np.sin(2.0 * dq), sin2)
    # First order in the deflection (4e-5 rad here): equal to well within 1 % of the column.
    np.testing.assert_allclose(change, kappa * column, atol=1e-2 * kappa * 9.81)
    assert np.max(np.abs(column)) > 1.0


def test_rigid_arm_gives_no_sag_warning(rigid):
    _, _, result = rigid
    assert not any('link sag' in w for w in result.warnings)
    assert all(j.sag_kappa == 0.0 for j in result.joints)
    for name, figures in result.metadata['compliance'].items():
        if math.isfinite(figures['kappa_rad_per_nm_kg']):
            assert abs(figures['kappa_rad_per_nm_kg']) < 5.0 * figures['kappa_std'], name


def test_sagging_joints_are_named_with_their_compliance(sagging):
    _, _, result = sagging
    warned = {w.split(':')[0] for w in result.warnings if 'link sag under gravity' in w}
    assert warned >= set(LOADED)
    assert 'joint_1' not in warned
    for joint in result.joints:
        if joint.name in LOADED:
            assert joint.sag_kappa == pytest.approx(COMPLIANCE, rel=KAPPA_TOLERANCE)


def test_estimate_grows_to_the_error_on_the_sagging_arm(arm, rigid, sagging):
    model, gravity = arm
    recording, config, result = sagging
    estimate = estimate_accuracy(result, recording, config=config)
    rigid_estimate = estimate_accuracy(rigid[2], rigid[0], config=rigid[1])
    assert any('link sag under gravity' in line for line in estimate.basis)
    # The truth in use: the identified tip at the encoder readings against the true tip at
    # the links behind them, in the frame of the IMU at home.
    readings = workspace_poses(model, 200, 0.5, 0)
    links = ArmErrorModel(compliance_rad_per_nm=COMPLIANCE).sagged_links(
        model, readings, gravity)
    true_tip = (invert_transform(tip_pose_from_joints(model, model.home[None, :])[0])
                @ tip_pose_from_joints(model, links))[:, :3, 3]
    tip = tip_pose_from_joints(result.model, readings)[:, :3, 3]
    error = tip @ best_rotation(tip, true_tip).T - true_tip
    truth = 1e3 * math.sqrt(float(np.mean(np.sum(error ** 2, axis=1))))
    # Seed 0 measures a truth of 3.1 mm and an estimate of 0.85 of it; the rigid arm's
    # estimate (0.2 mm) would be 13 times too small.
    assert 0.5 <= estimate.tip_rms_mm / truth <= 2.0
    assert estimate.tip_rms_mm > 10.0 * rigid_estimate.tip_rms_mm


def test_the_sag_fit_rebuilds_the_rows_the_point_fit_solved(monkeypatch) -> None:
    """
    Without the point fit's kept rows, ``joint_compliance`` rebuilds the same rows.

    Behind 13 Hz encoders the point fit reads the fused angle (``angle_fusion``); rows rebuilt
    from the encoder angle alone would give another sag estimate (0.1396 against 0.1401).
    """
    import dataclasses

    from screw_calib.core.identification import arm_checks, pipeline
    from test_data_checks import CONFIG, GRAVITY, MODEL, NOISE, PROTOCOL

    pairs = []

    def both(prep, joint, ranges, kernel, lag_s, fit):
        kept = arm_checks.joint_compliance(prep, joint, ranges, kernel, lag_s, fit)
        rebuilt = arm_checks.joint_compliance(prep, joint, ranges, kernel, lag_s,
                                              dataclasses.replace(fit, pieces=None,
                                                                  point_rows=None))
        pairs.append((kept.kappa, rebuilt.kappa))
        return kept

    monkeypatch.setattr(pipeline, 'joint_compliance', both)
    recording = simulate_recording(MODEL, GRAVITY, plan_calibration(MODEL.home, PROTOCOL), NOISE,
                                   CONFIG, arm_errors=ArmErrorModel(joint_rate_hz=13.0))
    identify_recording(recording)
    kappas = np.array(pairs)
    assert kappas.shape == (3, 2) and np.all(np.isfinite(kappas))
    np.testing.assert_array_equal(kappas[:, 0], kappas[:, 1])
