"""The datasheet error model: each IMU and arm term does what it says, seeded and switchable."""

from __future__ import annotations

from dataclasses import replace
import math

import numpy as np
import pytest

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics import (
    ArmModel, gravity_in_reference, gravity_torques, ranger_mark1, revolute)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.sensors import (
    first_order_lowpass, IMU_TERMS, ImuErrorModel, ImuErrorStream)
from screw_calib.core.simulation import (
    ARM_TERMS, ArmErrorModel, backlash_offsets, ImuNoiseProfile,
    PROFILE_NAMES, sensor_profile, simulate_recording, SimulationConfig)

RATE = 1000.0
DEG = math.pi / 180.0


def _constant(rows: int, gyro: tuple, accel: tuple) -> tuple[np.ndarray, np.ndarray]:
    return np.tile(np.array(gyro, dtype=float), (rows, 1)), np.tile(
        np.array(accel, dtype=float), (rows, 1))


def _apply(model: ImuErrorModel, gyro: np.ndarray, accel: np.ndarray,
           seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    return model.apply(gyro, accel, RATE, np.random.default_rng(seed))


def test_every_profile_is_seeded_and_has_its_terms() -> None:
    for name in PROFILE_NAMES:
        first, again = sensor_profile(name, seed=3), sensor_profile(name, seed=3)
        other = sensor_profile(name, seed=4)
        assert np.array_equal(first.imu.gyro_scale, again.imu.gyro_scale)
        if name != 'ideal':
            assert not np.array_equal(first.imu.gyro_scale, other.imu.gyro_scale)
    assert sensor_profile('ideal').imu.active_terms == ('bias', 'noise')
    consumer = sensor_profile('consumer').imu.active_terms
    for term in ('scale', 'cross_axis', 'triad_rotation', 'g_sensitivity', 'bias',
                 'bias_drift', 'noise', 'lowpass', 'clock_rate', 'stamp_jitter'):
        assert term in consumer
    hobby = sensor_profile('hobby')
    assert {'dropped', 'nan'} <= set(hobby.imu.active_terms)
    assert set(hobby.arm.active_terms) == set(ARM_TERMS)
    with pytest.raises(ShapeError, match='name'):
        sensor_profile('military')


def test_only_and_without_switch_single_terms() -> None:
    consumer = sensor_profile('consumer').imu
    for term in IMU_TERMS:
        alone = consumer.only(term)
        assert alone.active_terms == ((term,) if term in consumer.active_terms else ())
        assert term not in consumer.without(term).active_terms
    with pytest.raises(ShapeError, match='terms'):
        consumer.only('vibes')
    assert ArmErrorModel(backlash_rad=0.01, joint_rate_hz=50.0).only('backlash').active_terms \
        == ('backlash',)


def test_same_seed_gives_the_same_samples_and_another_seed_does_not() -> None:
    model = sensor_profile('consumer').imu
    gyro, accel = _constant(500, (0.1, 0.2, 0.3), (0.0, 0.0, 9.8))
    first = _apply(model, gyro, accel, seed=5)
    again = _apply(model, gyro, accel, seed=5)
    other = _apply(model, gyro, accel, seed=6)
    assert np.array_equal(first[0], again[0]) and np.array_equal(first[1], again[1])
    assert not np.array_equal(first[0], other[0])


def test_a_stream_in_chunks_gives_the_samples_of_one_call() -> None:
    model = ImuErrorModel(gyro_scale=[0.01, 0, 0], gyro_warmup_drift=[0.001, 0, 0],
                          warmup_time_constant_s=0.2, gyro_lowpass_hz=30.0,
                          accel_lowpass_hz=10.0, stamp_jitter_s=1e-3)
    rng = np.random.default_rng(0)
    gyro, accel = rng.standard_normal((900, 3)), rng.standard_normal((900, 3))
    whole = _apply(model, gyro, accel)
    stream = ImuErrorStream(model, RATE, np.random.default_rng(0))
    parts = [stream.apply(gyro[a:b], accel[a:b]) for a, b in ((0, 1), (1, 400), (400, 900))]
    assert np.allclose(np.concatenate([p[0] for p in parts]), whole[0], atol=1e-13)
    assert np.allclose(np.concatenate([p[1] for p in parts]), whole[1], atol=1e-13)
    # Stamps stay in arrival order across chunks.
    stamps = np.concatenate([stream.deliver(np.arange(a, b) / RATE)[0]
                             for a, b in ((0, 300), (300, 900))])
    assert (np.diff(stamps) > 0).all()


def test_scale_error_scales_each_axis() -> None:
    model = ImuErrorModel(gyro_scale=[0.01, -0.02, 0.03], accel_scale=[-0.01, 0.0, 0.02])
    gyro, accel = _constant(10, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0))
    out_gyro, out_accel = _apply(model, gyro, accel)
    assert np.allclose(out_gyro, gyro * [1.01, 0.98, 1.03], rtol=0, atol=1e-15)
    assert np.allclose(out_accel, accel * [0.99, 1.0, 1.02], rtol=0, atol=1e-15)


