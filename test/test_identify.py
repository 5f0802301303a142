"""Tests of the identification engine on simulated recordings (core.simulate is independent)."""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
import pytest

from screw_calib.core.constants import STANDARD_GRAVITY
from screw_calib.core.errors import DataError, ObservabilityError, UsageError
from screw_calib.core.identification import (
    IdentificationConfig, identify_recording, LabelledInterval, MAX_LEFT_OUT_FRACTION)
from screw_calib.core.kinematics import (
    ArmModel, axis_errors_deg, body_jacobian, gravity_in_reference, Joint, point_errors_mm,
    ranger_mark1, thesis_table_5_1_arm, tip_rms_error_mm)
from screw_calib.core.planning import ArcProtocol, CalibrationPlan, plan_calibration
from screw_calib.core.recording import Recording
from screw_calib.core.signals import filter_rows, make_kernel
from screw_calib.core.simulation import (
    ImuNoiseProfile, SecondOrderJointTracker, simulate_recording, SimulationConfig)

DEG = math.pi / 180.0
SHORT = ArcProtocol(repeats=2, periods_s=(1.0, 2.0), settle_s=0.5, rest_s=0.3)
EXACT = SimulationConfig(encoder_resolution_rad=0.0)
#: Gravity for the thesis table 5.1 arm: its reference frame (the IMU at home, arm lying
#: "flat" as in appendix E) is taken with z up, so gravity is -z.
THESIS_GRAVITY = np.array([0.0, 0.0, -STANDARD_GRAVITY])
#: Noise-free recordings: point and axis bounds [mm, deg]. Measured over the six noise-free
#: cases below: points 0.0016-0.0039 mm, axes <= 6e-12 deg.
NOISE_FREE_POINT_MM = 0.006
NOISE_FREE_AXIS_DEG = 1e-6
#: Tip RMS bound of the noisy Ranger recordings [mm]: measured 0.25-0.40 mm over BMI088
#: seeds 0-7, 0.28-0.40 mm with a 3 ms IMU lag (seeds 7-10).
NOISY_TIP_MM = 0.6


@pytest.fixture(scope='module')
def ranger():
    """Ranger Mark I model and its gravity in the reference frame."""
    model, base_to_reference = ranger_mark1()
    return model, gravity_in_reference(base_to_reference)


@pytest.fixture(scope='module')
def noisy_recordings(ranger):
    """Three BMI088 recordings with gravity (seeds 0-2), plus one with a 10 ms IMU lag."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT)
    out = [simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(seed),
                              SimulationConfig(seed=seed)) for seed in range(3)]
    out.append(simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(7),
                                  SimulationConfig(seed=7, imu_lag_s=0.010)))
    return out


def assert_screws_match(estimated, truth, point_mm: float, axis_deg: float) -> None:
    """Every joint's point within point_mm and axis within axis_deg; homes equal."""
    assert estimated.names == truth.names
    assert np.all(point_errors_mm(estimated, truth) < point_mm), point_errors_mm(estimated, truth)
    assert np.all(axis_errors_deg(estimated, truth) < axis_deg), axis_errors_deg(estimated, truth)
    np.testing.assert_allclose(estimated.home, truth.home, atol=1e-9)


# ----------------------------------------------------------------------------- noise-free


@pytest.mark.parametrize('gravity_on', [True, False])
def test_noise_free_ranger_recovers_screws(ranger, gravity_on: bool) -> None:
    """Noise-free Ranger Mark I: screws to micrometres, gravity found or not."""
    model, gravity = ranger
    g = gravity if gravity_on else np.zeros(3)
    recording = simulate_recording(model, g, plan_calibration(model.home, SHORT), None, EXACT)
    result = identify_recording(recording)
    assert_screws_match(result.model, model, NOISE_FREE_POINT_MM, NOISE_FREE_AXIS_DEG)
    assert result.gravity_detected is gravity_on
    if gravity_on:
        assert result.gravity_magnitude == pytest.approx(STANDARD_GRAVITY, abs=1e-4)
        np.testing.assert_allclose(result.gravity_reference, gravity, atol=1e-4)
    else:
        assert result.gravity_magnitude == 0.0
    assert abs(result.lag_s) < 1e-6
    assert result.skipped_intervals == () and result.warnings == ()
    for joint, diag in zip(result.model.joints, result.joints):
        assert joint.quality.arcs == 4 and joint.quality.samples > 5000
        assert diag.encoder_scale == pytest.approx(1.0, abs=1e-6)
        np.testing.assert_allclose(diag.gyro_bias, 0.0, atol=1e-9)
        assert diag.sweep_rad == pytest.approx(15 * DEG, abs=1e-9)


