"""
Umbrella command ``screw-calib <subcommand> ...`` for pip users.

Each subcommand is the same program that ``ros2 run screw_calib <subcommand>`` executes.
"""

from __future__ import annotations

import importlib
import sys

SUBCOMMANDS = {
    'calibrate': ('screw_calib.nodes.calibrate', 'run the arcs, record, identify, write results'),
    'identify': ('screw_calib.commands.identify', 'identify screws offline from a rosbag2 folder'),
    'mock_arm': ('screw_calib.nodes.mock_arm', 'simulated arm with a tip IMU'),
    'trajectory_commander': ('screw_calib.nodes.trajectory_commander',
                             'drive one joint at a time through calibration arcs'),
    'recorder': ('screw_calib.nodes.recorder', 'record Imu and JointState to a rosbag2 folder'),
    'identifier': ('screw_calib.nodes.identifier', 'serve tip poses and screw axes'),
    'replay': ('screw_calib.nodes.replay', 'replay a recorded bag on its topics'),
}
ALIASES = {name.replace('_', '-'): name for name in SUBCOMMANDS}


def usage() -> str:
    """Return the umbrella command's help text."""
    lines = ['usage: screw-calib <subcommand> [options]', '', 'subcommands:']
    lines += [f'  {name:<22}{text}' for name, (_, text) in SUBCOMMANDS.items()]
    lines += ['', "Run 'screw-calib <subcommand> --help' for a subcommand's options."]
    return '\n'.join(lines)


def main(args: list[str] | None = None) -> int:
    """
    Dispatch to a subcommand's ``main``.

    Parameters
    ----------
    args : list of str, optional
        Full argument vector including the program name (default ``sys.argv``).

    Returns
    -------
    int
        The subcommand's exit code.

    """
    argv = list(sys.argv if args is None else args)
    if len(argv) < 2 or argv[1] in ('-h', '--help'):
        print(usage())
        return 0 if len(argv) >= 2 else 2
    name = ALIASES.get(argv[1], argv[1])
    if name not in SUBCOMMANDS:
        print(f'screw-calib: unknown subcommand {argv[1]!r}\n\n{usage()}', file=sys.stderr)
        return 2
    # Only the chosen subcommand is imported: ``identify`` then runs without ROS installed, and
    # no subcommand pays for the others' imports.
    module = importlib.import_module(SUBCOMMANDS[name][0])
    code = module.main([f'screw-calib {name}'] + argv[2:])
    return int(code or 0)


if __name__ == '__main__':
    sys.exit(main())
