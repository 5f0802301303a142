"""The point fit's robust row weights and the gyro scale taken from the encoder angles."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from screw_calib.core.description import model_from_dict, model_to_dict
from screw_calib.core.identification import (
    assess_accuracy, IdentificationConfig, identify_recording)
from screw_calib.core.identification import fit as fit_module
from screw_calib.core.identification import receipt_stamps as receipt_module
from screw_calib.core.identification.row_weights import ROBUST_ROW_LIMIT, robust_row_weights
from screw_calib.core.kinematics import (
    align_lines, aligned_tip_rms_error_mm, gravity_in_reference, point_errors_mm, ranger_mark1)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig
from screw_calib.io.abb_imu_dataset import (
    dataset_files, JOINT_NAMES, load_dataset_file, locate_dataset, phase_turn)

SHORT = ArcProtocol(repeats=2, periods_s=(1.0, 2.0), settle_s=0.5, rest_s=0.3)
#: Without the IMU matrices, which would take a gyro scale common to every joint themselves.
PLAIN = IdentificationConfig(estimate_sensor_terms=False)
#: Planted gyro scale: a consumer gyro off by 5 % lengthens every lever arm by about 1 / 0.95.
GYRO_SCALE = 0.95
#: Planted bursts: a 10 ms half-sine knock of 20 m/s^2 along each joint's tangent, signed as
#: the joint's acceleration, at every 5th start or stop of its motion (4 per joint).
BURST_M_S2 = 20.0
BURST_S = 0.01
BURST_EVERY = 5
#: Point errors [mm] with the bursts, seeds 0-4: 18.3-20.5 plain, 1.8-4.8 with Huber weights
#: alone, 0.1-2.2 with the far rows rejected (0.1-0.9 without bursts).
BURST_PLAIN_MIN_MM = 15.0
BURST_WEIGHTED_MM = 3.0


@pytest.fixture(scope='module')
def ranger_recording():
    """Ranger Mark I, BMI088 noise (seed 3), gravity; with its model."""
    model, base_to_reference = ranger_mark1()
    recording = simulate_recording(model, gravity_in_reference(base_to_reference),
                                   plan_calibration(model.home, SHORT),
                                   ImuNoiseProfile.bmi088(3), SimulationConfig(seed=3))
    return model, recording


def test_row_weights_leave_noise_cap_outliers_and_reject_far_ones() -> None:
    """Within the limit weight 1; beyond it limit / |r|; beyond twice the limit 0."""
    rng = np.random.default_rng(0)
    residual = rng.normal(size=(2000, 3))
    weights = robust_row_weights(residual)
    assert np.all(weights == 1.0)
    limit = ROBUST_ROW_LIMIT * float(np.median(np.linalg.norm(residual, axis=1)))
    residual[5] = [1.5 * limit, 0.0, 0.0]
    residual[6] = [0.0, 0.0, -1e3]
    weights = robust_row_weights(residual)
    assert weights[5] == pytest.approx(1.0 / 1.5, rel=1e-3)
    assert weights[6] == 0.0
    assert np.count_nonzero(weights < 1.0) == 2
    assert np.all(robust_row_weights(residual, floor=2e3) == 1.0)
    residual[7] = np.nan
    weights = robust_row_weights(residual)
    assert weights[7] == 0.0 and np.count_nonzero(weights < 1.0) == 3
    assert robust_row_weights(np.zeros((0, 3))).shape == (0,)


def with_bursts(recording, model):
    """Return the recording with knocks planted at the starts and stops of each joint's arcs."""
    t = recording.imu_stamp_ns * 1e-9
    joint_t = recording.joint_stamp_ns * 1e-9
    accel = recording.accel.copy()
    half = int(round(0.125 / float(np.median(np.diff(t)))))
    for j, joint in enumerate(model.joints):
        q = np.interp(t, joint_t, recording.joint_positions[:, j])
        fast = (np.abs(np.gradient(q, t)) > 0.05).astype(float)
        # Moving: within 0.125 s of a fast sample, so the turns of an arc are no edges.
        moving = np.convolve(fast, np.ones(2 * half + 1), mode='same') > 0.0
        tangent = np.cross(joint.axis, -joint.point)
        tangent /= np.linalg.norm(tangent)
        for edge in np.flatnonzero(np.diff(moving.astype(int)))[::BURST_EVERY]:
            start = bool(moving[edge + 1])
            centre = edge + half if start else edge - half
            direction = np.sign(q[min(centre + 50, t.size - 1)] - q[max(centre - 50, 0)])
            sign = direction if start else -direction
            inside = (t >= t[centre]) & (t < t[centre] + BURST_S)
            phase = (t[inside] - t[centre]) / BURST_S
            accel[inside] += BURST_M_S2 * sign * np.sin(np.pi * phase)[:, None] * tangent
    return dataclasses.replace(recording, accel=accel)