@pytest.mark.parametrize('gravity', [THESIS_GRAVITY, np.zeros(3)], ids=['gravity', 'micro'])
def test_thesis_table_5_1_arm(gravity: np.ndarray) -> None:
    """The 5-DOF arm of thesis table 5.1 is recovered exactly (table 5.2 reached < 0.1 mm)."""
    model = thesis_table_5_1_arm()
    recording = simulate_recording(model, gravity, plan_calibration(model.home, SHORT), None,
                                   EXACT)
    result = identify_recording(recording)
    assert_screws_match(result.model, model, NOISE_FREE_POINT_MM, NOISE_FREE_AXIS_DEG)
    expected_points = np.array([[1.2, 0, 0], [0, 0, 0], [0.7, 0, 0], [0.6, 0, 0], [0.3, 0, 0]])
    np.testing.assert_allclose([j.point for j in result.model.joints], expected_points,
                               atol=1e-5)
    # Joint 2's axis passes through the IMU: flagged, but its point is still right.
    assert any('joint_2: IMU is 0.0 mm from the axis' in w for w in result.warnings)


def minimum_jerk(t: np.ndarray, start: float, duration: float,
                 amplitude: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest move 0 -> amplitude on [start, start + duration]: (q, qd, qdd)."""
    tau = np.clip((t - start) / duration, 0.0, 1.0)
    inside = (t > start) & (t < start + duration)
    q = amplitude * (10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5)
    qd = inside * amplitude * (30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4) / duration
    qdd = inside * amplitude * (60 * tau - 180 * tau ** 2 + 120 * tau ** 3) / duration ** 2
    return q, qd, qdd


def test_distal_joint_parked_away_from_home_is_compensated(ranger) -> None:
    """Joint 5 parked at +0.4 rad while joint 2 arcs: its screw still lands in the home frame."""
    model, gravity = ranger
    protocol = dataclasses.replace(SHORT, settle_s=1.5)
    plan = plan_calibration(model.home, protocol)
    _, start, end = next(w for w in plan.joint_windows if w[0] == 1)

    class ParkedPlan(CalibrationPlan):
        """The same plan with joint 5 moved to +0.4 rad and back around joint 2's arcs."""

        def sample(self, times_s):
            q, qd, qdd = super().sample(times_s)
            t = np.asarray(times_s, dtype=float)
            up = minimum_jerk(t, start + 0.1, 0.7, 0.4)
            down = minimum_jerk(t, end - 0.8, 0.7, -0.4)
            for k in range(3):
                (q, qd, qdd)[k][:, 4] += up[k] + down[k]
            return q, qd, qdd

    parked = ParkedPlan(plan.home, plan.protocol, plan.joint_order)
    recording = simulate_recording(model, gravity, parked, None, EXACT)
    result = identify_recording(recording)
    window = list(result.joints[1].windows)
    assert len(window) == 1
    assert_screws_match(result.model, model, NOISE_FREE_POINT_MM, NOISE_FREE_AXIS_DEG)


# ----------------------------------------------------------------------------- noisy


def test_noisy_recordings_land_within_their_reported_uncertainty(ranger,
                                                                 noisy_recordings) -> None:
    """Over three seeds, errors / reported sigmas have an RMS near 1; biases are recovered."""
    model, _ = ranger
    point_z, axis_z = [], []
    for seed, recording in enumerate(noisy_recordings[:3]):
        result = identify_recording(recording)
        quality = [j.quality for j in result.model.joints]
        point_z += list(point_errors_mm(result.model, model) /
                        np.array([q.point_std_mm for q in quality]))
        axis_z += list(axis_errors_deg(result.model, model) /
                       np.array([q.axis_std_deg for q in quality]))
        assert tip_rms_error_mm(result.model, model) < NOISY_TIP_MM
        assert np.all(axis_errors_deg(result.model, model) < 0.05)    # measured <= 0.035 deg
        assert result.gravity_magnitude == pytest.approx(STANDARD_GRAVITY, abs=0.05)
        profile = ImuNoiseProfile.bmi088(seed)
        np.testing.assert_allclose(result.metadata['accel_bias'], profile.accel_bias, atol=0.01)
        np.testing.assert_allclose(result.metadata['gyro_bias'], profile.gyro_bias, atol=1e-4)
    for z in (np.array(point_z), np.array(axis_z)):
        assert z.max() < 4.0, z
        assert 0.55 < math.sqrt(float(np.mean(z ** 2))) < 1.6, z


def test_unknown_lag_is_estimated_and_removed(ranger, noisy_recordings) -> None:
    """A 10 ms IMU lag is found to 0.1 ms; ignoring it costs accuracy (0.47 mm against 0.30)."""
    model, _ = ranger
    recording = noisy_recordings[3]
    result = identify_recording(recording)
    assert result.lag_s == pytest.approx(0.010, abs=1e-4)
    assert result.model.metadata['lag_s'] == result.lag_s
    tip = tip_rms_error_mm(result.model, model)
    assert tip < NOISY_TIP_MM
    ignored = identify_recording(recording, IdentificationConfig(estimate_lag=False))
    assert ignored.lag_s == 0.0
    assert tip_rms_error_mm(ignored.model, model) > 1.3 * tip


def test_the_lag_search_gives_the_same_lag_one_lag_at_a_time(
        noisy_recordings, monkeypatch) -> None:
    """The coarse and fine searches cost blocks of lags at once; one per block is the same."""
    from screw_calib.core.identification import lag as lag_search

    recording = noisy_recordings[3]
    in_blocks = identify_recording(recording).lag_s
    monkeypatch.setattr(lag_search, 'LAG_BLOCK_VALUES', 1)
    assert identify_recording(recording).lag_s == in_blocks
    assert in_blocks == pytest.approx(0.010, abs=1e-4)


def test_an_80_ms_lag_is_found_by_the_default_search(ranger) -> None:
    """An 80 ms IMU lag (wireless IMUs show 70-90 ms) lies inside the default +-0.5 s search."""
    model, gravity = ranger
    recording = simulate_recording(model, gravity, plan_calibration(model.home, SHORT),
                                   ImuNoiseProfile.bmi088(8),
                                   SimulationConfig(seed=8, imu_lag_s=0.08))
    result = identify_recording(recording)
    assert result.lag_s == pytest.approx(0.08, abs=2e-4)
    assert tip_rms_error_mm(result.model, model) < NOISY_TIP_MM
    assert not any('search limit' in w for w in result.warnings)
    narrow = identify_recording(recording, IdentificationConfig(max_lag_s=0.05))
    assert narrow.lag_s == pytest.approx(0.05, abs=1e-4)
    assert any('search limit' in w for w in narrow.warnings)


# ----------------------------------------------------------------------------- segmentation


def test_overlapping_motion_is_skipped_and_the_rest_still_used(ranger) -> None:
    """Joint 3 moves during one of joint 2's arcs: skipped, reported, the rest is exact."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT)
    arc = [a for a in plan.arcs if a.joint_index == 1][1]

    class OverlapPlan(CalibrationPlan):
        """Adds a joint-3 excursion in the middle of joint 2's second arc."""

        def sample(self, times_s):
            q, qd, qdd = super().sample(times_s)
            t = np.asarray(times_s)
            tau = np.clip((t - arc.start_s) / (arc.end_s - arc.start_s), 0.0, 1.0)
            s = np.sin(math.pi * tau)
            q[:, 2] += 0.1 * s ** 4
            qd[:, 2] += 0.4 * math.pi * s ** 3 * np.cos(math.pi * tau) / (arc.end_s - arc.start_s)
            qdd[:, 2] += 0.4 * math.pi ** 2 * (3 * s ** 2 * np.cos(math.pi * tau) ** 2 - s ** 4) \
                / (arc.end_s - arc.start_s) ** 2
            return q, qd, qdd

    overlap = OverlapPlan(plan.home, plan.protocol, plan.joint_order)
    recording = simulate_recording(model, gravity, overlap, None, EXACT)
    result = identify_recording(recording)
    skipped = [s for s in result.skipped_intervals if 'several joints' in s.reason]
    assert len(skipped) == 1 and set(skipped[0].joints) == {'joint_2', 'joint_3'}
    assert skipped[0].start_s <= arc.start_s + 0.3 and skipped[0].end_s >= arc.end_s - 0.3
    assert result.model.joints[1].quality.arcs == 3
    assert_screws_match(result.model, model, NOISE_FREE_POINT_MM, NOISE_FREE_AXIS_DEG)
    # The labelled intervals: every joint's windows and the excluded one, in time order.
    windows = sorted((d.name, w) for d in result.joints for w in d.windows)
    assert sorted((i.label, (i.start_s, i.end_s)) for i in result.intervals
                  if i.kind == 'window') == windows
    excluded = [i for i in result.intervals if i.kind == 'excluded']
    assert [(i.start_s, i.end_s, i.label) for i in excluded] == [
        (s.start_s, s.end_s, s.reason) for s in result.skipped_intervals]
    assert [i.start_s for i in result.intervals] == sorted(i.start_s for i in result.intervals)
    added = result.with_intervals([LabelledInterval('verification', 'verification', 90.0, 99.0),
                                   ('imu_pass', 'IMU pass', -20.0, -1.0)])
    assert added.intervals[0] == ('imu_pass', 'IMU pass', -20.0, -1.0)
    assert added.intervals[-1].kind == 'verification' and added.intervals[1:-1] == \
        result.intervals
    with pytest.raises(UsageError, match="interval kind: expected one of .* got 'arcs'"):
        result.with_intervals([('arcs', 'arcs', 0.0, 1.0)])
    with pytest.raises(UsageError, match="interval 'late': end_s must be >= start_s"):
        result.with_intervals([('verification', 'late', 5.0, 4.0)])


def test_joint_that_never_moves_is_an_error_naming_it(ranger) -> None:
    """Only joints 1-3 move: identifying all six raises; leaving 4-6 out works."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=[0, 1, 2])
    recording = simulate_recording(model, gravity, plan, None, EXACT)
    with pytest.raises(ObservabilityError, match="joint 'joint_4': never moves"):
        identify_recording(recording)
    order = ('joint_1', 'joint_2', 'joint_3')
    result = identify_recording(recording, IdentificationConfig(joint_order=order))
    assert result.model.names == order
    for got, name in zip(result.model.joints, order):
        truth = model.joint(name)
        assert np.degrees(np.arccos(min(1.0, got.axis @ truth.axis))) < 0.001
        # Points: the reference frame is the same IMU-at-home frame.
        offset = got.point - truth.point
        assert np.linalg.norm(offset - truth.axis * (truth.axis @ offset)) < 1e-5


def test_small_and_tiny_arcs(ranger) -> None:
    """3 deg arcs identify with a warning; 0.5 deg arcs are an ObservabilityError."""
    model, gravity = ranger
    small = ArcProtocol(sweep_rad=3 * DEG, repeats=2, periods_s=(1.0, 2.0), settle_s=0.5,
                        rest_s=0.3)
    recording = simulate_recording(model, gravity, plan_calibration(model.home, small,
                                                                    joints=[1]), None, EXACT)
    result = identify_recording(recording, IdentificationConfig(joint_order=('joint_2',)))
    assert any('sweeps 3.00 deg, below 5.0 deg' in w for w in result.warnings)
    tiny = dataclasses.replace(small, sweep_rad=0.5 * DEG)
    recording = simulate_recording(model, gravity, plan_calibration(model.home, tiny,
                                                                    joints=[1]), None, EXACT)
    with pytest.raises(ObservabilityError, match='too small'):
        identify_recording(recording, IdentificationConfig(joint_order=('joint_2',),
                                                           motion_threshold_rad_s=0.002))


# ----------------------------------------------------------------------------- bad input


@pytest.fixture(scope='module')
def one_joint_recording(ranger) -> Recording:
    """Simulate a noise-free recording of joint 2 only."""
    model, gravity = ranger
    return simulate_recording(model, gravity, plan_calibration(model.home, SHORT, joints=[1]),
                              None, EXACT)


def test_isolated_nan_rows_are_left_out_and_too_many_refused(
        one_joint_recording: Recording) -> None:
    """One NaN row is left out with a warning naming it; above MAX_LEFT_OUT_FRACTION: refused."""
    config = IdentificationConfig(joint_order=('joint_2',))
    reference = identify_recording(one_joint_recording, config)
    accel = one_joint_recording.accel.copy()
    accel[1234, 1] = np.nan
    result = identify_recording(dataclasses.replace(one_joint_recording, accel=accel), config)
    count = one_joint_recording.imu_stamp_ns.size
    assert f'imu: 1 of {count} messages have NaN/Inf gyro/accel (first at message 1234): ' \
        'left out' in result.warnings
    # One sample fewer of a noise-free recording: the same screw.
    assert np.allclose(result.model.joints[0].axis, reference.model.joints[0].axis, atol=1e-6)
    too_many = int(MAX_LEFT_OUT_FRACTION * count) + 1
    accel[2000:2000 + too_many, 0] = np.inf
    with pytest.raises(DataError, match=rf'{too_many + 1} bad samples, expected at most '
                                        rf'{100 * MAX_LEFT_OUT_FRACTION:g}% of {count}'):
        identify_recording(dataclasses.replace(one_joint_recording, accel=accel), config)


def test_encoders_in_degrees_are_rejected(one_joint_recording: Recording) -> None:
    """Encoder positions in degrees: the gyro/encoder rate ratio exposes it."""
    bad = dataclasses.replace(one_joint_recording,
                              joint_positions=np.degrees(one_joint_recording.joint_positions))
    with pytest.raises(DataError, match='radians'):
        identify_recording(bad, IdentificationConfig(joint_order=('joint_2',),
                                                     motion_threshold_rad_s=0.5))


def test_unknown_joint_and_bad_config() -> None:
    """Config fields are validated, naming the field."""
    with pytest.raises(DataError, match='gravity'):
        IdentificationConfig(gravity='maybe')
    with pytest.raises(DataError, match='method'):
        IdentificationConfig(method='magic')
    with pytest.raises(DataError, match='kernel_width_s'):
        IdentificationConfig(kernel_width_s=-1.0)
    with pytest.raises(DataError, match='joint_order'):
        IdentificationConfig(joint_order=('a', 'a'))


def test_unknown_joint_name(one_joint_recording: Recording) -> None:
    """A chain joint missing from the recording raises."""
    with pytest.raises(DataError, match="unknown \\['elbow'\\]"):
        identify_recording(one_joint_recording, IdentificationConfig(joint_order=('elbow',)))


@pytest.mark.parametrize('method', ['screw', 'thesis'])
def test_clipped_gyro_is_left_out_with_one_warning(ranger, method: str) -> None:
    """
    A noisy gyro clipped at 80 % of its peak: one saturation warning, the samples left out.

    Saturation has one detector (``checks.plateau_samples``); the screw engine adds, per joint,
    how many of its window samples that took.
    """
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=[1])
    recording = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(6),
                                   SimulationConfig(seed=6))
    config = IdentificationConfig(joint_order=('joint_2',), method=method)
    assert not any('saturat' in text for text in identify_recording(recording, config).warnings)
    gyro = recording.gyro.copy()
    limit = 0.8 * np.abs(gyro[:, 0]).max()
    clipped = dataclasses.replace(recording, gyro=np.clip(gyro, -limit, limit))
    result = identify_recording(clipped, config)
    saturation = [text for text in result.warnings if 'saturates' in text]
    assert len(saturation) == 1
    assert saturation[0].startswith('gyro saturates: axis x at ')
    assert f'{limit:.4g} rad/s' in saturation[0]
    if method == 'screw':
        at_limit = (np.abs(clipped.gyro) >= limit).any(axis=1)
        t = clipped.imu_time
        windows = result.joints[0].windows
        inside = np.zeros(t.size, dtype=bool)
        for start, end in windows:
            inside |= (t >= start + result.lag_s) & (t <= end + result.lag_s)
        count = int(np.sum(at_limit & inside))
        assert count > 0
        assert any(text.startswith(f'joint_2: {count} of its {int(inside.sum())} IMU samples '
                                   'are clipped') for text in result.warnings)


def test_a_joint_clipped_for_most_of_its_samples_is_refused(ranger) -> None:
    """Clipped at 15 % of the peak: too little is left; the error names joint, counts, minimum."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=[1])
    recording = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(6),
                                   SimulationConfig(seed=6))
    limit = 0.15 * np.abs(recording.gyro).max()
    clipped = dataclasses.replace(recording, gyro=np.clip(recording.gyro, -limit, limit))
    count = int(np.sum((np.abs(clipped.gyro) >= limit).any(axis=1)))
    with pytest.raises(DataError, match=rf"joint 'joint_2': {count} of its \d+ IMU samples are "
                                        r'clipped .*; the \d+ used carry \d+% of its motion, '
                                        r'expected at least 25%'):
        identify_recording(clipped, IdentificationConfig(joint_order=('joint_2',)))


