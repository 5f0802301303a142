"""Tests of the calibration motion planner (screw_calib.core.planning.trajectory)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from screw_calib.core.errors import PlanningError, ShapeError
from screw_calib.core.kinematics import ArmModel, revolute
from screw_calib.core.planning import ArcProtocol, JointLimits, plan_calibration

DEG = math.pi / 180.0
HOME = np.array([0.1, -0.4, 1.2])
PROFILES = ('minimum_jerk', 'trapezoid')


def _plan(profile: str = 'minimum_jerk', **kwargs):
    """Three-joint plan with a short protocol."""
    protocol = ArcProtocol(profile=profile, **kwargs)
    return plan_calibration(HOME, protocol)


@pytest.mark.parametrize('profile', PROFILES)
def test_velocity_and_acceleration_are_derivatives_of_position(profile: str) -> None:
    """Central differences of the sampled position/velocity match velocity/acceleration."""
    plan = _plan(profile)
    rng = np.random.default_rng(3)
    times = rng.uniform(0.0, plan.duration_s, 4000)
    step = 1e-5
    q_plus, qd_plus, _ = plan.sample(times + step)
    q_minus, qd_minus, _ = plan.sample(times - step)
    _, qd, qdd = plan.sample(times)
    np.testing.assert_allclose((q_plus - q_minus) / (2 * step), qd, atol=1e-6)
    np.testing.assert_allclose((qd_plus - qd_minus) / (2 * step), qdd, atol=2e-4)
    # The velocity integrates back to the position (trapezoid rule on a fine grid).
    grid = np.linspace(0.0, plan.duration_s, 400001)
    q_grid, qd_grid, _ = plan.sample(grid)
    increments = 0.5 * (qd_grid[1:] + qd_grid[:-1]) * np.diff(grid)[:, None]
    integral = HOME + np.concatenate([np.zeros((1, 3)), np.cumsum(increments, axis=0)])
    np.testing.assert_allclose(integral, q_grid, atol=1e-6)


@pytest.mark.parametrize('profile', PROFILES)
def test_arcs_start_and_end_at_rest_and_reach_the_sweep(profile: str) -> None:
    """Zero velocity and acceleration at arc boundaries and extremes; extremes at +-sweep."""
    plan = _plan(profile)
    sweep = plan.protocol.sweep_rad
    for arc in plan.arcs:
        j = arc.joint_index
        times = np.array([arc.start_s, arc.end_s, arc.peak_time_s,
                          arc.peak_time_s + arc.hold_s])
        q, qd, qdd = plan.sample(times)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        np.testing.assert_allclose(qdd, 0.0, atol=1e-9)
        np.testing.assert_allclose(q[:2], np.broadcast_to(HOME, (2, 3)), atol=1e-15)
        np.testing.assert_allclose(q[2:, j], HOME[j] + arc.direction * sweep, atol=1e-12)
        # Just inside the arc the joint is already (slightly) moving, and continuously so.
        q_in, qd_in, _ = plan.sample(np.array([arc.start_s + 1e-3]))
        assert 0.0 < arc.direction * (q_in[0, j] - HOME[j]) < 1e-6
        assert abs(qd_in[0, j]) < 1e-2
    q, _, _ = plan.sample(np.linspace(0, plan.duration_s, 200001))
    np.testing.assert_allclose(np.abs(q - HOME).max(axis=0), sweep, rtol=1e-6)


def test_arc_counts_periods_and_alternation() -> None:
    """Repeats per period, period order, alternating directions, back-to-back layout."""
    plan = _plan(repeats=4, periods_s=(1.0, 2.0, 0.6))
    assert len(plan.arcs) == 3 * 4 * 3
    for j in range(3):
        arcs = [a for a in plan.arcs if a.joint_index == j]
        assert [a.period_s for a in arcs] == [1.0] * 4 + [2.0] * 4 + [0.6] * 4
        assert [a.direction for a in arcs] == [1, -1] * 6
        for a in arcs:
            assert a.end_s - a.start_s == pytest.approx(a.period_s + a.hold_s)
        for first, second in zip(arcs, arcs[1:]):
            assert second.start_s - first.end_s == pytest.approx(plan.protocol.rest_s)
    same_sign = _plan(alternate=False)
    assert {a.direction for a in same_sign.arcs} == {1}


def test_windows_tile_the_plan_and_only_one_joint_moves() -> None:
    """Windows are contiguous with settle phases; at any time at most the window's joint moves."""
    plan = plan_calibration(HOME, ArcProtocol(repeats=2), joints=(2, 0))
    assert plan.joint_order == (2, 0)
    starts = [w[1] for w in plan.joint_windows]
    ends = [w[2] for w in plan.joint_windows]
    assert starts[0] == 0.0 and ends[-1] == pytest.approx(plan.duration_s)
    assert starts[1] == pytest.approx(ends[0])
    assert plan.duration_s == pytest.approx(2 * plan.protocol.joint_duration_s())
    for j, start, end in plan.joint_windows:
        arcs = [a for a in plan.arcs if a.joint_index == j]
        assert arcs[0].start_s - start == pytest.approx(plan.protocol.settle_s)
        assert end - arcs[-1].end_s == pytest.approx(plan.protocol.settle_s)
    times = np.linspace(-1.0, plan.duration_s + 1.0, 100001)
    q, qd, _ = plan.sample(times)
    moving = (np.abs(q - HOME) > 0) | (qd != 0)
    assert moving.sum(axis=1).max() == 1
    assert not moving[:, 1].any()                      # joint 1 not in the plan
    rows = moving.any(axis=1)
    np.testing.assert_array_equal(np.argmax(moving[rows], axis=1),
                                  plan.moving_joint(times[rows]))
    outside = (times < 0) | (times > plan.duration_s)
    np.testing.assert_array_equal(q[outside], np.broadcast_to(HOME, (outside.sum(), 3)))


