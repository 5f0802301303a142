"""The IMU intrinsics pass: its plan within the limits, and the engine finding any pass."""

from dataclasses import replace
import math

import numpy as np
import pytest

from screw_calib.core.errors import DataError, PlanningError
from screw_calib.core.identification import (
    calibrate_imu, crop_recording, IdentificationConfig, identify_recording, ImuCalibration)
from screw_calib.core.identification.imu_calibration import find_holds
from screw_calib.core.kinematics import gravity_in_reference, ranger_mark1
from screw_calib.core.planning import (
    JointLimits, MIN_SPREAD, orientation_spread, plan_calibration, plan_imu_pass)
from screw_calib.core.recording import Recording
from screw_calib.core.sensors import ideal_imu
from screw_calib.core.simulation import sensor_profile

RATE_HZ = 250.0


def ranger_limits(model, velocity=1.5, acceleration=3.0, reach=2.5):
    """Ranger limits: +-reach about home, the given rate limits."""
    n = model.dof
    return JointLimits(model.home - reach, model.home + reach, np.full(n, velocity),
                       np.full(n, acceleration))


def test_plan_stays_within_limits_and_spreads_gravity():
    model, base = ranger_mark1()
    limits = ranger_limits(model)
    plan = plan_imu_pass(model.home, limits, model, gravity_in_reference(base))
    plan.check_limits(limits)
    # Independent of the plan's own peaks: finite differences of the sampled motion.
    t = np.arange(0.0, plan.duration_s, 1e-3)
    q, qd, _ = plan.sample(t)
    assert np.all(q >= limits.lower - 1e-9) and np.all(q <= limits.upper + 1e-9)
    rate = np.abs(np.diff(q, axis=0)) / 1e-3
    assert rate.max() <= 1.5 * (1.0 + 1e-3)
    assert np.abs(np.diff(qd, axis=0) / 1e-3).max() <= 3.0 * 1.01
    assert plan.duration_s <= 60.0
    assert plan.orientations >= 14
    assert abs(plan.rotation_rad) >= math.pi - 1e-9
    # Only one joint moves in the rotation.
    assert np.count_nonzero(np.abs(plan.poses[-1] - plan.poses[-2]) > 1e-9) == 1
    assert plan.spread >= MIN_SPREAD
    assert plan.spread == pytest.approx(orientation_spread(plan.gravity_directions))
    # The wrist alone reaches the spread: the proximal joints stay at home.
    assert np.allclose(plan.poses[:, :3], model.home[:3])
    lines = plan.describe()
    assert f'{plan.duration_s:.1f} s' in lines[0] and f'{plan.spread:.3f}' in lines[0]
    assert len(lines) == 1 + plan.orientations


def test_plan_the_limits_do_not_allow_is_refused_with_the_reason():
    model, base = ranger_mark1()
    with pytest.raises(PlanningError, match='spread of only .* no pass'):
        plan_imu_pass(model.home, ranger_limits(model, reach=0.05), model,
                      gravity_in_reference(base))
    with pytest.raises(PlanningError, match=r'even 10 orientations take .* no pass'):
        plan_imu_pass(model.home, ranger_limits(model, velocity=0.05), model,
                      gravity_in_reference(base))


def test_plan_reduced_by_the_duration_says_so():
    model, base = ranger_mark1()
    full = plan_imu_pass(model.home, ranger_limits(model), model, gravity_in_reference(base))
    short = plan_imu_pass(model.home, ranger_limits(model), model, gravity_in_reference(base),
                          max_duration_s=0.85 * full.duration_s)
    assert short.orientations < full.orientations
    assert short.duration_s <= 0.85 * full.duration_s
    assert any('orientations instead of 14' in note for note in short.notes)


