"""The ``identify`` command end to end on simulated bags: output file, table, exit codes."""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from screw_calib.commands.identify import EXIT_CODES, main, single_threaded_blas
from screw_calib.core.errors import EXIT_CODE_MEANINGS, ExitCode
from screw_calib.core.identification import MAX_LEFT_OUT_FRACTION
from screw_calib.core.kinematics import (
    gravity_in_reference, panda, ranger_mark1, rotation_about_axis, tip_rms_error_mm)
from screw_calib.core.planning import (
    ArcProtocol, plan_calibration, plan_verification, PlanSequence)
from screw_calib.core.recording import Recording
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig
from screw_calib.io.bag_writer import write_recording
from screw_calib.io.calibration_file import read_calibration

PROTOCOL = ArcProtocol(repeats=3, periods_s=(1.0,))
SIM = SimulationConfig(imu_rate_hz=400.0, joint_rate_hz=100.0, seed=5)


@pytest.fixture(scope='module')
def arm() -> tuple:
    model, base = ranger_mark1()
    return model, gravity_in_reference(base)


@pytest.fixture(scope='module')
def bag(arm: tuple, tmp_path_factory: pytest.TempPathFactory) -> Path:
    model, gravity = arm
    recording = simulate_recording(model, gravity, plan_calibration(model.home, PROTOCOL),
                                   ImuNoiseProfile.bmi088(5), SIM)
    path = tmp_path_factory.mktemp('cli') / 'calibration_bag'
    write_recording(recording, path)
    return path


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(['identify'] + [str(a) for a in args])
    out, err = capsys.readouterr()
    assert 'Traceback' not in out + err
    return code, out, err


def test_help_lists_the_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(['--help'], capsys)
    assert code == 0
    for text in ('--imu-topic', '--joint-topic', '--joints', '--gravity', '--method', '--urdf',
                 '--quiet'):
        assert text in out
    assert {ExitCode.BAG, ExitCode.DATA, ExitCode.OUTPUT} <= set(EXIT_CODES)
    for exit_code in EXIT_CODES:
        meaning = EXIT_CODE_MEANINGS[exit_code].split(':')[0]
        assert f'  {int(exit_code):<4} {meaning}' in out, (exit_code, out)


