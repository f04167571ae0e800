"""``optdesign bench robustness``: does the study's optimum depend on the random seed?

Runs ``optdesign run STUDY --seed S`` (no figures, no collision step) for several seeds, in
subprocesses one after the other, and tabulates per robot the best M of every seed, its
spread ``max M / min M − 1`` against the 1 % goal of the seed-robust search, the worst M
against the best known one (the smallest of the seeds here, of the study's committed record
and of ``--best-known``), the nested MultiStart's best M beside it, how far the designs lie
apart, the funnels the runs visited (:mod:`optdesign.bench.funnels`) and the wall time per
run. Writes ``robustness.md`` and ``robustness.json``.

The seeds are nobody's choice: unless ``--seeds`` names them, each invocation draws
``--n-seeds`` of them afresh from the operating system's entropy
(:func:`draw_seeds`); the JSON records them, and ``--seeds …`` repeats the run.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from optdesign.bench import funnels as fn
from optdesign.bench.study import timed_study_run
from optdesign.cli.arguments import add_robots, add_workers
from optdesign.study.records import hopping_steps, stage_report, stage_reports

#: The seed-robust search's goal: every seed's best M within 1 % of every other seed's.
SPREAD_GOAL = 0.01
#: Seeds a benchmark needs before it can meet the goal ("at least 5 seeds"); one of
#: fewer seeds can still fail it.
MIN_SEEDS = 5
#: A reference best M per robot from runs outside the benchmark (any seed), so that a few
#: seeds agreeing on a poor optimum still fail the "1.01 × the best known" test.
KNOWN_BEST = {"ur5": 1.634e-4, "ur5p1": 0.585e-4, "panda": 5.587e-4}
#: Seeds are drawn below this bound (the seeds ``optdesign run --seed`` takes, any int).
SEED_BOUND = 2**31


def _nested_range(values) -> str:
    """The nested MultiStart's best M over the seeds [1e-4]; a penalised M (≥ 1) as such."""
    lo, hi = min(values), max(values)
    if lo >= 1.0:
        return f"every seed penalised ({lo:.3g}–{hi:.3g})"
    if hi >= 1.0:
        return f"{lo * 1e4:.3f}–(penalised {hi:.3g})"
    return f"{lo * 1e4:.3f}–{hi * 1e4:.3f}"


def draw_seeds(n: int) -> list[int]:
    """``n`` distinct seeds drawn from the operating system's entropy (:mod:`secrets`)."""
    seeds: list[int] = []
    while len(seeds) < n:
        s = secrets.randbelow(SEED_BOUND)
        if s not in seeds:
            seeds.append(s)
    return seeds


def _best_known_value(text: str) -> tuple[str, float]:
    """``ROBOT=M`` of ``--best-known``."""
    import argparse

    robot, eq, value = text.partition("=")
    try:
        M = float(value)
    except ValueError:
        M = float("nan")
    if not eq or not robot or not math.isfinite(M) or M <= 0:
        raise argparse.ArgumentTypeError(f"expected ROBOT=M with M a positive number, got "
                                         f"{text!r}")
    return robot, M


def add_arguments(p) -> None:
    """Options of ``optdesign bench robustness``."""
    p.add_argument("--study", default="filippeschi2021", help="study to run")
    p.add_argument("--seeds", nargs="+", type=int, default=None,
                   help="seeds to run, to repeat a benchmark (default: --n-seeds seeds drawn "
                        "afresh from the OS entropy and recorded in the JSON)")
    p.add_argument("--n-seeds", type=int, default=MIN_SEEDS, metavar="N",
                   help=f"how many seeds to draw when --seeds is not given (default "
                        f"{MIN_SEEDS}, the fewest that can meet the goal)")
    p.add_argument("--best-known", nargs="+", type=_best_known_value, default=[],
                   metavar="ROBOT=M",
                   help="best M known per robot beside the study's committed record, e.g. "
                        "ur5=1.268e-4")
    p.add_argument("--funnel-distance", type=float, default=fn.FUNNEL_DISTANCE, metavar="D",
                   help="scaled design distance (per variable, fraction of its range) within "
                        f"which optima are one funnel (default {fn.FUNNEL_DISTANCE})")
    add_robots(p, help="only these robots")
    add_workers(p, what="processes per run")
    p.add_argument("--name", default="robustness", help="output file stem")
    p.add_argument("--from-json", nargs="+", metavar="JSON",
                   help="re-tabulate the runs stored in robustness JSON files (no study is "
                        "run); several files of one study and seeds but other robots are "
                        "merged per seed; FILE:R1,R2 takes only those robots of a file")
    p.add_argument("--from-runs", nargs="+", metavar="DIR",
                   help="tabulate results folders that `optdesign run --seed S` finished "
                        "(with --study, the study they ran; no study is run), e.g. the "
                        "seeds a stopped benchmark completed: their seed, robots and wall "
                        "time are the folders' own")
    p.add_argument("--seeds-drawn", dest="seeds_drawn_flag", action="store_true",
                   help="with --from-runs: the folders' seeds were drawn afresh by the "
                        "benchmark that ran them (it printed them), not chosen")
    p.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                   help="override settings of the study (a budget point of the trade-off): "
                        "KEY is a [hopping] key, or TABLE.KEY for another table, e.g. "
                        "generations=20 chains=1 descent.kick_passes=1")


