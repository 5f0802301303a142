"""Chain order from the data (core.identification.order) and the verification motion plan."""

import math

import numpy as np
import pytest

from screw_calib.core.errors import PlanningError
from screw_calib.core.identification import identify_recording, segment_motion
from screw_calib.core.identification.order import discover_order, reorder
from screw_calib.core.identification.order_search import (
    chain_screws, MAX_EXHAUSTIVE_DOF, model_in_order, window_screws)
from screw_calib.core.kinematics import (
    ArmModel, gravity_in_reference, Joint, modular_arm, ranger_mark1, seven_dof_arm,
    tip_rms_error_mm)
from screw_calib.core.planning import (
    ArcProtocol, JointLimits, plan_calibration, plan_posed_arcs, plan_verification,
    PlanSequence, VerificationProtocol)
from screw_calib.core.recording import Recording
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig


def with_names(model, names):
    """Return the model with its joints renamed (same screws, same order)."""
    return ArmModel(tuple(Joint(name=name, type=j.type, axis=j.axis, point=j.point,
                                home=j.home) for name, j in zip(names, model.joints)))


def shuffled(recording, permutation):
    """Return the recording with its JointState columns in another order."""
    return Recording(recording.imu_stamp_ns, recording.gyro, recording.accel,
                     recording.joint_stamp_ns,
                     tuple(recording.joint_names[p] for p in permutation),
                     recording.joint_positions[:, permutation])


def verification_recording(model, gravity, seed):
    """BMI088-class recording of the verification motion alone (1 kHz)."""
    plan = plan_verification(model.home, VerificationProtocol(seed=seed))
    return simulate_recording(model, gravity, plan, noise=ImuNoiseProfile.bmi088(seed=seed),
                              config=SimulationConfig(seed=seed))


@pytest.mark.parametrize('arm, seed', [('ranger', 1), ('seven', 2)])
def test_order_of_shuffled_renamed_joints_is_found(arm, seed):
    truth, base = ranger_mark1() if arm == 'ranger' else seven_dof_arm()
    names = tuple(f'link_{chr(ord("q") + k)}' for k in range(truth.dof))
    truth = with_names(truth, names)
    recording = verification_recording(truth, gravity_in_reference(base), seed)
    permutation = np.random.default_rng(seed).permutation(truth.dof)
    recording = shuffled(recording, permutation)
    # The screws as an identification in JointState order would give them.
    identified = reorder(truth, recording.joint_names)
    evidence = discover_order(recording, identified,
                              gravity_reference=gravity_in_reference(base))
    assert evidence.source == 'data'
    assert evidence.order == names
    assert evidence.confidence > 0.99
    # Ranger joints 2 and 3 are parallel: the gyro cannot order them, the specific force does.
    assert evidence.runner_up.specific_force_residual_rms > \
        1.3 * evidence.best.specific_force_residual_rms
    assert evidence.given.rate_residual_rms > 10 * evidence.best.rate_residual_rms


def test_a_given_order_the_data_contradict_is_kept_with_a_warning_naming_the_evidence():
    truth, base = ranger_mark1()
    gravity = gravity_in_reference(base)
    recording = verification_recording(truth, gravity, 0)
    wrong = truth.names[1:] + truth.names[:1]
    evidence = discover_order(recording, reorder(truth, wrong), gravity_reference=gravity,
                              given=wrong)
    assert evidence.source == 'given' and evidence.order == wrong
    assert evidence.best.order == truth.names
    (warning,) = evidence.warnings
    assert 'contradicts the data' in warning and 'gyro residual' in warning
    assert str(list(truth.names)) in warning


def test_without_motion_away_from_home_the_joint_state_order_is_kept_and_said():
    truth, base = ranger_mark1()
    plan = plan_calibration(truth.home, ArcProtocol(repeats=1, periods_s=(1.0,)))
    recording = simulate_recording(truth, gravity_in_reference(base), plan)
    recording = shuffled(recording, [2, 0, 1, 3, 5, 4])
    evidence = discover_order(recording, reorder(truth, recording.joint_names))
    assert evidence.source == 'joint_state'
    assert evidence.order == recording.joint_names
    assert math.isnan(evidence.confidence)
    assert 'JointState order' in evidence.note and evidence.to_dict()['confidence'] is None


