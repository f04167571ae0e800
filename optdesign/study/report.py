"""``summary.md``: Table 2 layout, ours beside the paper's, and the headline claims checked.

The claims of paper 001 are checked only for the paper's robots, those with a
``[published]`` entry in the study; a study of other robots has no claims section.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

from optdesign.study.config import Study
from optdesign.study.records import (
    ON_BOUND_TOLERANCE,
    failing_points,
    hopping_steps,
    stage_report,
    stage_reports,
)


def _g(v, fmt="{:.4g}"):
    return "–" if v is None else fmt.format(v)


def _claims(rows: dict[str, dict], records: dict[str, dict],
            published: Mapping[str, Mapping[str, float]]) -> list[str]:
    """The headline claims of paper 001, each checked on our rows against Table 2.

    The paper's numbers are the study's ``[published]`` table; a claim whose robots have
    no published values is not checked.
    """
    out = []
    ur5, ur5p1, panda = rows.get("ur5"), rows.get("ur5p1"), rows.get("panda")
    pub = {k: published[k] for k in ("ur5", "ur5p1", "panda") if k in published}
    if ur5 and ur5p1 and {"ur5", "ur5p1"} <= pub.keys():
        ours = 1 - ur5p1["M"] / ur5["M"]
        paper = 1 - pub["ur5p1"]["M"] / pub["ur5"]["M"]
        verdict = ("reproduced" if abs(ours - paper) <= 0.10 else
                   "reproduced in direction only" if ours > 0 else "not reproduced")
        out.append(f"- **UR5+1 improves M over UR5 by ~{paper * 100:.0f} %** (paper: "
                   f"{paper:.1%}): ours {ours:.1%} → {verdict} (criterion: within ±10 points).")
    if ur5 and panda and {"ur5", "panda"} <= pub.keys():
        r = panda["M"] / ur5["M"]
        M_pa, M_u = pub["panda"]["M"] * 1e4, pub["ur5"]["M"] * 1e4
        verdict = "reproduced" if 0.8 <= r <= 1.25 else "not reproduced"
        out.append(f"- **Panda's M is close to UR5's** (paper: {M_pa:.3g} vs {M_u:.3g}, ratio "
                   f"{M_pa / M_u:.2f}): ours ratio {r:.2f} → {verdict} (criterion: ratio in "
                   "[0.8, 1.25]).")
    if (ur5 and ur5p1 and panda and all(x["epsilon"] for x in (ur5, ur5p1, panda))
            and len(pub) == 3):
        eps = {k: rows[k]["epsilon"] for k in ("ur5", "ur5p1", "panda")}
        e_pub = {k: pub[k]["epsilon"] for k in ("ur5", "ur5p1", "panda")}
        ok = eps["ur5p1"] < eps["ur5"] < eps["panda"]
        out.append("- **ε smallest for UR5+1, largest for Panda** (paper: "
                   f"{e_pub['ur5p1']:.3g} < {e_pub['ur5']:.3g} < {e_pub['panda']:.3g}): "
                   f"ours UR5+1 {eps['ur5p1']:.3g}, UR5 {eps['ur5']:.3g}, Panda "
                   f"{eps['panda']:.3g} → {'reproduced' if ok else 'not reproduced'}.")
    elif ur5 and ur5p1 and panda and len(pub) == 3:
        undefined = [k for k in ("ur5", "ur5p1", "panda") if not rows[k]["epsilon"]]
        out.append("- **ε smallest for UR5+1, largest for Panda**: not evaluable — ε (max/min "
                   "μ̃ on the 48-point grid) is undefined for " + ", ".join(
                       f"{k} ({sum(not p['feasible'] for p in records[k]['grid48'])} of 48 "
                       "grid points without a κ-feasible IK solution)" for k in undefined)
                   + ".")
    on = {k: r["on_bound"] for k, r in records.items() if k in published}
    if any(on.values()):
        where = "; ".join(f"{k}: {', '.join(v)}" for k, v in on.items() if v)
        out.append(f"- **No optimum lies on a bound**: not reproduced — on a bound: {where}.")
    else:
        tol = f"{ON_BOUND_TOLERANCE:g}".replace("e-0", "e-")  # 1e-6, as elsewhere
        out.append("- **No optimum lies on a bound**: reproduced (no variable within "
                   f"{tol} of its range of a bound).")
    return out


def _infeasible_section(records: dict[str, dict]) -> list[str]:
    """The chosen designs' infeasible points, each with its reason (none: no section)."""
    L = []
    for name, r in records.items():
        bad = [p for p in r["points"] if not p["feasible"]]
        if bad:
            L.append(f"- {name}: {len(bad)} of {len(r['points'])} points — " + "; ".join(
                f"{p['name']} ({p.get('infeasible_reason', 'reason not in the record')})"
                for p in bad))
    if not L:
        return []
    return ["", "## Infeasible points of the chosen designs", "",
            "Each infeasible point with the first requirement it fails over all its IK runs "
            "(`optdesign.study.reasons`): joint limit, no IK, κ above κ̃, contact.", "", *L]


def _relaxation_section(out_dir: Path) -> list[str]:
    """The verdict of the relaxation step per robot (``relaxation.json``), if it ran."""
    from optdesign.study.relaxation import FOLDER, JSON_FILE, MD_FILE

    try:
        robots = json.loads((Path(out_dir) / JSON_FILE).read_text())["robots"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    L = ["", "## Relaxation of the design box", "",
         "For each robot whose design fails a target, the smallest relaxation of the design "
         f"box that admits a buildable design (every search made: `{MD_FILE}`; the relaxed "
         f"designs are study records in `{FOLDER}/`, checked like any other):", ""]
    if not robots:
        L.append("- none needed: every robot's design passes every target.")
    for rec in robots.values():
        L.append(f"- {rec['verdict']}.")
    return L


def _hopping_section(records: dict[str, dict]) -> list[str]:
    """Basin hopping (the final method): how far it went beyond the lifted starts."""
    if not any(r.get("hopping") for r in records.values()):
        return []
    band = next(r["hopping"]["near_best"]["band"] for r in records.values() if r.get("hopping"))
    within = f"within {band * 100:g} %"
    L = ["", "## Global phase: basin hopping from the lifted optima", "",
         "Each generation perturbs the best distinct optima found so far and lifts every "
         "perturbed design (`optdesign.optimize.hopping`; settings in the study's "
         f"`[hopping]` table). Designs {within} of the best M that lie apart (scaled "
         "distance above the merge tolerance) are listed: they share the optimum.", "",
         "With `[descent]` the closed-form descent follows from the best distinct optima "
         "(`optdesign.optimize.descent`); its column shows M before it.", "",
         "| robot | lifted best M [1e-4] | after hopping [1e-4] | generations (stopped) | "
         "before the descent [1e-4] | "
         f"NLP solves (the descent's inner ones included) | cost [process-s] | "
         f"distinct designs {within} |",
         "|---|---|---|---|---|---|---|---|"]
    for name, r in records.items():
        h = r.get("hopping")
        if not h:
            continue
        ok = [s["M_reverified"] for s in r["lifted"]["starts"] if s["M_reverified"] is not None]
        near = h["near_best"]["designs"]
        steps = {s["name"]: s for s in hopping_steps(r)}
        L.append(f"| {name} | {_g(min(ok) * 1e4 if ok else None, '{:.4f}')} | "
                 f"{_g(h['best_M'] * 1e4 if h['best_M'] is not None else None, '{:.4f}')} | "
                 f"{h['generations_run']} ({h['stopped']}) | "
                 f"{_m4(steps['descent']['M_before']) if 'descent' in steps else '–'} | "
                 f"{_nlp_solves(r)} | "
                 f"{_g(h['cost_process_seconds'], '{:.1f}')} | {len(near)} |")
    for name, r in records.items():
        chains = (r.get("hopping") or {}).get("chains") or []
        if chains:
            L.append("")
            L.append(f"{name}: {len(chains)} independent searches (`chains`), each from "
                     "the lifted optima of its own nested starts, pooled; best M [1e-4] per "
                     "chain: "
                     + ", ".join(_m4(c["best_M"]) for c in chains))
    for name, r in records.items():
        for line in (_kick_line(name, r), _settle_line(name, r)):
            if line:
                L += ["", line]
    for name, r in records.items():
        h = r.get("hopping")
        near = h["near_best"]["designs"] if h else []
        if len(near) > 1:
            L.append("")
            L.append(f"{name}: designs {within} of the best — " + "; ".join(
                f"M {d['M'] * 1e4:.4f}: " + ", ".join(
                    f"{k}={math.degrees(v):.1f}°" if k == "beta" else f"{k}={v:.3f}"
                    for k, v in sorted(d["design"].items())) for d in near[:4]))
    return L


def _nlp_solves(rec: dict) -> int:
    """Lifted NLP solves of a record's hopping (a machine-independent measure of its cost).

    The hopping stage's report's solves (every IPOPT solve of its hops, descents, kicks
    and settling solves); a record without stage reports: its hops and settling solves,
    and every solve inside its descent starts and design kicks.
    """
    report = stage_report(rec, "hopping")
    if report is not None:
        return report.solves
    h = rec["hopping"]
    inner = sum(d.get("solves", 0) for d in (h.get("descent") or {}).get("starts", []))
    return sum(s["origin"][0] != "descent" for s in h["solves"]) + inner


def _settle_line(name: str, rec: dict) -> str | None:
    """A sentence on the settling solves of a robot's hopping (None without)."""
    step = next((s for s in hopping_steps(rec) if s["name"] == "settle"), None)
    if step is None:
        return None
    return (f"{name}: {step['solves']} settling solve(s) of the lifted NLP from the best "
            f"optimum's own design and joints; best M [1e-4] before them "
            f"{_m4(step['M_before'])}, after {_m4(step['M_after'])}.")


def _kick_line(name: str, rec: dict) -> str | None:
    """A sentence on the design kicks of a robot's hopping (None without kicks)."""
    h = rec.get("hopping")
    step = next((s for s in hopping_steps(rec) if s["name"] == "kicks"), None)
    starts = ((h or {}).get("descent") or {}).get("starts") or []
    kicks = [s for s in starts if s.get("kick_pass", 0) >= 1]
    if step is None or not kicks:
        return None
    after = min([s["M_reverified"] for s in kicks if s["M_reverified"] is not None],
                default=None)
    frac = h["descent"]["settings"].get("kick_fraction")
    passes = max(s["kick_pass"] for s in kicks)
    return (f"{name}: design kicks (one variable moved by {_g(frac, '{:g}')} of its range from "
            f"the best optimum, `optdesign.optimize.descent.kicked_descent`): {len(kicks)} in "
            f"{passes} pass(es); best M [1e-4] before them {_m4(step['M_before'])}, best "
            f"of the kicks {_m4(after)}.")


def _stages_section(records: dict[str, dict]) -> list[str]:
    """The search stages of every robot, from its record's stage reports (none: no section).

    The hopping's steps follow it as rows of their own.
    """
    rows = []
    for name, r in records.items():
        infeasible_from = r.get("infeasible_from")

        def m4(M):  # a penalised M (no design passes every point) as it is, not in 1e-4
            if M is not None and infeasible_from is not None and M >= infeasible_from:
                return f"{M:.3g} (penalised)"
            return _m4(M)

        for rep in stage_reports(r) or []:
            rows.append(f"| {name} | {rep.name} | {m4(rep.M_before)} | {m4(rep.M_after)} | "
                        f"{rep.solves} | {_g(rep.cost_s, '{:.1f}')} |")
            for st in rep.details.get("steps", []) if rep.name == "hopping" else []:
                rows.append(f"| {name} | {rep.name}: {st['name']} | {m4(st['M_before'])} | "
                            f"{m4(st['M_after'])} | {st['solves']} | "
                            f"{_g(st['cost_s'], '{:.1f}')} |")
    if not rows:
        return []
    return ["", "## Search stages", "",
            "The stages of the study's `methods`, in the order they ran on one archive of "
            "optima (`optdesign.study.stages`): the best M of the archive before and after "
            "each, its solves (local solver runs of the nested MultiStart, NLP solves of "
            "the lifted stages, designs judged by the exact judge) and its cost in "
            "process-seconds (the sum over its solves; – where the solves are not timed). "
            "The hopping's steps follow it.", "",
            "| robot | stage | M before [1e-4] | M after [1e-4] | solves | cost [s] |",
            "|---|---|---|---|---|---|", *rows]


def _m4(M: float | None) -> str:
    """M in units of 1e-4 to four decimals, "–" when missing."""
    return _g(M * 1e4 if M is not None else None, "{:.4f}")


def _exact_section(records: dict[str, dict]) -> list[str]:
    """The exact-judge search: designs judged on the FCL meshes."""
    if not any(r.get("exact") for r in records.values()):
        return []
    L = ["", "## Exact judge: the design search checked on the FCL meshes", "",
         "CMA-ES from several start designs in turn (the best design of the other methods, "
         "the unconstrained optimum, the nested minima the judge ranks best), then narrower "
         "from the best so far; at every design each target's closed-form IK candidates with "
         "κ < κ̃ are checked on the FCL meshes in increasing μ̃ and the first that meets the "
         "clearance requirement is taken "
         "(`optdesign.optimize.exact_judge`; settings in the study's `[exact]` table). The "
         "search's best design is judged once more with each chosen configuration also "
         "required to be liftable off the skin (the start of every transition); that is the "
         "\"best\" below, after its configurations are chosen once more on the fine "
         "candidate set (every branch; for 7-joint chains a fine grid of the 7th joint with "
         "the κ̃ boundaries bisected), in order of μ̃, the first that passes taken — the "
         "lowest buildable μ̃ at each point, which the certificate checks; it is final when "
         "its M is lower than the other methods' and every "
         "point passes, or when no method found a design passing every point (then it is the "
         "closest to buildable by the exact judge, and the report says what still fails).",
         "",
         "| robot | start: M [1e-4] (points passing) | best: M [1e-4] (points passing) | "
         "designs judged | wall [s] | final method |", "|---|---|---|---|---|---|"]

    def m(j):
        v = j["M"]
        return (f"{v * 1e4:.4f}" if v is not None and j["points_passed"] == len(j["points"])
                else f"{v:.3g}" if v is not None else "–") + (
            f" ({j['points_passed']}/{len(j['points'])})")

    for name, r in records.items():
        e = r.get("exact")
        if e:
            L.append(f"| {name} | {m(e['start'])} | {m(e['best'])} | {e['evaluations']} | "
                     f"{_g(e['wall_time'], '{:.0f}')} | {r['method']} |")
    fine = [(name, r["exact"]["finest"]) for name, r in records.items()
            if r.get("exact") and r["exact"].get("finest")]
    if fine:
        L += ["", "The final choice of configurations on the fine candidate set:", "",
              "| robot | M before [1e-4] | M after [1e-4] | points re-chosen | candidates "
              "checked | wall [s] |", "|---|---|---|---|---|---|"]
        def m_fine(v):  # feasible M in 1e-4; a penalised M (≥ 1) as it is
            return "–" if v is None else f"{v:.3g} (penalised)" if v >= 1.0 else f"{v * 1e4:.4f}"

        L += [f"| {name} | {m_fine(f['M_before'])} | {m_fine(f['M_after'])} | "
              f"{len(f['changed'])} | {f['candidates_checked']} | "
              f"{_g(f['wall_time'], '{:.1f}')} |" for name, f in fine]
    searched = [(name, r["exact"]) for name, r in records.items()
                if r.get("exact") and r["exact"].get("searches")]
    if searched:
        L += ["", "The exact judge's searches (`[exact] starts`, then `restarts` from the best "
              "so far); each search's best is judged with the lift check:", "",
              "| robot | search | from | σ | designs | start M [1e-4] (points passing) | "
              "best M [1e-4] (points passing) |", "|---|---|---|---|---|---|---|"]
        for name, e in searched:
            n = len(e["best"]["points"])

            def m_of(v):
                return "–" if v is None else f"{v:.3g} (penalised)" if v >= 1.0 \
                    else f"{v * 1e4:.4f}"
            L += [f"| {name} | {k + 1} | {s['origin']} | {s['sigma']:.3f} | "
                  f"{s['evaluations']} | {m_of(s['start_M'])} ({s['start_passed']}/{n}) | "
                  f"{m_of(s['best_M'])} ({s['best_passed']}/{n}) |"
                  for k, s in enumerate(e["searches"])]
    for name, r in records.items():
        e = r.get("exact")
        if e and not e["all_free"]:
            bad = [f"{p['name']} ({p['reason']})" for p in e["best"]["points"] if not p["passed"]]
            L.append("")
            L.append(f"{name}: no design found with every point passing; best design's "
                     "failing points: " + "; ".join(bad))
            # the exhaustive judgement uses the search's grid; a point that the final choice
            # of configurations passes is not failing (the record's points are the verdict)
            full, failing = e.get("exhaustive"), set(failing_points(r))
            bad = [f"{p['name']}: {p['candidates_checked']} of "
                   f"{p['kappa_feasible_candidates']} κ-feasible candidates checked, none "
                   f"passes (nearest: {p['reason']})"
                   for p in (full or {}).get("points", [])
                   if not p["passed"] and p["name"] in failing]
            if bad:
                L += ["", f"{name}, the best design with every κ-feasible closed-form "
                      "candidate checked on the meshes (not only the first `checks`), at the "
                      "points its final design fails:", ""]
                L += [f"- {b}" for b in bad]
    return L


def _bench_of(study: Study, name: str) -> dict | None:
    """``results/bench/<name>.json`` if it measured this study (not a quick run), else None."""
    import json

    from optdesign.config import REPO_ROOT

    path = REPO_ROOT / "results" / "bench" / f"{name}.json"
    if not path.exists():
        return None
    data = json.loads(path.read_text())
    return None if data.get("study") != study.name or data.get("quick") else data


def _reproducibility_section(study: Study) -> list[str]:
    """The seed spread measured by ``optdesign bench robustness`` (if it has been run)."""
    data = _bench_of(study, "robustness")
    if data is None:
        return []
    L = ["", "## Reproducibility over seeds", "",
         f"Measured by `optdesign bench robustness` (`results/bench/robustness.md`): the study "
         f"run with seeds {', '.join(map(str, data['seeds']))}, the same code as this run "
         "only if both were produced from the same commit.", "",
         "| robot | best M per seed [1e-4] | spread (goal ≤ 1 %) |", "|---|---|---|"]
    for name, t in data["table"].items():
        L.append(f"| {name} | {', '.join(f'{m * 1e4:.4f}' for m in t['M'])} | "
                 f"{t['spread']:.2%} |")
    return L


def _machine_section(study: Study) -> list[str]:
    """The machine variants measured by ``optdesign bench machine`` (if it has been run)."""
    data = _bench_of(study, "machine")
    if data is None or data.get("seed") is not None:
        return []
    robots = data["robots"]
    L = ["", "## Reproducibility across machines", "",
         "Measured by `optdesign bench machine` (`results/bench/machine.md`): this study's "
         "command once per variant of what differs between machines, compared with the "
         f"reference run (same M within {data['M_rtol']:g} relative and the same design within "
         f"{data['x_rtol']:g} of each range).", "",
         "| variant | what differs | " + " | ".join(f"{r} M [1e-4]" for r in robots)
         + " | reproduces |", "|---|---|" + "---|" * len(robots) + "---|"]
    for run in data["runs"]:
        against = run.get("against")
        verdict = ("—" if against is None else
                   "yes" if all(a["reproduces"] for a in against.values()) else "**no**")
        L.append(f"| {run['variant']} | {run['what']} | "
                 + " | ".join(f"{run['robots'][r]['M'] * 1e4:.4f}" if r in run["robots"]
                              else "–" for r in robots) + f" | {verdict} |")
    return L


def write_summary_md(study: Study, rows: list[dict], records: dict[str, dict], out_dir: Path,
                     timings: dict, command: str, certificate: bool = True) -> None:
    """Write ``summary.md``.

    ``certificate``: certify the buildable configurations of a study with the exact judge
    (:func:`~optdesign.study.buildable_certificate.folder_certificates`: minutes per robot,
    kept in ``certificate.json``); False leaves the section out.
    """
    by = {r["robot"]: r for r in rows}
    L = [f"# Study `{study.name}` — results", "",
         f"Produced by `{command}` (seed {study.seed}, {study.multistart.starts} starts per "
         f"robot, local solver {study.multistart.local_solver}, methods "
         f"{', '.join(study.methods)}"
         + (f"; search budget `{study.budget}`, `optdesign.study.budget`"
            if study.budget != "default" else "")
         + "). Check with `optdesign check RESULTS_DIR` on this folder.", "",
         "## Table 2 layout: ours beside the paper's", "",
         "M in 1e-4; ε on the 48-point grid (paper's definition), ε₂₁ on the 21 points.", "",
         "| robot | source | x_s | y_s | z_s | x_G | y_G | z_G | β [deg] | M [1e-4] | ε | ε₂₁ |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        name = r["robot"]
        rec = records[name]
        eps = (_g(r["epsilon"], "{:.3g}") if r["epsilon"] is not None else
               f"∞ ({sum(not g['feasible'] for g in rec['grid48'])}/{len(rec['grid48'])} "
               "infeasible)")
        eps21 = (_g(r["epsilon_21"], "{:.3g}") if r["epsilon_21"] is not None else
                 f"∞ ({sum(not p['feasible'] for p in rec['points'])}/{len(rec['points'])} "
                 "infeasible)")
        L.append(f"| {name} | ours ({r['method']}) | {_g(r['x_s'], '{:.3f}')} | "
                 f"{_g(r['y_s'], '{:.3f}')} | {_g(r['z_s'], '{:.3f}')} | {_g(r['x_G'], '{:.3f}')}"
                 f" | {_g(r['y_G'], '{:.3f}')} | {_g(r['z_G'], '{:.3f}')} | "
                 f"{_g(r['beta_deg'], '{:.1f}')} | {r['M'] * 1e4:.4g} | {eps} | {eps21} |")
        pub = study.published.get(name)
        if pub:
            beta = f"{math.degrees(pub['beta']):.1f}" if "beta" in pub else "–"
            L.append(f"| {name} | paper Table 2 | {pub['x_s']:.2f} | {pub['y_s']:.2f} | "
                     f"{pub['z_s']:.2f} | {pub['x_G']:.3f} | {pub['y_G']:.3f} | {pub['z_G']:.3f} | "
                     f"{beta} | {pub['M'] * 1e4:.2f} | {pub['epsilon']:.3g} | – |")
    L += _infeasible_section(records)
    L += _relaxation_section(out_dir)
    L += _stages_section(records)
    if any(name in study.published for name in records):
        L += ["", "## Headline claims of paper 001", ""] + _claims(by, records, study.published)
    L += ["", "## Nested (paper's method) vs lifted NLP", "",
          "Every lifted design is re-evaluated by the nested evaluator: with the paper's six "
          "IK seeds, and with the lifted joints added as seeds (which verifies that those "
          "configurations exist and are κ-feasible).", "",
          "Cost is in process-seconds (the sum over local runs, independent of the number of "
          "workers): the nested column is the whole MultiStart; the lifted column is the "
          f"first {study.lifted.from_starts} nested runs it starts from plus its NLP solves.", "",
          "Basins seen (Boender & Rinnooy Kan 1987): from the nested MultiStart's n uniform "
          "starts and its w distinct minima, the posterior expected number of local minima "
          "w(n−1)/(n−w−2) and the expected fraction of the design space covered by the basins "
          "of the minima found, (n−w−1)(n+w)/(n(n−1)).", "",
          "| robot | nested best M [1e-4] | nested cost [s] | feasible / distinct minima | "
          "basins seen: minima expected, volume covered | "
          "lifted best M re-verified [1e-4] | with paper seeds only [1e-4] | lifted cost [s] | "
          "lifted vs nested |", "|---|---|---|---|---|---|---|---|---|"]
    for name, r in records.items():
        n = r["nested"]
        ok = [s for s in r["lifted"]["starts"] if s["M_reverified"] is not None]
        infeasible_from = float(r.get("infeasible_from", study.penalty))

        def m4(v):
            return (f"{v * 1e4:.4f}" if v < infeasible_from else
                    f"infeasible (penalised {v:.3g})")

        if ok:
            b = min(ok, key=lambda s: s["M_reverified"])
            gain = 1 - b["M_reverified"] / n["best_M"]
            lifted = m4(b["M_reverified"])
            paper_seeds = m4(b["M_paper_seeds"])
            if n["best_M"] >= infeasible_from > b["M_reverified"]:
                cmp = "nested found no feasible design; lifted did"
            else:
                cmp = f"{gain:.1%} lower M" if gain >= 0 else f"{-gain:.1%} higher M"
        else:
            lifted = paper_seeds = "–"
            cmp = "no successful lift"
        lw = r["lifted"]["cost_process_seconds"]
        if ok and lw is not None and lw > n["cost_process_seconds"]:
            cmp += " (but at a higher cost)"
        L.append(f"| {name} | {m4(n['best_M'])} | {n['cost_process_seconds']:.1f} | "
                 f"{n['feasible_minima']} / {n['distinct_minima']} | {_basins(n)} | "
                 f"{lifted} | {paper_seeds} | "
                 f"{_g(lw, '{:.1f}')} | {cmp} |")
    L += _hopping_section(records)
    L += _exact_section(records)
    from optdesign.study.buildable_certificate import folder_certificates, markdown

    if certificate:
        L += markdown(folder_certificates(study, records, out_dir))
    L += _reproducibility_section(study)
    L += _machine_section(study)
    L += ["", "## Closed-form certification of the chosen IK branches", ""]
    if study.clearance is not None:
        L += ["Without the mesh requirement: how far the chosen branches are from the best "
              "κ-feasible ones, whether they collide or not.", ""]
    for name, r in records.items():
        c = r["certification"]
        if c is None:
            L.append(f"- {name}: no closed form (certification not available).")
            continue
        none = [p["name"] for p in c["points"] if p["mu_closed_form"] is None]
        if none:
            total = (f"{len(none)} point(s) ({', '.join(none)}) have no κ-feasible branch on "
                     "the sweep grid, so there is no closed-form total (the chosen "
                     "configuration there lies between grid values)")
        else:
            chosen = (f"{r['M'] * 1e4:.4f}e-4" if r.get("all_feasible", True)
                      else f"{r['M']:.3g} (penalised: not every point has a configuration)")
            total = (f"Σ λ μ̃ over the closed-form best branches = "
                     f"{c['M_closed_form'] * 1e4:.4f}e-4 vs chosen {chosen}")
        L.append(f"- {name}: {c['found_best_count']}/{len(c['points'])} points use the best "
                 f"κ-feasible closed-form branch ({c['kind']}); {total}.")
    if any(r.get("published") for r in records.values()):
        L += _published_section(study, records)
    L += ["", "## Timing", "", f"Wall time per robot and method [s]: {timings}", ""]
    (out_dir / "summary.md").write_text("\n".join(L))


def _basins(nested: dict) -> str:
    """The nested MultiStart's basin-coverage estimates (:func:`basin_coverage`)."""
    from optdesign.optimize.multistart import basin_coverage

    if nested["starts"] < 2 or not 1 <= nested["distinct_minima"] <= nested["starts"]:
        return "–"
    expected, covered = basin_coverage(nested["starts"], nested["distinct_minima"])
    return f"{'unbounded' if expected == float('inf') else f'{expected:.0f}'}, {covered:.0%}"


def _published_section(study: Study, records: dict[str, dict]) -> list[str]:
    """Table 2's optima evaluated in our model, for the robots that have published values."""
    L = ["", "## The published optima evaluated in our model (paper 001 Table 2)", "",
         "Table 2's y_s and z_s lie outside the bounds the paper states (y_s ≥ "
         f"{study.bounds['y_s'][0]:.2f}, z_s ≤ {study.bounds['z_s'][1]:.2f}). We evaluate the "
         "published designs as printed and under two sign readings of p_s.", "",
         "| robot | reading of p_s | p_s [m] | inside bounds | feasible points | "
         "unreachable / κ-filtered | unreachable by closed form | M [1e-4] | ε₂₁ |",
         "|---|---|---|---|---|---|---|---|---|"]
    for name, r in records.items():
        n_points = len(r["points"])
        for conv, v in r["published"].items():
            d = v["design"]
            ps = f"({d['x_s']:.2f}, {d['y_s']:.2f}, {d['z_s']:.2f})"
            M = (f"{v['M'] * 1e4:.3f}" if v["feasible_points"] == n_points else
                 f"{v['M']:.3g} (penalised)")
            L.append(f"| {name} | {conv} | {ps} | {'yes' if v['inside_bounds'] else 'no'} | "
                     f"{v['feasible_points']}/{n_points} | {v['unreachable_points']} / "
                     f"{v['kappa_filtered_points']} | {_g(v['closed_form_unreachable'], '{}')} | "
                     f"{M} | {_g(v['epsilon_21'], '{:.3g}')} |")
    L += ["", "Where the closed form exists it confirms the nested evaluator: the target poses "
          "it cannot reach have no IK branch at all at the published design in our model. "
          "Paper 001 §3.1 gives no patient coordinates; ours (`patient/average.toml`) put "
          "the P grid over x_S ∈ [−0.12, 0.15] m, and the unreachable poses are mostly at its "
          "lateral edge — so the published optima do not transfer to our patient, and M values "
          "are comparable only in order of magnitude."]
    return L
