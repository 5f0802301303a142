"""
The live pipeline over real DDS on loopback: mock_arm and calibrate in separate processes.

Reduced protocol (3 repeats at 1.0 s and 2.5 s, 6 joints, about 100 s of simulated motion at
5x; 2 repeats in microgravity), default mock noise (BMI088 class with biases). Checks: tip RMS
against the mock's ground truth with gravity and in microgravity; the bag gives the
same screws through offline ``identify``; bag counts equal the recorder's received counts
(rosbags and mcap-ros2-support); the mock's joint states never leave the commanded limits;
killing the arm aborts the motion with a clear message and leaves a complete, readable bag.
The run with gravity is the session's ``served_calibration`` (conftest.py), whose serving and
SIGINT exit test_calibrate_exit.py judges.
"""

from __future__ import annotations

from pathlib import Path
import re
import signal

from live_support import (bag_counts, HOME, JointStateWatcher, LOWER, MAX_VELOCITY, mcap_counts,
                          REDUCED, ServedCalibration, start, stop, SWEEP, UPPER, wait_until)
import numpy as np
import pytest

from screw_calib.core.errors import ExitCode

#: Tip RMS bounds [mm]: measured 0.23-0.28 mm with gravity, 0.32-0.39 mm in microgravity
#: (three runs each).
GRAVITY_TIP_MM = 0.5
MICROGRAVITY_TIP_MM = 0.7
CLOSED = re.compile(r'closed bag (\S+): /imu/data_raw: (\d+) received, (\d+) written, (\d+) gaps'
                    r', \d+ missing; /joint_states: (\d+) received, (\d+) written, (\d+) gaps')


def tip_rms(output: Path, truth_file: Path) -> float:
    from screw_calib.core.kinematics import tip_rms_error_mm
    from screw_calib.io.calibration_file import read_calibration

    return tip_rms_error_mm(read_calibration(output / 'calibration.yaml'),
                            read_calibration(truth_file))


def recorder_counts(log: Path) -> dict[str, int]:
    match = CLOSED.search(log.read_text(encoding='utf-8'))
    assert match, 'recorder summary line missing'
    imu_received, imu_written, imu_gaps, js_received, js_written, js_gaps = map(
        int, match.groups()[1:])
    assert imu_received == imu_written and js_received == js_written
    return {'/imu/data_raw': imu_written, '/joint_states': js_written,
            'gaps': imu_gaps + js_gaps}


def test_calibrate_mock_with_gravity_within_limits_and_offline_identify_agrees(
        tmp_path: Path, served_calibration: ServedCalibration) -> None:
    run = served_calibration
    output, log = run.output, run.log
    stamps, names, positions, velocities = run.stamps, run.names, run.positions, run.velocities
    text = log.read_text(encoding='utf-8')
    assert run.code == ExitCode.OK, text[-3000:]
    for name in ('calibration.yaml', 'robot.urdf', 'report.md', 'report.html',
                 'ground_truth.yaml'):
        assert (output / name).is_file()
    assert '\r' not in text            # no progress line when stderr is not a terminal
    error_mm = tip_rms(output, output / 'ground_truth.yaml')
    assert error_mm < GRAVITY_TIP_MM, f'tip RMS {error_mm:.3f} mm'
    report = (output / 'report.md').read_text(encoding='utf-8')
    assert 'Tip RMS position error' in report and 'joint_6' in report
    # The bag holds exactly what the recorder received; two independent readers agree.
    counts = recorder_counts(log)
    assert counts['gaps'] == 0
    read = bag_counts(output / 'bag')
    assert read == {k: counts[k] for k in ('/imu/data_raw', '/joint_states')}
    assert mcap_counts(output / 'bag') == read
    # The arm never left the commanded limits (watched from outside the pipeline).
    assert len(stamps) > 1000 and all(n == names[0] for n in names)
    q = np.array(positions)
    qd = np.array(velocities)
    moved = np.ptp(q, axis=0)
    assert np.all(moved > 2 * SWEEP * 0.95), f'every joint swept its arcs: {moved}'
    assert np.all(q >= LOWER) and np.all(q <= UPPER)
    assert np.abs(qd).max() <= MAX_VELOCITY
    # Offline identify on the same bag gives the same screws.
    from screw_calib.commands.identify import main as identify_main
    from screw_calib.io.calibration_file import read_calibration

    offline = tmp_path / 'offline.yaml'
    assert identify_main(['identify', str(output / 'bag'), '-o', str(offline), '--joints',
                          ','.join(names[0]), '--quiet']) == 0
    live_model = read_calibration(output / 'calibration.yaml')
    offline_model = read_calibration(offline)
    np.testing.assert_allclose(offline_model.screws, live_model.screws, atol=1e-9)


