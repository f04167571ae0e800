"""Sweep commands: ``sweep`` (parameter sweeps of full studies)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from optdesign.cli.arguments import Command, add_workers


def _sweep_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", help="a sweep of studies/sweeps/ (smoke, …) or a path to one")
    p.add_argument("--out", metavar="DIR", help="results folder (default results/sweeps/<name>)")
    add_workers(p, what="cells at the same time on this machine")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the cells on a Dask cluster: a scheduler address "
                        "(tcp://host:8786) or 'local' for a LocalCluster of --workers processes")
    p.add_argument("--dry-run", action="store_true", help="validate and list the cells only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _sweep(args) -> int:
    from optdesign.config import project_dir
    from optdesign.optimize.executor import make_executor
    from optdesign.sweep.runner import run_sweep
    from optdesign.sweep.spec import load_sweep

    sweep = load_sweep(args.sweep)
    cells = sweep.cells()
    if args.dry_run:
        for c in cells:
            print(c.id, c.params)
        print(f"{len(cells)} cells of base study {sweep.base.name}")
        return 0
    from optdesign.study.config import NOTICE_SOLVES
    from optdesign.sweep.runner import expected_solves

    n = expected_solves(sweep)
    if n > NOTICE_SOLVES:
        print(f"note: sweep {sweep.name} is a large run: {len(cells)} cells, about {n:,} NLP "
              f"solves expected (more than {NOTICE_SOLVES:,}); Ctrl-C stops it, the same "
              "command resumes", file=sys.stderr)
    out = Path(args.out) if args.out else project_dir() / "results" / "sweeps" / sweep.name
    command = "optdesign " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["sweep"] else \
        f"optdesign sweep {args.sweep}"
    with make_executor(args.workers, args.scheduler) as executor:
        rows = run_sweep(sweep, out, executor, progress=not args.no_progress, command=command)
    failed = [r["cell"] for r in rows if r.get("error")]
    print(f"wrote {out}/table.csv, table.md ({len(rows)} cells"
          + (f"; {len(failed)} failed: {failed}" if failed else "") + ")")
    return 0


COMMANDS = (
    Command("sweep", "run a parameter sweep (studies/sweeps/*.toml): every cell a full study, "
            "resumable, on a local process pool or Dask → table.csv, table.md, plots",
            _sweep_args, _sweep),
)
