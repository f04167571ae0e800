"""The relaxation step of a study: the diagnosis of a robot with no buildable design.

A study with the collision-free requirement whose search (the exact stage) ends, for a
robot, on a design that fails a target gets, for that robot, the smallest relaxation of
the design box that admits a buildable design (:func:`optdesign.optimize.relaxation.relax`):
each bound the best design lies against moved outwards alone, in steps, then pairs. The
step writes into the results folder

* ``relaxation.json`` and ``relaxation.md``: per robot, the bounds tried, every search made
  (bounds moved, designs judged, points passed), and the verdict ("with x_s ≥ 0.25 m
  instead of 0.35 m: buildable, M = …", or that no relaxation within the steps allowed was
  found);
* ``relaxed/``: a results folder of its own holding each relaxed design as a study record
  (``<robot>.json``, made like any other, with the relaxed bounds), the relaxed study
  (``study.toml``: the study with its bounds moved) and the collision verification of the
  design (``collisions.md``), so that ``optdesign check``, ``collide``, ``export`` and
  ``view`` work on it as on any results folder.

``optdesign run`` makes this step after the collision step; ``optdesign relax RESULTS_DIR``
makes it on a finished results folder.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from optdesign.errors import InputError
from optdesign.study.config import Study

#: The files and the folder the step writes into a results folder.
JSON_FILE, MD_FILE, FOLDER = "relaxation.json", "relaxation.md", "relaxed"


def applies(study: Study) -> bool:
    """Whether the study's robots get the diagnosis (clearance, exact judge, steps > 0)."""
    return (study.clearance is not None and "exact" in study.methods
            and study.relaxation.max_steps > 0)


def requirement_of(study: Study) -> dict:
    """The exact judge's requirement of the study's ``[clearance]``."""
    c = study.clearance
    return {"arm": c.min_clearance, "bracket": c.bracket_clearance,
            "obstacles": tuple(c.obstacles)}


def relaxed_study(study: Study, robot: str, lower: np.ndarray, upper: np.ndarray) -> Study:
    """The study of one robot with the bounds of its design variables set to (lower, upper).

    Its ``raw`` (written as the relaxed folder's ``study.toml``) holds the moved bounds in
    the units of the study file (``*_deg``: degrees), its name is ``<study>_relaxed_<robot>``.
    """
    from optdesign.study.problem import design_problem

    names = design_problem(study, robot).variables
    bounds = dict(study.bounds)
    raw = dict(study.raw)
    raw_bounds = dict(raw.get("bounds", {}))
    for n, lo, hi in zip(names, lower, upper):
        bounds[n] = (float(lo), float(hi))
        if f"{n}_deg" in raw_bounds:
            raw_bounds[f"{n}_deg"] = [math.degrees(float(lo)), math.degrees(float(hi))]
        else:
            raw_bounds[n] = [float(lo), float(hi)]
    name = f"{study.name}_relaxed_{robot}"
    raw.update(bounds=raw_bounds, name=name, robots=[robot],
               description=f"{study.name} with the design box of {robot} relaxed to admit a "
                           "buildable design (optdesign.study.relaxation)")
    raw.pop("base", None)
    return replace(study, name=name, robots=(robot,), bounds=bounds, raw=raw,
                   description=raw["description"], bases=())


def study_file_text(study: Study) -> str:
    """The relaxed folder's ``study.toml``: every key of the relaxed study written out."""
    import tomli_w

    return (f"# The study {study.name}: {study.description}.\n# Every key written out; run "
            "it with optdesign run on this file to search the relaxed box in full.\n"
            + tomli_w.dumps(dict(study.raw)))


