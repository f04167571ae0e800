"""Collision verification of a results folder: every robot record, and the reports.

Reads ``RESULTS_DIR/<robot>.json`` (see :mod:`optdesign.results_format.design_record`), runs
:func:`~optdesign.collision.verify.verify_design` on each and writes ``collisions.md``,
``collisions.json`` and ``collision_<robot>.png`` (the tightest pose) into the folder (or
another): :func:`verify_results`, behind ``optdesign collide`` and ``optdesign run``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from optdesign.collision.checks import CLEARANCE_ABS_TOL, CLEARANCE_REL_TOL
from optdesign.collision.report import (
    ARM_CATEGORIES,
    CollisionReport,
    robot_markdown,
    verdict_line,
)
from optdesign.collision.settings import DEFAULT_LIFT, CheckSettings
from optdesign.errors import InputError
from optdesign.results_format import find_records, read_design_record


def _method_notes(settings: CheckSettings, lift: float) -> list[str]:
    s = settings
    return [
        "How to read this report:",
        "",
        "- Verdict: a robot is collision-free when (1) at every target configuration no "
        "link, the bracket, the added joint or the rail touches the chest, no body (the probe "
        "included) touches the table and no pair of non-adjacent bodies touches (self; the "
        "excluded pairs are listed per robot), and (2) every transition has a contact-free "
        "path with the probe lifted off the skin. Clearance is required from the bracket up: "
        "the probe body meets the skin by the task's geometry (paper 001 aims z_p at the "
        "heart, tilting it up to ~60° from the skin normal, so its edge dips in), so its depth "
        f"in the chest (probe cylinder r = {s.probe_radius * 1e3:.0f} mm, whole length) is "
        "reported per target and on the lifts, not required.",
        f"- Transitions: every pair of targets (or the given sequence). Each is the lift at A "
        f"(C backs off {lift * 1e3:.0f} mm along −z_p, orientation fixed, tracked by damped "
        "least squares; where the arm cannot pull back along its axis, or that lift is in "
        "contact, along the first direction turned from −z_p towards the vertical by 1/3, "
        "2/3 or all of the angle between them that is trackable and free, as noted per "
        "target), a move between the two lifted configurations, and the lift at B "
        "reversed. The move is the straight joint path where it is free; otherwise it is "
        "planned: the lifted configurations of the usable targets form a roadmap whose edges "
        "are the free straight moves; its components are bridged by OMPL RRT-Connect queries "
        f"(closest pairs of lifted configurations first, ≤ 2 per pair of components; range "
        f"{s.plan_range:.2f} rad, joint box ±{s.plan_box:.2f} rad around the ends within the "
        "limits, validity by the same FCL model, paths simplified by OMPL's reduceVertices "
        f"and partialShortcutPath, query k seeded with {s.plan_seed} + k); the planned move "
        "is the shortest route on the roadmap (joint-space length), greedily shortcut, then "
        "densified and checked again. On the move every category is required free, the "
        f"probe's too. A query stops after {s.plan_checks} motion checks or "
        f"{s.plan_time:.1f} s, and no query starts after {s.plan_budget:.0f} s of planning "
        "for a robot: status `timeout`. A transition whose end is unusable (contact at the "
        "target or on its lift, a lift the tracker cannot start, a lifted configuration in "
        "contact — the probe included) is `failed`, with the reason; a lift the tracker "
        "stops early still serves if the probe is off the skin there (\"partial lift\").",
        ("- Joint values: the transitions start and end at the target configurations with "
         "every revolute joint whose range spans a full turn (UR5, UR5+1: ±2π) wrapped into "
         "[−π, π) — the same poses, so the targets' verdicts are unchanged, but no move "
         "has to unwind a whole turn (the stored IK solutions are spread over ±2π). The "
         "tables give the joint values as stored." if s.wrap_full_turns else
         "- Joint values: as stored (no wrapping of full-turn joints)."),
        f"- Sampling: ≤ {math.degrees(s.joint_step):.2f}° per joint between checked samples, "
        "on lifts, straight and planned moves and inside the planner's motion checks.",
        "- Clearance = smallest FCL distance in mm; ≤ 0 is contact (the value at the first "
        "contact; negative = penetration depth of the convex shapes). Without contact it is "
        f"the minimum over the samples to within max({CLEARANCE_ABS_TOL * 1e3:.0f} mm, "
        f"{CLEARANCE_REL_TOL:.0%}) plus the motion of one sample step. Non-convex link "
        "meshes (UR5) are checked through convex covers that contain them, and on the "
        "meshes where the covers touch: their contacts are the meshes' contacts, their "
        "clearances are conservative (never above the meshes' by more than the tolerance, "
        "possibly below by up to the covers' margin, ~1–2 cm).",
        f"- Link geometry: example-robot-data collision meshes ({s.link_shapes}: "
        + ("convex slab covers, contacts confirmed on the meshes" if s.link_shapes == "convex"
           else "BVH meshes") + "); primitives where there is no mesh (bracket, probe, UR5+1 "
        "added joint).",
        "",
    ]


#: What :func:`verify_results` writes into its output folder (``optdesign collide`` replaces
#: them only with ``--force``).
OUTPUTS = ("collisions.md", "collisions.json", "collision_*.png")


def write_reports(out_dir: Path, reports: list[CollisionReport], *, command_line: str,
                  settings: CheckSettings, lift: float) -> tuple[Path, Path]:
    """Write ``collisions.md`` and ``collisions.json``.

    Args:
        out_dir: Folder to write into.
        reports: One report per robot.
        command_line: The command that produced them (quoted in the markdown).
        settings: Settings used.
        lift: Lift height used [m].

    Returns:
        The two paths.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = ["# Collision verification", "",
             f"Produced by `{command_line}`.", "",
             "| robot | verdict | targets free | targets meeting the study's requirement "
             "| robot–patient / table / self at targets [mm] "
             "| probe depth at targets, max [mm] | transitions free: straight + planned | "
             "time-outs | failed | RRT-Connect queries (time-outs) | planning [s] | total [s] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in reports:
        c = r.counts()
        free_cfg = sum(x.categories is not None and not x.in_contact(ARM_CATEGORIES)
                       for x in r.configurations)
        cfg = " / ".join(_mm(r.min_clearance(k)) for k in ARM_CATEGORIES)
        depth = max((x.probe_depth for x in r.configurations if x.probe_depth is not None),
                    default=math.nan)
        lines.append(
            f"| {r.robot} | {'collision-free' if r.collision_free else 'not collision-free'} | "
            f"{free_cfg}/{len(r.configurations)} | "
            + (f"{r.meeting_requirement()}/{len(r.configurations)}" if r.requirement else "–")
            + f" | {cfg} | {_mm(depth)} | "
            f"{c['straight'] + c['planned']}/{c['total']}: {c['straight']} + {c['planned']} | "
            f"{c['timeout']} | {c['failed']} | {c['queries']} ({c['query_timeouts']}) | "
            f"{r.plan_time:.1f} | {r.elapsed:.1f} |")
    lines += [""] + _method_notes(settings, lift)
    for r in reports:
        lines.append(robot_markdown(r))
    md = out_dir / "collisions.md"
    md.write_text("\n".join(lines))
    js = out_dir / "collisions.json"
    js.write_text(json.dumps({"command": command_line, "robots": [r.to_dict() for r in reports]},
                             indent=1) + "\n")
    return md, js


def study_requirement(results_dir: Path) -> dict | None:
    """The ``[clearance]`` requirement of ``RESULTS_DIR/study.toml``, or None.

    Read with ``tomllib`` (only ``min_clearance``, ``bracket_clearance``, ``obstacles``,
    ``bracket_free_length``); a missing or unreadable file or table gives None.
    """
    import tomllib

    path = Path(results_dir) / "study.toml"
    try:
        t = tomllib.loads(path.read_text()).get("clearance")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    if not isinstance(t, dict) or not isinstance(t.get("min_clearance"), (int, float)):
        return None
    obstacles = t.get("obstacles", ["chest", "table"])
    return {"arm": float(t["min_clearance"]), "bracket": float(t.get("bracket_clearance", 0.0)),
            "obstacles": [str(o) for o in obstacles] if isinstance(obstacles, list)
            else ["chest", "table"],
            "bracket_free_length": float(t.get("bracket_free_length", 0.0)),
            # the folder's name, not its path: the run writes into ``<out>.partial`` first
            "source": f"{Path(results_dir).name.removesuffix('.partial')}/study.toml"}


def _mm(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x * 1e3:.1f}"


def verify_results(results_dir: str | Path, *, lift: float = DEFAULT_LIFT,
                   sequence=None, settings: CheckSettings | None = None,
                   patient: str | None = None, robots=None, out_dir: str | Path | None = None,
                   plot: bool = True, plan: bool = True,
                   command_line: str = "optdesign collide",
                   progress=print) -> list[CollisionReport]:
    """Verify every ``<robot>.json`` of a folder and write the reports (module docstring).

    Args:
        results_dir: Folder with the study's records.
        lift: Lift height of the transitions [m].
        sequence: Examination sequence (point names), or None for every pair.
        settings: Check settings.
        patient: Patient name or path replacing the records'.
        robots: Robot names to check (default: every record).
        out_dir: Output folder (default ``results_dir``).
        plot: Draw the tightest target of each robot.
        plan: Plan the moves whose straight path is in contact.
        command_line: Quoted in ``collisions.md``.
        progress: Called with progress lines.

    Raises:
        InputError: No usable record, or a malformed one.
    """
    from optdesign.collision.plot import plot_tightest
    from optdesign.collision.verify import verify_design
    from optdesign.patient import load_patient
    from optdesign.robots import load_robot

    settings = settings or CheckSettings()
    results_dir = Path(results_dir)
    out_dir = Path(out_dir) if out_dir is not None else results_dir
    paths, skipped = find_records(results_dir)
    for p in skipped:
        progress(f"skipped {p.name}: not a robot record (no 'robot' and 'points')")
    reports = []
    for path in paths:
        rec = read_design_record(path, patient=patient)
        if robots and rec.robot not in robots and path.stem not in robots:
            continue
        robot = load_robot(rec.chain, rec.design)
        rec = read_design_record(path, robot.nq, patient=patient)
        pat = load_patient(rec.patient)
        t0 = time.perf_counter()
        rep = verify_design(robot, pat, rec.p_s, rec.q, rec.names, lift=lift,
                            sequence=sequence, settings=settings, plan=plan,
                            requirement=study_requirement(results_dir), progress=progress)
        progress(f"{robot.name}: verified in {time.perf_counter() - t0:.1f} s — "
                  + verdict_line(rep).replace("**", ""))
        reports.append(rep)
        if plot:
            fig = plot_tightest(rep, robot, pat, out_dir / f"collision_{path.stem}.png",
                                settings)
            if fig is not None:
                progress(f"wrote {fig}")
    if not reports:
        raise InputError(f"{results_dir}: no robot record to verify"
                         + (f" among {robots}" if robots else ""))
    md, js = write_reports(out_dir, reports, command_line=command_line, settings=settings,
                           lift=lift)
    progress(f"wrote {md} and {js}")
    return reports
