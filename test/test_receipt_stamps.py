"""Receipt-time IMU stamps of a queued stream, moved back onto the sensor's sample clock."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from screw_calib.core.constants import NS_PER_S, STANDARD_GRAVITY
from screw_calib.core.identification import identify_recording, receipt_stamps
from screw_calib.core.identification.receipt_stamps import (
    BURST_STEPS, correct_receipt_stamps, longest_run, lower_envelope, stream_period)
from screw_calib.core.kinematics import point_errors_mm, thesis_table_5_1_arm
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import simulate_recording, SimulationConfig

#: Sample period of the streams below [s] (an MPU-6050 at its 86.6 Hz setting).
PERIOD_S = 0.011542


def arrival_order(stamps: np.ndarray) -> np.ndarray:
    """Stamps in arrival order: none overtakes the one before it (1 us apart at least)."""
    step = 1e-6 * np.arange(stamps.size)
    return np.maximum.accumulate(stamps - step) + step


def queued_stream(rng: np.random.Generator, count: int = 2000, backlog_s: float = 3.0,
                  flush_step_s: float = 0.0027) -> tuple[np.ndarray, np.ndarray]:
    """
    Sample times of a regular stream and their receipt stamps, the first ones queued.

    Every sample arrives ``|N(0, 3 ms)|`` after it was taken; the first ``backlog_s`` of
    samples wait in a queue that then flushes one every ``flush_step_s`` until it has caught
    up (as in the real recordings' first seconds). Returns ``(sample_times, stamps)`` [s].
    """
    taken = np.arange(count) * PERIOD_S
    stamps = taken + np.abs(rng.standard_normal(count)) * 3e-3
    queued = int(backlog_s / PERIOD_S)
    flushed = backlog_s + np.arange(count) * flush_step_s
    stamps = np.where(np.arange(count) < queued, np.maximum(stamps, flushed), stamps)
    return taken, arrival_order(stamps)


def test_the_stream_period_is_the_sample_period_under_a_queue_and_drops() -> None:
    """Neither the 3 s flushed in 0.9 s nor 1 % of the samples dropped sets the period."""
    rng = np.random.default_rng(3)
    taken, stamps = queued_stream(rng)
    keep = rng.random(taken.size) > 0.01
    # The mean step is far off: the queue delivers its 3 s in a fraction of that.
    assert (stamps[-1] - stamps[0]) / (stamps.size - 1) < 0.9 * PERIOD_S
    assert stream_period(stamps) == pytest.approx(PERIOD_S, rel=2e-3)
    assert stream_period(stamps[keep]) == pytest.approx(PERIOD_S, rel=3e-3)


def test_the_envelope_is_the_latest_time_each_sample_can_have_been_taken() -> None:
    """``min_j (t_j - (j - i) T)``: a late stamp comes back to one period before the next."""
    stamps = np.array([0.0, 1.0, 1.1, 1.2, 3.0, 4.0])
    np.testing.assert_allclose(lower_envelope(stamps, 1.0), [-1.8, -0.8, 0.2, 1.2, 3.0, 4.0])
    assert longest_run(np.array([True, False, True, True, True, False])) == 3
    assert longest_run(np.zeros(4, dtype=bool)) == 0


def test_a_flushed_queue_is_moved_back_onto_the_sample_clock() -> None:
    """Seconds of queued samples: each ends up after its sample time, by the delay at most."""
    rng = np.random.default_rng(4)
    taken, stamps = queued_stream(rng)
    assert np.max(stamps - taken) > 2.0                       # the first waited 3 s
    correction = correct_receipt_stamps(stamps)
    assert correction is not None
    assert correction.period_s == pytest.approx(PERIOD_S, rel=2e-3)
    late = correction.times_s - taken
    # After its sample time by one delay at most, give or take the period's error times the
    # 4 s until the queue has caught up (3 s of samples flushed at 2.7 ms).
    slack = 4.0 * abs(correction.period_s / PERIOD_S - 1.0) + 1e-9
    assert late.min() >= -slack
    assert late.max() <= 0.01 + slack
    # The queued samples' spacing is the sample period again, not the flush's 2.7 ms.
    spacing = np.diff(correction.times_s[taken < 3.0])
    assert np.all(np.abs(spacing / PERIOD_S - 1.0) <= 2e-3)
    assert correction.queued > 100
    assert correction.largest_delay_s > 2.0
    assert 'receipt times' in correction.describe()


@pytest.mark.parametrize('case', ['uniform', 'receipt jitter and drops', 'irregular sampling'])
def test_streams_without_a_queue_keep_their_stamps(case: str) -> None:
    """Jitter of a few periods, drops, or samples taken at irregular times: left as they are."""
    rng = np.random.default_rng(5)
    if case == 'uniform':
        stamps = np.arange(3000) * 0.01
    elif case == 'receipt jitter and drops':
        # The hobby profile: 100 Hz, |N(0, 3 ms)| receipt delay, 0.5 % dropped.
        stamps = np.arange(3000) * 0.01 + np.abs(rng.standard_normal(3000)) * 3e-3
        stamps = arrival_order(stamps)[rng.random(3000) > 0.005]
    else:
        # Taken at 2.5-35 ms steps and stamped where taken (a loaded driver's polling).
        steps = rng.uniform(8e-3, 10e-3, size=3000)
        kind = rng.uniform(size=steps.size)
        steps[kind < 0.1] = rng.uniform(2.5e-3, 6e-3, size=int(np.sum(kind < 0.1)))
        steps[kind > 0.95] = rng.uniform(12e-3, 35e-3, size=int(np.sum(kind > 0.95)))
        stamps = np.cumsum(steps)
    assert correct_receipt_stamps(stamps) is None
    steps = np.diff(stamps)
    assert longest_run(steps < 0.5 * np.median(steps)) < BURST_STEPS


def test_identify_reads_a_queued_start_on_the_sample_clock() -> None:
    """
    A 3 s queue at the start of a 100 Hz stream compresses the first arcs' motion in time.

    The engine moves the stamps back and fits the points as well as from the sample times;
    fitted on the receipt stamps as they are, the first joint's point is off by most of a metre.
    """
    arm = thesis_table_5_1_arm()
    protocol = ArcProtocol(repeats=2, periods_s=(1.0,), settle_s=0.5, rest_s=0.3)
    gravity = np.array([0.0, 0.0, -STANDARD_GRAVITY])
    recording = simulate_recording(arm, gravity, plan_calibration(arm.home, protocol), None,
                                   SimulationConfig(encoder_resolution_rad=0.0,
                                                    imu_rate_hz=100.0))
    origin = int(recording.imu_stamp_ns[0])
    taken = (recording.imu_stamp_ns - origin) / NS_PER_S
    rng = np.random.default_rng(6)
    stamps = taken + np.abs(rng.standard_normal(taken.size)) * 2e-3
    backlog = taken < 3.0
    flushed = 3.0 + np.arange(taken.size) * 2.5e-3
    stamps = arrival_order(np.where(backlog, np.maximum(stamps, flushed), stamps))
    receipt = dataclasses.replace(
        recording, imu_stamp_ns=origin + np.round(stamps * NS_PER_S).astype(np.int64))
    assert float(np.max(stamps - taken)) > 2.0
    clean = identify_recording(recording)
    corrected = identify_recording(receipt)
    assert any('receipt times' in text for text in corrected.warnings)
    assert not any('receipt times' in text for text in clean.warnings)
    # The result's time base starts where the first sample was taken, 3 s before it arrived.
    assert receipt.imu_stamp_ns[0] - origin > 2.9 * NS_PER_S
    assert abs(corrected.start_stamp_ns - origin) < 0.02 * NS_PER_S
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(receipt_stamps, 'BACKLOG_PERIODS', np.inf)
        as_received = identify_recording(receipt)
    clean_mm = point_errors_mm(clean.model, arm)
    corrected_mm = point_errors_mm(corrected.model, arm)
    received_mm = point_errors_mm(as_received.model, arm)
    # The period is 0.1 % short (the flush's windows): the first joint's arcs, inside the
    # queue, come out 1.3 mm off; as received, hundreds.
    assert np.all(corrected_mm < clean_mm + 2.0), (corrected_mm, clean_mm)
    assert np.max(received_mm) > 100.0 * np.max(corrected_mm), (received_mm, corrected_mm)
