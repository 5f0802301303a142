"""Tests of the motion segmentation on hand-made encoder data (any commander, overlaps, drift)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from screw_calib.core.errors import DataError, ShapeError
from screw_calib.core.identification import segment_motion
from screw_calib.core.identification.segmentation import dominant_position, encoder_rate
from screw_calib.core.kinematics import gravity_in_reference, ranger_mark1
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import SecondOrderJointTracker, simulate_recording

RATE_HZ = 200.0
NAMES = ('a', 'b', 'c')
HOME = np.array([0.3, -1.0, 2.0])


def bump(t: np.ndarray, start: float, duration: float, amplitude: float) -> np.ndarray:
    """Return a rest-to-rest min-jerk excursion out and back (0 outside [start, start + T])."""
    tau = np.clip((t - start) / (0.5 * duration), 0.0, 2.0)
    out = np.where(tau <= 1.0, tau, 2.0 - tau)
    return amplitude * (10 * out ** 3 - 15 * out ** 4 + 6 * out ** 5)


def timeline(events: list[tuple[int, float, float, float]], duration: float) -> tuple:
    """Return encoder samples at RATE_HZ: HOME plus (joint, start, duration, amp) bumps."""
    t = np.arange(0.0, duration, 1.0 / RATE_HZ)
    q = np.tile(HOME, (t.size, 1))
    for joint, start, length, amplitude in events:
        q[:, joint] += bump(t, start, length, amplitude)
    return t, q


def test_windows_arcs_and_home_for_a_person_jogging_joints() -> None:
    """Irregular arcs (different sizes, speeds, gaps) of two joints give two windows."""
    events = [(0, 1.0, 1.0, 0.2), (0, 2.5, 2.0, -0.15), (0, 5.0, 0.7, 0.3),
              (2, 8.0, 1.5, 0.25), (2, 10.2, 1.0, 0.1)]
    t, q = timeline(events, 13.0)
    seg = segment_motion(t, q, NAMES)
    np.testing.assert_allclose(seg.home, HOME, atol=1e-12)
    assert [w.joint for w in seg.windows] == [0, 2]
    first, second = seg.windows
    assert len(first.arcs) == 3 and len(second.arcs) == 2
    np.testing.assert_allclose([a.sweep_rad for a in first.arcs], [0.2, 0.15, 0.3], atol=1e-6)
    # The cut between the joints lies in the rest between joint 0's last and joint 2's first arc.
    assert 5.7 < first.end_s < 8.0 and second.start_s > first.end_s
    assert first.start_s == 0.0 and second.end_s == pytest.approx(t[-1])
    for window, (start, end) in zip(seg.windows, [(1.0, 5.7), (8.0, 11.2)]):
        arcs = window.arcs
        assert arcs[0].start_s < start + 0.05 and arcs[-1].end_s > end - 0.05
    assert seg.skipped == ()
    assert seg.rest[(t > 6.0) & (t < 7.5)].all()
    assert not seg.rest[(t > 1.2) & (t < 1.8)].any()


def test_overlapping_motion_is_skipped_and_reported_with_both_joints() -> None:
    """Joints a and b move at the same time: that interval is skipped, naming both."""
    events = [(0, 1.0, 1.0, 0.2), (0, 3.0, 1.0, 0.2), (1, 3.4, 1.0, 0.2), (1, 6.0, 1.0, 0.2)]
    t, q = timeline(events, 8.0)
    seg = segment_motion(t, q, NAMES)
    assert len(seg.skipped) == 1
    skip = seg.skipped[0]
    assert set(skip.joints) == {'a', 'b'} and 'several joints' in skip.reason
    assert skip.start_s < 3.45 and skip.end_s > 3.95
    # Single-joint windows never overlap the skipped interval.
    for window in seg.windows:
        assert window.end_s < skip.start_s or window.start_s > skip.end_s
    assert sorted({w.joint for w in seg.windows}) == [0, 1]


def test_joint_that_never_moves_has_no_window() -> None:
    """Joint b never moves: it gets no window but its home is still found."""
    t, q = timeline([(0, 1.0, 1.0, 0.2), (2, 3.0, 1.0, 0.2)], 5.0)
    seg = segment_motion(t, q, NAMES)
    assert seg.windows_of(1) == ()
    assert seg.home[1] == pytest.approx(HOME[1])
    assert len(seg.windows_of(0)) == 1 and len(seg.windows_of(2)) == 1


def test_slow_drift_of_another_joint_disqualifies_the_window() -> None:
    """Joint c creeps below the motion threshold while a moves: skipped, naming c."""
    t, q = timeline([(0, 1.0, 1.0, 0.2)], 4.0)
    q[:, 2] += 0.004 * t / t[-1]          # 4 mrad over the recording, 0.001 rad/s
    seg = segment_motion(t, q, NAMES)
    assert seg.windows == ()
    assert len(seg.skipped) == 1 and "'c' drifts" in seg.skipped[0].reason


def test_home_is_where_a_joint_rests_longest() -> None:
    """A joint parked at another angle briefly still gets the long-rest angle as home."""
    t = np.arange(0.0, 10.0, 1.0 / RATE_HZ)
    values = np.where((t > 2.0) & (t < 4.0), 0.7, 0.1) + 1e-5 * np.sin(t)
    assert dominant_position(values, 2e-3) == pytest.approx(0.1, abs=2e-5)


def test_encoder_rate_of_a_ramp_and_bad_shapes() -> None:
    """The smoothed rate of a ramp is its slope; shape errors and too few samples raise."""
    t = np.sort(np.random.default_rng(3).uniform(0, 1, 300))
    q = (2.5 * t)[:, None]
    np.testing.assert_allclose(encoder_rate(t, q), 2.5, rtol=1e-9)
    with pytest.raises(ShapeError, match='positions'):
        segment_motion(t, q, ('a', 'b'))
    with pytest.raises(DataError, match='at least 3'):
        segment_motion(t[:2], q[:2], ('a',))


def test_threshold_decides_what_counts_as_motion() -> None:
    """A 0.5 deg/s creep is motion at a 0.005 rad/s threshold and rest at 0.02 rad/s."""
    t = np.arange(0.0, 6.0, 1.0 / RATE_HZ)
    q = np.tile(HOME, (t.size, 1))
    q[:, 0] += bump(t, 1.0, 4.0, math.radians(1.0))     # peak ~0.0082 rad/s
    assert len(segment_motion(t, q, NAMES, motion_threshold_rad_s=0.005).windows) == 1
    assert segment_motion(t, q, NAMES, motion_threshold_rad_s=0.02).windows == ()


@pytest.mark.parametrize('repeats, periods', [(3, (1.0, 2.5)), (6, (1.0, 2.5)), (4, (0.6,))])
def test_arcs_are_out_and_back_excursions_of_a_tracked_plan(repeats: int,
                                                            periods: tuple) -> None:
    """
    A servo (8 Hz, velocity feed-forward) settling ~1.6 mrad past home after fast arcs.

    The overshoot stays inside the home band but its rate dips below the threshold at the turn:
    it once split each fast arc in two (9 arcs for 6, 18 for 12). Every planned arc is one
    excursion, found where the plan runs it.
    """
    model, base_to_reference = ranger_mark1()
    plan = plan_calibration(model.home, ArcProtocol(repeats=repeats, periods_s=periods),
                            joints=[1])
    recording = simulate_recording(model, gravity_in_reference(base_to_reference), plan,
                                   tracker=SecondOrderJointTracker(model.dof))
    time_s = (recording.joint_stamp_ns - recording.joint_stamp_ns[0]) * 1e-9
    seg = segment_motion(time_s, recording.joint_positions, model.names)
    planned = [a for a in plan.arcs if a.joint_index == 1]
    assert len(planned) == repeats * len(periods)
    (window,) = seg.windows
    assert window.joint == 1
    assert len(window.arcs) == len(planned)
    for found, arc in zip(window.arcs, planned):
        # The tracked joint leaves home a little late and settles a little after the plan.
        assert arc.start_s - 0.1 < found.start_s < arc.start_s + 0.1
        assert arc.end_s - 0.1 < found.end_s < arc.end_s + 0.3
        assert found.sweep_rad == pytest.approx(arc.sweep_rad, rel=0.06)


def test_a_jog_out_a_pause_at_the_extreme_and_back_is_one_arc() -> None:
    """Jogged out, held 1.5 s at the extreme, jogged back and rested, twice: two arcs."""
    t = np.arange(0.0, 14.0, 1.0 / RATE_HZ)
    q = np.tile(HOME, (t.size, 1))

    def smoothstep(start: float) -> np.ndarray:
        x = np.clip(t - start, 0.0, 1.0)
        return 10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5

    for start in (1.0, 7.0):
        q[:, 0] += 0.25 * (smoothstep(start) - smoothstep(start + 2.5))
    seg = segment_motion(t, q, NAMES)
    (window,) = seg.windows
    assert len(window.arcs) == 2
    np.testing.assert_allclose([a.sweep_rad for a in window.arcs], 0.25, atol=1e-6)
    assert window.arcs[0].start_s < 1.2 and 4.4 < window.arcs[0].end_s < 4.6
