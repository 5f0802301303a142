"""The residual warnings' noise reference (core.identification.noise_floor), seeded recordings."""

from dataclasses import replace
import math

import numpy as np
import pytest

from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.identification.accuracy import band_noise
from screw_calib.core.identification.noise_floor import rest_noise_floor
from screw_calib.core.identification.prepare import prepare, rest_statistics
from screw_calib.core.planning import plan_calibration
from screw_calib.core.recording import Recording
from screw_calib.core.sensors import ImuErrorModel
from screw_calib.core.signals import make_kernel
from screw_calib.core.simulation import (
    ArmErrorModel, sensor_profile, simulate_recording, SimulationConfig)
from test_data_checks import GRAVITY, MODEL, PROTOCOL

#: The 3-joint recording of ``test_data_checks`` at the consumer profile's 1 kHz.
RATE_HZ = 1000.0
SIMULATION = SimulationConfig(seed=1, imu_rate_hz=RATE_HZ, joint_rate_hz=100.0)
#: The consumer profile's internal low-pass corners [Hz] (gyro, accelerometer).
CONSUMER_CORNERS_HZ = (100.0, 50.0)
ACCEL_WARNING = 'accelerometer residual'
GYRO_WARNING = 'gyro residual'


def _simulate(imu: ImuErrorModel, arm: ArmErrorModel | None = None) -> Recording:
    return simulate_recording(MODEL, GRAVITY, plan_calibration(MODEL.home, PROTOCOL),
                              config=SIMULATION, imu_errors=imu, arm_errors=arm)


def _wobbling(recording: Recording, rms: float, frequency_hz: float) -> Recording:
    """Add a steady accelerometer sine of ``rms`` per axis (0.5 and 0.7 of it on y and z)."""
    t = (recording.imu_stamp_ns - recording.imu_stamp_ns[0]) * 1e-9
    tone = math.sqrt(2.0) * rms * np.sin(2.0 * math.pi * frequency_hz * t)
    return replace(recording, accel=recording.accel + tone[:, None] * [1.0, 0.5, -0.7])


def _joint_warnings(recording: Recording, text: str) -> list[str]:
    result = identify_recording(recording)
    return [w for w in result.warnings if text in w]


@pytest.fixture(scope='module')
def low_passed() -> Recording:
    """Ideal IMU (white noise, constant bias) behind the consumer profile's low-pass filters."""
    gyro_hz, accel_hz = CONSUMER_CORNERS_HZ
    return _simulate(replace(sensor_profile('ideal', 0).imu, gyro_lowpass_hz=gyro_hz,
                             accel_lowpass_hz=accel_hz))


@pytest.fixture(scope='module')
def consumer() -> Recording:
    """Simulate the consumer profile's IMU, every term on, on a rigid mount and an ideal arm."""
    return _simulate(sensor_profile('consumer', 0).imu)


def test_the_floor_reads_the_white_noise_behind_an_internal_low_pass(
        low_passed: Recording) -> None:
    """
    Read the white noise the fit's band holds, which a sample-to-sample difference misses.

    Simulated white noise of ``density * sqrt(rate)`` per sample: the 50 Hz accelerometer filter
    takes up to 45 % of the power at the top of the floor's 15-45 Hz band (0.84 of the level
    here), while the difference at rest reads 0.14 (the accelerometer) and 0.24 (the gyro).
    """
    imu = sensor_profile('ideal', 0).imu
    root = math.sqrt(RATE_HZ)
    prep = prepare(low_passed, IdentificationConfig())
    gyro_floor, accel_floor = rest_noise_floor(prep, make_kernel(0.2, prep.dt_s))
    assert 0.75 < gyro_floor / (imu.gyro_noise_density * root) < 1.15
    assert 0.75 < accel_floor / (imu.accel_noise_density * root) < 1.15
    _, gyro_difference, accel_difference = rest_statistics(prep)
    assert accel_difference < 0.3 * accel_floor
    assert gyro_difference < 0.4 * gyro_floor


def test_a_steady_tone_in_the_fit_band_does_not_raise_the_floor(low_passed: Recording) -> None:
    """A 5 Hz wobble of 0.3 m/s^2 RMS: 30 x the band noise at rest, the floor unchanged."""
    wobbly = _wobbling(low_passed, 0.3, 5.0)
    kernel = make_kernel(0.2, 1.0 / RATE_HZ)
    calm_floor = rest_noise_floor(prepare(low_passed, IdentificationConfig()), kernel)[1]
    wobbly_floor = rest_noise_floor(prepare(wobbly, IdentificationConfig()), kernel)[1]
    assert wobbly_floor == pytest.approx(calm_floor, rel=0.05)
    assert band_noise(wobbly)[1] > 10.0 * band_noise(low_passed)[1]


def test_an_internal_low_pass_gives_no_residual_warning(low_passed: Recording) -> None:
    """Behind the consumer filters a rigid mount's residuals are noise: no joint warns."""
    assert _joint_warnings(low_passed, ACCEL_WARNING) == []
    assert _joint_warnings(low_passed, GYRO_WARNING) == []


def test_a_clean_consumer_recording_gets_no_mount_warning(consumer: Recording) -> None:
    """The consumer IMU on a rigid mount: no accelerometer residual warning on any joint."""
    assert _joint_warnings(consumer, ACCEL_WARNING) == []


def test_a_wobbling_mount_on_a_consumer_imu_still_warns(consumer: Recording) -> None:
    """A 5 Hz wobble of 0.3 m/s^2 RMS on the consumer IMU: every joint warns (33 x)."""
    warned = _joint_warnings(_wobbling(consumer, 0.3, 5.0), ACCEL_WARNING)
    assert [w.split(':')[0] for w in warned] == list(MODEL.names)
    assert all('non-rigid IMU mount, vibration or unmodelled motion' in w for w in warned)


def test_a_stepped_position_controller_on_a_consumer_imu_still_warns() -> None:
    """A 125 Hz position loop jolts every arc: motion the rigid model does not hold (6-13 x)."""
    stepped = _simulate(sensor_profile('consumer', 0).imu, ArmErrorModel(controller_rate_hz=125.0))
    warned = _joint_warnings(stepped, ACCEL_WARNING)
    assert [w.split(':')[0] for w in warned] == list(MODEL.names)


def test_the_floor_is_scipys_welch_average_over_the_rest_spans(low_passed: Recording) -> None:
    """The spectrum is ``scipy.signal.welch`` (Blackman-Harris, half overlap, linear detrend)."""
    from scipy.signal import welch

    from screw_calib.core.identification.noise_floor import (
        FLOOR_FIRST_BIN, FLOOR_LAST_BIN, rest_spans)
    config = IdentificationConfig()
    prep = prepare(low_passed, config)
    kernel = make_kernel(config.kernel_width_s, prep.dt_s)
    length = int(kernel.length)
    step = length // 2
    expected = []
    for data in (prep.recording.gyro, prep.recording.accel):
        total, segments = 0.0, 0
        for a, b in rest_spans(prep, length):
            count = (b - a - length) // step + 1
            _, density = welch(data[a:b], window='blackmanharris', nperseg=length,
                               noverlap=length - step, detrend='linear', axis=0)
            # One-sided density at unit rate: twice the per-sample variance of white noise.
            total = total + 0.5 * density.mean(axis=1) * count
            segments += count
        expected.append(math.sqrt(float(np.median(
            (total / segments)[FLOOR_FIRST_BIN:FLOOR_LAST_BIN + 1]))))
    assert segments >= 20
    np.testing.assert_allclose(rest_noise_floor(prep, kernel), expected, rtol=1e-9)