def test_progress_is_reported_up_to_one(one_joint_recording: Recording) -> None:
    """The progress callback sees non-decreasing fractions ending at 1."""
    seen: list[float] = []
    identify_recording(one_joint_recording, IdentificationConfig(joint_order=('joint_2',)),
                       progress=seen.append)
    assert seen[-1] == 1.0 and all(b >= a for a, b in zip(seen, seen[1:]))


# ----------------------------------------------------------------------------- kernel


def test_kernel_moves_the_derivative_exactly_onto_itself() -> None:
    """Check h * xdot = -h' * x and h * xddot = h'' * x for a smooth signal (1e-9 relative)."""
    dt = 1e-3
    t = np.arange(0.0, 3.0, dt)
    x = np.sin(2.0 * t) + 0.3 * np.cos(5.0 * t)
    xd = 2.0 * np.cos(2.0 * t) - 1.5 * np.sin(5.0 * t)
    xdd = -4.0 * np.sin(2.0 * t) - 7.5 * np.cos(5.0 * t)
    kernel = make_kernel(0.2, dt)
    assert kernel.weights.sum() == pytest.approx(1.0)
    direct = filter_rows(xd, kernel.weights, kernel.stride)
    moved = filter_rows(x, -kernel.first_derivative, kernel.stride)
    np.testing.assert_allclose(moved, direct, atol=1e-9 * np.abs(direct).max())
    np.testing.assert_allclose(filter_rows(x, kernel.second_derivative, kernel.stride),
                               filter_rows(xdd, kernel.weights, kernel.stride), atol=1e-8)


