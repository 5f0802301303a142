"""
One ``calibrate`` run: the phases in order, on the nodes of one process.

``run_calibration`` reads as the sequence: record the motion (wait for the arm's topics, start
the bag, run the commander, close the bag), identify from the bag, write the results, then
serve tip poses. ``CalibrationSession`` owns what the phases share (the mock arm, the nodes and
their executor, the bag, the progress line) and releases it in reverse order on exit.
"""

from __future__ import annotations

from pathlib import Path
import sys
import time
from typing import Any, Sequence

import rclpy
from rclpy.parameter import Parameter

from screw_calib.commands.identify_run import (
    format_vector, joint_table, order_and_verification_lines)
from screw_calib.core.errors import (
    BagError, DataError, exit_code_for, ExitCode, ModelError, ScrewCalibError)
from screw_calib.core.identification import (
    assess_accuracy, IdentificationConfig, identify_recording)
from screw_calib.io import load_bag, read_calibration
from screw_calib.nodes.calibration.mock_process import MockArmProcess
from screw_calib.nodes.calibration.options import (
    CalibrateError, CalibrateOptions, commander_overrides, MOCK_COMMANDER_DEFAULTS)
from screw_calib.nodes.calibration.outputs import (
    prepare_output, report_text, truth_errors, write_results)
from screw_calib.nodes.calibration.progress import hold_info_logs, MotionProgress
from screw_calib.nodes.commander import CommanderResult, Outcome
from screw_calib.nodes.identifier import IdentifierNode
from screw_calib.nodes.recorder import RecorderNode
from screw_calib.nodes.ros import BackgroundExecutor, init_rclpy, RawIntake
from screw_calib.nodes.trajectory_commander import TrajectoryCommanderNode
from screw_calib.report import ProgressLine
from sensor_msgs.msg import Imu, JointState

NODE_NAME = 'calibrate'
CONFIG_FILE = 'calibrate.yaml'


def wait_for_topics(recorder: Any, commander: Any, mock: MockArmProcess | None,
                    timeout_s: float, cancel: Any) -> None:
    """
    Wait until both sensor topics have a publisher and deliver data.

    Raises
    ------
    CalibrateError
        ``NO_ARM`` naming the missing topic(s), or ``INTERRUPTED``.

    """
    topics = (recorder.imu_topic, recorder.joint_topic)
    probe = RawIntake('calibrate_topic_probe', context=recorder.context)
    probe.subscribe(recorder.imu_topic, Imu)
    probe.subscribe(recorder.joint_topic, JointState)
    seen = {topic: 0 for topic in topics}
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            if cancel.is_set():
                raise CalibrateError(ExitCode.INTERRUPTED, 'cancelled while waiting for the arm')
            if mock is not None and not mock.alive():
                raise CalibrateError(ExitCode.NO_ARM, f'the mock arm exited with code '
                                     f'{mock.process.returncode}:\n{mock.log_tail()}')
            for topic in topics:
                seen[topic] += len(probe.drain(topic))
            if all(count >= 10 for count in seen.values()):
                return
            time.sleep(0.05)
    finally:
        probe.destroy()
    missing = [t for t in topics if seen[t] < 10]
    raise CalibrateError(ExitCode.NO_ARM, f'no data on {", ".join(missing)} within '
                         f'{timeout_s:g} s: is the arm driver running (or use --mock)?')


def identify_bag(bag: Path, names: Sequence[str], options: CalibrateOptions,
                 topics: tuple[str, str], progress: Any = None) -> tuple[Any, Any]:
    """
    Read the bag back and identify the screws (the bag is the single source of truth).

    Returns
    -------
    result : IdentificationResult
    read : the bag reader's result (recording + repair warnings)
    accuracy : AccuracyEstimate
        The result's accuracy estimate, verified on the recording's verification motion.

    """
    read = load_bag(bag, topics[0], topics[1], tuple(names))
    config = IdentificationConfig(gravity=options.identify_gravity, method=options.method,
                                  joint_order=tuple(names), fit_traces=True)
    result = identify_recording(read.recording, config, progress)
    return result, read, assess_accuracy(result, read.recording, config)[1]


