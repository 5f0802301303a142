"""Holds away from home in the sensor-terms fit (core.identification.hold_gravity)."""

import math

import numpy as np
import pytest

from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.identification.hold_gravity import hold_magnitudes
from screw_calib.core.identification.imu_calibration import find_holds
from screw_calib.core.identification.prepare import prepare
from screw_calib.core.kinematics import (
    aligned_axis_errors_deg, gravity_in_reference, ranger_mark1)
from screw_calib.core.planning import (
    ArcProtocol, plan_calibration, plan_verification, PlanSequence, VerificationProtocol)
from screw_calib.core.sensors import ImuErrorModel
from screw_calib.core.simulation import sensor_profile, simulate_recording, SimulationConfig

DEG = math.pi / 180.0
MICRO_G = 9.80665e-6
RATE_HZ = 1000.0
#: An accelerometer calibrated to 0.1 % (ADIS16470 / Xsens MTi class residuals): scale and
#: cross-axis; ADIS16470-class noise and small biases, an ideal gyro triad.
IMU = ImuErrorModel(
    accel_scale=np.array([-1e-3, 0.5e-3, 0.3e-3]),
    accel_cross_axis=np.array([[0.0, 0.8e-3, -0.4e-3], [0.6e-3, 0.0, 0.9e-3],
                               [-0.2e-3, 0.5e-3, 0.0]]),
    gyro_noise_density=0.008 * DEG, accel_noise_density=63.0 * MICRO_G,
    accel_bias=np.array([3e-3, -2e-3, 4e-3]), gyro_bias=np.array([1e-4, -2e-4, 1e-4]))


@pytest.fixture(scope='module')
def recorded():
    """Record the default arcs, then the default verification motion, 0.1 % accelerometer."""
    model, base = ranger_mark1()
    plan = PlanSequence([plan_calibration(model.home, ArcProtocol()),
                         plan_verification(model.home)])
    recording = simulate_recording(model, gravity_in_reference(base), plan,
                                   config=SimulationConfig(imu_rate_hz=RATE_HZ, seed=2),
                                   imu_errors=IMU)
    return model, recording


def test_holds_carry_their_noise_and_the_nearest_joints_bias(recorded):
    _, recording = recorded
    prep = prepare(recording, IdentificationConfig())
    home_accel = np.median(prep.recording.accel[prep.imu_rest], axis=0)
    end = float(prep.imu_time[-1])
    holds = hold_magnitudes(prep, home_accel, np.array([0.0, end]))
    # Every verification pose (each >= 20 deg per joint from home) and nothing at home.
    assert holds.accel.shape == (VerificationProtocol().moves, 3)
    # The verification follows the arcs: its holds are nearest the later joint time.
    np.testing.assert_array_equal(holds.joint, 1)
    # Each hold's spread against white noise averaged over its samples.
    away = [h for h in find_holds(prep.recording)
            if any(np.allclose(h.accel, a) for a in holds.accel)]
    expected = np.array([IMU.accel_noise_density * math.sqrt(RATE_HZ) / math.sqrt(h.samples)
                         for h in away])
    ratio = holds.sigma / expected
    assert np.all((ratio > 0.4) & (ratio < 1.8)), ratio
    assert 0.7 < float(np.mean(ratio)) < 1.3, ratio


def test_holds_make_a_calibrated_accelerometer_matrix_observable(recorded):
    model, recording = recorded
    result = identify_recording(recording)
    imu = result.metadata['imu']
    assert 'accelerometer matrix' in imu['matrix_terms'], imu['unobservable']
    truth = IMU.accel_matrix() @ IMU.sensing_frame_rotation().T
    miss = float(np.abs(np.array(imu['accel_matrix']) - truth).max())
    size = float(np.abs(truth - np.eye(3)).max())
    assert miss < 0.5 * size, f'accelerometer matrix off by {miss:.2e} (distortion {size:.2e})'
    # Left in, the 0.1 % distortion turns the axes against the tip frame by 0.06-0.07 deg.
    worst = float(aligned_axis_errors_deg(result.model, model).max())
    assert worst < 0.04, f'worst axis {worst:.4f} deg after the frame rotation'


def _arcs_and_verification(imu, arm, rate_hz: float, seed: int):
    """Record the default arcs and verification motion on the Ranger with the given errors."""
    model, base = ranger_mark1()
    plan = PlanSequence([plan_calibration(model.home, ArcProtocol()),
                         plan_verification(model.home)])
    recording = simulate_recording(model, gravity_in_reference(base), plan,
                                   config=SimulationConfig(imu_rate_hz=rate_hz, seed=seed),
                                   imu_errors=imu, arm_errors=arm)
    return model, recording


def test_hold_magnitudes_apply_an_accelerometer_matrix_the_arcs_leave_weak():
    # Industrial seed 0: the all-joint step's F stays under its threshold, the holds' own
    # magnitudes reject the identity matrix and agree with the fitted one.
    profile = sensor_profile('industrial', 0)
    model, recording = _arcs_and_verification(profile.imu, profile.arm, profile.imu_rate_hz, 0)
    result = identify_recording(recording)
    imu = result.metadata['imu']
    assert 'accelerometer matrix' in imu['matrix_terms'], imu['unobservable']
    # Left in, its 0.1 % distortion holds the worst axis at 0.07 deg after the frame rotation.
    worst = float(aligned_axis_errors_deg(result.model, model).max())
    assert worst < 0.04, f'worst axis {worst:.4f} deg after the frame rotation'


def test_hold_magnitudes_keep_out_a_matrix_that_takes_up_joint_sag():
    # A rigid-sensor arm giving under gravity (hobby servo compliance): the sag turns the arcs'
    # gravity, not its magnitude at the holds, so the matrix the arcs pull misses the holds.
    ideal = sensor_profile('ideal', 1)
    arm = sensor_profile('hobby', 1).arm.only('compliance')
    _, recording = _arcs_and_verification(ideal.imu, arm, ideal.imu_rate_hz, 1)
    imu = identify_recording(recording).metadata['imu']
    assert 'accelerometer matrix' not in imu['matrix_terms']
    assert any(note.startswith('accelerometer matrix: the fitted one misses')
               for note in imu['unobservable']), imu['unobservable']