def test_dropped_imu_samples_and_a_gap_are_resampled(ranger) -> None:
    """3 % of IMU messages dropped plus a 0.2 s gap: warned, screws still to micrometres."""
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=[1, 2])
    recording = simulate_recording(model, gravity, plan, None, EXACT)
    rng = np.random.default_rng(11)
    keep = rng.uniform(size=recording.imu_stamp_ns.size) > 0.03
    t = recording.imu_time
    keep &= ~((t > 12.0) & (t < 12.2))            # inside joint 2's arcs
    thinned = dataclasses.replace(recording, imu_stamp_ns=recording.imu_stamp_ns[keep],
                                  gyro=recording.gyro[keep], accel=recording.accel[keep])
    config = IdentificationConfig(joint_order=('joint_2', 'joint_3'))
    result = identify_recording(thinned, config)
    gap_warnings = [w for w in result.warnings if 'gap' in w]
    assert len(gap_warnings) == 1 and gap_warnings[0].startswith('imu: 1 gap longer than'), \
        gap_warnings
    assert any('resampled on a uniform grid' in w for w in result.warnings)
    truth = ArmModel(model.joints[1:3])
    # Measured 0.0012-0.0023 mm over drop seeds 11-15; axes <= 3e-14 deg.
    assert np.all(point_errors_mm(result.model, truth) < 0.004)
    assert np.all(axis_errors_deg(result.model, truth) < NOISE_FREE_AXIS_DEG)