class CalibrationSession:
    """
    What the phases of one run share; a context manager that releases it all on exit.

    Parameters
    ----------
    options : CalibrateOptions
    argv : sequence of str
        The full argument vector (its ROS arguments go to ``rclpy.init``).

    """

    def __init__(self, options: CalibrateOptions, argv: Sequence[str]) -> None:
        """Start the mock arm (with ``--mock``) and rclpy; no node yet."""
        self.options = options
        self.output = options.output
        self.bag = options.output / 'bag'
        self.progress = ProgressLine('calibrate', sys.stderr, not options.quiet,
                                     show_time=False)
        self.mock = MockArmProcess(options, options.output) if options.mock else None
        # mock:=... is ours; rcl would read it as a (deprecated) remap rule.
        self.shutdown = init_rclpy([a for a in argv if not a.startswith('mock:=')], CONFIG_FILE)
        self.executor = BackgroundExecutor(num_threads=3, prog=NODE_NAME)
        self.nodes: list[Any] = []
        self.summary: Any = None
        self.sim_time = [Parameter('use_sim_time', value=True)] if options.mock else []
        self.release_logs: Any = lambda: None

    def __enter__(self) -> 'CalibrationSession':
        """Return the session."""
        return self

    def __exit__(self, *exc: Any) -> None:
        """Close the bag if still open; stop the executor, nodes, rclpy and the mock arm."""
        if self.nodes and self.summary is None:
            try:
                self.recorder_node.stop()
            except (ScrewCalibError, OSError) as err:
                print(f'calibrate: closing the bag failed: {err}', file=sys.stderr)
        # Executor first (no callback may run on a destroyed node), then the nodes, then rclpy.
        self.executor.stop()
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        self.shutdown.restore()
        if self.mock is not None:
            self.mock.stop()

    @property
    def topics(self) -> tuple[str, str]:
        """Return the recorded IMU and JointState topics."""
        return (self.recorder_node.imu_topic, self.recorder_node.joint_topic)

    # --- phases ---------------------------------------------------------------------------------

    def start_nodes(self) -> None:
        """Create the commander and recorder nodes and spin them in the background."""
        # calibrate runs the IMU pass (the commander alone does not, config/calibrate.yaml).
        overrides = {'imu_pass': self.options.imu_pass}
        overrides.update(MOCK_COMMANDER_DEFAULTS if self.options.mock else {})
        overrides.update(commander_overrides(self.options.commander_params))
        self.commander_node = TrajectoryCommanderNode(**overrides)
        self.recorder_node = RecorderNode(autostart=False)
        for node in (self.commander_node, self.recorder_node):
            if self.sim_time:
                node.set_parameters(self.sim_time)
            self.nodes.append(node)
            self.executor.add_node(node)
        self.executor.start()
        self.log = self.commander_node.get_logger()

    def record_motion(self) -> CommanderResult:
        """Wait for the arm's topics, record the bag while the commander runs, close the bag."""
        self.log.info(f'waiting for {self.recorder_node.imu_topic} and '
                      f'{self.recorder_node.joint_topic}'
                      + (' (mock arm starting)' if self.mock else ''))
        # While the live line shows, it carries the nodes' news: their info logs wait.
        if self.progress.enabled:
            self.release_logs = hold_info_logs(self.nodes)
        with MotionProgress(self.progress, self.commander_node, self.recorder_node):
            wait_for_topics(self.recorder_node, self.commander_node, self.mock,
                            self.options.topics_timeout_s, self.shutdown.event)
            self.recorder_node.start(self.bag)
            motion = self.commander_node.commander.run(self.shutdown.event)
        self.summary = self.recorder_node.stop()
        if self.summary is not None:
            self.log.info(self.summary.line())
        return motion

    def motion_not_done(self, motion: CommanderResult) -> int:
        """Report a motion that ended without arcs to identify; return its exit code."""
        self.write_motion_report(motion)
        print(f'calibrate: {motion.outcome.name}: {motion.message}', file=sys.stderr)
        print(f'calibrate: bag of what was recorded: {self.bag}', file=sys.stderr)
        return motion.exit_code

    def write_motion_report(self, motion: CommanderResult) -> None:
        """Write report.md with the motion and the recording only."""
        (self.output / 'report.md').write_text(
            report_text(None, motion, self.summary, None, self.output), encoding='utf-8')

    def identify(self, motion: CommanderResult) -> tuple[Any, Any, Any]:
        """
        Identify from the bag (``identify_bag``).

        Raises
        ------
        CalibrateError
            With the exit code of the data, bag or model error; the bag is kept.

        """
        self.log.info('identifying from the bag')
        self.progress.start('identifying')
        try:
            return identify_bag(self.bag, motion.joint_names, self.options, self.topics,
                                self.progress)
        except (DataError, BagError, ModelError) as err:
            self.progress.done()
            self.write_motion_report(motion)
            raise CalibrateError(exit_code_for(err), f'identification failed: {err} '
                                 f'(bag kept: {self.bag})') from err

    def mock_truth_errors(self, result: Any) -> dict[str, Any] | None:
        """Errors against the mock arm's ground truth (None without the mock)."""
        if self.mock is None or not self.mock.truth_path.is_file():
            return None
        return truth_errors(result.model, read_calibration(self.mock.truth_path))

    def write(self, result: Any, read: Any, motion: CommanderResult,
              errors: dict[str, Any] | None, accuracy: Any = None) -> None:
        """Write the results into the output folder, then show the logs again."""
        self.progress.start('writing results', total=None)
        try:
            write_results(self.output, result, read, motion, self.summary, errors, self.bag,
                          self.topics, accuracy)
        finally:
            self.progress.done()
        self.release_logs()

    def serve(self, model: Any) -> None:
        """Serve tip poses of ``model`` with the identifier node until SIGINT/SIGTERM."""
        identifier = IdentifierNode(model=model, parameter_overrides=list(self.sim_time))
        self.nodes.append(identifier)
        self.executor.add_node(identifier)
        self.log.info('serving tip poses (identifier node); Ctrl-C to stop')
        self.shutdown.event.wait()


