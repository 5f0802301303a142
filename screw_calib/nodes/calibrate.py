"""
Executable ``calibrate``: run the arcs on an arm, record, identify, write the results.

``ros2 run screw_calib calibrate [--mock] [--output DIR] [--exit-after-calibration] ...`` (or
``screw-calib calibrate``). In one process (a ``MultiThreadedExecutor`` in a background thread)
it runs the trajectory commander and the recorder; with ``--mock`` (or ``mock:=true``) it first
starts ``mock_arm`` as a subprocess of the same Python (it inherits the environment, so the DDS
profile and domain carry over) publishing ``/clock`` at ``--time-scale``.

Steps: wait for ``/joint_states`` and ``/imu/data_raw`` (error naming the missing topic after
``--topics-timeout``), start the bag, run the commander (every arc, then back home), close the
bag, read it back (the bag is the single source of truth), identify, and write into the output
folder: ``calibration.yaml``, ``robot.urdf``, ``bag/``, ``report.md`` (per-joint table; with the
mock also tip RMS and axis errors against its ground truth, ``ground_truth.yaml``),
``report.html`` (the figures: ``screw_calib.report``) and, with the mock, ``mock_arm.log``. On a
terminal one live line shows the phase, the arm time and the message counters, and the nodes'
info logs are held back while it is shown (``--quiet`` and a non-terminal stderr: no line, the
logs as usual). Unless ``--exit-after-calibration``, it then serves tip poses with the
identifier node until SIGINT/SIGTERM. With ``--mock`` the commander's watchdog defaults to 10 s
and its start lead to 2 s (simulated time can stall on a busy machine); ``--set`` overrides.

Exit codes: ``EXIT_CODES`` (``--help`` lists them); after an abort or a failed identification
the bag is kept.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import datetime
import math
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Sequence

import rclpy
from rclpy.logging import LoggingSeverity
from rclpy.parameter import Parameter

from screw_calib import __version__
from screw_calib.commands.identify import joint_table
from screw_calib.core.constants import GRAVITY_MODES
from screw_calib.core.description import urdf_from_model
from screw_calib.core.errors import (
    BagError, DataError, exit_code_for, exit_code_help, ExitCode, HelpFormatter, ModelError,
    ScrewCalibError, UsageError)
from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.kinematics import axis_errors_deg, point_errors_mm, tip_rms_error_mm
from screw_calib.io import identification_metadata, load_bag, read_calibration, write_calibration
from screw_calib.nodes.identifier import IdentifierNode
from screw_calib.nodes.recorder import RecorderNode
from screw_calib.nodes.ros import BackgroundExecutor, init_rclpy, parse_cli, RawIntake
from screw_calib.nodes.trajectory_commander import TrajectoryCommanderNode
from screw_calib.report import ProgressLine, REDRAW_INTERVAL_S, ReportInputs, write_report
from sensor_msgs.msg import Imu, JointState
import yaml

NODE_NAME = 'calibrate'
CONFIG_FILE = 'calibrate.yaml'

#: Exit codes of ``calibrate``.
EXIT_CODES = (ExitCode.OK, ExitCode.USAGE, ExitCode.BAG, ExitCode.DATA, ExitCode.OUTPUT,
              ExitCode.MODEL, ExitCode.NO_ARM, ExitCode.PLAN_REFUSED, ExitCode.DATA_STOPPED,
              ExitCode.TRACKING_ERROR, ExitCode.INTERRUPTED, ExitCode.INTERNAL)

EPILOG = exit_code_help(EXIT_CODES, {
    ExitCode.OK: 'calibration written; when serving, stopped by SIGINT/SIGTERM',
    ExitCode.BAG: 'identification could not read the recorded bag',
    ExitCode.DATA: 'identification failed on the recorded data; the bag is kept',
    ExitCode.DATA_STOPPED: 'the bag is kept',
    ExitCode.TRACKING_ERROR: 'the bag is kept',
    ExitCode.INTERRUPTED: 'arm held, bag kept'}) + """

examples:
  screw-calib calibrate --mock --output demo_output --exit-after-calibration
  ros2 run screw_calib calibrate mock:=true --set repeats=3 --set periods_s=[1.0,2.0]
  ros2 run screw_calib calibrate --ros-args --params-file my_arm.yaml