def other_generator(model, gravity, imu, seed, arcs_first=True, arcs_after=False,
                    holds_after=()):
    """
    Make a pass without the planner (after arcs of the arc planner when ``arcs_first``).

    ``holds_after``: poses held 1.5 s each after everything else (a verification motion).

    Random wrist poses in random order, 2-2.5 s holds, cosine moves, and a 200 deg turn of
    joint 4 (not the last).
    """
    rng = np.random.default_rng(seed)
    home = model.home
    poses = [home]
    for _ in range(13):
        pose = home.copy()
        pose[3:] += rng.uniform(-2.8, 2.8, size=3)
        poses.append(pose)
    turned = poses[-1].copy()
    turned[4] += math.radians(200.0)
    poses += [turned, home]
    dt = 1.0 / RATE_HZ
    q_parts, qd_parts, qdd_parts = [], [], []

    def hold(pose, seconds):
        count = int(seconds / dt)
        q_parts.append(np.tile(pose, (count, 1)))
        qd_parts.append(np.zeros((count, home.size)))
        qdd_parts.append(np.zeros((count, home.size)))

    def arcs():
        plan = plan_calibration(home, joints=[5])
        t = np.arange(0.0, plan.duration_s, dt)
        for part, value in zip((q_parts, qd_parts, qdd_parts), plan.sample(t)):
            part.append(value)

    def move(start, end):
        length = 1.0 + 0.6 * float(np.max(np.abs(end - start)))
        tau = np.arange(0.0, length, dt) / length
        s = 0.5 - 0.5 * np.cos(math.pi * tau)
        ds = 0.5 * math.pi * np.sin(math.pi * tau) / length
        dds = 0.5 * math.pi ** 2 * np.cos(math.pi * tau) / length ** 2
        delta = end - start
        q_parts.append(start + s[:, None] * delta)
        qd_parts.append(ds[:, None] * delta)
        qdd_parts.append(dds[:, None] * delta)

    if arcs_first:
        arcs()
    hold(home, 2.0)
    for start, end in zip(poses[:-1], poses[1:]):
        move(start, end)
        hold(end, 2.0 + rng.uniform(0.0, 0.5))
    if arcs_after:
        arcs()
    for pose in holds_after:
        move(q_parts[-1][-1], pose)
        hold(pose, 1.5)
    q, qd, qdd = (np.concatenate(p) for p in (q_parts, qd_parts, qdd_parts))
    gyro, accel = ideal_imu(model, q, qd, qdd, gravity)
    gyro, accel = imu.apply(gyro, accel, RATE_HZ, np.random.default_rng(seed))
    stamps = (np.arange(q.shape[0]) * dt * 1e9).astype(np.int64) + 10 ** 18
    every = 2
    return Recording(imu_stamp_ns=stamps, gyro=gyro, accel=accel,
                     joint_stamp_ns=stamps[::every], joint_names=model.names,
                     joint_positions=q[::every], imu_frame='imu')


def frame_matrices(imu):
    """Return the simulated matrices in the engine's frame (the accelerometer's polar factor)."""
    u, _, vt = np.linalg.svd(imu.accel_matrix())
    rotation = u @ vt
    return imu.accel_matrix() @ rotation.T, imu.gyro_matrix() @ rotation.T


def consumer_without_stamp_terms(seed):
    """Return the consumer IMU's sample terms (the test's own stamps are ideal)."""
    return sensor_profile('consumer', seed).imu.without('clock_rate', 'stamp_jitter')


def test_engine_finds_a_pass_another_generator_made():
    model, base = ranger_mark1()
    imu = consumer_without_stamp_terms(3)
    recording = other_generator(model, gravity_in_reference(base), imu, seed=3)
    search = calibrate_imu(recording)
    assert search.calibration is not None, search.reason
    found = search.calibration
    accel_true, gyro_true = frame_matrices(imu)
    # Uncalibrated, the matrices are 1-2 % off identity; the pass recovers them to 0.1 / 0.2 %.
    assert np.abs(accel_true - np.eye(3)).max() > 5e-3
    assert np.abs(found.accel_matrix - accel_true).max() < 1e-3
    assert np.abs(found.gyro_matrix - gyro_true).max() < 2e-3
    assert found.orientations >= 14
    # The pass starts after the arcs (the middle of the first hold of the pass at home).
    assert found.pass_interval_s[0] > plan_calibration(model.home, joints=[5]).duration_s
    again = ImuCalibration.from_dict(found.to_dict(), 'test')
    assert np.array_equal(again.gyro_matrix, found.gyro_matrix)


