"""
The calibration report (one self-contained ``report.html``) and the terminal progress line.

Imports ``core`` only (never ROS, no plotting library: the figures are SVG written by
``report.svg``), so importing this package costs next to nothing.
"""

import importlib
from typing import Any

from screw_calib.report.advice import advice_for
from screw_calib.report.inputs import accuracy_section, envelope, ReportInputs
from screw_calib.report.progress import (
    MOTION_PHASES, ProgressLine, ProgressSnapshot, REDRAW_INTERVAL_S, RUN_PHASES, RunProgress)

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

#: Loaded on first use (``__getattr__``): the renderer and its figure modules serve a report
#: only, and ``identify`` without ``--report`` or a progress line need not import them.
LAZY_NAMES = {'render_report': 'screw_calib.report.render',
              'write_report': 'screw_calib.report.render'}


def __getattr__(name: str) -> Any:
    """Import a name of ``LAZY_NAMES`` from its module on first access."""
    if name in LAZY_NAMES:
        value = getattr(importlib.import_module(LAZY_NAMES[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