def test_cross_axis_leaks_one_axis_into_another() -> None:
    cross = np.zeros((3, 3))
    cross[1, 0] = 0.015
    model = ImuErrorModel(accel_cross_axis=cross)
    _, out = _apply(model, *_constant(4, (0, 0, 0), (2.0, 0.0, 0.0)))
    assert np.allclose(out, [2.0, 0.03, 0.0], atol=1e-15)


def test_gyro_triad_rotation_turns_the_gyro_reading_by_its_angle() -> None:
    model = ImuErrorModel(gyro_triad_rotation_rad=[0.0, 0.0, 0.5 * DEG])
    out, accel = _apply(model, *_constant(3, (1.0, 0.0, 0.0), (0.0, 0.0, 9.8)))
    angle = math.atan2(-out[0, 1], out[0, 0])
    assert angle == pytest.approx(0.5 * DEG, rel=1e-9)
    assert np.allclose(accel, [0.0, 0.0, 9.8])


def test_g_sensitivity_gives_a_rate_from_specific_force_alone() -> None:
    sensitivity = np.diag([0.1 * DEG / 9.80665] * 3)
    model = ImuErrorModel(gyro_g_sensitivity=sensitivity)
    out, _ = _apply(model, *_constant(3, (0, 0, 0), (0.0, 0.0, 9.80665)))
    assert np.allclose(out, [0.0, 0.0, 0.1 * DEG], atol=1e-15)


def test_bias_is_constant_and_warm_up_drift_settles_with_its_time_constant() -> None:
    model = ImuErrorModel(gyro_bias=[0.01, 0, 0], gyro_warmup_drift=[0.002, 0, 0],
                          warmup_time_constant_s=0.5)
    out, _ = _apply(model, *_constant(4001, (0, 0, 0), (0, 0, 0)))
    assert out[0, 0] == pytest.approx(0.01)
    assert out[500, 0] == pytest.approx(0.01 + 0.002 * (1 - math.exp(-1.0)))
    assert out[-1, 0] == pytest.approx(0.012, abs=1e-6)


def test_white_noise_and_random_walk_have_their_datasheet_size() -> None:
    noise = ImuErrorModel(gyro_noise_density=0.01 * DEG)
    out, _ = _apply(noise, *_constant(40000, (0, 0, 0), (0, 0, 0)))
    assert np.std(out) == pytest.approx(0.01 * DEG * math.sqrt(RATE), rel=0.03)
    walk = ImuErrorModel(accel_bias_random_walk=1e-3)
    ends = []
    for seed in range(100):
        _, out = _apply(walk, *_constant(4000, (0, 0, 0), (0, 0, 0)), seed=seed)
        ends.append(out[-1])
    # A random walk of K [m/s^3/sqrt(Hz)] spreads by K sqrt(T) after T = 4 s.
    assert np.std(ends) == pytest.approx(1e-3 * math.sqrt(4.0), rel=0.15)


