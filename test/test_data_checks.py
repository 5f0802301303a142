"""Recording checks (core.data_checks): clock jumps, overlap, gaps, saturation, vibration."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from screw_calib.core.errors import DataError
from screw_calib.core.identification.checks import (
    check_plausible_values, check_recording, check_saturation, check_stream_alignment,
    check_stream_gaps, check_vibration, clipped_samples, DataIssue, plateau_samples,
    raise_for_errors, reports_accelerometer_tone)
from screw_calib.core.kinematics import ArmModel, revolute
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.recording import median_period_s, median_step_ns, Recording
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig

MODEL = ArmModel((revolute('j1', (0, 0, 1), (0.35, 0.1, 0.0), home=0.1),
                  revolute('j2', (0, 1, 0), (0.2, 0.0, 0.15), home=-0.2),
                  revolute('j3', (1, 0, 0), (0.0, 0.08, -0.1), home=0.3)))
GRAVITY = 9.80665 * np.array([0.3, -9.7, 1.2]) / np.linalg.norm([0.3, -9.7, 1.2])
PROTOCOL = ArcProtocol(repeats=2, periods_s=(1.0, 2.0), settle_s=0.5, rest_s=0.3)
CONFIG = SimulationConfig(seed=1, imu_rate_hz=250.0, joint_rate_hz=100.0)
NOISE = ImuNoiseProfile.bmi088(1)


def simulate(noise: ImuNoiseProfile = NOISE, protocol: ArcProtocol = PROTOCOL,
             config: SimulationConfig = CONFIG) -> Recording:
    """Seeded 3-joint recording (26 s at 250 Hz IMU, 100 Hz encoders by default)."""
    plan = plan_calibration(MODEL.home, protocol)
    return simulate_recording(MODEL, GRAVITY, plan, noise, config)


@pytest.fixture(scope='module')
def clean() -> Recording:
    """BMI088-class noisy recording without faults."""
    return simulate()


def codes(issues: list[DataIssue]) -> list[tuple[str, str]]:
    """(code, severity) of each issue."""
    return [(issue.code, issue.severity) for issue in issues]


def shifted(stamps: np.ndarray, after: int, by_ns: int) -> np.ndarray:
    """Copy of ``stamps`` with every stamp from index ``after`` on moved by ``by_ns``."""
    out = stamps.copy()
    out[after:] += by_ns
    return out


def test_median_period_ignores_a_dropout_and_a_close_pair() -> None:
    """100 Hz stamps with a 60 ms dropout and a sample 1 ms after its predecessor: 10 ms."""
    stamp_ns = np.array([0, 10, 20, 80, 81, 90, 100, 110], dtype=np.int64) * 1_000_000
    assert median_step_ns(stamp_ns) == 10_000_000.0
    assert median_period_s(stamp_ns) == pytest.approx(0.01, rel=1e-12)
    assert median_period_s(stamp_ns[:1]) == 0.0


def test_clean_recordings_have_no_issue(clean: Recording) -> None:
    """Noisy, noise-free and fast trapezoid recordings: nothing reported (no false alarm)."""
    assert check_recording(clean) == []
    assert check_recording(simulate(ImuNoiseProfile.ideal())) == []
    fast = dataclasses.replace(PROTOCOL, profile='trapezoid', periods_s=(0.4, 1.0))
    assert check_recording(simulate(ImuNoiseProfile.ideal(), fast)) == []
    assert check_recording(simulate(ImuNoiseProfile.nimu(2, rate_hz=250.0))) == []


@pytest.mark.parametrize('profile', ['trapezoid', 'minimum_jerk'])
def test_fast_arcs_are_not_vibration(profile: str) -> None:
    """Back-to-back 0.15-0.2 s arcs put strong motion content near 8 Hz: not a vibration."""
    fast = dataclasses.replace(PROTOCOL, profile=profile, periods_s=(0.15, 0.2), rest_s=0.0,
                               hold_s=0.0)
    config = dataclasses.replace(CONFIG, imu_rate_hz=1000.0)
    assert check_vibration(simulate(ImuNoiseProfile.ideal(), fast, config)) == []


@pytest.mark.parametrize('stream', ['imu', 'joint_states'])
def test_forward_clock_jump_is_an_error_naming_the_stream(clean: Recording, stream: str) -> None:
    """A 3 s forward jump halfway through one stream: 'clock_jump' error with the step."""
    field = 'imu_stamp_ns' if stream == 'imu' else 'joint_stamp_ns'
    stamps = getattr(clean, field)
    moved = shifted(stamps, stamps.size // 2, 3_000_000_000)
    jumped = dataclasses.replace(clean, **{field: moved})
    issues = check_stream_alignment(jumped)
    assert codes(issues) == [('clock_jump', 'error')]
    assert issues[0].message.startswith(f'{stream}: header stamps jump forward by 3.0')
    assert f'after sample {stamps.size // 2 - 1}' in issues[0].message


def test_dropout_is_a_gap_warning_not_a_clock_jump(clean: Recording) -> None:
    """2 s of IMU messages lost (ends still aligned): warning with the length, no error."""
    keep = np.ones(clean.imu_stamp_ns.size, dtype=bool)
    keep[3000:3500] = False
    dropped = Recording(clean.imu_stamp_ns[keep], clean.gyro[keep], clean.accel[keep],
                        clean.joint_stamp_ns, clean.joint_names, clean.joint_positions)
    assert check_stream_alignment(dropped) == []
    gaps = check_stream_gaps(dropped)
    assert codes(gaps) == [('stream_gap', 'warning')]
    assert 'longest 2.004 s after sample 2999' in gaps[0].message
    assert 'joint_states has 200 samples in it' in gaps[0].message
    assert codes(check_recording(dropped)) == [('stream_gap', 'warning')]


def test_each_stream_gets_one_gap_warning_with_the_count_and_the_longest(
        clean: Recording) -> None:
    """Three IMU holes and two encoder holes: one warning per stream, the facts from the data."""
    imu_keep = np.ones(clean.imu_stamp_ns.size, dtype=bool)
    for start, length in ((500, 6), (2000, 40), (4000, 12)):     # 7, 41 and 13 periods
        imu_keep[start:start + length] = False
    imu_keep[5000:5003] = False                                   # 4 periods: no gap
    joint_keep = np.ones(clean.joint_stamp_ns.size, dtype=bool)
    joint_keep[300:310] = False
    joint_keep[1200:1205] = False
    lossy = Recording(clean.imu_stamp_ns[imu_keep], clean.gyro[imu_keep],
                      clean.accel[imu_keep], clean.joint_stamp_ns[joint_keep],
                      clean.joint_names, clean.joint_positions[joint_keep])
    issues = check_stream_gaps(lossy)
    assert codes(issues) == [('stream_gap', 'warning')] * 2
    for issue, stamps, label in ((issues[0], lossy.imu_stamp_ns, 'imu'),
                                 (issues[1], lossy.joint_stamp_ns, 'joint_states')):
        steps = np.diff(stamps)
        expected = int(np.sum(steps > 5.5 * np.median(steps)))
        assert expected == (3 if label == 'imu' else 2)
        assert issue.message.startswith(f'{label}: {expected} gaps longer than 5 sample periods')
        assert f'longest {steps.max() * 1e-9:.3f} s after sample {int(np.argmax(steps))}' \
            in issue.message
    assert codes(check_recording(lossy)) == [('stream_gap', 'warning')] * 2


def test_streams_on_different_clocks_are_an_error(clean: Recording) -> None:
    """IMU stamps 20 s later than the encoders' (two clocks): 'stream_overlap' error."""
    late = dataclasses.replace(clean, imu_stamp_ns=clean.imu_stamp_ns + 20_000_000_000)
    issues = check_stream_alignment(late)
    assert codes(issues) == [('stream_overlap', 'error')]
    assert 'imu starts +20.000 s and ends +20.000 s relative to joint_states' in \
        issues[0].message
    # A small constant offset (a lag) is not an overlap problem.
    lagged = dataclasses.replace(clean, imu_stamp_ns=clean.imu_stamp_ns + 5_000_000)
    assert check_stream_alignment(lagged) == []


