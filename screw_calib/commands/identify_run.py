"""
The work of ``identify`` once its command line is parsed: read, identify, write, report.

``screw_calib.commands.identify`` is the command line; this module holds what it runs, for
callers that identify a bag in-process (``run_identify``).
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

from screw_calib import __version__
from screw_calib.core.constants import S_PER_NS
from screw_calib.core.description import urdf_from_model
from screw_calib.core.errors import exit_code_for, EXIT_CODE_MEANINGS, ExitCode, ScrewCalibError
from screw_calib.core.identification import (
    assess_accuracy, IdentificationConfig, identify_recording)
from screw_calib.io import (
    identification_metadata, load_bag, read_imu_calibration, write_calibration)
from screw_calib.report import ProgressLine, ReportInputs
import yaml


@dataclass(frozen=True)
class IdentifyOutcome:
    """
    What one run produced (for callers that run ``identify`` in-process).

    ``accuracy`` is the ``AccuracyEstimate`` written as the calibration's ``accuracy:``.
    """

    result: Any
    read: Any
    output: Path
    urdf: Path | None
    timings_s: dict[str, float]
    report: Path | None = None
    accuracy: Any = None


def format_vector(values: Sequence[float], scale: float = 1.0, digits: int = 4) -> str:
    """Format ``values`` (times ``scale``) as ``[+1.0000, ...]``."""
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
        lines.append(f'{joint.name:<12} {format_vector(joint.axis):<29} '
                     f'{format_vector(joint.point, 1000.0, 2):<30} {arcs:>4d} '
                     f'{residual:>8.4f} {axis_std:>9.4f} {point_std:>8.3f}  {notes}')
    return '\n'.join(lines)


def order_and_verification_lines(result: Any) -> list[str]:
    """One line on where the chain order came from, one on the verification residuals."""
    lines = []
    order = getattr(result, 'order', None)
    if order is not None:
        names = ', '.join(order.order)
        if order.source == 'data':
            lines.append(f'chain order from the data: {names} (confidence '
                         f'{order.confidence:.2f} over {order.informative_s:.1f} s with two or '
                         f'more joints away from home)')
        elif order.source == 'given' and order.best is not None:
            agree = 'agrees' if order.best.order == order.order else 'DISAGREES'
            lines.append(f'chain order as given: {names}; the data {agree} (confidence '
                         f'{order.confidence:.2f})')
        else:
            lines.append(f'chain order: {names}; {order.note}')
    verification = getattr(result, 'verification', None)
    if verification is not None and verification.available:
        parts = []
        if verification.holds and verification.gravity_modelled:
            parts.append(f'{len(verification.holds)} holds, gravity direction error RMS '
                         f'{verification.orientation_error_deg_rms:.3f} deg (max '
                         f'{verification.orientation_error_deg_max:.3f})')
        if verification.moves:
            parts.append(f'{len(verification.moves)} multi-joint moves, residual RMS '
                         f'{verification.rate_residual_rms:.4f} rad/s and '
                         f'{verification.specific_force_residual_rms:.3f} m/s2')
        lines.append('verification: ' + '; '.join(parts))
    return lines


def run_identify(bag: str | Path, output: str | Path, imu_topic: str = '/imu/data_raw',
                 joint_topic: str = '/joint_states', joints: Sequence[str] | None = None,
                 gravity: str = 'auto', method: str = 'screw', urdf: str | Path | None = None,
                 progress: ProgressLine | None = None,
                 report: str | Path | None = None,
                 imu_calibration: str | Path | None = None) -> IdentifyOutcome:
    """
    Read the bag, identify, write the calibration (and URDF, and HTML report); raise on failure.

    ``progress`` is the progress line to show (default: none shown); ``imu_calibration`` a
    calibration file whose IMU calibration is applied (``read_imu_calibration``).

    Raises
    ------
    BagError, DataError, ModelError
        Bad bag or data (see ``load_bag`` and ``identify_recording``).
    OSError
        An output file cannot be written.

    """
    if progress is None:
        progress = ProgressLine('identify', enabled=False)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    progress.start('reading bag', total=None)
    read = load_bag(bag, imu_topic, joint_topic, joints)
    timings['read_s'] = time.perf_counter() - start
    earlier = None if imu_calibration is None else read_imu_calibration(imu_calibration)
    config = IdentificationConfig(gravity=gravity, method=method,
                                  joint_order=tuple(joints) if joints else None,
                                  fit_traces=report is not None, imu_calibration=earlier)
    progress.start('identifying')
    mark = time.perf_counter()
    result = identify_recording(read.recording, config, progress)
    timings['identify_s'] = time.perf_counter() - mark
    progress.done()
    mark = time.perf_counter()
    _, accuracy = assess_accuracy(result, read.recording, config)
    timings['accuracy_s'] = time.perf_counter() - mark
    mark = time.perf_counter()
    metadata = identification_metadata(result, read.recording, read.warnings, Path(bag),
                                       imu_topic, joint_topic, 'identify', accuracy)
    written = write_calibration(output, result.model, metadata)
    urdf_path = None
    if urdf is not None:
        urdf_path = Path(urdf)
        text = urdf_from_model(result.model)
        urdf_path.parent.mkdir(parents=True, exist_ok=True)
        urdf_path.write_text(text, encoding='utf-8')
    timings['write_s'] = time.perf_counter() - mark
    report_path = None
    if report is not None:
        mark = time.perf_counter()
        report_path = write_identify_report(report, result, read, Path(bag), progress,
                                            written)
        timings['report_s'] = time.perf_counter() - mark
    timings['total_s'] = time.perf_counter() - start
    return IdentifyOutcome(result, read, written, urdf_path, timings, report_path, accuracy)


def write_identify_report(path: str | Path, result: Any, read: Any, bag: Path,
                          progress: ProgressLine, calibration: Path | None = None) -> Path:
    """Write the HTML report of one identification (``calibration``: the file written)."""
    from screw_calib.report import write_report  # the renderer loads for a report only

    progress.start('writing report', total=None)
    document = None
    if calibration is not None:
        document = yaml.safe_load(Path(calibration).read_text(encoding='utf-8'))
    inputs = ReportInputs(result, read.recording, str(bag), f'screw_calib {__version__} identify',
                          tuple(read.warnings) + tuple(result.warnings), calibration=document)
    written = write_report(path, inputs)
    progress.done()
    return written


def run_and_report(options: argparse.Namespace, joints: tuple[str, ...] | None) -> int:
    """Run ``identify`` with parsed options; print the outcome and return the exit code."""
    progress = ProgressLine('identify', sys.stderr, not options.quiet)
    try:
        outcome = run_identify(options.bag, options.output, options.imu_topic,
                               options.joint_topic, joints, options.gravity, options.method,
                               options.urdf, progress, options.report, options.imu_calibration)
    except (ScrewCalibError, OSError, KeyboardInterrupt) as err:
        progress.done()
        code = exit_code_for(err)
        if code == ExitCode.INTERRUPTED:
            print('identify: interrupted', file=sys.stderr)
        else:
            # 'bag error', 'data error', ...: the table's name of the code
            kind = EXIT_CODE_MEANINGS[code].split(':')[0]
            if code == ExitCode.INTERNAL:
                kind = f'internal error ({type(err).__name__})'
            elif code == ExitCode.DATA:
                kind = f'{kind} ({type(err).__name__})'
            print(f'identify: {kind}: {err}', file=sys.stderr)
        return code
    except Exception as err:  # a bug: say so in one line unless debugging
        progress.done()
        if os.environ.get('SCREW_CALIB_DEBUG'):
            raise
        print(f'identify: internal error ({type(err).__name__}: {err}); please report it '
              '(SCREW_CALIB_DEBUG=1 shows the traceback)', file=sys.stderr)
        return ExitCode.INTERNAL
    result, read, accuracy = outcome.result, outcome.read, outcome.accuracy
    warnings = tuple(read.warnings) + tuple(result.warnings) + tuple(accuracy.warnings)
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
        for line in order_and_verification_lines(result):
            print(line)
        print(f'estimated tip RMS error: {accuracy.tip_rms_mm:.3f} mm (the basis: in the '
              f'calibration file, accuracy:)')
        if result.skipped_intervals:
            print(f'skipped {len(result.skipped_intervals)} intervals (several joints moving '
                  'or unusable); listed in the calibration metadata')
        extras = [str(path) for path in (outcome.urdf, outcome.report) if path is not None]
        print(f'wrote {outcome.output}' + ''.join(f' and {path}' for path in extras) +
              f' in {outcome.timings_s["total_s"]:.2f} s')
    for text in warnings:
        print(f'identify: warning: {text}', file=sys.stderr)
    return ExitCode.OK
