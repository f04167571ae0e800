"""Study commands: ``run``, ``evaluate``, ``check``, ``compare``, ``sensitivity``, ``clearance``."""

from __future__ import annotations

import argparse
import math
import sys
from contextlib import contextmanager
from pathlib import Path

from optdesign.cli.arguments import (
    Command,
    add_results_dir,
    add_robots,
    add_workers,
    float_in,
    int_in,
    positive_int,
)
from optdesign.errors import InputError
from optdesign.study.budget import PRESETS
from optdesign.study.sensitivity import DEFAULT_KAPPAS


def _run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("study", help="study name in studies/ or a TOML path")
    p.add_argument("--out", metavar="RESULTS_DIR",
                   help="results folder (default: the study's `output`)")
    add_workers(p)
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the local solves on a Dask cluster: a scheduler address "
                        "(tcp://host:8786) or 'local' for a LocalCluster of --workers "
                        "processes (the results do not depend on it)")
    p.add_argument("--budget", choices=PRESETS,
                   help="search budget: quick (a first look, about 2 min per robot on 2 "
                        "cores), default (the study's own settings) or thorough (twice the "
                        "study's counts); default: the study's [budget] preset, else default")
    p.add_argument("--seed", type=int_in(0, 2**32 - 1), help="override the study's random seed")
    p.add_argument("--starts", type=positive_int,
                   help="override the number of starts per robot (after --budget)")
    add_robots(p, help="only these robots of the study")
    p.add_argument("--force", action="store_true",
                   help="replace the results folder optdesign wrote there (never another folder)")
    p.add_argument("--fresh", action="store_true",
                   help="discard the checkpoints of an interrupted run of this output folder "
                        "(by default the same command resumes from them)")
    p.add_argument("--no-checkpoints", action="store_true",
                   help="neither store finished starts nor resume from stored ones")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--no-collisions", action="store_true",
                   help="skip collision verification (of the transitions, and the "
                        "certificate of the buildable configurations in summary.md)")


def _run(args) -> int:
    from optdesign.optimize.executor import make_executor
    from optdesign.study.config import load_study
    from optdesign.study.pipeline import run_study, with_overrides

    study = with_overrides(load_study(args.study), seed=args.seed, starts=args.starts,
                           robots=args.robots, budget=args.budget)
    size_notice(study)
    cmd = "optdesign run " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["run"] else "optdesign run"
    with make_executor(args.workers, args.scheduler) as executor:
        run_study(study, Path(args.out) if args.out else None, executor=executor,
                  force=args.force, figures=not args.no_figures,
                  collisions=not args.no_collisions, progress=not args.no_progress,
                  command_line=cmd, resume=not args.no_checkpoints, fresh=args.fresh)
    return 0


def size_notice(study) -> None:
    """One line on stderr before a run expected to need more than NOTICE_SOLVES solves."""
    from optdesign.study.config import NOTICE_SOLVES, expected_solves

    n = expected_solves(study)
    if n > NOTICE_SOLVES:
        print(f"note: {study.name} is a large run: about {n:,} NLP solves expected (more than "
              f"{NOTICE_SOLVES:,}); Ctrl-C stops it, the same command resumes", file=sys.stderr)


def _compare_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("first", metavar="RESULTS_DIR", help="a results folder")
    p.add_argument("second", metavar="RESULTS_DIR", help="the results folder to compare with")


def _compare(args) -> int:
    from optdesign.results_format.compare import WALL_CLOCK_FILES, WALL_CLOCK_KEYS, compare_folders

    for d in (args.first, args.second):
        if not Path(d).is_dir():
            raise InputError(f"{d}: not a results folder")
    diff, files, fields = compare_folders(args.first, args.second)
    left_out = ", ".join(WALL_CLOCK_FILES + WALL_CLOCK_KEYS)
    if not diff:
        print(f"identical: {files} JSON files, {fields} fields (left out: {left_out})")
        return 0
    print("\n".join(diff[:100]) + (f"\n… {len(diff) - 100} more" if len(diff) > 100 else ""))
    print(f"{len(diff)} differences in {files} JSON files, {fields} fields (left out: {left_out})")
    return 1