def test_saturated_gyro_and_accelerometer_are_warnings_with_the_clipped_samples() -> None:
    """Ranges below the arcs' peaks clip the channels: a warning per sensor, samples marked."""
    limit = 0.6
    gyro_clipped = simulate(dataclasses.replace(NOISE, gyro_range=limit))
    issues = check_saturation(gyro_clipped)
    assert codes(issues) == [('saturation', 'warning')]
    at_limit = np.abs(gyro_clipped.gyro) >= limit
    # Each axis at both signs, with the count of samples at each.
    for axis in range(3):
        for sign in (+1, -1):
            count = int(np.sum(gyro_clipped.gyro[:, axis] == sign * limit))
            assert count > 0
            assert f'axis {"xyz"[axis]} at {sign * limit:+.4g} rad/s ({count} samples in' in \
                issues[0].message
    assert np.array_equal(clipped_samples(gyro_clipped), at_limit.any(axis=1))
    accel_clipped = simulate(dataclasses.replace(NOISE, accel_range=11.0))
    issues = check_saturation(accel_clipped)
    assert codes(issues) == [('saturation', 'warning')]
    count = int(np.sum(accel_clipped.accel[:, 1] == 11.0))
    assert issues[0].message.startswith(f'accelerometer saturates: axis y at +11 m/s^2 '
                                        f'({count} samples in')
    assert clipped_samples(accel_clipped).sum() == count


