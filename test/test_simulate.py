"""Tests of the joint tracker, the IMU noise profiles, the recording simulator and the metrics."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics import (
    ArmModel, axis_errors_deg, gravity_in_reference, Joint, point_errors_mm, ranger_mark1,
    revolute, rotation_about_axis, thesis_table_5_1_arm, tip_pose_from_joints, tip_rms_error_mm)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.sensors import ideal_imu
from screw_calib.core.simulation import (
    ImuNoiseProfile, quantise, SecondOrderJointTracker, simulate_recording, SimulationConfig)

DEG = math.pi / 180.0
SHORT = ArcProtocol(repeats=2, periods_s=(1.0, 0.6), settle_s=0.3, rest_s=0.2)


@pytest.fixture(scope='module')
def ranger():
    """Ranger Mark I model and gravity in its reference frame."""
    model, base_to_reference = ranger_mark1()
    return model, gravity_in_reference(base_to_reference)


# ----------------------------------------------------------------------------- tracker


def test_tracker_step_response_is_the_critically_damped_solution() -> None:
    """A unit step gives q = 1 - (1 + w t) exp(-w t) exactly (no overshoot)."""
    tracker = SecondOrderJointTracker(2, natural_frequency_hz=(8.0, 3.0))
    dt = 1e-3
    q = np.array([tracker.step(dt, np.ones(2))[0] for _ in range(1000)])
    t = dt * np.arange(1, 1001)[:, None]
    w = 2 * math.pi * np.array([8.0, 3.0])
    np.testing.assert_allclose(q, 1 - (1 + w * t) * np.exp(-w * t), atol=1e-12)
    assert q.max() <= 1.0


def test_tracker_block_equals_steps_and_follows_the_plan() -> None:
    """track() equals repeated step(); with velocity feed-forward the error is ~ qdd / w^2."""
    plan = plan_calibration(np.array([0.2, -0.3]), SHORT)
    dt = 1e-3
    times = dt * np.arange(1, int(plan.duration_s / dt))
    q_c, qd_c, qdd_c = plan.sample(times)
    block = SecondOrderJointTracker(2, initial_positions=plan.home)
    stepped = SecondOrderJointTracker(2, initial_positions=plan.home)
    q, qd, qdd = block.track(dt, q_c, qd_c, qdd_c)
    reference = np.array([np.concatenate(stepped.step(dt, q_c[k], qd_c[k], qdd_c[k]))
                          for k in range(times.size)])
    np.testing.assert_allclose(np.hstack([q, qd, qdd]), reference, atol=1e-10)
    np.testing.assert_array_equal(block.positions, q[-1])
    # Chunks of any size (as a streaming node calls it) continue the same trajectory.
    chunked = SecondOrderJointTracker(2, initial_positions=plan.home)
    pieces = []
    for start, stop in ((0, 1), (1, 8), (8, 9), (9, 400), (400, times.size)):
        pieces.append(np.hstack(chunked.track(dt, q_c[start:stop], qd_c[start:stop],
                                              qdd_c[start:stop])))
    np.testing.assert_allclose(np.vstack(pieces), reference, atol=1e-10)
    error = q_c - q
    w = 2 * math.pi * 8.0
    assert 0.3 < np.abs(error).max() / (np.abs(qdd_c).max() / w ** 2) < 1.5
    np.testing.assert_allclose(q[-1], plan.home, atol=1e-9)          # converged at rest
    # The tracker's own derivatives are consistent.
    np.testing.assert_allclose(np.gradient(q, dt, axis=0)[5:-5], qd[5:-5], atol=1e-4)
    np.testing.assert_allclose(np.gradient(qd, dt, axis=0)[5:-5], qdd[5:-5], atol=5e-2)


def test_tracker_without_feedforward_lags_a_ramp_by_2_zeta_over_omega() -> None:
    """Position-only command: steady ramp lag is 2 z / w (40 ms at 8 Hz, z = 1)."""
    tracker = SecondOrderJointTracker(1, natural_frequency_hz=8.0, damping=1.0)
    dt = 1e-3
    t = dt * np.arange(1, 4001)
    q, qd, _ = tracker.track(dt, t[:, None])
    lag = (t - q[:, 0])[-1]
    assert lag == pytest.approx(2.0 / (2 * math.pi * 8.0), rel=1e-6)
    assert qd[-1, 0] == pytest.approx(1.0, rel=1e-9)
    with_ff = SecondOrderJointTracker(1)
    q_ff, _, _ = with_ff.track(dt, t[:, None], np.ones((t.size, 1)))
    assert abs(t[-1] - q_ff[-1, 0]) < 1e-9


def test_tracker_rejects_bad_input() -> None:
    """Shapes and parameters are validated."""
    with pytest.raises(ShapeError, match='natural_frequency_hz'):
        SecondOrderJointTracker(3, natural_frequency_hz=0.0)
    tracker = SecondOrderJointTracker(3)
    with pytest.raises(ShapeError, match='commanded_positions'):
        tracker.step(1e-3, np.zeros(2))
    with pytest.raises(ShapeError, match='dt'):
        tracker.step(0.0, np.zeros(3))


# ----------------------------------------------------------------------------- noise


def test_noise_statistics_match_the_profile() -> None:
    """Sample std = density sqrt(rate) (within 2 %), mean = bias, covariances agree."""
    profile = ImuNoiseProfile.bmi088(seed=4)
    rate = 800.0
    count = 100000
    gyro, accel = profile.apply(np.zeros((count, 3)), np.zeros((count, 3)), rate,
                                np.random.default_rng(11))
    gyro_std = 0.014 * DEG * math.sqrt(rate)
    accel_std = 175e-6 * 9.80665 * math.sqrt(rate)
    np.testing.assert_allclose(gyro.std(axis=0), gyro_std, rtol=0.02)
    np.testing.assert_allclose(accel.std(axis=0), accel_std, rtol=0.02)
    np.testing.assert_allclose(gyro.mean(axis=0), profile.gyro_bias,
                               atol=4 * gyro_std / math.sqrt(count))
    np.testing.assert_allclose(accel.mean(axis=0), profile.accel_bias,
                               atol=4 * accel_std / math.sqrt(count))
    gyro_var, accel_var = profile.covariances(rate)
    np.testing.assert_allclose(gyro_var, gyro_std ** 2, rtol=1e-12)
    np.testing.assert_allclose(accel_var, accel_std ** 2, rtol=1e-12)
    assert np.all(np.abs(profile.gyro_bias) <= 0.5 * DEG)
    assert np.all(np.abs(profile.accel_bias) <= 0.15)
    assert np.abs(profile.accel_bias).max() > 0.01          # biases are really drawn
    np.testing.assert_array_equal(ImuNoiseProfile.bmi088(seed=4).gyro_bias, profile.gyro_bias)
    assert not np.array_equal(ImuNoiseProfile.bmi088(seed=5).gyro_bias, profile.gyro_bias)


def test_nimu_noise_is_the_per_sample_std_at_its_rate() -> None:
    """Thesis table 6.1 read as per-sample std: 0.95 deg/s and 8 mg at the given rate."""
    profile = ImuNoiseProfile.nimu(seed=1, rate_hz=200.0)
    gyro_std, accel_std = profile.noise_std(200.0)
    assert gyro_std == pytest.approx(0.95 * DEG)
    assert accel_std == pytest.approx(8e-3 * 9.80665)
    assert np.all(np.abs(profile.gyro_bias) <= 1.5 * DEG)
    assert np.all(np.abs(profile.accel_bias) <= 30e-3 * 9.80665)
    small = ImuNoiseProfile.icm42688(seed=1)
    assert small.gyro_noise_density < ImuNoiseProfile.bmi088().gyro_noise_density


def test_saturation_vibration_and_ideal() -> None:
    """Outputs are clipped to the range; vibration adds the stated RMS; ideal changes nothing."""
    profile = ImuNoiseProfile(gyro_range=1.0, accel_range=20.0, vibration_accel_rms=0.3,
                              vibration_frequency_hz=37.0)
    rng = np.random.default_rng(0)
    gyro = np.tile([[2.0, -3.0, 0.5]], (10000, 1))
    accel = np.tile([[30.0, 0.0, -25.0]], (10000, 1))
    noisy_gyro, noisy_accel = profile.apply(gyro, accel, 1000.0, rng)
    np.testing.assert_array_equal(noisy_gyro[0], [1.0, -1.0, 0.5])
    np.testing.assert_array_equal(noisy_accel[:, 0], 20.0)
    np.testing.assert_array_equal(noisy_accel[:, 2], -20.0)
    assert np.sqrt(np.mean(noisy_accel[:, 1] ** 2)) == pytest.approx(0.3, rel=1e-3)
    # Chunked application with shared phases equals one call (vibration is continuous).
    quiet = ImuNoiseProfile(vibration_accel_rms=0.3, vibration_frequency_hz=37.0)
    phase = np.array([0.1, 2.0, -1.0])
    whole = quiet.apply(gyro, np.zeros((10000, 3)), 1000.0, rng, vibration_phase_rad=phase)[1]
    parts = [quiet.apply(gyro[:3000], np.zeros((3000, 3)), 1000.0, rng,
                         vibration_phase_rad=phase)[1],
             quiet.apply(gyro[3000:], np.zeros((7000, 3)), 1000.0, rng, first_sample=3000,
                         vibration_phase_rad=phase)[1]]
    np.testing.assert_allclose(np.vstack(parts), whole, atol=1e-12)
    np.testing.assert_allclose(whole[:, 0], math.sqrt(2) * 0.3 * np.sin(
        2 * math.pi * 37.0 * np.arange(10000) / 1000.0 + 0.1), atol=1e-12)
    ideal_gyro, ideal_accel = ImuNoiseProfile.ideal().apply(gyro, accel, 1000.0, rng)
    np.testing.assert_array_equal(ideal_gyro, gyro)
    np.testing.assert_array_equal(ideal_accel, accel)
    with pytest.raises(ShapeError, match='gyro_bias'):
        ImuNoiseProfile(gyro_bias=np.zeros(2))


# ----------------------------------------------------------------------------- simulator


def test_recording_shapes_rates_and_names(ranger) -> None:
    """Stream lengths and stamp spacing follow the configured rates; names come from the model."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=(0, 3))
    config = SimulationConfig(imu_rate_hz=500.0, joint_rate_hz=125.0, start_stamp_ns=7)
    recording = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(), config)
    recording.validate()
    assert recording.imu_stamp_ns.size == math.floor(plan.duration_s * 500.0 + 1e-9) + 1
    assert recording.joint_stamp_ns.size == math.floor(plan.duration_s * 125.0 + 1e-9) + 1
    assert recording.imu_stamp_ns[0] == 7 and recording.joint_stamp_ns[0] == 7
    assert set(np.diff(recording.imu_stamp_ns)) <= {2_000_000 - 1, 2_000_000, 2_000_001}
    assert set(np.diff(recording.joint_stamp_ns)) <= {8_000_000 - 1, 8_000_000, 8_000_001}
    assert recording.joint_names == model.names
    assert recording.joint_positions.shape == (recording.joint_stamp_ns.size, 6)
    assert recording.imu_frame == 'imu_link'


