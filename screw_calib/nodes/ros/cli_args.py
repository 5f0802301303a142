"""
The nodes' default parameter files, loaded before the user's ROS arguments.

The package's default parameter file (``config/<node>.yaml``) is loaded before the user's, so
any ``--params-file`` or ``-p name:=value`` the user gives overrides it. The program's own
options are parsed apart from the ROS arguments by ``screw_calib.nodes.command_line``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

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
