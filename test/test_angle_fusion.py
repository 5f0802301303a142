"""The fused joint angle: the encoder's slow part and the gyro's fast part."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from screw_calib.core.identification.angle_fusion import fused_angle, fusion_samples


def trapezoid_move(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angle and rate of a 1.2 rad move at 1.5 rad/s with 0.08 s ramps, and back (rad, rad/s)."""
    rate = np.zeros_like(t)
    for start, sign in ((0.5, 1.0), (2.5, -1.0)):
        local = t - start
        ramp_up = np.clip(local / 0.08, 0.0, 1.0)
        ramp_down = np.clip((1.05 - local) / 0.08, 0.0, 1.0)
        rate += sign * 1.5 * np.minimum(ramp_up, ramp_down) * (local > 0) * (local < 1.05)
    angle = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
    return angle, rate


def test_the_gyro_fills_in_what_13_hz_encoder_reports_miss() -> None:
    imu_period = 0.01
    t = np.arange(0.0, 4.0, imu_period)
    angle, rate = trapezoid_move(t)
    report_t = np.arange(0.0, 4.0, 1 / 13.0)
    spline = CubicSpline(report_t, np.interp(report_t, t, angle))(t)
    rng = np.random.default_rng(3)
    # The gyro 2 % off in scale, with a bias left of 5 mrad/s and white noise.
    gyro = 1.02 * rate + 0.005 + rng.normal(0.0, 0.01, t.size)
    samples = fusion_samples(1 / 13.0, imu_period)
    assert samples == 31
    fused = fused_angle(gyro, t, spline, samples)
    spline_error = np.sqrt(np.mean((spline - angle) ** 2))
    fused_error = np.sqrt(np.mean((fused - angle) ** 2))
    # The spline misses the ramps between reports by up to 4.6 mrad (0.95 mrad RMS); the
    # fused angle keeps 1.3 mrad (0.45 RMS), mostly the gyro noise integrated over the corner.
    assert spline_error > 8e-4
    assert fused_error < 0.6 * spline_error, (fused_error, spline_error)
    # The slow part stays the encoder's: no drift from the bias, no 2 % of the 1.2 rad move.
    assert np.max(np.abs(fused - angle)) < 0.4 * np.max(np.abs(spline - angle))


def test_encoders_at_the_imu_rate_are_taken_as_they_are() -> None:
    t = np.arange(0.0, 2.0, 0.001)
    angle, rate = trapezoid_move(t)
    assert fusion_samples(0.001, 0.001) == 4
    assert fusion_samples(0.0001, 0.001) == 1
    assert np.array_equal(fused_angle(rate + 0.3, t, angle, 1), angle)
    fused = fused_angle(rate, t, angle, fusion_samples(0.001, 0.001))
    assert np.max(np.abs(fused - angle)) < 1e-6


def test_a_range_shorter_than_the_filter_keeps_its_length() -> None:
    t = np.arange(0.0, 0.05, 0.01)
    fused = fused_angle(np.ones(t.size), t, t.copy(), 31)
    assert fused.shape == t.shape
    np.testing.assert_allclose(fused, t, atol=1e-12)