def test_verification_plan_is_multi_joint_within_limits_and_short():
    truth, _ = ranger_mark1()
    home = truth.home
    lower = home - np.radians([30, 5, 30, 30, 30, 30])
    upper = home + np.radians([30, 30, 30, 30, 30, 0.0])
    limits = JointLimits(lower, upper, np.full(6, 0.4), np.full(6, 2.0))
    plan = plan_verification(home, limits=limits)
    plan.check_limits(limits)
    low, high = plan.position_range()
    assert np.all(low >= lower - 1e-12) and np.all(high <= upper + 1e-12)
    assert plan.duration_s <= 20.0 + 1e-9 or np.max(plan.peak_velocity()) == pytest.approx(
        0.4, rel=1e-6)
    assert len(plan.poses) == 4
    times = np.arange(0.0, plan.duration_s, 1e-3)
    q = plan.sample(times)[0]
    # The joint at its upper limit goes the other way; the one with 5 deg below goes up.
    assert np.all(plan.poses[:, 5] <= home[5] + 1e-12)
    segmentation = segment_motion(times, q, truth.names)
    assert segmentation.windows == () or all(not w.arcs for w in segmentation.windows)
    assert segmentation.skipped and all(s.reason == 'several joints move at once'
                                        for s in segmentation.skipped)
    with pytest.raises(PlanningError, match='verification joint'):
        plan.check_limits(JointLimits(lower, upper, np.full(6, 0.1), np.full(6, 2.0)))


def test_arcs_then_verification_keep_every_arc_a_single_joint_window():
    truth, base = ranger_mark1()
    arcs = plan_calibration(truth.home, ArcProtocol(repeats=1, periods_s=(1.0,)))
    sequence = PlanSequence([arcs, plan_verification(truth.home)])
    times = np.arange(0.0, sequence.duration_s, 2e-3)
    q = sequence.sample(times)[0]
    segmentation = segment_motion(times, q, truth.names)
    assert [len(segmentation.windows_of(j)) for j in range(6)] == [1] * 6
    assert [len(w.arcs) for w in segmentation.windows] == [1] * 6
    assert all(w.end_s <= arcs.duration_s + 0.2 for w in segmentation.windows)
    assert sequence.duration_s - arcs.duration_s <= 20.0


def test_window_screws_moved_back_along_the_same_order_are_the_model_screws():
    truth, _ = ranger_mark1()
    offsets = np.random.default_rng(3).uniform(-0.5, 0.5, (6, 6))
    window = window_screws(truth, offsets)
    # Joint 6 has no distal joint: its window screw is its reference screw; joint 1's is not.
    assert np.allclose(window[5], truth.screws[5])
    assert not np.allclose(window[0], truth.screws[0], atol=1e-3)
    assert np.allclose(chain_screws(window, offsets, range(6)), truth.screws, atol=1e-12)
    moved = model_in_order(truth, window, offsets, truth.names[::-1])
    assert moved.names == truth.names[::-1]
    assert not np.allclose(moved.screws[::-1], truth.screws, atol=1e-3)


