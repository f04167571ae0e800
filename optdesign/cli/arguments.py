"""Argument helpers shared by every ``optdesign`` command: one definition of each option.

* :func:`add_workers` — ``--workers N``, a positive integer (:func:`positive_int`);
* :func:`add_robots` — ``--robots R …``, space-separated like every list option;
* :func:`add_results_dir` — the positional ``RESULTS_DIR`` (a study's results folder);
* :func:`add_lift` — ``--lift H`` [m], default :data:`~optdesign.collision.settings.DEFAULT_LIFT`.

A command is a :class:`Command`: its name, help line, ``add_arguments(parser)`` and
``run(args) -> int``; each command module lists its commands in ``COMMANDS``.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Callable

from optdesign.collision.settings import DEFAULT_LIFT


def one_line(text: str) -> str:
    """``text`` on one line, its control characters written as escapes.

    A value quoted in a message may hold a line break, a form feed, a record separator.
    """
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (exit status 2).

    ``optdesign <command>: error: <what> (see optdesign <command> --help)``, without the
    usage block argparse prints by default; the sub-command parsers are of this class too.
    """

    def error(self, message: str):
        """Print the one-line error and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


@dataclass(frozen=True)
class Command:
    """One ``optdesign`` sub-command."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def positive_int(text: str) -> int:
    """``text`` as an integer ≥ 1 (an ``argparse`` type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


#: The most processes a command starts on this machine or asks of a cluster.
MAX_WORKERS = 256


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An ``argparse`` type: an integer in ``[lo, hi]``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"expected an integer in [{lo}, {hi}], got {value}")
        return value

    parse.__name__ = f"integer in [{lo}, {hi}]"
    return parse


def float_in(lo: float, hi: float) -> Callable[[str], float]:
    """An ``argparse`` type: a number in ``[lo, hi]`` (NaN refused)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"expected a number in [{lo:g}, {hi:g}], got "
                                             f"{value}")
        return value

    parse.__name__ = f"number in [{lo:g}, {hi:g}]"
    return parse


def positive_float(text: str) -> float:
    """``text`` as a number > 0 (an ``argparse`` type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {value}")
    return value


#: The ``--workers`` default of every command: the two cores of the smallest machine the
#: study's timings are stated for (a laptop); more only where the machine has them.
DEFAULT_WORKERS = 2


def add_workers(p: argparse.ArgumentParser, *,
                what: str = "processes for the local solves") -> None:
    """``--workers N``: how many processes (an integer in [1, :data:`MAX_WORKERS`])."""
    p.add_argument("--workers", type=int_in(1, MAX_WORKERS), default=DEFAULT_WORKERS,
                   metavar="N", help=f"{what} (default {DEFAULT_WORKERS}, at most {MAX_WORKERS})")


def add_robots(p: argparse.ArgumentParser, *, help: str, default=None) -> None:
    """``--robots R …``: robot names, space-separated."""
    p.add_argument("--robots", nargs="+", default=default, metavar="R", help=help)


def add_results_dir(p: argparse.ArgumentParser, help: str) -> None:
    """The positional ``RESULTS_DIR`` (stored as ``args.results_dir``)."""
    p.add_argument("results_dir", metavar="RESULTS_DIR", help=help)


def add_lift(p: argparse.ArgumentParser) -> None:
    """``--lift H``: lift height before and after each move along −z_p [m]."""
    p.add_argument("--lift", type=positive_float, default=DEFAULT_LIFT, metavar="H",
                   help=f"lift height h before and after each move along -z_p [m] "
                        f"(default {DEFAULT_LIFT})")
