"""The reproduced optima: the committed results re-checked, re-made and reproduced.

The tests users rely on to trust ``results/``: every stored optimum is recomputed
independently (``optdesign check``), reproduced by the evaluators and a warm-started re-run,
found again by a run from scratch, and every committed summary and record is what its
writers make from the records. They check the committed results, not the code alone, so a
results folder re-made by a study must still pass them; run them alone with
``pytest -m reproduced``.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from optdesign.results_format import (
    SUMMARY_FIELDS,
    json_text,
    read_json,
    read_study_record,
    read_summary,
    summary_rows,
    write_json,
)
from optdesign.study.check import check_results
from optdesign.study.config import load_study
from optdesign.study.evaluator import NestedEvaluator

pytestmark = pytest.mark.reproduced

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "filippeschi2021_paper"
ROBOTS = ["ur5", "ur5p1", "panda"]
FOLDERS = [RESULTS, ROOT / "results" / "filippeschi2021"]
#: Committed JSON files written by write_json: the records, summary.json and timings.json
#: (collisions.json, clearance.json, infeasibility.json and certificate.json are written
#: by their own commands' writers).
WRITTEN = [p for d in FOLDERS for p in sorted(d.glob("*.json"))
           if p.stem not in ("collisions", "clearance", "provenance", "infeasibility",
                             "certificate")]


def record(name):
    return json.loads((RESULTS / f"{name}.json").read_text())


@pytest.mark.parametrize("folder", ["filippeschi2021_paper", "filippeschi2021",
                                    "ur10_example"])
def test_optdesign_check_passes_on_the_committed_results(folder):
    """Rule: `optdesign check` recomputes every stored optimum and finds no mismatch.

    For each committed study folder, the URDF-robot example included.
    """
    path = ROOT / "results" / folder
    r = subprocess.run([sys.executable, "-m", "optdesign", "check", str(path)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert all(rep.ok for rep in check_results(path))


@pytest.mark.parametrize("name", ROBOTS)
def test_stored_optimum_is_reproduced_by_the_nested_evaluator(name):
    """Rule: nested evaluation seeded with the stored joints gives the stored M or better."""
    study = load_study("filippeschi2021_paper")
    ev = NestedEvaluator(study, name)
    rec = record(name)
    x = ev.vector(rec["design"])
    q = np.array([p["q"] for p in rec["points"] if p["feasible"]], dtype=float)
    e = ev.evaluate(x, extra_seeds=q if len(q) else None)
    assert e.M <= rec["M"] * (1 + 1e-9)
    assert e.all_feasible == rec["all_feasible"]


@pytest.mark.parametrize("name", ROBOTS)
def test_warm_started_rerun_lands_on_the_stored_M(name):
    """Rule: re-running the final method from the stored optimum lands on the stored M."""
    study = load_study("filippeschi2021_paper")
    ev = NestedEvaluator(study, name)
    rec = record(name)
    x = ev.vector(rec["design"])
    if rec["method"] in ("lifted", "hopping"):  # both end in a lifted NLP solve
        from optdesign.optimize.lifted import LiftedProblem

        q = np.array([p["q"] for p in rec["points"]], dtype=float)
        res = LiftedProblem(ev, study.lifted).solve(x, np.clip(q, ev.joint_lower, ev.joint_upper))
        assert res.success, res.status
        assert res.objective == pytest.approx(rec["M"], rel=1e-5)
    else:
        from optdesign.optimize.multistart import local_solve

        run = local_solve(ev, x, ev.lower, ev.upper, max_evaluations=60, f_scale=1e4)
        assert run.f == pytest.approx(rec["M"], rel=1e-5)


def test_sensitivity_M_never_rises_as_kappa_bound_loosens(tmp_path):
    """Rule: a looser κ̃ admits more IK solutions, so M of a fixed design cannot rise.

    Every robot of the study has its row in ``kappa_sensitivity.md`` (a missing row fails),
    with one cell per κ̃; a cell "n/21 feasible" counts as M = ∞.
    """
    import shutil

    for f in ["study.toml", *[f"{r}.json" for r in ROBOTS]]:
        shutil.copy(RESULTS / f, tmp_path / f)
    kappas = ["30", "60", "120"]
    r = subprocess.run([sys.executable, "-m", "optdesign", "sensitivity", str(tmp_path),
                        "--kappa", *kappas], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    rows = {}
    for line in (tmp_path / "kappa_sensitivity.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] in ROBOTS:
            rows[cells[0]] = [float("inf") if "feasible" in c else float(c) for c in cells[1:]]
    assert sorted(rows) == sorted(ROBOTS), f"rows found: {sorted(rows)}"
    for name, vals in rows.items():
        assert len(vals) == len(kappas), (name, vals)
        assert all(b <= a * (1 + 1e-12) for a, b in zip(vals, vals[1:])), (name, vals)


@pytest.mark.long
def test_ur5_rerun_from_scratch_stores_a_self_consistent_optimum(tmp_path):
    """Rule: a fresh run's stored M is Σ λ_i μ̃_i recomputed from its stored joints (eq. 9).

    The default study's UR5 run from scratch with the committed seed (nested MultiStart,
    lifted NLP, basin hopping; not warm-started from the stored optimum). Its record is
    re-computed independently (``optdesign check``: target poses from the patient file,
    Pinocchio FK and Jacobians, μ̃ by NumPy's eigensolver, κ against κ̃): every stored pose,
    μ̃, M and ε must agree (poses to 1e-7, the rest to 1e-6 relative), and the stored M must
    equal Σ λ_i μ̃_i of the stored λ and μ̃ to 1e-12. The optimum found must also be the
    committed one within 1 % (the optimum does not depend on the run).
    """
    out = tmp_path / "ur5"
    r = subprocess.run([sys.executable, "-m", "optdesign", "run", "filippeschi2021_paper",
                        "--robots", "ur5", "--out", str(out), "--no-figures",
                        "--no-collisions", "--no-progress"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    fresh = json.loads((out / "ur5.json").read_text())
    (rep,) = check_results(out)
    assert rep.ok, rep.problems
    assert fresh["all_feasible"]
    lam = np.array([p["lambda"] for p in fresh["points"]])
    mu = np.array([p["mu"] for p in fresh["points"]])
    assert fresh["M"] == pytest.approx(float(np.dot(lam, mu)), rel=1e-12, abs=0)
    assert rep.M_recomputed == pytest.approx(fresh["M"], rel=1e-6)
    assert fresh["seed"] == record("ur5")["seed"]
    assert fresh["M"] == pytest.approx(record("ur5")["M"], rel=0.01)


def test_committed_summary_is_what_its_records_and_the_benchmarks_give(tmp_path):
    """Rule: summary.md is re-made by `optdesign report` from the committed records.

    Its benchmark sections (reproducibility over seeds and machines) come from
    ``results/bench/``, so a benchmark re-run after the study must be followed by
    `optdesign report results/filippeschi2021_paper`; a stale summary fails here. A folder that is
    not a study's results is refused with the missing files named.
    """
    import shutil

    shutil.copytree(RESULTS, tmp_path / "copy")
    r = subprocess.run([sys.executable, "-m", "optdesign", "report", str(tmp_path / "copy")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "copy" / "summary.md").read_text() == (RESULTS / "summary.md").read_text()
    r = subprocess.run([sys.executable, "-m", "optdesign", "report", str(tmp_path)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "no study.toml, summary.json, timings.json, provenance" in r.stderr


@pytest.mark.parametrize("path", WRITTEN, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_reading_and_rewriting_a_committed_file_gives_the_same_bytes(path, tmp_path):
    """Rule: write_json(read_json(f)) gives back every committed record and summary, bytewise."""
    # 3 records, summary.json, timings.json per folder; the default study's relaxation.json
    assert len(WRITTEN) == 2 * 5 + 1
    data = read_json(path)
    out = tmp_path / path.name
    write_json(out, data)
    assert out.read_bytes() == path.read_bytes()
    assert json_text(data).encode() == path.read_bytes()


def test_summary_is_a_function_of_the_records_and_the_published_table():
    """Rule: summary.json's rows are summary_rows(records, study [published]), byte for byte."""
    for folder in FOLDERS:
        study = load_study(folder / "study.toml", recorded=True)
        stored = read_summary(folder)
        records = {r["robot"]: read_study_record(folder / f"{r['robot']}.json")
                   for r in stored["rows"]}
        rows = summary_rows(records, study.published)
        assert [list(r) for r in rows] == [list(SUMMARY_FIELDS)] * len(rows)
        assert json_text({"rows": rows, "seed": study.seed, "study": study.name}) == \
            (folder / "summary.json").read_text()


def test_clearance_report_reads_the_records(tmp_path):
    """Rule: clearance.md's cost is (M_c − M_u)/M_u of the two records; infeasible: none.

    Run on a copy of the committed collision-aware results; the stored arm configurations
    meet the requirement wherever the robot is feasible — by the proxy for the nested and
    lifted methods, by the exact check for the method ``exact`` (every point passed there;
    the conservative proxy may fail it); every point that misses it has evidence (its
    closest IK run misses the proxy requirement, and its FCL check).
    """
    import shutil

    from optdesign.study.clearance_report import clearance_rows

    src = ROOT / "results" / "filippeschi2021"
    dst = tmp_path / "res"
    shutil.copytree(src, dst)
    study, rows = clearance_rows(dst)
    for r in rows:
        rec = json.loads((dst / f"{r['robot']}.json").read_text())
        ref = json.loads((ROOT / "results" / "filippeschi2021_paper" / f"{r['robot']}.json")
                         .read_text())
        assert r["feasible"] == rec["all_feasible"]
        if r["feasible"]:
            assert r["cost_percent"] == pytest.approx(100 * (rec["M"] - ref["M"]) / ref["M"])
            if rec["method"] == "exact":
                assert rec["exact"]["all_free"]
                assert all(p["passed"] for p in rec["exact"]["best"]["points"])
            else:
                assert r["proxy"]["margin"] >= 0
                assert r["proxy"]["arm_chest"] >= study.clearance.min_clearance - 1e-9
        else:
            assert r["cost_percent"] is None
        # the listed infeasible points are the record's, each with a graded shortfall ≥ 0
        assert [q["name"] for q in r["infeasible_points"]] == [
            p["name"] for p in rec["points"] if not p["feasible"]]
        assert all(q["shortfall"] >= 0 for q in r["infeasible_points"])
        # and each has its evidence: the closest IK run's FCL check, or "no seed reached it"
        ev = r["infeasible_evidence"]
        assert [e["name"] for e in ev] == [q["name"] for q in r["infeasible_points"]]
        for e in ev:
            if e["converged"]:
                assert e["env_margin"] < 0 or (e["self_distance"] is not None
                                               and e["self_distance"]
                                               < study.clearance.self_clearance)
                assert e["fcl"]["category"] in ("patient", "table", "self")
