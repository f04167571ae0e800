"""``optdesign bench NAME``: dispatches to the benchmark module ``optdesign.bench.<name>``."""

from __future__ import annotations

import argparse
import importlib

from optdesign.bench import BENCHMARKS
from optdesign.cli.arguments import Command, OneLineParser
from optdesign.errors import OptdesignError


def _module(name: str):
    try:
        return importlib.import_module(f"optdesign.bench.{name}")
    except ModuleNotFoundError as exc:
        if exc.name == f"optdesign.bench.{name}":
            raise OptdesignError(f"benchmark '{name}' is not available yet") from None
        raise


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", choices=BENCHMARKS, help="which benchmark")
    p.add_argument("--out", default="results/bench", help="output folder")
    p.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    p.add_argument("rest", nargs=argparse.REMAINDER, help="options of the benchmark")


def _bench(args) -> int:
    mod = _module(args.name)
    sub = OneLineParser(prog=f"optdesign bench {args.name}")
    # the common options are accepted after the name too (``bench ik --quick``)
    sub.add_argument("--quick", action="store_true", default=argparse.SUPPRESS)
    sub.add_argument("--out", default=argparse.SUPPRESS)
    if hasattr(mod, "add_arguments"):
        mod.add_arguments(sub)
    extra = sub.parse_args(args.rest)
    for k, v in vars(extra).items():
        setattr(args, k, v)
    return mod.run(args)


COMMANDS = (
    Command("bench", "run a benchmark side by side with its reference; writes results/bench/",
            _args, _bench),
)