def test_gravity_at_rest_and_gyro_during_an_arc(ranger) -> None:
    """At home the accelerometer reads -g (+9.81 upward); a lone joint's rate is axis * qd."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=(1, 4))
    recording, truth = simulate_recording(model, gravity, plan, return_truth=True,
                                          config=SimulationConfig(encoder_resolution_rad=0.0))
    at_rest = np.abs(truth.velocities).max(axis=1) == 0
    at_home = at_rest & (np.abs(truth.positions - model.home).max(axis=1) == 0)
    assert at_home.sum() > 500
    np.testing.assert_allclose(recording.accel[at_home], np.broadcast_to(-gravity, (
        at_home.sum(), 3)), atol=1e-12)
    assert np.linalg.norm(recording.accel[0]) == pytest.approx(9.80665)
    upward = -gravity / np.linalg.norm(gravity)
    assert recording.accel[0] @ upward == pytest.approx(9.80665)
    np.testing.assert_allclose(recording.gyro[at_home], 0.0, atol=1e-15)
    for j in (1, 4):
        rows = truth.velocities[:, j] != 0
        expected = truth.velocities[rows, j][:, None] * model.joints[j].axis
        np.testing.assert_allclose(recording.gyro[rows], expected, atol=1e-12)
    # Tilted at the extreme of an arc, gravity turns by the joint angle about its axis.
    arc = plan.arcs[0]
    k = int(round((arc.peak_time_s + 0.5 * arc.hold_s) * 1000))
    axis = model.joints[1].axis
    rotation = rotation_about_axis(axis, arc.direction * SHORT.sweep_rad)
    np.testing.assert_allclose(recording.accel[k], -rotation.T @ gravity, atol=1e-9)


def test_encoder_quantisation_and_exact_plan(ranger) -> None:
    """Encoders are multiples of the resolution and within half a step of the plan."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=(2,))
    resolution = 2 * math.pi / 2 ** 12
    config = SimulationConfig(encoder_resolution_rad=resolution, joint_rate_hz=200.0)
    recording = simulate_recording(model, gravity, plan, config=config)
    steps = recording.joint_positions / resolution
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    exact = plan.sample(np.arange(recording.joint_stamp_ns.size) / 200.0)[0]
    error = recording.joint_positions - exact
    assert np.abs(error).max() <= 0.5 * resolution + 1e-12
    assert np.abs(error).max() > 0.25 * resolution
    np.testing.assert_array_equal(quantise(exact, 0.0), exact)


