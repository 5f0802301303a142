"""
Exception types raised by screw_calib.

Every error says which argument or input is wrong and what was expected versus what was
received. Callers catch ``ScrewCalibError`` to handle any of them. Every executable of the
package exits with a code of ``ExitCode``, chosen for an error by ``exit_code_for``.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
import enum
import textwrap


class ScrewCalibError(Exception):
    """Base class of every error raised by screw_calib."""


class ModelError(ScrewCalibError, ValueError):
    """An arm model, joint or calibration file is malformed."""


class ShapeError(ScrewCalibError, ValueError):
    """An array argument has the wrong shape or dtype."""


class DataError(ScrewCalibError, ValueError):
    """Recorded data are unusable: NaN/Inf, too short, out of order, inconsistent."""


class ObservabilityError(DataError):
    """The recording does not contain enough motion to identify the requested quantity."""


class BagError(ScrewCalibError):
    """A rosbag2 recording is missing, truncated, corrupt or lacks a required topic."""


class PlanningError(ScrewCalibError, ValueError):
    """A requested motion would violate position, velocity or acceleration limits."""


class ConvergenceError(ScrewCalibError):
    """An iterative solver (e.g. inverse kinematics) did not converge."""


class EngineError(ScrewCalibError):
    """The identification engine's worker process failed, died or did not answer in time."""


class UsageError(ScrewCalibError, ValueError):
    """A command-line option or ROS parameter is invalid."""


class DeliveryError(ScrewCalibError):
    """Subscribers did not appear, or did not take the messages, within the allowed time."""


# --- exit codes ----------------------------------------------------------------------------------

class ExitCode(enum.IntEnum):
    """Process exit codes, the same for every executable of the package."""

    OK = 0
    INTERNAL = 1
    USAGE = 2
    BAG = 3
    DATA = 4
    OUTPUT = 5
    MODEL = 6
    NO_ARM = 7
    PLAN_REFUSED = 8
    DATA_STOPPED = 9
    TRACKING_ERROR = 10
    NOT_DELIVERED = 11
    VERIFICATION_FAILED = 12
    INTERRUPTED = 130


#: Width of the exit-code lines in ``--help`` texts [characters].
HELP_WIDTH = 79

#: What each exit code means (``--help`` texts list them from here).
EXIT_CODE_MEANINGS = {
    ExitCode.OK: 'done',
    ExitCode.INTERNAL: 'internal error (a bug: please report it)',
    ExitCode.USAGE: 'usage error: bad command-line option or ROS parameter',
    ExitCode.BAG: 'bag error: missing, unreadable, truncated or corrupt bag, missing topic, '
                  'wrong message type, or a bag that cannot be written',
    ExitCode.DATA: 'data error: too many NaN/Inf, stray-stamp or dropped samples, clock jumps, '
                   'a joint that never moves alone or is mostly clipped, arcs too small to '
                   'observe',
    ExitCode.OUTPUT: 'output error: a result file or folder cannot be written',
    ExitCode.MODEL: 'model error: invalid arm model, calibration file or model parameter',
    ExitCode.NO_ARM: 'arm not found: a sensor topic did not appear in time, or the mock arm '
                     'failed to start',
    ExitCode.PLAN_REFUSED: 'motion refused: the plan leaves the position, velocity or '
                           'acceleration limits (nothing moved)',
    ExitCode.DATA_STOPPED: 'motion aborted: JointState or IMU data stopped (arm held)',
    ExitCode.TRACKING_ERROR: 'motion aborted: a joint left the plan by more than the tracking '
                             'limit (arm held)',
    ExitCode.NOT_DELIVERED: 'delivery error: subscribers missing, or messages not '
                            'acknowledged in time',
    ExitCode.VERIFICATION_FAILED: 'verification failed: the orientation error of the '
                                  'verification motion is far above what the covariance of '
                                  'the calibration predicts (calibration written; only with '
                                  '--fail-on-verification)',
    ExitCode.INTERRUPTED: 'interrupted by SIGINT/SIGTERM before the work was done',
}

#: Exit code of an error, by exception type; the first matching entry wins.
EXIT_CODE_BY_ERROR: tuple[tuple[type[BaseException], ExitCode], ...] = (
    (BagError, ExitCode.BAG),
    (DataError, ExitCode.DATA),
    (ModelError, ExitCode.MODEL),
    (PlanningError, ExitCode.PLAN_REFUSED),
    (UsageError, ExitCode.USAGE),
    (DeliveryError, ExitCode.NOT_DELIVERED),
    (OSError, ExitCode.OUTPUT),
    (KeyboardInterrupt, ExitCode.INTERRUPTED),
)


def exit_code_for(error: BaseException) -> ExitCode:
    """Return the exit code of ``error`` (``INTERNAL`` for a type the table does not name)."""
    for kind, code in EXIT_CODE_BY_ERROR:
        if isinstance(error, kind):
            return code
    return ExitCode.INTERNAL


def exit_code_help(codes: Iterable[ExitCode], notes: dict[ExitCode, str] | None = None) -> str:
    """
    Return the ``exit codes:`` block of a ``--help`` text, from the table.

    Parameters
    ----------
    codes : iterable of ExitCode
        The codes the executable can return (listed in numeric order).
    notes : dict of ExitCode to str, optional
        What the code means for this executable, appended in parentheses.

    """
    notes = notes or {}
    lines = ['exit codes:']
    for code in sorted(set(codes)):
        text = EXIT_CODE_MEANINGS[code]
        if code in notes:
            text = (f'{text[:-1]}; {notes[code]})' if text.endswith(')')
                    else f'{text} ({notes[code]})')
        lines.append(textwrap.fill(f'{int(code):<4} {text}',
                                   width=HELP_WIDTH, initial_indent='  ',
                                   subsequent_indent=' ' * 7))
    return '\n'.join(lines)


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """
    ``--help`` layout of the executables: paragraphs wrapped, line-structured texts kept.

    A text without line breaks (a description) is wrapped to the terminal; one with line
    breaks (the ``exit_code_help`` epilog, examples) keeps its lines.

    """

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if '\n' in text:
            return super()._fill_text(text, width, indent)
        return argparse.HelpFormatter._fill_text(self, text, width, indent)
