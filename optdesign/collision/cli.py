"""``optdesign collide RESULTS_DIR``: verify every robot record of a results folder.

Reads ``RESULTS_DIR/<robot>.json`` (see :mod:`.inputs` for exactly what), runs
:func:`~optdesign.collision.verify.verify_design` on each and writes
``collisions.md``, ``collisions.json`` and ``collision_<robot>.png`` (the tightest pose)
into the folder (or ``--out``). :func:`verify_results` is the same without the parser, for
``optdesign run``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace
from pathlib import Path

from optdesign.cli import command
from optdesign.collision.checks import CLEARANCE_ABS_TOL, CLEARANCE_REL_TOL
from optdesign.collision.inputs import find_records, read_record
from optdesign.collision.report import CATEGORY_TITLES, CollisionReport, robot_markdown
from optdesign.collision.settings import LINK_SHAPES, CheckSettings
from optdesign.errors import InputError


def _method_notes(settings: CheckSettings, lift: float | None) -> list[str]:
    s = settings
    lift_txt = (f"a lifted path (the probe backs off {lift * 1e3:.0f} mm along −z_p, travels "
                "above the skin following the chest surface, and comes down; tracked by damped "
                "least squares, joint-interpolated where the tracker arrives in another IK "
                "branch)" if lift is not None else "no lifted path")
    return [
        "How to read this report:",
        "",
        "- Categories: robot–patient = links, bracket, added joint, rail vs the chest; probe "
        f"body–patient = the probe cylinder (r = {s.probe_radius * 1e3:.0f} mm) without its "
        f"contact zone — the last {s.contact_length * 1e3:.0f} mm behind the face at C, which "
        "touches the skin by design — vs the chest; robot–table includes the whole probe; "
        "self = body pairs not adjacent in the chain (and not in structural contact).",
        f"- A probe tilted by φ from the skin normal keeps its checked part off the skin "
        f"only while tan φ < {s.contact_length * 1e3:.0f}/{s.probe_radius * 1e3:.0f} "
        f"(φ < {math.degrees(math.atan2(s.contact_length, s.probe_radius)):.0f}°); paper "
        "001 aims z_p at the heart, so large tilts make the probe body meet the chest.",
        f"- Transitions: every pair of configurations (or the given sequence), each by a joint "
        f"path (≤ {math.degrees(s.joint_step):.2f}° per joint between samples) and by "
        f"{lift_txt}; every sample is checked.",
        "- Clearance = smallest FCL distance in mm; ≤ 0 is contact (the value at the first "
        "contact; negative = penetration depth of the convex shapes). Without contact it is "
        f"the minimum over the samples to within max({CLEARANCE_ABS_TOL * 1e3:.0f} mm, "
        f"{CLEARANCE_REL_TOL:.0%}) plus the motion of one sample step. Non-convex link "
        "meshes (UR5) are checked through convex covers that contain them, and on the "
        "meshes where the covers touch: their contacts "
        "are the meshes' contacts, their clearances are conservative (never above the "
        "meshes' by more than the tolerance, possibly below by up to the covers' margin, "
        "~1–2 cm).",
        f"- Link geometry: example-robot-data collision meshes ({s.link_shapes}: "
        + ("convex slab covers, contacts confirmed on the meshes" if s.link_shapes == "convex"
           else "BVH meshes") + "); primitives where there is no mesh.",
        "",
    ]


def write_reports(out_dir: Path, reports: list[CollisionReport], *, command_line: str,
                  settings: CheckSettings, lift: float | None) -> tuple[Path, Path]:
    """Write ``collisions.md`` and ``collisions.json``.

    Args:
        out_dir: Folder to write into.
        reports: One report per robot.
        command_line: The command that produced them (quoted in the markdown).
        settings: Settings used.
        lift: Lift height used [m] (None: no lifted paths).

    Returns:
        The two paths.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = ["# Collision verification", "",
             f"Produced by `{command_line}`.", "",
             "| robot | verdict | config. robot/probe/table/self [mm] | joint paths with "
             "robot contact | lifted paths with robot contact | time [s] |",
             "|---|---|---|---|---|---|"]
    for r in reports:
        verdict = ("collision-free" if r.collision_free else
                   "robot collision-free, probe body meets chest" if r.robot_collision_free
                   else "not collision-free")
        cfg = "/".join(_mm(r.min_clearance(c)) for c in CATEGORY_TITLES)
        counts = []
        for kind in ("joint", "lifted"):
            ps = [t for t in r.transitions if t.kind == kind]
            hit = sum(t.in_contact(("patient", "table", "self")) for t in ps)
            counts.append(f"{hit}/{len(ps)}" if ps else "–")
        lines.append(f"| {r.robot} | {verdict} | {cfg} | {counts[0]} | {counts[1]} | "
                     f"{r.elapsed:.1f} |")
    lines += [""] + _method_notes(settings, lift)
    for r in reports:
        lines.append(robot_markdown(r))
    md = out_dir / "collisions.md"
    md.write_text("\n".join(lines))
    js = out_dir / "collisions.json"
    js.write_text(json.dumps({"command": command_line, "robots": [r.to_dict() for r in reports]},
                             indent=1) + "\n")
    return md, js


