"""Seeded round trips of the IMU terms shared by all joints (core.identification.sensor_terms)."""

import math

import numpy as np
import pytest

from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.identification.sensor_terms import apply_sensor_terms, SensorTerms
from screw_calib.core.kinematics import (
    axis_errors_deg, gravity_in_reference, ranger_mark1, rotation_vector_from_matrix,
    tip_pose_from_joints)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.recording import Recording
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig

DEG = math.pi / 180.0
#: Consumer-level distortion (BMI088 / ICM-42688 class): symmetric accelerometer matrix,
#: gyro scale, cross-axis and 0.5 deg triad rotation, IMU clock 300 ppm fast.
ACCEL_MATRIX = np.array([[1.006, 0.004, -0.007],
                         [0.004, 0.992, 0.005],
                         [-0.007, 0.005, 1.009]])
GYRO_MATRIX = np.array([[0.993, 0.006, -0.004],
                        [-0.005, 1.008, 0.007],
                        [0.003, -0.006, 1.004]])
TRIAD_ROTATION_RAD = 0.5 * DEG
CLOCK_PPM = 300.0


def _rotation_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _distorted_recording(seed: int, distort: bool, accel_scale: float = 1.0,
                         triad_only: bool = False) -> tuple[Recording, object]:
    model, base_to_reference = ranger_mark1()
    plan = plan_calibration(model.home, ArcProtocol())
    recording, truth = simulate_recording(model, gravity_in_reference(base_to_reference), plan,
                                          None, SimulationConfig(seed=seed), return_truth=True)
    gyro, accel = truth.gyro, truth.accel
    stamps = recording.imu_stamp_ns
    if triad_only:
        gyro = gyro @ _rotation_x(TRIAD_ROTATION_RAD).T
    elif distort:
        gyro = gyro @ (GYRO_MATRIX @ _rotation_x(TRIAD_ROTATION_RAD)).T
        accel = accel @ ACCEL_MATRIX.T
        since = (stamps - stamps[0]).astype(np.float64)
        stamps = stamps[0] + np.round(since * (1.0 + CLOCK_PPM * 1e-6)).astype(np.int64)
    accel = accel * accel_scale
    gyro, accel = ImuNoiseProfile.bmi088(seed).apply(gyro, accel, 1000.0,
                                                     np.random.default_rng(seed + 7))
    out = Recording(imu_stamp_ns=stamps, gyro=gyro, accel=accel,
                    joint_stamp_ns=recording.joint_stamp_ns, joint_names=recording.joint_names,
                    joint_positions=recording.joint_positions, imu_frame=recording.imu_frame)
    return out, model


def _aligned_tip_rms_mm(estimated, truth) -> float:
    """Tip RMS after the best rotation of the estimated reference frame onto the true one."""
    rng = np.random.default_rng(0)
    q = truth.home + rng.uniform(-0.5, 0.5, size=(200, truth.dof))
    p_est = tip_pose_from_joints(estimated, q)[:, :3, 3]
    p_true = tip_pose_from_joints(truth, q)[:, :3, 3]
    u, _, vt = np.linalg.svd(p_est.T @ p_true)
    sign = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0, 1.0, sign]) @ u.T
    return float(1e3 * np.sqrt(np.mean(np.sum((p_est @ rotation.T - p_true) ** 2, axis=1))))


@pytest.fixture(scope='module')
def distorted():
    """One consumer-distorted recording, identified with and without the sensor terms."""
    recording, model = _distorted_recording(seed=1, distort=True)
    corrected = identify_recording(recording)
    plain = identify_recording(recording, IdentificationConfig(estimate_sensor_terms=False))
    return model, corrected, plain


def test_accelerometer_matrix_recovered(distorted):
    _, corrected, _ = distorted
    imu = corrected.metadata['imu']
    assert imu['matrices_applied']
    estimate = np.array(imu['accel_matrix'])
    # The injected terms are up to 0.9 %; the identity (no estimate) misses them by that much.
    assert np.abs(np.eye(3) - ACCEL_MATRIX).max() > 8e-3
    assert np.abs(estimate - ACCEL_MATRIX).max() < 3e-3
    std = np.array(imu['accel_matrix_std'])
    assert np.all(np.isfinite(std)) and np.all(std > 0)


def test_clock_drift_recovered(distorted):
    _, corrected, _ = distorted
    imu = corrected.metadata['imu']
    assert imu['drift_applied']
    assert imu['lag_drift'] * 1e6 == pytest.approx(CLOCK_PPM, abs=20.0)


def test_sensor_terms_fix_the_calibration(distorted):
    model, corrected, plain = distorted
    fixed = _aligned_tip_rms_mm(corrected.model, model)
    raw = _aligned_tip_rms_mm(plain.model, model)
    assert raw > 2.0
    assert fixed < 1.0, f'{fixed:.3f} mm with the terms, {raw:.3f} mm without'


