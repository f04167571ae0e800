"""The ``optdesign`` command: the parser of every sub-command and the entry point.

Every error raised on purpose by the package (:class:`OptdesignError`) is printed as one line
on stderr and the process exits with status 2, never with a traceback.
"""

from __future__ import annotations

import argparse
import sys

from optdesign.cli import bench, collide, export, init, models, simulate, study, sweep, view
from optdesign.cli.arguments import Command
from optdesign.errors import OptdesignError

#: The command modules, each with its ``COMMANDS``, in the order of ``optdesign --help``.
COMMAND_GROUPS = (init, models, study, collide, export, simulate, sweep, view, bench)


def commands() -> tuple[Command, ...]:
    """Every sub-command."""
    return tuple(c for group in COMMAND_GROUPS for c in group.COMMANDS)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = argparse.ArgumentParser(
        prog="optdesign", description="Command-line interface: ``optdesign <command> …``.")
    sub = parser.add_subparsers(dest="command", required=True)
    for c in commands():
        p = sub.add_parser(c.name, help=c.help, description=c.help)
        c.add_arguments(p)
        p.set_defaults(_run=c.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``optdesign`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except OptdesignError as exc:
        one_line = str(exc).replace("\r", "\\r").replace("\n", "\\n")  # a value may hold one
        print(f"optdesign {args.command}: error: {one_line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("optdesign: interrupted", file=sys.stderr)
        return 130