def _study_with(study: str, overrides: list[str], folder: Path) -> str:
    """The study file with keys replaced (written into ``folder``), or its name.

    Each override is ``KEY=VALUE`` for a key of ``[hopping]`` or ``TABLE.KEY=VALUE`` for a
    key of another top-level table; a key the table lacks is added to it. The result is
    loaded (validated) before it is returned, so a bad value fails here, naming the key.
    """
    if not overrides:
        return study
    import re

    from optdesign.config import resolve_data_file
    from optdesign.errors import OptdesignError
    from optdesign.study.config import load_study

    text = resolve_data_file(study, "studies").read_text()
    for item in overrides:
        key, eq, value = item.partition("=")
        if not eq:
            raise RuntimeError(f"--set expects KEY=VALUE, got {item!r}")
        table, dot, key = key.rpartition(".")
        table = table if dot else "hopping"
        head, sep, tail = text.partition(f"\n[{table}]\n")
        if not sep:
            raise RuntimeError(f"study {study} has no [{table}] table to override")
        body, nxt, rest = tail.partition("\n[")
        body, n = re.subn(rf"^{re.escape(key)} = [^\n#]*", f"{key} = {value} ", body,
                          flags=re.M)
        if n == 0:
            body += f"\n{key} = {value}\n"
        text = head + sep + body + nxt + rest
    path = folder / "study.toml"
    path.write_text(text)
    try:
        load_study(str(path))
    except OptdesignError as exc:
        raise RuntimeError(f"--set {' '.join(overrides)}: {exc}") from None
    return str(path)


def study_budget(study: str) -> dict:
    """The search settings that set a run's budget.

    ``[hopping]`` per robot, ``[descent]``, and ``[exact]`` for a study whose methods
    include the exact judge.
    """
    from dataclasses import asdict

    from optdesign.study.config import load_study

    s = load_study(study)
    out = {"hopping": {r: asdict(s.hopping_for(r)) for r in s.robots},
           "descent": asdict(s.descent)}
    if "exact" in s.methods:
        out["exact"] = asdict(s.exact)
    return out


def _run_seed(args, study: str, seed: int, out_dir: Path) -> dict:
    cmd = [sys.executable, "-m", "optdesign", "run", study, "--seed", str(seed),
           "--out", str(out_dir), "--workers", str(args.workers), "--no-progress",
           "--no-figures", "--no-collisions"]
    if args.robots:
        cmd += ["--robots", *args.robots]
    if args.quick:
        cmd += ["--starts", "4"]
    wall, timings, summary = timed_study_run(cmd, out_dir,
                                             label=f"seed {seed}: the study run")
    return _collect(seed, wall, " ".join(["optdesign"] + cmd[3:]), out_dir, timings, summary)


def _collect(seed: int, wall: float, command: str, out_dir: Path, timings: dict,
             summary: dict) -> dict:
    """One seed's entry of the benchmark from its finished results folder."""
    robots = {}
    for row in summary["rows"]:
        rec = json.loads((out_dir / f"{row['robot']}.json").read_text())
        hop = rec.get("hopping") or {}
        robots[row["robot"]] = {
            "M": rec["M"], "method": rec["method"], "design": rec["design"],
            "x": [rec["design"][v] for v in rec["variables"]],
            "variables": rec["variables"],
            "bounds": rec["bounds"], "M_nested": rec["nested"]["best_M"],
            "M_chains": [c["best_M"] for c in hop.get("chains") or []],
            **stage_numbers(rec),
            "wall_time": timings.get(row["robot"], {}),
            "near_best": (hop.get("near_best") or {}).get("designs"),
            "M_exact_start": ((rec.get("exact") or {}).get("start") or {}).get("M"),
            "infeasible_from": rec.get("infeasible_from"),
            # every optimum and start the record keeps: the funnels and the coverage
            "visited": fn.visited(rec),
        }
    return {"seed": seed, "wall_time": wall, "command": command, "robots": robots}


def collect_run(folder: Path) -> dict:
    """A seed's entry from a results folder a study run finished (``--from-runs``).

    The seed, the robots and the process wall time (``timings.json`` ``all``) are the
    folder's own; so is the command (``provenance.json``).

    Raises:
        ValueError: The folder is not a finished results folder of a study run.
    """
    folder = Path(folder)
    try:
        timings = json.loads((folder / "timings.json").read_text())
        summary = json.loads((folder / "summary.json").read_text())
        provenance = json.loads((folder / "provenance.json").read_text())
        seed = int(summary.get("seed", provenance.get("seed")))
    except (OSError, ValueError, TypeError, KeyError) as exc:
        raise ValueError(f"{folder}: not a finished results folder of optdesign run "
                         f"({type(exc).__name__}: {exc})") from exc
    command = provenance.get("command") or f"optdesign run --seed {seed}"
    return _collect(seed, float(timings.get("all", float("nan"))), command, folder, timings,
                    summary)