def test_microgravity_mock_in_its_own_process(tmp_path: Path) -> None:
    truth = tmp_path / 'truth.yaml'
    arm_log = tmp_path / 'mock.log'
    arm = start('screw_calib.nodes.mock_arm',
                ['--ros-args', '-p', 'time_scale:=5.0', '-p', 'gravity:=[0.0, 0.0, 0.0]',
                 '-p', f'ground_truth_file:={truth}', '-p', 'seed:=11'], arm_log)
    try:
        output = tmp_path / 'out'
        log = tmp_path / 'calibrate.log'
        process = start('screw_calib.nodes.calibrate',
                        ['--output', str(output), '--exit-after-calibration', *REDUCED,
                         '--set', 'repeats=2'], log)
        code = process.wait(400)
    finally:
        stop(arm)
    assert code == ExitCode.OK, log.read_text(encoding='utf-8')[-3000:]
    assert 'gravity not detected' in (output / 'report.md').read_text(encoding='utf-8')
    error_mm = tip_rms(output, truth)
    assert error_mm < MICROGRAVITY_TIP_MM, f'tip RMS {error_mm:.3f} mm'


def test_killing_the_arm_aborts_and_keeps_a_complete_bag(tmp_path: Path) -> None:
    arm_log = tmp_path / 'mock.log'
    arm = start('screw_calib.nodes.mock_arm', ['--ros-args', '-p', 'time_scale:=5.0'],
                arm_log)
    output = tmp_path / 'out'
    log = tmp_path / 'calibrate.log'
    watcher = JointStateWatcher()
    try:
        # No IMU pass: the arcs come first, without 42 s of arm time before them.
        process = start('screw_calib.nodes.calibrate',
                        ['--output', str(output), '--exit-after-calibration', '--no-imu-pass',
                         '--set', 'repeats=3', '--set', 'start_lead_s=2.0'], log)
        # Kill the arm in the middle of joint_1's arcs: once it is seen 0.1 rad from home.
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState

        def in_an_arc() -> bool:
            raws = list(watcher.raw)
            return process.poll() is not None or bool(raws) and abs(
                deserialize_message(raws[-1], JointState).position[0] - HOME[0]) > 0.1

        wait_until(in_an_arc, 240.0, 'joint_1 0.1 rad from home')
        assert process.poll() is None, log.read_text(encoding='utf-8')[-3000:]
        arm.kill()
        code = process.wait(120)
    finally:
        watcher.close()
        stop(arm)
        if process.poll() is None:
            stop(process, signal.SIGKILL)
    text = log.read_text(encoding='utf-8')
    assert code == ExitCode.DATA_STOPPED, text[-3000:]
    assert 'ABORTED_DATA_TIMEOUT' in text and 'no message for 2 s' in text
    assert 'bag of what was recorded' in text
    counts = recorder_counts(log)
    assert counts['/imu/data_raw'] > 1000
    read = bag_counts(output / 'bag')
    assert read == {k: counts[k] for k in ('/imu/data_raw', '/joint_states')}
    assert mcap_counts(output / 'bag') == read
    assert not (output / 'calibration.yaml').exists()
    assert 'ABORTED_DATA_TIMEOUT' in (output / 'report.md').read_text(encoding='utf-8')


@pytest.mark.parametrize('args, message', [
    (['--time-scale', '3'], '--time-scale, --gravity and --mock-param need --mock'),
    (['--mock', '--set', 'repeats'], '--set: expected NAME=VALUE'),
])
def test_usage_errors_exit_2_without_a_graph(tmp_path: Path, args: list, message: str,
                                             capsys: pytest.CaptureFixture) -> None:
    from screw_calib.nodes.calibrate import main

    assert main(['calibrate', '--output', str(tmp_path / 'o'), *args]) == ExitCode.USAGE
    assert message in capsys.readouterr().err


def test_ros_style_mock_argument_and_overrides(tmp_path: Path) -> None:
    from screw_calib.nodes.calibrate import parse_options
    from screw_calib.nodes.calibration.options import commander_overrides

    options = parse_options(['calibrate', 'mock:=true', '--output', str(tmp_path), '--set',
                             'periods_s=[1, 2.5]', '--set', 'repeats=2'])
    assert options.mock and options.time_scale == 5.0 and options.output == tmp_path
    assert commander_overrides(options.commander_params) == {'periods_s': [1.0, 2.5],
                                                             'repeats': 2}
    assert not parse_options(['calibrate', 'mock:=false']).mock
    # NAME:=VALUE as an option's value reaches the option (not taken for a ROS remap rule).
    options = parse_options(['calibrate', '--mock', '--mock-param', 'imu_profile:=consumer',
                             '--mock-param=seed:=3'])
    assert options.mock_params == ('imu_profile:=consumer', 'seed:=3')
