"""
Executable `recorder` (placeholder until its issue lands: answers --help, exits 2 otherwise).
"""

from __future__ import annotations

import argparse
import sys


def main(args: list[str] | None = None) -> int:
    """
    Entry point; ``args`` is the full argument vector including the program name.

    """
    argv = list(sys.argv if args is None else args)
    parser = argparse.ArgumentParser(prog='recorder', description='Not implemented yet.')
    parser.parse_args(argv[1:])
    print('recorder: not implemented yet', file=sys.stderr)
    return 2


if __name__ == '__main__':
    sys.exit(main())