def relax_robot(study: Study, robot: str, record: dict, executor, progress=None):
    """:func:`~optdesign.optimize.relaxation.relax` from a robot's record (it fails a point)."""
    from optdesign.collision.settings import DEFAULT_LIFT
    from optdesign.optimize.relaxation import relax
    from optdesign.study.problem import design_problem
    from optdesign.study.solvers import robot_index

    problem = design_problem(study, robot)
    lower, upper = study.bounds_of(robot)
    x = problem.vector({k: float(record["design"][k]) for k in problem.variables})
    seed = study.seed + 1000 * robot_index(study, robot) + 29
    kept = sorted(record.get("nested", {}).get("minima", []), key=lambda m: m["M"])
    minima = [m["x"] for m in kept if not np.allclose(m["x"], x)]  # best first
    runs = []
    for k in range(study.relaxation.seeds):
        r = relax((problem, requirement_of(study), study.exact), x, problem.variables,
                  lower, upper, study.relaxation, seed + RUN_SEED_STRIDE * k, DEFAULT_LIFT,
                  executor, progress=progress, open_starts=minima)
        runs.append((seed + RUN_SEED_STRIDE * k, r))
    best = min(runs, key=lambda sr: relaxation_rank(sr[1]))[1]
    best.runs = [(s, r.moves, None if r.best is None else float(r.best.evaluation.M),
                  r.evaluations) for s, r in runs]
    return best


#: Seeds of consecutive runs of the relaxation lie this far apart: a run's CMA-ES searches
#: use consecutive seeds from its own (a few hundred at most), so no two runs share one.
RUN_SEED_STRIDE = 100_003


def relaxation_rank(r) -> tuple:
    """Order of relaxations, best first: found, fewest steps in all, then the lowest M."""
    if r.moves is None:
        return (1, 0, 0.0)
    return (0, sum(k for _, k in r.moves), float(r.best.evaluation.M))


def relaxed_record(study: Study, robot: str, relaxation) -> dict:
    """The study record of the relaxed design, made like any other (:func:`robot_record`).

    The relaxed box was searched from the buildable design only (no nested MultiStart, no
    other stage): the record's ``nested`` says so (0 starts) and its ``stages`` holds the
    relaxation's one report.
    """
    from optdesign.optimize.multistart import Minimum
    from optdesign.study.evaluator import NestedEvaluator
    from optdesign.study.records import robot_record
    from optdesign.study.run import (
        RobotOutcome,
        _finite_rows,
        certify_design,
        evaluate_published,
    )
    from optdesign.study.stages import StageReport

    ev = NestedEvaluator(study, robot)
    final = relaxation.best.evaluation
    grid = NestedEvaluator(study, robot, points="grid48").evaluate(
        final.x, extra_seeds=_finite_rows(final.q))
    search = relaxation.search
    report = StageReport("relaxation", None, float(final.M), relaxation.evaluations, None,
                         float(search.finest.wall_time if search.finest else 0.0),
                         {"moves": moves_record(relaxation.moves)})
    outcome = RobotOutcome(robot, ev, [], [Minimum(final.x, float(final.M))], [],
                           "relaxation", final, grid, certify_design(ev, final),
                           evaluate_published(study, ev, robot), {}, None, search, [report])
    rec = robot_record(study, outcome)
    rec["nested"] = {**rec["nested"], "best_M": None, "best_design": None, "minima": [],
                     "distinct_minima": 0, "feasible_minima": 0}
    return rec


def moves_record(moves) -> list[dict]:
    """``[{"bound": "x_s ≥", "variable", "side", "steps"}, …]`` of a relaxation's moves."""
    return [{"bound": b.label, "variable": b.name, "side": "upper" if b.upper else "lower",
             "steps": int(k)} for b, k in (moves or ())]


def _value(name: str, v: float) -> str:
    from optdesign.optimize.relaxation import ANGLES

    return f"{math.degrees(v):.1f}°" if name in ANGLES else f"{v:.3f} m"


