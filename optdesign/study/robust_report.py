"""The results of a robust study: ``robust.json``, ``robust.md``, ``robust_M.png``.

Per robot, from a :class:`~optdesign.study.robust.RobustOutcome`:

* the designs: the average-patient design and one robust design per objective (mean,
  worst), each with its aggregates over the patients;
* the cross table: every design's M (eq. 9) on every patient, with its infeasible points;
* the losses: on each patient, each design's M over the best M any of the compared designs
  reaches there (M is minimised, so a ratio above 1 is what that design loses), and the
  robust designs' M over the average-patient design's;
* the design differences from the average-patient design, in mm and degrees.

Every number of ``robust.md`` is read from ``robust.json`` by :func:`markdown`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from optdesign.config import REPO_ROOT, resolve_data_file
from optdesign.optimize.robust import AGGREGATES, aggregate
from optdesign.results_format import json_float, json_list
from optdesign.study.config import Study
from optdesign.study.robust import RobustOutcome

#: Variables that are angles (reported in degrees); the others are lengths (mm).
ANGLES = ("beta",)


def _relative(path) -> str:
    p = Path(path).resolve()
    try:
        return str(p.relative_to(REPO_ROOT))
    except ValueError:
        return str(p)


def robust_record(study: Study, out: RobustOutcome) -> dict:
    """The JSON record of one robot's robust study (module docstring)."""
    names = [s.name for s in out.searches]
    cross = {}
    for d in names:
        row = {}
        for p in out.patients:
            e = out.cross[d][p]
            row[p] = {"M": e.M, "feasible_points": int(e.feasible.sum()),
                      "points": int(e.feasible.size), "epsilon_21": json_float(e.epsilon),
                      "mu": json_list(e.mu)}
        cross[d] = row
    M = {d: np.array([cross[d][p]["M"] for p in out.patients]) for d in names}
    best = np.min(np.stack([M[d] for d in names]), axis=0)
    ref = names[0]
    designs = []
    for s in out.searches:
        dx = s.x - out.searches[0].x
        diff = {}
        for k, v in zip(out.variables, dx):
            diff[k] = math.degrees(v) if k in ANGLES else 1e3 * v
        p_s = 1e3 * float(np.linalg.norm(dx[:3]))
        g = [k for k in ("x_G", "y_G", "z_G") if k in out.variables]
        p_g = 1e3 * float(np.linalg.norm([dx[out.variables.index(k)] for k in g]))
        pol = None
        if s.polish is not None:
            pol = {k: (json_list(v) if k == "x" else v) for k, v in s.polish.items()}
        designs.append({
            "name": s.name,
            "objective": "M of the study's patient" if s.name == ref else f"{s.name} of M_k",
            "design": dict(zip(out.variables, (float(v) for v in s.x))),
            "f": s.f,
            "source": s.source,
            "aggregates": {a: aggregate(M[s.name], a) for a in AGGREGATES},
            "difference_from_average": {"per_variable": diff, "p_s_mm": p_s, "p_G_mm": p_g},
            "starts": len(s.runs),
            "distinct_minima": s.n_minima,
            "local_evaluations": int(sum(r.n_evaluations for r in s.runs)),
            "polish": pol,
            "wall_time": s.wall_time,
        })
    return {
        "robot": out.robot,
        "patients": [{"name": p, "file": _relative(resolve_data_file(p, "patient"))}
                     for p in out.patients],
        "study_patient": study.patient,
        "variables": list(out.variables),
        "designs": designs,
        "cross": cross,
        "loss_vs_best": {d: {p: float(M[d][k] / best[k]) for k, p in enumerate(out.patients)}
                         for d in names},
        "ratio_to_average_design": {d: {p: float(M[d][k] / M[ref][k])
                                        for k, p in enumerate(out.patients)} for d in names},
        "settings": {"starts": study.multistart.starts,
                     "local_solver": study.multistart.local_solver,
                     "max_local_evaluations": study.multistart.max_local_evaluations,
                     "objectives": list(study.robust.objectives),
                     "polish": study.robust.polish,
                     "polish_iterations": study.robust.polish_iterations, "seed": study.seed},
        "wall_time": out.wall_time,
        "exchange": out.exchange,
    }


