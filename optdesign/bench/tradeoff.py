"""``optdesign bench tradeoff``: reproducibility of the optimum against the search budget.

The seed-robust search asks, if the seed-independent optimum (every seed's best M within 1 % of
every other seed's and within 1.01 × the best known) cannot be had within the 120 s target, for
the measured trade-off — spread of M against wall time — and for the smallest budget that meets
the 1 % spread. Each *budget point* is one ``optdesign bench robustness`` benchmark (its JSON
file; several files of one point, the same study, seeds and overrides but other robots, are
merged per seed as by ``bench robustness --from-json``). No study is run here: the table is
made from the stored runs, so every number in it comes from the robustness benchmark named
beside it.

Per point and robot: the spread ``max M / min M − 1`` over the seeds, the worst M against
the best known (the smallest over every point here and the reference values), and the
median of the robot's study time (``timings.json``: its optimisation, without the process
start-up); per point the median of the sum of its robots' study times, the same measure for
whole, merged and robot-selected benchmarks (``FILE:ROBOTS``). The cheapest point that meets
the goal on every robot is named, and per robot the cheapest point meeting it there (a
budget per robot, ``[hopping.<robot>]``). Writes ``tradeoff.md``, ``tradeoff.json`` and
``tradeoff.png``. ``tradeoff.json`` keeps each point's runs (best M and study time per seed
and robot), so ``--from-json`` re-makes the table and the figure from it alone, without the
robustness files it was first made from.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from optdesign.bench.robustness import KNOWN_BEST, MIN_SEEDS, SPREAD_GOAL, merge_stored, read_stored

#: Wall-time target of the whole default study on the 2-core machine (a study a user reruns
#: after each change).
TARGET_WALL = 120.0


def add_arguments(p) -> None:
    """Options of ``optdesign bench tradeoff``."""
    p.add_argument("--point", nargs="+", action="append",
                   metavar="[LABEL=]JSON[:ROBOTS]",
                   help="one budget point: its robustness JSON files (merged per seed; "
                        "FILE:R1,R2 takes only those robots), the first optionally prefixed "
                        "by a label, e.g. --point 'full=a.json' b.json:ur5; repeat --point for "
                        "each budget point")
    p.add_argument("--reject", nargs="+", default=[], metavar="LABEL=REASON",
                   help="points found wanting for a reason the spread does not show (e.g. "
                        "an optimum that one more solve lowers): shown with the reason, "
                        "never chosen")
    p.add_argument("--from-json", metavar="PATH",
                   help="re-tabulate the points stored in a tradeoff.json (instead of --point)")
    p.add_argument("--name", default="tradeoff", help="output file stem")


def _label(stored: dict) -> str:
    """A point's name from its overrides (``bench robustness --set``)."""
    return ", ".join(stored.get("overrides") or []) or "the study as given"


def load_point(items: list[str]) -> dict:
    """One budget point from ``[LABEL=]JSON JSON …`` (module docstring).

    Raises:
        ValueError: A file is missing, is not a robustness benchmark, or the files cannot be
            merged (other study, seeds or overrides, or a robot twice).
    """
    first, files = items[0], list(items)
    label = None
    if "=" in first and not Path(first).exists():  # the label may hold "=", the file not
        label, _, files[0] = first.rpartition("=")
    stored = merge_stored([read_stored(f) for f in files])
    return {"label": label or _label(stored), "files": files, "stored": stored}


def stored_points(path: str) -> tuple[list[dict], list[str], str | None]:
    """The points, ``--reject`` items and command of a stored ``tradeoff.json``.

    Raises:
        ValueError: The file is missing or holds no runs per point.
    """
    try:
        data = json.loads(Path(path).read_text())
        points = [{"label": r["label"], "files": r["files"],
                   "stored": {"runs": r["runs"], "seeds": r["seeds"],
                              "overrides": r["overrides"]}} for r in data["points"]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a tradeoff.json with the runs of each point "
                         f"({type(exc).__name__}: {exc})") from None
    reject = [f"{r['label']}={r['rejected']}" for r in data["points"] if "rejected" in r]
    return points, reject, data.get("command")


def _runs_kept(runs: list[dict]) -> list[dict]:
    """What the table needs of a point's runs: per seed and robot, best M and study time."""
    return [{"seed": r["seed"],
             "robots": {n: {"M": v["M"], "wall_time": {"total": v["wall_time"].get("total")}}
                        for n, v in r["robots"].items()}} for r in runs]


