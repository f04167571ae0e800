"""``optdesign bench study``: wall time of the default study, as the README's main job runs it.

Runs ``optdesign run studies/filippeschi2021.toml`` (all robots, the study's starts, both
methods, collision verification and figures) into a temporary folder, in a subprocess, and
reports the wall time per phase against the 120 s target of the default study, as a ratio
(a study a user reruns after each change must finish in minutes).

A fresh machine has no Numba cache, so the study is run twice in the same benchmark: first
*cold* (``NUMBA_CACHE_DIR`` pointing at an empty folder, so every kernel is compiled in the
run, as on a fresh clone) and then *warm* (the same folder, now filled). The target is
judged on the cold run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from optdesign.cli.arguments import add_workers

TARGET_S = 120.0


def add_arguments(p) -> None:
    """Options of ``optdesign bench study``."""
    p.add_argument("--study", default="filippeschi2021", help="study to time")
    p.add_argument("--keep", metavar="DIR",
                   help="keep the warm run's output folder as DIR (replaced if it exists): "
                        "the study's results, as `optdesign run` writes them")
    add_workers(p)


def timed_study_run(cmd: list[str], out_dir: Path, env: dict | None = None,
                    label: str = "the study run") -> tuple[float, dict, dict]:
    """Run ``optdesign run …`` in a subprocess; (wall [s], timings.json, summary.json).

    Raises:
        RuntimeError: The run failed (its output in the message).
    """
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{label} failed (exit {proc.returncode}):\n"
                           f"{proc.stdout}{proc.stderr}")
    timings = json.loads((out_dir / "timings.json").read_text())
    summary = json.loads((out_dir / "summary.json").read_text())
    return wall, timings, summary


def _timed_run(cmd: list[str], out_dir: Path, numba_cache: Path) -> tuple[float, dict, dict]:
    """Run the study once with the given Numba cache; (wall [s], timings, M per robot)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(numba_cache))
    wall, timings, summary = timed_study_run(cmd, out_dir, env)
    return wall, timings, {r["robot"]: r["M"] for r in summary["rows"]}


def run(args) -> int:
    """Time the study (cold, then warm Numba cache) and write ``study.md`` / ``study.json``."""
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "numba-cache"
        cache.mkdir()
        for label in ("cold", "warm"):
            out_dir = Path(tmp) / f"run-{label}"
            cmd = [sys.executable, "-m", "optdesign", "run", args.study, "--out", str(out_dir),
                   "--workers", str(args.workers), "--no-progress"]
            if args.quick:
                cmd += ["--starts", "4", "--no-figures", "--no-collisions"]
            try:
                wall, timings, m = _timed_run(cmd, out_dir, cache)
            except RuntimeError as exc:
                sys.stderr.write(f"{exc}\n")
                return 1
            runs[label] = {"wall_time": wall, "timings": timings, "M": m}
            if label == "warm" and getattr(args, "keep", None):
                import shutil

                shutil.rmtree(args.keep, ignore_errors=True)
                shutil.copytree(out_dir, args.keep)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cold, warm = runs["cold"], runs["warm"]
    wall = cold["wall_time"]
    data = {"command": " ".join(cmd[1:]),
            "wall_time": wall, "wall_time_warm": warm["wall_time"], "runs": runs,
            "timings": cold["timings"], "target_s": TARGET_S, "cpu_count": os.cpu_count(),
            "quick": bool(args.quick), "M": cold["M"],
            "load_average_end": os.getloadavg()}
    (out / "study.json").write_text(json.dumps(data, indent=1) + "\n")
    verdict = "met" if wall <= TARGET_S else "NOT met"
    same = cold["M"] == warm["M"]
    lines = ["# Benchmark: the default study end to end", "",
             f"Produced by `optdesign bench study{' --quick' if args.quick else ''}`, which runs "
             f"`python -m optdesign run {args.study} --workers {args.workers}` in a "
             f"subprocess twice ({os.cpu_count()} CPUs, shared machine; load average at the "
             f"end {os.getloadavg()[0]:.2f}): *cold*, with an empty Numba cache so that every "
             "kernel is compiled in the run as on a fresh clone, then *warm*, with the cache "
             "the cold run filled. Process wall time, including imports, compilation, "
             "collision verification and figures.", "",
             f"Cold wall time {wall:.1f} s against the target {TARGET_S:.0f} s: ratio "
             f"{wall / TARGET_S:.2f} → **{verdict}**. Warm: {warm['wall_time']:.1f} s "
             f"(ratio {warm['wall_time'] / TARGET_S:.2f}). Cold and warm M "
             f"{'identical' if same else 'DIFFER'}.", "",
             "Cold run, per robot:", "",
             "| robot | nested [s] | lifted [s] | hopping [s] | exchange [s] | total [s] | M |",
             "|---|---|---|---|---|---|---|"]
    for name, t in cold["timings"].items():
        if isinstance(t, dict):
            lines.append(f"| {name} | {t.get('nested', 0):.1f} | {t.get('lifted', 0):.1f} | "
                         f"{t.get('hopping', 0):.1f} | {t.get('exchange', 0):.1f} | "
                         f"{t.get('total', 0):.1f} | "
                         f"{data['M'].get(name, float('nan')):.5g} |")
    lines.append("")
    (out / "study.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0