def test_lowpass_delays_a_ramp_by_one_over_two_pi_fc() -> None:
    corner = 20.0
    times = np.arange(2000) / RATE
    ramp = np.stack([times] * 3, axis=1)
    model = ImuErrorModel(gyro_lowpass_hz=corner)
    out, _ = _apply(model, ramp, np.zeros_like(ramp))
    delay = np.mean(times[1000:] - out[1000:, 0])
    assert delay == pytest.approx(1.0 / (2 * math.pi * corner), rel=0.01)
    assert np.array_equal(first_order_lowpass(ramp, 0.0, RATE), ramp)


def test_saturation_clips_and_quantisation_rounds() -> None:
    model = ImuErrorModel(gyro_range=2.0, accel_range=20.0, accel_resolution=0.01)
    gyro, accel = _constant(2, (3.0, -5.0, 1.0), (25.0, 0.123456, -30.0))
    out_gyro, out_accel = _apply(model, gyro, accel)
    assert np.allclose(out_gyro, [2.0, -2.0, 1.0])
    assert np.allclose(out_accel, [20.0, 0.12, -20.0])


def test_clock_rate_error_stretches_stamps_and_jitter_only_delays() -> None:
    times = np.arange(100001) / RATE
    stamps, delivered, nan = ImuErrorModel(clock_rate_error_ppm=300.0).deliver(
        times, np.random.default_rng(0))
    assert stamps[-1] - times[-1] == pytest.approx(0.03, rel=1e-9)
    assert delivered.all() and not nan.any()
    jitter = 0.2e-3
    late, _, _ = ImuErrorModel(stamp_jitter_s=jitter).deliver(times, np.random.default_rng(0))
    assert (np.diff(late) > 0).all() and (late >= times).all()
    assert np.mean(late - times) == pytest.approx(jitter * math.sqrt(2 / math.pi), rel=0.05)


def test_dropped_and_nan_samples_come_at_their_fractions() -> None:
    model = ImuErrorModel(drop_fraction=0.01, nan_fraction=0.002)
    _, delivered, nan = model.deliver(np.arange(200000) / RATE, np.random.default_rng(2))
    assert np.mean(~delivered) == pytest.approx(0.01, rel=0.1)
    assert np.mean(nan[delivered]) == pytest.approx(0.002, rel=0.2)
    assert not (nan & ~delivered).any()


def test_backlash_reads_half_the_play_ahead_in_the_direction_of_motion() -> None:
    up = np.linspace(0.0, 0.1, 50)
    path = np.concatenate([up, up[::-1]])[:, None]
    offsets = backlash_offsets(path, 0.004)
    assert offsets[0, 0] == 0.0
    assert offsets[49, 0] == pytest.approx(0.002)
    assert offsets[-1, 0] == pytest.approx(-0.002)


def test_compliance_reads_the_gravity_torque_over_the_stiffness() -> None:
    # A horizontal axis through the origin, the tip 0.5 m out along x, gravity down -z.
    model = ArmModel([revolute('j1', [0.0, 1.0, 0.0], [-0.5, 0.0, 0.0])])
    gravity = np.array([0.0, 0.0, -9.81])
    torque = gravity_torques(model, np.zeros((1, 1)), gravity, 2.0)
    # (r x m g) . y with r = (0.5, 0, 0): 0.5 * 2 * 9.81.
    assert torque[0, 0] == pytest.approx(9.81)
    arm = ArmErrorModel(compliance_rad_per_nm=1e-4, tip_mass_kg=2.0)
    reading = arm.encoder_readings(model, np.array([[0.0], [math.pi / 2]]), gravity)
    assert reading[0, 0] == pytest.approx(9.81e-4)
    assert reading[1, 0] == pytest.approx(math.pi / 2, abs=1e-12)


@pytest.mark.parametrize('method, name', [('encoder_readings', 'positions'),
                                          ('sagged_links', 'readings')])
