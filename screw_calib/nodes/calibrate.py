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
import datetime
import math
import os
from pathlib import Path
import sys
from typing import Sequence

from screw_calib.core.constants import GRAVITY_MODES
from screw_calib.core.errors import (
    exit_code_for, exit_code_help, ExitCode, HelpFormatter, ScrewCalibError, UsageError)
from screw_calib.nodes.calibration.options import CalibrateError, CalibrateOptions
from screw_calib.nodes.command_line import parse_cli

#: Exit codes of ``calibrate``.
EXIT_CODES = (ExitCode.OK, ExitCode.USAGE, ExitCode.BAG, ExitCode.DATA, ExitCode.OUTPUT,
              ExitCode.MODEL, ExitCode.NO_ARM, ExitCode.PLAN_REFUSED, ExitCode.DATA_STOPPED,
              ExitCode.TRACKING_ERROR, ExitCode.VERIFICATION_FAILED, ExitCode.INTERRUPTED,
              ExitCode.INTERNAL)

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
    parser.add_argument('--no-imu-pass', action='store_true',
                        help='leave out the IMU intrinsics pass before the arcs (holds in '
                        'spread orientations, about 50 s of arm time; run when the limits '
                        'allow it)')
    parser.add_argument('--quiet', action='store_true',
                        help='no live progress line (it is shown on a terminal only)')
    parser.add_argument('--fail-on-verification', action='store_true',
                        help=f'exit with {int(ExitCode.VERIFICATION_FAILED)} (after writing '
                        'the results) when the verification motion fails: orientation errors '
                        'far above what the covariance predicts')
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
                            overwrite=bool(options.overwrite), quiet=bool(options.quiet),
                            fail_on_verification=bool(options.fail_on_verification),
                            imu_pass=not options.no_imu_pass)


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
        options = parse_options(argv)
        # rclpy, the nodes and the identification load for a run only, not for --help; numpy
        # with one BLAS thread, as in identify (the mock arm's process keeps the default).
        from screw_calib.commands.identify import single_threaded_blas
        with single_threaded_blas():
            from screw_calib.nodes.calibration.session import run_calibration
        return run_calibration(options, argv)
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
