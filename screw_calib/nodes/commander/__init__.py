"""
The trajectory commander: one joint at a time through calibration arcs, then verification.

``config`` (ROS parameters -> ``CommanderConfig``), ``plan`` (the plan within the limits, the
move to home, the verification motion), ``arm_link`` (the arm's topics), ``runner``
(``TrajectoryCommander``: the run, phase by phase) and ``outcome`` (how a run ends, with its
exit code). The executable is ``screw_calib.nodes.trajectory_commander``.
"""

from screw_calib.nodes.commander.arm_link import ArmLink
from screw_calib.nodes.commander.config import CommanderConfig, config_from_parameters, PARAMETERS
from screw_calib.nodes.commander.outcome import (
    CommanderResult, EXIT_CODE_BY_OUTCOME, MotionAbort, Outcome)
from screw_calib.nodes.commander.plan import (
    describe_plan, home_move, HomeMove, plan_within_limits, verification_within_limits)
from screw_calib.nodes.commander.runner import TrajectoryCommander

__all__ = [
    'ArmLink', 'CommanderConfig', 'CommanderResult', 'config_from_parameters', 'describe_plan',
    'EXIT_CODE_BY_OUTCOME', 'home_move', 'HomeMove', 'MotionAbort', 'Outcome', 'PARAMETERS',
    'plan_within_limits', 'TrajectoryCommander', 'verification_within_limits',
]
