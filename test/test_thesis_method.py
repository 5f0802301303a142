"""Tests of the thesis recipe (method='thesis'): table 5.2 precision, slow-pass flaw, helpers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from screw_calib.core.constants import STANDARD_GRAVITY
from screw_calib.core.identification import (
    IdentificationConfig, IdentificationResult, identify_recording)
from screw_calib.core.identification.thesis_method import moving_average, truncated_svd_solve
from screw_calib.core.kinematics import (
    axis_errors_deg, point_errors_mm, skew, thesis_table_5_1_arm)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.recording import Recording
from screw_calib.core.simulation import simulate_recording, SimulationConfig

EXACT = SimulationConfig(encoder_resolution_rad=0.0)
#: Table 5.1 arm: reference frame (IMU at home, arm flat) with z up, gravity -z.
THESIS_GRAVITY = np.array([0.0, 0.0, -STANDARD_GRAVITY])
#: Thesis table 5.2(b): the s0 the thesis computed for the table 5.1 arm, noise-free [m].
TABLE_5_2 = np.array([[1.20007398, 0.0, 0.000003669], [0.0, 0.0, 0.0],
                      [0.7000432, -0.0000021398, 0.0], [0.60003699, 0.0, 0.000001835],
                      [0.3000185, -0.000000918, 0.0]])
NO_SMOOTHING = IdentificationConfig(method='thesis', thesis_smoothing_s=0.0)


@pytest.fixture(scope='module')
def arm():
    """Return the 5-DOF arm of thesis table 5.1."""
    return thesis_table_5_1_arm()


def noise_free_recording(arm, imu_rate_hz: float) -> Recording:
    """Noise-free microgravity recording of two 1 s arcs per joint at ``imu_rate_hz``."""
    protocol = ArcProtocol(repeats=2, periods_s=(1.0,), settle_s=0.5, rest_s=0.3)
    return simulate_recording(
        arm, np.zeros(3), plan_calibration(arm.home, protocol), None,
        SimulationConfig(encoder_resolution_rad=0.0, imu_rate_hz=imu_rate_hz))


def test_noise_free_table_5_1_arm_to_table_5_2_precision(arm) -> None:
    """
    Noise-free microgravity: axes exact, points off by the recipe's differentiation error only.

    As in table 5.2, each point misses along its lever, by one fraction of the lever for every
    joint, and by less than the table's largest miss. That miss is the central difference of
    the angular rate (``numpy.gradient``): it scales with the sample interval squared, so
    halving the IMU rate multiplies it by 4. The exact truth, another differentiation scheme
    or a point shifted by a few micrometres all fail these checks.
    """
    recording = noise_free_recording(arm, 1000.0)
    result = identify_recording(recording, NO_SMOOTHING)
    points = np.stack([j.point for j in result.model.joints])
    assert isinstance(result, IdentificationResult) and result.method == 'thesis'
    assert result.model.metadata['method'] == 'thesis'
    assert np.all(axis_errors_deg(result.model, arm) < 1e-3)
    half_rate = identify_recording(noise_free_recording(arm, 500.0), NO_SMOOTHING)
    points_half_rate = np.stack([j.point for j in half_rate.model.joints])
    truth = np.stack([j.point for j in arm.joints])
    lever = np.linalg.norm(truth, axis=1)
    offset = lever > 0                           # joint 2's axis passes through the IMU
    table_misses = np.linalg.norm(TABLE_5_2 - truth, axis=1)
    assert np.all(np.linalg.norm(points - truth, axis=1) < table_misses.max())

    def lever_fraction(estimate: np.ndarray) -> np.ndarray:
        """Miss along each lever / lever length; asserts the miss across it is negligible."""
        miss = estimate[offset] - truth[offset]
        along = np.sum(miss * truth[offset], axis=1) / lever[offset] ** 2
        across = miss - along[:, None] * truth[offset]
        assert np.all(np.linalg.norm(across, axis=1) < 1e-3 * np.abs(along) * lever[offset])
        return along

    fraction = lever_fraction(points)
    # Measured: -1.39e-5 .. -1.34e-5 at 1 kHz (3.4 % apart); table 5.2: 6.17e-5 (0.1 %).
    assert np.all(np.abs(fraction) > 5e-6), fraction
    assert np.ptp(fraction) < 0.06 * np.abs(fraction).mean(), fraction
    # Measured ratio 3.98-3.99 for every joint (second-order central difference).
    np.testing.assert_allclose(lever_fraction(points_half_rate) / fraction, 4.0, rtol=0.03)
    assert point_errors_mm(result.model, arm)[1] < 1e-6
    # The engine has no numerical differentiation: measured 0.0044 mm against 0.0167 mm.
    screw = identify_recording(recording)
    assert point_errors_mm(screw.model, arm).max() < 0.5 * point_errors_mm(
        result.model, arm).max()


def test_slow_pass_subtraction_carries_the_slow_pass_dynamics(arm) -> None:
    """
    With gravity, the slow pass's own dynamics, (T_fast / T_slow)^2 of the fast ones, bias r.

    The thesis subtracts the slow pass sample by sample. Its centripetal and tangential terms
    are those of the fast arcs scaled by (1/6)^2, so the point comes out short by |r|/36.
    """
    protocol = ArcProtocol(repeats=2, periods_s=(1.0, 6.0), settle_s=0.5, rest_s=0.3)
    recording = simulate_recording(arm, THESIS_GRAVITY, plan_calibration(arm.home, protocol),
                                   None, EXACT)
    result = identify_recording(recording, NO_SMOOTHING)
    assert result.gravity_detected and result.warnings == ()
    lever = np.array([np.linalg.norm(j.point) for j in arm.joints])
    predicted_mm = 1e3 * lever / 36.0
    errors = point_errors_mm(result.model, arm)
    np.testing.assert_allclose(errors, predicted_mm, rtol=0.15, atol=0.05)
    assert result.model.joints[0].quality.arcs == 2      # fast arcs only
    engine = identify_recording(recording)
    assert point_errors_mm(engine.model, arm).max() < 0.01


def test_gravity_without_a_slow_pass_is_warned(arm) -> None:
    """One speed only, with gravity: nothing to subtract, every joint says so."""
    protocol = ArcProtocol(repeats=2, periods_s=(1.0,), settle_s=0.5, rest_s=0.3)
    recording = simulate_recording(arm, THESIS_GRAVITY, plan_calibration(arm.home, protocol),
                                   None, EXACT)
    result = identify_recording(recording, IdentificationConfig(method='thesis'))
    assert sum('no slow pass' in w for w in result.warnings) == arm.dof


def test_truncated_svd_gives_the_minimum_norm_solution() -> None:
    """For the singular A = [alpha]x + [omega]x^2 the rank-2 solve equals pinv(A) a."""
    rng = np.random.default_rng(5)
    axis = rng.normal(size=(50, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    rate, acc = rng.normal(size=(2, 50, 1))
    k = skew(axis * rate)
    matrices = skew(axis * acc) + k @ k
    rhs = rng.normal(size=(50, 3))
    solutions, largest = truncated_svd_solve(matrices, rhs)
    expected = np.einsum('nij,nj->ni', np.linalg.pinv(matrices), rhs)
    np.testing.assert_allclose(solutions, expected, atol=1e-9)
    np.testing.assert_allclose(np.sum(solutions * axis, axis=1), 0.0, atol=1e-9)
    np.testing.assert_allclose(largest, np.linalg.norm(matrices, ord=2, axis=(1, 2)))


def test_moving_average_keeps_lines_and_constants() -> None:
    """A centred moving average leaves a ramp unchanged away from the edges."""
    t = np.arange(100.0)
    signal = np.stack([3.0 + 0 * t, 0.5 * t - 2.0], axis=1)
    out = moving_average(signal, 9)
    np.testing.assert_allclose(out[:, 0], 3.0)
    np.testing.assert_allclose(out[5:-5, 1], signal[5:-5, 1])
    assert math.isclose(moving_average(signal, 1)[7, 1], signal[7, 1])


def jittered(recording: Recording, rng: np.random.Generator) -> Recording:
    """
    Keep the samples of a 2 kHz recording at irregular intervals: 100-125 Hz, 2.5-35 ms steps.

    Most steps are 8-10 ms; one in ten is short (2.5-6 ms), one in twenty long (12-35 ms), as
    in recordings whose stamps come from a loaded driver.

    """
    steps_ms = rng.uniform(8.0, 10.0, size=recording.imu_stamp_ns.size)
    kind = rng.uniform(size=steps_ms.size)
    steps_ms[kind < 0.1] = rng.uniform(2.5, 6.0, size=int(np.sum(kind < 0.1)))
    steps_ms[kind > 0.95] = rng.uniform(12.0, 35.0, size=int(np.sum(kind > 0.95)))
    index = np.round(np.cumsum(steps_ms) * 2.0).astype(np.intp)      # 0.5 ms grid
    index = np.unique(np.concatenate([[0], index[index < recording.imu_stamp_ns.size]]))
    return dataclasses.replace(recording, imu_stamp_ns=recording.imu_stamp_ns[index],
                               gyro=recording.gyro[index], accel=recording.accel[index])


def test_irregular_imu_stamps_are_resampled_before_the_thesis_recipe(arm) -> None:
    """Jittered 100-125 Hz IMU stamps (2.5-35 ms steps): the recipe runs on the uniform grid."""
    protocol = ArcProtocol(repeats=2, periods_s=(1.5,), settle_s=0.5, rest_s=0.3)
    config = SimulationConfig(encoder_resolution_rad=0.0, imu_rate_hz=2000.0)
    recording = simulate_recording(arm, np.zeros(3), plan_calibration(arm.home, protocol),
                                   None, config)
    irregular = jittered(recording, np.random.default_rng(7))
    steps_ms = np.diff(irregular.imu_stamp_ns) * 1e-6
    assert steps_ms.min() >= 2.5 - 0.5 and steps_ms.max() <= 35.0 + 0.5
    assert 100.0 <= 1e3 / float(np.median(steps_ms)) <= 125.0
    result = identify_recording(irregular, NO_SMOOTHING)
    assert result.method == 'thesis'
    assert any('resampled on a uniform grid' in w for w in result.warnings)
    # Noise-free: axes exact; points within 2 mm (0.8 mm measured, linear resampling at 111 Hz).
    assert np.all(axis_errors_deg(result.model, arm) < 1e-3)
    assert np.all(point_errors_mm(result.model, arm) < 2.0)