def _evaluate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("study", help="study name or TOML path (robot list, patient, settings)")
    p.add_argument("--robot", required=True, help="robot of the study")
    p.add_argument("--design", nargs="+", required=True, metavar="k=v",
                   help="design values: x_s=0.55 y_s=0.23 … (m; beta in degrees as beta_deg=)")


def _evaluate(args) -> int:
    from optdesign.study.config import load_study
    from optdesign.study.evaluator import NestedEvaluator

    study = load_study(args.study)
    robot = study.robot_name(args.robot)
    if robot is None:
        raise InputError(f"--robot {args.robot!r} not in the study's {list(study.robots)}")
    ev = NestedEvaluator(study, robot)
    named = {}
    for item in args.design:
        k, sep, v = item.partition("=")
        if not sep:
            raise InputError(f"--design expects k=v, got {item!r}")
        try:
            val = float(v)
        except ValueError:
            raise InputError(f"--design {k}: not a number: {v!r}") from None
        if k.endswith("_deg"):
            k, val = k[:-4], math.radians(val)
        named[k] = val
    e, reasons = ev.evaluate_with_reasons(ev.vector(named))
    n = len(ev.points.names)
    print(f"{robot}: M = {e.M:.6g}, ε₂₁ = {e.epsilon:.4g}, feasible points "
          f"{int(e.feasible.sum())}/{n}")
    print("| point | λ | μ̃ | κ | feasible |")
    print("|---|---|---|---|---|")
    for i, name in enumerate(ev.points.names):
        print(f"| {name} | {ev.points.lam[i]:.3f} | {e.mu[i]:.4g} | "
              f"{'–' if math.isnan(e.kappa[i]) else f'{e.kappa[i]:.3g}'} | "
              f"{'yes' if e.feasible[i] else 'no: ' + reasons[i]} |")
    if not e.all_feasible:
        print(f"{n - int(e.feasible.sum())} infeasible point(s), each with the penalty μ̃ = "
              f"{ev.problem.penalty:g} (× 1 + its shortfall when the penalty is graded); "
              f"{ev.seeds.shape[0]} IK seeds per point ([ik] seeds)")
    return 0


def _check_args(p: argparse.ArgumentParser) -> None:
    add_results_dir(p, "results folder (e.g. results/filippeschi2021)")
    p.add_argument("--certificate", action="store_true",
                   help="also certify, for a study with the collision-free requirement and "
                        "the exact judge, that no closed-form candidate passing the meshes "
                        "has a lower μ̃ than the stored one (minutes per robot; reported, "
                        "not part of the exit code)")


def _check(args) -> int:
    from optdesign.study.check import POSE_TOL, REL_TOL, check_results

    reports = check_results(Path(args.results_dir))
    bad = 0
    for r in reports:
        status = "ok" if r.ok else "MISMATCH"
        print(f"{r.robot}: {status} — M stored {r.M_stored:.10g}, recomputed "
              f"{r.M_recomputed:.10g}; ε recomputed {r.epsilon_recomputed:.6g}")
        for p in r.problems:
            print(f"  - {p}")
        bad += not r.ok
    print(f"tolerances: pose {POSE_TOL:g} m / rad, μ̃, M, ε relative {REL_TOL:g}")
    if getattr(args, "certificate", False):
        from optdesign.study.buildable_certificate import check_folder, verdict

        certs = check_folder(Path(args.results_dir))
        if not certs:
            print("certificate: the study has no collision-free requirement judged on the "
                  "meshes; the closed-form certification is in each record")
        for name, c in certs.items():
            print(f"certificate {verdict(name, c)}")
    return 1 if bad else 0


def _sensitivity_args(p: argparse.ArgumentParser) -> None:
    add_results_dir(p, "results folder of a study run")
    p.add_argument("--kappa", nargs="+", type=float_in(1.0, 1e8), default=list(DEFAULT_KAPPAS),
                   help="κ̃ values to evaluate")


def _sensitivity(args) -> int:
    from optdesign.study.sensitivity import write_sensitivity

    text = write_sensitivity(Path(args.results_dir), args.kappa,
                             f"optdesign sensitivity {args.results_dir}")
    print(text)
    return 0


def _clearance_args(p: argparse.ArgumentParser) -> None:
    add_results_dir(p, "results folder of a study with a [clearance] table")


def _clearance(args) -> int:
    from optdesign.study.clearance_report import write_clearance_report

    print(write_clearance_report(Path(args.results_dir),
                                 f"optdesign clearance {args.results_dir}"))
    return 0