def test_identify_writes_a_calibration_that_round_trips(
        bag: Path, arm: tuple, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model, _ = arm
    output = tmp_path / 'out' / 'calibration.yaml'
    code, out, _ = run([bag, '-o', output], capsys)
    assert code == ExitCode.OK
    calibration = read_calibration(output)
    assert calibration.names == model.names
    for got, truth in zip(calibration.joints, model.joints):
        # Signed: a flipped axis is 180 deg off. Measured <= 0.031 deg over seeds 5-9.
        angle = math.degrees(math.acos(min(1.0, float(got.axis @ truth.axis))))
        assert angle < 0.06, (got.name, angle)
        assert got.quality is not None and got.quality.arcs == 3
        # the printed table shows the file's values
        assert f'{got.name:<12} [{got.axis[0]:+.4f}' in out
    metadata = calibration.metadata
    assert metadata['imu_topic'] == '/imu/data_raw' and 'lag_s' in metadata
    assert metadata['imu_samples'] > 10000
    assert 'IMU-vs-encoder lag' in out
    # The printed accuracy estimate is the file's.
    printed = float(out.split('estimated tip RMS error: ')[1].split(' mm')[0])
    assert printed == pytest.approx(metadata['accuracy']['tip_rms_mm'], abs=6e-4)


def test_an_imu_that_slips_on_its_mount_fails_the_verification_with_a_warning(
        arm: tuple, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """
    The IMU turns 2 deg on its mount after the arcs: the holds no longer fit the model.

    ``identify`` says so on stderr (the failed verification, with the joints the misfit
    points at), writes the same warning into the file and still exits 0 (``calibrate
    --fail-on-verification`` is the one that exits on it).
    """
    model, gravity = arm
    plan = PlanSequence([plan_calibration(model.home, PROTOCOL), plan_verification(model.home)])
    recording = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(5), SIM)
    arcs_end_s = plan_calibration(model.home, PROTOCOL).duration_s
    after = (recording.imu_stamp_ns - recording.imu_stamp_ns[0]) * 1e-9 > arcs_end_s
    slip = rotation_about_axis(np.array([0.6, 0.8, 0.0]), math.radians(2.0))
    gyro, accel = recording.gyro.copy(), recording.accel.copy()
    gyro[after] = gyro[after] @ slip.T
    accel[after] = accel[after] @ slip.T
    write_recording(dataclasses.replace(recording, gyro=gyro, accel=accel), tmp_path / 'bag')
    output = tmp_path / 'c.yaml'
    code, _, err = run([tmp_path / 'bag', '-o', output, '--quiet'], capsys)
    assert code == ExitCode.OK
    failed = [line for line in err.splitlines()
              if line.startswith('identify: warning: verification failed')]
    assert len(failed) == 1 and 'the misfit points at the axes of joint_' in failed[0], err
    assert failed[0].removeprefix('identify: warning: ') in read_calibration(
        output).metadata['warnings']
    # The verification holds (4 and home) are no IMU pass: nothing says one was not used.
    assert 'IMU pass not used' not in err, err


@pytest.fixture(scope='module')
def shuffled_panda_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    """Write a Panda bag (arcs, then the verification motion) with shuffled JointState."""
    model, base = panda()
    plan = PlanSequence([plan_calibration(model.home, PROTOCOL), plan_verification(model.home)])
    recording = simulate_recording(model, gravity_in_reference(base), plan,
                                   ImuNoiseProfile.bmi088(6), SIM)
    permutation = [4, 0, 6, 2, 5, 1, 3]
    recording = Recording(recording.imu_stamp_ns, recording.gyro, recording.accel,
                          recording.joint_stamp_ns,
                          tuple(recording.joint_names[p] for p in permutation),
                          recording.joint_positions[:, permutation], recording.imu_frame)
    path = tmp_path_factory.mktemp('panda') / 'shuffled_bag'
    write_recording(recording, path)
    return model, recording.joint_names, path


def test_shuffled_panda_bag_without_joints_is_identified_in_chain_order(
        shuffled_panda_bag: tuple, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model, joint_state_order, bag = shuffled_panda_bag
    assert joint_state_order != model.names
    output = tmp_path / 'panda.yaml'
    code, out, _ = run([bag, '-o', output], capsys)
    assert code == ExitCode.OK
    calibration = read_calibration(output)
    assert calibration.names == model.names
    order = calibration.metadata['order']
    assert order['source'] == 'data' and order['joints'] == list(model.names)
    assert order['confidence'] > 0.99
    assert order['given']['order'] == list(joint_state_order)
    assert 'chain order from the data: panda_joint1, panda_joint2' in out
    verification = calibration.metadata['verification']
    assert verification['holds'] == 4 and verification['moves'] == 5
    assert verification['orientation_error_deg_max'] < 0.2
    assert tip_rms_error_mm(calibration, model) < 1.0


def test_joints_that_contradict_the_data_give_a_warning_naming_the_evidence(
        shuffled_panda_bag: tuple, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model, joint_state_order, bag = shuffled_panda_bag
    output = tmp_path / 'given.yaml'
    code, _, err = run([bag, '-o', output, '--joints', ','.join(joint_state_order)], capsys)
    assert code == ExitCode.OK
    assert read_calibration(output).names == joint_state_order
    assert f'--joints order {list(joint_state_order)} contradicts the data: order ' \
        f'{list(model.names)}' in err
    assert 'gyro residual' in err and 'specific force' in err
    order = read_calibration(output).metadata['order']
    assert order['source'] == 'given' and order['best']['order'] == list(model.names)


def test_joint_order_option_reorders_the_chain(bag: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    names = ','.join(f'joint_{k}' for k in range(1, 7))
    code, _, _ = run([bag, '-o', tmp_path / 'c.yaml', '--joints', names, '--quiet'], capsys)
    assert code == ExitCode.OK
    assert read_calibration(tmp_path / 'c.yaml').names == tuple(names.split(','))


@pytest.mark.parametrize('args, expected', [
    (['--joints', 'a,,b'], '--joints: expected comma-separated names'),
    (['--joints', 'a,a'], '--joints: expected unique names'),
    (['--gravity', 'sometimes'], "invalid choice: 'sometimes'"),
    (['--bogus'], 'unrecognized arguments: --bogus'),
])
def test_usage_errors_exit_2(bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                             args: list[str], expected: str) -> None:
    code, _, err = run([bag, '-o', tmp_path / 'c.yaml'] + args, capsys)
    assert code == ExitCode.USAGE
    assert expected in err
    assert not (tmp_path / 'c.yaml').exists()


def test_bag_errors_exit_3(bag: Path, tmp_path: Path,
                           capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run([tmp_path / 'absent', '-o', tmp_path / 'c.yaml'], capsys)
    assert code == ExitCode.BAG and 'no such file or folder' in err
    code, _, err = run([bag, '-o', tmp_path / 'c.yaml', '--imu-topic', '/imu'], capsys)
    assert code == ExitCode.BAG
    assert "topic '/imu' not found" in err and "['/imu/data_raw']" in err
    assert not (tmp_path / 'c.yaml').exists()


def test_data_errors_exit_4(arm: tuple, tmp_path: Path,
                            capsys: pytest.CaptureFixture[str]) -> None:
    model, gravity = arm
    # joint_6 never moves: the plan exercises joints 1-5 only
    plan = plan_calibration(model.home, PROTOCOL, joints=[0, 1, 2, 3, 4])
    recording = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(6), SIM)
    write_recording(recording, tmp_path / 'still')
    code, _, err = run([tmp_path / 'still', '-o', tmp_path / 'c.yaml'], capsys)
    assert code == ExitCode.DATA and 'joint_6' in err
    gyro = recording.gyro.copy()
    # More NaN rows than MAX_LEFT_OUT_FRACTION allows (fewer are left out with a warning).
    too_many = int(MAX_LEFT_OUT_FRACTION * gyro.shape[0]) + 1
    gyro[100:100 + too_many, 1] = np.nan
    broken = Recording(recording.imu_stamp_ns, gyro, recording.accel,
                       recording.joint_stamp_ns, recording.joint_names,
                       recording.joint_positions, recording.imu_frame)
    write_recording(broken, tmp_path / 'nan')
    code, _, err = run([tmp_path / 'nan', '-o', tmp_path / 'c.yaml'], capsys)
    assert code == ExitCode.DATA and f'{too_many} of' in err and 'NaN/Inf' in err
    assert f'expected at most {100 * MAX_LEFT_OUT_FRACTION:g}%' in err
    assert not (tmp_path / 'c.yaml').exists()


def test_unwritable_output_exits_5(bag: Path, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / 'taken').mkdir()
    code, _, err = run([bag, '-o', tmp_path / 'taken', '--quiet'], capsys)
    assert code == ExitCode.OUTPUT and 'output error' in err


def test_urdf_option_writes_the_identified_chain(bag: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    from xml.etree import ElementTree

    code, _, _ = run([bag, '-o', tmp_path / 'c.yaml', '--urdf', tmp_path / 'urdf' / 'arm.urdf',
                      '--quiet'], capsys)
    assert code == ExitCode.OK
    robot = ElementTree.parse(tmp_path / 'urdf' / 'arm.urdf').getroot()
    moving = [j.get('name') for j in robot.iter('joint')
              if j.get('type') in ('revolute', 'continuous', 'prismatic')]
    assert moving == list(read_calibration(tmp_path / 'c.yaml').names)


def test_console_script_runs_as_a_process(bag: Path, tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, '-m', 'screw_calib.cli', 'identify', str(bag), '-o',
                           str(tmp_path / 'c.yaml'), '--quiet'], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == ExitCode.OK, done.stderr
    assert done.stdout == ''
    assert read_calibration(tmp_path / 'c.yaml').names[0] == 'joint_1'


def test_single_threaded_blas_sets_one_thread_only_for_a_process_without_numpy(
        monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ('OPENBLAS_NUM_THREADS', 'GOTO_NUM_THREADS', 'OMP_NUM_THREADS'):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.delitem(sys.modules, 'numpy')
    with single_threaded_blas():
        assert os.environ.get('OPENBLAS_NUM_THREADS') == '1'
    assert 'OPENBLAS_NUM_THREADS' not in os.environ
    monkeypatch.setenv('OMP_NUM_THREADS', '2')
    with single_threaded_blas():
        assert 'OPENBLAS_NUM_THREADS' not in os.environ
    monkeypatch.undo()
    monkeypatch.delenv('OPENBLAS_NUM_THREADS', raising=False)
    with single_threaded_blas():      # numpy loaded: its thread count is the caller's
        assert 'OPENBLAS_NUM_THREADS' not in os.environ


@pytest.mark.skipif(not Path('/proc/self/task').is_dir() or (os.cpu_count() or 1) < 2,
                    reason='counts threads in /proc/self/task; OpenBLAS starts none on 1 core')
def test_identify_runs_its_own_process_on_one_thread_and_leaves_a_callers_blas_alone(
        bag: Path, tmp_path: Path) -> None:
    script = ('import os, sys\n'
              '{preload}'
              'from screw_calib.commands.identify import main\n'
              f'code = main(["identify", {str(bag)!r}, "-o", {str(tmp_path / "c.yaml")!r}, '
              '"--quiet"])\n'
              'print(code, len(os.listdir("/proc/self/task")), '
              '"OPENBLAS_NUM_THREADS" in os.environ)\n')
    environment = {name: value for name, value in os.environ.items()
                   if name not in ('OPENBLAS_NUM_THREADS', 'GOTO_NUM_THREADS', 'OMP_NUM_THREADS')}
    outputs = []
    for preload in ('', 'import numpy\n'):
        done = subprocess.run([sys.executable, '-c', script.format(preload=preload)],
                              capture_output=True, text=True, timeout=120, env=environment)
        outputs.append(done.stdout.split())
        assert done.returncode == 0, done.stderr
    own, caller = outputs
    assert own == [str(int(ExitCode.OK)), '1', 'False']
    assert caller[0] == str(int(ExitCode.OK)) and int(caller[1]) > 1 and caller[2] == 'False'