"""


class CalibrateError(Exception):
    """A failure of the pipeline with its exit code."""

    def __init__(self, code: ExitCode, message: str) -> None:
        """Keep the exit code."""
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class CalibrateOptions:
    """Command-line options of ``calibrate``."""

    mock: bool
    output: Path
    exit_after_calibration: bool
    time_scale: float
    gravity: tuple[float, float, float] | None
    identify_gravity: str
    method: str
    topics_timeout_s: float
    mock_params: tuple[str, ...]
    commander_params: tuple[str, ...]
    overwrite: bool = False
    quiet: bool = False


def build_parser(prog: str = 'calibrate') -> argparse.ArgumentParser:
    """Build the argument parser (also used for ``--help`` without a ROS graph)."""
    parser = argparse.ArgumentParser(
        prog=prog, description='Run the calibration arcs on an arm (or the mock arm), record '
        'IMU + JointState to a bag, identify the joint screws, write calibration.yaml, '
        'robot.urdf, the bag and report.md; then serve tip poses unless told to exit. '
        'Commander parameters: config/calibrate.yaml (section trajectory_commander), '
        'override with --ros-args --params-file FILE or --set NAME=VALUE.',
        epilog=EPILOG, formatter_class=HelpFormatter)
    parser.add_argument('--mock', action='store_true',
                        help='start the mock arm as a subprocess (also: mock:=true)')
    parser.add_argument('--output', '-o', type=Path, default=None,
                        help='output folder (default calibration_output/<UTC timestamp>)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace the results of an earlier run in --output (its bag '
                        'included); without it an existing bag/ is an error')
    parser.add_argument('--quiet', action='store_true',
                        help='no live progress line (it is shown on a terminal only)')
    parser.add_argument('--exit-after-calibration', action='store_true',
                        help='exit after writing the results instead of serving tip poses')
    parser.add_argument('--time-scale', type=float, default=None,
                        help='mock only: simulated seconds per wall second (default 5)')
    parser.add_argument('--gravity', type=float, nargs=3, metavar=('X', 'Y', 'Z'),
                        default=None, help='mock only: gravity in the base frame [m/s^2] '
                        '(0 0 0 = microgravity; default 0 0 -9.80665)')
    parser.add_argument('--identify-gravity', choices=GRAVITY_MODES, default='auto',
                        help='gravity model of the identification (default: detect)')
    parser.add_argument('--method', choices=('screw', 'thesis'), default='screw',
                        help='identification method (default screw)')
    parser.add_argument('--topics-timeout', type=float, default=None,
                        help='seconds to wait for the arm topics (default 20; 120 with --mock, '
                        'whose start-up alone can take 20 s on a busy machine)')
    parser.add_argument('--mock-param', action='append', default=[], metavar='NAME:=VALUE',
                        help='extra mock_arm parameter, e.g. noise_profile:=ideal (repeatable)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='commander parameter override, e.g. repeats=3 (repeatable)')
    return parser


def parse_options(argv: Sequence[str]) -> CalibrateOptions:
    """Parse the non-ROS part of ``argv`` (full vector); ``mock:=true`` is accepted too."""
    rest = list(argv)
    mock_arg = False
    for item in argv[1:]:
        if item.startswith('mock:='):
            value = item.split(':=', 1)[1].strip().lower()
            if value not in ('true', 'false', '1', '0', 'yes', 'no'):
                raise UsageError(f'mock:= expected true or false, got {value!r}')
            mock_arg = value in ('true', '1', 'yes')
    prog = os.path.basename(argv[0]).removesuffix('.py') if argv and argv[0] else 'calibrate'
    options = parse_cli(build_parser(prog if prog.startswith(('screw-calib', 'calibrate'))
                                     else 'calibrate'), rest)
    mock = bool(options.mock or mock_arg)
    if not mock and (options.time_scale is not None or options.gravity is not None
                     or options.mock_param):
        raise UsageError('--time-scale, --gravity and --mock-param need --mock: a real arm '
                         'runs in real time')
    time_scale = 5.0 if options.time_scale is None else float(options.time_scale)
    if not (math.isfinite(time_scale) and 0.01 <= time_scale <= 1000.0):
        raise UsageError(f'--time-scale: expected 0.01..1000, got {time_scale}')
    for item in options.mock_param:
        if ':=' not in item:
            raise UsageError(f'--mock-param: expected NAME:=VALUE, got {item!r}')
    for item in options.set:
        if '=' not in item:
            raise UsageError(f'--set: expected NAME=VALUE, got {item!r}')
    if options.output is None:
        stamp = datetime.datetime.now(datetime.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
        output = Path('calibration_output') / stamp
    else:
        output = options.output
    return CalibrateOptions(mock=mock, output=output,
                            exit_after_calibration=bool(options.exit_after_calibration),
                            time_scale=time_scale,
                            gravity=tuple(options.gravity) if options.gravity else None,
                            identify_gravity=options.identify_gravity, method=options.method,
                            topics_timeout_s=float(options.topics_timeout if options.topics_timeout
                                                   is not None else (120.0 if mock else 20.0)),
                            mock_params=tuple(options.mock_param),
                            commander_params=tuple(options.set),
                            overwrite=bool(options.overwrite), quiet=bool(options.quiet))


def _yaml_value(text: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise UsageError(f'--set: cannot parse value {text!r}: {err}') from err


def commander_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``NAME=VALUE`` strings to parameter values (YAML syntax: ``periods_s=[1.0, 2.0]``)."""
    overrides: dict[str, Any] = {}
    for item in items:
        name, text = item.split('=', 1)
        value = _yaml_value(text)
        if isinstance(value, list):
            value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                     for v in value]
        overrides[name.strip()] = value
    return overrides