def test_arm_error_model_refuses_positions_not_one_column_per_joint(method: str,
                                                                    name: str) -> None:
    """Both arm-error methods name the argument, the (N, n) expected and the shape got."""
    model = ArmModel([revolute('j1', [0.0, 1.0, 0.0], [-0.5, 0.0, 0.0]),
                      revolute('j2', [0.0, 0.0, 1.0], [0.0, 0.0, 0.0])])
    call = getattr(ArmErrorModel(compliance_rad_per_nm=1e-4), method)
    gravity = np.array([0.0, 0.0, -9.81])
    for wrong in (np.zeros((4, 3)), np.zeros(2)):
        with pytest.raises(ShapeError) as err:
            call(model, wrong, gravity)
        message = str(err.value)
        assert message.startswith(f'{name}:') and '(N, 2)' in message \
            and message.endswith(f'got {wrong.shape}')
    assert call(model, np.zeros((4, 2)), gravity).shape == (4, 2)


@pytest.fixture(scope='module')
def ranger() -> tuple:
    model, base = ranger_mark1()
    plan = plan_calibration(model.home, ArcProtocol(repeats=1, periods_s=(1.0,)))
    return model, gravity_in_reference(base), plan


def test_simulation_with_the_hobby_profile_delivers_what_its_link_does(ranger: tuple) -> None:
    model, gravity, plan = ranger
    profile = sensor_profile('hobby', seed=1)
    config = SimulationConfig(imu_rate_hz=profile.imu_rate_hz, seed=1)
    # 1 % NaN rows (the profile's 0.05 % would leave none in this 19 s run).
    imu = replace(profile.imu, nan_fraction=0.01)
    recording = simulate_recording(model, gravity, plan, config=config, imu_errors=imu,
                                   arm_errors=profile.arm)
    expected = int(plan.duration_s * profile.imu_rate_hz) + 1
    assert recording.imu_stamp_ns.size < expected
    assert np.isnan(recording.gyro).any(axis=1).sum() >= 1
    assert (np.diff(recording.imu_stamp_ns) > 0).all()
    joint_interval = np.median(np.diff(recording.joint_stamp_ns)) * 1e-9
    assert joint_interval == pytest.approx(1 / 50.0, rel=0.1)
    with pytest.raises(ShapeError, match='noise'):
        simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(), config=config,
                           imu_errors=profile.imu)


def test_a_stepped_controller_puts_steps_in_the_motion(ranger: tuple) -> None:
    model, gravity, plan = ranger
    config = SimulationConfig(seed=0, encoder_resolution_rad=0.0)
    smooth = simulate_recording(model, gravity, plan, config=config,
                                arm_errors=ArmErrorModel(controller_rate_hz=0.0))
    stepped = simulate_recording(model, gravity, plan, config=config,
                                 arm_errors=ArmErrorModel(controller_rate_hz=100.0))
    # Without a tracker the smooth run follows the plan exactly; the stepped one lags it.
    lag = np.abs(stepped.joint_positions - smooth.joint_positions).max()
    assert lag > 1e-3
    # Spectrum of the gyro: the 100 Hz controller leaves a line that the smooth run lacks.
    rate = np.abs(np.fft.rfft(stepped.gyro[:, 0] - np.mean(stepped.gyro[:, 0])))
    freqs = np.fft.rfftfreq(stepped.gyro.shape[0], 1e-3)
    band = (freqs > 95) & (freqs < 105)
    assert rate[band].max() > 5 * np.median(rate[(freqs > 60) & (freqs < 90)])


def test_sensing_frame_rotation_is_the_polar_factor_of_the_accelerometer_matrix() -> None:
    assert np.array_equal(ImuErrorModel().sensing_frame_rotation(), np.eye(3))
    # An antisymmetric cross-axis coupling is a small rotation of the sensing axes: it is all
    # frame, the symmetric scale part stays in the matrix.
    angle = 0.01
    coupling = np.array([[0.0, -angle, 0.0], [angle, 0.0, 0.0], [0.0, 0.0, 0.0]])
    imu = ImuErrorModel(accel_scale=np.array([0.01, -0.02, 0.005]), accel_cross_axis=coupling)
    rotation = imu.sensing_frame_rotation()
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    symmetric = imu.accel_matrix() @ rotation.T
    np.testing.assert_allclose(symmetric, symmetric.T, atol=1e-12)
    turned = math.degrees(math.acos((np.trace(rotation) - 1.0) / 2.0))
    assert turned == pytest.approx(math.degrees(angle), rel=0.05)