def point_row(point: dict, known: dict[str, float]) -> dict:
    """The trade-off figures of one point against the best known M per robot."""
    runs = point["stored"]["runs"]
    robots = {}
    for name in runs[0]["robots"]:
        Ms = [r["robots"][name]["M"] for r in runs]
        walls = [r["robots"][name]["wall_time"].get("total", np.nan) for r in runs]
        spread, worst = max(Ms) / min(Ms) - 1.0, max(Ms) / known[name]
        within = spread <= SPREAD_GOAL and worst <= 1.0 + SPREAD_GOAL
        robots[name] = {"M": Ms, "spread": spread, "worst_vs_best_known": worst,
                        "wall_median": float(np.median(walls)),
                        "met": within and len(Ms) >= MIN_SEEDS,
                        "verdict": ("met" if within and len(Ms) >= MIN_SEEDS else
                                    f"within, but < {MIN_SEEDS} seeds" if within else
                                    "not met")}
    return {"label": point["label"], "files": point["files"],
            "seeds": point["stored"]["seeds"],
            "overrides": point["stored"].get("overrides") or [],
            # the sum of the robots' study times: the same measure for merged, selected
            # and whole runs (a run's start-up is left out)
            "wall_median": float(np.median([sum(v["wall_time"].get("total", np.nan)
                                                for v in r["robots"].values())
                                            for r in runs])),
            "robots": robots, "met": all(r["met"] for r in robots.values()),
            "runs": _runs_kept(runs)}


def known_best(points: list[dict]) -> dict[str, float]:
    """Smallest M per robot over every run of every point and the reference values."""
    best = dict(KNOWN_BEST)
    for p in points:
        for r in p["stored"]["runs"]:
            for name, rob in r["robots"].items():
                best[name] = min(best.get(name, np.inf), rob["M"])
    return best


def cheapest_met(rows: list[dict], robots: list[str]) -> dict | None:
    """The point of smallest median wall time meeting the goal on all ``robots``."""
    met = [r for r in rows if all(n in r["robots"] and r["robots"][n]["met"] for n in robots)]
    return min(met, key=lambda r: r["wall_median"]) if met else None


def cheapest_met_per_robot(rows: list[dict], robots: list[str]) -> dict[str, dict | None]:
    """Per robot, the point of smallest median wall time *of that robot* meeting the goal."""
    out = {}
    for n in robots:
        met = [r for r in rows if n in r["robots"] and r["robots"][n]["met"]]
        out[n] = min(met, key=lambda r: r["robots"][n]["wall_median"]) if met else None
    return out


def _command(points: list[dict], args) -> str:
    """The ``--point`` command line that makes the table from robustness files."""
    cmd = "optdesign bench tradeoff " + " ".join(
        "--point " + " ".join([f"'{p['label']}={p['files'][0]}'", *p["files"][1:]])
        for p in points)
    if args.reject:
        cmd += " --reject " + " ".join(f"'{x}'" for x in args.reject)
    if args.name != "tradeoff":
        cmd += f" --name {args.name}"
    return cmd


