"""``optdesign bench sweep``: speed-up of 2 workers over 1 on a sweep.

Workload: a 6-cell sweep of the default study (κ̃ of the UR5 at 40, 45, …, 65; the UR5
alone, the nested MultiStart from 32 starts, no collision check or figures — every cell a
full study of ~10–20 s), run into fresh folders with 1 worker and with 2 workers of the
local process pool (each cell on one core, Numba on one thread), after one warm-up cell that
fills the Numba cache. Target: ≥ 1.8× on the 2-core machine. The two tables must be equal
(the results do not depend on the worker count).
"""

from __future__ import annotations

import csv
import datetime
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

TARGET_SPEEDUP = 1.8

SWEEP = """
name = "bench"
description = "bench sweep: UR5, kappa at 4 values"
base = "filippeschi2021"

[fixed]
robots = ["ur5"]
methods = ["nested"]
"multistart.starts" = 32

[run]
figures = false
collisions = false

[[axes]]
key = "index.kappa_max.ur5"
values = {values}
"""


def add_arguments(p) -> None:
    """Options: ``--repeats``."""
    p.add_argument("--repeats", type=int, default=1, help="repeats (median reported)")


def _table(folder: Path) -> list[dict]:
    with open(folder / "table.csv") as fh:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]


def run(args) -> int:
    """Run the benchmark; write ``sweep.md`` / ``sweep.json`` into ``args.out``."""
    from optdesign.optimize.executor import local_executor
    from optdesign.sweep.runner import run_sweep
    from optdesign.sweep.spec import load_sweep

    values = "[40.0, 60.0]" if args.quick else "[40.0, 45.0, 50.0, 55.0, 60.0, 65.0]"
    walls: dict[int, list[float]] = {1: [], 2: []}
    equal = True
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "bench.toml").write_text(SWEEP.replace("{values}", values))
        (tmp / "warm.toml").write_text(SWEEP.replace("{values}", "[55.0]"))
        with local_executor(2) as ex:  # fills the Numba cache of the spawned workers
            run_sweep(load_sweep(tmp / "warm.toml"), tmp / "warm", ex, progress=False)
        sweep = load_sweep(tmp / "bench.toml")
        for r in range(max(1, args.repeats)):
            for workers in (1, 2):
                out = tmp / f"w{workers}_{r}"
                t0 = time.perf_counter()
                with local_executor(workers) as ex:
                    run_sweep(sweep, out, ex, progress=False)
                walls[workers].append(time.perf_counter() - t0)
            equal &= _table(tmp / f"w1_{r}") == _table(tmp / f"w2_{r}")
    med = {w: statistics.median(v) for w, v in walls.items()}
    speedup = med[1] / med[2]
    cells = len(sweep.cells())
    result = {"date": datetime.datetime.now().isoformat(timespec="seconds"),
              "machine": {"cpu": platform.processor() or platform.machine(),
                          "cores": os.cpu_count(), "load_avg": os.getloadavg()},
              "cells": cells, "wall_s": walls, "median_wall_s": med, "speedup": speedup,
              "target": TARGET_SPEEDUP, "meets_target": speedup >= TARGET_SPEEDUP,
              "tables_equal": equal, "quick": bool(args.quick)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps(result, indent=1) + "\n")
    md = ["# `optdesign bench sweep` — 2 workers over 1", "",
          f"Produced by `optdesign bench sweep{' --quick' if args.quick else ''}` on "
          f"{result['date']} ({os.cpu_count()} cores, load average before "
          f"{result['machine']['load_avg'][0]:.2f}); {cells} cells, each a study of the UR5 "
          "(nested MultiStart, 32 starts), median of "
          f"{len(walls[1])} repeat(s), after a warm-up that fills the Numba cache.", "",
          "| workers | wall [s] |", "|---|---|",
          f"| 1 | {med[1]:.1f} |", f"| 2 | {med[2]:.1f} |", "",
          f"Speed-up {speedup:.2f}× (target ≥ {TARGET_SPEEDUP}×: "
          f"{'met' if result['meets_target'] else 'NOT met'}); tables of the two runs "
          f"{'equal' if equal else 'DIFFERENT'} (wall times left out).", ""]
    (out / "sweep.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0