def _vibration_warnings(warnings: Sequence[str]) -> list[str]:
    return [text for text in warnings if 'vibration' in text]


def test_vibration_is_reported_once_per_cause(ranger) -> None:
    """
    Steady tones belong to the data checks, motion-excited vibration to the engine, never both.

    BMI088 noise, joint 2 alone. A 25 Hz ringing of 1 m/s^2 that follows the joint speed is a
    tone: only the data checks' narrowband warning (the engine's per-joint test sees it too and
    stays quiet). The same ringing at 0.5 m/s^2 is below the narrowband floor: only the
    engine's motion-excited warning. A vibration whose frequency follows the speed (a motor,
    20-60 Hz) has no tone: only the engine's warning. The fit is unchanged in every case.
    """
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=[1])
    recording, truth = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(4),
                                          SimulationConfig(seed=4), return_truth=True)
    config = IdentificationConfig(joint_order=('joint_2',))
    clean = identify_recording(recording, config)
    assert clean.warnings == ()
    speed = np.abs(truth.velocities[:, 1]) / np.abs(truth.velocities[:, 1]).max()
    direction = np.array([1.0, 0.5, -0.7])
    dt = float(np.median(np.diff(truth.times_s)))
    motor = np.sin(2 * math.pi * np.cumsum(20.0 + 40.0 * speed) * dt) * speed
    cases = {
        'tone': (np.sin(2 * math.pi * 25.0 * truth.times_s) * speed, 'narrowband vibration'),
        'weak tone': (0.5 * np.sin(2 * math.pi * 25.0 * truth.times_s) * speed,
                      'joint_2: motion-excited vibration'),
        'motor': (motor, 'joint_2: motion-excited vibration'),
    }
    for label, (shake, expected) in cases.items():
        shaken = dataclasses.replace(recording, accel=recording.accel + shake[:, None] * direction)
        result = identify_recording(shaken, config)
        found = _vibration_warnings(result.warnings)
        assert len(found) == 1 and expected in found[0], (label, result.warnings)
        assert abs(result.model.joints[0].quality.point_std_mm
                   - clean.model.joints[0].quality.point_std_mm) < 0.1, label