# --- the mock arm subprocess -------------------------------------------------------------------

class MockArmProcess:
    """``mock_arm`` as a child process of the same Python, logging to a file."""

    def __init__(self, options: CalibrateOptions, output: Path) -> None:
        """Start it (publishing /clock at ``options.time_scale``, ground truth to a file)."""
        self.log_path = output / 'mock_arm.log'
        self.truth_path = output / 'ground_truth.yaml'
        command = [sys.executable, '-m', 'screw_calib.nodes.mock_arm', '--ros-args',
                   '-p', 'publish_clock:=true', '-p', f'time_scale:={options.time_scale!r}',
                   '-p', f'ground_truth_file:={self.truth_path}']
        if options.gravity is not None:
            command += ['-p', 'gravity:=[' + ', '.join(repr(float(g)) for g in options.gravity)
                        + ']']
        for item in options.mock_params:
            command += ['-p', item]
        self._log = open(self.log_path, 'w', encoding='utf-8')
        self.process = subprocess.Popen(command, stdout=self._log, stderr=subprocess.STDOUT,
                                        env=dict(os.environ))

    def alive(self) -> bool:
        """Return True while the child runs."""
        return self.process.poll() is None

    def log_tail(self, lines: int = 15) -> str:
        """Return the last lines of its log."""
        self._log.flush()
        try:
            text = self.log_path.read_text(encoding='utf-8', errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.splitlines()[-lines:])

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """SIGINT, then SIGKILL after ``timeout_s``; returns the exit code."""
        if self.alive():
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout_s)
        self._log.close()
        return self.process.returncode


# --- report ------------------------------------------------------------------------------------

def _vector(values: Sequence[float], scale: float = 1.0, digits: int = 4) -> str:
    return '[' + ', '.join(f'{v * scale:+.{digits}f}' for v in values) + ']'


def truth_errors(model: Any, truth: Any) -> dict[str, Any]:
    """
    Errors of an identified model against the true one (mock arm).

    Returns
    -------
    dict
        ``tip_rms_mm`` (float) and per joint ``axis_deg`` / ``point_mm`` lists.

    """
    return {'tip_rms_mm': float(tip_rms_error_mm(model, truth)),
            'axis_deg': [float(v) for v in axis_errors_deg(model, truth)],
            'point_mm': [float(v) for v in point_errors_mm(model, truth)]}