def test_clipping_at_an_unknown_asymmetric_full_scale_is_found_per_sign(clean: Recording) -> None:
    """Full scales +0.55 / -0.62 rad/s (not the channel's magnitude): both levels found."""
    gyro = clean.gyro.copy()
    gyro[:, 2] = np.clip(gyro[:, 2], -0.62, 0.55)
    found = plateau_samples(gyro[:, 2])
    assert [level for level, _, _ in found] == [0.55, -0.62]
    for level, at, _ in found:
        assert np.array_equal(at, gyro[:, 2] == level)
    assert np.array_equal(clipped_samples(dataclasses.replace(clean, gyro=gyro)),
                          (gyro[:, 2] == 0.55) | (gyro[:, 2] == -0.62))
    assert check_saturation(clean) == []


def test_noise_free_holds_are_not_saturation() -> None:
    """Exact constant values in rests/holds of noise-free data are not clipping."""
    ideal = simulate(ImuNoiseProfile.ideal())
    column = ideal.gyro[:, 0]
    assert np.mean(np.diff(column) == 0.0) > 0.2      # many exact repeats ...
    assert check_saturation(ideal) == []                 # ... yet nothing reported


@pytest.mark.parametrize('frequency_hz', [10.0, 30.0, 80.0])
def test_vibration_warning_names_frequency_and_rms(frequency_hz: float) -> None:
    """A 0.3 m/s^2 RMS sinusoidal vibration: warning at its frequency with its RMS (+-10%)."""
    shaken = simulate(dataclasses.replace(NOISE, vibration_accel_rms=0.3,
                                          vibration_frequency_hz=frequency_hz))
    issues = check_vibration(shaken)
    assert codes(issues) == [('vibration', 'warning')]
    message = issues[0].message
    assert f'narrowband vibration at {frequency_hz:.1f} Hz' in message
    rms = float(message.split(' Hz, ')[1].split(' ')[0])
    assert rms == pytest.approx(0.3, rel=0.1)


