"""Building a study's result records: ``<robot>.json`` and the summary rows.

Every number written here is computed by :mod:`optdesign.study.run` from the study file;
``optdesign check`` recomputes the stored optima from their stored joints and design. The
file format (JSON values, writer, summary layout) is :mod:`optdesign.results_format`'s.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from optdesign import __version__
from optdesign.config import shipped_relative
from optdesign.results_format import (
    json_float,
    json_list,
    json_matrix,
    summary_rows,
    write_json,
    write_summary_files,
)
from optdesign.study.config import Study
from optdesign.study.evaluator import Evaluation, NestedEvaluator
from optdesign.study.stages import StageReport, finite_or_none

__all__ = ["ON_BOUND_TOLERANCE", "SHARED_OPTIMUM_BAND", "evaluation_record", "exact_record",
           "failing_points", "hopping_record", "hopping_steps", "patient_record", "robot_record",
           "stage_record", "stage_report", "stage_reports", "stages_record", "write_json",
           "write_summary"]

#: A variable is on a bound within this fraction of its range (or absolutely, below 1).
ON_BOUND_TOLERANCE = 1e-6


def patient_record(ev: NestedEvaluator, p_s: np.ndarray) -> dict:
    """The patient data used: file, heart, windows, placement p_s."""
    pat = ev.patient
    return {
        "name": pat.name,
        "file": shipped_relative(pat.path),  # a shipped file as patient/<f>: portable
        "p_s": json_list(p_s),
        "semi_axis_lateral": pat.semi_axis_lateral,
        "semi_axis_vertical": pat.semi_axis_vertical,
        "heart": json_list(pat.heart),
        "windows": [{"id": w.id, "name": w.name, "position": json_list(w.position),
                     "x_tilde": json_list(w.x_tilde), "clock": w.clock} for w in pat.windows],
    }


def evaluation_record(ev: NestedEvaluator, e: Evaluation) -> dict:
    """Design, M, ε and per-point data of one evaluation.

    An infeasible point also holds ``infeasible_reason``
    (:func:`optdesign.study.reasons.point_reasons`, re-evaluated from the evaluator's seeds
    and the chosen joints of the feasible points).
    """
    found = e.q[np.isfinite(e.q).all(axis=1)]  # the chosen joints: seeds as in the run
    reasons = ([None] * len(e.feasible) if e.all_feasible else
               ev.evaluate_with_reasons(e.x, found if len(found) else None)[1])
    p_s, _ = ev.split(e.x)
    T = ev.points.poses(p_s)
    pts = []
    for i, name in enumerate(ev.points.names):
        pts.append({
            "name": name,
            "position_patient": json_list(ev.points.positions_patient[i]),
            "nearest_window": ev.points.nearest_window[i],
            "lambda": float(ev.points.lam[i]),
            "target_pose_base": json_matrix(T[i]),
            "q": json_list(e.q[i]),
            "mu": float(e.mu[i]),
            "feasible": bool(e.feasible[i]),
            "kappa": json_float(e.kappa[i]),
            "pose_error": {"position": json_float(e.pose_err[i, 0]),
                           "rotation": json_float(e.pose_err[i, 1])},
        })
        if not e.feasible[i] and reasons[i] is not None:
            pts[-1]["infeasible_reason"] = reasons[i]
    return {"design": ev.named(e.x), "M": e.M, "all_feasible": e.all_feasible,
            "epsilon_21": json_float(e.epsilon), "points": pts}


def robot_record(study: Study, out) -> dict:
    """The ``<robot>.json`` record of a :class:`~optdesign.study.run.RobotOutcome`."""
    ev: NestedEvaluator = out.evaluator
    rec = evaluation_record(ev, out.final)
    p_s, _ = ev.split(out.final.x)
    grid_pts = []
    gev = NestedEvaluator(study, out.robot, points="grid48")
    for i, name in enumerate(gev.points.names):
        grid_pts.append({"name": name,
                         "position_patient": json_list(gev.points.positions_patient[i]),
                         "q": json_list(out.grid.q[i]), "mu": float(out.grid.mu[i]),
                         "feasible": bool(out.grid.feasible[i]),
                         "kappa": json_float(out.grid.kappa[i])})
    nested_best = out.minima[0]
    lifted = []
    for r in out.lifted:
        res = r["result"]
        lifted.append({"start_M": r["start_M"], "start_x": json_list(r["start_x"]),
                       "status": res.status, "success": bool(res.success),
                       "objective": json_float(res.objective), "x": json_list(res.x),
                       "iterations": int(res.iterations), "wall_time": res.wall_time,
                       "M_reverified": json_float(r.get("M_reverified", float("nan"))),
                       "M_paper_seeds": json_float(r.get("M_paper_seeds", float("nan")))})
    hopping = None
    if out.hopping is not None:
        hopping = hopping_record(study, ev, out.hopping, out.wall_time, out.robot)
    cert = None
    if out.certification is not None:
        c = out.certification
        family = "Panda (He & Liu)" if ev.spec.convention == "modified" else "UR5"
        cert = {"kind": f"closed-form {family} branches" + (
                    f" over a 91-value {'q7' if family != 'UR5' else 'θ7'} sweep"
                    if ev.spec.nq == 7 else ""),
                "points": [{"name": n, "mu_closed_form": json_float(c.mu_closed_form[i]),
                            "mu_chosen": json_float(c.mu_multistart[i]),
                            "n_feasible_branches": int(c.n_feasible[i]),
                            "found_best": bool(c.found_best[i])}
                           for i, n in enumerate(ev.points.names)],
                "found_best_count": int(np.sum(c.found_best)),
                "M_closed_form": json_float(np.dot(ev.points.lam, np.where(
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
                           "epsilon_21": json_float(e.epsilon)}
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
                     if min(v - lo, hi - v) <= ON_BOUND_TOLERANCE * max(1.0, hi - lo)],
        "epsilon": json_float(out.grid.epsilon),
        "kappa_max": ev.kappa_max,
        "length_scale": ev.spec.length_scale,
        "w_u": json_list(ev.w_u),
        "penalty": study.penalty,
        "infeasible_from": ev.infeasible_from,
        "ik": ({**vars(study.ik), "seed_adaptation": ev.seed_adaptation.record()}
               if ev.seed_adaptation is not None else vars(study.ik)),
        "patient": patient_record(ev, p_s),
        "grid48": grid_pts,
        "nested": {"starts": len(out.runs), "local_solver": study.multistart.local_solver,
                   "best_M": nested_best.f, "best_design": ev.named(nested_best.x),
                   "distinct_minima": len(out.minima),
                   "feasible_minima": sum(m.f < ev.infeasible_from for m in out.minima),
                   "minima": [{"M": m.f, "x": json_list(m.x), "runs": list(m.runs)}
                              for m in out.minima],
                   "evaluations": int(sum(r.n_evaluations for r in out.runs)),
                   "wall_time": out.wall_time.get("nested"),
                   "cost_process_seconds": out.wall_time.get("nested_cost")},
        "lifted": {"starts": lifted, "wall_time": out.wall_time.get("lifted"),
                   "from_starts": study.lifted.from_starts,
                   "cost_process_seconds": out.wall_time.get("lifted_cost")},
        "hopping": hopping,
        **({"exact": exact_record(ev, out.exact, out.wall_time)} if out.exact is not None
           else {}),
        "stages": stages_record(getattr(out, "stages", None) or []),
        "certification": cert,
        "published": published,
        "version": __version__,
    })
    return rec


#: Relative band of M within which distinct designs are reported as sharing the optimum.
SHARED_OPTIMUM_BAND = 0.01


def _lowest_M(optima) -> float:
    """The lowest M of some hopping optima (inf for none)."""
    return min((o.M for o in optima), default=math.inf)


def stage_record(report: StageReport) -> dict:
    """One stage report as JSON values (an entry of the record's ``stages``)."""
    return {"name": report.name, "M_before": finite_or_none(report.M_before),
            "M_after": finite_or_none(report.M_after), "solves": int(report.solves),
            "cost_s": None if report.cost_s is None else float(report.cost_s),
            "wall_s": float(report.wall_s), "details": report.details}


def stages_record(reports) -> list[dict]:
    """The record's ``stages``: every stage report, in the order the stages ran."""
    return [stage_record(r) for r in reports]


def stage_reports(rec: dict) -> list[StageReport] | None:
    """The stage reports of a ``<robot>.json`` record; None for a record without ``stages``.

    Records written before the search had stage reports hold the per-step M of the
    hopping in its own fields instead (:func:`hopping_steps` reads both).
    """
    if "stages" not in rec:
        return None
    return [StageReport(s["name"], s.get("M_before"), s.get("M_after"), int(s["solves"]),
                        s.get("cost_s"), float(s.get("wall_s", 0.0)),
                        dict(s.get("details") or {})) for s in rec["stages"]]


def stage_report(rec: dict, name: str) -> StageReport | None:
    """The report of the stage ``name`` in a record (None: not run, or no ``stages``)."""
    return next((r for r in stage_reports(rec) or [] if r.name == name), None)


def hopping_steps(rec: dict) -> list[dict]:
    """The steps of a record's hopping stage (coarse, descent, kicks, settle).

    Each step that ran, in order, as ``{"name", "M_before", "M_after", "solves",
    "cost_s"}``; [] for a record without a hopping stage. From the hopping stage's report
    (``stages``) when the record has one; a record without ``stages`` gives the same
    steps from the hopping record's ``best_M_before_descent`` and ``best_M_before_settle``
    and its listed solves: the coarse step holds every solve of its generations, whatever
    their tag, and ends at ``best_M_before_descent``.
    """
    reports = stage_reports(rec)
    if reports is not None:
        hop = next((r for r in reports if r.name == "hopping"), None)
        return list(hop.details.get("steps", [])) if hop is not None else []
    hop = rec.get("hopping")
    if not hop:
        return []
    solves = hop.get("solves") or []

    def tagged(*tags):
        return [s for s in solves if s["origin"][0] in tags]

    def step(name, before, after, n, cost):
        return {"name": name, "M_before": before, "M_after": after, "solves": n,
                "cost_s": cost}

    lifted = [s["M_reverified"] for s in (rec.get("lifted") or {}).get("starts", [])
              if s.get("M_reverified") is not None]
    start = min([rec["nested"]["best_M"]] + lifted) if "nested" in rec else None
    coarse = hop.get("best_M_before_descent")
    settle = hop.get("best_M_before_settle")
    starts = (hop.get("descent") or {}).get("starts") or []
    descents = [d for d in starts if d.get("kick_pass", 0) == 0]
    kicks = [d for d in starts if d.get("kick_pass", 0) >= 1]
    before_kicks = min([d["M_reverified"] for d in descents if d["M_reverified"] is not None]
                       + [coarse if coarse is not None else math.inf])
    hops = [s for s in solves if s["origin"][0] not in ("descent", "settle")]
    steps = [step("coarse", start, coarse, len(hops), sum(s["wall_time"] for s in hops))]
    if descents:
        steps.append(step("descent", coarse, before_kicks if kicks else settle,
                          sum(d.get("solves", 0) for d in descents),
                          sum(d["wall_time"] for d in descents)))
    if kicks:
        steps.append(step("kicks", before_kicks, settle, sum(d.get("solves", 0) for d in kicks),
                          sum(d["wall_time"] for d in kicks)))
    if hop.get("settle_solves_run"):
        settled = tagged("settle")
        steps.append(step("settle", settle, hop.get("best_M"), len(settled),
                          sum(s["wall_time"] for s in settled)))
    return steps


def descent_record(study: Study, h) -> dict:
    """The closed-form descent of the hopping: settings, and per start its M and its cost.

    The design kicks (:func:`~optdesign.optimize.descent.kicked_descent`) are starts too,
    with their pass and kick; a descent's pass is 0.
    """
    starts = []
    for o in h.archive:
        if o.origin[0] != "descent" or o.payload is None or "outcome" not in o.payload:
            continue
        d = o.payload["outcome"]
        starts.append({"start_x": json_list(o.start_x), "x": json_list(o.x),
                       "start_objective": json_float(d.start_objective),
                       "M_reverified": json_float(o.M),
                       "cma_start": json_float(d.cma_start), "cma_best": json_float(d.cma_best),
                       "cma_evaluations": d.cma_evaluations, "rounds": d.rounds,
                       "solves": d.solves, "swap_solves": d.swap_solves,
                       "swaps": d.swaps, "wall_time": d.wall_time,
                       # design kicks: pass ≥ 1 and (variable index, ±1); descents: 0, None
                       "kick_pass": int(o.origin[1]),
                       "kick": None if d.kick is None else list(d.kick)})
    return {"settings": asdict(study.descent), "starts": starts}


def hopping_record(study: Study, ev: NestedEvaluator, h, wall: dict, robot: str) -> dict:
    """The basin hopping of ``robot``: its settings, every optimum, the designs near the best."""
    from optdesign.optimize.hopping import distinct

    hs = study.hopping_for(robot)
    best = h.best(ev.lower, ev.upper, hs.rtol)
    near = [o for o in distinct(h.archive, ev.lower, ev.upper, hs.x_tolerance, hs.rtol)
            if o.M <= best.M * (1 + SHARED_OPTIMUM_BAND)]
    return {
        "settings": {**asdict(hs), "steps": list(hs.steps)},
        "generations_run": h.generations, "stopped": h.stopped,
        "descent": descent_record(study, h),
        "best_history": json_list(h.best_history),
        "best_M": json_float(best.M), "best_origin": list(best.origin),
        "chains": [{"best_M": json_float(_lowest_M(c.archive)),
                    "generations_run": c.generations, "stopped": c.stopped,
                    "best_history": json_list(c.best_history)} for c in h.chains],
        "solves": [{"origin": list(o.origin), "chain": o.chain, "start_x": json_list(o.start_x),
                    "x": json_list(o.x), "M_reverified": json_float(o.M),
                    "status": o.payload["result"].status,
                    "wall_time": o.payload["result"].wall_time}
                   for o in h.archive if o.origin[0] != "start" or o.chain > 0],
        "near_best": {"band": SHARED_OPTIMUM_BAND,
                      "designs": [{"M": o.M, "design": ev.named(o.x), "origin": list(o.origin)}
                                  for o in near]},
        "wall_time": wall.get("hopping"),
        "cost_process_seconds": wall.get("hopping_cost"),
    }


def exact_record(ev: NestedEvaluator, e, wall: dict) -> dict:
    """The exact-judge search: settings, start and best judgements, per-point verdicts."""

    def judged(j) -> dict:
        return {"M": json_float(j.evaluation.M), "design": ev.named(j.evaluation.x),
                "points_passed": int(j.evaluation.feasible.sum()),
                "points": [{"name": n, "passed": bool(j.evaluation.feasible[i]),
                            "candidates_checked": int(j.checked[i]),
                            "kappa_feasible_candidates": int(j.evaluation.n_solutions[i]),
                            "deficit": json_float(j.deficit[i]), "reason": j.reason[i]}
                           for i, n in enumerate(ev.points.names)]}

    return {"settings": asdict(e.settings), "evaluations": e.evaluations,
            "best_history": json_list(e.history), "start": judged(e.start),
            "best": judged(e.best), "all_free": bool(e.best.all_free),
            "searched_best_M": json_float(e.searched.evaluation.M if e.searched is not None
                                          else e.best.evaluation.M),
            "searches": [{**s, "start_M": json_float(s["start_M"]),
                          "best_M": json_float(s["best_M"])} for s in e.searches],
            "exhaustive": judged(e.exhaustive) if e.exhaustive is not None else None,
            "finest": None if getattr(e, "finest", None) is None else {
                "M_before": json_float(e.finest.M_before),
                "M_after": json_float(e.finest.judgement.evaluation.M),
                "changed": list(e.finest.changed),
                "candidates_checked": e.finest.candidates_checked,
                "grid_points": e.finest.grid_points, "bisections": e.finest.bisections,
                "wall_time": e.finest.wall_time},
            "wall_time": wall.get("exact")}


def failing_points(rec: dict) -> list[str]:
    """The points the record's final design fails: its own ``points`` not ``feasible``.

    The verdict of the record; a judgement kept beside it (the exact judge's ``exhaustive``,
    made before the final choice of configurations, ``exact.finest``) may fail points that
    this passes, so the reports name a point as failing only when it is in this list.
    """
    return [p["name"] for p in rec.get("points", []) if not p.get("feasible")]


def write_summary(study: Study, records: dict[str, dict], out_dir: Path,
                  timings: dict) -> list[dict]:
    """Write summary.json, summary.csv, timings.json; return the rows (summary.md: report.py).

    The layout is :mod:`optdesign.results_format.summary`'s; the paper's values are the
    study's ``[published]`` table.
    """
    rows = summary_rows(records, study.published)
    write_summary_files(out_dir, study.name, study.seed, rows, timings)
    return rows
