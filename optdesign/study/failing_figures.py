"""Figures of the points that a design failing the collision-free requirement fails.

For a robot of a collision-aware study whose exact-judge search found no design passing every
point, the stored design is judged again with every κ-feasible closed-form candidate checked
on the meshes (:class:`optdesign.optimize.exact_judge.ExactJudge`, ``checks`` unbounded), and
each failing point's nearest candidate — the one with the smallest requirement shortfall —
is drawn in two zoomed views with the contact pair marked (:func:`optdesign.collision.plot.
plot_pose`): ``failing_<robot>_<point>.png``. This is what the reader should see next to
"no design found": the arm where it comes closest, and what it hits.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from optdesign.results_format import read_json, record_path
from optdesign.study.config import Study
from optdesign.study.records import failing_points


def failing_point_figures(study: Study, folder: str | Path) -> list[dict]:
    """Draw the failing points of every non-buildable robot of ``folder``.

    Returns:
        Per figure ``{"robot", "point", "file", "reason", "pair", "clearance"}``.
    """
    from optdesign.collision import CollisionChecker, build_robot_geometry, build_scene
    from optdesign.collision.plot import plot_pose
    from optdesign.collision.report import ARM_CATEGORIES
    from optdesign.collision.settings import DEFAULT_LIFT
    from optdesign.optimize.exact_judge import EVERY_CANDIDATE, ExactJudge
    from optdesign.robots import Robot
    from optdesign.study.problem import design_problem

    folder = Path(folder)
    cs = study.clearance
    if cs is None or "exact" not in study.methods:
        return []
    requirement = {"arm": cs.min_clearance, "bracket": cs.bracket_clearance,
                   "obstacles": tuple(cs.obstacles)}
    out = []
    for name in study.robots:
        path = record_path(folder, name)
        if not path.exists():
            continue
        rec = read_json(path)
        exact = rec.get("exact")
        if not exact or exact.get("all_free") or rec.get("method") != "exact":
            continue
        problem = design_problem(study, name)
        x = problem.vector(rec["design"])
        judge = ExactJudge(problem, requirement, replace(study.exact, checks=EVERY_CANDIDATE))
        j = judge((x, DEFAULT_LIFT))
        p_s, design = problem.split(x)
        robot = Robot(problem.spec, design)
        checker = CollisionChecker(build_robot_geometry(robot), build_scene(problem.patient,
                                                                            p_s))
        # the record's final choice (on the fine candidate set) may pass points that the
        # judge's own grid fails: only the points the record fails are drawn
        failing = set(failing_points(rec))
        for i in np.flatnonzero(~j.evaluation.feasible):
            if problem.points.names[i] not in failing:
                continue
            q = j.nearest[i]
            if not np.isfinite(q).all():
                continue  # no candidate to draw (no IK or none κ-feasible)
            groups = checker.check_groups([q[None]])[0]
            hit = next((groups[c].first_contact for c in ARM_CATEGORIES
                        if groups[c].first_contact is not None), None)
            worst = hit or min((groups[c].closest for c in ARM_CATEGORIES
                                if groups[c].closest is not None),
                               key=lambda c: c.clearance)
            point = problem.points.names[i]
            file = folder / f"failing_{name}_{point}.png"
            plot_pose(robot, problem.patient, p_s, q, file,
                      title=f"{name}: {point} at its nearest candidate — {j.reason[i]} "
                            f"({int(j.checked[i])} κ-feasible candidates checked, none passes)",
                      highlight=(worst.body_a, worst.body_b), clearance=worst.clearance)
            out.append({"robot": name, "point": point, "file": file.name,
                        "reason": j.reason[i], "pair": [worst.body_a, worst.body_b],
                        "clearance": float(worst.clearance)})
    return out
