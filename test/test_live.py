"""Live arc-group detection (core/live.py): windows, interleaving, skips, memory, engine."""

from __future__ import annotations

from dataclasses import replace
import math
from pathlib import Path

import numpy as np
import pytest

from screw_calib.core.errors import DataError, ModelError
from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.kinematics import gravity_in_reference, ranger_mark1
from screw_calib.core.live import (
    apply_model_imu_terms, engine_from_identify, feed_recording, LIVE_UNOBSERVABLE,
    LiveArcDetector, LiveConfig, merge_joint, merged_samples, model_imu_terms, RingBuffer)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.recording import Recording
from screw_calib.core.simulation import (
    ImuNoiseProfile, sensor_profile, simulate_recording, SimulationConfig)
from screw_calib.io.calibration_file import dumps_calibration, loads_calibration

NS = 1_000_000_000
PROTOCOL = ArcProtocol(repeats=2, periods_s=(0.5, 1.0), rest_s=0.3, hold_s=0.1, settle_s=0.6)


@pytest.fixture(scope='module')
def arm() -> tuple:
    model, base = ranger_mark1()
    return model, gravity_in_reference(base)


@pytest.fixture(scope='module')
def recording(arm: tuple) -> tuple:
    model, gravity = arm
    plan = plan_calibration(model.home, PROTOCOL)
    rec = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(3),
                             SimulationConfig(imu_rate_hz=200.0, joint_rate_hz=50.0, seed=3))
    return rec, plan


def plan_time_ns(rec: Recording, seconds: float) -> int:
    return int(rec.joint_stamp_ns[0] + round(seconds * NS))


def test_ring_buffer_wraps_and_windows_like_a_list() -> None:
    ring = RingBuffer(capacity=7, width=2)
    kept: list[tuple[int, list[float]]] = []
    for k in range(23):
        ring.push(10 * k, [k, -k])
        kept = (kept + [(10 * k, [k, -k])])[-7:]
        assert ring.oldest_ns == kept[0][0] and ring.newest_ns == kept[-1][0]
        for start, end in ((0, 1000), (10 * k - 25, 10 * k - 5), (10 * k, 10 * k)):
            stamps, values = ring.window(start, end)
            expected = [(s, v) for s, v in kept if start <= s <= end]
            assert stamps.tolist() == [s for s, _ in expected]
            assert values.tolist() == [v for _, v in expected]
    assert ring.size == 7 and ring.total == 23
    # Windows are copies: writing to one leaves the ring alone.
    stamps, values = ring.window(0, 1000)
    values[:] = 99.0
    assert ring.window(0, 1000)[1].tolist() == [v for _, v in kept]


