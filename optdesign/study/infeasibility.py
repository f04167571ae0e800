"""Evidence that a robot has no design within the bounds that meets the exact check.

The collision-free requirement asks, where no collision-free design exists for a robot within
the bounds, for the evidence: the best design found, what collides, and by how much. The
collision-aware study's exact search (:mod:`optdesign.optimize.exact_judge`) is local (CMA-ES
from the study's optima); this module adds four measurements around and beyond it, each with
the study's own exact judge (FCL on the example-robot-data meshes, every κ-feasible closed-form
candidate, the study's clearance requirement):

1. **Global scan** (:func:`global_scan`): designs of a scrambled Sobol sequence over the whole
   box, each judged point by point until a point fails (the point that failed most often so
   far is tried first). Counts the designs that pass all points and the first failing point.
2. **Slice** (:func:`slice_map`): a grid over two design variables through the best design,
   the others held, every point judged: how many pass and why the others fail.
3. **Finer redundancy grid** (:func:`finer_candidates`): the failing points of the best design
   judged again with every candidate of a much finer q7 / θ7 grid.
4. **Penetration depth** (:func:`penetration_depth`): FCL reports meshes in contact without a
   depth; here the depth is the deepest vertex of each mesh inside the other (signed distance
   to the other watertight mesh, trimesh), the larger of the two.

Sampling cannot prove that no design exists; it bounds how large a feasible region could be
and still be missed, and the slice shows which requirements pull the design apart.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from optdesign.errors import InputError

#: The two design variables of the default slice.
SLICE_DEFAULT = ("x_s", "z_s")


def point_judges(problem, requirement: dict, settings) -> list:
    """One exact judge per target point (the study's judge on that point alone)."""
    from optdesign.optimize.exact_judge import ExactJudge

    return [ExactJudge(problem.with_points(problem.points.take([i])), requirement, settings)
            for i in range(problem.n_points)]


def global_scan(judges: list, lower: np.ndarray, upper: np.ndarray, samples: int, seed: int,
                progress=None) -> dict:
    """Judge ``samples`` Sobol designs point by point, stopping at a design's first failure.

    Returns:
        ``{"samples", "all_pass": designs passing every point, "first_failure": {point:
        count}, "passed_before_failure": histogram, "best": [(passed, x), …] (5 with most
        points passed before their first failure)}``.
    """
    from scipy.stats import qmc

    if samples < 1:
        raise InputError(f"the global scan needs at least one sample, got {samples}")
    U = qmc.Sobol(lower.size, scramble=True, seed=seed).random(samples)
    X = lower + U * (upper - lower)
    n = len(judges)
    names = [j.problem.points.names[0] for j in judges]
    fails, order = np.zeros(n, dtype=int), list(range(n))
    passed = np.zeros(samples, dtype=int)
    for k, x in enumerate(X):
        for i in order:
            if not judges[i](x).evaluation.feasible[0]:
                fails[i] += 1
                break
            passed[k] += 1
        order.sort(key=lambda i: -fails[i])  # stable: ties keep the point order
        if progress:
            progress()
    top = np.argsort(-passed, kind="stable")[:5]
    return {"samples": samples, "seed": seed, "all_pass": int((passed == n).sum()),
            "first_failure": {names[i]: int(fails[i]) for i in np.argsort(-fails, kind="stable")
                              if fails[i]},
            "passed_before_failure": np.bincount(passed, minlength=n + 1).tolist(),
            "best": [[int(passed[k]), X[k].tolist()] for k in top]}


def failure_kind(reason: str) -> str:
    """A point failure's class: ``reach``, ``kappa``, ``patient``, ``self`` or ``clearance``."""
    if reason.startswith("no closed-form IK"):
        return "reach"
    if reason.startswith("no κ-feasible"):
        return "kappa"
    if "patient contact" in reason or "bracket contact" in reason or "probe contact" in reason:
        return "patient"
    if "self contact" in reason:
        return "self"
    return "clearance"


def slice_map(judge, names, x0: np.ndarray, a: int, b: int, A: np.ndarray, B: np.ndarray,
              progress=None) -> dict:
    """Every point judged on the grid ``A × B`` of variables ``a``, ``b`` through ``x0``.

    Returns:
        ``{"passed": (len A, len B) points passing, "kinds": per cell the failure classes
        (:func:`failure_kind`) with their counts, "failing": per cell the failing points}``.
    """
    P = np.zeros((A.size, B.size), dtype=int)
    kinds, failing = [], []
    for ia, va in enumerate(A):
        row_k, row_f = [], []
        for ib, vb in enumerate(B):
            x = x0.copy()
            x[a], x[b] = va, vb
            j = judge(x)
            bad = np.flatnonzero(~j.evaluation.feasible)
            P[ia, ib] = j.evaluation.feasible.sum()
            counts: dict[str, int] = {}
            for i in bad:
                k = failure_kind(j.reason[i])
                counts[k] = counts.get(k, 0) + 1
            row_k.append(counts)
            row_f.append([names[i] for i in bad])
            if progress:
                progress()
        kinds.append(row_k)
        failing.append(row_f)
    return {"passed": P.tolist(), "kinds": kinds, "failing": failing}


def finer_candidates(problem, requirement: dict, settings, x: np.ndarray, points,
                     grid_points: int) -> dict:
    """The ``points`` (names) judged at ``x`` with every candidate of a finer q7 / θ7 grid.

    Returns:
        Per point ``{"checked", "passed", "reason", "nearest"}`` (nearest: the candidate with
        the smallest shortfall, as a list, or None).
    """
    from optdesign.optimize.exact_judge import EVERY_CANDIDATE, ExactJudge

    names = list(problem.points.names)
    out = {}
    for name in points:
        sub = problem.with_points(problem.points.take([names.index(name)]))
        judge = ExactJudge(sub, requirement, replace(settings, grid_points=grid_points,
                                                     checks=EVERY_CANDIDATE))
        j = judge(x)
        near = j.nearest[0] if j.nearest is not None and np.isfinite(j.nearest[0]).all() \
            else None
        out[name] = {"checked": int(j.checked[0]), "passed": bool(j.evaluation.feasible[0]),
                     "reason": j.reason[0], "nearest": None if near is None else near.tolist()}
    return out


def penetration_depth(mesh_a, mesh_b) -> float:
    """Depth [m] of the deeper of two watertight meshes' vertices inside the other (≥ 0).

    ``mesh_a`` and ``mesh_b`` are :class:`trimesh.Trimesh` in one frame; 0 when no vertex of
    either lies inside the other (the meshes may still touch edge to edge).
    """
    import trimesh

    for m in (mesh_a, mesh_b):
        if not m.is_watertight:
            raise InputError("penetration depth needs watertight meshes")
    d_ab = trimesh.proximity.signed_distance(mesh_a, mesh_b.vertices)  # > 0: inside a
    d_ba = trimesh.proximity.signed_distance(mesh_b, mesh_a.vertices)
    return float(max(d_ab.max(), d_ba.max(), 0.0))


def link_pair_depth(robot, q: np.ndarray, link_a: str, link_b: str) -> float:
    """:func:`penetration_depth` of two URDF collision meshes of ``robot`` at ``q``."""
    import trimesh

    from optdesign.collision.urdf_links import link_meshes

    meshes = {m.link: m for m in link_meshes(robot)}
    for link in (link_a, link_b):
        if link not in meshes:
            raise InputError(f"{robot.name} has no collision mesh for link {link!r}")
    frames = robot.joint_poses(np.asarray(q, dtype=float))

    def placed(link):
        m = meshes[link]
        return trimesh.load(m.mesh, force="mesh").apply_transform(frames[m.frame] @ m.offset)

    return penetration_depth(placed(link_a), placed(link_b))


def _contact_links(reason: str) -> tuple[str, str] | None:
    """The two bodies of a ``self contact a/b`` reason, or None."""
    for part in reason.split(";"):
        words = part.split()
        if len(words) >= 3 and words[0] == "self" and words[1] == "contact" and "/" in words[2]:
            a, b = words[2].split("/", 1)
            return a, b
    return None


def investigate(folder: Path, robot_name: str, *, samples: int, slice_vars, n: int,
                grid_points: int, seed: int, progress: bool = True) -> dict:
    """All four measurements for ``robot_name``'s record in a collision-aware results folder."""
    from optdesign.optimize.exact_judge import ExactJudge
    from optdesign.results_format import read_json
    from optdesign.robots import Robot
    from optdesign.study.config import load_study
    from optdesign.study.problem import design_problem
    from optdesign.study.run import Progress

    if not (folder / "study.toml").exists():
        raise InputError(f"{folder}: no study.toml (not a results folder of optdesign run)")
    study = load_study(folder / "study.toml", recorded=True)
    if study.clearance is None:
        raise InputError(f"{folder}: the study has no [clearance] requirement")
    if robot_name not in study.robots:
        raise InputError(f"{folder}: the study has no robot {robot_name!r} "
                         f"(it has {', '.join(study.robots)})")
    rec_path = folder / f"{robot_name}.json"
    if not rec_path.exists():
        raise InputError(f"{rec_path}: no record of {robot_name} (run the study first)")
    rec = read_json(rec_path)
    pb = design_problem(study, robot_name)
    variables = list(pb.variables)
    for v in slice_vars:
        if v not in variables:
            raise InputError(f"--slice: {v!r} is not a design variable of {robot_name} "
                             f"({', '.join(variables)})")
    a, b = (variables.index(v) for v in slice_vars)
    if a == b:
        raise InputError("--slice needs two different design variables")
    c = study.clearance
    requirement = {"arm": c.min_clearance, "bracket": c.bracket_clearance,
                   "obstacles": tuple(c.obstacles)}
    x0 = np.array([rec["design"][v] for v in variables], dtype=float)
    t0 = time.perf_counter()
    judge = ExactJudge(pb, requirement, study.exact)
    full = judge(x0)
    names = list(pb.points.names)
    failing = [names[i] for i in np.flatnonzero(~full.evaluation.feasible)]

    bar = Progress(f"[{robot_name}] scan", samples, enabled=progress)
    scan = global_scan(point_judges(pb, requirement, study.exact), pb.lower, pb.upper,
                       samples, seed, progress=bar.step)
    t_scan = time.perf_counter() - t0

    A = np.linspace(pb.lower[a], pb.upper[a], n)
    B = np.linspace(pb.lower[b], pb.upper[b], n)
    bar = Progress(f"[{robot_name}] slice", n * n, enabled=progress)
    sl = slice_map(judge, names, x0, a, b, A, B, progress=bar.step)
    sl.update({"variables": [variables[a], variables[b]], "A": A.tolist(), "B": B.tolist()})

    finer = finer_candidates(pb, requirement, study.exact, x0, failing, grid_points)
    p_s, design = pb.split(x0)
    robot = Robot(pb.spec, design)
    for name, f in finer.items():
        pair = _contact_links(f["reason"])
        f["depth"] = (link_pair_depth(robot, np.array(f["nearest"]), *pair)
                      if pair and f["nearest"] is not None else None)
        f["pair"] = list(pair) if pair else None
    return {"robot": robot_name, "study": study.name, "variables": variables,
            "lower": pb.lower.tolist(), "upper": pb.upper.tolist(), "design": x0.tolist(),
            "passes_at_design": int(full.evaluation.feasible.sum()), "of": len(names),
            "failing": {nm: full.reason[names.index(nm)] for nm in failing},
            "grid_points_study": int(study.exact.grid_points), "grid_points": grid_points,
            "scan": scan, "slice": sl, "finer": finer,
            "wall_time": {"scan": t_scan, "total": time.perf_counter() - t0}}


def write_infeasibility(folder: Path, result: dict, command: str) -> list[Path]:
    """``infeasibility.json`` (one entry per robot, merged), ``.md`` and the slice figure."""
    from optdesign.results_format.files import write_json

    path = folder / "infeasibility.json"
    data = {}
    if path.exists():
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            data = {}
    result = dict(result, command=command)
    data[result["robot"]] = result
    write_json(path, data)
    fig = folder / f"infeasibility_{result['robot']}.png"
    _slice_figure(result, fig)
    md = folder / "infeasibility.md"
    md.write_text(_report(data))
    return [path, md, fig]


def _slice_figure(r: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sl = r["slice"]
    P = np.array(sl["passed"])
    A, B = np.array(sl["A"]), np.array(sl["B"])
    va, vb = sl["variables"]
    ia, ib = r["variables"].index(va), r["variables"].index(vb)
    fig, ax = plt.subplots(figsize=(8.0, 6.4), dpi=120)
    im = ax.pcolormesh(A, B, P.T, shading="nearest", cmap="viridis", vmin=0, vmax=r["of"])
    fig.colorbar(im, ax=ax, label=f"points passing the exact check (of {r['of']})")
    mark = {"reach": "x", "kappa": "+", "patient": "v", "self": "o", "clearance": "s"}
    seen = set()
    for i, va_ in enumerate(A):
        for k, vb_ in enumerate(B):
            kinds = sl["kinds"][i][k]
            if not kinds:
                ax.plot(va_, vb_, "*", color="white", ms=12)
                continue
            main = max(kinds, key=kinds.get)
            ax.plot(va_, vb_, mark[main], color="white", ms=5, mfc="none",
                    label=None if main in seen else f"most failures: {main}")
            seen.add(main)
    ax.plot(r["design"][ia], r["design"][ib], "*", color="red", ms=16,
            label=f"best design found ({r['passes_at_design']}/{r['of']})")
    ax.set_xlabel(f"{va} [m]")
    ax.set_ylabel(f"{vb} [m]")
    ax.set_title(f"{r['robot']}: points passing on a slice through the best design\n"
                 "(other variables held; every point judged on the meshes)")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.6)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _report(data: dict) -> str:
    L = ["# Is there a design that meets the exact check?", "",
         "Where the collision-aware study finds no design whose every target passes the exact "
         "check, the measurements below look for one beyond its local search and measure how "
         "far the best design is from passing (`optdesign/study/infeasibility.py`). Sampling "
         "cannot prove that no design exists; it shows how small a feasible region would "
         "have to be to be missed, and which requirements conflict.", ""]
    for robot, r in data.items():
        sc, sl = r["scan"], r["slice"]
        names = dict(zip(r["variables"], r["design"]))
        L += [f"## {robot}", "", f"Produced by `{r['command']}` "
              f"({r['wall_time']['total']:.0f} s).", "",
              "Best design found by the study (m): "
              + ", ".join(f"{k} {v:.3f}" for k, v in names.items())
              + f" — {r['passes_at_design']} of {r['of']} points pass; failing: "
              + ("; ".join(f"{p} ({why})" for p, why in r["failing"].items()) or "none") + ".",
              ""]
        on = [v for v, x, lo, hi in zip(r["variables"], r["design"], r["lower"], r["upper"])
              if min(x - lo, hi - x) <= 0.01 * (hi - lo)]
        if on:
            L += [f"It lies on the bounds of {', '.join(on)} (within 1 % of the range).", ""]
        L += [f"**Global scan.** {sc['samples']} scrambled-Sobol designs over the whole box "
              f"(seed {sc['seed']}), each judged point by point until its first failing point: "
              f"**{sc['all_pass']} pass every point**. First failing point: "
              + ", ".join(f"{p} {c}" for p, c in sc["first_failure"].items())
              + ". Most points passed before the first failure: "
              + ", ".join(f"{p} ({', '.join(f'{v:.3f}' for v in x)})" for p, x in sc["best"][:3])
              + ".", ""]
        P = np.array(sl["passed"])
        va, vb = sl["variables"]
        kinds: dict[str, int] = {}
        for row in sl["kinds"]:
            for cell in row:
                for k, c in cell.items():
                    kinds[k] = kinds.get(k, 0) + c
        L += [f"**Slice** over {va} × {vb} ({P.shape[0]} × {P.shape[1]} designs through the "
              f"best design, the other variables held; `infeasibility_{robot}.png`): at most "
              f"{P.max()} of {r['of']} points pass, all {r['of']} in {(P == r['of']).sum()} "
              "cells. Failures over the slice by class: "
              + ", ".join(f"{k} {c}" for k, c in sorted(kinds.items(), key=lambda t: -t[1]))
              + " (reach: no IK; kappa: no κ-feasible candidate; patient: a body in the "
              "chest or table; self: two non-adjacent bodies in contact; clearance: closer "
              "than required).", ""]
        for p, f in r["finer"].items():
            depth = ("" if f["depth"] is None else
                     f"; the nearest candidate's {f['pair'][0]} and {f['pair'][1]} "
                     f"interpenetrate by **{f['depth'] * 1e3:.1f} mm** (deepest vertex of one "
                     "mesh inside the other)")
            L += [f"**{p} on a finer grid.** With {r['grid_points']} values of the redundant "
                  f"joint (the study: {r['grid_points_study']}) and every κ-feasible candidate "
                  f"checked: {f['checked']} checked, "
                  + ("one passes" if f["passed"] else "none passes")
                  + f" (nearest: {f['reason']}){depth}.", ""]
    return "\n".join(L)
