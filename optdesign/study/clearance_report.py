"""``clearance.md`` / ``clearance.json``: what the clearance requirement costs.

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

from optdesign.config import REPO_ROOT
from optdesign.errors import InputError
from optdesign.results_format import find_records, read_design_record, read_study_record


def _mm(x) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x * 1e3:.1f}"


def _short(reason: str) -> str:
    """First clause of an exclusion reason."""
    return reason.split(":")[0]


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
    nq = read_chain_spec(study.robot_file(robot)).nq
    rec = read_design_record(path, nq)
    valid = np.isfinite(rec.q).all(axis=1)
    if not valid.any():
        return {"chest": None, "table": None, "arm_chest": None, "bracket_chest": None,
                "self": None, "self_pair": None, "margin": None, "points": 0, "of": len(valid)}
    spec = read_chain_spec(study.robot_file(robot))
    lo, hi = study.bounds_of(robot)
    proxy = ClearanceProxy(study.robot_file(robot), load_patient(rec.patient), settings,
                           (lo[3:], hi[3:]))
    design = spec.check_design(rec.design)
    c = proxy.evaluate(design, rec.p_s, rec.q[valid])
    C, r = sphere_centres(proxy.model, extended_frames(spec, design, rec.q[valid]))
    chest = chest_signed_distance(C, rec.p_s, proxy.a, proxy.b) - r
    arm = np.array([lab != "bracket" for lab in proxy.model.labels])
    out = {"chest": float(c.chest.min()) if settings.chest else None,
           "table": float(c.table.min()) if settings.table else None,
           "arm_chest": float(chest[:, arm].min()),
           "bracket_chest": float(chest[:, ~arm].min()) if (~arm).any() else None,
           "self": None, "self_pair": None,
           "margin": float(c.margin.min()), "points": int(valid.sum()), "of": len(valid)}
    if proxy.self_model is not None and len(proxy.self_model.body_pairs):
        D = proxy.self_distances(design, rec.q[valid])
        i, k = np.unravel_index(np.argmin(D), D.shape)
        names = [n for n, ok in zip(rec.names, valid, strict=True) if ok]
        out["self"] = float(D[i, k])
        out["self_pair"] = "/".join(proxy.self_model.pair_names(int(k))) + f" at {names[i]}"
    return out


def _cat(c: dict, name: str) -> dict | None:
    return (c.get("categories") or {}).get(name)


def target_verdicts(r: dict) -> list[dict]:
    """Per target configuration of a ``collisions.json`` robot entry: the robot's FCL verdict.

    ``free`` is "no contact of links, bracket and added joint with chest and table, and no
    self-collision" (the probe exempt: it meets the skin by the task); ``worst`` names the
    category, bodies and clearance of the smallest robot clearance; ``probe_depth`` is how
    deep the probe body (without its contact zone) is in the chest [m].
    """
    out = []
    for c in r.get("configurations", []):
        cats = {k: _cat(c, k) for k in ("patient", "table", "self", "probe")}
        if cats["patient"] is None:
            out.append({"name": c["name"], "free": False, "worst": None, "probe_depth": None,
                        "note": "no configuration"})
            continue
        robot = [(v["clearance"], k, v.get("closest")) for k, v in cats.items()
                 if k != "probe" and v is not None and v.get("clearance") is not None]
        d, k, closest = min(robot, key=lambda t: t[0])
        probe = cats["probe"]["clearance"] if cats["probe"] else None
        out.append({"name": c["name"], "free": all(v > 0 for v, _, _ in robot),
                    "worst": {"category": k, "clearance": d,
                              "bodies": (closest or {}).get("bodies")},
                    "clearances": {kk: v for v, kk, _ in robot},
                    "probe_depth": None if probe is None else max(0.0, -probe),
                    "note": ""})
    return out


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
                cat = _cat(c, "patient")
                if cat and cat["closest"] and (closest is None
                                               or cat["clearance"] < closest[0]):
                    closest = (cat["clearance"], c["name"], "/".join(cat["closest"]["bodies"]))
            kinds: dict = {}
            for t in r.get("transitions", []):
                if "status" in t:       # the OMPL-era report: free / timeout / failed
                    bad = t["status"] != "free"
                else:
                    bad = any((t.get("categories") or {}).get(c, {}).get("first_contact")
                              is not None for c in ("patient", "table", "self"))
                n_bad, n = kinds.get(t["kind"], (0, 0))
                kinds[t["kind"]] = (n_bad + bad, n + 1)
            verdict = ("collision-free" if r["collision_free"] else
                       "robot collision-free, probe body meets chest"
                       if r.get("robot_collision_free") else "not collision-free")
            targets = target_verdicts(r)
            patient_ok = cfg["patient"] is not None and cfg["patient"] > 0
            table_ok = cfg["table"] is not None and cfg["table"] > 0
            return {"verdict": verdict, "configurations": cfg, "paths_with_contact": kinds,
                    "transition_counts": r.get("transition_counts"),
                    "patient_closest": closest, "targets": targets,
                    "targets_free": sum(t["free"] for t in targets),
                    "configurations_clear_of_patient_and_table": bool(patient_ok and table_ok)}
    return None


def infeasible_evidence(study, folder: Path, robot: str) -> list[dict]:
    """What collides, and by how much, at the points of a stored design that miss the requirement.

    Per infeasible point of ``folder/<robot>.json``: the IK run (of the study's seeds) that
    comes closest to the requirement — the smallest graded shortfall ``max(κ − κ̃, 0)/κ̃ +
    deficit/L`` among the converged runs, as the lifted method starts from — with its κ,
    its proxy margins (chest/table, self) and the exact FCL check of that configuration
    (tightest category, bodies, clearance). ``converged`` is False when no seed reached the
    target (then nothing is checked).
    """
    from optdesign.collision import CollisionChecker, build_robot_geometry, build_scene
    from optdesign.index import condition_number
    from optdesign.robots import Robot
    from optdesign.study.evaluator import NestedEvaluator

    rec = _read_json(folder, robot)
    if rec is None or rec["all_feasible"]:
        return []
    ev = NestedEvaluator(study, robot)
    x = ev.vector(rec["design"])
    p_s, design = ev.split(x)
    bad = [i for i, p in enumerate(rec["points"]) if not p["feasible"]]
    names = [rec["points"][i]["name"] for i in bad]
    robot_obj = Robot(ev.spec, design)
    r = ev.solve_from_seeds(x, bad)
    kappa = condition_number(r.jacobian, ev.spec.length_scale)
    Q = np.clip(r.q.reshape(-1, ev.spec.nq), ev.joint_lower, ev.joint_upper)
    px = ev.clearance
    c = px.evaluate(design, p_s, Q)
    env = px.evaluate(design, p_s, Q) if px.self_model is None else None
    if env is None:
        from dataclasses import replace as _replace

        from optdesign.clearance.spheres import ClearanceProxy

        env = ClearanceProxy(study.robot_file(robot), ev.patient,
                             _replace(study.clearance, self_clearance=None),
                             (ev.lower[3:], ev.upper[3:])).evaluate(design, p_s, Q)
    shape = kappa.shape
    rank = ev.problem.constraint_shortfall(kappa, c.margin.reshape(shape))
    checker = CollisionChecker(build_robot_geometry(robot_obj), build_scene(ev.patient, p_s))
    out = []
    for k, name in enumerate(names):
        if not r.success[k].any():
            out.append({"name": name, "converged": False})
            continue
        j = int(np.argmin(np.where(r.success[k], rank[k], np.inf)))
        m = k * shape[1] + j
        g = checker.check_groups([r.q[k, j][None]])[0]
        robot_cats = [(g[cat].clearance, cat, g[cat].closest) for cat in ("patient", "table",
                                                                           "self")]
        d, cat, closest = min(robot_cats, key=lambda t: t[0])
        out.append({"name": name, "converged": True, "kappa": float(kappa[k, j]),
                    "env_margin": float(env.margin[m]),
                    "self_distance": None if c.self_distance is None
                    else float(c.self_distance[m]),
                    "fcl": {"category": cat, "clearance": float(d),
                            "bodies": None if closest is None
                            else [closest.body_a, closest.body_b],
                            "patient": float(g["patient"].clearance),
                            "self": float(g["self"].clearance)}})
    return out


def _read_json(folder: Path | None, robot: str) -> dict | None:
    path = None if folder is None else folder / f"{robot}.json"
    return read_study_record(path) if path is not None and path.exists() else None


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

    study = load_study(folder / "study.toml", recorded=True)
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
            "infeasible_evidence": infeasible_evidence(study, folder, r),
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
        + (f"(its last {cs.bracket_free_length * 1e3:.0f} mm before G left out) "
           if cs.bracket_free_length > 0 else "(up to G) ")
        + "from " + " and ".join(cs.obstacles)
        + (f"; every checked pair of non-adjacent bodies (bracket and probe included) ≥ "
           f"{cs.self_clearance * 1e3:.0f} mm apart" if cs.self_clearance is not None
           else "; no self-collision term")
        + ", measured on the sphere proxy. Nested method: IK "
        "solutions that miss it are dropped before the best μ̃ is taken (graded penalty "
        "otherwise)."
        + ((" Lifted NLP: one constraint per sphere and point (chest, table) and one "
            "soft-minimum constraint per checked body pair and point (self). Lifted settings "
            f"of this study: {study.lifted.starts} starts drawn from the minima of the first "
            f"{study.lifted.from_starts} nested starts, ≤ {study.lifted.rounds} rounds, "
            f"≤ {study.lifted.max_iter} IPOPT iterations and ≤ {cs.nlp_max_wall_time:g} s "
            "per solve (`study.toml` says why).") if "lifted" in study.methods else "")
        + (f" Exact method: CMA-ES over the design from {study.exact.starts} starts (the "
           f"best nested design, the unconstrained optimum, the nested minima the judge ranks"
           f" best), {study.exact.evaluations} designs judged from each, then "
           f"{study.exact.restarts} narrower search(es) of {study.exact.restart_evaluations}"
           " from the best; at each design, every target's closed-form IK candidates with "
           f"κ < κ̃ (for 7-joint chains on a {study.exact.grid_points}-value θ7 / q7 grid) "
           f"are checked on the FCL meshes in increasing μ̃ (≤ {study.exact.checks} per "
           "point, then a few the proxy prefers) against the requirement, FCL deciding; its "
           "design is final when every point passes and its M is lower, or when no method "
           "found a design passing every point (the closest to buildable; `summary.md` "
           "lists its searches). Its proxy margins may be "
           "negative where FCL passes (the proxy contains the meshes)."
           if "exact" in study.methods else ""), "",
        "| robot | M constrained [1e-4] | method | M unconstrained [1e-4] | M cost | proxy "
        "min clearance arm–chest / bracket–chest / table / self [mm] (unconstr.) | FCL "
        "config. robot–patient / robot–table / self [mm] (unconstr.) | FCL target "
        "configurations free (unconstr.) |",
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
                    f"{_mm(p['table'])} / {_mm(p.get('self'))}{n}")

        def fcl(f):
            if not f:
                return "–"
            c = f["configurations"]
            who = f" ({f['patient_closest'][2]})" if f.get("patient_closest") else ""
            return f"{_mm(c['patient'])}{who} / {_mm(c['table'])} / {_mm(c['self'])}"

        def free(f):
            if not f:
                return "not verified"
            return f"{f['targets_free']}/{len(f['targets'])}"

        fv, fvu = free(r["fcl"]), free(r["fcl_unconstrained"])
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
    ev_rows = [(r["robot"], e) for r in rows for e in r.get("infeasible_evidence", [])]
    if ev_rows:
        lines += ["", "What collides there, and by how much: per such point, the IK run (of "
                  "the study's seeds) closest to the requirement, its proxy margins and the "
                  "exact FCL check of that configuration (tightest of robot–patient, "
                  "robot–table, self):", "",
                  "| robot | point | κ | proxy chest/table margin [mm] | proxy self distance "
                  "[mm] | FCL tightest [mm] | FCL bodies |", "|---|---|---|---|---|---|---|"]
        for robot, e in ev_rows:
            if not e["converged"]:
                lines.append(f"| {robot} | {e['name']} | – | – | – | – | no seed reached the "
                             "target |")
                continue
            fc = e["fcl"]
            lines.append(f"| {robot} | {e['name']} | {e['kappa']:.1f} | {_mm(e['env_margin'])} "
                         f"| {_mm(e['self_distance'])} | {fc['category']} "
                         f"{_mm(fc['clearance'])} | " + "/".join(fc["bodies"] or []) + " |")
    lines += ["", "Per robot, the exact check (FCL on the example-robot-data collision meshes, "
              "`collisions.json` of this folder) at the 21 target configurations of the "
              "stored design — for an infeasible robot, the best design found. Free = no "
              "contact of links, bracket, added joint with chest or table and no "
              "self-collision; the probe meets the skin by the task and is reported apart "
              "(depth of its body, contact zone excluded, in the chest):", ""]
    for r in rows:
        f = r["fcl"]
        if not f:
            continue
        c = f["configurations"]
        tc = f.get("transition_counts")
        if tc:
            trans = (f"{tc['straight'] + tc['planned']}/{tc['total']} free ({tc['straight']} "
                     f"straight + {tc['planned']} planned), {tc['failed']} failed, "
                     f"{tc['timeout']} time-outs")
        else:
            trans = "; ".join(f"{k} {b}/{n} with contact"
                              for k, (b, n) in sorted(f["paths_with_contact"].items()))
        bad = [t for t in f["targets"] if not t["free"]]
        lines.append(f"- **{r['robot']}**: {f['targets_free']}/{len(f['targets'])} target "
                     f"configurations free; robot–patient {_mm(c['patient'])} mm, robot–table "
                     f"{_mm(c['table'])} mm, self {_mm(c['self'])} mm, probe body–patient "
                     f"{_mm(c['probe'])} mm (task); transitions: {trans or 'none checked'}.")
        if bad:
            lines.append("  Not free: " + ", ".join(
                f"{t['name']} ({t['worst']['category']} {_mm(t['worst']['clearance'])} mm, "
                + "/".join(t["worst"]["bodies"] or []) + ")" if t["worst"] else
                f"{t['name']} ({t['note']})" for t in bad) + ".")
    lines += ["", "Per target (mm; robot–patient, self: smallest over the bodies; probe: "
              "depth of the probe body in the chest):", ""]
    for r in rows:
        f = r["fcl"]
        if not f:
            continue
        lines += [f"{r['robot']}:", "", "| point | free | robot–patient | robot–table | self | "
                  "tightest pair | probe depth |", "|---|---|---|---|---|---|---|"]
        for t in f["targets"]:
            if t["worst"] is None:
                lines.append(f"| {t['name']} | no | – | – | – | {t['note']} | – |")
                continue
            cl = t["clearances"]
            lines.append(f"| {t['name']} | {'yes' if t['free'] else '**no**'} | "
                         f"{_mm(cl.get('patient'))} | {_mm(cl.get('table'))} | "
                         f"{_mm(cl.get('self'))} | " + "/".join(t["worst"]["bodies"] or [])
                         + f" | {_mm(t['probe_depth'])} |")
        lines.append("")
    from optdesign.study.failing_figures import failing_point_figures

    failing = failing_point_figures(study, folder)
    if failing:
        lines += ["Points that the final design of a robot without a buildable design fails, "
                  "each drawn at its nearest candidate (every κ-feasible closed-form candidate "
                  "checked on the meshes; the pair marked is the first contact, else the "
                  "closest pair):", ""]
        lines += [f"- {f['robot']} {f['point']}: {f['reason']} — "
                  f"{f['pair'][0]}/{f['pair'][1]} {_mm(f['clearance'])} mm "
                  f"(`{f['file']}`)" for f in failing]
        lines.append("")
    sm = None
    if cs.self_clearance is not None and rows:
        from optdesign.clearance.spheres import build_self_model

        sm = {r["robot"]: build_self_model(study.robot_file(r["robot"]), cs) for r in rows}
        lines += ["Body pairs the self-collision term does not check (the exact check does):",
                  ""]
        for robot, m in sm.items():
            lines.append(f"- {robot}: " + "; ".join(
                f"{a}–{b}" + ("" if why == "adjacent" else f" ({_short(why)})")
                for a, b, why in m.excluded) + ".")
    lines += [
        "", "How to read this:", "",
        "- M cost = (M constrained − M unconstrained) / M unconstrained; an infeasible robot "
        "(no design found whose 21 points all have a κ-feasible IK solution meeting the "
        "requirement) is reported as such, with its penalised M, and has no cost.",
        "- Proxy: spheres containing the FCL link model (convex covers of the meshes), the "
        "bracket and the UR5+1 added joint; the chest as the analytic elliptic cylinder, "
        "infinite along y_S; the table as the half-space above its top. Its clearances are "
        "lower bounds of the FCL ones outside the chest (conservative), so FCL is the "
        "verdict; the probe is not in the chest/table proxy (it touches the skin by design) "
        "but is in the self-collision term. Self: the smallest sphere–sphere distance of "
        "the checked body pairs, a lower bound of their FCL distance.",
        "- FCL: the study's collision verification of the final design (`collisions.md`). "
        "The free count is the collision-free requirement at the 21 targets (probe exempt); "
        "the transitions are its other half (the collision verification's own report).",
        "",
    ]
    text = "\n".join(lines)
    (folder / "clearance.md").write_text(text)
    (folder / "clearance.json").write_text(json.dumps(
        {"command": command_line, "min_clearance": cs.min_clearance,
         "bracket_clearance": cs.bracket_clearance,
         "bracket_free_length": cs.bracket_free_length, "self_clearance": cs.self_clearance,
         "self_excluded_pairs": None if sm is None else {
             k: [{"a": a, "b": b, "reason": why} for a, b, why in m.excluded]
             for k, m in sm.items()},
         "compare_with": ref_txt, "robots": rows, "failing_points": failing},
        indent=1, default=float) + "\n")
    return text
