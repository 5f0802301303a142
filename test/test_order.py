"""Chain order from the data (core.identification.order) and the verification motion plan."""

import math

import numpy as np
import pytest

from screw_calib.core.errors import PlanningError
from screw_calib.core.identification import segment_motion
from screw_calib.core.identification.order import discover_order, reorder
from screw_calib.core.kinematics import (
    ArmModel, gravity_in_reference, Joint, ranger_mark1, seven_dof_arm)
from screw_calib.core.planning import (
    ArcProtocol, JointLimits, plan_calibration, plan_verification, PlanSequence,
    VerificationProtocol)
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