def _infeasibility_args(p: argparse.ArgumentParser) -> None:
    from optdesign.study.infeasibility import SLICE_DEFAULT

    add_results_dir(p, "results folder of a collision-aware study (a [clearance] table)")
    p.add_argument("--robot", required=True, help="robot whose record to investigate")
    p.add_argument("--samples", type=int_in(1, 1_000_000), default=2048,
                   help="Sobol designs of the global scan (default 2048)")
    p.add_argument("--slice", nargs=2, default=list(SLICE_DEFAULT), metavar=("A", "B"),
                   help="two design variables of the slice (default x_s z_s)")
    p.add_argument("--n", type=int_in(2, 1_000), default=15,
                   help="slice grid values per variable")
    p.add_argument("--grid-points", type=int_in(2, 100_000), default=721,
                   help="values of the redundant joint for the failing points (default 721)")
    p.add_argument("--seed", type=int_in(0, 2**32 - 1), default=0,
                   help="scrambling seed of the scan")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def _infeasibility(args) -> int:
    from optdesign.study.infeasibility import investigate, write_infeasibility

    if args.n < 2 or args.grid_points < 2:
        raise InputError(f"--n and --grid-points must be >= 2, got {args.n}, "
                         f"{args.grid_points}")
    folder = Path(args.results_dir)
    result = investigate(folder, args.robot, samples=args.samples, slice_vars=args.slice,
                         n=args.n, grid_points=args.grid_points, seed=args.seed,
                         progress=not args.no_progress)
    command = (f"optdesign infeasibility {args.results_dir} --robot {args.robot} --samples "
               f"{args.samples} --slice {' '.join(args.slice)} --n {args.n} --grid-points "
               f"{args.grid_points} --seed {args.seed}")
    for path in write_infeasibility(folder, result, command):
        print(f"wrote {path}")
    return 0