def report_text(result: Any, commander: Any, summary: Any, errors: dict[str, Any] | None,
                output: Path) -> str:
    """``report.md``: motion outcome, recording counts, per-joint table, errors vs truth."""
    lines = ['# screw_calib calibration report', '',
             f'- written: {datetime.datetime.now(datetime.timezone.utc).isoformat()}',
             f'- motion: {commander.outcome.name}: {commander.message}']
    if summary is not None:
        for topic, stats in summary.topics.items():
            lines.append(f'- {topic}: {stats["written"]} messages in the bag, '
                         f'{stats["gaps"]} gaps ({stats["missing"]} samples missing), '
                         f'{stats["duration_s"]:.2f} s')
    if result is not None:
        lines += [f'- method: {result.method}; IMU-encoder lag {result.lag_s * 1e3:.2f} ms; '
                  f'gravity {"detected" if result.gravity_detected else "not detected"} '
                  f'({result.gravity_magnitude:.4f} m/s^2)', '',
                  '## Joints (reference frame: IMU at home)', '', '```',
                  joint_table(result), '```']
        if result.warnings:
            lines += ['', '## Warnings', ''] + [f'- {w}' for w in result.warnings]
    if errors is not None and result is not None:
        lines += ['', '## Error against the mock arm ground truth', '',
                  f'Tip RMS position error: **{errors["tip_rms_mm"]:.3f} mm** (200 random poses '
                  'within +-0.5 rad of home).', '',
                  '| joint | axis error [deg] | point error [mm] |', '|---|---|---|']
        for joint, axis, point in zip(result.model.names, errors['axis_deg'],
                                      errors['point_mm']):
            lines.append(f'| {joint} | {axis:.4f} | {point:.3f} |')
    lines += ['', '## Files', '', f'- `{output / "calibration.yaml"}`',
              f'- `{output / "robot.urdf"}`', f'- `{output / "bag"}` (rosbag2 MCAP)']
    return '\n'.join(lines) + '\n'


# --- the pipeline ------------------------------------------------------------------------------

