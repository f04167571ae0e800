"""``clearance.md`` / ``clearance.json``: what the clearance requirement costs (issue 5).

Per robot of a collision-aware study's results folder: its optimum M (penalties included,
so an infeasible robot shows as such) beside the unconstrained optimum read from the
study's ``compare_with`` folder (not re-run), the relative cost ``(M_c − M_u)/M_u``, the
smallest proxy clearance at the stored target configurations (the quantity the
requirement constrains) and the FCL verdict of the folder's ``collisions.json``, for both
optima.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from optdesign.collision.inputs import find_records, read_record
from optdesign.config import REPO_ROOT
from optdesign.errors import InputError


def _mm(x) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x * 1e3:.1f}"


def proxy_clearance(study, folder: Path, robot: str, settings) -> dict | None:
    """Proxy clearances at the stored configurations of ``folder/<robot>.json``.

    Returns:
        ``{"chest", "table", "margin"}`` minima over the configured points [m], and
        ``"points"``: how many points have a configuration; None if there is no record.
    """
    from optdesign.clearance.distance import chest_signed_distance
    from optdesign.clearance.spheres import ClearanceProxy, extended_frames, sphere_centres
    from optdesign.patient import load_patient
    from optdesign.robots import read_chain_spec

    path = folder / f"{robot}.json"
    if not path.exists():
        return None
    nq = read_chain_spec(robot).nq
    rec = read_record(path, nq)
    valid = np.isfinite(rec.q).all(axis=1)
    if not valid.any():
        return {"chest": None, "table": None, "margin": None, "points": 0, "of": len(valid)}
    spec = read_chain_spec(robot)
    lo, hi = study.bounds_of(robot)
    proxy = ClearanceProxy(robot, load_patient(rec.patient), settings, (lo[3:], hi[3:]))
    design = spec.check_design(rec.design)
    c = proxy.evaluate(design, rec.p_s, rec.q[valid])
    C, r = sphere_centres(proxy.model, extended_frames(spec, design, rec.q[valid]))
    chest = chest_signed_distance(C, rec.p_s, proxy.a, proxy.b) - r
    arm = np.array([lab != "bracket" for lab in proxy.model.labels])
    return {"chest": float(c.chest.min()) if settings.chest else None,
            "table": float(c.table.min()) if settings.table else None,
            "arm_chest": float(chest[:, arm].min()),
            "bracket_chest": float(chest[:, ~arm].min()) if (~arm).any() else None,
            "margin": float(c.margin.min()), "points": int(valid.sum()), "of": len(valid)}


def fcl_summary(folder: Path, robot: str) -> dict | None:
    """FCL verdict and configuration clearances of ``robot`` in ``folder/collisions.json``."""
    path = folder / "collisions.json"
    if not path.exists():
        return None
    for r in json.loads(path.read_text())["robots"]:
        if r["robot"] == robot:
            cfg = r["min_clearance"]["configurations"]
            closest = None
            for c in r["configurations"]:
                cat = (c.get("categories") or {}).get("patient")
                if cat and cat["closest"] and (closest is None
                                               or cat["clearance"] < closest[0]):
                    closest = (cat["clearance"], c["name"], "/".join(cat["closest"]["bodies"]))
            hits = {}
            for kind in ("joint", "lifted"):
                ps = [t for t in r["transitions"] if t["kind"] == kind]
                hits[kind] = (sum(any(t["categories"][c]["first_contact"] is not None
                                      for c in ("patient", "table", "self"))
                                  for t in ps if t.get("categories")), len(ps))
            verdict = ("collision-free" if r["collision_free"] else
                       "robot collision-free, probe body meets chest"
                       if r["robot_collision_free"] else "not collision-free")
            patient_ok = cfg["patient"] is not None and cfg["patient"] > 0
            table_ok = cfg["table"] is not None and cfg["table"] > 0
            return {"verdict": verdict, "configurations": cfg, "paths_with_contact": hits,
                    "patient_closest": closest,
                    "configurations_clear_of_patient_and_table": bool(patient_ok and table_ok)}
    return None


def _read_json(folder: Path | None, robot: str) -> dict | None:
    path = None if folder is None else folder / f"{robot}.json"
    return json.loads(path.read_text()) if path is not None and path.exists() else None


def _record_M(rec: dict | None) -> tuple[float | None, str | None, bool]:
    if rec is None:
        return None, None, False
    return float(rec["M"]), rec.get("method"), bool(rec["all_feasible"])


def infeasible_points(rec: dict | None, graded: bool) -> list[dict]:
    """Infeasible points of a ``<robot>.json`` record with their graded shortfall.

    Under the graded penalty an infeasible point's μ̃ is ``penalty × (1 + shortfall)``
    (:meth:`optdesign.study.evaluator.NestedEvaluator._shortfall`): below 1 when some IK run
    converged, the shortfall is ``(κ − κ̃)/κ̃ + deficit/L`` of its best run (deficit = how far
    the proxy clearance is below the requirement [m], L the chain's length scale).
    """
    if rec is None:
        return []
    pen = float(rec["penalty"])
    return [{"name": p["name"],
             "shortfall": float(p["mu"]) / pen - 1.0 if graded else None,
             "length_scale": float(rec["length_scale"])}
            for p in rec["points"] if not p["feasible"]]


def clearance_rows(folder: Path) -> tuple[object, list[dict]]:
    """The study of ``folder`` and one row per robot (see module docstring)."""
    from optdesign.study.config import load_study

    study = load_study(folder / "study.toml")
    cs = study.clearance
    if cs is None:
        raise InputError(f"{folder}/study.toml has no [clearance] table")
    paths, _ = find_records(folder)
    robots = [p.stem for p in paths if p.stem in study.robots]
    ref = cs.compare_with
    rows = []
    for r in robots:
        rec = _read_json(folder, r)
        M_c, method, feasible = _record_M(rec)
        M_u, method_u, feasible_u = _record_M(_read_json(ref, r))
        cost = (100.0 * (M_c - M_u) / M_u) if feasible and feasible_u else None
        rows.append({
            "robot": r, "M": M_c, "method": method, "feasible": feasible,
            "M_unconstrained": M_u, "method_unconstrained": method_u, "cost_percent": cost,
            "proxy": proxy_clearance(study, folder, r, cs),
            "proxy_unconstrained": proxy_clearance(study, ref, r, cs) if ref else None,
            "fcl": fcl_summary(folder, r),
            "fcl_unconstrained": fcl_summary(ref, r) if ref else None,
            "infeasible_points": infeasible_points(rec, study.penalty_mode == "graded"),
        })
    return study, rows


def write_clearance_report(folder: str | Path, command_line: str) -> str:
    """Write ``clearance.md`` and ``clearance.json`` into a results folder; return the text."""
    folder = Path(folder)
    study, rows = clearance_rows(folder)
    cs = study.clearance
    ref = cs.compare_with
    try:
        ref_txt = str(ref.resolve().relative_to(REPO_ROOT)) if ref else "none"
    except ValueError:
        ref_txt = str(ref)
    lines = [
        "# Collision-aware optimum: what the clearance requirement costs", "",
        f"Produced by `{command_line}` from this folder's records and `collisions.json`; "
        f"the unconstrained optimum is read from `{ref_txt}` (not re-run). The optimisation's "
        "own command (starts, seed) is quoted in `summary.md`.", "",
        f"Requirement at every target configuration: arm (links, UR5+1 added joint) ≥ "
        f"{cs.min_clearance * 1e3:.0f} mm and bracket ≥ {cs.bracket_clearance * 1e3:.0f} mm "
        f"(its last {cs.bracket_free_length * 1e3:.0f} mm before G left out) from "
        + " and ".join(cs.obstacles) + ", measured on the sphere proxy. Nested method: IK "
        "solutions that miss it are dropped before the best μ̃ is taken (graded penalty "
        "otherwise); lifted NLP: one constraint per sphere and point. Lifted settings of "
        f"this study: {study.lifted.starts} starts drawn from the minima of the first "
        f"{study.lifted.from_starts} nested starts, ≤ {study.lifted.rounds} rounds, "
        f"≤ {study.lifted.max_iter} IPOPT iterations and ≤ {cs.nlp_max_wall_time:g} s per "
        "solve (`study.toml` says why).", "",
        "| robot | M constrained [1e-4] | method | M unconstrained [1e-4] | M cost | proxy "
        "min clearance arm–chest / bracket–chest / table [mm] (unconstr.) | FCL config. "
        "robot–patient / robot–table [mm] (unconstr.) | FCL verdict (unconstr.) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        n_ok = r["proxy"]["points"] if r["proxy"] else 0
        n_all = r["proxy"]["of"] if r["proxy"] else 0
        M = (f"{r['M'] * 1e4:.4g}" if r["feasible"] else
             f"infeasible: {n_ok}/{n_all} points (penalised M {r['M']:.3g})"
             if r["M"] is not None else "–")
        Mu = f"{r['M_unconstrained'] * 1e4:.4g}" if r["M_unconstrained"] is not None else "–"
        cost = f"{r['cost_percent']:+.1f} %" if r["cost_percent"] is not None else "–"

        def prox(p):
            if not p:
                return "–"
            n = "" if p["points"] == p["of"] else f" over {p['points']}/{p['of']} points"
            return (f"{_mm(p['arm_chest'])} / {_mm(p['bracket_chest'])} / "
                    f"{_mm(p['table'])}{n}")

        def fcl(f):
            if not f:
                return "–"
            c = f["configurations"]
            who = f" ({f['patient_closest'][2]})" if f.get("patient_closest") else ""
            return f"{_mm(c['patient'])}{who} / {_mm(c['table'])}"

        fv = r["fcl"]["verdict"] if r["fcl"] else "not verified"
        fvu = r["fcl_unconstrained"]["verdict"] if r["fcl_unconstrained"] else "–"
        lines.append(f"| {r['robot']} | {M} | {r['method']} | {Mu} | {cost} | "
                     f"{prox(r['proxy'])} ({prox(r['proxy_unconstrained'])}) | "
                     f"{fcl(r['fcl'])} ({fcl(r['fcl_unconstrained'])}) | {fv} ({fvu}) |")
    short = [(r["robot"], q) for r in rows for q in r["infeasible_points"]]
    if short:
        lines += ["", "Points without a solution meeting the requirement (graded shortfall = "
                  "(κ − κ̃)/κ̃ + deficit/L of the best converged IK run; ≥ 1: no run converged):",
                  ""]
        for robot, q in short:
            if q["shortfall"] is None:
                lines.append(f"- {robot} {q['name']}: infeasible (flat penalty: no shortfall)")
                continue
            extra = (f": a clearance deficit of at most "
                     f"{q['shortfall'] * q['length_scale'] * 1e3:.1f} mm (that much if κ < κ̃)"
                     if q["shortfall"] < 1 else "")
            lines.append(f"- {robot} {q['name']}: shortfall {q['shortfall']:.4g}{extra}")
    lines += ["", "Per robot, FCL (configurations; self and probe-body categories, and the "
              "transitions, are not part of the requirement):", ""]
    for r in rows:
        f = r["fcl"]
        if not f:
            continue
        c = f["configurations"]
        jh, jn = f["paths_with_contact"]["joint"]
        lh, ln = f["paths_with_contact"]["lifted"]
        lines.append(f"- {r['robot']}: robot–patient {_mm(c['patient'])} mm, probe body–"
                     f"patient {_mm(c['probe'])} mm, robot–table {_mm(c['table'])} mm, self "
                     f"{_mm(c['self'])} mm; target configurations "
                     + ("clear of patient and table"
                        if f["configurations_clear_of_patient_and_table"]
                        else "NOT clear of patient and table")
                     + f"; transitions with robot contact: joint {jh}/{jn}, lifted {lh}/{ln}.")
    lines += [
        "", "How to read this:", "",
        "- M cost = (M constrained − M unconstrained) / M unconstrained; an infeasible robot "
        "(no design found whose 21 points all have a κ-feasible IK solution meeting the "
        "requirement) is reported as such, with its penalised M, and has no cost.",
        "- Proxy: spheres containing the FCL link model (convex covers of the meshes), the "
        "bracket and the UR5+1 added joint; the chest as the analytic elliptic cylinder, "
        "infinite along y_S; the table as the half-space above its top. Its clearances are "
        "lower bounds of the FCL ones outside the chest (conservative), so FCL is the "
        "verdict; the probe is not in the proxy (it touches the skin by design).",
        "- FCL verdict: the study's collision verification of the final design "
        "(`collisions.md`), target configurations and all transitions, every category. "
        "FCL's robot–patient category includes the whole bracket (the proxy leaves out its "
        "last part before G) and the verdict also counts the probe body (which the task "
        "puts against the skin), self-collisions and transitions, none of which the "
        "requirement constrains; the per-robot lines above give each category.",
        "",
    ]
    text = "\n".join(lines)
    (folder / "clearance.md").write_text(text)
    (folder / "clearance.json").write_text(json.dumps(
        {"command": command_line, "min_clearance": cs.min_clearance,
         "bracket_clearance": cs.bracket_clearance, "compare_with": ref_txt, "robots": rows},
        indent=1, default=float) + "\n")
    return text
