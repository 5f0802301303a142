"""The engine's optional fit trace: the rows it fitted, measured and modelled (report figure 2)."""

import numpy as np

from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.kinematics import gravity_in_reference, ranger_mark1
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig


def test_fit_trace_is_kept_only_when_asked_and_the_model_explains_the_rows():
    model, base = ranger_mark1()
    recording = simulate_recording(
        model, gravity_in_reference(base),
        plan_calibration(model.home, ArcProtocol(repeats=3, periods_s=(1.0,))),
        ImuNoiseProfile.ideal(), SimulationConfig(imu_rate_hz=400.0, joint_rate_hz=100.0,
                                                  seed=1))
    plain = identify_recording(recording, IdentificationConfig())
    assert all(joint.fit_trace is None for joint in plain.joints)
    traced = identify_recording(recording, IdentificationConfig(fit_traces=True))
    for joint, reference in zip(traced.joints, plain.joints):
        np.testing.assert_array_equal(joint.gyro_bias, reference.gyro_bias)   # same fit
        trace = joint.fit_trace
        rows = trace.time_s.size
        assert rows > 100
        for values in (trace.gyro, trace.gyro_model, trace.accel, trace.accel_model):
            assert values.shape == (rows, 3)
        inside = np.zeros(rows, dtype=bool)
        for start, end in joint.windows:
            inside |= (trace.time_s >= start - 0.05) & (trace.time_s <= end + 0.05)
        assert inside.all(), f'{joint.name}: rows outside its windows'
        # Noise-free data: the model explains the rows to numerical precision, while the
        # signals themselves move by metres per second squared and tens of degrees per second.
        assert np.ptp(trace.accel, axis=0).max() > 1.0
        assert np.ptp(np.degrees(trace.gyro @ trace.body_axis)) > 20.0
        assert np.abs(trace.accel - trace.accel_model).max() < 2e-3
        assert np.abs(trace.gyro - trace.gyro_model).max() < 5e-4
        # Row times are the kernel centres: the filtered rate lines up with the raw one.
        raw_rate = (recording.gyro - joint.gyro_bias) @ trace.body_axis
        shifts = np.arange(-0.05, 0.0501, 0.0025)
        mismatch = [np.mean((np.interp(trace.time_s + shift, recording.imu_time, raw_rate)
                             - trace.gyro @ trace.body_axis) ** 2) for shift in shifts]
        assert abs(shifts[int(np.argmin(mismatch))]) <= 0.0051
