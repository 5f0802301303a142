"""
Executable ``identify``: joint screws from a recorded rosbag2 bag, written as calibration YAML.

``screw-calib identify BAG -o calibration.yaml`` (or ``ros2 run screw_calib identify ...``) reads
the IMU and JointState topics of BAG (MCAP or sqlite3; header stamps are the time base),
identifies every joint's screw, prints a per-joint table and the clock lag, and writes the
calibration file (optionally a URDF too). Exit codes: ``EXIT_CODES`` (``--help`` lists them).

It imports no ROS package: it runs from a plain pip install.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
import os
import sys

from screw_calib.core.constants import GRAVITY_MODES
from screw_calib.core.errors import exit_code_help, ExitCode, HelpFormatter, UsageError

#: Exit codes of ``identify``.
EXIT_CODES = (ExitCode.OK, ExitCode.USAGE, ExitCode.BAG, ExitCode.DATA, ExitCode.MODEL,
              ExitCode.OUTPUT, ExitCode.INTERRUPTED, ExitCode.INTERNAL)

EPILOG = exit_code_help(EXIT_CODES, {
    ExitCode.OK: 'calibration written; warnings, if any, are printed and stored in the file',
    ExitCode.INTERNAL: 'SCREW_CALIB_DEBUG=1 shows the traceback',
    ExitCode.OUTPUT: 'the calibration or URDF file'}) + """

example:
  screw-calib identify bags/calibration_run -o calibration.yaml --joints j1,j2,j3,j4,j5,j6
"""


def build_parser(prog: str = 'identify') -> argparse.ArgumentParser:
    """Return the argument parser of ``identify`` (``prog`` is the name shown in usage)."""
    parser = argparse.ArgumentParser(
        prog=prog, formatter_class=HelpFormatter,
        description='Identify joint screw axes from a rosbag2 bag of one-joint-at-a-time arcs '
                    '(tip IMU + joint encoders) and write a calibration YAML.',
        epilog=EPILOG)
    parser.add_argument('bag', metavar='BAG',
                        help='rosbag2 folder (MCAP or sqlite3), or a .mcap/.db3 file')
    parser.add_argument('-o', '--output', required=True, metavar='calibration.yaml',
                        help='calibration file to write')
    parser.add_argument('--imu-topic', default='/imu/data_raw',
                        help='sensor_msgs/msg/Imu topic (default: %(default)s)')
    parser.add_argument('--joint-topic', default='/joint_states',
                        help='sensor_msgs/msg/JointState topic (default: %(default)s)')
    parser.add_argument('--joints', default=None, metavar='j1,j2,...',
                        help='chain order, base first (default: names of the first '
                             'JointState message)')
    parser.add_argument('--gravity', choices=GRAVITY_MODES, default='auto',
                        help="gravity model: 'off' for microgravity (default: %(default)s, "
                             'detected from the rest accelerometer magnitude)')
    parser.add_argument('--method', choices=('screw', 'thesis'), default='screw',
                        help="'screw' (this package) or 'thesis' (the published recipe, for "
                             'comparison) (default: %(default)s)')
    parser.add_argument('--urdf', default=None, metavar='out.urdf',
                        help='also write a URDF of the identified chain')
    parser.add_argument('--report', default=None, metavar='report.html',
                        help='also write an HTML report (figures of the recording, the fit, '
                             'the chain, the tip uncertainty and the warnings)')
    parser.add_argument('--imu-calibration', default=None, metavar='calibration.yaml',
                        help='apply the IMU calibration (imu.calibration, from an IMU pass) of '
                        'an earlier calibration file instead of looking for a pass in the bag')
    parser.add_argument('--quiet', action='store_true',
                        help='print only warnings and errors (no table, no progress)')
    return parser


def parse_joints(text: str | None) -> tuple[str, ...] | None:
    """Split a ``--joints`` value into names; UsageError on empty or repeated names."""
    if text is None:
        return None
    names = tuple(part.strip() for part in text.split(','))
    if not names or any(not name for name in names):
        raise UsageError(f'--joints: expected comma-separated names like j1,j2, got {text!r}')
    if len(set(names)) != len(names):
        raise UsageError(f'--joints: expected unique names, got {text!r}')
    return names


#: The variables OpenBLAS (numpy's BLAS) reads its thread count from, in its order.
BLAS_THREAD_VARIABLES = ('OPENBLAS_NUM_THREADS', 'GOTO_NUM_THREADS', 'OMP_NUM_THREADS')


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """
    Load numpy inside this block with one BLAS thread, unless the environment sets a count.

    identify's products are small: BLAS worker threads add CPU time (0.2 s of 1.9 s in
    ``benchmarks/bench_identify_speed.py``) and, on a shared machine, wall time. OpenBLAS reads
    the count once, when numpy loads, so a process that has loaded numpy already (a caller
    running ``main`` in-process) keeps its own; the environment is restored on exit.

    """
    if 'numpy' in sys.modules or any(name in os.environ for name in BLAS_THREAD_VARIABLES):
        yield
        return
    os.environ['OPENBLAS_NUM_THREADS'] = '1'
    try:
        yield
    finally:
        del os.environ['OPENBLAS_NUM_THREADS']


def main(args: list[str] | None = None) -> int:
    """
    Entry point; ``args`` is the full argument vector including the program name.

    Returns
    -------
    int
        Exit code (see the module docstring).

    """
    argv = list(sys.argv if args is None else args)
    prog = os.path.basename(argv[0]) if argv and argv[0] else 'identify'
    parser = build_parser(prog if prog.startswith(('screw-calib', 'identify')) else 'identify')
    try:
        options = parser.parse_args(argv[1:])
    except SystemExit as exit_:  # argparse: --help (0) or a usage error (2)
        return int(exit_.code or 0)
    try:
        joints = parse_joints(options.joints)
    except UsageError as err:
        parser.print_usage(sys.stderr)
        print(f'identify: error: {err}', file=sys.stderr)
        return ExitCode.USAGE
    # The bag reader, the identification and the report load for a run only, not for --help.
    with single_threaded_blas():
        from screw_calib.commands.identify_run import run_and_report
    return run_and_report(options, joints)


if __name__ == '__main__':
    sys.exit(main())