def test_triad_rotation_alone_is_applied_as_a_rotation():
    # The full matrix set is not significant from arcs alone; the rotation (3 parameters) is.
    recording, model = _distorted_recording(seed=2, distort=False, triad_only=True)
    result = identify_recording(recording)
    imu = result.metadata['imu']
    assert imu['matrix_terms'] == ['gyro rotation']
    assert any('accelerometer matrix' in note and 'weakly observable' in note
               for note in imu['unobservable'])
    np.testing.assert_allclose(imu['accel_matrix'], np.eye(3), atol=0.0)
    estimate = np.array(imu['gyro_matrix'])
    np.testing.assert_allclose(estimate @ estimate.T, np.eye(3), atol=1e-12)
    truth = _rotation_x(TRIAD_ROTATION_RAD)
    miss = float(np.linalg.norm(rotation_vector_from_matrix(estimate @ truth.T)))
    assert miss < 0.1 * TRIAD_ROTATION_RAD, f'{math.degrees(miss):.3f} deg off the triad rotation'
    # The axes come from the gyro: corrected they are in the accelerometer's frame, the truth's.
    plain = identify_recording(recording, IdentificationConfig(estimate_sensor_terms=False))
    assert axis_errors_deg(plain.model, model).max() > 0.4
    assert axis_errors_deg(result.model, model).max() < 0.1
    fixed, raw = _aligned_tip_rms_mm(result.model, model), _aligned_tip_rms_mm(plain.model, model)
    assert fixed < 0.5 * raw, f'{fixed:.3f} mm with the rotation, {raw:.3f} mm without'


def test_ideal_imu_leaves_the_engine_unchanged():
    recording, model = _distorted_recording(seed=0, distort=False)
    result = identify_recording(recording)
    imu = result.metadata['imu']
    assert not imu['matrices_applied'] and not imu['drift_applied']
    assert imu['unobservable'], 'the file must say why the matrices were not applied'
    plain = identify_recording(recording, IdentificationConfig(estimate_sensor_terms=False))
    for a, b in zip(result.model.joints, plain.model.joints):
        np.testing.assert_allclose(a.axis, b.axis, atol=1e-12)
        np.testing.assert_allclose(a.point, b.point, atol=1e-12)


def test_accelerometer_scale_against_gravity_magnitude():
    recording, model = _distorted_recording(seed=0, distort=False, accel_scale=1.02)
    result = identify_recording(recording)
    imu = result.metadata['imu']
    assert imu['accel_scale_from_gravity'] == pytest.approx(1.02, abs=2e-3)
    assert any('measures gravity 1.02' in text for text in result.warnings)
    assert imu['matrices_applied']
    assert np.diag(imu['accel_matrix']) == pytest.approx([1.02] * 3, abs=3e-3)
    # A 2 % scale moves 0.3 m lever arms by 6 mm; corrected, the tip stays within 1 mm.
    assert _aligned_tip_rms_mm(result.model, model) < 1.0
    # Told the local gravity is 2 % stronger, the same data is consistent: no warning.
    local = identify_recording(recording, IdentificationConfig(gravity_magnitude=1.02 * 9.80665))
    assert not any('measures gravity' in text for text in local.warnings)


def test_apply_sensor_terms_inverts_the_matrices():
    rng = np.random.default_rng(3)
    gyro_true = rng.standard_normal((50, 3))
    accel_true = rng.standard_normal((50, 3))
    recording = Recording(imu_stamp_ns=np.arange(50, dtype=np.int64) * 1_000_000,
                          gyro=gyro_true @ GYRO_MATRIX.T, accel=accel_true @ ACCEL_MATRIX.T,
                          joint_stamp_ns=np.arange(10, dtype=np.int64) * 5_000_000,
                          joint_names=('j1',), joint_positions=np.zeros((10, 1)))
    terms = SensorTerms(accel_matrix=ACCEL_MATRIX, gyro_matrix=GYRO_MATRIX,
                        matrices_applied=True, lag_drift=1e-3, drift_applied=True)
    out = apply_sensor_terms(recording, terms)
    np.testing.assert_allclose(out.gyro, gyro_true, atol=1e-12)
    np.testing.assert_allclose(out.accel, accel_true, atol=1e-12)
    # 45 ms after the first IMU stamp the lag has grown by 45 us.
    assert int(out.joint_stamp_ns[-1] - recording.joint_stamp_ns[-1]) == 45_000
    assert apply_sensor_terms(recording, SensorTerms()) is recording


def test_imu_section_round_trip_and_validation():
    from screw_calib.core.errors import ModelError
    from screw_calib.io.calibration_file import dumps_calibration, loads_calibration
    import yaml

    model, _ = ranger_mark1()
    terms = SensorTerms(accel_matrix=ACCEL_MATRIX, gyro_matrix=GYRO_MATRIX,
                        matrices_applied=True, lag_drift=3e-4, lag_drift_std=2e-6,
                        drift_applied=True, unobservable=('lag drift: move more joints',),
                        matrix_terms=('gyro rotation', 'gyro scale'))
    text = dumps_calibration(model, {'imu': terms.to_dict()})
    body = yaml.safe_load(text)['screw_calib']
    assert 'imu' in body and 'imu' not in body.get('metadata', {})
    read = loads_calibration(text).metadata['imu']
    np.testing.assert_array_equal(np.array(read['accel_matrix']), ACCEL_MATRIX)
    assert read['accel_matrix_std'][0][0] is None      # not estimated: null, not a number
    assert read['lag_drift'] == 3e-4 and read['drift_applied'] is True
    assert read['unobservable'] == ['lag drift: move more joints']
    assert SensorTerms.from_dict(read).matrix_terms == ('gyro rotation', 'gyro scale')
    assert 'imu' not in loads_calibration(dumps_calibration(model)).metadata
    body['imu']['gyro_matrix'] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    with pytest.raises(ModelError, match='imu.gyro_matrix'):
        loads_calibration(yaml.safe_dump({'screw_calib': body}))
    body['imu'] = {'lag_drift': 1e-4, 'colour': 'red'}
    with pytest.raises(ModelError, match="unknown field 'colour'"):
        loads_calibration(yaml.safe_dump({'screw_calib': body}))