def stage_numbers(rec: dict) -> dict:
    """M before and after each stage of a ``<robot>.json`` record, and the steps' costs.

    From the record's stage reports (``stages``; :func:`~optdesign.study.records.
    hopping_steps` for the hopping's steps), or from the fields of a record written before
    them. Keys: ``M_before_hopping`` (the best of the nested and lifted stages),
    ``M_after_hopping``, ``M_before_descent`` (M before the step that follows the
    generations), ``M_before_kicks``, ``M_before_settle`` (None where the step did not run,
    except the first two) and the process-seconds ``descent_cost`` (its kicks included),
    ``kick_cost``, ``settle_cost``.
    """
    reports = stage_reports(rec)
    if reports is not None:
        # the search without its global phase: the best after the nested and lifted stages
        early = [r for r in reports if r.name in ("nested", "lifted")]
        before = early[-1].M_after if early else None
        hop = stage_report(rec, "hopping")
        after = hop.M_after if hop is not None else None
    else:
        before = min([rec["nested"]["best_M"]] + [
            s["M_reverified"] for s in rec["lifted"]["starts"] if s["M_reverified"] is not None])
        after = (rec.get("hopping") or {}).get("best_M")
    steps = {s["name"]: s for s in hopping_steps(rec)}
    coarse = steps.get("coarse")

    def cost(*names):
        return sum(steps[n]["cost_s"] or 0.0 for n in names if n in steps)

    last = list(steps.values())[-1]["M_after"] if steps else None
    return {
        "M_before_hopping": before, "M_after_hopping": after,
        "M_before_descent": (steps["descent"]["M_before"] if "descent" in steps
                             else (coarse or {}).get("M_after")),
        # the design kicks are the descent's last step
        "M_before_kicks": steps["kicks"]["M_before"] if "kicks" in steps else None,
        "kick_cost": cost("kicks"),
        "descent_cost": cost("descent", "kicks"),
        "M_before_settle": steps["settle"]["M_before"] if "settle" in steps else last,
        "settle_cost": cost("settle"),
    }


def _design_spread(xs: list[list[float]], names: list[str]) -> str:
    """Largest difference over seeds of each variable (mm for lengths, degrees for β)."""
    X = np.array(xs)
    d = X.max(axis=0) - X.min(axis=0)
    parts = [f"{n} {math.degrees(v):.1f}°" if n == "beta" else f"{n} {v * 1e3:.0f} mm"
             for n, v in zip(names, d)]
    return ", ".join(parts)


def _variables(study: str, robot: str) -> list[str]:
    from optdesign.study.config import load_study

    return list(load_study(study).variables(robot))


def run(args) -> int:
    """Run the study for every seed and write the table.

    Without ``--seeds`` (and ``--from-json``) the seeds are drawn afresh (:func:`draw_seeds`).
    """
    args.seeds_drawn = False
    if (not getattr(args, "from_json", None) and not getattr(args, "from_runs", None)
            and getattr(args, "seeds", None) is None):
        n = getattr(args, "n_seeds", MIN_SEEDS)
        if n < 1:
            sys.stderr.write(f"--n-seeds must be at least 1, got {n}\n")
            return 2
        args.seeds, args.seeds_drawn = draw_seeds(n), True
        print(f"seeds drawn from the OS entropy: {' '.join(map(str, args.seeds))} "
              f"(repeat with --seeds {' '.join(map(str, args.seeds))})", flush=True)
    if args.seeds is not None and len(args.seeds) != len(set(args.seeds)):
        sys.stderr.write("--seeds must be distinct\n")
        return 2
    runs = []
    if getattr(args, "from_runs", None):  # tabulate finished run folders (no study is run)
        try:
            runs = [collect_run(Path(d)) for d in args.from_runs]
        except ValueError as exc:
            sys.stderr.write(f"{exc}\n")
            return 2
        args.seeds = [r["seed"] for r in runs]
        args.seeds_drawn = bool(getattr(args, "seeds_drawn_flag", False))
        if len(args.seeds) != len(set(args.seeds)):
            sys.stderr.write("--from-runs: two folders of one seed\n")
            return 2
        args.budget = study_budget(args.study)
        return _tabulate(args, runs)
    if args.from_json:  # re-tabulate stored runs (no study is run)
        try:
            stored = merge_stored([read_stored(p) for p in args.from_json])
        except ValueError as exc:
            sys.stderr.write(f"{exc}\n")
            return 2
        runs = stored["runs"]
        args.seeds, args.set = stored["seeds"], stored.get("overrides", [])
        args.seeds_drawn = bool(stored.get("seeds_drawn", False))
        args.study = stored["study"]
        args.budget = stored.get("budget")
        args.load_at_end = stored.get("load_average_end")
        args.best_known_given = stored.get("best_known_given")
        args.merged_from = stored.get("merged_from")
        from optdesign.study.config import load_study

        ran = list(runs[0]["robots"])
        args.robots = None if ran == list(load_study(args.study).robots) else ran
        return _tabulate(args, runs)
    # the seeds' results folders: removed when the benchmark ends, kept when it is stopped
    # (Ctrl-C) or a run fails, so that the seeds it finished can be tabulated (--from-runs)
    tmp = Path(tempfile.mkdtemp(prefix="optdesign-robustness-"))
    print(f"run folders: {tmp}", flush=True)
    try:
        try:
            study = _study_with(args.study, args.set, tmp)
        except RuntimeError as exc:
            sys.stderr.write(f"{exc}\n")
            return 2
        args.budget = study_budget(study)
        for s in args.seeds:
            try:
                runs.append(_run_seed(args, study, s, tmp / f"seed-{s}"))
            except RuntimeError as exc:
                sys.stderr.write(f"{exc}\n")
                return 1
            r = runs[-1]
            print(f"seed {s}: " + ", ".join(f"{k} {v['M'] * 1e4:.4f}e-4"
                                            for k, v in r["robots"].items())
                  + f" ({r['wall_time']:.0f} s)", flush=True)
    except KeyboardInterrupt:
        done = " ".join(str(tmp / f"seed-{r['seed']}") for r in runs)
        sys.stderr.write(f"stopped after {len(runs)} of {len(args.seeds)} seeds; their "
                         f"folders are kept: tabulate them with --study {args.study} "
                         f"--from-runs {done}\n")
        return 130
    else:
        code = _tabulate(args, runs)
        shutil.rmtree(tmp, ignore_errors=True)
        return code