def test_imu_lag_shifts_only_the_imu_stamps(ranger) -> None:
    """imu_lag_s delays every IMU stamp by the lag; samples and encoder stamps are unchanged."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=(0,))
    base = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(),
                              SimulationConfig(seed=3))
    lagged = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(),
                                SimulationConfig(seed=3, imu_lag_s=0.0042))
    np.testing.assert_array_equal(lagged.imu_stamp_ns - base.imu_stamp_ns, 4_200_000)
    np.testing.assert_array_equal(lagged.gyro, base.gyro)
    np.testing.assert_array_equal(lagged.joint_stamp_ns, base.joint_stamp_ns)
    np.testing.assert_array_equal(lagged.joint_positions, base.joint_positions)
    other_seed = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(),
                                    SimulationConfig(seed=4))
    assert not np.array_equal(other_seed.gyro, base.gyro)


def test_tracker_makes_encoders_and_imu_follow_the_lagging_joint(ranger) -> None:
    """With a tracker the motion differs from the plan; encoders and gyro follow the truth."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=(1,))
    config = SimulationConfig(encoder_resolution_rad=0.0)
    recording, truth = simulate_recording(model, gravity, plan, config=config,
                                          tracker=SecondOrderJointTracker(6, 5.0),
                                          return_truth=True)
    planned = plan.sample(truth.times_s)
    following = np.abs(planned[0][:, 1] - truth.positions[:, 1]).max()
    assert 1e-4 < following < 0.05
    # Encoder samples at 250 Hz coincide with every 4th IMU sample (to the rounding of the
    # tracker's recursion over its 4 kHz steps).
    np.testing.assert_allclose(recording.joint_positions, truth.positions[::4], atol=1e-10)
    np.testing.assert_allclose(recording.gyro, truth.velocities[:, 1:2] * model.joints[1].axis,
                               atol=1e-10)


