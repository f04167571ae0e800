"""Result records of a study: ``<robot>.json``, ``summary.{json,csv,md}``.

Every number written here is computed by :mod:`optdesign.study.run` from the study file;
``optdesign check`` recomputes the stored optima from their stored joints and design.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from optdesign import __version__
from optdesign.config import REPO_ROOT
from optdesign.study.config import Study
from optdesign.study.evaluator import Evaluation, NestedEvaluator


def _f(v):
    """JSON-safe float (inf/NaN become None)."""
    v = float(v)
    return v if math.isfinite(v) else None


def _arr(a):
    return [None if not math.isfinite(float(v)) else float(v) for v in np.ravel(a)]


def _mat(a):
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return _arr(a)
    return [_mat(r) for r in a]


def patient_record(ev: NestedEvaluator, p_s: np.ndarray) -> dict:
    """The patient data used: file, heart, windows, placement p_s."""
    pat = ev.patient
    path = Path(pat.path).resolve()
    try:  # relative to the repository, so that records are portable
        path = path.relative_to(REPO_ROOT)
    except ValueError:
        pass
    return {
        "name": pat.name,
        "file": str(path),
        "p_s": _arr(p_s),
        "semi_axis_lateral": pat.semi_axis_lateral,
        "semi_axis_vertical": pat.semi_axis_vertical,
        "heart": _arr(pat.heart),
        "windows": [{"id": w.id, "name": w.name, "position": _arr(w.position),
                     "x_tilde": _arr(w.x_tilde), "clock": w.clock} for w in pat.windows],
    }


def evaluation_record(ev: NestedEvaluator, e: Evaluation) -> dict:
    """Design, M, ε and per-point data of one evaluation."""
    p_s, _ = ev.split(e.x)
    T = ev.points.poses(p_s)
    pts = []
    for i, name in enumerate(ev.points.names):
        pts.append({
            "name": name,
            "position_patient": _arr(ev.points.positions_patient[i]),
            "nearest_window": ev.points.nearest_window[i],
            "lambda": float(ev.points.lam[i]),
            "target_pose_base": _mat(T[i]),
            "q": _arr(e.q[i]),
            "mu": float(e.mu[i]),
            "feasible": bool(e.feasible[i]),
            "kappa": _f(e.kappa[i]),
            "pose_error": {"position": _f(e.pose_err[i, 0]), "rotation": _f(e.pose_err[i, 1])},
        })
    return {"design": ev.named(e.x), "M": e.M, "all_feasible": e.all_feasible,
            "epsilon_21": _f(e.epsilon), "points": pts}


def robot_record(study: Study, out) -> dict:
    """The ``<robot>.json`` record of a :class:`~optdesign.study.run.RobotOutcome`."""
    ev: NestedEvaluator = out.evaluator
    rec = evaluation_record(ev, out.final)
    p_s, _ = ev.split(out.final.x)
    grid_pts = []
    gev = NestedEvaluator(study, out.robot, points="grid48")
    for i, name in enumerate(gev.points.names):
        grid_pts.append({"name": name,
                         "position_patient": _arr(gev.points.positions_patient[i]),
                         "q": _arr(out.grid.q[i]), "mu": float(out.grid.mu[i]),
                         "feasible": bool(out.grid.feasible[i]), "kappa": _f(out.grid.kappa[i])})
    nested_best = out.minima[0]
    lifted = []
    for r in out.lifted:
        res = r["result"]
        lifted.append({"start_M": r["start_M"], "start_x": _arr(r["start_x"]),
                       "status": res.status, "success": bool(res.success),
                       "objective": _f(res.objective), "x": _arr(res.x),
                       "iterations": int(res.iterations), "wall_time": res.wall_time,
                       "M_reverified": _f(r.get("M_reverified", float("nan"))),
                       "M_paper_seeds": _f(r.get("M_paper_seeds", float("nan")))})
    hopping = None
    if out.hopping is not None:
        hopping = hopping_record(study, ev, out.hopping, out.wall_time)
    cert = None
    if out.certification is not None:
        c = out.certification
        family = "Panda (He & Liu)" if ev.spec.convention == "modified" else "UR5"
        cert = {"kind": f"closed-form {family} branches" + (
                    f" over a 91-value {'q7' if family != 'UR5' else 'θ7'} sweep"
                    if ev.spec.nq == 7 else ""),
                "points": [{"name": n, "mu_closed_form": _f(c.mu_closed_form[i]),
                            "mu_chosen": _f(c.mu_multistart[i]),
                            "n_feasible_branches": int(c.n_feasible[i]),
                            "found_best": bool(c.found_best[i])}
                           for i, n in enumerate(ev.points.names)],
                "found_best_count": int(np.sum(c.found_best)),
                "M_closed_form": _f(np.dot(ev.points.lam, np.where(
                    np.isfinite(c.mu_closed_form), c.mu_closed_form, study.penalty)))}
    published = {}
    for conv, v in out.published.items():
        e = v["evaluation"]
        published[conv] = {"design": ev.named(v["x"]), "inside_bounds": v["inside_bounds"],
                           "M": e.M, "feasible_points": int(e.feasible.sum()),
                           "unreachable_points": int(np.sum(e.n_solutions == 0)),
                           "closed_form_unreachable": v["closed_form_unreachable"],
                           "kappa_filtered_points": int(np.sum(~e.feasible
                                                               & (e.n_solutions > 0))),
                           "epsilon_21": _f(e.epsilon)}
    rec.update({
        "robot": out.robot,
        "title": ev.spec.title,
        "method": out.final_method,
        "study": study.name,
        "seed": study.seed,
        "variables": list(ev.variables),
        "bounds": {n: [float(lo), float(hi)] for n, lo, hi in zip(ev.variables, ev.lower,
                                                                   ev.upper)},
        "on_bound": [n for n, v, lo, hi in zip(ev.variables, out.final.x, ev.lower, ev.upper)
                     if min(v - lo, hi - v) <= 1e-6 * max(1.0, hi - lo)],
        "epsilon": _f(out.grid.epsilon),
        "kappa_max": ev.kappa_max,
        "length_scale": ev.spec.length_scale,
        "w_u": _arr(ev.w_u),
        "penalty": study.penalty,
        "infeasible_from": ev.infeasible_from,
        "ik": vars(study.ik),
        "patient": patient_record(ev, p_s),
        "grid48": grid_pts,
        "nested": {"starts": len(out.runs), "local_solver": study.multistart.local_solver,
                   "best_M": nested_best.f, "best_design": ev.named(nested_best.x),
                   "distinct_minima": len(out.minima),
                   "feasible_minima": sum(m.f < ev.infeasible_from for m in out.minima),
                   "minima": [{"M": m.f, "x": _arr(m.x), "runs": list(m.runs)}
                              for m in out.minima],
                   "evaluations": int(sum(r.n_evaluations for r in out.runs)),
                   "wall_time": out.wall_time.get("nested"),
                   "cost_process_seconds": out.wall_time.get("nested_cost")},
        "lifted": {"starts": lifted, "wall_time": out.wall_time.get("lifted"),
                   "from_starts": study.lifted.from_starts,
                   "cost_process_seconds": out.wall_time.get("lifted_cost")},
        "hopping": hopping,
        "certification": cert,
        "published": published,
        "version": __version__,
    })
    return rec


#: Relative band of M within which distinct designs are reported as sharing the optimum.
SHARED_OPTIMUM_BAND = 0.01


def hopping_record(study: Study, ev: NestedEvaluator, h, wall: dict) -> dict:
    """The basin-hopping search: settings, every optimum, the distinct designs near the best."""
    from optdesign.optimize.hopping import distinct

    hs = study.hopping
    best = h.best(ev.lower, ev.upper, hs.rtol)
    near = [o for o in distinct(h.archive, ev.lower, ev.upper, hs.x_tolerance, hs.rtol)
            if o.M <= best.M * (1 + SHARED_OPTIMUM_BAND)]
    return {
        "settings": {**asdict(hs), "steps": list(hs.steps)},
        "generations_run": h.generations, "stopped": h.stopped,
        "best_history": _arr(h.best_history),
        "best_M": _f(best.M), "best_origin": list(best.origin),
        "solves": [{"origin": list(o.origin), "start_x": _arr(o.start_x), "x": _arr(o.x),
                    "M_reverified": _f(o.M), "status": o.payload["result"].status,
                    "wall_time": o.payload["result"].wall_time}
                   for o in h.archive if o.origin[0] == "hop"],
        "near_best": {"band": SHARED_OPTIMUM_BAND,
                      "designs": [{"M": o.M, "design": ev.named(o.x), "origin": list(o.origin)}
                                  for o in near]},
        "wall_time": wall.get("hopping"),
        "cost_process_seconds": wall.get("hopping_cost"),
    }


SUMMARY_FIELDS = ("robot", "method", "x_s", "y_s", "z_s", "x_G", "y_G", "z_G", "beta_deg",
                  "M", "epsilon", "epsilon_21", "M_nested", "M_lifted", "M_paper_table2",
                  "epsilon_paper_table2")


def summary_rows(study: Study, records: dict[str, dict]) -> list[dict]:
    """One row per robot in Table 2 layout, ours beside the paper's."""
    rows = []
    for name, r in records.items():
        d = r["design"]
        lifted_ok = [s["M_reverified"] for s in r["lifted"]["starts"]
                     if s["M_reverified"] is not None]
        pub = study.published.get(name, {})
        rows.append({
            "robot": name, "method": r["method"],
            **{k: d.get(k) for k in ("x_s", "y_s", "z_s", "x_G", "y_G", "z_G")},
            "beta_deg": math.degrees(d["beta"]) if "beta" in d else None,
            "M": r["M"], "epsilon": r["epsilon"], "epsilon_21": r["epsilon_21"],
            "M_nested": r["nested"]["best_M"],
            "M_lifted": min(lifted_ok) if lifted_ok else None,
            "M_paper_table2": pub.get("M"), "epsilon_paper_table2": pub.get("epsilon"),
        })
    return rows


def write_json(path: Path, data) -> None:
    """Write JSON with sorted keys (byte-identical for identical results)."""
    path.write_text(json.dumps(data, indent=1, sort_keys=True, default=_default) + "\n")


def _default(o):
    if isinstance(o, np.ndarray):
        return _mat(o)
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o))


def write_summary(study: Study, records: dict[str, dict], out_dir: Path,
                  timings: dict) -> list[dict]:
    """Write summary.json, summary.csv; return the rows (summary.md is in report.py)."""
    rows = summary_rows(study, records)
    write_json(out_dir / "summary.json", {"study": study.name, "seed": study.seed,
                                          "rows": rows})
    with (out_dir / "summary.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=SUMMARY_FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r[k] is None else r[k]) for k in SUMMARY_FIELDS})
    write_json(out_dir / "timings.json", timings)
    return rows