def read_stored(spec: str) -> tuple[str, dict]:
    """A stored benchmark from ``FILE`` or ``FILE:ROBOT[,ROBOT…]`` (only those robots).

    With a selection, each run's wall time becomes the sum of the selected robots' study
    times (``timings.json``: the run's own start-up is left out).

    Raises:
        ValueError: The file is missing or not a robustness benchmark, or lacks a robot named.
    """
    path, robots = spec, None
    head, colon, tail = spec.rpartition(":")
    if colon and not Path(spec).exists() and tail and "/" not in tail:
        path, robots = head, tail.split(",")
    if not Path(path).is_file():
        raise ValueError(f"{path}: no such robustness benchmark file")
    d = json.loads(Path(path).read_text())
    if not isinstance(d, dict) or "runs" not in d or "seeds" not in d:
        raise ValueError(f"{path}: not a robustness benchmark (no 'runs' and 'seeds'); "
                         "expected the JSON of optdesign bench robustness")
    if robots is None:
        return spec, d
    have = list(d["runs"][0]["robots"])
    if missing := [r for r in robots if r not in have]:
        raise ValueError(f"{path}: no robot {', '.join(missing)} (it has {', '.join(have)})")
    runs = []
    for r in d["runs"]:
        kept = {k: v for k, v in r["robots"].items() if k in robots}
        # the run's wall time covered every robot: keep the selected robots' study times
        runs.append({**r, "robots": kept,
                     "wall_time": sum(v["wall_time"].get("total", 0.0) for v in kept.values())})
    return spec, {**d, "runs": runs}


def merge_stored(files: list[tuple[str, dict]]) -> dict:
    """One stored benchmark from several of one study and seeds, other robots.

    Run k of the result holds the robots of run k of every file (the same seed); its wall
    time is their sum (the runs were made one after the other) and its command theirs,
    joined by "; ". Files of other overrides (``--set``) merge too: the result's overrides
    are then each file's, prefixed by its robots (``"panda: chains=1"``), for a budget per
    robot. One file is returned as it is.

    Raises:
        ValueError: The files differ in study or seeds, or share a robot.
    """
    if len(files) == 1:
        return files[0][1]
    (p0, first), merged_robots = files[0], {}
    for path, d in files:
        for key in ("study", "seeds"):
            if d.get(key) != first.get(key):
                raise ValueError(f"{path}: {key} is {d.get(key)!r}, but {p0} has "
                                 f"{first.get(key)!r}; only runs of one study and seeds "
                                 "can be merged")
        for name in d["runs"][0]["robots"]:
            if name in merged_robots:
                raise ValueError(f"{path}: robot {name} is also in {merged_robots[name]}")
            merged_robots[name] = path
    overrides = first.get("overrides") or []
    if any((d.get("overrides") or []) != overrides for _, d in files):
        overrides = [f"{','.join(d['runs'][0]['robots'])}: {o}"
                     for _, d in files for o in d.get("overrides") or []]
    runs = []
    for parts in zip(*(d["runs"] for _, d in files)):
        runs.append({"seed": parts[0]["seed"],
                     "wall_time": sum(r["wall_time"] for r in parts),
                     "command": "; ".join(r["command"] for r in parts),
                     "robots": {k: v for r in parts for k, v in r["robots"].items()}})
    loads = [d.get("load_average_end") for _, d in files if d.get("load_average_end")]
    budgets = [d.get("budget") for _, d in files]
    return {**first, "runs": runs, "overrides": overrides,
            # one budget only if every file had it (else see each file's)
            "budget": budgets[0] if all(b == budgets[0] for b in budgets) else None,
            "merged_from": [str(p) for p, _ in files],
            "load_average_end": max(loads, key=lambda a: a[0]) if loads else None}