def _mm(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x * 1e3:.1f}"


def verify_results(results_dir: str | Path, *, lift: float | None = 0.05,
                   sequence=None, settings: CheckSettings | None = None,
                   patient: str | None = None, robots=None, out_dir: str | Path | None = None,
                   plot: bool = True, command_line: str = "optdesign collide",
                   progress=print) -> list[CollisionReport]:
    """Verify every ``<robot>.json`` of a folder and write the reports (module docstring).

    Args:
        results_dir: Folder with the study's records.
        lift: Lift height of the lifted paths [m], or None.
        sequence: Examination sequence (point names), or None for every pair.
        settings: Check settings.
        patient: Patient name or path replacing the records'.
        robots: Robot names to check (default: every record).
        out_dir: Output folder (default ``results_dir``).
        plot: Draw the tightest pose of each robot.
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
        rec = read_record(path, patient=patient)
        if robots and rec.robot not in robots and path.stem not in robots:
            continue
        robot = load_robot(rec.robot, rec.design)
        rec = read_record(path, robot.nq, patient=patient)
        pat = load_patient(rec.patient)
        t0 = time.perf_counter()
        rep = verify_design(robot, pat, rec.p_s, rec.q, rec.names, lift=lift,
                            sequence=sequence, settings=settings, progress=progress)
        progress(f"{robot.name}: verified in {time.perf_counter() - t0:.1f} s — "
                 + ("collision-free" if rep.collision_free else
                    "robot collision-free" if rep.robot_collision_free else "contacts found"))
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


def _args(p: argparse.ArgumentParser) -> None:
    d = CheckSettings()
    p.add_argument("results_dir", help="folder with the study's <robot>.json records")
    p.add_argument("--lift", type=float, default=0.05,
                   help="lift height h of the lifted paths along -z_p [m] (default 0.05)")
    p.add_argument("--no-lifted", action="store_true", help="check joint paths only")
    p.add_argument("--sequence", help="comma-separated point names of an examination "
                   "sequence: check consecutive transitions only (default: every pair)")
    p.add_argument("--contact-length", type=float, default=d.contact_length,
                   help=f"probe contact zone not checked against the chest [m] "
                        f"(default {d.contact_length})")
    p.add_argument("--probe-radius", type=float, default=d.probe_radius,
                   help=f"probe body radius [m] (default {d.probe_radius})")
    p.add_argument("--joint-step-deg", type=float, default=math.degrees(d.joint_step),
                   help="largest joint step between path samples [deg] (default 1)")
    p.add_argument("--link-shapes", choices=LINK_SHAPES, default=d.link_shapes,
                   help="convex slab covers confirmed on the meshes, or BVH meshes only")
    p.add_argument("--workers", type=int, default=d.workers, help="processes (default 2)")
    p.add_argument("--patient", help="patient name or file replacing the records'")
    p.add_argument("--robots", help="comma-separated robot names (default: every record)")
    p.add_argument("--out", help="output folder (default RESULTS_DIR)")
    p.add_argument("--no-plot", action="store_true", help="skip the tightest-pose figures")


@command("collide", "collision verification (FCL) of every configuration and transition "
         "of the robots in RESULTS_DIR")(_args)
def _collide(args) -> int:
    settings = replace(CheckSettings(), contact_length=args.contact_length,
                       probe_radius=args.probe_radius,
                       joint_step=math.radians(args.joint_step_deg),
                       link_shapes=args.link_shapes, workers=args.workers)
    if args.lift is not None and args.lift < 0:
        raise InputError(f"--lift must be >= 0 [m], got {args.lift}")
    seq = [s.strip() for s in args.sequence.split(",") if s.strip()] if args.sequence else None
    robots = [s.strip() for s in args.robots.split(",")] if args.robots else None
    cmd = "optdesign collide " + " ".join(
        [args.results_dir] + [f"--{k.replace('_', '-')} {v}" for k, v in (
            ("lift", None if args.no_lifted else args.lift), ("sequence", args.sequence),
            ("robots", args.robots)) if v is not None])
    verify_results(args.results_dir, lift=None if args.no_lifted else args.lift,
                   sequence=seq, settings=settings, patient=args.patient, robots=robots,
                   out_dir=args.out, plot=not args.no_plot, command_line=cmd)
    return 0