@pytest.mark.parametrize('imu_rate_hz, joint_rate_hz', [(200.0, 50.0), (1000.0, 250.0)])
def test_fast_arcs_at_a_low_imu_rate_are_no_vibration(ranger, imu_rate_hz: float,
                                                      joint_rate_hz: float) -> None:
    """
    0.5 s arcs at 200 Hz (as bags/ranger_mark1_sample) give no vibration warning; ringing does.

    The arcs' own jerk steps once read as 6 x the rest noise above 15 Hz at 200 Hz (white noise
    per sample is lower there than at 1 kHz). A 25 Hz ringing of 0.5 m/s^2 following the joint
    speed is still flagged at both rates.
    """
    model, gravity = ranger
    protocol = ArcProtocol(repeats=2, periods_s=(0.5, 1.0), rest_s=0.3, hold_s=0.1,
                           settle_s=0.6)
    plan = plan_calibration(model.home, protocol, joints=[2])
    recording, truth = simulate_recording(
        model, gravity, plan, ImuNoiseProfile.bmi088(3),
        SimulationConfig(imu_rate_hz=imu_rate_hz, joint_rate_hz=joint_rate_hz, seed=3),
        return_truth=True)
    config = IdentificationConfig(joint_order=('joint_3',))
    clean = identify_recording(recording, config)
    assert not _vibration_warnings(clean.warnings), clean.warnings
    speed = np.abs(truth.velocities[:, 2]) / np.abs(truth.velocities[:, 2]).max()
    ringing = 0.5 * np.sin(2 * math.pi * 25.0 * truth.times_s) * speed
    shaken = dataclasses.replace(recording,
                                 accel=recording.accel + ringing[:, None] * [1.0, 0.5, -0.7])
    result = identify_recording(shaken, config)
    assert any('joint_3: motion-excited vibration' in w for w in result.warnings)