def test_microgravity_pass_is_refused_with_the_reason():
    model, _ = ranger_mark1()
    recording = other_generator(model, np.zeros(3), consumer_without_stamp_terms(1), seed=1,
                                arcs_first=False)
    search = calibrate_imu(recording)
    assert search.calibration is None
    assert 'microgravity' in search.reason


def test_arcs_alone_carry_no_pass():
    model, base = ranger_mark1()
    imu = consumer_without_stamp_terms(2)
    plan = plan_calibration(model.home, joints=[3, 4, 5])
    t = np.arange(0.0, plan.duration_s, 1.0 / RATE_HZ)
    q, qd, qdd = plan.sample(t)
    gyro, accel = imu.apply(*ideal_imu(model, q, qd, qdd, gravity_in_reference(base)),
                            RATE_HZ, np.random.default_rng(2))
    stamps = (t * 1e9).astype(np.int64) + 10 ** 18
    recording = Recording(imu_stamp_ns=stamps, gyro=gyro, accel=accel, joint_stamp_ns=stamps,
                          joint_names=model.names, joint_positions=q, imu_frame='imu')
    search = calibrate_imu(recording)
    assert search.calibration is None
    assert 'a pass needs' in search.reason


def test_identify_uses_the_pass_and_fits_the_arcs_outside_it():
    model, base = ranger_mark1()
    imu = consumer_without_stamp_terms(4)
    recording = other_generator(model, gravity_in_reference(base), imu, seed=4)
    config = IdentificationConfig(joint_order=(model.names[5],))
    result = identify_recording(recording, config)
    calibration = result.metadata['imu_calibration']
    assert calibration is not None
    assert result.model.metadata['imu']['calibration']['orientations'] == calibration.orientations
    passes = [i for i in result.intervals if i.kind == 'imu_pass']
    assert len(passes) == 1
    # The arcs come first: the result keeps the recording's origin and the pass follows them.
    windows = [i for i in result.intervals if i.kind == 'window']
    assert windows and max(w.end_s for w in windows) <= passes[0].start_s
    # An earlier calibration given instead of the pass: the same correction, no search.
    arcs_only = crop_recording(recording, -1.0, passes[0].start_s)
    loaded = identify_recording(arcs_only, replace(config, imu_calibration=calibration))
    assert loaded.metadata['imu_calibration'] is calibration
    assert np.allclose(loaded.model.joints[0].axis, result.model.joints[0].axis, atol=1e-6)
    plain = identify_recording(arcs_only, config)
    assert plain.metadata['imu_calibration'] is None


def test_identify_reuses_an_earlier_imu_calibration_file(tmp_path):
    from screw_calib.commands.identify import main as identify_main
    from screw_calib.io import read_calibration, read_imu_calibration, write_recording

    model, base = ranger_mark1()
    imu = consumer_without_stamp_terms(5)
    recording = other_generator(model, gravity_in_reference(base), imu, seed=5)
    write_recording(recording, tmp_path / 'with_pass')
    first = tmp_path / 'first.yaml'
    assert identify_main(['identify', str(tmp_path / 'with_pass'), '-o', str(first),
                          '--joints', model.names[5], '--quiet']) == 0
    earlier = read_imu_calibration(first)
    # Only joint_6's encoder is in the bag: holds are confirmed by the still gyro.
    assert earlier.source == str(first) and earlier.orientations >= 10
    assert earlier.calibrated_at.startswith('2001-09-09')       # the recording's first stamp
    accel_true, gyro_true = frame_matrices(imu)
    assert np.abs(earlier.gyro_matrix - gyro_true).max() < 2e-3
    # The arcs alone, with the earlier calibration: applied, not looked for.
    end = read_calibration(first).metadata['imu']['calibration']['pass_interval_s'][0]
    write_recording(crop_recording(recording, -1.0, end), tmp_path / 'arcs')
    second = tmp_path / 'second.yaml'
    assert identify_main(['identify', str(tmp_path / 'arcs'), '-o', str(second), '--joints',
                          model.names[5], '--imu-calibration', str(first), '--quiet']) == 0
    reused = read_calibration(second).metadata['imu']['calibration']
    assert reused['source'] == str(first)
    assert np.allclose(reused['gyro_matrix'], earlier.gyro_matrix)
    # A file without one is refused with the reason.
    plain = tmp_path / 'plain.yaml'
    assert identify_main(['identify', str(tmp_path / 'arcs'), '-o', str(plain), '--joints',
                          model.names[5], '--quiet']) == 0
    with pytest.raises(DataError, match='no imu.calibration section'):
        read_imu_calibration(plain)


