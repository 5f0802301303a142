"""
Command lines of the nodes: the program's own options apart from the ROS arguments.

A node's argv mixes its own options (argparse) with ROS arguments (``--ros-args ...``). This
module imports no ROS package unless there are ROS arguments to remove, so ``--help`` and usage
errors answer without loading rclpy.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence


def parse_cli(parser: argparse.ArgumentParser, argv: Sequence[str]) -> argparse.Namespace:
    """
    Parse the non-ROS arguments of ``argv`` (full vector incl. program name).

    ROS-style ``name:=value`` arguments outside ``--ros-args`` are left to ROS (``mock:=true``
    is handled by the caller).

    """
    # name:=value outside --ros-args is ROS's deprecated remap syntax; keep it away from rcl's
    # parser (it warns) and from argparse (the caller reads the ones it knows), unless it is the
    # value of an option (``--mock-param imu_profile:=consumer``).
    valued = {flag for action in parser._actions if action.nargs != 0
              for flag in action.option_strings}
    ros_items = ros_block_items(argv)
    args: list[str] = []
    protected: dict[str, str] = {}
    for k, item in enumerate(argv):
        if ':=' in item and item not in ros_items:
            if not ((k > 0 and argv[k - 1] in valued) or item.split('=', 1)[0] in valued):
                continue
            # An option's value: hidden from rcl, which would take it for a remap rule.
            placeholder = f'__screw_calib_value_{k}__'
            protected[placeholder] = item
            item = placeholder
        args.append(item)
    if '--ros-args' in args:
        # rclpy only where there are ROS arguments to remove: --help starts without it.
        from rclpy.utilities import remove_ros_args
        args = remove_ros_args(args)
    rest = [protected.get(a, a) for a in args[1:]]
    return parser.parse_args(rest)


def ros_block_items(argv: Sequence[str]) -> set[str]:
    """Return the arguments inside ``--ros-args ... [--]`` blocks."""
    inside = False
    items = set()
    for item in argv:
        if item == '--ros-args':
            inside = True
        elif item == '--' and inside:
            inside = False
        elif inside:
            items.add(item)
    return items