def run_calibration(options: CalibrateOptions, argv: Sequence[str]) -> int:
    """Run the whole pipeline; return the exit code."""
    prepare_output(options.output, options.overwrite)
    with CalibrationSession(options, argv) as session:
        session.start_nodes()
        motion = session.record_motion()
        if motion.exit_code != ExitCode.OK or motion.outcome == Outcome.DRY_RUN:
            return session.motion_not_done(motion)
        result, read, accuracy = session.identify(motion)
        errors = session.mock_truth_errors(result)
        session.write(result, read, motion, errors, accuracy)
        print(joint_table(result))
        for line in order_and_verification_lines(result):
            print(line)
        print(f'estimated tip RMS error: {accuracy.tip_rms_mm:.3f} mm (calibration.yaml '
              f'accuracy: for its basis)')
        if errors is not None:
            print(f'tip RMS error vs mock ground truth: {errors["tip_rms_mm"]:.3f} mm '
                  f'({errors["aligned_tip_rms_mm"]:.3f} mm after the best frame rotation); axis '
                  f'errors [deg] {format_vector(errors["axis_deg"], digits=4)}')
        for warning in accuracy.warnings:
            print(f'calibrate: warning: {warning}', file=sys.stderr)
        print(f'calibrate: results in {options.output}')
        if accuracy.verification_failed and options.fail_on_verification:
            return ExitCode.VERIFICATION_FAILED
        if options.exit_after_calibration:
            return ExitCode.OK
        session.serve(result.model)
        return ExitCode.OK
