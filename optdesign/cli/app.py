"""The ``optdesign`` command: the parser of every sub-command and the entry point.

No traceback reaches the user. Every error is one line on stderr, ``optdesign <command>:
error: …``, and an exit status:

* 2 for bad input: every error the package raises on purpose (:class:`OptdesignError`:
  a malformed file, a bad argument, a failed solver), a file that cannot be read or
  written (:class:`OSError`, :data:`INPUT_ERRORS`) and a bad command line (argparse);
* :data:`INTERNAL` for anything else, a bug of the package: the line names the exception
  and asks to re-run with ``--debug``;
* 130 on Ctrl-C.

``optdesign --debug <command> …`` prints the traceback behind the line.
"""

from __future__ import annotations

import argparse
import sys
import traceback

from optdesign.cli import (
    bench,
    collide,
    export,
    init,
    models,
    reference,
    simulate,
    study,
    sweep,
    view,
)
from optdesign.cli.arguments import Command, OneLineParser, one_line
from optdesign.errors import OptdesignError

#: Exceptions that are the input's fault, not the package's: the package's own errors and
#: files that cannot be read or written (no such file, no permission, a full disk).
INPUT_ERRORS = (OptdesignError, OSError)

#: Exit status of an internal error (a bug): neither success, a verdict (1) nor bad input (2).
INTERNAL = 3

#: The command modules, each with its ``COMMANDS``, in the order of ``optdesign --help``.
COMMAND_GROUPS = (init, models, study, collide, export, simulate, sweep, view, reference, bench)


def commands() -> tuple[Command, ...]:
    """Every sub-command."""
    return tuple(c for group in COMMAND_GROUPS for c in group.COMMANDS)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = OneLineParser(
        prog="optdesign", description="Command-line interface: ``optdesign <command> …``.")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback behind an error")
    sub = parser.add_subparsers(dest="command", required=True)
    for c in commands():
        p = sub.add_parser(c.name, help=c.help, description=c.help)
        c.add_arguments(p)
        p.set_defaults(_run=c.run)
    return parser


def _one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (:func:`~optdesign.cli.arguments.one_line`)."""
    return one_line(str(exc) or type(exc).__name__)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``optdesign`` console script (module docstring: exit statuses)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    where = f"optdesign {args.command}"
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("optdesign: interrupted", file=sys.stderr)
        return 130
    except INPUT_ERRORS as exc:
        if args.debug:
            traceback.print_exc()
        what = "" if isinstance(exc, OptdesignError) else f"{type(exc).__name__}: "
        print(f"{where}: error: {what}{_one_line(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - a bug: one line, the traceback on --debug
        if args.debug:
            traceback.print_exc()
        print(f"{where}: internal error: {type(exc).__name__}: {_one_line(exc)[:1000]} (a bug "
              "of optdesign; re-run with --debug for the traceback)", file=sys.stderr)
        return INTERNAL
