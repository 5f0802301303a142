"""
Executable ``identify``: joint screws from a recorded rosbag2 bag, written as calibration YAML.

``screw-calib identify BAG -o calibration.yaml`` (or ``ros2 run screw_calib identify ...``) reads
the IMU and JointState topics of BAG (MCAP or sqlite3; header stamps are the time base),
identifies every joint's screw, prints a per-joint table and the clock lag, and writes the
calibration file (optionally a URDF too).

Exit codes
----------
0  calibration written (warnings, if any, are printed and stored in the file)
1  internal error (a bug: please report it; set SCREW_CALIB_DEBUG=1 for the traceback)
2  usage error (bad option value, missing argument)
3  bag error: missing, unreadable, truncated or corrupt bag, missing topic, wrong type
4  data error: NaN/Inf, clock jumps, a joint that never moves alone, arcs too small to observe
5  output error: the calibration or URDF file cannot be written
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
import os
from pathlib import Path
import sys
import time
from typing import Any

from screw_calib.core.constants import GRAVITY_MODES, S_PER_NS

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_BAG = 3
EXIT_DATA = 4
EXIT_OUTPUT = 5

EPILOG = """exit codes:
  0  calibration written (warnings, if any, are printed and stored in the file)
  1  internal error (a bug; SCREW_CALIB_DEBUG=1 shows the traceback)
  2  usage error
  3  bag error: missing/unreadable/truncated/corrupt bag, missing topic, wrong message type
  4  data error: NaN/Inf, clock jump, joint never moving alone, arcs too small to observe
  5  output error: the calibration or URDF file cannot be written

example:
  screw-calib identify bags/calibration_run -o calibration.yaml --joints j1,j2,j3,j4,j5,j6
