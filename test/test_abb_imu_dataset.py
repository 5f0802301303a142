"""The abb_imu_dataset converter against the facts its README states about the recordings."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
import re

import numpy as np
import pytest
from scipy.io import loadmat

from screw_calib.commands.identify import main
from screw_calib.core.constants import STANDARD_GRAVITY
from screw_calib.core.errors import DataError, ExitCode
from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.identification.noisy_clipping import near_level_runs
from screw_calib.core.identification.receipt_stamps import (
    BACKLOG_PERIODS, correct_receipt_stamps)
from screw_calib.core.kinematics import align_lines, rotation_about_axis
from screw_calib.core.recording import Recording
from screw_calib.io.abb_imu_dataset import (
    BASE_AXES, dataset_files, fit_rotation_centre, joint_angles, JOINT_NAMES,
    load_dataset_file, locate_dataset, phase_turn, rotations_from_quaternions, VARIABLES,
    write_dataset_bag)
from screw_calib.io.bag_reader import read_recording
from screw_calib.io.calibration_file import read_calibration

DATASET = locate_dataset(Path(__file__))
needs_dataset = pytest.mark.skipif(
    DATASET is None, reason='shared/real/abb_imu_dataset not found beside the repository or its '
                            'parents (a clone outside the workspace): real-data tests skipped')
DEG = np.pi / 180.0


@pytest.fixture(scope='module')
def files() -> list[Path]:
    return dataset_files(DATASET)


@pytest.fixture(scope='module')
def converted(files: list[Path]) -> dict:
    return {path: load_dataset_file(path) for path in files}


def test_quaternion_to_matrix_matches_the_axis_angle_form() -> None:
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    angle = 0.7
    q = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
    assert np.allclose(rotations_from_quaternions(q[None])[0], rotation_about_axis(axis, angle),
                       atol=1e-12)


def test_joint_angles_unwrap_a_half_turn_past_pi_and_flag_two_axis_rotations() -> None:
    angles = np.radians(np.arange(0.0, 200.0, 10.0))
    rotations = np.stack([rotation_about_axis(BASE_AXES[1], a) for a in angles])
    # A sample half way between q and -q: a rotation about x and z at once.
    mixed = rotation_about_axis(BASE_AXES[2], 0.3) @ rotation_about_axis(BASE_AXES[1], 0.3)
    rotations = np.concatenate([rotations, mixed[None]])
    out, glitch = joint_angles(rotations)
    assert glitch.tolist() == [False] * angles.size + [True]
    assert np.allclose(out[:-1, 1], angles, atol=1e-9)
    assert np.allclose(out[:-1, [0, 2]], 0.0, atol=1e-9)
    assert np.isnan(out[-1]).all()


def test_rotation_centre_fit_recovers_a_known_centre() -> None:
    centre = np.array([0.8, -0.1, 1.4])
    start = centre + np.array([0.3, 0.05, -0.2])
    rotations = np.stack([rotation_about_axis(BASE_AXES[0], a) for a in np.linspace(0, 2, 9)])
    positions = centre + np.einsum('kij,j->ki', rotations, start - centre)
    fitted, residuals = fit_rotation_centre(rotations, positions)
    # Along the axis (y) the centre is not observable: the fit returns the minimum-norm one.
    assert np.allclose(fitted[[0, 2]], centre[[0, 2]], atol=1e-12)
    assert np.abs(residuals).max() < 1e-12


def test_locate_dataset_finds_shared_beside_the_repository_and_only_there(tmp_path: Path) -> None:
    start = tmp_path / 'workspace' / 'repo' / 'test' / 'x.py'
    # Without shared/ inside tmp_path, only a folder above tmp_path itself could be found.
    found = locate_dataset(start)
    assert found is None or tmp_path not in found.parents
    beside = tmp_path / 'workspace' / 'shared' / 'real' / 'abb_imu_dataset'
    beside.mkdir(parents=True)
    assert locate_dataset(start) == beside
    (tmp_path / 'workspace' / 'repo' / 'shared').mkdir(parents=True)  # no dataset in it
    assert locate_dataset(start) == beside
    with pytest.raises(DataError, match='root'):
        dataset_files(tmp_path)


@needs_dataset
def test_eight_recordings_convert_with_three_virtual_joints(converted: dict) -> None:
    assert len(converted) == 8
    for item in converted.values():
        recording = item.recording
        recording.validate()
        assert recording.joint_names == JOINT_NAMES
        # The robot's own reports, about 13 Hz on the host clock.
        interval = np.median(np.diff(recording.joint_stamp_ns)) * 1e-9
        assert 0.05 < interval < 0.1, item.label
        assert item.glitch_reports == 0


@needs_dataset
def test_only_the_conjugate_quaternion_gives_a_rotation_about_a_fixed_centre(
        files: list[Path]) -> None:
    from scipy.io import loadmat

    for path in files:
        data = loadmat(path, variable_names=VARIABLES)
        tokens = np.asarray(data['TokenPosition']).ravel().astype(int) - 1
        tokens = tokens[tokens < data['MATLABtime'].size]
        positions = 1e-3 * data['ABBposition'][:, tokens].T
        stored = rotations_from_quaternions(data['ABBquaternion'][:, tokens].T)
        rms = {}
        for label, tool in (('as stored', stored), ('conjugate', stored.transpose(0, 2, 1))):
            relative = tool @ tool[0].T
            _, residuals = fit_rotation_centre(relative, positions)
            rms[label] = 1e3 * np.sqrt(np.mean(np.sum(residuals ** 2, axis=1)))
        # The README: about 0.15 mm with the conjugate; the stored one is no fixed-centre motion.
        assert rms['conjugate'] < 0.5, path
        assert rms['as stored'] > 20.0, path


@needs_dataset
def test_truth_axes_meet_in_one_point_285_mm_from_the_tool_for_y_and_x(converted: dict) -> None:
    for item in converted.values():
        truth = item.truth
        assert np.allclose(truth.axes @ truth.axes.T, np.eye(3))
        assert (truth.fit_residual_mm < 0.5).all(), item.label
        # Each phase's line passes within 1 mm of the common centre.
        assert np.linalg.norm(truth.points - truth.centre, axis=1).max() < 1e-3, item.label
        offset = truth.tool_start - truth.centre
        distance = np.linalg.norm(offset - (offset @ truth.axes.T)[:, None] * truth.axes,
                                  axis=1)
        assert abs(distance[0] - 0.285) < 0.01 and abs(distance[2] - 0.285) < 0.01, item.label
        assert distance[1] < 0.005, item.label


@needs_dataset
def test_joint_angles_cover_the_three_phases_of_path_1(converted: dict) -> None:
    for item in converted.values():
        q = item.recording.joint_positions / DEG
        assert -155 < q[:, 0].min() < -145 and q[:, 0].max() < 2, item.label
        assert 175 < np.abs(q[:, 1]).max() < 185, item.label
        assert 130 < q[:, 2].max() < 140 and -140 < q[:, 2].min() < -130, item.label
        # One joint at a time: at every report at most one is away from zero.
        assert (np.sum(np.abs(q) > 1.0, axis=1) <= 1).all(), item.label
        # The phases come in the order y, z, x.
        first_move = [np.flatnonzero(np.abs(q[:, j]) > 5)[0] for j in range(3)]
        assert first_move == sorted(first_move), item.label


@needs_dataset
def test_imu_is_in_si_units(converted: dict) -> None:
    for item in converted.values():
        recording = item.recording
        rate = np.linalg.norm(recording.gyro, axis=1)
        rest = rate < 1.5 * DEG
        magnitude = np.median(np.linalg.norm(recording.accel[rest], axis=1))
        # The README: 0.99-1.01 g at rest.
        assert abs(magnitude / STANDARD_GRAVITY - 1.0) < 0.012, item.label
        # Gyro against the robot: the angle turned in the y phase (300 deg there and back).
        t = recording.imu_time
        joints = (recording.joint_stamp_ns - recording.imu_stamp_ns[0]) * 1e-9
        moving = np.flatnonzero(np.abs(recording.joint_positions[:, 0]) > 2 * DEG)
        window = (t > joints[moving[0] - 1]) & (t < joints[moving[-1] + 1])
        turned = np.trapezoid(rate[window], t[window])
        assert 0.75 < turned / (300 * DEG) < 1.1, item.label


@needs_dataset
def test_gyro_axes_of_the_three_phases_are_not_quite_orthogonal(converted: dict) -> None:
    for item in converted.values():
        recording = item.recording
        joints = (recording.joint_stamp_ns - recording.imu_stamp_ns[0]) * 1e-9
        axes = []
        for column in range(3):
            q = recording.joint_positions[:, column]
            direction = np.sign(np.interp(recording.imu_time, joints, np.gradient(q, joints)))
            moving = np.linalg.norm(recording.gyro, axis=1) > 10 * DEG
            moving &= np.abs(np.interp(recording.imu_time, joints, q)) > 5 * DEG
            vectors = recording.gyro[moving] * direction[moving, None]
            axes.append(np.mean(vectors / np.linalg.norm(vectors, axis=1)[:, None], axis=0))
        axes = np.array(axes) / np.linalg.norm(axes, axis=1)[:, None]
        angles = np.degrees(np.arccos(np.abs(axes @ axes.T)[np.triu_indices(3, 1)]))
        # The README: 86.5-89.9 deg instead of 90.
        assert (angles > 85.5).all() and (angles < 90.0).all(), (item.label, angles)


@needs_dataset
def test_clean_leaves_out_the_nan_row_and_the_stamp_that_goes_back(files: list[Path]) -> None:
    fast = [path for path in files if path.parent.name == 'V_800']
    for path in fast:
        cleaned = load_dataset_file(path)
        raw = load_dataset_file(path, clean=False)
        assert cleaned.nonfinite_rows.size == 1 and cleaned.nonincreasing_rows.size == 1
        assert raw.recording.imu_stamp_ns.size == cleaned.recording.imu_stamp_ns.size + 1
        with pytest.raises(DataError):
            raw.recording.validate()
        cleaned.recording.validate()
        assert np.array_equal(raw.recording.joint_positions, cleaned.recording.joint_positions)


@needs_dataset
def test_identify_runs_on_a_converted_bag(files: list[Path], tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    source = next(path for path in files if path.parent.name == 'V_800')
    bag = tmp_path / 'real_bag'
    converted = write_dataset_bag(source, bag)
    read = read_recording(bag)
    assert np.array_equal(read.imu_stamp_ns, converted.recording.imu_stamp_ns)
    assert np.allclose(read.gyro, converted.recording.gyro)
    assert np.allclose(read.joint_positions, converted.recording.joint_positions)
    output = tmp_path / 'calibration.yaml'
    code = main(['identify', str(bag), '-o', str(output), '--quiet'])
    capsys.readouterr()
    assert code == ExitCode.OK
    assert read_calibration(output).names == JOINT_NAMES


@needs_dataset
@pytest.mark.parametrize('method', ['screw', 'thesis'])
def test_both_methods_calibrate_every_recording_also_as_recorded(files: list[Path],
                                                                 method: str) -> None:
    """
    Every recording, cleaned and raw (NaN row and stamp going back kept): a calibration.

    The engine leaves the raw faults out itself, with a warning naming them, so the raw and
    the cleaned conversion give the same screws.
    """
    config = IdentificationConfig(method=method)
    for path in files:
        cleaned = load_dataset_file(path)
        raw = load_dataset_file(path, clean=False)
        from_cleaned = identify_recording(cleaned.recording, config)
        from_raw = identify_recording(raw.recording, config)
        assert from_raw.model.names == JOINT_NAMES, path
        for a, b in zip(from_raw.model.joints, from_cleaned.model.joints):
            assert np.allclose(a.axis, b.axis, atol=1e-9) and np.allclose(a.point, b.point,
                                                                          atol=1e-9), path
        left_out = [text for text in from_raw.warnings if 'NaN/Inf' in text]
        assert len(left_out) == raw.nonfinite_rows.size, (path, from_raw.warnings)
        for row in raw.nonfinite_rows:
            assert f'(first at message {row}): left out' in left_out[0]


@needs_dataset
def test_identify_runs_on_a_raw_converted_bag(files: list[Path], tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    """The bag reader leaves the NaN row (stamped 0) out with a warning; exit 0."""
    source = next(path for path in files if path.parent.name == 'V_800')
    bag = tmp_path / 'raw_bag'
    converted = write_dataset_bag(source, bag, clean=False)
    output = tmp_path / 'calibration.yaml'
    code = main(['identify', str(bag), '-o', str(output), '--quiet'])
    err = capsys.readouterr().err
    assert code == ExitCode.OK, err
    count = converted.recording.imu_stamp_ns.size
    assert f'/imu/data_raw: 1 of {count} messages have NaN/Inf' in err
    assert read_calibration(output).names == JOINT_NAMES


def test_phase_turn_reads_the_gyro_scale_and_the_angle_a_clip_cuts() -> None:
    """A z half-turn and back (trapezoid, 8 rad/s cruise) read by a gyro of scale 0.9."""
    t = np.arange(0.0, 4.0, 0.01)
    ramp = np.clip(np.minimum(t - 1.0, 1.5 - t) / 0.1, 0.0, 1.0)
    rate = 8.0 * (ramp - np.clip(np.minimum(t - 2.2, 2.7 - t) / 0.1, 0.0, 1.0))
    angle = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * 0.01)])
    gyro = np.zeros((t.size, 3))
    gyro[:, 2] = 0.9 * rate
    stamps = (t * 1e9).astype(np.int64)
    robot = np.zeros((t.size, 3))
    robot[:, 1] = angle

    def recording(z: np.ndarray) -> Recording:
        return Recording(stamps, np.column_stack([gyro[:, :2], z]), np.zeros((t.size, 3)),
                         stamps, JOINT_NAMES, robot)
    turn = phase_turn(recording(gyro[:, 2]), 1)
    assert turn.gyro_per_robot_radian == pytest.approx(0.9, rel=1e-3)
    assert turn.peak_rad_s == pytest.approx(7.2)
    # 0.3 s at the peak each way: 31 samples (the 0.1 s ramps hold none within 1 %).
    assert turn.flat_top_samples == 2 * 31
    clipped = phase_turn(recording(np.clip(gyro[:, 2], -6.0, 6.0)), 1)
    # Each 3.2 rad turn loses a trapezoid 1.2 rad/s high, 0.3 s at the top, 1/3 s at the clip.
    lost = 1.2 * (0.3 + 1.0 / 3.0) / 2.0
    assert clipped.gyro_per_robot_radian == pytest.approx((0.9 * 3.2 - lost) / 3.2, abs=2e-3)


@needs_dataset
def test_the_fast_z_flat_tops_are_the_robots_cruise_not_a_clip(files: list[Path]) -> None:
    """
    At 800 mm/s the gyros hold 7.1-7.9 rad/s near their extremes, yet nothing was clipped.

    Each sensor's gyro turns as far per robot radian over the fast z phase as over the slow
    one, whose 1.7 rad/s peak no sensor clips (within 0.5 %; the LSM9DS0 reads 0.91 at both
    speeds: its scale): a clip would cut the angle of each flat top. So the engine leaves
    nothing out and warns of no clipping, though the flat tops are runs near the extremes.
    """
    slow_files = {path.stem: path for path in files if path.parent.name == 'eV50p'}
    for path in files:
        if path.parent.name != 'V_800':
            continue
        recording = load_dataset_file(path).recording
        fast = phase_turn(recording, 1)
        slow = phase_turn(load_dataset_file(slow_files[path.stem]).recording, 1)
        assert fast.peak_rad_s > 7.0 and slow.peak_rad_s < 1.8, path
        assert abs(fast.gyro_per_robot_radian / slow.gyro_per_robot_radian - 1.0) < 0.005, path
        level, runs = near_level_runs(recording.gyro[:, 2], np.ones(len(recording.gyro), bool),
                                      float('nan'), 1)
        assert level > 7.0 and runs, path
        result = identify_recording(recording)
        assert not any('clipped' in text or 'saturates' in text for text in result.warnings)
        assert not any(i.kind == 'excluded' and 'clipped' in i.label for i in result.intervals)


@needs_dataset
def test_a_noisy_real_clip_the_encoder_cannot_confirm_is_named_beside_the_scale(
        files: list[Path]) -> None:
    """
    The fast z half-turns clipped at 5 rad/s plus 0.02 rad/s noise (no exact plateau).

    The 13 Hz robot reports and 0.2 s ramps leave no unclipped motion at speed to compare the
    flat tops with, so the clip is not confirmed: the encoder-scale error names it beside.
    """
    for path in files:
        if path.parent.name != 'V_800':
            continue
        recording = load_dataset_file(path).recording
        gyro = recording.gyro.copy()
        noise = np.random.default_rng(0).normal(0.0, 0.02, gyro.shape[0])
        gyro[:, 2] = np.clip(gyro[:, 2], -5.0, 5.0) + noise
        with pytest.raises(DataError, match=r"joint 'rot_z' encoder scale: .*; or the gyro "
                                            r'clipped: axis z near \+5\.0\d* rad/s for \d+ '
                                            r'samples in 1 run; axis z near -5\.0'):
            identify_recording(replace(recording, gyro=gyro))


@needs_dataset
def test_a_clipped_real_gyro_is_found_and_named_as_the_cause(files: list[Path]) -> None:
    """
    The fast z half-turns clipped at 7 rad/s (an exact full scale): refused, naming clipping.

    The quantised MPU gyros hold equal values at rest far more often than a white-noise
    channel; the clip is still found. Unclipped, no recording reports saturation.
    """
    for path in files:
        recording = load_dataset_file(path).recording
        result = identify_recording(recording)
        assert not any('saturates' in text for text in result.warnings), path
        if path.parent.name != 'V_800':
            continue
        gyro = recording.gyro.copy()
        gyro[:, 2] = np.clip(gyro[:, 2], -7.0, 7.0)
        count = int(np.sum(np.abs(gyro[:, 2]) == 7.0))
        with pytest.raises(DataError, match=r"joint 'rot_z': \d+ of its \d+ IMU samples are "
                                            r'clipped') as raised:
            identify_recording(replace(recording, gyro=gyro))
        # Counted on the uniform grid the irregular stamps are resampled to.
        clipped = int(re.search(r"'rot_z': (\d+) of", str(raised.value))[1])
        assert count > 0 and clipped > 0, path


@needs_dataset
def test_each_recording_starts_with_a_flushed_queue_read_on_the_sensors_own_cycle(
        converted: dict) -> None:
    """
    The host stamps each sample on receipt: the first seconds arrive as a flushed queue.

    Reference: the cycle time each sensor reports (``SENScycle_time`` in the file, not read by
    the converter). The period found from the receipt stamps alone agrees with it to 0.5 %;
    the first samples arrive over a second after they were taken.
    """
    for path, item in converted.items():
        cycle = loadmat(path, variable_names=('SENScycle_time',))['SENScycle_time'].ravel()
        cycle_s = float(np.median(cycle[np.isfinite(cycle) & (cycle > 0)]))
        times = item.recording.imu_time
        # 86-100 samples a second afterwards, three or four times as many in the first.
        assert np.count_nonzero(times < 1.0) > 2.0 / cycle_s, path
        correction = correct_receipt_stamps(times)
        assert correction is not None, path
        assert correction.period_s == pytest.approx(cycle_s, rel=5e-3), path
        assert correction.largest_delay_s > 1.0, path
        delayed = times - correction.times_s > BACKLOG_PERIODS * correction.period_s
        assert np.all(delayed[:50]), path
        result = identify_recording(item.recording)
        assert any('receipt times' in text for text in result.warnings), path


@needs_dataset
def test_the_lines_of_the_eight_recordings_take_the_gyro_between_13_hz_reports(
        converted: dict) -> None:
    """
    Between 13 Hz robot reports the gravity terms read the gyro's angle: lines within 3.7 mm.

    The robot's speed-ups fall between its reports (``angle_fusion``). Median line error over
    the 24 lines after the best rigid alignment: 3.27 mm, 4.18 mm with the encoder spline alone.
    """
    errors = []
    for item in converted.values():
        model = identify_recording(item.recording, IdentificationConfig()).model
        order = [model.names.index(name) for name in JOINT_NAMES]
        aligned = align_lines(np.array([model.joints[i].axis for i in order]),
                              np.array([model.joints[i].point for i in order]),
                              item.truth.axes, item.truth.points)
        errors.extend(aligned.line_errors_mm)
    assert len(errors) == 24
    assert np.median(errors) < 3.7, sorted(np.round(errors, 2))