def _relax_args(p: argparse.ArgumentParser) -> None:
    add_results_dir(p, "results folder of a collision-aware study (a [clearance] table)")
    add_robots(p, help="only these robots (default: every robot whose design fails a target)")
    add_workers(p, what="processes for the exact judgements")
    p.add_argument("--force", action="store_true",
                   help="replace the relaxation files and relaxed/ a run made before")
    p.add_argument("--no-collisions", action="store_true",
                   help="leave out the collision verification of the relaxed designs")
    p.add_argument("--seeds", type=int_in(1, 20), default=None, metavar="N",
                   help="runs of the whole relaxation, each with its own seed, the smallest "
                        "relaxation kept (default: the study's [relaxation] seeds)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def _relax(args) -> int:
    from optdesign.optimize.executor import make_executor
    from optdesign.study.relaxation import relax_folder

    command = f"optdesign relax {args.results_dir}" + (
        f" --robots {' '.join(args.robots)}" if args.robots else "") + (
        f" --seeds {args.seeds}" if args.seeds else "")
    with make_executor(args.workers, None) as executor:
        out = relax_folder(Path(args.results_dir), executor=executor, robots=args.robots,
                           seeds=args.seeds,
                           force=args.force, collisions=not args.no_collisions,
                           progress=not args.no_progress, command_line=command)
    for rec in out.values():
        print(rec["verdict"])
    return 0


@contextmanager
def _record_layout(folder: Path):
    """Turn a record the validators passed but a writer cannot use into a one-line error.

    The readers check the keys every command uses (:func:`~optdesign.results_format.
    read_study_record`, :func:`~optdesign.results_format.read_summary`); the report and the
    figures read more of a record (each method's starts, timings). A file edited by hand or
    written by another program can lack those: the command then names the folder and what
    was missing (``--debug`` shows where) instead of a traceback.
    """
    from optdesign.errors import OptdesignError

    try:
        yield
    except OptdesignError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        raise InputError(f"{folder}: a file does not have the layout optdesign run writes "
                         f"({type(exc).__name__}: {exc})"[:300]) from exc


def _study_records(folder: Path, robots) -> dict:
    """The checked records of ``robots`` in ``folder`` (:func:`read_study_record`)."""
    from optdesign.results_format import read_study_record, record_path
    from optdesign.results_format.files import RecordError

    out = {}
    for name in robots:
        if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
            raise RecordError(folder / "summary.json", "rows.robot",
                              f"expected a robot name, found {name!r}"[:200])
        out[name] = read_study_record(record_path(folder, name))
    return out


def _figures_args(p: argparse.ArgumentParser) -> None:
    add_results_dir(p, "results folder of a study run (its study.toml and <robot>.json)")


def _figures(args) -> int:
    from optdesign.results_format import find_records, read_json
    from optdesign.study.config import load_study
    from optdesign.study.figures import write_figures

    folder = Path(args.results_dir)
    if not (folder / "study.toml").exists():
        raise InputError(f"{folder}: no study.toml (not a results folder of optdesign run)")
    if (folder / "robust.json").exists():  # a robust study's folder
        from optdesign.study.robust_report import write_figure

        with _record_layout(folder):
            written = write_figure(read_json(folder / "robust.json")["robots"], folder)
        for path in written:
            print(f"wrote {path}")
        return 0
    study = load_study(folder / "study.toml", recorded=True)
    paths, _ = find_records(folder)
    records = _study_records(folder, [p.stem for p in paths if p.stem in study.robots])
    if not records:
        raise InputError(f"{folder}: no record of the study's robots {list(study.robots)}")
    with _record_layout(folder):
        written = write_figures(study, records, folder)
    for path in written:
        print(f"wrote {path}")
    return 0


def _report_args(p: argparse.ArgumentParser) -> None:
    add_results_dir(p, "results folder of a study run (its study.toml, summary.json, "
                       "timings.json, provenance.json and <robot>.json)")


def _report(args) -> int:
    """Re-write ``summary.md`` from a folder's records, with today's benchmark sections.

    The command quoted is the run's own, from ``provenance.json``.
    """
    from optdesign.results_format import RecordError, read_json, read_summary
    from optdesign.study.config import load_study
    from optdesign.study.report import write_summary_md

    folder = Path(args.results_dir)
    need = ["study.toml", "summary.json", "timings.json", "provenance.json"]
    missing = [f for f in need if not (folder / f).exists()]
    if missing:
        raise InputError(f"{folder}: no {', '.join(missing)} (not a results folder of "
                         "optdesign run)")
    rows = read_summary(folder)["rows"]
    records = _study_records(folder, [r["robot"] for r in rows])
    timings = read_json(folder / "timings.json")
    prov = read_json(folder / "provenance.json")
    command = prov.get("command")
    if not isinstance(command, str):
        raise RecordError(folder / "provenance.json", "command",
                          f"expected the command line (a string), found {command!r}"[:200])
    budget = (prov.get("budget") or {}).get("preset")  # the run's, --budget included
    study = load_study(folder / "study.toml", budget=budget, recorded=True)
    with _record_layout(folder):
        write_summary_md(study, rows, records, folder, timings, command)
    print(f"wrote {folder / 'summary.md'}")
    return 0


COMMANDS = (
    Command("run", "run a study: the search stages its methods name, verified, results/ written "
            "(a study with [robust]: robust designs over patient variants, robust.md)",
            _run_args, _run),
    Command("evaluate", "evaluate one design with the nested evaluator (Algorithm 1)",
            _evaluate_args, _evaluate),
    Command("check", "re-compute stored optima from stored joints and design; non-zero on "
            "mismatch", _check_args, _check),
    Command("sensitivity", "M of each stored optimum under other κ̃ (not re-optimised)",
            _sensitivity_args, _sensitivity),
    Command("compare", "compare two results folders field by field, wall-clock fields left "
            "out; non-zero when they differ", _compare_args, _compare),
    Command("clearance", "clearance.md: constrained vs unconstrained M, proxy and FCL "
            "clearances", _clearance_args, _clearance),
    Command("infeasibility", "infeasibility.md: global scan, slice, finer grid and depth of "
            "a robot whose design fails the exact check", _infeasibility_args, _infeasibility),
    Command("relax", "relaxation.md and relaxed/: the smallest relaxation of the design box "
            "that admits a buildable design, for each robot whose design fails a target",
            _relax_args, _relax),
    Command("figures", "redraw a results folder's figures from its records (not re-run)",
            _figures_args, _figures),
    Command("report", "re-write a results folder's summary.md from its records (not re-run), "
            "with the benchmark sections of results/bench/ as they are now",
            _report_args, _report),
)