def committed_record(study: str, robot: str) -> dict | None:
    """The study's committed record of ``robot`` (its ``output`` folder): M, x, file; or None."""
    from optdesign.errors import OptdesignError
    from optdesign.study.config import load_study

    try:
        s = load_study(study)
        path = Path(s.output) / f"{robot}.json"
        rec = json.loads(path.read_text())
        x = [float(rec["design"][k]) for k in s.variables(robot)]
        return {"M": float(rec["M"]), "x": x, "file": str(path)}
    except (OptdesignError, OSError, KeyError, TypeError, ValueError):
        return None


def best_known(runs: list[dict], robot: str, variables: list[str], committed: dict | None,
               given: float | None) -> dict:
    """The best M known of ``robot``: the lowest of the seeds, the record and ``given``.

    Returns ``{"M", "x", "source"}``; ``x`` is the design of the best of the seeds and the
    committed record (a ``--best-known`` value has none), used for the design distances.
    """
    cands = [(r["robots"][robot]["M"], r["robots"][robot]["x"], f"seed {r['seed']}")
             for r in runs]
    if committed is not None:
        cands.append((committed["M"], committed["x"], "committed record"))
    M, x, source = min(cands, key=lambda c: c[0])
    if given is not None and given < M:
        return {"M": float(given), "x": x, "source": "--best-known"}
    return {"M": float(M), "x": x, "source": source}


def design_distance(xs: list[list[float]], x_best, variables: list[str]) -> dict:
    """Max over the seeds of ``|x − x_best|`` per variable: mm for lengths, degrees for β."""
    d = np.abs(np.asarray(xs, dtype=float) - np.asarray(x_best, dtype=float)).max(axis=0)
    return {n: (math.degrees(v) if n == "beta" else v * 1e3) for n, v in zip(variables, d)}


def _bounds(study: str, robot: str, runs: list[dict], variables: list[str]):
    """(lower, upper) of the design in the order of ``variables``: the runs' or the study's."""
    b = runs[0]["robots"][robot].get("bounds") or {}
    if all(v in b for v in variables):
        return [b[v][0] for v in variables], [b[v][1] for v in variables]
    from optdesign.study.config import load_study

    lo, hi = load_study(study).bounds_of(robot)
    return list(lo), list(hi)


def funnel_stats(runs: list[dict], robot: str, variables: list[str], bounds,
                 committed: dict | None, distance: float) -> dict:
    """Funnels the runs visited and how much of the design box they covered.

    The optima of every run (its final design, and where the run stored them every optimum
    it visited: ``visited``) and the committed record's design are pooled and grouped into
    funnels (:func:`optdesign.bench.funnels.funnels`); optima with a penalised M (a point
    left infeasible, M ≥ the record's ``infeasible_from``) are left out, final designs
    never. The best funnel is that of the lowest M pooled.

    Returns:
        ``final_funnels``: the funnel of each seed's final design (0 = the best);
        ``distinct_final``: how many distinct; ``reach_best``: how many seeds end in the
        best funnel; ``visited``: distinct funnels among all pooled optima (None when no
        run stored its optima), ``visited_per_run``; ``coverage_per_run`` and
        ``coverage_union``: the fraction of the coverage grid's cells the runs' evaluated
        designs (optima and starts) touch (:func:`optdesign.bench.funnels.coverage`);
        ``best_funnel_M``, ``best_funnel_source``.
    """
    lower, upper = bounds
    X, M, owner, source = [], [], [], []
    stored = False
    for k, r in enumerate(runs):
        rob = r["robots"][robot]
        X.append(rob["x"])
        M.append(rob["M"])
        owner.append(k)
        source.append(f"seed {r['seed']}")
        vis = rob.get("visited")
        if vis:
            stored = True
            limit = rob.get("infeasible_from") or math.inf
            for o in vis["optima"]:
                if o["stage"] != "final" and o["M"] < limit:
                    X.append(o["x"])
                    M.append(o["M"])
                    owner.append(k)
                    source.append(f"seed {r['seed']} ({o['stage']})")
    if committed is not None:
        X.append(committed["x"])
        M.append(committed["M"])
        owner.append(-1)
        source.append("committed record")
    U = fn.scaled(X, lower, upper)
    labels = fn.funnels(U, M, distance)
    owner = np.asarray(owner)
    finals = [int(labels[np.flatnonzero(owner == k)[0]]) for k in range(len(runs))]
    cover = []
    for k, r in enumerate(runs):
        vis = r["robots"][robot].get("visited")
        if vis:
            pts = [o["x"] for o in vis["optima"]] + vis["starts"]
            cover.append(fn.scaled(pts, lower, upper))
    best = int(np.argmin(M))
    return {"final_funnels": finals, "distinct_final": len(set(finals)),
            "reach_best": int(sum(f == int(labels[best]) for f in finals)),
            "visited": int(len(set(labels[owner >= 0]))) if stored else None,
            "visited_per_run": [int(len(set(labels[owner == k]))) for k in range(len(runs))]
            if stored else None,
            "coverage_per_run": [fn.coverage(c) for c in cover] if cover else None,
            "coverage_union": fn.coverage(np.vstack(cover)) if cover else None,
            "best_funnel_M": float(M[best]), "best_funnel_source": source[best]}