def _ratio(v: float) -> str:
    """A ratio: three decimals, or three digits when a penalty (1e8) makes it huge or tiny."""
    return f"{v:.3f}" if 1e-2 <= v <= 1e3 else f"{v:.3g}"


def _fmt_design(d: dict) -> list[str]:
    return [f"{math.degrees(v):.1f}" if k in ANGLES else f"{v:.3f}"
            for k, v in d["design"].items()]


def markdown(study: Study, records: dict[str, dict], command_line: str) -> str:
    """``robust.md`` from the records of every robot (module docstring)."""
    lines = [f"# Robust design `{study.name}` — results", "",
             f"Produced by `{command_line}` (seed {study.seed}, {study.multistart.starts} "
             f"uniform starts per search, local solver {study.multistart.local_solver}, at "
             f"most {study.multistart.max_local_evaluations} objective evaluations per local "
             "solve).", "",
             "M = Σ λ_i μ̃_i (paper 001 eq. 9) is minimised: lower is better. The design x "
             "is shared by every patient; p_s is read in each patient's frame Σ_S. The "
             "average-patient design is the nested MultiStart on the study's patient alone; "
             "each robust design is the MultiStart of its aggregate (mean or max over the "
             "patients of M_k) from the same starts plus every design found before it; then "
             "each search's local solver restarts from any other design that is better on "
             "its objective, until none is (the exchange). So every design is, by "
             "construction, the best of the compared designs on its own objective.", ""]
    for robot, rec in records.items():
        names = [d["name"] for d in rec["designs"]]
        pats = [p["name"] for p in rec["patients"]]
        lines += [f"## {robot}", "", "### Designs", "",
                  "| design | objective | source | " + " | ".join(
                      f"{v}{' [deg]' if v in ANGLES else ' [m]'}" for v in rec["variables"])
                  + " | mean M [1e-4] | worst M [1e-4] | worst patient |",
                  "|---|---|---|" + "---|" * (len(rec["variables"]) + 3)]
        for d in rec["designs"]:
            worst_p = max(pats, key=lambda p: rec["cross"][d["name"]][p]["M"])
            lines.append(f"| {d['name']} | {d['objective']} | {d['source']} | "
                         + " | ".join(_fmt_design(d))
                         + f" | {1e4 * d['aggregates']['mean']:.4g} | "
                           f"{1e4 * d['aggregates']['worst']:.4g} | {worst_p} |")
        lines += ["", "### M on every patient [1e-4] (infeasible points in brackets)", "",
                  "| patient | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
        for p in pats:
            cells = []
            for d in names:
                c = rec["cross"][d][p]
                bad = c["points"] - c["feasible_points"]
                cells.append(f"{1e4 * c['M']:.4g}" + (f" ({bad})" if bad else ""))
            lines.append(f"| {p} | " + " | ".join(cells) + " |")
        lines += ["", "### Losses", "",
                  "M of each design over the lowest M of the compared designs on that patient "
                  "(1.000 = the best of them there; 1.25 = 25 % more weighted torque per "
                  "unit weighted wrench; a ratio of 1e8 or more, or below 1e-8, comes from "
                  "a point left infeasible, whose μ̃ is the penalty 1e8):", "",
                  "| patient | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
        for p in pats:
            lines.append(f"| {p} | " + " | ".join(
                _ratio(rec['loss_vs_best'][d][p]) for d in names) + " |")
        ref = names[0]
        lines += ["", f"M of each robust design over the {ref}-patient design's, per patient "
                  "(below 1: the robust design gains there; above 1: it loses):", "",
                  "| patient | " + " | ".join(names[1:]) + " |",
                  "|---|" + "---|" * (len(names) - 1)]
        for p in pats:
            lines.append(f"| {p} | " + " | ".join(
                _ratio(rec['ratio_to_average_design'][d][p]) for d in names[1:]) + " |")
        lines += ["", f"### Design differences from the {ref}-patient design", "",
                  "| design | " + " | ".join(
                      f"Δ{v}{' [deg]' if v in ANGLES else ' [mm]'}" for v in rec["variables"])
                  + " | ‖Δp_s‖ [mm] | ‖Δp_G‖ [mm] |",
                  "|---|" + "---|" * (len(rec["variables"]) + 2)]
        for d in rec["designs"][1:]:
            df = d["difference_from_average"]
            lines.append(f"| {d['name']} | " + " | ".join(
                f"{df['per_variable'][v]:+.1f}" for v in rec["variables"])
                + f" | {df['p_s_mm']:.1f} | {df['p_G_mm']:.1f} |")
        lines += ["", "### Cost", "",
                  "| search | starts | distinct minima | local evaluations (of its objective) "
                  "| polish | wall time [s] |", "|---|---|---|---|---|---|"]
        for d in rec["designs"]:
            pol = d["polish"]
            ptxt = "–" if pol is None else (
                f"{pol['iterations']} SLSQP iterations, worst M {1e4 * pol['start_worst']:.4g} → "
                f"{1e4 * pol['worst']:.4g} ({'kept' if pol['kept'] else 'not kept'})")
            lines.append(f"| {d['name']} | {d['starts']} | {d['distinct_minima']} | "
                         f"{d['local_evaluations']} | {ptxt} | {d['wall_time']:.1f} |")
        ex = rec["exchange"]
        lines += ["", "A robust objective's evaluation costs one nested evaluation per "
                  f"patient ({len(pats)} here). Exchange of designs (each search's local "
                  "solver from another design that is better on its objective): "
                  f"{ex['rounds']} round(s), "
                  + ("settled: each design is the best of these on its own objective"
                     if ex["converged"] else "**not settled**")
                  + f", {rec['wall_time']['exchange']:.1f} s.", ""]
        lines += ["Patients: " + ", ".join(f"`{p['name']}` ({p['file']})"
                                           for p in rec["patients"]) + ".", ""]
    return "\n".join(lines)


def write_figure(records: dict[str, dict], out_dir: Path) -> list[Path]:
    """``robust_M_<robot>.png``: grouped bars of M per patient, one bar per design.

    Linear scale over the feasible cells; a cell whose design leaves a point infeasible on
    that patient (M carries the 1e8 penalty) is drawn as a hatched bar to the top, labelled
    with its number of infeasible points.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for robot, rec in records.items():
        names = [d["name"] for d in rec["designs"]]
        pats = [p["name"] for p in rec["patients"]]
        cells = {(d, p): rec["cross"][d][p] for d in names for p in pats}
        ok = [1e4 * c["M"] for c in cells.values() if c["feasible_points"] == c["points"]]
        top = 1.25 * max(ok) if ok else 1.0
        fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(pats) + 2), 4.2))
        w = 0.8 / len(names)
        for j, d in enumerate(names):
            xs = np.arange(len(pats)) + (j - (len(names) - 1) / 2) * w
            bars = ax.bar(xs, [min(1e4 * cells[d, p]["M"], top) for p in pats], w,
                          label=f"{d} design")
            for x, p, bar in zip(xs, pats, bars):
                bad = cells[d, p]["points"] - cells[d, p]["feasible_points"]
                if bad:
                    bar.set_hatch("//")
                    bar.set_alpha(0.5)
                    ax.text(x, 0.97 * top, f"{bad} infeasible", rotation=90, ha="center",
                            va="top", fontsize=7)
        ax.set_ylim(0, top)
        ax.set_xticks(np.arange(len(pats)))
        ax.set_xticklabels([Path(p).name for p in pats], rotation=30, ha="right")
        ax.set_ylabel("M [1e-4] (lower is better)")
        ax.set_title(f"{robot}: M of each design on each patient")
        ax.legend(loc="lower right", fontsize=8)
        fig.tight_layout()
        path = out_dir / f"robust_M_{robot}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths
