"""The accuracy estimate against the simulator's truth (core.identification.estimate_accuracy)."""

import dataclasses
import math

import numpy as np
import pytest

from screw_calib.core.identification import accuracy as accuracy_module
from screw_calib.core.identification import (
    assess_accuracy, band_noise, estimate_accuracy, IdentificationConfig, identify_recording,
    ImuCalibration, verify_model)
from screw_calib.core.kinematics import (
    aligned_tip_rms_error_mm, ArmModel, gravity_in_reference, ranger_mark1, rotation_about_axis)
from screw_calib.core.planning import (
    ArcProtocol, plan_calibration, plan_verification, PlanSequence)
from screw_calib.core.recording import Recording
from screw_calib.core.sensors import ideal_imu
from screw_calib.core.simulation import sensor_profile, simulate_recording, SimulationConfig
from screw_calib.io.calibration_file import dumps_calibration, loads_calibration

#: Honest estimate / true tip RMS; bench_accuracy measures 0.82-1.66 on the ideal-IMU cases.
RATIO_BOUNDS = (0.5, 2.0)
#: Accelerometer cross-axis coupling planted as the wrong sensor model (the engine assumes
#: none when it does not estimate the sensor terms).
CROSS_AXIS = 0.02


@pytest.fixture(scope='module')
def arm():
    model, base = ranger_mark1()
    return model, gravity_in_reference(base)


@pytest.fixture(scope='module')
def ideal(arm):
    """Return a seeded ideal-IMU recording of the default arcs and its identification."""
    model, gravity = arm
    profile = sensor_profile('ideal', 0)
    recording = simulate_recording(model, gravity, plan_calibration(model.home, ArcProtocol()),
                                   config=SimulationConfig(seed=0), imu_errors=profile.imu)
    config = IdentificationConfig(estimate_sensor_terms=False)
    return recording, config, identify_recording(recording, config)


def test_estimate_is_within_bounds_of_the_true_tip_rms(arm, ideal):
    model, _ = arm
    recording, config, result = ideal
    estimate = estimate_accuracy(result, recording, config=config)
    truth = aligned_tip_rms_error_mm(result.model, model)
    assert RATIO_BOUNDS[0] <= estimate.tip_rms_mm / truth <= RATIO_BOUNDS[1]
    assert estimate.tip_sigma_rms_mm <= estimate.tip_sigma_p95_mm
    assert estimate.tip_rms_mm == pytest.approx(
        math.sqrt(sum(mm ** 2 for mm in estimate.per_joint_mm.values())))
    assert set(estimate.per_joint_mm) == set(model.names)
    assert estimate.verification_ratio is None
    assert any('no verification motion' in line for line in estimate.basis)


def test_accuracy_section_is_written_and_read_back(ideal):
    _, _, result = ideal
    section = estimate_accuracy(result).to_dict()
    again = loads_calibration(dumps_calibration(result.model, {'accuracy': section}))
    assert again.metadata['accuracy'] == section
    assert section['tip_rms_mm'] > 0.0 and section['poses'] == 200
    # Without the recording the residuals cannot be judged: the basis says so.
    assert any('taken as noise' in line for line in section['basis'])


def test_band_noise_is_the_simulated_white_noise(ideal):
    recording, config, _ = ideal
    gyro, accel = band_noise(recording, config)
    imu = sensor_profile('ideal', 0).imu
    rate = 1000.0
    assert gyro == pytest.approx(imu.gyro_noise_density * math.sqrt(rate), rel=0.1)
    assert accel == pytest.approx(imu.accel_noise_density * math.sqrt(rate), rel=0.1)