class JogPlan(CalibrationPlan):
    """A person jogging joints: one-way moves to random angles, never exactly back home."""

    def __init__(self, home: np.ndarray, moves: list[tuple[int, float, float, float]]) -> None:
        super().__init__(home, SHORT, [0])
        self.moves = moves                     # (joint, start_s, duration_s, delta_rad)
        self.duration_s = max(s + d for _, s, d, _ in moves) + 1.0

    def sample(self, times_s):
        t = np.asarray(times_s, dtype=float)
        q = np.tile(self.home, (t.size, 1))
        qd = np.zeros_like(q)
        qdd = np.zeros_like(q)
        for joint, start, duration, delta in self.moves:
            move = minimum_jerk(t, start, duration, delta)
            for k in range(3):
                (q, qd, qdd)[k][:, joint] += move[k]
        return q, qd, qdd


def test_jogged_joints_left_off_home_give_a_consistent_chain(ranger) -> None:
    """
    Irregular moves, joints left up to 0.6 deg off where they started, a 2 ms lag.

    Home becomes where each joint rests longest; the screws must then be those of the true
    chain written in the IMU frame at that home (body Jacobian of the truth at that pose).
    """
    model, gravity = ranger
    rng = np.random.default_rng(2)
    moves, t = [], 1.0
    for joint in range(model.dof):
        position = 0.0
        for target in list(rng.choice([-1, 1], 5) * rng.uniform(8, 25, 5) * DEG) + [
                rng.uniform(-0.01, 0.01)]:
            duration = rng.uniform(0.5, 1.5)
            moves.append((joint, t, duration, target - position))
            position = target
            t += duration + rng.uniform(0.1, 0.6)
        t += 0.8
    recording = simulate_recording(model, gravity, JogPlan(model.home, moves), None,
                                   SimulationConfig(encoder_resolution_rad=0.0,
                                                    imu_lag_s=0.002))
    result = identify_recording(recording)
    assert result.lag_s == pytest.approx(0.002, abs=2e-5)
    assert np.abs(result.home - model.home).max() > 0.002       # home moved for some joints
    body = body_jacobian(model, result.home)
    truth = ArmModel(tuple(
        Joint(name=j.name, type='revolute', axis=body[:3, i],
              point=np.cross(body[:3, i], body[3:, i]), home=float(result.home[i]))
        for i, j in enumerate(model.joints)))
    assert_screws_match(result.model, truth, NOISE_FREE_POINT_MM, NOISE_FREE_AXIS_DEG)
    assert tip_rms_error_mm(result.model, truth) < 2e-4           # measured 9.0e-5 mm