def verdict(robot: str, relaxation) -> str:
    """One sentence: the relaxation found and its M, or that none was found."""
    r = relaxation
    if r.moves is None:
        tried = ", ".join(b.label for b in r.tried) or "none within one step of the design"
        return (f"{robot}: no relaxation found within {r.settings.max_steps} steps of any "
                f"bound tried ({tried}, alone and in pairs; {r.evaluations} designs judged)")
    if not r.moves:
        return (f"{robot}: a buildable design lies within the bounds after all (M = "
                f"{r.best.evaluation.M * 1e4:.4f}e-4), found by the relaxation's search")
    parts = []
    for b, k in r.moves:
        i = b.index
        new = r.relaxed_upper[i] if b.upper else r.relaxed_lower[i]
        old = r.upper[i] if b.upper else r.lower[i]
        parts.append(f"{b.label} {_value(b.name, new)} instead of {_value(b.name, old)} "
                     f"({k} step{'s' if k != 1 else ''})")
    return (f"{robot}: with {' and '.join(parts)}: buildable, M = "
            f"{r.best.evaluation.M * 1e4:.4f}e-4")


def relaxation_record(robot: str, relaxation, names, point_names) -> dict:
    """The JSON form of one robot's relaxation (``relaxation.json``)."""
    from optdesign.results_format import json_float, json_list

    r = relaxation
    return {
        "robot": robot, "verdict": verdict(robot, r),
        "buildable": r.moves is not None,
        "moves": None if r.moves is None else moves_record(r.moves),
        "settings": {**vars(r.settings), "sigmas": list(r.settings.sigmas)},
        "step": json_list(r.step), "variables": list(names),
        "bounds": {n: [float(lo), float(hi)] for n, lo, hi in zip(names, r.lower, r.upper)},
        "relaxed_bounds": None if r.relaxed_lower is None else {
            n: [float(lo), float(hi)] for n, lo, hi in zip(names, r.relaxed_lower,
                                                           r.relaxed_upper)},
        "tried": [b.label for b in r.tried],
        "attempts": [_attempt_record(a, names, point_names) for a in r.attempts],
        "open_box": None if r.open_box is None else _attempt_record(r.open_box, names,
                                                                    point_names),
        "evaluations": r.evaluations,
        "runs": [{"seed": int(seed), "moves": None if moves is None else moves_record(moves),
                  "M": None if M is None else json_float(M), "evaluations": int(n)}
                 for seed, moves, M, n in (r.runs or [])],
        "M": None if r.best is None else json_float(r.best.evaluation.M),
        "design": None if r.best is None else dict(zip(names,
                                                       json_list(r.best.evaluation.x))),
        "record": None if r.moves is None else f"{FOLDER}/{robot}.json",
    }


def _attempt_record(a, names, point_names) -> dict:
    """The JSON form of one search of a relaxed box."""
    from optdesign.results_format import json_float, json_list

    return {"moves": moves_record(a.moves), "evaluations": a.evaluations,
            "best_M": json_float(a.best.evaluation.M),
            "points_passed": int(a.best.evaluation.feasible.sum()),
            "buildable": a.buildable,
            "design": dict(zip(names, json_list(a.best.evaluation.x))),
            "failing": {n: why for n, why in zip(point_names, a.best.reason) if why}}


