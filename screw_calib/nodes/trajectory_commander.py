"""
Executable ``trajectory_commander``: drives one joint at a time through calibration arcs.

``TrajectoryCommander`` (``screw_calib.nodes.commander``, usable in any process with a node)
plans the motion with ``screw_calib.core.planning`` (``ArcProtocol`` from rest to rest, at every
speed of ``periods_s``), refuses a plan that leaves the position, velocity or acceleration
limits before anything moves, then sends one ``trajectory_msgs/JointTrajectory`` per joint
window to ``/joint_trajectory_controller/joint_trajectory`` and watches ``/joint_states`` (and
``/imu/data_raw``) while the arm moves:

- no JointState (or IMU) message for ``watchdog_timeout_s`` of wall time: abort, hold;
- measured position further than ``tracking_error_limit_rad`` from the plan: abort, hold;
- cancel (SIGINT/SIGTERM): hold.

Holding sends a single-point trajectory at the last measured position. Progress is logged as
"joint k of n, arc i of m". The outcome is an ``Outcome`` enum.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import rclpy
from rclpy.node import Node

from screw_calib.core.errors import (
    exit_code_for, exit_code_help, ExitCode, HelpFormatter, ScrewCalibError)
from screw_calib.nodes.commander import (
    config_from_parameters, describe_plan, Outcome, PARAMETERS, TrajectoryCommander)
from screw_calib.nodes.ros import (
    BackgroundExecutor, declare_parameters, init_rclpy, overrides_list, parse_cli)

NODE_NAME = 'trajectory_commander'
CONFIG_FILE = 'calibrate.yaml'


class TrajectoryCommanderNode(Node):
    """Node holding the commander's parameters and a ``TrajectoryCommander``."""

    def __init__(self, **overrides: Any) -> None:
        """Declare parameters (``overrides`` replace defaults) and build the commander."""
        super().__init__(NODE_NAME, parameter_overrides=overrides_list(overrides))
        self.config = config_from_parameters(declare_parameters(self, PARAMETERS))
        self.commander = TrajectoryCommander(self, self.config)

    def destroy_node(self) -> None:
        """Release the commander, then destroy."""
        self.commander.destroy()
        super().destroy_node()


#: Exit codes of ``trajectory_commander``.
EXIT_CODES = (ExitCode.OK, ExitCode.USAGE, ExitCode.NO_ARM, ExitCode.PLAN_REFUSED,
              ExitCode.DATA_STOPPED, ExitCode.TRACKING_ERROR, ExitCode.INTERRUPTED,
              ExitCode.INTERNAL)


def build_parser() -> argparse.ArgumentParser:
    """Command-line options (ROS parameters can also be given with ``--ros-args -p``)."""
    parser = argparse.ArgumentParser(
        prog='trajectory_commander', formatter_class=HelpFormatter,
        description='Drive one joint at a time through calibration arcs (parameters in '
        'config/calibrate.yaml, section trajectory_commander).',
        epilog=exit_code_help(EXIT_CODES, {ExitCode.OK: 'motion done, or dry run',
                                           ExitCode.INTERRUPTED: 'arm held'}))
    parser.add_argument('--dry-run', action='store_true', help='print the plan, move nothing')
    return parser


def main(args: list[str] | None = None) -> int:
    """
    Entry point; ``args`` is the full argument vector including the program name.

    Returns
    -------
    int
        Exit code (``EXIT_CODES``, listed by ``--help``).

    """
    argv = list(sys.argv if args is None else args)
    options = parse_cli(build_parser(), argv)
    shutdown = init_rclpy(argv, CONFIG_FILE)
    node = None
    # Single-threaded: the node's only executor callbacks are its parameter services (the
    # sensors are drained raw by the commander's own loop).
    executor = BackgroundExecutor(num_threads=1, prog='trajectory_commander')
    try:
        node = TrajectoryCommanderNode(**({'dry_run': True} if options.dry_run else {}))
        executor.add_node(node)
        executor.start()
        result = node.commander.run(shutdown.event)
        print(f'trajectory_commander: {result.outcome.name}: {result.message}')
        if result.outcome == Outcome.DRY_RUN and result.plan is not None:
            print(describe_plan(result.plan, result.joint_names, result.verification))
        return result.exit_code
    except ScrewCalibError as err:
        print(f'trajectory_commander: error: {err}', file=sys.stderr)
        return exit_code_for(err)
    finally:
        # Executor first (no callback may run on a destroyed node), then the node, then rclpy.
        executor.stop()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        shutdown.restore()


if __name__ == '__main__':
    sys.exit(main())
