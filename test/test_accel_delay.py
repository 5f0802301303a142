"""Seeded round trips of the accelerometer delay against the gyro (core.identification)."""

from dataclasses import replace
import math

import numpy as np
import pytest

from screw_calib.core.errors import DataError, ModelError
from screw_calib.core.identification import (
    AccelDelay, IdentificationConfig, identify_recording, shift_accelerometer)
from screw_calib.core.kinematics import (
    aligned_tip_rms_error_mm, ArmModel, gravity_in_reference, ranger_mark1)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.recording import Recording
from screw_calib.core.sensors import first_order_lowpass
from screw_calib.core.simulation import sensor_profile, simulate_recording, SimulationConfig
from screw_calib.io.calibration_file import dumps_calibration, loads_calibration

#: Planted accelerometer filter: a first-order low-pass whose slow-signal delay is 4 ms
#: (bilinear with a pre-warped corner: delay ``1 / (2 rate tan(pi fc / rate))``).
RATE_HZ = 1000.0
PLANTED_DELAY_S = 4e-3
CORNER_HZ = RATE_HZ / math.pi * math.atan(1.0 / (2.0 * RATE_HZ * PLANTED_DELAY_S))


def _simulate(seed: int, accel_lowpass_hz: float) -> tuple[Recording, ArmModel]:
    model, base = ranger_mark1()
    imu = replace(sensor_profile('ideal', seed).imu, accel_lowpass_hz=accel_lowpass_hz)
    recording = simulate_recording(model, gravity_in_reference(base),
                                   plan_calibration(model.home, ArcProtocol()),
                                   config=SimulationConfig(imu_rate_hz=RATE_HZ, seed=seed),
                                   imu_errors=imu)
    return recording, model


@pytest.fixture(scope='module')
def planted():
    """Simulate a recording whose accelerometer filter lags the (unfiltered) gyro by 4 ms."""
    recording, model = _simulate(seed=1, accel_lowpass_hz=CORNER_HZ)
    return recording, model, identify_recording(recording)


def test_planted_delay_is_found_and_removed(planted):
    recording, model, result = planted
    imu = result.model.metadata['imu']
    assert imu['accel_delay_applied']
    error = imu['accel_delay_s'] - PLANTED_DELAY_S
    # Seeds 0-4 of this case: errors -0.03 to +0.03 ms, standard deviations 0.02-0.03 ms.
    assert abs(error) < 1e-4
    assert abs(error) < 4.0 * imu['accel_delay_std_s']
    plain = identify_recording(recording, IdentificationConfig(estimate_accel_delay=False))
    assert 'accel_delay_s' not in plain.model.metadata['imu']
    corrected_mm = aligned_tip_rms_error_mm(result.model, model)
    plain_mm = aligned_tip_rms_error_mm(plain.model, model)
    assert corrected_mm < 0.7 * plain_mm


def test_no_delay_is_not_applied():
    recording, _ = _simulate(seed=2, accel_lowpass_hz=0.0)
    imu = identify_recording(recording).model.metadata['imu']
    assert not imu['accel_delay_applied']
    assert abs(imu['accel_delay_s']) < 4.0 * imu['accel_delay_std_s']
    assert not any('accelerometer delay' in note for note in imu['unobservable'])


def test_too_few_joints_leave_it_unobservable_and_say_why(planted):
    recording, _, _ = planted
    config = IdentificationConfig(joint_order=recording.joint_names[3:], discover_order=False)
    imu = identify_recording(recording, config).model.metadata['imu']
    assert not imu['accel_delay_applied'] and imu['accel_delay_s'] is None
    notes = [note for note in imu['unobservable'] if 'accelerometer delay' in note]
    assert len(notes) == 1 and '4 or more joints' in notes[0] and '(3 here)' in notes[0]


def test_correction_inverts_a_first_order_filter():
    """Smooth motion and acceleration steps through the 4 ms filter, corrected, then compared."""
    t = np.arange(4000) / RATE_HZ
    truth = np.stack([np.sin(2 * math.pi * 2.0 * t), np.sign(np.sin(2 * math.pi * 0.5 * t)),
                      np.cos(2 * math.pi * 3.0 * t)], axis=1)
    filtered = first_order_lowpass(truth, CORNER_HZ, RATE_HZ)
    stamps = (t * 1e9).astype(np.int64)
    recording = Recording(imu_stamp_ns=stamps, gyro=np.zeros_like(truth), accel=filtered,
                          joint_stamp_ns=stamps, joint_names=('j',),
                          joint_positions=np.zeros((t.size, 1)))
    corrected = shift_accelerometer(recording, PLANTED_DELAY_S).accel
    settled = t > 0.1
    for column in (0, 2):
        before = np.abs(filtered[settled, column] - truth[settled, column]).max()
        after = np.abs(corrected[settled, column] - truth[settled, column]).max()
        assert after < 0.1 * before
    # After each step the filter's exponential tail: a time shift leaves e^-1 of it, the
    # inverse (its derivative a central difference over +-delay) half of that.
    since_step = np.mod(t, 1.0)
    tail = settled & (since_step > 2 * PLANTED_DELAY_S) & (since_step < 8 * PLANTED_DELAY_S)
    shifted = np.interp(t + PLANTED_DELAY_S, t, filtered[:, 1])
    after = np.abs(corrected[tail, 1] - truth[tail, 1]).max()
    assert after < 0.7 * np.abs(shifted[tail] - truth[tail, 1]).max()


def test_delay_round_trips_through_the_calibration_file(planted):
    _, _, result = planted
    text = dumps_calibration(result.model)
    section = loads_calibration(text).metadata['imu']
    delay = AccelDelay.from_dict(section)
    assert delay.applied
    assert delay.delay_s == result.model.metadata['imu']['accel_delay_s']
    assert delay.delay_std_s == result.model.metadata['imu']['accel_delay_std_s']
    assert AccelDelay.from_dict({}) == AccelDelay()


def test_bad_delay_entries_are_named(planted):
    _, _, result = planted
    section = dict(result.model.metadata['imu'], accel_delay_applied='yes')
    with pytest.raises(ModelError, match='accel_delay_applied'):
        loads_calibration(dumps_calibration(replace(
            result.model, metadata=dict(result.model.metadata, imu=section))))
    with pytest.raises(DataError, match='accel_delay_s'):
        AccelDelay.from_dict({'accel_delay_s': None, 'accel_delay_applied': True})