def markdown(records: dict[str, dict], command_line: str) -> str:
    """``relaxation.md``: the verdict per robot and every search made."""
    lines = ["# Relaxation of the design box", "",
             f"Produced by `{command_line}`. For each robot whose best design fails a target "
             "of the exact check, the smallest relaxation of the design box that admits a "
             "buildable design (`optdesign.optimize.relaxation`): each bound the best design "
             "lies within one step of moved outwards alone, then in pairs, a buildable design "
             "searched for by the exact judge (lift off the skin included); the design of "
             "lowest M is then searched for in the relaxed box. The relaxed designs are study "
             f"records in `{FOLDER}/` (check them with `optdesign check {FOLDER}`, their "
             f"collision verification is `{FOLDER}/collisions.md`). A search cannot prove "
             "that a smaller relaxation admits no buildable design: every search made is "
             "listed.", ""]
    if not records:
        lines += ["Every robot's design passes every target: no relaxation needed.", ""]
    for robot, rec in records.items():
        lines += [f"## {robot}", "", f"**{rec['verdict']}.**", "",
                  f"Bounds tried: {', '.join(rec['tried']) or 'none'}; designs judged "
                  f"{rec['evaluations']}.", "",
                  "| bounds moved | designs judged | points passed | best M | buildable |",
                  "|---|---|---|---|---|"]
        box = rec.get("open_box")
        rows = [(", ".join(f"{m['bound']} by {m['steps']}" for m in a["moves"]), a)
                for a in rec["attempts"]]
        if box is not None:
            steps = box["moves"][0]["steps"]
            rows.insert(0, (f"every bound by {steps} (the open box: a start for the others)",
                            box))
        for moved, a in rows:
            M = a["best_M"]
            lines.append(f"| {moved} | {a['evaluations']} | {a['points_passed']} | "
                         f"{'–' if M is None else f'{M:.4g}'} | "
                         f"{'yes' if a['buildable'] else 'no'} |")
        lines.append("")
        runs = rec.get("runs") or []
        if len(runs) > 1:
            lines += ["Runs of the whole relaxation, each with its own seed (the table "
                      "above is the kept run's searches; whether a search reaches a buildable "
                      "design depends on its seed):", "",
                      "| seed | relaxation found | M | designs judged |", "|---|---|---|---|"]
            for run in runs:
                moved = ("none" if run["moves"] is None else
                         ", ".join(f"{m['bound']} by {m['steps']}" for m in run["moves"])
                         or "none needed")
                M = run["M"]
                lines.append(f"| {run['seed']} | {moved} | "
                             f"{'–' if M is None else f'{M * 1e4:.4f}e-4'} | "
                             f"{run['evaluations']} |")
            lines.append("")
        if rec["relaxed_bounds"] is not None:
            d = ", ".join(f"{k} = {v:.4f}" for k, v in rec["design"].items())
            lines += [f"Relaxed design ({rec['record']}): {d} (m, rad).", ""]
    return "\n".join(lines)


def relax_results(folder: Path, study: Study, records: dict[str, dict], *, executor,
                  command_line: str, collisions: bool = True, progress: bool = True,
                  log: Callable[[str], None] = print,
                  relaxed_dir: Path | None = None) -> dict[str, dict]:
    """Make the relaxation step in a results folder being written (module docstring).

    Args:
        folder: The results folder (the tool's own, or its scratch copy).
        study: Its study.
        records: Its robot records by robot name.
        executor: Where the judgements run.
        command_line: Quoted in the files written.
        collisions: Verify the relaxed designs' transitions (``relaxed/collisions.md``).
        progress: Show progress bars on stderr.
        log: Where to report each verdict.
        relaxed_dir: Where the relaxed results folder is written (default
            ``folder/relaxed``; a sibling of it, for a folder moved in place afterwards).

    Returns:
        The ``relaxation.json`` entry of each robot relaxed.
    """
    from optdesign.results_format import write_json
    from optdesign.results_format.provenance import FILE, provenance
    from optdesign.study.problem import design_problem
    from optdesign.study.records import failing_points
    from optdesign.study.solvers import Progress

    if not applies(study):
        raise InputError(f"{folder}: the study has no relaxation step (it needs [clearance], "
                         "the exact stage and [relaxation] max_steps > 0)")
    out: dict[str, dict] = {}
    relaxed = Path(relaxed_dir) if relaxed_dir is not None else Path(folder) / FOLDER
    for robot, rec in records.items():
        if not failing_points(rec):
            continue
        s = study.relaxation
        bar = Progress(f"[{robot}] relaxation", len(s.sigmas) * s.evaluations
                       * (s.max_steps + 1) * s.bounds_tried * s.seeds, enabled=progress)
        try:
            r = relax_robot(study, robot, rec, executor, progress=bar.step)
        except InputError as exc:  # a chain without a closed form: no candidates to judge
            bar.step_to_end()
            log(f"[{robot}] relaxation skipped: {exc}")
            continue
        bar.total = bar.done
        bar.step_to_end()
        problem = design_problem(study, robot)
        out[robot] = relaxation_record(robot, r, problem.variables, problem.points.names)
        log(f"[{robot}] {out[robot]['verdict']}")
        if r.moves is None:
            continue
        sub = relaxed_study(study, robot, r.relaxed_lower, r.relaxed_upper)
        relaxed.mkdir(parents=True, exist_ok=True)
        text = study_file_text(sub)
        write_json(relaxed / FILE, provenance(text, seed=sub.seed, command=command_line))
        (relaxed / "study.toml").write_text(text, encoding="utf-8")
        r_rec = relaxed_record(sub, robot, r)
        for key in ("robot_file", "patient_file"):  # the copies lie one folder up
            if key in rec:
                r_rec[key] = f"../{rec[key]}"
        write_json(relaxed / f"{robot}.json", r_rec)
    write_json(Path(folder) / JSON_FILE, {"command": command_line, "robots": out})
    (Path(folder) / MD_FILE).write_text(markdown(out, command_line), encoding="utf-8")
    if collisions and relaxed.is_dir():
        from optdesign.collision.results import verify_results

        verify_results(relaxed, command_line=f"{command_line} (collision step of {FOLDER}/)")
    return out