def _tabulate(args, runs: list[dict]) -> int:
    """Write robustness.{json,md} from the runs of every seed."""
    robots = list(runs[0]["robots"])
    given = dict(getattr(args, "best_known_given", None) or {})
    given.update(dict(getattr(args, "best_known", None) or []))
    distance = getattr(args, "funnel_distance", fn.FUNNEL_DISTANCE)
    table = {}
    for name in robots:
        Ms = [r["robots"][name]["M"] for r in runs]
        names = [k for k in runs[0]["robots"][name]["design"]]
        # the order of x (the bounds are stored with sorted keys, so not from them)
        variables = runs[0]["robots"][name].get("variables") or _variables(args.study, name)
        committed = committed_record(args.study, name)
        known = best_known(runs, name, variables, committed, given.get(name))
        table[name] = {
            "M": Ms, "spread": max(Ms) / min(Ms) - 1.0,
            "worst_vs_best_known": max(Ms) / known["M"],
            "best_known": known["M"], "best_known_source": known["source"],
            "committed_M": None if committed is None else committed["M"],
            "design_distance": design_distance([r["robots"][name]["x"] for r in runs],
                                               known["x"], variables),
            "funnels": funnel_stats(runs, name, variables, _bounds(args.study, name, runs,
                                                                   variables),
                                    committed, distance),
            "M_nested": [r["robots"][name]["M_nested"] for r in runs],
            "M_before_hopping": [r["robots"][name]["M_before_hopping"] for r in runs],
            "wall_before_hopping": [r["robots"][name]["wall_time"].get("nested", 0.0)
                                    + r["robots"][name]["wall_time"].get("lifted", 0.0)
                                    for r in runs],
            # the global phase: the basin hopping or the exact judge's search
            "wall_hopping": [r["robots"][name]["wall_time"].get("hopping", 0.0)
                             + r["robots"][name]["wall_time"].get("exact", 0.0)
                             for r in runs],
            "M_after_hopping": [r["robots"][name].get("M_after_hopping") for r in runs],
            "M_chains": [r["robots"][name].get("M_chains") or [] for r in runs],
            "M_before_descent": [r["robots"][name].get("M_before_descent") for r in runs],
            "descent_cost": [r["robots"][name].get("descent_cost", 0.0) for r in runs],
            "M_before_kicks": [r["robots"][name].get("M_before_kicks") for r in runs],
            "kick_cost": [r["robots"][name].get("kick_cost", 0.0) for r in runs],
            # after the kicks: before the settling solves where they ran, else the final M
            "M_after_kicks": [r["robots"][name].get("M_before_settle")
                              or r["robots"][name].get("M_after_hopping") for r in runs],
            "M_before_settle": [r["robots"][name].get("M_before_settle") for r in runs],
            "settle_cost": [r["robots"][name].get("settle_cost", 0.0) for r in runs],
            "design_spread": _design_spread([r["robots"][name]["x"] for r in runs], variables),
            "methods": [r["robots"][name]["method"] for r in runs],
            "M_exact_start": [r["robots"][name].get("M_exact_start") for r in runs],
            "variables": variables, "design_names": names,
        }
    walls = [r["wall_time"] for r in runs]
    data = {"study": args.study, "overrides": args.set, "seeds": args.seeds,
            "seeds_drawn": bool(getattr(args, "seeds_drawn", False)),
            "repeat": f"--seeds {' '.join(map(str, args.seeds))}",
            "best_known_given": given, "funnel_distance": distance,
            "coverage_cells": fn.COVERAGE_CELLS,
            "budget": getattr(args, "budget", None), "runs": runs,
            "table": table,
            "spread_goal": SPREAD_GOAL,
            "wall_time_median": float(np.median(walls)), "cpu_count": os.cpu_count(),
            "load_average_end": getattr(args, "load_at_end", None) or os.getloadavg(),
            "quick": bool(args.quick)}
    merged = getattr(args, "merged_from", None)
    if merged:
        data["merged_from"] = merged
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{args.name}.json").write_text(json.dumps(data, indent=1) + "\n")
    name = f" --name {args.name}" if args.name != "robustness" else ""
    cmd = "optdesign bench robustness"
    if args.study != "filippeschi2021":
        cmd += f" --study {args.study}"
    cmd += f" --seeds {' '.join(map(str, args.seeds))}"
    runs_from = getattr(args, "from_runs", None)
    if runs_from:  # finished run folders, tabulated
        robot_flag = f" --robots {' '.join(args.robots)}" if args.robots else ""
        drawn_flag = " --seeds-drawn" if data["seeds_drawn"] else ""
        cmd = (f"optdesign bench robustness --study {args.study} --from-runs "
               f"{' '.join(Path(d).name for d in runs_from)}{drawn_flag}{name}`, tabulating "
               f"the results folders that finished runs of `{cmd}{robot_flag}")
    elif merged:  # the invocations ran other robots each; --set is named below
        cmd = (f"optdesign bench robustness --from-json {' '.join(merged)}{name}`, merging "
               f"per seed the runs of separate invocations of `{cmd}")
    else:
        if args.robots:
            cmd += f" --robots {' '.join(args.robots)}"
        if args.set:
            cmd += f" --set {' '.join(args.set)}"
        cmd += name
        if getattr(args, "from_json", None):  # stored runs re-tabulated: both commands
            cmd = (f"optdesign bench robustness --from-json {' '.join(args.from_json)}"
                   f"{name}` from the runs stored there, made by `{cmd}")
    drawn = ("drawn afresh from the OS entropy when the runs were made"
             if data["seeds_drawn"] else "given with --seeds")
    L = [f"# Benchmark: reproducibility of the optimum over seeds (`{args.study}`)", "",
         f"Produced by `{cmd}`: the study (`optdesign run {args.study} --seed S "
         "--no-figures --no-collisions`"
         + (f", its [hopping] with {', '.join(args.set)}" if args.set else "") +
         ") once per seed, one run after the other "
         f"({os.cpu_count()} CPUs, shared machine; load average at the end "
         f"{data['load_average_end'][0]:.2f}). The seeds were {drawn} (repeat with "
         f"`{data['repeat']}`). Goal of the seed-robust search: per robot, every seed's best "
         f"M within {SPREAD_GOAL:.0%} of every other seed's, and no worse than 1.01 × the "
         "best M known (the smallest of the seeds here, of the study's committed record "
         "and of `--best-known`" + (": " + ", ".join(f"{k} {v * 1e4:.4f}e-4"
                                                      for k, v in given.items())
                                     if given else "") + ").", "",
         "Best M [1e-4] per seed:", "",
         "| robot | " + " | ".join(f"seed {s}" for s in args.seeds)
         + " | spread | worst / best | best known [1e-4] (source) | worst / best known | "
           "spread goal | nested MultiStart alone (range) |",
         "|---|" + "---|" * (len(args.seeds) + 6)]
    for name, t in table.items():
        ok = t["spread"] <= SPREAD_GOAL and t["worst_vs_best_known"] <= 1.0 + SPREAD_GOAL
        verdict = ("met" if ok and len(t["M"]) >= MIN_SEEDS else
                   f"within, but < {MIN_SEEDS} seeds" if ok else "**not met**")
        L.append(f"| {name} | " + " | ".join(f"{m * 1e4:.4f}" for m in t["M"])
                 + f" | {t['spread']:.2%} | {max(t['M']) / min(t['M']):.3f} | "
                 f"{t['best_known'] * 1e4:.4f} ({t['best_known_source']}) | "
                 f"{t['worst_vs_best_known']:.3f} | "
                 f"{verdict} | {_nested_range(t['M_nested'])} |")
    L += _funnel_lines(table, data)
    exact = any(m is not None for t in table.values() for m in t["M_exact_start"])
    glob = "the exact judge's search" if exact else "basin hopping"
    L += ["", "The trade-off, from the same runs: the study without its global phase (nested "
          f"MultiStart + lifted NLP), after {glob} (the full study). Spread of M over the "
          "seeds and median wall time up to that phase:", "",
          f"| robot | spread without {glob} | wall [s] | spread with it | wall [s] |",
          "|---|---|---|---|---|"]
    for name, t in table.items():
        b = t["M_before_hopping"]
        to_hop = np.add(t["wall_before_hopping"], t["wall_hopping"])
        L.append(f"| {name} | {max(b) / min(b) - 1:.1%} | "
                 f"{np.median(t['wall_before_hopping']):.0f} | {t['spread']:.1%} | "
                 f"{np.median(to_hop):.0f} |")
    descended = _stage_rows(table, "M_before_descent", "M_after_kicks", "descent_cost")
    kicks_ran = any(m is not None for t in table.values() for m in t["M_before_kicks"])
    L += _stage_table("The closed-form descent after the hopping (`[descent]`"
                      + (", its design kicks included" if kicks_ran else "") + "), from the same "
                      "runs: best M [1e-4] per seed before it and after it, and its median "
                      "cost in process-seconds (the sum over its NLP solves, independent of "
                      "the number of workers):", "the descent", descended)
    kicked = _stage_rows(table, "M_before_kicks", "M_after_kicks", "kick_cost",
                         costed=False)
    L += _stage_table("The design kicks, last step of the descent (`kick_passes`, "
                      "`kick_fraction`), from the same runs: best M [1e-4] per seed before "
                      "them and after them, and their median cost in process-seconds (part "
                      "of the descent's above):", "the kicks", kicked)
    settled = _stage_rows(table, "M_before_settle", "M_after_hopping", "settle_cost")
    L += _stage_table("The settling solves after the kicks (`[descent] settle_solves`: the "
                      "best optimum re-solved from its own design and joints while that lowers "
                      "M), from the same runs: best M [1e-4] per seed before them and after "
                      "them, and their median cost in process-seconds:", "the settling",
                      settled)
    chained = [(n, t) for n, t in table.items()
               if t.get("M_chains") and all(len(c) > 1 for c in t["M_chains"])]
    if chained:
        k_max = min(len(c) for _, t in chained for c in t["M_chains"])
        L += ["", "Independent coarse searches (`chains`), from the same runs: the spread over "
              "the seeds of the best M of the first k chains alone, before the descent "
              "(each chain's best M per seed in brackets):", "",
              "| robot | " + " | ".join(f"k = {k}" for k in range(1, k_max + 1))
              + " | chains per seed [1e-4] |",
              "|---|" + "---|" * (k_max + 1)]
        for name, t in chained:
            cells = []
            for k in range(1, k_max + 1):
                best = [min(np.inf if m is None else m for m in c[:k]) for c in t["M_chains"]]
                cells.append(f"{max(best) / min(best) - 1:.1%}")
            per = "; ".join("(" + ", ".join("–" if m is None else f"{m * 1e4:.4f}" for m in c)
                            + ")"
                            for c in t["M_chains"])
            L.append(f"| {name} | " + " | ".join(cells) + f" | {per} |")
    L += ["", "Largest difference of each design variable over the seeds:", ""]
    for name, t in table.items():
        L.append(f"- {name}: {t['design_spread']}")
    L += ["", "Distinct designs within 1 % of each run's best M (from the run's "
          "`hopping.near_best`):", ""]
    for name in robots:
        for r in runs:
            near = r["robots"][name]["near_best"] or []
            if len(near) > 1:
                L.append(f"- {name}, seed {r['seed']}: {len(near)} designs, M "
                         + ", ".join(f"{d['M'] * 1e4:.4f}" for d in near))
    L += ["", f"Wall time per run [s]: {', '.join(f'{w:.0f}' for w in walls)} "
          f"(median {np.median(walls):.0f} s; no figures, no collision step).", ""]
    (out / f"{args.name}.md").write_text("\n".join(L))
    print("\n".join(L))
    return 0