def test_knocks_at_the_ramps_do_not_move_the_points(ranger_recording, monkeypatch) -> None:
    """
    A few large bursts at the arcs' starts and stops: the plain solve follows them, not this.

    The weighted fit down-weights their rows (and warns: more than 5 % of a joint's rows);
    with the reweighting off (one plain solve) every point is 15 mm or more off.
    """
    model, recording = ranger_recording
    knocked = with_bursts(recording, model)
    result = identify_recording(knocked, PLAIN)
    errors = point_errors_mm(result.model, model)
    assert np.all(errors < BURST_WEIGHTED_MM), errors
    assert all(d.downweighted_rows > 0 for d in result.joints)
    assert any('down-weighted in the point fit' in text for text in result.warnings)
    monkeypatch.setattr(fit_module, 'ROBUST_ITERATIONS', 0)
    plain = point_errors_mm(identify_recording(knocked, PLAIN).model, model)
    assert np.all(plain > BURST_PLAIN_MIN_MM), plain


def test_knocks_set_aside_count_neither_as_noise_nor_as_sag(ranger_recording) -> None:
    """
    The point covariance and the sag fit rest on the rows the weighted solve kept.

    Counted at their full size the knocks made every point 1-sigma 12 mm (the points are
    0.1-2.2 mm off), posed as link sag on two joints and took ``tip_rms_mm`` to 9 times the
    truth. Here the 1-sigma stays under 1.5 mm (0.5-1.0 mm; 0.4-0.5 without the knocks), no
    joint warns of sag and the estimate is 1.01 times the truth (0.5-2 allowed).
    """
    model, recording = ranger_recording
    knocked = with_bursts(recording, model)
    result = identify_recording(knocked, PLAIN)
    point_std_mm = [1e3 * np.sqrt(np.trace(d.point_covariance)) for d in result.joints]
    assert max(point_std_mm) < 1.5, point_std_mm
    assert not any('link sag' in text for text in result.warnings), result.warnings
    estimate = assess_accuracy(result, knocked, PLAIN)[1].tip_rms_mm
    ratio = estimate / aligned_tip_rms_error_mm(result.model, model)
    assert 0.5 <= ratio <= 2.0, ratio


def test_a_planted_gyro_scale_is_found_from_the_encoder_angles(ranger_recording) -> None:
    """
    A gyro reading 0.95 rad per radian: found per joint, and the lever arms stay right.

    Taken as it is, the gyro rate lengthens each lever arm by about 1 / 0.95 (tens of mm on
    the Ranger); the recording without a scale error keeps 1 exactly.
    """
    model, recording = ranger_recording
    scaled = dataclasses.replace(recording, gyro=GYRO_SCALE * recording.gyro)
    result = identify_recording(scaled, PLAIN)
    for diag in result.joints:
        assert diag.gyro_scale == pytest.approx(GYRO_SCALE, abs=2e-3)
    assert np.all(point_errors_mm(result.model, model) < 2.0), point_errors_mm(result.model, model)
    assert any('0.95' in text and 'per encoder radian' in text for text in result.warnings)
    # The calibration file carries the scale each lever arm was fitted with.
    stored = model_from_dict(model_to_dict(result.model))
    for joint, diag in zip(stored.joints, result.joints):
        assert joint.quality.gyro_scale == pytest.approx(diag.gyro_scale, abs=1e-12)
    plain = identify_recording(recording, PLAIN)
    assert all(diag.gyro_scale == 1.0 for diag in plain.joints)
    assert all(joint.quality.gyro_scale == 1.0 for joint in plain.model.joints)