def test_off_grid_encoder_times_are_interpolated_accurately(ranger) -> None:
    """A joint rate that does not divide the IMU rate still gives the tracked positions."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=(5,))
    # The tracker stepped on the IMU grid itself (tracker_rate_hz = imu_rate_hz).
    config = SimulationConfig(encoder_resolution_rad=0.0, joint_rate_hz=300.0,
                              tracker_rate_hz=1000.0)
    recording = simulate_recording(model, gravity, plan, config=config,
                                   tracker=SecondOrderJointTracker(6))
    # Reference: step a tracker on the 1 kHz grid, then propagate a partial step exactly,
    # with the command interpolated linearly as the tracker's first-order hold does.
    dt = 1e-3
    grid = dt * np.arange(int(plan.duration_s / dt) + 1)
    commands = plan.sample(grid)
    reference = SecondOrderJointTracker(6, initial_positions=plan.home)
    joint_times = np.arange(recording.joint_stamp_ns.size) / 300.0
    checked = 0
    for k in range(1, 700):
        reference.step(dt, *(c[k] for c in commands))
        for m in np.flatnonzero((joint_times > grid[k] + 1e-12) & (joint_times < grid[k + 1])):
            fraction = (joint_times[m] - grid[k]) / dt
            partial = copy.deepcopy(reference)
            interpolated = [c[k] + fraction * (c[k + 1] - c[k]) for c in commands]
            q = partial.step(fraction * dt, *interpolated)[0]
            np.testing.assert_allclose(recording.joint_positions[m], q, atol=1e-10)
            checked += 1
    assert checked > 100
    assert np.abs(recording.joint_positions[:210, 5] - model.home[5]).max() > 1e-2


@pytest.mark.parametrize('imu_rate_hz', [200.0, 1000.0])
def test_tracked_motion_matches_a_finely_stepped_servo(ranger, imu_rate_hz: float) -> None:
    """
    The tracked motion at the IMU samples is that of the servo stepped 50 times finer.

    Stepped on the IMU grid itself, the first-order hold put a kink in the acceleration at
    every sample (0.14 rad/s^2 off at 200 Hz), which biased the engine by 1.6 mm of tip error.
    """
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=(2,))
    config = SimulationConfig(imu_rate_hz=imu_rate_hz, joint_rate_hz=50.0,
                              encoder_resolution_rad=0.0)
    _, truth = simulate_recording(model, gravity, plan, config=config,
                                  tracker=SecondOrderJointTracker(6), return_truth=True)
    fine = 50
    grid = np.arange(1, (truth.times_s.size - 1) * fine + 1) / (imu_rate_hz * fine)
    reference = SecondOrderJointTracker(6)
    reference.reset(plan.home)
    state = reference.track(1.0 / (imu_rate_hz * fine), *plan.sample(grid))
    expected = [np.vstack([first, s[fine - 1::fine]])
                for first, s in zip((plan.home, np.zeros(6), np.zeros(6)), state)]
    errors = [np.abs(a - b).max() for a, b in zip(
        (truth.positions, truth.velocities, truth.accelerations), expected)]
    assert errors[0] < 1e-6 and errors[1] < 2e-5 and errors[2] < 3e-3, errors
    assert np.abs(truth.accelerations[:, 2]).max() > 1.0
    if imu_rate_hz == 200.0:
        # The former stepping on the IMU grid itself is far off.
        coarse = simulate_recording(model, gravity, plan, config=dataclasses.replace(
            config, tracker_rate_hz=imu_rate_hz), tracker=SecondOrderJointTracker(6),
            return_truth=True)[1]
        assert np.abs(coarse.accelerations - expected[2]).max() > 10 * errors[2]
    with pytest.raises(ShapeError, match='tracker_rate_hz'):
        SimulationConfig(tracker_rate_hz=0.0)


def test_simulator_rejects_mismatched_inputs(ranger) -> None:
    """A plan for another arm, or a bad config, is refused with the argument named."""
    model, gravity = ranger
    with pytest.raises(ShapeError, match='plan'):
        simulate_recording(model, gravity, plan_calibration(np.zeros(3), SHORT))
    with pytest.raises(ShapeError, match='imu_rate_hz'):
        SimulationConfig(imu_rate_hz=0.0)
    with pytest.raises(ShapeError, match='gravity_reference'):
        simulate_recording(model, np.zeros(2), plan_calibration(model.home, SHORT))


# ----------------------------------------------------------------------------- metrics


def test_tip_rms_error_of_a_displaced_single_axis() -> None:
    """Axis through the IMU vs one displaced by d: RMS = d sqrt(2 (1 - sin s / s))."""
    d = 0.004
    spread = 0.5
    truth = ArmModel((revolute('j', (0, 0, 1), (0, 0, 0)),))
    estimated = ArmModel((revolute('j', (0, 0, 1), (d, 0, 0)),))
    expected = 1e3 * d * math.sqrt(2 * (1 - math.sin(spread) / spread))
    got = tip_rms_error_mm(estimated, truth, n_poses=20000, spread_rad=spread, seed=2)
    assert got == pytest.approx(expected, rel=0.02)
    assert tip_rms_error_mm(truth, truth) == 0.0
    assert point_errors_mm(estimated, truth) == pytest.approx([4.0])


def test_tip_rms_error_against_forward_kinematics() -> None:
    """Cross-check with an explicit loop over poses on the 5-DOF thesis arm."""
    truth = thesis_table_5_1_arm()
    joints = list(truth.joints)
    moved = joints[2]
    joints[2] = Joint(moved.name, 'revolute', moved.axis, moved.point + [0, 0.002, 0])
    estimated = ArmModel(tuple(joints))
    rng = np.random.default_rng(9)
    q = truth.home + rng.uniform(-0.3, 0.3, size=(50, truth.dof))
    squares = [np.sum((tip_pose_from_joints(estimated, p)[:3, 3]
                       - tip_pose_from_joints(truth, p)[:3, 3]) ** 2) for p in q]
    expected = 1e3 * math.sqrt(np.mean(squares))
    assert tip_rms_error_mm(estimated, truth, n_poses=50, spread_rad=0.3, seed=9) == \
        pytest.approx(expected, rel=1e-12)
    assert expected > 0.1


def test_axis_errors_deg() -> None:
    """A 3 deg tilt reads 3 deg, a flipped axis 180 deg."""
    truth = ArmModel((revolute('a', (0, 0, 1), (0, 0, 0)), revolute('b', (1, 0, 0), (0, 0, 0))))
    tilted = (math.sin(3 * DEG), 0.0, math.cos(3 * DEG))
    estimated = ArmModel((revolute('a', tilted, (0, 0, 0)), revolute('b', (-1, 0, 0), (0, 0, 0))))
    np.testing.assert_allclose(axis_errors_deg(estimated, truth), [3.0, 180.0], atol=1e-9)
    with pytest.raises(ShapeError):
        axis_errors_deg(ArmModel(truth.joints[:1]), truth)


# ----------------------------------------------------------------------------- physics


def test_ideal_imu_matches_differentiated_forward_kinematics(ranger) -> None:
    """All joints moving at once: gyro = vee(R^T dR/dt), accel = R^T (d2p/dt2 - g) numerically."""
    model, gravity = ranger
    joints = list(model.joints)
    joints[3] = Joint('slide', 'prismatic', np.array([0.0, 0.6, 0.8]), np.zeros(3))
    for chain in (model, ArmModel(tuple(joints))):
        rng = np.random.default_rng(5)
        amplitude = rng.uniform(0.2, 0.6, chain.dof)
        omega = rng.uniform(1.0, 4.0, chain.dof)
        phase = rng.uniform(0, 2 * math.pi, chain.dof)
        t = np.linspace(0.0, 2.0, 41)

        def motion(times):
            angle = omega * times[:, None] + phase
            return (chain.home + amplitude * np.sin(angle), amplitude * omega * np.cos(angle),
                    -amplitude * omega ** 2 * np.sin(angle))

        gyro, accel = ideal_imu(chain, *motion(t), gravity)
        h = 1e-4
        pose = tip_pose_from_joints(chain, motion(t)[0])
        plus = tip_pose_from_joints(chain, motion(t + h)[0])
        minus = tip_pose_from_joints(chain, motion(t - h)[0])
        rotation_rate = np.swapaxes(pose[:, :3, :3], 1, 2) @ (plus - minus)[:, :3, :3] / (2 * h)
        body_rate = np.stack([rotation_rate[:, 2, 1], rotation_rate[:, 0, 2],
                              rotation_rate[:, 1, 0]], axis=1)
        p_ddot = (plus - 2 * pose + minus)[:, :3, 3] / h ** 2
        specific = np.einsum('nji,nj->ni', pose[:, :3, :3], p_ddot - gravity)
        np.testing.assert_allclose(gyro, body_rate, atol=1e-6)
        np.testing.assert_allclose(accel, specific, atol=2e-4)
        assert np.abs(accel + np.einsum('nji,j->ni', pose[:, :3, :3], gravity)).max() > 1.0