def test_a_wrong_sensor_model_makes_the_estimate_grow_with_the_error(arm, ideal, monkeypatch):
    model, _ = arm
    recording, config, result = ideal
    plain = estimate_accuracy(result, recording, config=config)
    coupling = np.eye(3) + CROSS_AXIS * np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    wrong = dataclasses.replace(recording, accel=recording.accel @ coupling.T)
    distorted = identify_recording(wrong, config)
    estimate = estimate_accuracy(distorted, wrong, config=config)
    truth = aligned_tip_rms_error_mm(distorted.model, model)
    assert truth > 3.0 * aligned_tip_rms_error_mm(result.model, model)   # the error is real
    # The all-joint matrix fit sees the coupling itself: estimate / truth 1.59-1.68 on seeds
    # 0-2 (the truth grows 23-32x).
    assert RATIO_BOUNDS[0] <= estimate.tip_rms_mm / truth <= RATIO_BOUNDS[1]
    # The residuals alone see only the part the fit cannot absorb: without the matrix fit
    # they grow the estimate 7.8-8.5x (inflation 1.8-1.9x), to 0.44-0.47 of the truth.
    monkeypatch.setattr(accuracy_module, 'uncorrected_matrix_variances',
                        lambda prep, config: (0.0, 0.0, ()))
    residuals_only = estimate_accuracy(distorted, wrong, config=config)
    assert residuals_only.tip_rms_mm > 4.0 * plain.tip_rms_mm
    assert residuals_only.residual_inflation > 1.5 * plain.residual_inflation
    assert residuals_only.tip_rms_mm < 0.5 * estimate.tip_rms_mm
    assert any('not estimated by the identification (sensor terms off)' in line
               for line in estimate.basis)
    assert any('accelerometer matrix' in warning and 'sensor terms off' in warning
               for warning in estimate.warnings)
    # An IMU without distortion leaves nothing to count or warn about.
    assert not any('sensor terms off' in line for line in plain.basis + plain.warnings)


def test_imu_matrices_applied_from_the_arcs_count_their_own_uncertainty(arm):
    """
    Consumer IMU, arcs alone: the matrices the engine estimates and applies carry an error.

    The corrected recording fits well, so only the matrices' own standard deviations can tell
    (seed 1: the estimate is 0.33 of the truth without them, 0.99 with them).

    """
    model, gravity = arm
    profile = sensor_profile('consumer', 1)
    recording = simulate_recording(model, gravity, plan_calibration(model.home, ArcProtocol()),
                                   config=SimulationConfig(seed=1), imu_errors=profile.imu)
    result = identify_recording(recording)
    assert 'accelerometer matrix' in result.model.metadata['imu']['matrix_terms']
    estimate = assess_accuracy(result, recording)[1]
    truth = aligned_tip_rms_error_mm(result.model, model)
    assert RATIO_BOUNDS[0] <= estimate.tip_rms_mm / truth <= RATIO_BOUNDS[1]
    assert any('estimated from the arcs and applied' in line for line in estimate.basis)


def test_an_imu_calibration_counts_its_own_matrix_uncertainty(ideal):
    """
    Matrices from an ``imu.calibration`` (the IMU pass) are estimates too: their stds count.

    Identity matrices with element stds of 0.02 % and 0.1 %: the estimate grows over the one of
    a calibration without stds, and the growth in tip variance scales with the squared std
    (the stds enter as element variances, as those of matrices estimated from the arcs).
    """
    recording, config, _ = ideal

    def estimate(std: float) -> object:
        calibration = ImuCalibration(
            accel_matrix=np.eye(3), gyro_matrix=np.eye(3), accel_bias=np.zeros(3),
            gyro_bias=np.zeros(3), accel_matrix_std=np.full((3, 3), std),
            gyro_matrix_std=np.full((3, 3), std), source='test')
        with_calibration = dataclasses.replace(config, imu_calibration=calibration)
        result = identify_recording(recording, with_calibration)
        return estimate_accuracy(result, recording, config=with_calibration)

    none, small, large = estimate(math.nan), estimate(2e-4), estimate(1e-3)
    assert not any('imu.calibration and applied' in line for line in none.basis)
    assert any('imu.calibration and applied' in line for line in large.basis)
    assert none.tip_rms_mm < small.tip_rms_mm < large.tip_rms_mm
    growth = (large.tip_rms_mm ** 2 - none.tip_rms_mm ** 2) \
        / (small.tip_rms_mm ** 2 - none.tip_rms_mm ** 2)
    assert growth == pytest.approx(25.0, rel=0.05)


def test_with_the_verification_motion_a_wrong_sensor_model_is_not_under_estimated(arm):
    model, gravity = arm
    profile = sensor_profile('ideal', 0)
    plan = PlanSequence([plan_calibration(model.home, ArcProtocol()),
                         plan_verification(model.home)])
    recording = simulate_recording(model, gravity, plan, config=SimulationConfig(seed=0),
                                   imu_errors=profile.imu)
    coupling = np.eye(3) + CROSS_AXIS * np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    wrong = dataclasses.replace(recording, accel=recording.accel @ coupling.T)
    config = IdentificationConfig(estimate_sensor_terms=False)
    distorted = identify_recording(wrong, config)
    _, estimate = assess_accuracy(distorted, wrong, config)
    truth = aligned_tip_rms_error_mm(distorted.model, model)
    # The coupling counts through the all-joint matrix fit, and in the holds' prediction too:
    # estimate / truth 1.25-1.32 on seeds 0-2, the hold error 1.70-1.76 x its prediction.
    assert RATIO_BOUNDS[0] <= estimate.tip_rms_mm / truth <= RATIO_BOUNDS[1]
    assert not estimate.verification_failed
    # A model wrong beyond that distortion fails the verification (joint_4 turned by 10 deg:
    # 5.8 x the prediction, which holds the distortion's 1 deg at the holds). The points'
    # residual misfit, which the holds cannot see, then counts as without holds.
    bent = tilted(distorted, 3, 10.0)
    failed = estimate_accuracy(bent, wrong, verify_model(
        wrong, bent.model, gravity_reference=bent.gravity_reference), config=config)
    assert failed.verification_failed and 'joint_4' in failed.misfit_joints
    assert any(line.startswith('verification failed: point shares grown') for line in
               failed.basis)