def posed_poses(home, seed):
    """Row j: home with the next n // 2 joints after j displaced by 0.3-0.5 rad."""
    rng = np.random.default_rng(seed)
    n = home.size
    poses = np.tile(home, (n, 1))
    for j in range(n):
        others = [(j + 1 + i) % n for i in range(n // 2)]
        poses[j, others] += rng.choice([-1.0, 1.0], n // 2) * rng.uniform(0.3, 0.5, n // 2)
    return poses


def test_arcs_away_from_home_without_verification_motion_reveal_the_order():
    truth, base = ranger_mark1()
    gravity = gravity_in_reference(base)
    plan = plan_posed_arcs(truth.home, posed_poses(truth.home, 0),
                           ArcProtocol(repeats=1, periods_s=(1.0,)))
    recording = simulate_recording(truth, gravity, plan, noise=ImuNoiseProfile.bmi088(seed=0),
                                   config=SimulationConfig(seed=0))
    recording = shuffled(recording, [3, 0, 5, 1, 4, 2])
    result = identify_recording(recording)
    assert result.order.source == 'data' and result.model.names == truth.names
    assert result.order.confidence > 0.99
    # The arcs, not the moves between them, hold most of the motion away from home.
    assert result.order.informative_s > 0.5 * plan.duration_s
    assert tip_rms_error_mm(result.model, truth) < 1.0


def test_parallel_joints_posed_arcs_are_ordered_by_the_moves_with_gravity_and_bias_refitted():
    # Seed 7: scored with the gravity and accelerometer bias formed along the JointState order,
    # 0.5 m/s^2 of specific force is left unexplained and Ranger joints 2 and 3 (parallel) tie.
    truth, base = ranger_mark1()
    gravity = gravity_in_reference(base)
    seed = 7
    plan = plan_posed_arcs(truth.home, posed_poses(truth.home, seed),
                           ArcProtocol(repeats=1, periods_s=(1.0,)))
    recording = simulate_recording(truth, gravity, plan, noise=ImuNoiseProfile.bmi088(seed=seed),
                                   config=SimulationConfig(seed=seed))
    recording = shuffled(recording, np.random.default_rng(seed).permutation(truth.dof))
    result = identify_recording(recording)
    order = result.order
    assert order.source == 'data' and result.model.names == truth.names
    assert order.confidence > 0.99 and not order.warnings
    swapped = truth.names[:1] + truth.names[2:0:-1] + truth.names[3:]
    assert order.runner_up.order == swapped
    # Rotations commute for parallel axes: the gyro is alike, the specific force of the moves
    # decides, once gravity and bias are fitted with each order (BMI088 noise: ~0.03 m/s^2).
    assert order.runner_up.rate_residual_rms == pytest.approx(order.best.rate_residual_rms,
                                                              rel=1e-3)
    assert order.best.specific_force_residual_rms < 0.1
    assert order.runner_up.specific_force_residual_rms > \
        1.5 * order.best.specific_force_residual_rms


def test_one_multi_joint_move_after_arcs_at_home_reveals_the_order():
    truth, base = ranger_mark1()
    gravity = gravity_in_reference(base)
    plan = PlanSequence([plan_calibration(truth.home, ArcProtocol(repeats=1, periods_s=(1.0,))),
                         plan_verification(truth.home, VerificationProtocol(moves=1, seed=1))])
    recording = simulate_recording(truth, gravity, plan, noise=ImuNoiseProfile.bmi088(seed=1),
                                   config=SimulationConfig(seed=1))
    recording = shuffled(recording, [5, 4, 3, 2, 1, 0])
    evidence = discover_order(recording, reorder(truth, recording.joint_names),
                              gravity_reference=gravity)
    assert evidence.source == 'data' and evidence.order == truth.names
    assert evidence.confidence > 0.99
    # One move and its hold: about 5 s away from home.
    assert evidence.informative_s < 6.0


def test_order_of_a_nine_joint_modular_arm_is_found_beyond_the_exhaustive_search():
    truth, base = modular_arm(9, seed=9)
    assert truth.dof > MAX_EXHAUSTIVE_DOF
    gravity = gravity_in_reference(base)
    recording = verification_recording(truth, gravity, 4)
    recording = shuffled(recording, np.random.default_rng(4).permutation(truth.dof))
    evidence = discover_order(recording, reorder(truth, recording.joint_names),
                              gravity_reference=gravity)
    assert evidence.source == 'data' and evidence.order == truth.names
    assert evidence.confidence > 0.99
    assert evidence.given.rate_residual_rms > 10 * evidence.best.rate_residual_rms