def test_joint_quality_counts_out_and_back_arcs_of_a_tracked_arm(ranger) -> None:
    """
    ``JointQuality.arcs`` is the number of planned out-and-back arcs (3 fast + 3 slow).

    The 8 Hz servo settles past home after each fast arc; the live pipeline reported 9 arcs
    for these 6 before arcs were counted as excursions from rest at home.
    """
    model, gravity = ranger
    plan = plan_calibration(model.home, ArcProtocol(repeats=3, periods_s=(1.0, 2.5)),
                            joints=[4])
    recording = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(4),
                                   SimulationConfig(seed=4),
                                   tracker=SecondOrderJointTracker(model.dof))
    name = model.names[4]
    result = identify_recording(recording, IdentificationConfig(joint_order=(name,)))
    assert result.model.joint(name).quality.arcs == 6
    assert len(result.joints[0].arcs) == 6
    assert not any('arcs' in text for text in result.warnings)


def test_data_checks_run_inside_the_engine_for_both_methods(ranger) -> None:
    """
    ``core.data_checks`` errors raise and its warnings reach ``result.warnings`` (both methods).

    A 3 s forward jump of the IMU clock halfway is a clock-jump ``DataError`` (the engine alone
    called it an encoder-scale error); a 30 Hz mount vibration of 0.3 m/s^2 RMS is a
    narrowband-vibration warning.
    """
    model, gravity = ranger
    plan = plan_calibration(model.home, SHORT, joints=[1])
    noise = ImuNoiseProfile.bmi088(5)
    clean = simulate_recording(model, gravity, plan, noise, SimulationConfig(seed=5))
    stamps = clean.imu_stamp_ns.copy()
    stamps[stamps.size // 2:] += 3_000_000_000
    jumped = dataclasses.replace(clean, imu_stamp_ns=stamps)
    shaken = simulate_recording(
        model, gravity, plan,
        dataclasses.replace(noise, vibration_accel_rms=0.3, vibration_frequency_hz=30.0),
        SimulationConfig(seed=5))
    for method in ('screw', 'thesis'):
        config = IdentificationConfig(joint_order=('joint_2',), method=method)
        assert not any('vibration' in text for text in
                       identify_recording(clean, config).warnings)
        with pytest.raises(DataError, match='header stamps jump forward by 3.0'):
            identify_recording(jumped, config)
        warnings = identify_recording(shaken, config).warnings
        assert any(text.startswith('accelerometer') and 'narrowband vibration at 30.0 Hz'
                   in text for text in warnings), warnings


# Measured 0.0084 mm with the servo stepped between IMU samples, 4.03 mm on the IMU grid.
@pytest.mark.parametrize('tracker_rate_hz, bound_mm', [(None, 0.015), (200.0, 1.0)])
def test_tracked_arm_at_a_200_hz_imu(ranger, tracker_rate_hz: float | None,
                                     bound_mm: float) -> None:
    """
    Ideal IMU at 200 Hz, 50 Hz encoders, the 8 Hz servo: the point within 0.015 mm.

    It was 4 mm off (1.6 mm tip RMS over the arm) while the simulator stepped the servo on the
    IMU grid (``tracker_rate_hz=200``, kept here as the case the bound must catch): the
    acceleration kinked at every sample, which no sampled integral of the motion can follow.
    """
    model, gravity = ranger
    plan = plan_calibration(model.home, ArcProtocol(repeats=3), joints=[2])
    config = SimulationConfig(imu_rate_hz=200.0, joint_rate_hz=50.0, encoder_resolution_rad=0.0)
    if tracker_rate_hz is not None:
        config = dataclasses.replace(config, tracker_rate_hz=tracker_rate_hz)
    recording = simulate_recording(model, gravity, plan, None, config,
                                   tracker=SecondOrderJointTracker(model.dof))
    result = identify_recording(recording, IdentificationConfig(joint_order=('joint_3',)))
    found, truth = result.model.joint('joint_3'), model.joint('joint_3')
    error_mm = 1e3 * float(np.linalg.norm(found.point - truth.point))
    if tracker_rate_hz is None:
        assert error_mm < bound_mm
        assert math.degrees(math.acos(min(1.0, float(found.axis @ truth.axis)))) < 1e-3
    else:
        assert error_mm > bound_mm