#: With --mock the simulated arm shares the machine with everything else: a busy machine can
#: stall simulated time for seconds, which is not an arm fault. A longer watchdog and start
#: lead avoid false aborts (``--set`` overrides them; a real arm uses config/calibrate.yaml).
MOCK_COMMANDER_DEFAULTS = {'watchdog_timeout_s': 10.0, 'start_lead_s': 2.0}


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

    """
    read = load_bag(bag, topics[0], topics[1], tuple(names))
    config = IdentificationConfig(gravity=options.identify_gravity, method=options.method,
                                  joint_order=tuple(names), fit_traces=True)
    return identify_recording(read.recording, config, progress), read


RESULT_FILES = ('calibration.yaml', 'robot.urdf', 'report.md', 'report.html',
                'ground_truth.yaml', 'mock_arm.log')


def remove_previous_results(output: Path) -> None:
    """
    Delete the files an earlier ``calibrate`` run wrote into ``output`` (``--overwrite``).

    Only calibrate's own names are touched; the bag folder only if it is a rosbag2 folder.

    """
    for name in RESULT_FILES:
        (output / name).unlink(missing_ok=True)
    bag = output / 'bag'
    if bag.is_dir():
        if not (bag / 'metadata.yaml').is_file() and any(bag.iterdir()):
            raise CalibrateError(ExitCode.OUTPUT, f'--overwrite: {bag} is not a rosbag2 folder '
                                 '(no metadata.yaml); not deleting it')
        shutil.rmtree(bag)


def run(argv: Sequence[str]) -> int:
    """Run the whole pipeline; return the exit code."""
    options = parse_options(argv)
    output = options.output
    try:
        output.mkdir(parents=True, exist_ok=True)
        if options.overwrite:
            remove_previous_results(output)
        if (output / 'bag').exists():
            raise CalibrateError(ExitCode.OUTPUT, f'--output: {output / "bag"} already exists; '
                                 'choose a new folder or pass --overwrite')
        (output / '.write_test').write_text('', encoding='utf-8')
        (output / '.write_test').unlink()
    except OSError as err:
        raise CalibrateError(ExitCode.OUTPUT, f'--output {output}: cannot write there: {err}') \
            from err

    progress = ProgressLine('calibrate', sys.stderr, not options.quiet, show_time=False)
    mock = MockArmProcess(options, output) if options.mock else None
    # mock:=... is ours; rcl would read it as a (deprecated) remap rule.
    shutdown = init_rclpy([a for a in argv if not a.startswith('mock:=')], CONFIG_FILE)
    executor = BackgroundExecutor(num_threads=3, prog=NODE_NAME)
    nodes: list[Any] = []
    summary = None
    try:
        sim_time = [Parameter('use_sim_time', value=True)] if options.mock else []
        overrides = dict(MOCK_COMMANDER_DEFAULTS) if options.mock else {}
        overrides.update(commander_overrides(options.commander_params))
        commander_node = TrajectoryCommanderNode(**overrides)
        recorder_node = RecorderNode(autostart=False)
        for node in (commander_node, recorder_node):
            if sim_time:
                node.set_parameters(sim_time)
            nodes.append(node)
            executor.add_node(node)
        executor.start()
        log = commander_node.get_logger()
        log.info(f'waiting for {recorder_node.imu_topic} and {recorder_node.joint_topic}'
                 + (' (mock arm starting)' if mock else ''))
        bag = output / 'bag'
        # While the live line shows, it carries the nodes' news: their info logs wait.
        release_logs = hold_info_logs(nodes) if progress.enabled else (lambda: None)
        with MotionProgress(progress, commander_node, recorder_node):
            wait_for_topics(recorder_node, commander_node, mock, options.topics_timeout_s,
                            shutdown.event)
            recorder_node.start(bag)
            motion = commander_node.commander.run(shutdown.event)
        summary = recorder_node.stop()
        if summary is not None:
            log.info(summary.line())
        code = motion.exit_code
        if code != ExitCode.OK or motion.outcome.name == 'DRY_RUN':
            (output / 'report.md').write_text(report_text(None, motion, summary, None, output),
                                              encoding='utf-8')
            print(f'calibrate: {motion.outcome.name}: {motion.message}', file=sys.stderr)
            print(f'calibrate: bag of what was recorded: {bag}', file=sys.stderr)
            return code
        log.info('identifying from the bag')
        progress.start('identifying')
        try:
            result, read = identify_bag(bag, motion.joint_names, options,
                                        (recorder_node.imu_topic, recorder_node.joint_topic),
                                        progress)
        except (DataError, BagError, ModelError) as err:
            progress.done()
            (output / 'report.md').write_text(report_text(None, motion, summary, None, output),
                                              encoding='utf-8')
            raise CalibrateError(exit_code_for(err), f'identification failed: {err} '
                                 f'(bag kept: {bag})') from err
        errors = None
        truth = None
        if mock is not None and mock.truth_path.is_file():
            truth = read_calibration(mock.truth_path)
            errors = truth_errors(result.model, truth)
        progress.start('writing results', total=None)
        try:
            write_results(output, result, read, motion, summary, errors, bag,
                          (recorder_node.imu_topic, recorder_node.joint_topic))
        finally:
            progress.done()
        release_logs()
        print(joint_table(result))
        if errors is not None:
            print(f'tip RMS error vs mock ground truth: {errors["tip_rms_mm"]:.3f} mm; axis '
                  f'errors [deg] {_vector(errors["axis_deg"], digits=4)}')
        print(f'calibrate: results in {output}')
        if options.exit_after_calibration:
            return ExitCode.OK
        serve(executor, result.model, shutdown, log, nodes, sim_time)
        return ExitCode.OK
    finally:
        if nodes and summary is None:
            try:
                nodes[1].stop()
            except (ScrewCalibError, OSError) as err:
                print(f'calibrate: closing the bag failed: {err}', file=sys.stderr)
        # Executor first (no callback may run on a destroyed node), then the nodes, then rclpy.
        executor.stop()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        shutdown.restore()
        if mock is not None:
            mock.stop()


def write_results(output: Path, result: Any, read: Any, motion: Any, summary: Any,
                  errors: dict[str, Any] | None, bag: Path, topics: tuple[str, str]) -> None:
    """Write calibration.yaml, robot.urdf and report.md."""
    try:
        metadata = identification_metadata(result, read.recording, read.warnings, bag,
                                           topics[0], topics[1], 'calibrate')
        metadata['motion'] = motion.outcome.name
        if errors is not None:
            metadata['mock_tip_rms_mm'] = errors['tip_rms_mm']
        write_calibration(output / 'calibration.yaml', result.model, metadata)
        (output / 'robot.urdf').write_text(urdf_from_model(result.model), encoding='utf-8')
        (output / 'report.md').write_text(report_text(result, motion, summary, errors, output),
                                          encoding='utf-8')
        write_html_report(output / 'report.html', result, read, motion, summary, errors, bag)
    except OSError as err:
        raise CalibrateError(ExitCode.OUTPUT, f'cannot write the results into {output}: {err}') \
            from err


def write_html_report(path: Path, result: Any, read: Any, motion: Any, summary: Any,
                      errors: dict[str, Any] | None, bag: Path) -> None:
    """Write report.html (the figures; ``write_report`` imports the plotting library)."""
    facts = {'motion': (motion.outcome.name.lower().replace('_', ' '),
                        f'{len(motion.plan.arcs)} arcs planned' if motion.plan else '')}
    if summary is not None:
        stats = summary.topics.values()
        facts['messages lost'] = (
            f'{sum(s["missing"] for s in stats)} in {sum(s["gaps"] for s in stats)} gaps',
            f'{sum(s["written"] for s in stats)} messages recorded')
    write_report(path, ReportInputs(
        result, read.recording, str(bag), f'screw_calib {__version__} calibrate',
        tuple(read.warnings) + tuple(result.warnings), facts=facts,
        truth_tip_rms_mm=None if errors is None else float(errors['tip_rms_mm'])))


def hold_info_logs(nodes: Sequence[Any]) -> Any:
    """Show only warnings and errors of the nodes' loggers; the returned call undoes it."""
    levels = [(node.get_logger(), node.get_logger().get_effective_level()) for node in nodes]
    for logger, level in levels:
        logger.set_level(max(LoggingSeverity(level), LoggingSeverity.WARN))

    def restore() -> None:
        for logger, level in levels:
            logger.set_level(level)
    return restore