def test_live_engine_applies_an_earlier_imu_calibration_in_its_child_process():
    from screw_calib.core.live import engine_from_identify, EngineProcess, EngineProcessConfig

    model, base = ranger_mark1()
    imu = consumer_without_stamp_terms(6)
    recording = other_generator(model, gravity_in_reference(base), imu, seed=6)
    calibration = calibrate_imu(recording).calibration
    window = crop_recording(recording, -1.0, calibration.pass_interval_s[0])
    name = model.names[5]
    in_thread = engine_from_identify(imu_calibration=calibration)(window, name)
    plain = engine_from_identify()(window, name)
    with EngineProcess(EngineProcessConfig(imu_calibration=calibration.to_dict())) as child:
        in_child = child(window, name)
    assert np.allclose(in_child.axis, in_thread.axis, atol=1e-9)
    assert np.allclose(in_child.point, in_thread.point, atol=1e-9)
    # The calibration changes the window's fit: a child that ignored it would not agree.
    assert not np.allclose(plain.axis, in_thread.axis, atol=1e-6)


def test_a_pass_between_arcs_is_not_used_and_says_why():
    model, base = ranger_mark1()
    recording = other_generator(model, gravity_in_reference(base),
                                consumer_without_stamp_terms(7), seed=7, arcs_after=True)
    result = identify_recording(recording, IdentificationConfig(joint_order=(model.names[5],)))
    assert result.metadata['imu_calibration'] is None
    assert any('IMU pass not used' in w and 'on both sides' in w for w in result.warnings)


def test_holds_away_from_home_after_the_arcs_are_not_part_of_the_pass():
    """A verification motion after the arcs: the pass stays before the arcs, the arcs are kept."""
    model, base = ranger_mark1()
    imu = consumer_without_stamp_terms(4)
    verification = []
    for k in range(4):
        pose = model.home.copy()
        pose[1:4] += (0.6 if k % 2 else -0.6) * np.array([1.0, 0.5, 1.0])
        verification.append(pose)
    recording = other_generator(model, gravity_in_reference(base), imu, seed=4,
                                arcs_first=False, arcs_after=True, holds_after=verification)
    result = identify_recording(recording, IdentificationConfig(joint_order=(model.names[5],)))
    assert result.metadata['imu_calibration'] is not None
    passes = [i for i in result.intervals if i.kind == 'imu_pass']
    windows = [i for i in result.intervals if i.kind == 'window']
    assert len(passes) == 1 and windows
    assert passes[0].end_s <= min(w.start_s for w in windows)


def test_a_queue_flushing_at_the_start_of_a_pass_is_read_on_the_sample_clock():
    """
    A queue flushed at the start compresses the pass's first moves; the pass reads them aright.

    A driver that stamps on receipt and flushes a queue at the start (as in every real
    recording of the ABB dataset) compresses those moves in time. The stamps are moved onto
    the sample clock before the pass is searched, so the pass, the crop at its end and the
    arcs after it read one time base: the gyro matrix comes out as from the sample times, and
    the arcs' joint as without the queue.
    """
    model, base = ranger_mark1()
    imu = consumer_without_stamp_terms(5)
    recording = other_generator(model, gravity_in_reference(base), imu, seed=5,
                                arcs_first=False, arcs_after=True)
    origin = int(recording.imu_stamp_ns[0])
    taken = recording.imu_time
    rng = np.random.default_rng(5)
    # The first 8 s (the first hold and moves of the pass) wait, then flush 0.4 ms apart.
    stamps = taken + np.abs(rng.standard_normal(taken.size)) * 2e-3
    stamps = np.where(taken < 8.0, np.maximum(stamps, 8.0 + np.arange(taken.size) * 4e-4),
                      stamps)
    step = 1e-6 * np.arange(stamps.size)
    stamps = np.maximum.accumulate(stamps - step) + step
    queued = replace(recording, imu_stamp_ns=origin + np.round(stamps * 1e9).astype(np.int64))
    assert float(np.max(stamps - taken)) > 5.0
    config = IdentificationConfig(joint_order=(model.names[5],))
    clean = identify_recording(recording, config)
    result = identify_recording(queued, config)
    assert any('receipt times' in text for text in result.warnings)
    found = result.metadata['imu_calibration']
    assert found is not None, result.warnings
    _, gyro_true = frame_matrices(imu)
    # As from the sample times (4e-4 off there); read on the flushed stamps the first moves
    # turn several times too fast for their angle.
    assert np.abs(found.gyro_matrix - gyro_true).max() < 2e-3
    # The arcs part after the pass starts where it does on the sample times.
    assert abs(result.start_stamp_ns - clean.start_stamp_ns) < 0.02e9
    joint, reference = result.model.joints[0], clean.model.joints[0]
    assert math.degrees(math.acos(min(1.0, abs(float(joint.axis @ reference.axis))))) < 0.05
    assert np.linalg.norm(np.cross(joint.point - reference.point, reference.axis)) < 1e-3