@pytest.mark.parametrize('profile', PROFILES)
def test_analytic_peaks_match_dense_sampling(profile: str) -> None:
    """peak_velocity / peak_acceleration agree with the maxima of a dense sampling."""
    plan = _plan(profile, periods_s=(1.0, 0.5))
    _, qd, qdd = plan.sample(np.linspace(0, plan.duration_s, 400001))
    np.testing.assert_allclose(plan.peak_velocity(), np.abs(qd).max(axis=0), rtol=1e-4)
    np.testing.assert_allclose(plan.peak_acceleration(), np.abs(qdd).max(axis=0), rtol=1e-3)
    # Minimum jerk reference values: 1.875 sweep / (T/2) and 10/sqrt(3) sweep / (T/2)^2.
    if profile == 'minimum_jerk':
        sweep = plan.protocol.sweep_rad
        assert plan.peak_velocity()[0] == pytest.approx(1.875 * sweep / 0.25)
        assert plan.peak_acceleration()[0] == pytest.approx(10 / math.sqrt(3) * sweep / 0.0625)


def test_trapezoid_has_a_cruise_phase() -> None:
    """Constant velocity with zero acceleration for (1 - 2 b) of each one-way move."""
    plan = _plan('trapezoid', blend_fraction=0.2)
    arc = plan.arcs[0]
    half = 0.5 * arc.period_s
    times = arc.start_s + half * np.linspace(0.21, 0.79, 50)
    _, qd, qdd = plan.sample(times)
    np.testing.assert_allclose(qdd[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(qd[:, 0], arc.sweep_rad / (1 - 0.2) / half, rtol=1e-12)


def test_limit_violations_raise_before_motion() -> None:
    """Position, velocity and acceleration limits are checked and named."""
    plan = _plan()
    n = 3
    wide = JointLimits(HOME - 1.0, HOME + 1.0, np.full(n, 10.0), np.full(n, 100.0))
    plan.check_limits(wide)
    sweep = plan.protocol.sweep_rad
    upper = HOME + 1.0
    upper[1] = HOME[1] + 0.5 * sweep
    with pytest.raises(PlanningError, match=r'joint 1 position.*upper'):
        plan.check_limits(JointLimits(HOME - 1.0, upper, wide.max_velocity,
                                      wide.max_acceleration))
    lower = HOME - 1.0
    lower[2] = HOME[2] - 0.9 * sweep
    with pytest.raises(PlanningError, match=r'joint 2 position.*lower'):
        plan.check_limits(JointLimits(lower, HOME + 1.0, wide.max_velocity,
                                      wide.max_acceleration))
    velocity = plan.peak_velocity().copy()
    velocity[0] *= 0.99
    with pytest.raises(PlanningError, match=r'joint 0 velocity'):
        plan.check_limits(JointLimits(wide.lower, wide.upper, velocity,
                                      wide.max_acceleration))
    acceleration = np.full(n, 100.0)
    acceleration[2] = 1.0
    with pytest.raises(PlanningError, match=r'joint 2 acceleration.*1 rad/s\^2'):
        plan_calibration(HOME, plan.protocol, limits=JointLimits(
            wide.lower, wide.upper, wide.max_velocity, acceleration))
    named = plan_calibration(HOME, plan.protocol, joint_names=('a', 'b', 'c'))
    with pytest.raises(PlanningError, match=r"joint 2 \('c'\) acceleration"):
        named.check_limits(JointLimits(wide.lower, wide.upper, wide.max_velocity,
                                       acceleration))
    # An unmoved joint's home outside its limits is also refused.
    subset = plan_calibration(HOME, plan.protocol, joints=(0,))
    upper = HOME + 1.0
    upper[2] = HOME[2] - 0.1
    with pytest.raises(PlanningError, match='joint 2 position'):
        subset.check_limits(JointLimits(HOME - 2.0, upper, wide.max_velocity,
                                        wide.max_acceleration))
    with pytest.raises(ShapeError):
        plan.check_limits(JointLimits.unlimited(4))
    plan.check_limits(JointLimits.unlimited(3))


@pytest.mark.parametrize('field, value', [
    ('sweep_rad', 0.0), ('sweep_rad', -0.1), ('sweep_rad', math.nan), ('repeats', 0),
    ('repeats', 2.5), ('periods_s', ()), ('periods_s', (1.0, -1.0)), ('rest_s', -1.0),
    ('hold_s', math.inf), ('settle_s', -0.1), ('profile', 'cubic'), ('blend_fraction', 0.6),
    ('blend_fraction', 0.0)])
def test_protocol_validation_names_the_field(field: str, value: object) -> None:
    """Each bad field is refused with its name in the message."""
    with pytest.raises(PlanningError, match=field):
        ArcProtocol(**{field: value})


def test_bad_plan_arguments() -> None:
    """Joint indices and limits shapes are validated."""
    with pytest.raises(PlanningError, match='joints'):
        plan_calibration(HOME, joints=(0, 3))
    with pytest.raises(PlanningError, match='unique'):
        plan_calibration(HOME, joints=(1, 1))
    with pytest.raises(ShapeError, match='upper'):
        JointLimits(np.zeros(3), np.zeros(2), np.ones(3), np.ones(3))
    with pytest.raises(PlanningError, match='max_velocity'):
        JointLimits(np.zeros(3), np.ones(3), np.zeros(3), np.ones(3))
    with pytest.raises(PlanningError, match='lower <= upper'):
        JointLimits(np.ones(3), np.zeros(3), np.ones(3), np.ones(3))


def test_waypoints_cover_the_plan_uniformly() -> None:
    """Waypoints start at 0 at home, end exactly at duration_s, and equal the plan's samples."""
    plan = _plan(repeats=1)
    times, q, qd, qdd = plan.waypoints(100.0)
    assert times[0] == 0.0 and times[-1] == pytest.approx(plan.duration_s, abs=1e-12)
    steps = np.diff(times)
    assert steps[:-1] == pytest.approx(0.01)
    assert 0.0 < steps[-1] <= 0.01 + 1e-9
    np.testing.assert_array_equal(q[0], HOME)
    np.testing.assert_allclose(q[-1], HOME)
    sampled = plan.sample(times)
    for got, expected in zip((q, qd, qdd), sampled):
        np.testing.assert_array_equal(got, expected)
    with pytest.raises(PlanningError, match='rate_hz'):
        plan.waypoints(0.0)


def test_limits_from_an_arm_model() -> None:
    """JointLimits.from_model takes the model's position limits; scalars broadcast."""
    joints = tuple(revolute(f'j{i}', (0, 0, 1), (0.1 * i, 0, 0), home=h, lower=h - 0.2,
                            upper=h + 0.2) for i, h in enumerate(HOME))
    model = ArmModel(joints)
    limits = JointLimits.from_model(model, max_velocity=5.0, max_acceleration=(50, 50, 50))
    np.testing.assert_array_equal(limits.lower, HOME - 0.2)
    np.testing.assert_array_equal(limits.max_velocity, [5.0] * 3)
    plan_calibration(model.home, ArcProtocol(sweep_rad=0.19), limits=limits)
    with pytest.raises(PlanningError, match=r"joint 0 \('j0'\) position.*below"):
        plan_calibration(model.home, ArcProtocol(sweep_rad=0.21), limits=limits,
                         joint_names=model.names)