def _figure(rows: list[dict], robots: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    markers = "os^Dv"
    for k, name in enumerate(robots):
        mine = [r for r in rows if name in r["robots"]]
        xs = [r["robots"][name]["wall_median"] for r in mine]
        # a spread of exactly 0 is drawn at 1e-4 % so that it shows on the log axis
        ys = [max(r["robots"][name]["spread"] * 100, 1e-4) for r in mine]
        line, = ax.plot(xs, ys, markers[k % len(markers)], label=name, ms=7, alpha=0.8)
        few = [(x, y) for r, x, y in zip(mine, xs, ys) if len(r["seeds"]) < MIN_SEEDS]
        if few:  # points of too few seeds to meet the goal: hollow
            ax.plot(*zip(*few), markers[k % len(markers)], ms=9, mfc="white",
                    color=line.get_color())
        for r, x, y in zip(mine, xs, ys):
            ax.annotate(r["label"], (x, y), textcoords="offset points", xytext=(4, 4),
                        fontsize=6)
    ax.axhline(SPREAD_GOAL * 100, color="k", ls="--", lw=1, label="1 % spread goal")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("median study time of the robot [s]")
    ax.set_ylabel("spread of best M over the seeds [%]")
    ax.set_title(f"Budget against reproducibility (hollow: < {MIN_SEEDS} seeds)",
                 fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(args) -> int:
    """Tabulate the budget points and write tradeoff.{md,json,png}."""
    command = None
    if bool(args.point) == bool(getattr(args, "from_json", None)):
        sys.stderr.write("give either --point (one or more) or --from-json\n")
        return 2
    try:
        if args.point:
            points = [load_point(items) for items in args.point]
        else:
            points, args.reject, command = stored_points(args.from_json)
    except ValueError as exc:
        sys.stderr.write(f"{exc}\n")
        return 2
    known = known_best(points)
    rows = sorted((point_row(p, known) for p in points), key=lambda r: r["wall_median"])
    # the label may hold "=" (e.g. "chains=1"), the reason not
    rejected = {a: b for a, _, b in (x.rpartition("=") for x in args.reject) if a}
    unknown = set(rejected) - {r["label"] for r in rows}
    if unknown or len(rejected) != len(args.reject):
        sys.stderr.write(f"--reject expects LABEL=REASON with the label of a point; got "
                         f"{args.reject}\n")
        return 2
    for r in rows:
        if r["label"] in rejected:
            r["rejected"] = rejected[r["label"]]
            r["met"] = False
            for v in r["robots"].values():
                v["met"], v["verdict"] = False, "rejected"
    order = list(KNOWN_BEST)  # the study's order of robots first
    robots = sorted({n for r in rows for n in r["robots"]},
                    key=lambda n: (order.index(n) if n in order else len(order), n))
    best = cheapest_met(rows, robots)
    per_robot = cheapest_met_per_robot(rows, robots)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = {"points": rows, "best_known": known, "spread_goal": SPREAD_GOAL,
            "target_wall": TARGET_WALL, "min_seeds": MIN_SEEDS,
            "cheapest_met": best["label"] if best else None,
            "cheapest_met_per_robot": {n: r["label"] if r else None
                                       for n, r in per_robot.items()}}
    _figure(rows, robots, out / f"{args.name}.png")
    cmd = command or _command(points, args)
    data["command"] = cmd
    made = (f"Re-made by `optdesign bench tradeoff --from-json {args.from_json}` from the "
            f"runs stored there, first tabulated by `{cmd}`" if command is not None
            else f"Produced by `{cmd}`")
    (out / f"{args.name}.json").write_text(json.dumps(data, indent=1) + "\n")
    L = ["# Benchmark: reproducibility of the optimum against the search budget", "",
         f"{made} from the stored runs of `optdesign bench robustness` (no study is run "
         "here). A point meets the goal when, per robot, every seed's best M lies "
         f"within {SPREAD_GOAL:.0%} of every other seed's and within 1.01 × the best M known "
         "(the smallest over every run here and of the reference runs: "
         + ", ".join(f"{k} {v * 1e4:.4f}e-4" for k, v in known.items() if k in robots)
         + f"), with at least {MIN_SEEDS} seeds. Wall time: median over the seeds of each "
         "robot's study time (`timings.json` of the run: its optimisation, without the "
         "process start-up) and of their sum; the target is "
         f"{TARGET_WALL:.0f} s for the whole default study with an empty Numba cache "
         "(`optdesign bench study`).", "",
         "| budget point | seeds | study time per run [s] | "
         + " | ".join(f"{n}: spread | {n}: worst / best | {n}: wall [s]" for n in robots)
         + " | goal |",
         "|---|---|---|" + "---|---|---|" * len(robots) + "---|"]
    for r in rows:
        cells = []
        for n in robots:
            v = r["robots"].get(n)
            cells.append("– | – | –" if v is None else
                         f"{v['spread']:.2%}{'' if v['met'] else ' (' + v['verdict'] + ')'}"
                         f" | {v['worst_vs_best_known']:.3f} | {v['wall_median']:.0f}")
        goal = ("met" if r["met"] else
                f"**rejected**: {r['rejected']}" if "rejected" in r else "**not met**")
        L.append(f"| {r['label']} | {len(r['seeds'])} | {r['wall_median']:.0f} | "
                 + " | ".join(cells) + f" | {goal} |")
    L += [""]
    if best:
        L.append(f"Smallest budget meeting the goal on every robot: **{best['label']}**, "
                 f"{best['wall_median']:.0f} s of study time per run "
                 f"({best['wall_median'] / TARGET_WALL:.2f} × the {TARGET_WALL:.0f} s target).")
    else:
        L.append("No budget point meets the goal on every robot.")
    if all(per_robot.values()):
        total = sum(per_robot[n]["robots"][n]["wall_median"] for n in robots)
        L += ["", "Per robot, the cheapest point meeting the goal (a budget per robot, "
              "`[hopping.<robot>]`): "
              + "; ".join(f"{n}: {per_robot[n]['label']} "
                          f"({per_robot[n]['robots'][n]['wall_median']:.0f} s)" for n in robots)
              + f". Their study times add to {total:.0f} s (a sum of medians, not a run; "
              f"{total / TARGET_WALL:.2f} × the target)."]
    L += ["", f"Runs of each point (`optdesign bench robustness`, stored per seed in "
          f"`{args.name}.json`; `--from-json` re-makes this table from it):", ""]
    L += [f"- {r['label']}: seeds {' '.join(map(str, r['seeds']))}; "
          + (f"overrides {', '.join(f'`{o}`' for o in r['overrides'])}" if r["overrides"]
             else "no overrides")
          for r in rows]
    L += ["", f"![spread against wall time]({args.name}.png)", ""]
    (out / f"{args.name}.md").write_text("\n".join(L))
    print("\n".join(L))
    return 0
