"""
What ``calibrate`` writes into its output folder, and the folder's checks before a run.

calibration.yaml, robot.urdf, report.md and report.html; an earlier run's results are removed
only with ``--overwrite``.
"""

from __future__ import annotations

import datetime
from pathlib import Path
import shutil
from typing import Any

from screw_calib import __version__
from screw_calib.commands.identify_run import joint_table, order_and_verification_lines
from screw_calib.core.description import urdf_from_model
from screw_calib.core.errors import ExitCode
from screw_calib.core.kinematics import (
    aligned_tip_rms_error_mm, axis_errors_deg, point_errors_mm, tip_rms_error_mm)
from screw_calib.io import identification_metadata, write_calibration
from screw_calib.nodes.calibration.options import CalibrateError
from screw_calib.report import ReportInputs, write_report
import yaml


def truth_errors(model: Any, truth: Any) -> dict[str, Any]:
    """
    Errors of an identified model against the true one (mock arm).

    Returns
    -------
    dict
        ``tip_rms_mm`` (float), ``aligned_tip_rms_mm`` (float: after the best rotation of the
        identified reference frame, the IMU's sensing axes at home, onto the true one) and per
        joint ``axis_deg`` / ``point_mm`` lists.

    """
    return {'tip_rms_mm': float(tip_rms_error_mm(model, truth)),
            'aligned_tip_rms_mm': float(aligned_tip_rms_error_mm(model, truth)),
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
        lines += [''] + [f'- {line}' for line in order_and_verification_lines(result)]
        if result.warnings:
            lines += ['', '## Warnings', ''] + [f'- {w}' for w in result.warnings]
    if errors is not None and result is not None:
        lines += ['', '## Error against the mock arm ground truth', '',
                  f'Tip RMS position error: **{errors["tip_rms_mm"]:.3f} mm** (200 random poses '
                  'within +-0.5 rad of home); '
                  f'**{errors["aligned_tip_rms_mm"]:.3f} mm** after the best rotation of the '
                  "identified reference frame (the IMU's sensing axes) onto the true one.", '',
                  '| joint | axis error [deg] | point error [mm] |', '|---|---|---|']
        for joint, axis, point in zip(result.model.names, errors['axis_deg'],
                                      errors['point_mm']):
            lines.append(f'| {joint} | {axis:.4f} | {point:.3f} |')
    lines += ['', '## Files', '', f'- `{output / "calibration.yaml"}`',
              f'- `{output / "robot.urdf"}`', f'- `{output / "bag"}` (rosbag2 MCAP)']
    return '\n'.join(lines) + '\n'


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


def prepare_output(output: Path, overwrite: bool) -> None:
    """
    Create ``output`` (cleared of an earlier run's results with ``overwrite``), writable.

    Raises
    ------
    CalibrateError
        ``OUTPUT``: a bag from an earlier run is there (without ``overwrite``), or the folder
        cannot be written.

    """
    try:
        output.mkdir(parents=True, exist_ok=True)
        if overwrite:
            remove_previous_results(output)
        if (output / 'bag').exists():
            raise CalibrateError(ExitCode.OUTPUT, f'--output: {output / "bag"} already exists; '
                                 'choose a new folder or pass --overwrite')
        (output / '.write_test').write_text('', encoding='utf-8')
        (output / '.write_test').unlink()
    except OSError as err:
        raise CalibrateError(ExitCode.OUTPUT, f'--output {output}: cannot write there: {err}') \
            from err


def write_results(output: Path, result: Any, read: Any, motion: Any, summary: Any,
                  errors: dict[str, Any] | None, bag: Path, topics: tuple[str, str],
                  accuracy: Any = None) -> None:
    """Write calibration.yaml (with the ``accuracy`` section), robot.urdf and report.md."""
    try:
        metadata = identification_metadata(result, read.recording, read.warnings, bag,
                                           topics[0], topics[1], 'calibrate', accuracy)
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
    """Write report.html beside calibration.yaml (read back for its accuracy section)."""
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
        truth_tip_rms_mm=None if errors is None else float(errors['tip_rms_mm']),
        calibration=yaml.safe_load((path.parent / 'calibration.yaml').read_text('utf-8'))))
