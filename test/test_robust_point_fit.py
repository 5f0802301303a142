"""The point fit's robust row weights and the gyro scale taken from the encoder angles."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.identification.fit import ROBUST_ROW_LIMIT, robust_row_weights
from screw_calib.core.kinematics import gravity_in_reference, point_errors_mm, ranger_mark1
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig

SHORT = ArcProtocol(repeats=2, periods_s=(1.0, 2.0), settle_s=0.5, rest_s=0.3)
#: Without the IMU matrices, which would take a gyro scale common to every joint themselves.
PLAIN = IdentificationConfig(estimate_sensor_terms=False)
#: Planted gyro scale: a consumer gyro off by 5 % shrinks every lever arm by 1 / 0.95^2.
GYRO_SCALE = 0.95


@pytest.fixture(scope='module')
def ranger_recording():
    """Ranger Mark I, BMI088 noise (seed 3), gravity; with its model."""
    model, base_to_reference = ranger_mark1()
    recording = simulate_recording(model, gravity_in_reference(base_to_reference),
                                   plan_calibration(model.home, SHORT),
                                   ImuNoiseProfile.bmi088(3), SimulationConfig(seed=3))
    return model, recording


def test_huber_weights_leave_noise_and_cap_outliers() -> None:
    """Rows within the limit keep weight 1; beyond it the weight falls as limit / |r|."""
    rng = np.random.default_rng(0)
    residual = rng.normal(size=(2000, 3))
    weights = robust_row_weights(residual)
    assert np.all(weights == 1.0)
    residual[5] = [1e3, 0.0, 0.0]
    weights = robust_row_weights(residual)
    limit = ROBUST_ROW_LIMIT * float(np.median(np.linalg.norm(residual, axis=1)))
    assert weights[5] == pytest.approx(limit / 1e3)
    assert np.count_nonzero(weights < 1.0) == 1
    assert np.all(robust_row_weights(residual, floor=2e3) == 1.0)


def test_a_planted_gyro_scale_is_found_from_the_encoder_angles(ranger_recording) -> None:
    """
    A gyro reading 0.95 rad per radian: found per joint, and the lever arms stay right.

    Taken as it is, the gyro rate shrinks each lever arm by 1 / 0.95^2 (tens of mm on the
    Ranger); the recording without a scale error keeps 1 exactly.
    """
    model, recording = ranger_recording
    scaled = dataclasses.replace(recording, gyro=GYRO_SCALE * recording.gyro)
    result = identify_recording(scaled, PLAIN)
    for diag in result.joints:
        assert diag.gyro_scale == pytest.approx(GYRO_SCALE, abs=2e-3)
    assert np.all(point_errors_mm(result.model, model) < 2.0), point_errors_mm(result.model, model)
    assert any('0.95' in text and 'per encoder radian' in text for text in result.warnings)
    plain = identify_recording(recording, PLAIN)
    assert all(diag.gyro_scale == 1.0 for diag in plain.joints)
