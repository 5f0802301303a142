"""How a commander run ends: the ``Outcome``, its exit code and the ``CommanderResult``."""

from __future__ import annotations

from dataclasses import dataclass
import enum

from screw_calib.core.errors import ExitCode
from screw_calib.core.planning import CalibrationPlan, VerificationPlan


class Outcome(enum.Enum):
    """How a calibration motion ended."""

    SUCCEEDED = 'succeeded'
    DRY_RUN = 'dry_run'
    NO_ARM = 'no_arm'
    ABORTED_DATA_TIMEOUT = 'aborted_data_timeout'
    ABORTED_TRACKING_ERROR = 'aborted_tracking_error'
    REFUSED_LIMITS = 'refused_limits'
    CANCELLED = 'cancelled'


#: Process exit code per outcome (``calibrate`` exits with the same codes).
EXIT_CODE_BY_OUTCOME = {
    Outcome.SUCCEEDED: ExitCode.OK, Outcome.DRY_RUN: ExitCode.OK,
    Outcome.NO_ARM: ExitCode.NO_ARM, Outcome.REFUSED_LIMITS: ExitCode.PLAN_REFUSED,
    Outcome.ABORTED_DATA_TIMEOUT: ExitCode.DATA_STOPPED,
    Outcome.ABORTED_TRACKING_ERROR: ExitCode.TRACKING_ERROR,
    Outcome.CANCELLED: ExitCode.INTERRUPTED}

#: Outcomes after which the arm is told to hold where it is.
HOLD_OUTCOMES = (Outcome.ABORTED_DATA_TIMEOUT, Outcome.ABORTED_TRACKING_ERROR, Outcome.CANCELLED)


@dataclass(frozen=True)
class CommanderResult:
    """
    What a ``TrajectoryCommander.run`` did.

    Attributes
    ----------
    outcome : Outcome
    message : str
        Human-readable reason (the error for aborts and refusals).
    plan : CalibrationPlan or None
        The plan (None if it could not be made).
    joint_names : tuple of str
        Joints of the plan, in plan order.
    start_stamp_ns, end_stamp_ns : int
        Arm-clock stamps of the motion (0 if nothing moved).
    max_tracking_error_rad : float
        Largest measured deviation from the plan.
    verification : VerificationPlan or None
        The verification motion run after the arcs (None: turned off or not planned).

    """

    outcome: Outcome
    message: str
    plan: CalibrationPlan | None = None
    joint_names: tuple[str, ...] = ()
    start_stamp_ns: int = 0
    end_stamp_ns: int = 0
    max_tracking_error_rad: float = 0.0
    verification: VerificationPlan | None = None

    @property
    def exit_code(self) -> ExitCode:
        """Process exit code of the outcome."""
        return EXIT_CODE_BY_OUTCOME[self.outcome]


class MotionAbort(Exception):
    """Unwind a run with its outcome and a message (raised by every phase)."""

    def __init__(self, outcome: Outcome, message: str) -> None:
        """Keep the outcome."""
        super().__init__(message)
        self.outcome = outcome