class MotionProgress:
    """Feeds the progress line while the arm moves: phase, arm time, message counters."""

    def __init__(self, progress: Any, commander_node: Any, recorder_node: Any) -> None:
        """Keep what to read; the thread starts on ``__enter__``."""
        self.progress = progress
        self.commander = commander_node.commander
        self.recorder = recorder_node
        self.labels = {recorder_node.imu_topic: 'IMU', recorder_node.joint_topic: 'joints'}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='calibrate_progress',
                                        daemon=True)

    def __enter__(self) -> 'MotionProgress':
        """Show the line (if enabled) and start updating it."""
        if self.progress.enabled:
            self.progress.start(self.commander.phase, total=None)
            self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        """Stop updating and clear the line."""
        if self._thread.is_alive():
            self._stop.set()
            self._thread.join(5.0)
        self.progress.done()

    def _run(self) -> None:
        shown_total = 0.0
        while not self._stop.wait(REDRAW_INTERVAL_S):
            commander = self.commander
            total, elapsed = commander.arm_total_s, commander.arm_elapsed_s
            if total > 0.0 and total != shown_total:
                shown_total = total
                self.progress.start(commander.phase.replace(' of ', '/'), total=total)
            parts = [f'arm {elapsed:.0f}/{total:.0f} s ({max(total - elapsed, 0.0):.0f} s '
                     'left)'] if total > 0.0 else []
            stats = dict(getattr(self.recorder, 'stats', {}) or {})
            if stats:
                counts = ' '.join(f'{self.labels.get(topic, topic)} {s.received}'
                                  for topic, s in stats.items())
                parts.append(f'received {counts}, gaps {sum(s.gaps for s in stats.values())}')
            self.progress.update(elapsed, ', '.join(parts),
                                 stage=commander.phase.replace(' of ', '/'))


def serve(executor: Any, model: Any, shutdown: Any, log: Any, nodes: list[Any],
          overrides: list[Any]) -> None:
    """Serve tip poses of ``model`` with the identifier node until SIGINT/SIGTERM."""
    identifier = IdentifierNode(model=model, parameter_overrides=list(overrides))
    nodes.append(identifier)
    executor.add_node(identifier)
    log.info('serving tip poses (identifier node); Ctrl-C to stop')
    shutdown.event.wait()


def main(args: list[str] | None = None) -> int:
    """
    Entry point; ``args`` is the full argument vector including the program name.

    Returns
    -------
    int
        Exit code (module docstring).

    """
    argv = list(sys.argv if args is None else args)
    try:
        return run(argv)
    except CalibrateError as err:
        print(f'calibrate: error: {err}', file=sys.stderr)
        return err.code
    except SystemExit as exit_:
        return int(exit_.code or 0) if isinstance(exit_.code, int) else ExitCode.USAGE
    except (ScrewCalibError, OSError) as err:
        print(f'calibrate: error: {err}', file=sys.stderr)
        return exit_code_for(err)


if __name__ == '__main__':
    sys.exit(main())
