"""The report's advice for the stamp and residual warnings the engine gives."""

import numpy as np

from screw_calib.core.identification import receipt_stamps
from screw_calib.report import advice_for
from screw_calib.report.advice import FALLBACK


def test_a_queue_flush_gets_the_stamp_advice_not_the_general_hint() -> None:
    """The warning ``on_sample_clock`` gives for a flushed queue asks for sample-time stamps."""
    period = 0.01
    taken = np.arange(2000) * period
    stamps = np.where(taken < 3.0, 3.0 + np.arange(taken.size) * 2.5e-3, taken)
    stamps = np.maximum.accumulate(stamps - 1e-6 * np.arange(taken.size)) \
        + 1e-6 * np.arange(taken.size)
    correction = receipt_stamps.correct_receipt_stamps(stamps)
    assert correction is not None
    advice = advice_for(correction.describe())
    assert advice != FALLBACK
    assert 'sampling time' in advice


def test_jittered_stamps_keep_the_transport_advice() -> None:
    """The resampling warning is not taken for a queue (its advice is the driver rate)."""
    advice = advice_for('IMU stamps irregular (12 of 9000 intervals off the median 4.000 ms, '
                        'largest 9.10 ms): resampled on a uniform grid')
    assert 'driver rate' in advice
    assert 'sampling time' not in advice


def test_a_gyro_residual_gets_the_timing_advice_and_an_accelerometer_one_the_mount() -> None:
    """A gyro that does not follow the encoder points at clocks and rates, not at the mount."""
    gyro = advice_for('j1: gyro residual 0.03336 rad/s is 4.5 x the rest noise: the IMU turns '
                      'in a way the encoder does not explain')
    accel = advice_for('j1: accelerometer residual 1.539 m/s^2 is 33.1 x the rest noise: '
                       'non-rigid IMU mount, vibration or unmodelled motion')
    assert 'at sampling on one clock' in gyro and 'Tighten the IMU mount' not in gyro
    assert 'Tighten the IMU mount' in accel
