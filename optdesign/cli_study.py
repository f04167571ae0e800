"""Study commands: ``optdesign run``, ``optdesign evaluate``, ``optdesign check``."""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import time
from pathlib import Path

from optdesign.cli import command
from optdesign.errors import InputError

#: κ̃ values of the sensitivity table written with every run.
DEFAULT_KAPPAS = (30.0, 45.0, 60.0, 90.0, 120.0, 1e9)


def _run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("study", help="study name in studies/ or a TOML path")
    p.add_argument("--out", help="output folder (default: the study's `output`)")
    p.add_argument("--workers", type=int, default=2, help="processes for the local solves")
    p.add_argument("--seed", type=int, help="override the study's random seed")
    p.add_argument("--starts", type=int, help="override the number of starts per robot")
    p.add_argument("--robots", nargs="+", help="only these robots of the study")
    p.add_argument("--force", action="store_true", help="overwrite existing results")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--no-collisions", action="store_true", help="skip collision verification")


@command("run", "run a study: MultiStart nested + lifted NLP, verified, results/ written")(
    _run_args)
def _run(args) -> int:
    from dataclasses import replace

    from optdesign.optimize.multistart import worker_pool
    from optdesign.study.config import load_study
    from optdesign.study.records import robot_record, write_json, write_summary
    from optdesign.study.report import write_summary_md
    from optdesign.study.run import check_output_dir, run_robot

    study = load_study(args.study)
    if args.seed is not None:
        study = study.with_overrides(seed=args.seed)
    if args.starts is not None:
        if args.starts < 1:
            raise InputError("--starts must be >= 1")
        study = study.with_overrides(multistart=replace(study.multistart, starts=args.starts))
    if args.robots:
        unknown = [r for r in args.robots if r not in study.robots]
        if unknown:
            raise InputError(f"--robots {unknown} not in the study's {list(study.robots)}")
        study = study.with_overrides(robots=tuple(args.robots))
    if args.workers < 1:
        raise InputError("--workers must be >= 1")
    out = Path(args.out) if args.out else study.output
    check_output_dir(out, args.force)
    tmp = out.with_name(out.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    shutil.copy(study.path, tmp / "study.toml")
    records, timings = {}, {}
    t0 = time.perf_counter()
    pool = worker_pool(args.workers) if args.workers > 1 else None
    try:
        for name in study.robots:
            t = time.perf_counter()
            outcome = run_robot(study, name, pool=pool, progress_enabled=not args.no_progress)
            timings[name] = {**outcome.wall_time, "total": time.perf_counter() - t}
            rec = robot_record(study, outcome)
            write_json(tmp / f"{name}.json", rec)  # written at once: nothing lost on a crash
            records[name] = rec
            print(f"[{name}] M = {rec['M']:.6g} ({rec['method']}), ε = {rec['epsilon']}, "
                  f"design {_fmt_design(rec['design'])}")
    finally:
        if pool is not None:
            pool.shutdown()
    timings["all"] = time.perf_counter() - t0
    cmd = "optdesign run " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["run"] else "optdesign run"
    rows = write_summary(study, records, tmp, timings)
    write_summary_md(study, rows, records, tmp, timings, cmd)
    if not args.no_collisions:
        _collisions(tmp, study)
    if study.clearance is not None:
        from optdesign.clearance.report import write_clearance_report

        write_clearance_report(tmp, cmd)
    if not args.no_figures:
        from optdesign.study.figures import write_figures

        write_figures(study, records, tmp)
    write_sensitivity(tmp, DEFAULT_KAPPAS, f"optdesign run {study.name} (sensitivity step)")
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    print(f"wrote {out}: optimisation {timings['all']:.1f} s, with verification and figures "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


def _collisions(out_dir: Path, study) -> None:
    from optdesign.collision.cli import verify_results

    verify_results(out_dir, command_line=f"optdesign run {study.name} (collision step)")


def _fmt_design(d: dict) -> str:
    return ", ".join(f"{k}={math.degrees(v):.1f}°" if k == "beta" else f"{k}={v:.3f}"
                     for k, v in d.items())


def _evaluate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("study", help="study name or TOML path (robot list, patient, settings)")
    p.add_argument("--robot", required=True, help="robot of the study")
    p.add_argument("--design", nargs="+", required=True, metavar="k=v",
                   help="design values: x_s=0.55 y_s=0.23 … (m; beta in degrees as beta_deg=)")


@command("evaluate", "evaluate one design with the nested evaluator (Algorithm 1)")(
    _evaluate_args)
def _evaluate(args) -> int:
    from optdesign.study.config import load_study
    from optdesign.study.evaluator import NestedEvaluator

    study = load_study(args.study)
    if args.robot not in study.robots:
        raise InputError(f"--robot {args.robot!r} not in the study's {list(study.robots)}")
    ev = NestedEvaluator(study, args.robot)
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
    e = ev.evaluate(ev.vector(named))
    print(f"{args.robot}: M = {e.M:.6g}, ε₂₁ = {e.epsilon:.4g}, feasible points "
          f"{int(e.feasible.sum())}/21")
    print("| point | λ | μ̃ | κ | feasible |")
    print("|---|---|---|---|---|")
    for i, n in enumerate(ev.points.names):
        print(f"| {n} | {ev.points.lam[i]:.3f} | {e.mu[i]:.4g} | {e.kappa[i]:.3g} | "
              f"{'yes' if e.feasible[i] else 'no'} |")
    return 0


def _check_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", help="results folder (e.g. results/filippeschi2021)")


@command("check", "re-compute stored optima from stored joints and design; non-zero on mismatch")(
    _check_args)
def _check(args) -> int:
    from optdesign.study.check import POSE_TOL, REL_TOL, check_results

    reports = check_results(Path(args.results))
    bad = 0
    for r in reports:
        status = "ok" if r.ok else "MISMATCH"
        print(f"{r.robot}: {status} — M stored {r.M_stored:.10g}, recomputed "
              f"{r.M_recomputed:.10g}; ε recomputed {r.epsilon_recomputed:.6g}")
        for p in r.problems:
            print(f"  - {p}")
        bad += not r.ok
    print(f"tolerances: pose {POSE_TOL:g} m / rad, μ̃, M, ε relative {REL_TOL:g}")
    return 1 if bad else 0


def _sensitivity_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", help="results folder of a study run")
    p.add_argument("--kappa", nargs="+", type=float, default=list(DEFAULT_KAPPAS),
                   help="κ̃ values to evaluate")


@command("sensitivity", "M of each stored optimum under other κ̃ (not re-optimised)")(
    _sensitivity_args)
def _sensitivity(args) -> int:
    text = write_sensitivity(Path(args.results), args.kappa,
                             f"optdesign sensitivity {args.results}")
    print(text)
    return 0


def write_sensitivity(folder: Path, kappas, command_line: str) -> str:
    """Write ``kappa_sensitivity.md``: stored optima re-evaluated under other κ̃."""
    import numpy as np

    from optdesign.results_format import read_study_record, record_path
    from optdesign.study.config import load_study
    from optdesign.study.evaluator import NestedEvaluator

    study = load_study(folder / "study.toml")
    lines = ["# κ̃ sensitivity of the stored optima", "",
             f"Produced by `{command_line}`: each robot's stored design "
             "is re-evaluated by the nested evaluator (paper seeds plus the stored joints) with "
             "another κ̃. The design is not re-optimised, so this shows how much of M rests on "
             "points near the κ bound.", "",
             "| robot | " + " | ".join(f"κ̃ = {k:g}" for k in kappas) + " |",
             "|---|" + "---|" * len(kappas)]
    # a run restricted by --robots stores only its robots' records
    for name in [n for n in study.robots if record_path(folder, n).exists()]:
        rec = read_study_record(record_path(folder, name))
        q = np.array([p["q"] for p in rec["points"] if p["feasible"]], dtype=float)
        cells = []
        for k in kappas:
            ev = NestedEvaluator(study.with_overrides(kappa_max={name: k}), name)
            e = ev.evaluate(ev.vector(rec["design"]), extra_seeds=q if len(q) else None)
            n = int(e.feasible.sum())
            cells.append(f"{e.M * 1e4:.4g}e-4" if n == 21 else f"{n}/21 feasible")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    (folder / "kappa_sensitivity.md").write_text(text)
    return text


def _clearance_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", help="results folder of a study with a [clearance] table")


@command("clearance", "clearance.md: constrained vs unconstrained M, proxy and FCL clearances")(
    _clearance_args)
def _clearance(args) -> int:
    from optdesign.clearance.report import write_clearance_report

    print(write_clearance_report(Path(args.results), f"optdesign clearance {args.results}"))
    return 0