def relax_folder(folder: Path, *, executor, robots=None, seeds: int | None = None,
                 force: bool = False,
                 collisions: bool = True, progress: bool = True, command_line: str,
                 log: Callable[[str], None] = print) -> dict[str, dict]:
    """``optdesign relax``: the relaxation step on a finished results folder.

    The folder must be the tool's own results of a study with the step (:func:`applies`);
    the files the step writes are replaced only with ``force``, and ``relaxed/`` only when
    the tool wrote it. ``relaxed/`` is written beside it first and moved in at the end.
    ``seeds`` replaces the study's ``[relaxation] seeds`` (the record's ``settings`` and
    ``runs`` say how many runs were made).

    Raises:
        InputError: Not a results folder, or a robot named that the study does not have.
        OutputError: The files are there and ``force`` was not given, or ``relaxed/`` holds
            files the tool did not write.
    """
    import shutil

    from optdesign.results_format import read_json
    from optdesign.results_format.output import (
        check_output,
        claim_output,
        replace_folder,
        scratch_folder,
    )
    from optdesign.study.config import load_study

    folder = Path(folder)
    if not (folder / "study.toml").is_file():
        raise InputError(f"{folder}: no study.toml (not a results folder of optdesign run)")
    study = load_study(folder / "study.toml", recorded=True)
    if seeds is not None:  # more runs of the step than the study ran: its record says so
        from dataclasses import replace as _replace

        study = _replace(study, relaxation=_replace(study.relaxation, seeds=int(seeds)))
    unknown = [r for r in robots or () if r not in study.robots]
    if unknown:
        raise InputError(f"--robots: {unknown[0]!r} is not a robot of the study "
                         f"({', '.join(study.robots)})")
    records = {r: read_json(folder / f"{r}.json") for r in (robots or study.robots)
               if (folder / f"{r}.json").is_file()}
    with claim_output(folder, force=force, whole=False,
                      outputs=(JSON_FILE, MD_FILE, FOLDER)):
        if (folder / FOLDER).exists():  # refused before any search, not after it
            check_output(folder / FOLDER, force=force)
        scratch = scratch_folder(folder / FOLDER)
        if scratch.exists():
            check_output(scratch, force=True)
            shutil.rmtree(scratch)
        out = relax_results(folder, study, records, executor=executor,
                            command_line=command_line, collisions=collisions,
                            progress=progress, log=log, relaxed_dir=scratch)
        if scratch.is_dir():
            replace_folder(scratch, folder / FOLDER)
        elif (folder / FOLDER).exists():  # no relaxed design now: the old one goes
            shutil.rmtree(check_output(folder / FOLDER, force=True))
    return out