def verification_recording(model, gravity, offsets, move_s=1.5, hold_s=1.0, rate_hz=1000.0):
    """Ideal IMU: home rest, minimum-jerk moves through the offsets with holds, back home."""
    home = model.home
    targets = [home] + [home + np.asarray(p) for p in offsets] + [home]
    t = np.arange(int((1.0 + (len(targets) - 1) * (move_s + hold_s)) * rate_hz)) / rate_hz
    q = np.tile(home, (t.size, 1))
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    for k in range(1, len(targets)):
        rows = t >= 1.0 + (k - 1) * (move_s + hold_s)
        tau = np.clip((t[rows] - t[rows][0]) / move_s, 0.0, 1.0)[:, None]
        span = (targets[k] - targets[k - 1])[None, :]
        q[rows] = targets[k - 1] + tau ** 3 * (10 - 15 * tau + 6 * tau ** 2) * span
        qd[rows] = 30 * tau ** 2 * (1 - tau) ** 2 / move_s * span
        qdd[rows] = 60 * tau * (1 - 3 * tau + 2 * tau ** 2) / move_s ** 2 * span
    gyro, accel = ideal_imu(model, q, qd, qdd, gravity)
    stamps = (1_000_000_000 + np.round(t * 1e9)).astype(np.int64)
    return Recording(stamps, gyro, accel, stamps, model.names, q)


def tilted(result, index, angle_deg=1.0):
    """Return the result with joint ``index``'s axis turned by ``angle_deg``."""
    joints = list(result.model.joints)
    axis = joints[index].axis
    turn = np.cross(axis, [0.0, 0.0, 1.0])
    joints[index] = dataclasses.replace(joints[index], axis=rotation_about_axis(
        turn / np.linalg.norm(turn), math.radians(angle_deg)) @ axis)
    return dataclasses.replace(result, model=ArmModel(tuple(joints), metadata=dict(
        result.model.metadata)))


def verified(result, recording):
    """Return the accuracy estimate of ``result`` with its verification on ``recording``."""
    return estimate_accuracy(result, verification=verify_model(
        recording, result.model, gravity_reference=result.gravity_reference))


@pytest.fixture(scope='module')
def verification(arm):
    model, gravity = arm
    offsets = [np.array([0.4, -0.3, 0.3, 0.5, -0.4, 0.6]),
               np.array([-0.5, 0.2, -0.35, -0.4, 0.5, -0.5]),
               np.array([0.3, 0.4, -0.3, 0.3, 0.4, -0.4]),
               np.array([-0.3, -0.4, 0.4, -0.5, -0.3, 0.5])]
    return verification_recording(model, gravity, offsets)


def test_failed_verification_warns_and_names_the_tilted_joint(arm, ideal, verification):
    model, _ = arm
    _, _, result = ideal
    good = verified(result, verification)
    assert good.verification_ratio is not None and not good.verification_failed
    # joint_4's axis (parallel to no other) turned by 1 deg: the truth moved the arm.
    bad = verified(tilted(result, 3), verification)
    assert bad.verification_failed
    assert bad.misfit_joints[0] == model.names[3]
    assert bad.warnings and model.names[3] in bad.warnings[0]
    assert bad.tip_rms_mm > 3.0 * good.tip_rms_mm


def test_misfit_of_a_parallel_axis_names_its_parallel_group(arm, ideal, verification):
    model, _ = arm
    _, _, result = ideal
    # Ranger joints 2, 3 and 5 are parallel: hold orientations cannot tell them apart.
    bad = verified(tilted(result, 1), verification)
    assert bad.verification_failed
    assert set(bad.misfit_joints) == {model.names[1], model.names[2], model.names[4]}
