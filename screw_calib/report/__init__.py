"""
The calibration report (one self-contained ``report.html``) and the terminal progress line.

Imports ``core`` and ``io`` only (never ROS). The plotting library is imported by
``render_report`` itself, so that importing this package costs nothing.
"""

from screw_calib.report.advice import advice_for
from screw_calib.report.inputs import envelope, ReportInputs
from screw_calib.report.progress import (
    MOTION_PHASES, ProgressLine, ProgressSnapshot, REDRAW_INTERVAL_S, RUN_PHASES, RunProgress)
from screw_calib.report.render import render_report, write_report

__all__ = [
    'advice_for',
    'envelope',
    'MOTION_PHASES',
    'ProgressLine',
    'ProgressSnapshot',
    'REDRAW_INTERVAL_S',
    'RUN_PHASES',
    'RunProgress',
    'ReportInputs',
    'render_report',
    'write_report',
]