def _rss_bytes() -> int:
    for line in Path('/proc/self/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) * 1024
    raise AssertionError('no VmRSS in /proc/self/status')


def test_ring_memory_is_resident_from_construction() -> None:
    # A soak test once read lazily mapped np.zeros pages filling up as a leak: the storage is
    # written at construction, so resident memory does not grow while the ring fills.
    before = _rss_bytes()
    ring = RingBuffer(capacity=1_000_000, width=6)
    grown = _rss_bytes() - before
    assert ring.nbytes == 1_000_000 * (8 + 6 * 8)
    # The 48 MB value array is above glibc's largest mmap threshold (32 MiB), so it always
    # gets fresh pages; the 8 MB stamps may reuse resident heap: at least 80 % must show.
    assert grown >= 0.8 * ring.nbytes, f'only {grown} of {ring.nbytes} bytes resident'
    detector = LiveArcDetector(LiveConfig(joint_names=('a', 'b'), buffer_s=10.0,
                                          imu_rate_max_hz=1000.0, joint_rate_max_hz=500.0))
    assert detector.buffer_bytes == (10_002 * 7 + 5_002 * 3) * 8


def test_one_group_per_joint_covering_its_arcs(recording: tuple) -> None:
    rec, plan = recording
    detector = LiveArcDetector(LiveConfig(joint_names=rec.joint_names))
    groups = feed_recording(detector, rec)
    assert [g.joint_name for g in groups] == list(rec.joint_names)
    assert detector.status.groups_skipped == 0
    for group in groups:
        arcs = [a for a in plan.arcs if a.joint_index == group.joint_index]
        assert group.arcs == len(arcs) == PROTOCOL.arcs_per_joint
        # The window holds every arc of the joint with rest on both sides...
        assert group.start_ns < plan_time_ns(rec, arcs[0].start_s)
        assert group.end_ns > plan_time_ns(rec, arcs[-1].end_s)
        # ...and no motion of another joint.
        others = [a for a in plan.arcs if a.joint_index != group.joint_index]
        for arc in others:
            assert (plan_time_ns(rec, arc.end_s) < group.start_ns
                    or plan_time_ns(rec, arc.start_s) > group.end_ns)
        window = group.recording
        assert window.joint_names == (group.joint_name,)
        assert window.imu_stamp_ns[0] >= group.start_ns
        assert window.imu_stamp_ns[-1] <= group.end_ns
        assert math.isclose(group.sweep_rad, PROTOCOL.sweep_rad, rel_tol=0.02)
        np.testing.assert_allclose(group.rest_pose, plan.home, atol=1e-4)


def test_windows_do_not_depend_on_arrival_interleaving(recording: tuple) -> None:
    rec, _ = recording
    reference = feed_recording(LiveArcDetector(LiveConfig(joint_names=rec.joint_names)), rec)
    # IMU messages arriving 0.4 s late (another DDS topic, a slow link), joints in a shuffled
    # name order: the same windows must come out.
    detector = LiveArcDetector(LiveConfig(joint_names=rec.joint_names[::-1]))
    lag_ns = int(0.4 * NS)
    events = []
    for kind, stamp_ns, row in merged_samples(rec):
        arrival = stamp_ns + (lag_ns if kind == 'imu' else 0)
        events.append((arrival, kind, stamp_ns, row))
    events.sort(key=lambda e: (e[0], e[1]))
    groups = []
    for _, kind, stamp_ns, row in events:
        if kind == 'imu':
            groups += detector.add_imu(stamp_ns, rec.gyro[row], rec.accel[row])
        else:
            groups += detector.add_joint_state(stamp_ns, rec.joint_positions[row][::-1])
    groups += detector.flush()
    assert [(g.joint_name, g.start_ns, g.end_ns) for g in groups] == [
        (g.joint_name, g.start_ns, g.end_ns) for g in reference]
    for a, b in zip(groups, reference):
        np.testing.assert_array_equal(a.recording.gyro, b.recording.gyro)
        np.testing.assert_array_equal(a.recording.joint_positions, b.recording.joint_positions)


def test_two_joints_moving_together_are_skipped_with_a_reason(recording: tuple) -> None:
    rec, plan = recording
    positions = rec.joint_positions.copy()
    # Joint 3 (index 2) also moves during joint 2's arcs.
    mover = [a for a in plan.arcs if a.joint_index == 1]
    t = (rec.joint_stamp_ns - rec.joint_stamp_ns[0]) * 1e-9
    inside = (t > mover[0].start_s) & (t < mover[-1].end_s)
    positions[inside, 2] += 0.05 * np.sin(np.pi * (t[inside] - mover[0].start_s))
    corrupted = replace(rec, joint_positions=positions)
    detector = LiveArcDetector(LiveConfig(joint_names=rec.joint_names))
    groups = feed_recording(detector, corrupted)
    names = [g.joint_name for g in groups]
    # Joint 2's group is lost; joint 3's own arcs later still make a group.
    assert names == ['joint_1', 'joint_3', 'joint_4', 'joint_5', 'joint_6']
    reasons = [s.reason for s in detector.status.skipped]
    assert any('joint_3' in r and ('moved' in r or 'moving' in r) for r in reasons), reasons


def test_group_away_from_home_is_skipped(recording: tuple) -> None:
    rec, _ = recording
    home = tuple(float(v) for v in rec.joint_positions[0] + np.array([0, 0.1, 0, 0, 0, 0]))
    detector = LiveArcDetector(LiveConfig(joint_names=rec.joint_names, home=home))
    assert feed_recording(detector, rec) == []
    assert detector.status.groups_skipped == 6
    assert all('from home' in s.reason for s in detector.status.skipped)


def test_too_few_arcs_and_small_sweeps_are_skipped(recording: tuple) -> None:
    rec, _ = recording
    detector = LiveArcDetector(LiveConfig(joint_names=rec.joint_names, min_arcs=5))
    assert feed_recording(detector, rec) == []
    assert all('expected at least 5' in s.reason for s in detector.status.skipped)
    detector = LiveArcDetector(LiveConfig(joint_names=rec.joint_names,
                                          min_sweep_rad=math.radians(20.0)))
    assert feed_recording(detector, rec) == []
    assert all('sweep' in s.reason for s in detector.status.skipped)


def test_memory_is_bounded_and_long_groups_are_skipped(recording: tuple) -> None:
    rec, _ = recording
    config = LiveConfig(joint_names=rec.joint_names, buffer_s=3.0, imu_rate_max_hz=250.0,
                        joint_rate_max_hz=60.0, imu_wait_s=0.5)
    detector = LiveArcDetector(config)
    capacity = (detector._imu.capacity, detector._joints.capacity)
    assert feed_recording(detector, rec) == []  # every group lasts about 5 s > 3 s
    assert (detector._imu.capacity, detector._joints.capacity) == capacity
    assert detector._imu.size <= capacity[0] and detector._imu.total == rec.imu_stamp_ns.size
    assert detector.status.groups_skipped >= 5
    assert any('buffer' in s.reason for s in detector.status.skipped)


def test_bad_samples_are_reported() -> None:
    detector = LiveArcDetector(LiveConfig(joint_names=('a', 'b')))
    with pytest.raises(DataError, match='finite'):
        detector.add_joint_state(1, [0.0, math.nan])
    with pytest.raises(DataError, match='finite'):
        detector.add_imu(1, [0.0, 0.0, math.inf], [0.0, 0.0, 9.8])
    detector.add_imu(5, [0, 0, 0], [0, 0, 9.8])
    detector.add_imu(5, [0, 0, 0], [0, 0, 9.8])
    detector.add_joint_state(7, [0.0, 0.0])
    detector.add_joint_state(6, [0.0, 0.0])
    assert detector.status.imu_out_of_order == 1 and detector.status.joint_out_of_order == 1
    with pytest.raises(ModelError, match='joint_names'):
        LiveConfig(joint_names=('a', 'a'))
    with pytest.raises(ValueError, match='buffer_s'):
        LiveConfig(joint_names=('a',), buffer_s=0.0)


def test_live_screws_match_offline_identification(recording: tuple, arm: tuple) -> None:
    rec, _ = recording
    truth, _ = arm
    offline = identify_recording(rec, IdentificationConfig()).model
    engine = engine_from_identify()
    known: dict = {}
    model = None
    for group in feed_recording(LiveArcDetector(LiveConfig(joint_names=rec.joint_names)), rec):
        model = merge_joint(None, engine(group.recording, group.joint_name), rec.joint_names,
                            known)
    assert model is not None and model.names == truth.names
    for live, ref in zip(model.joints, offline.joints):
        # Same engine, same arcs; only the windows' rest margins and the per-window lag
        # estimate differ: far below the reported one-sigma uncertainty (~0.01 deg, ~0.2 mm).
        angle = math.degrees(math.acos(min(1.0, float(live.axis @ ref.axis))))
        assert angle < 0.05 * ref.quality.axis_std_deg
        assert 1e3 * np.linalg.norm(live.point - ref.point) < 0.05 * ref.quality.point_std_mm
        assert live.quality.arcs == ref.quality.arcs


def test_imu_starting_after_the_joints_still_gives_every_group(recording: tuple) -> None:
    rec, _ = recording
    # The IMU clock 2 ms behind the encoders: its first sample comes after the first joint
    # sample; the first window must not be mistaken for overwritten history.
    late = replace(rec, imu_stamp_ns=rec.imu_stamp_ns + 2_000_000)
    detector = LiveArcDetector(LiveConfig(joint_names=rec.joint_names))
    groups = feed_recording(detector, late)
    assert [g.joint_name for g in groups] == list(rec.joint_names), detector.status.as_dict()


def test_batched_imu_input_equals_sample_by_sample(recording: tuple) -> None:
    rec, _ = recording
    reference = feed_recording(LiveArcDetector(LiveConfig(joint_names=rec.joint_names)), rec)
    detector = LiveArcDetector(LiveConfig(joint_names=rec.joint_names))
    groups = []
    batch = 37  # IMU drained in batches (as the node does), joints one by one
    imu_next = 0
    stamps = rec.imu_stamp_ns
    for j, stamp_ns in enumerate(rec.joint_stamp_ns):
        while imu_next < stamps.size and stamps[imu_next] <= stamp_ns:
            stop = min(imu_next + batch, stamps.size)
            # A repeated (stale) sample inside the batch is dropped and counted.
            index = np.r_[imu_next:stop, stop - 1]
            groups += detector.add_imu_batch(stamps[index], rec.gyro[index], rec.accel[index])
            imu_next = stop
        groups += detector.add_joint_state(int(stamp_ns), rec.joint_positions[j])
    groups += detector.add_imu_batch(stamps[imu_next:], rec.gyro[imu_next:],
                                     rec.accel[imu_next:])
    groups += detector.flush()
    assert detector.status.imu_samples == stamps.size
    assert detector.status.imu_out_of_order > 0
    assert [(g.joint_name, g.start_ns, g.end_ns) for g in groups] == [
        (g.joint_name, g.start_ns, g.end_ns) for g in reference]
    for a, b in zip(groups, reference):
        np.testing.assert_array_equal(a.recording.accel, b.recording.accel)


def test_ring_buffer_push_many_equals_push() -> None:
    one, many = RingBuffer(11, 1), RingBuffer(11, 1)
    start = 0
    for size in (3, 0, 8, 25, 1, 4):
        stamps = np.arange(start, start + size, dtype=np.int64)
        for s in stamps:
            one.push(int(s), [float(s)])
        many.push_many(stamps, stamps[:, None].astype(float))
        start += size
        assert (one.size, one.total, one.oldest_ns, one.newest_ns) == (
            many.size, many.total, many.oldest_ns, many.newest_ns)
        np.testing.assert_array_equal(one.window(0, start)[1], many.window(0, start)[1])


@pytest.fixture(scope='module')
def consumer_recording(arm: tuple) -> Recording:
    """Simulate a Ranger recording with a consumer IMU (scale, cross-axis, misaligned triads)."""
    model, gravity = arm
    protocol = ArcProtocol(repeats=3, periods_s=(0.7, 1.5), rest_s=0.3, hold_s=0.1,
                           settle_s=0.6)
    profile = sensor_profile('consumer', 3)
    return simulate_recording(model, gravity, plan_calibration(model.home, protocol),
                              config=SimulationConfig(imu_rate_hz=200.0, joint_rate_hz=50.0,
                                                      seed=3),
                              imu_errors=profile.imu, arm_errors=profile.arm)


def live_model(recording: Recording, served) -> object:
    """Identify every group of a recording live, serving ``served``; the merged model."""
    engine = engine_from_identify()
    known: dict = {}
    model = None
    for group in feed_recording(LiveArcDetector(LiveConfig(joint_names=recording.joint_names)),
                                recording):
        window = apply_model_imu_terms(group.recording, served)
        model = merge_joint(served, engine(window, group.joint_name), recording.joint_names,
                            known)
    return model


def test_live_applies_and_publishes_the_served_models_imu_terms(
        consumer_recording: Recording) -> None:
    """
    Live windows get the served calibration's IMU terms, as offline identify applies them.

    Offline, the all-joint fit finds and applies the IMU matrices (a single-joint window
    cannot): served that calibration, the live screws equal the offline ones, and the model it
    publishes keeps the same ``imu:`` section. Live from scratch the screws carry the IMU
    distortion (degrees off) and the section says the terms were not estimated.
    """
    # The accelerometer delay is left out here (test_live_applies_the_served_accel_delay).
    offline = identify_recording(consumer_recording,
                                 IdentificationConfig(estimate_accel_delay=False)).model
    assert offline.metadata['imu']['matrices_applied']
    served = live_model(consumer_recording, offline)
    scratch = live_model(consumer_recording, None)
    for live, raw, ref in zip(served.joints, scratch.joints, offline.joints):
        angle = math.degrees(math.acos(min(1.0, float(live.axis @ ref.axis))))
        assert angle < 0.05 * ref.quality.axis_std_deg
        assert 1e3 * np.linalg.norm(live.point - ref.point) < 0.05 * ref.quality.point_std_mm
        raw_angle = math.degrees(math.acos(min(1.0, float(raw.axis @ ref.axis))))
        assert raw_angle > 10.0 * ref.quality.axis_std_deg
    published = loads_calibration(dumps_calibration(served))
    assert published.metadata['imu'] == loads_calibration(
        dumps_calibration(offline)).metadata['imu']
    section = loads_calibration(dumps_calibration(scratch)).metadata['imu']
    assert section['unobservable'] == [LIVE_UNOBSERVABLE]
    assert not section['matrices_applied'] and not section['drift_applied']
    calibration, terms = model_imu_terms(offline)
    assert calibration is None and terms.matrices_applied
    np.testing.assert_array_equal(terms.gyro_matrix, offline.metadata['imu']['gyro_matrix'])


def test_live_applies_the_served_accel_delay(consumer_recording: Recording) -> None:
    """
    The served accelerometer delay reaches the live windows: their fits match offline's.

    The profile's accelerometer filter (50 Hz) lags its gyro filter (100 Hz); removing the
    delay lowers every joint's accelerometer residual offline. Served that calibration, each
    live window's residual is offline's within 10 %; served it with the delay not applied,
    the residuals stay high. (Points differ by the IMU resampling grid's phase, which the
    window's own grid does not share: 0.01-0.02 mm.)
    """
    offline = identify_recording(consumer_recording).model
    imu = offline.metadata['imu']
    assert imu['accel_delay_applied']
    served = live_model(consumer_recording, offline)
    undelayed = replace(offline, metadata=dict(
        offline.metadata, imu=dict(imu, accel_delay_applied=False)))
    without = live_model(consumer_recording, undelayed)
    for live, raw, ref in zip(served.joints, without.joints, offline.joints):
        assert abs(live.quality.residual_rms / ref.quality.residual_rms - 1.0) < 0.1
        assert raw.quality.residual_rms > 1.2 * ref.quality.residual_rms
    assert loads_calibration(dumps_calibration(served)).metadata['imu']['accel_delay_applied']