def _funnel_lines(table: dict, data: dict) -> list[str]:
    """The design distances and the funnels table (:func:`funnel_stats`)."""
    d, cells = data["funnel_distance"], data["coverage_cells"]
    L = ["", "How far the seeds' designs lie from the best known design (the best of the seeds "
         "and the committed record): the largest |Δ| over the seeds per variable (mm; β in "
         "degrees):", "", "| robot | largest Δ over the seeds, absolute |", "|---|---|"]
    for name, t in table.items():
        L.append(f"| {name} | " + ", ".join(
            f"{v} {t['design_distance'][v]:.2f}°" if v == "beta" else
            f"{v} {t['design_distance'][v]:.1f} mm" for v in t["variables"]) + " |")
    L += ["", "Funnels: the optima of every run (its final design and every optimum its "
          "record keeps — nested minima, lifted starts, hopping and descent solves, the exact "
          "judge's start and best; penalised ones left out) and the committed record's "
          "design, grouped best-first into funnels of optima within "
          f"{d:.0%} of each variable's range of the funnel's best "
          "(`optdesign.bench.funnels`). Best funnel: that of the lowest M. Coverage: the "
          f"fraction of the {cells} × … × {cells} cells (each variable's range cut into "
          f"{cells} equal parts) of the design box that a run's evaluated designs (the "
          "optima and the starts its record keeps) touch; median over the runs, and all "
          "runs together:", "",
          "| robot | best funnel M [1e-4] (from) | seeds ending in it | distinct funnels of "
          "the final designs | funnels visited, all runs (per run) | coverage per run "
          "(all runs) |", "|---|---|---|---|---|---|"]
    for name, t in table.items():
        f = t["funnels"]
        vis = ("–" if f["visited"] is None else
               f"{f['visited']} ({', '.join(map(str, f['visited_per_run']))})")
        cov = ("–" if f["coverage_per_run"] is None else
               f"{np.median(f['coverage_per_run']):.1%} ({f['coverage_union']:.1%})")
        L.append(f"| {name} | {f['best_funnel_M'] * 1e4:.4f} ({f['best_funnel_source']}) | "
                 f"{f['reach_best']}/{len(f['final_funnels'])} | {f['distinct_final']} | "
                 f"{vis} | {cov} |")
    return L