def test_vibration_rms_matches_parseval_on_a_known_signal() -> None:
    """Independent check: sinusoid of known RMS in white noise, 1 kHz, on the gyro."""
    rng = np.random.default_rng(4)
    n = 20_000
    t = np.arange(n) / 1000.0
    gyro = rng.normal(0.0, 0.002, (n, 3))
    gyro[:, 1] += 0.02 * math.sqrt(2.0) * np.sin(2 * math.pi * 47.0 * t)
    stamps = np.int64(10**18) + np.arange(n, dtype=np.int64) * 1_000_000
    recording = Recording(stamps, gyro, rng.normal(0.0, 0.05, (n, 3)), stamps[::4],
                          ('j',), np.zeros((stamps[::4].size, 1)))
    issues = check_vibration(recording)
    assert codes(issues) == [('vibration', 'warning')]
    assert issues[0].message.startswith('gyro axis y: narrowband vibration at 47.0 Hz, ')
    rms = float(issues[0].message.split(' Hz, ')[1].split(' ')[0])
    assert rms == pytest.approx(0.02, rel=0.05)
    # A gyro tone leaves the engine's accelerometer test free to speak; an accelerometer one
    # does not (the engine would report the same cause again).
    assert not reports_accelerometer_tone(issues)
    shaken = simulate(dataclasses.replace(NOISE, vibration_accel_rms=0.3,
                                          vibration_frequency_hz=30.0))
    assert reports_accelerometer_tone(check_vibration(shaken))


def test_check_recording_validates_and_orders_errors_first(clean: Recording) -> None:
    """Input with a NaN raises DataError; errors come before warnings."""
    bad = clean.gyro.copy()
    bad[10, 1] = math.nan
    with pytest.raises(DataError, match='gyro: expected finite samples'):
        check_recording(dataclasses.replace(clean, gyro=bad))
    with pytest.raises(DataError, match='recording: expected a Recording'):
        check_recording('not a recording')  # type: ignore[arg-type]
    jumped = dataclasses.replace(clean, imu_stamp_ns=shifted(
        clean.imu_stamp_ns, 4000, 3_000_000_000))
    assert codes(check_recording(jumped)) == [('clock_jump', 'error'), ('stream_gap', 'warning')]


def test_raise_for_errors() -> None:
    """Errors raise one DataError joining them; warnings are returned."""
    warning = DataIssue('vibration', 'warning', 'shaky')
    assert raise_for_errors([warning]) == ['shaky']
    with pytest.raises(DataError, match='^first; second$'):
        raise_for_errors([DataIssue('a', 'error', 'first'), warning,
                          DataIssue('b', 'error', 'second')])
    with pytest.raises(ValueError, match='DataIssue.severity'):
        DataIssue('a', 'fatal', 'x')


def test_physically_impossible_values_are_errors(clean: Recording) -> None:
    """A corrupted accelerometer sample (1e286 m/s^2) and a 2e4 rad encoder reading."""
    accel = clean.accel.copy()
    accel[3245, 1] = 4e286
    issues = check_recording(dataclasses.replace(clean, accel=accel))
    assert codes(issues) == [('implausible_values', 'error')]
    assert issues[0].message.startswith('imu linear_acceleration: 1 samples beyond 1000 m/s^2 '
                                        '(first at sample 3245')
    positions = clean.joint_positions.copy()
    positions[7, 2] = 2e4
    issues = check_plausible_values(dataclasses.replace(clean, joint_positions=positions))
    assert codes(issues) == [('implausible_values', 'error')]
    assert 'joint_states positions: 1 samples beyond 10000 rad (first at sample 7' in \
        issues[0].message
    # The fastest clean arcs stay far inside the ranges.
    fast = dataclasses.replace(PROTOCOL, periods_s=(0.15, 0.2), rest_s=0.0, hold_s=0.0)
    assert check_plausible_values(simulate(NOISE, fast)) == []