# ----------------------------------------------------------------------------- real recordings

DATASET = locate_dataset(Path(__file__))
needs_dataset = pytest.mark.skipif(
    DATASET is None, reason='shared/real/abb_imu_dataset not found beside the repository or its '
                            'parents (a clone outside the workspace): real-data tests skipped')
#: The LSM9DS0's gyro reads 0.86-0.91 rad per robot radian (``phase_turn``, the robot's own
#: travel); the angle scale the engine uses comes within 0.0044 of it, the rate regression's
#: within 0.041.
PHASE_TURN_TOLERANCE = 0.01
#: Worst line of the 150 mm/s MPU6050 after the best rigid motion [mm]: 81.5 with a plain
#: solve, 33.0 with Huber weights alone, 7.5 with the far rows rejected.
KNOCKED_LINE_MM = 12.0
#: Its worst line on the sample clock (3.9 mm).
RESTAMPED_LINE_MM = 5.0
KNOCKED_PLAIN_MM = 50.0


def real_line_errors_mm(path: Path) -> np.ndarray:
    """Identify one real recording; its line errors after the best rigid motion [mm]."""
    converted = load_dataset_file(path)
    model = identify_recording(converted.recording).model
    order = [model.names.index(name) for name in JOINT_NAMES]
    aligned = align_lines(np.array([model.joints[i].axis for i in order]),
                          np.array([model.joints[i].point for i in order]),
                          converted.truth.axes, converted.truth.points)
    return aligned.line_errors_mm


@needs_dataset
def test_the_real_lsm9ds0_gyro_scale_matches_the_robots_travel() -> None:
    """On the LSM9DS0 recordings the gyro scale used is the robot's, joint by joint."""
    for path in dataset_files(DATASET):
        if path.stem != 'LSM9DS0':
            continue
        converted = load_dataset_file(path)
        result = identify_recording(converted.recording)
        used = 0
        for diag in result.joints:
            turn = phase_turn(converted.recording, JOINT_NAMES.index(diag.name))
            if diag.gyro_scale != 1.0:
                used += 1
                assert diag.gyro_scale == pytest.approx(turn.gyro_per_robot_radian,
                                                        abs=PHASE_TURN_TOLERANCE), path
        assert used >= 2, path


@needs_dataset
def test_the_real_knocked_recording_keeps_its_lines(monkeypatch) -> None:
    """
    The 150 mm/s MPU6050 recording on its stamps as received: lines within 12 mm, plain beyond 50.

    Its first arcs arrive compressed in time (a queue flushing): bursts the rigid-body model
    does not explain. Under 5 % of its rows are down-weighted, but a plain solve would move the
    y point about 150 mm: the warning says so. On the sample clock the bursts are gone.
    """
    path = next(p for p in dataset_files(DATASET)
                if p.parent.name == 'eV50p' and p.stem.startswith('MPU6050'))

    def moved_warnings() -> list[str]:
        warnings = identify_recording(load_dataset_file(path).recording).warnings
        return [w for w in warnings if 'down-weighted in the point fit' in w]

    assert real_line_errors_mm(path).max() < RESTAMPED_LINE_MM
    assert moved_warnings() == []
    monkeypatch.setattr(receipt_module, 'BURST_STEPS', 10 ** 9)
    assert real_line_errors_mm(path).max() < KNOCKED_LINE_MM
    moved = moved_warnings()
    assert len(moved) == 1 and moved[0].startswith('rot_y:'), moved
    assert float(moved[0].split('would move ')[1].split(' mm')[0]) > KNOCKED_PLAIN_MM
    monkeypatch.setattr(fit_module, 'ROBUST_ITERATIONS', 0)
    assert real_line_errors_mm(path).max() > KNOCKED_PLAIN_MM
