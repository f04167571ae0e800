"""Why a point is infeasible (optdesign.study.reasons) and where it is said."""

import json
import shutil

import numpy as np
import pytest
from conftest import FIXTURE_RESULTS

from optdesign.cli import main
from optdesign.ik.kernels import STATUS_CONVERGED, STATUS_LIMIT_BOUND, STATUS_NO_CONVERGENCE
from optdesign.study.config import load_study
from optdesign.study.evaluator import NestedEvaluator
from optdesign.study.reasons import point_reasons

C, L, N = STATUS_CONVERGED, STATUS_LIMIT_BOUND, STATUS_NO_CONVERGENCE


def test_each_point_gets_the_first_requirement_it_fails():
    """Rule: joint limit, then no IK, then κ above κ̃, then contact; None where feasible."""
    inf = np.inf
    status = np.array([[N, L], [N, N], [C, C], [C, C], [C, N]])
    kappa = np.array([[inf, inf], [inf, inf], [80.0, 70.0], [10.0, 20.0], [10.0, inf]])
    margin = np.array([[np.nan] * 2, [np.nan] * 2, [0.1, 0.1], [-0.02, -0.01], [0.0, np.nan]])
    r = point_reasons(status, kappa, 60.0, margin)
    assert r[0] == "joint limit" and r[1] == "no IK"
    assert r[2].startswith("κ above κ̃") and "70" in r[2]
    assert r[3].startswith("contact") and "0.01" in r[3]
    assert r[4] is None
    assert point_reasons(status, kappa, 60.0)[3] is None  # no requirement, no contact


@pytest.fixture(scope="module")
def ur5():
    return NestedEvaluator(load_study("filippeschi2021_paper"), "ur5")


def test_reasons_leave_the_evaluation_unchanged_and_cover_every_infeasible_point(ur5):
    """Rule: evaluate_with_reasons gives evaluate's numbers and a reason per infeasible point.

    At a design with the patient beyond the arm's reach (the upper corner of the bounds)
    some points have no IK solution; each of those, and only those, has a reason.
    """
    x = ur5.upper.copy()
    e = ur5.evaluate(x)
    e2, reasons = ur5.evaluate_with_reasons(x)
    assert e2.M == e.M and np.array_equal(e2.feasible, e.feasible)
    assert not e.all_feasible
    assert [r is None for r in reasons] == list(e.feasible)
    assert all(r.split(" (")[0] in ("joint limit", "no IK", "κ above κ̃") for r in reasons if r)


def test_evaluate_command_prints_the_reason(capsys):
    """Rule: `optdesign evaluate` says why each infeasible point is infeasible (not κ = nan)."""
    code = main(["evaluate", "filippeschi2021_paper", "--robot", "ur5", "--design",
                 "x_s=0.9", "y_s=0.6", "z_s=0.1", "x_G=0.15", "y_G=0.15", "z_G=0.3",
                 "beta_deg=135"])
    out = capsys.readouterr().out
    assert code == 0
    rows = [line for line in out.splitlines() if line.startswith("| P") or
            line.startswith("| E")]
    bad = [line for line in rows if "| no" in line]
    assert bad and all(any(k in line for k in ("joint limit", "no IK", "κ above κ̃"))
                       for line in bad)
    assert "nan" not in out
    assert "infeasible point(s)" in out


def _copy(tmp_path, study):
    folder = tmp_path / study
    shutil.copytree(FIXTURE_RESULTS / study, folder,
                    ignore=shutil.ignore_patterns("*.png", "export_*"))
    prov = folder / "provenance.json"
    if not prov.exists():  # a folder kept without one: the command is all `report` reads
        prov.write_text(json.dumps({"command": f"optdesign run {study}"}))
    return folder


def _report(folder):
    assert main(["report", str(folder)]) == 0
    return (folder / "summary.md").read_text()


def _report_copy(tmp_path, study):
    return _report(_copy(tmp_path, study))


def test_no_paper_claims_for_a_robot_not_in_the_paper(tmp_path):
    """Rule: a study whose robots have no [published] entry has no paper-claims section.

    The UR10 example's summary has none; the paper study's (UR5, UR5+1, Panda) keeps it.
    """
    assert "Headline claims of paper 001" not in _report_copy(tmp_path, "ur10_example")
    assert "Headline claims of paper 001" in _report_copy(tmp_path, "filippeschi2021_paper")


def test_summary_lists_the_infeasible_points_with_their_reasons(tmp_path):
    """Rule: summary.md names each infeasible point of a chosen design and its reason.

    The default study's Panda leaves points infeasible; a record holding the reason
    shows it in the summary's section of infeasible points.
    """
    folder = _copy(tmp_path, "filippeschi2021")
    rec = json.loads((folder / "panda.json").read_text())
    for p in rec["points"]:
        if not p["feasible"]:
            p["infeasible_reason"] = "contact (proxy clearance 0.004 m short of the requirement)"
    (folder / "panda.json").write_text(json.dumps(rec))
    text = _report(folder)
    assert "## Infeasible points of the chosen designs" in text
    assert "P9 (contact (proxy clearance 0.004 m short" in text
