"""Gyro clipping that holds no exact value (core.identification.noisy_clipping)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from screw_calib.core.errors import DataError
from screw_calib.core.identification import identify_recording
from screw_calib.core.identification.checks import check_saturation
from screw_calib.core.identification.noisy_clipping import mask_runs, near_level_runs
from screw_calib.core.kinematics import tip_rms_error_mm
from screw_calib.core.recording import Recording
from screw_calib.core.sensors import first_order_lowpass
from screw_calib.core.simulation import ImuNoiseProfile

from test_data_checks import CONFIG, MODEL, PROTOCOL, simulate

#: Planted clip: full scale below the arcs' ~0.96 rad/s peaks, then the chip's low-pass after
#: the converter and white noise, so no two clipped samples are equal.
LIMIT = 0.8
CORNER_HZ = 15.0
NOISE_RAD_S = 0.004
#: Tip RMS [mm] with the planted clip: 9.5-9.9 mm with the clipped samples in the fit, 0.71-1.52
#: mm with them left out (seeds 0-4; 0.72 and 1.30 on seeds 0-1).
CLIPPED_TIP_MM = 1.6
#: Share of the samples beyond full scale inside the excluded intervals: 0.90-0.92 (seeds 0-4;
#: the low-pass rounds each clip's edges below the candidate band).
MIN_COVERED = 0.88
#: Excluded samples per sample beyond full scale: 0.95-0.99 (seeds 0-4).
MAX_EXCLUDED_RATIO = 1.1
MARK = 'without holding one value'


def planted(seed: int) -> tuple[Recording, np.ndarray]:
    """Return a seeded recording, gyro noisily clipped at ``LIMIT``, and the samples beyond."""
    clean = simulate(config=dataclasses.replace(CONFIG, seed=seed))
    rate = 1e9 / float(np.median(np.diff(clean.imu_stamp_ns)))
    gyro = first_order_lowpass(np.clip(clean.gyro, -LIMIT, LIMIT), CORNER_HZ, rate)
    gyro += np.random.default_rng(seed).normal(0.0, NOISE_RAD_S, gyro.shape)
    return dataclasses.replace(clean, gyro=gyro), (np.abs(clean.gyro) > LIMIT).any(axis=1)


def excluded_mask(result, recording: Recording) -> np.ndarray:
    """IMU samples inside the result's excluded intervals of clipped gyro samples."""
    t = (recording.imu_stamp_ns - result.start_stamp_ns) * 1e-9
    inside = np.zeros(t.size, dtype=bool)
    for interval in result.intervals:
        if interval.kind == 'excluded' and 'clipped' in interval.label:
            inside |= (t >= interval.start_s - 1e-9) & (t <= interval.end_s + 1e-9)
    return inside


def test_runs_near_a_level_are_found_per_sign() -> None:
    """Samples within 2 % of each sign's extreme in runs of 5 or more; short runs are not."""
    values = np.concatenate([np.zeros(5), np.full(6, 1.0) - 0.01 * np.arange(6) % 0.02,
                             np.zeros(5), np.full(3, -2.0), np.zeros(5)])
    usable = np.ones(values.size, dtype=bool)
    level, runs = near_level_runs(values, usable, float('nan'), 1)
    assert level == 1.0 and runs == [(5, 11)]
    assert near_level_runs(values, usable, float('nan'), -1) == (-2.0, [])
    assert mask_runs(np.array([True, False, True, True])) == [(0, 1), (2, 4)]


@pytest.mark.parametrize('seed', [0, 1])
def test_noisy_clipping_is_found_left_out_and_named(seed: int) -> None:
    """
    A clip the plateau check cannot see (no repeated value) is found per joint and left out.

    Each joint's gyro falls short of its encoder rate on the runs near the clip level; they
    become excluded intervals covering most samples beyond full scale (and few others), and
    the tip error drops from ~10 mm to about 1 mm.
    """
    recording, beyond = planted(seed)
    assert check_saturation(recording) == []
    result = identify_recording(recording)
    named = [text for text in result.warnings if MARK in text]
    for joint, axis in (('j1', 'z'), ('j2', 'y'), ('j3', 'x')):
        assert any(text.startswith(f'{joint}: gyro axis {axis} clipped near +0.8')
                   for text in named), named
        assert any(text.startswith(f'{joint}: gyro axis {axis} clipped near -0.8')
                   for text in named), named
    excluded = excluded_mask(result, recording)
    covered = float(np.mean(excluded[beyond]))
    assert covered >= MIN_COVERED
    assert excluded.sum() <= MAX_EXCLUDED_RATIO * beyond.sum()
    assert tip_rms_error_mm(result.model, MODEL) < CLIPPED_TIP_MM


def test_a_joint_left_with_too_little_is_refused_naming_the_clip() -> None:
    """Clipped at 0.3 rad/s, a joint keeps too little motion: refused naming the clipping."""
    clean = simulate()
    gyro = first_order_lowpass(np.clip(clean.gyro, -0.3, 0.3), CORNER_HZ, 250.0)
    gyro += np.random.default_rng(3).normal(0.0, NOISE_RAD_S, gyro.shape)
    with pytest.raises(DataError, match=r'IMU samples are clipped .* expected at least 25%'):
        identify_recording(dataclasses.replace(clean, gyro=gyro))


@pytest.mark.parametrize('noise, profile', [
    (ImuNoiseProfile.bmi088(1), 'minimum_jerk'),
    (ImuNoiseProfile.ideal(), 'minimum_jerk'),
    (ImuNoiseProfile.bmi088(1), 'trapezoid')])
def test_honest_peaks_and_cruises_are_not_clipping(noise: ImuNoiseProfile, profile: str) -> None:
    """Unclipped recordings, smooth peaks or flat trapezoid cruises: nothing is left out."""
    protocol = dataclasses.replace(PROTOCOL, profile=profile)
    result = identify_recording(simulate(noise, protocol))
    assert not any(MARK in text for text in result.warnings)
    assert not any(i.kind == 'excluded' and 'clipped' in i.label for i in result.intervals)