def _stage_rows(table: dict, before: str, after, cost: str, costed: bool = True) -> list:
    """Rows (robot, M before, M after, costs) for :func:`_stage_table` of one stage.

    A robot has a row when some run holds its M before the stage (``before``) and, if
    ``costed``, some run spent on it. ``after`` is a key of the table (an older file without
    it gives the final M) or a function of the robot's table.
    """
    rows = []
    for name, t in table.items():
        b = [m for m in t.get(before) or [] if m is not None]
        if not b or (costed and not any(t.get(cost) or [])):
            continue
        a = after(t) if callable(after) else t.get(after, t["M_after_hopping"])
        rows.append((name, b, [m for m in a if m is not None], t[cost]))
    return rows


def _stage_table(caption: str, stage: str, rows: list) -> list[str]:
    """Lines of a before/after table of one stage: rows of (robot, before, after, costs)."""
    if not rows:
        return []
    L = ["", caption, "", f"| robot | before {stage} | spread | after it | spread | "
         "cost [process-s] |", "|---|---|---|---|---|---|"]
    for name, b, a, cost in rows:
        L.append(f"| {name} | {', '.join(f'{m * 1e4:.4f}' for m in b)} | "
                 f"{max(b) / min(b) - 1:.1%} | {', '.join(f'{m * 1e4:.4f}' for m in a)} | "
                 f"{max(a) / min(a) - 1:.1%} | {np.median(cost):.0f} |")
    return L
