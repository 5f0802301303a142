"""
Command lines of the nodes: ROS arguments apart from the program's own, default parameter files.

A node's argv mixes its own options (argparse) with ROS arguments (``--ros-args ...``); the
package's default parameter file (``config/<node>.yaml``) is loaded before the user's, so any
``--params-file`` or ``-p name:=value`` the user gives overrides it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from rclpy.utilities import remove_ros_args

ROS_PACKAGE = 'screw_calib'


def config_path(filename: str) -> Path:
    """Installed (colcon share/) or source-tree path of ``config/<filename>``."""
    try:
        candidate = Path(get_package_share_directory(ROS_PACKAGE)) / 'config' / filename
        if candidate.is_file():
            return candidate
    except (LookupError, ValueError, OSError):
        pass
    return Path(__file__).resolve().parents[3] / 'config' / filename


def ros_argv(argv: Sequence[str], config_file: str | None) -> list[str]:
    """
    Argument vector for ``rclpy.init`` with the default parameter file loaded first.

    The default file comes in its own ``--ros-args`` block before the user's arguments, so any
    ``--params-file`` or ``-p name:=value`` the user gives overrides it.

    """
    args = list(argv)
    if config_file is None:
        return args
    path = config_path(config_file)
    if not path.is_file():
        return args
    return args[:1] + ['--ros-args', '--params-file', str(path), '--'] + args[1:]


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
    rest = [protected.get(a, a) for a in remove_ros_args(args)[1:]]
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
