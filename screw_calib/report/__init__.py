"""
The calibration report (one self-contained ``report.html``) and the terminal progress line.

Imports ``core`` only (never ROS, no plotting library: the figures are SVG written by
``report.svg``), so importing this package costs next to nothing.
"""

from screw_calib.report.advice import advice_for
from screw_calib.report.inputs import accuracy_section, envelope, ReportInputs
from screw_calib.report.progress import (
    MOTION_PHASES, ProgressLine, ProgressSnapshot, REDRAW_INTERVAL_S, RUN_PHASES, RunProgress)
from screw_calib.report.render import render_report, write_report

__all__ = [
    'accuracy_section',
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
