"""``optdesign bench study``: wall time of the default study, as the README's main job runs it.

Runs ``optdesign run studies/filippeschi2021.toml`` (all robots, the study's starts, both
methods, collision verification and figures) into a temporary folder, in a subprocess, and
reports the wall time per phase against the 120 s target of issue 4, as a ratio.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 120.0


def add_arguments(p) -> None:
    """Options of ``optdesign bench study``."""
    p.add_argument("--study", default="filippeschi2021", help="study to time")
    p.add_argument("--workers", type=int, default=2, help="processes for the local solves")


def run(args) -> int:
    """Time the study and write ``study.md`` / ``study.json``."""
    with tempfile.TemporaryDirectory() as tmp:
        out_dir = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "optdesign", "run", args.study, "--out", str(out_dir),
               "--workers", str(args.workers), "--no-progress"]
        if args.quick:
            cmd += ["--starts", "4", "--no-figures", "--no-collisions"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            sys.stderr.write(proc.stdout + proc.stderr)
            return proc.returncode
        timings = json.loads((out_dir / "timings.json").read_text())
        summary = json.loads((out_dir / "summary.json").read_text())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = {"command": " ".join(cmd[1:]), "wall_time": wall, "timings": timings,
            "target_s": TARGET_S, "cpu_count": os.cpu_count(), "quick": bool(args.quick),
            "M": {r["robot"]: r["M"] for r in summary["rows"]}}
    (out / "study.json").write_text(json.dumps(data, indent=1) + "\n")
    verdict = "met" if wall <= TARGET_S else "NOT met"
    lines = ["# Benchmark: the default study end to end", "",
             f"Produced by `optdesign bench study{' --quick' if args.quick else ''}`, which runs "
             f"`python -m optdesign run {args.study} --workers {args.workers}` in a "
             f"subprocess ({os.cpu_count()} CPUs, shared machine).", "",
             f"Wall time {wall:.1f} s against the target {TARGET_S:.0f} s: ratio "
             f"{wall / TARGET_S:.2f} → **{verdict}**.", "",
             "| robot | nested [s] | lifted [s] | total [s] | M |", "|---|---|---|---|---|"]
    for name, t in timings.items():
        if isinstance(t, dict):
            lines.append(f"| {name} | {t.get('nested', 0):.1f} | {t.get('lifted', 0):.1f} | "
                         f"{t.get('total', 0):.1f} | {data['M'].get(name, float('nan')):.5g} |")
    lines.append("")
    (out / "study.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0
