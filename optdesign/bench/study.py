"""``optdesign bench study``: wall time of the default study, as the README's main job runs it.

Runs ``optdesign run studies/filippeschi2021.toml`` (all robots, the study's starts, both
methods, collision verification and figures) into a temporary folder, in a subprocess, and
reports the wall time per phase against the 600 s target, as a ratio. The target is what a
user waits for the buildable design of the three robots on a 2-core machine: about ten
minutes, which is also what the paper's problem without any collision term cost before.

A fresh machine has no Numba cache, so the study is run twice in the same benchmark: first
*cold* (``NUMBA_CACHE_DIR`` pointing at an empty folder, so every kernel is compiled in the
run, as on a fresh clone) and then *warm* (the same folder, now filled). The target is
judged on the cold run; ``--cold-only`` skips the warm run (the cold run is then the one
``--keep`` keeps).

``--budget quick`` (or ``thorough``) times the preset instead, one robot per run
(``--robots``, default the UR5 and the UR5+1: a 6- and a 7-joint arm), each cold in its own
empty Numba cache, as a user's first ``optdesign run STUDY --robots R --budget quick`` on a
fresh clone; ``quick`` is judged per robot against :data:`QUICK_TARGET_S`. It writes
``study_<budget>.md`` / ``.json``, beside the default study's ``study.md``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from contextlib import nullcontext
from pathlib import Path

from optdesign.cli.arguments import add_workers

TARGET_S = 600.0
#: What ``--budget quick`` promises a user trying a new arm: one 6- or 7-joint robot,
#: search, collision verification and figures, within two minutes on two cores.
QUICK_TARGET_S = 120.0
#: The robots timed one by one under a preset when ``--robots`` is not given.
PRESET_ROBOTS = ("ur5", "ur5p1")


def add_arguments(p) -> None:
    """Options of ``optdesign bench study``."""
    p.add_argument("--study", default="filippeschi2021", help="study to time")
    p.add_argument("--keep", metavar="DIR",
                   help="keep the last run's output folder as DIR: the study's results, as "
                        "`optdesign run` writes them (an existing results folder is replaced "
                        "only with --force)")
    p.add_argument("--force", action="store_true",
                   help="replace the results folder already at DIR (--keep)")
    p.add_argument("--cold-only", action="store_true",
                   help="run the study once, cold (no warm run)")
    p.add_argument("--budget", choices=("default", "quick", "thorough"), default="default",
                   help="time this search budget (`optdesign run --budget`): 'quick' and "
                        "'thorough' run one robot at a time, cold, and write "
                        "study_<budget>.md (default: the study's own, all robots together)")
    p.add_argument("--robots", nargs="+", metavar="R",
                   help="with --budget quick|thorough: the robots to time, one run each "
                        f"(default {' '.join(PRESET_ROBOTS)})")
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
    """Time the study (cold, then warm Numba cache) and write ``study.md`` / ``study.json``.

    ``--keep DIR`` is claimed before the runs (:func:`~optdesign.results_format.output.
    claim_output`), so that a folder that may not be replaced is refused at once.
    """
    from optdesign.results_format.output import claim_output

    keep = getattr(args, "keep", None)
    if getattr(args, "budget", "default") != "default":
        if keep:
            from optdesign.errors import InputError

            raise InputError("--keep: only with the default budget (a preset times one run "
                             "per robot)")
        return _run_preset(args)
    with claim_output(keep, force=getattr(args, "force", False)) if keep else nullcontext():
        return _run(args)


def _run_preset(args) -> int:
    """``--budget quick|thorough``: one cold run per robot; ``study_<budget>.md`` / ``.json``."""
    robots = list(args.robots or PRESET_ROBOTS)
    target = QUICK_TARGET_S if args.budget == "quick" else None
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for robot in robots:
            cache = Path(tmp) / f"numba-cache-{robot}"
            cache.mkdir()
            out_dir = Path(tmp) / f"run-{robot}"
            cmd = [sys.executable, "-m", "optdesign", "run", args.study, "--robots", robot,
                   "--budget", args.budget, "--out", str(out_dir), "--workers",
                   str(args.workers), "--no-progress"]
            if args.quick:
                cmd += ["--no-figures", "--no-collisions"]
            try:
                wall, timings, m = _timed_run(cmd, out_dir, cache)
            except RuntimeError as exc:
                sys.stderr.write(f"{exc}\n")
                return 1
            runs[robot] = {"command": " ".join(["optdesign", *cmd[3:]]), "wall_time": wall,
                           "timings": timings.get(robot), "M": m.get(robot)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"study_{args.budget}"
    data = {"command": f"optdesign bench study --budget {args.budget} --robots "
                       + " ".join(robots), "study": args.study, "budget": args.budget,
            "target_s_per_robot": target, "runs": runs, "cpu_count": os.cpu_count(),
            "quick": bool(args.quick), "load_average_end": os.getloadavg()}
    (out / f"{stem}.json").write_text(json.dumps(data, indent=1) + "\n")
    lines = [f"# Benchmark: the `{args.budget}` search budget, one robot at a time", "",
             f"Produced by `{data['command']}`{' --quick' if args.quick else ''}, which runs "
             f"`python -m optdesign run {args.study} --robots R --budget {args.budget} "
             f"--workers {args.workers}` in a subprocess once per robot, *cold* (each with "
             "an empty Numba cache, so that every kernel is compiled in the run as on a "
             f"fresh clone; {os.cpu_count()} CPUs, shared machine; load average at the end "
             f"{os.getloadavg()[0]:.2f}). Process wall time, including imports, compilation, "
             "collision verification and figures.", ""]
    if target is not None:
        met = sum(r["wall_time"] <= target for r in runs.values())
        lines += [f"Target: each robot within {target:.0f} s; met for {met}/{len(runs)}.", ""]
    phases = [k for k in ("nested", "lifted", "hopping", "exact")
              if any(isinstance(r["timings"], dict) and k in r["timings"]
                     for r in runs.values())]
    lines += ["| robot | wall [s] | " + " | ".join(f"{k} [s]" for k in phases)
              + (" | ratio to target | verdict" if target else "") + " | M |",
              "|---|---|" + "---|" * len(phases) + ("---|---|" if target else "") + "---|"]
    for robot, r in runs.items():
        t = r["timings"] if isinstance(r["timings"], dict) else {}
        row = f"| {robot} | {r['wall_time']:.1f} | " + " | ".join(
            f"{t.get(k, 0):.1f}" for k in phases)
        if target:
            ratio = r["wall_time"] / target
            row += f" | {ratio:.2f} | {'met' if ratio <= 1 else 'NOT met'}"
        lines.append(row + f" | {r['M'] if r['M'] is not None else float('nan'):.5g} |")
    lines.append("")
    (out / f"{stem}.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


def _run(args) -> int:
    """The body of :func:`run` (its ``--keep`` folder claimed)."""
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "numba-cache"
        cache.mkdir()
        labels = ("cold",) if getattr(args, "cold_only", False) else ("cold", "warm")
        for label in labels:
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
            if label == labels[-1] and getattr(args, "keep", None):
                from optdesign.results_format.output import replace_folder

                replace_folder(out_dir, args.keep, copy=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cold, warm = runs["cold"], runs.get("warm")
    wall = cold["wall_time"]
    data = {"command": " ".join(cmd[1:]),
            "wall_time": wall, "wall_time_warm": warm and warm["wall_time"], "runs": runs,
            "timings": cold["timings"], "target_s": TARGET_S, "cpu_count": os.cpu_count(),
            "quick": bool(args.quick), "M": cold["M"],
            "load_average_end": os.getloadavg()}
    (out / "study.json").write_text(json.dumps(data, indent=1) + "\n")
    verdict = "met" if wall <= TARGET_S else "NOT met"
    flags = "".join(f" {f}" for f, on in (("--quick", args.quick),
                                           ("--cold-only", warm is None)) if on)
    how = ("once, *cold*, with an empty Numba cache so that every kernel is compiled in the "
           "run as on a fresh clone" if warm is None else
           "twice: *cold*, with an empty Numba cache so that every kernel is compiled in the "
           "run as on a fresh clone, then *warm*, with the cache the cold run filled")
    lines = ["# Benchmark: the default study end to end", "",
             f"Produced by `optdesign bench study{flags}`, which runs "
             f"`python -m optdesign run {args.study} --workers {args.workers}` in a "
             f"subprocess {how} ({os.cpu_count()} CPUs, shared machine; load average at the "
             f"end {os.getloadavg()[0]:.2f}). Process wall time, including imports, "
             "compilation, collision verification and figures.", "",
             f"Cold wall time {wall:.1f} s against the target {TARGET_S:.0f} s: ratio "
             f"{wall / TARGET_S:.2f} → **{verdict}**."]
    if warm is not None:
        same = cold["M"] == warm["M"]
        lines[-1] += (f" Warm: {warm['wall_time']:.1f} s (ratio "
                      f"{warm['wall_time'] / TARGET_S:.2f}). Cold and warm M "
                      f"{'identical' if same else 'DIFFER'}.")
    phases = [k for k in ("nested", "lifted", "hopping", "exact")
              if any(isinstance(t, dict) and k in t for t in cold["timings"].values())]
    lines += ["", "Cold run, per robot (wall time of each method):", "",
              "| robot | " + " | ".join(f"{k} [s]" for k in phases) + " | total [s] | M |",
              "|---|" + "---|" * len(phases) + "---|---|"]
    for name, t in cold["timings"].items():
        if isinstance(t, dict):
            lines.append(f"| {name} | " + " | ".join(f"{t.get(k, 0):.1f}" for k in phases)
                         + f" | {t.get('total', 0):.1f} | "
                         f"{data['M'].get(name, float('nan')):.5g} |")
    lines.append("")
    (out / "study.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0