"""


class UsageError(Exception):
    """A command-line value is invalid (exit code 2)."""


def build_parser(prog: str = 'identify') -> argparse.ArgumentParser:
    """Return the argument parser of ``identify`` (``prog`` is the name shown in usage)."""
    parser = argparse.ArgumentParser(
        prog=prog, formatter_class=argparse.RawDescriptionHelpFormatter,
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


@dataclass(frozen=True)
class IdentifyOutcome:
    """What one run produced (for callers that run ``identify`` in-process)."""

    result: Any
    read: Any
    output: Path
    urdf: Path | None
    timings_s: dict[str, float]
    report: Path | None = None


def _format_vector(values: Sequence[float], scale: float = 1.0, digits: int = 4) -> str:
    return '[' + ', '.join(f'{v * scale:+.{digits}f}' for v in values) + ']'


def joint_table(result: Any) -> str:
    """Per-joint table: axis, point [mm], arcs, residual, axis/point std, warnings."""
    header = (f'{"joint":<12} {"axis":<29} {"point [mm]":<30} {"arcs":>4} '
              f'{"resid":>8} {"axis std":>9} {"pt std":>8}  warnings')
    units = (f'{"":<12} {"(unit, reference frame)":<29} {"":<30} {"":>4} '
             f'{"[m/s2]":>8} {"[deg]":>9} {"[mm]":>8}')
    lines = [header, units]
    for joint in result.model.joints:
        quality = joint.quality
        arcs = quality.arcs if quality else 0
        residual = quality.residual_rms if quality else float('nan')
        axis_std = quality.axis_std_deg if quality else float('nan')
        point_std = quality.point_std_mm if quality else float('nan')
        notes = '; '.join(quality.warnings) if quality and quality.warnings else '-'
        lines.append(f'{joint.name:<12} {_format_vector(joint.axis):<29} '
                     f'{_format_vector(joint.point, 1000.0, 2):<30} {arcs:>4d} '
                     f'{residual:>8.4f} {axis_std:>9.4f} {point_std:>8.3f}  {notes}')
    return '\n'.join(lines)


def _metadata(result: Any, read: Any, bag: Path, imu_topic: str, joint_topic: str) -> dict:
    from screw_calib import __version__

    recording = read.recording
    duration = float((recording.imu_stamp_ns[-1] - recording.imu_stamp_ns[0]) * S_PER_NS)
    return {
        'tool': f'screw_calib {__version__} identify',
        'method': str(result.method),
        'source_bag': str(bag),
        'imu_topic': imu_topic,
        'joint_topic': joint_topic,
        'start_stamp_ns': int(result.start_stamp_ns),
        'duration_s': duration,
        'imu_samples': int(recording.imu_stamp_ns.size),
        'joint_samples': int(recording.joint_stamp_ns.size),
        'lag_s': float(result.lag_s),
        'gravity_detected': bool(result.gravity_detected),
        'gravity_magnitude': float(result.gravity_magnitude),
        'gravity_reference': [float(v) for v in result.gravity_reference],
        'skipped_intervals': [
            {'start_s': float(s.start_s), 'end_s': float(s.end_s),
             'joints': [str(j) for j in s.joints], 'reason': str(s.reason)}
            for s in result.skipped_intervals],
        'warnings': [str(w) for w in tuple(read.warnings) + tuple(result.warnings)],
    }


def run_identify(bag: str | Path, output: str | Path, imu_topic: str = '/imu/data_raw',
                 joint_topic: str = '/joint_states', joints: Sequence[str] | None = None,
                 gravity: str = 'auto', method: str = 'screw', urdf: str | Path | None = None,
                 progress: Any = None, report: str | Path | None = None) -> IdentifyOutcome:
    """
    Read the bag, identify, write the calibration (and URDF, and HTML report); raise on failure.

    ``progress`` is a ``screw_calib.report.progress.ProgressLine`` (default: none shown).

    Raises
    ------
    BagError, DataError
        Bad bag or data (see ``load_bag`` and ``identify_recording``).
    OSError
        An output file cannot be written.

    """
    from screw_calib.core.identification import IdentificationConfig, identify_recording
    from screw_calib.io import load_bag, write_calibration

    if progress is None:
        from screw_calib.report.progress import ProgressLine

        progress = ProgressLine('identify', enabled=False)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    progress.start('reading bag', total=None)
    read = load_bag(bag, imu_topic, joint_topic, joints)
    timings['read_s'] = time.perf_counter() - start
    config = IdentificationConfig(gravity=gravity, method=method,
                                  joint_order=tuple(joints) if joints else None)
    progress.start('identifying')
    mark = time.perf_counter()
    result = identify_recording(read.recording, config, progress)
    timings['identify_s'] = time.perf_counter() - mark
    progress.done()
    mark = time.perf_counter()
    metadata = _metadata(result, read, Path(bag), imu_topic, joint_topic)
    written = write_calibration(output, result.model, metadata)
    urdf_path = None
    if urdf is not None:
        from screw_calib.core.description import urdf_from_model

        urdf_path = Path(urdf)
        text = urdf_from_model(result.model)
        urdf_path.parent.mkdir(parents=True, exist_ok=True)
        urdf_path.write_text(text, encoding='utf-8')
    timings['write_s'] = time.perf_counter() - mark
    report_path = None
    if report is not None:
        mark = time.perf_counter()
        report_path = write_identify_report(report, result, read, Path(bag), progress)
        timings['report_s'] = time.perf_counter() - mark
    timings['total_s'] = time.perf_counter() - start
    return IdentifyOutcome(result, read, written, urdf_path, timings, report_path)


def write_identify_report(path: str | Path, result: Any, read: Any, bag: Path,
                          progress: Any) -> Path:
    """Write the HTML report of one identification (plotting is imported only here)."""
    from screw_calib import __version__
    from screw_calib.report import ReportInputs, write_report

    progress.start('writing report', total=None)
    inputs = ReportInputs(result, read.recording, str(bag), f'screw_calib {__version__} identify',
                          tuple(read.warnings) + tuple(result.warnings))
    written = write_report(path, inputs)
    progress.done()
    return written


def _urdf_available() -> bool:
    import importlib.util

    return importlib.util.find_spec('screw_calib.core.description.urdf') is not None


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
        if options.urdf is not None and not _urdf_available():
            raise UsageError('--urdf: URDF export (screw_calib.core.description.urdf) is not '
                             'available in '
                             'this installation')
    except UsageError as err:
        parser.print_usage(sys.stderr)
        print(f'identify: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    return _run(options, joints)


def _run(options: argparse.Namespace, joints: tuple[str, ...] | None) -> int:
    from screw_calib.core.errors import BagError, DataError, ModelError

    from screw_calib.report.progress import ProgressLine

    progress = ProgressLine('identify', sys.stderr, not options.quiet)
    try:
        outcome = run_identify(options.bag, options.output, options.imu_topic,
                               options.joint_topic, joints, options.gravity, options.method,
                               options.urdf, progress, options.report)
    except BagError as err:
        progress.done()
        print(f'identify: bag error: {err}', file=sys.stderr)
        return EXIT_BAG
    except (DataError, ModelError) as err:
        progress.done()
        kind = type(err).__name__
        print(f'identify: data error ({kind}): {err}', file=sys.stderr)
        return EXIT_DATA
    except OSError as err:
        progress.done()
        print(f'identify: output error: {err}', file=sys.stderr)
        return EXIT_OUTPUT
    except KeyboardInterrupt:
        progress.done()
        print('identify: interrupted', file=sys.stderr)
        return 130
    except Exception as err:  # a bug: say so in one line unless debugging
        progress.done()
        if os.environ.get('SCREW_CALIB_DEBUG'):
            raise
        print(f'identify: internal error ({type(err).__name__}: {err}); please report it '
              '(SCREW_CALIB_DEBUG=1 shows the traceback)', file=sys.stderr)
        return EXIT_INTERNAL
    result, read = outcome.result, outcome.read
    warnings = tuple(read.warnings) + tuple(result.warnings)
    if not options.quiet:
        recording = read.recording
        duration = (recording.imu_stamp_ns[-1] - recording.imu_stamp_ns[0]) * S_PER_NS
        print(f'bag: {options.bag} ({duration:.1f} s, {recording.imu_stamp_ns.size} IMU, '
              f'{recording.joint_stamp_ns.size} JointState messages; frame '
              f'{recording.imu_frame!r})')
        print(f'method: {result.method}; gravity: '
              f'{"modelled" if result.gravity_detected else "off (microgravity)"}'
              f'{f" ({result.gravity_magnitude:.3f} m/s2)" if result.gravity_detected else ""}'
              f'; IMU-vs-encoder lag: {result.lag_s * 1e3:+.3f} ms')
        print(joint_table(result))
        if result.skipped_intervals:
            print(f'skipped {len(result.skipped_intervals)} intervals (several joints moving '
                  'or unusable); listed in the calibration metadata')
        extras = [str(path) for path in (outcome.urdf, outcome.report) if path is not None]
        print(f'wrote {outcome.output}' + ''.join(f' and {path}' for path in extras) +
              f' in {outcome.timings_s["total_s"]:.2f} s')
    for text in warnings:
        print(f'identify: warning: {text}', file=sys.stderr)
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