def hold_recording(still_s: float, gyro_sigma: float = 0.004, seed: int = 0) -> Recording:
    """One joint: 0.5 s of motion, ``still_s`` still, 0.5 s of motion; 1 kHz IMU noise only."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, still_s + 1.0, 1e-3)
    q = 0.2 * np.clip(t, None, 0.5) + 0.2 * np.clip(t - 0.5 - still_s, 0.0, None)
    stamps = (t * 1e9).astype(np.int64) + 10 ** 18
    accel = np.array([0.0, 0.0, 9.80665]) + 0.01 * rng.standard_normal((t.size, 3))
    return Recording(imu_stamp_ns=stamps, gyro=gyro_sigma * rng.standard_normal((t.size, 3)),
                     accel=accel, joint_stamp_ns=stamps[::10], joint_names=('j',),
                     joint_positions=q[::10, None], imu_frame='imu')


@pytest.mark.parametrize('still_s', [2.252, 2.26])
def test_a_hold_is_not_lost_to_the_samples_after_its_last_whole_span(still_s):
    """
    The gyro-still test averages 50 ms spans; the few samples after the last whole one join it.

    Alone, a span of a few samples is held to the 0.01 rad/s limit by their noise: samples
    3 sigma high there (a consumer gyro's 0.004 rad/s) lost the hold at home after an IMU
    pass, and the pass then took in the arcs that followed it. A real turn still counts.
    """
    recording = hold_recording(still_s)
    [hold] = find_holds(recording)
    t = recording.imu_time
    inside = np.flatnonzero((t >= hold.start_s) & (t <= hold.end_s))
    spans = np.floor((t[inside] - t[inside[0]]) / 0.05)
    tail = inside[spans == spans.max()]
    assert tail.size < 25
    gyro = recording.gyro.copy()
    gyro[tail, 0] = gyro[inside, 0].mean() + 0.012
    assert len(find_holds(replace(recording, gyro=gyro))) == 1
    gyro[inside[-60:], 0] += 0.05
    assert find_holds(replace(recording, gyro=gyro)) == []


def test_a_pass_that_would_take_in_every_arc_is_not_used_and_says_why():
    """A knock in the hold at home after the pass: the pass is not stretched over the arcs."""
    model, base = ranger_mark1()
    recording = other_generator(model, gravity_in_reference(base),
                                consumer_without_stamp_terms(4), seed=4, arcs_first=False,
                                arcs_after=True)
    t = recording.imu_time
    arcs_start_s = t[-1] - plan_calibration(model.home, joints=[5]).duration_s
    last = [h for h in find_holds(recording) if h.start_s < arcs_start_s][-1]
    middle = 0.5 * (last.start_s + last.end_s)
    gyro = recording.gyro.copy()
    gyro[(t > middle) & (t < middle + 0.03), 0] += 0.05
    knocked = replace(recording, gyro=gyro)
    assert all(h.start_s != last.start_s for h in find_holds(knocked))
    result = identify_recording(knocked, IdentificationConfig(joint_order=(model.names[5],)))
    assert result.metadata['imu_calibration'] is None
    assert any('IMU pass not used' in w and 'no motion of joint_6' in w for w in result.warnings)
    assert result.model.joints[0].name == model.names[5]
