"""``optdesign bench landscape``: the UR5's exact objective by the closed form."""

import json

import numpy as np
from conftest import FIXTURE_RESULTS

from optdesign.bench.landscape import closed_form_objective
from optdesign.results_format import read_json
from optdesign.study.config import load_study
from optdesign.study.problem import design_problem


def test_the_closed_form_objective_equals_the_committed_optimum():
    """Rule: at the committed UR5 optimum, M* equals the stored M to 1e-9 relative.

    The record is certified: every point uses the best κ-feasible closed-form branch.
    """
    problem = design_problem(load_study("filippeschi2021_paper"), "ur5")
    rec = read_json(FIXTURE_RESULTS / "filippeschi2021_paper" / "ur5.json")
    x = problem.vector(rec["design"])
    assert abs(closed_form_objective(problem)(x) - rec["M"]) <= 1e-9 * rec["M"]


def test_bench_landscape_quick_writes_its_table(tmp_path):
    """Rule: the quick benchmark writes a table with one M per seed and the spread.

    Re-tabulated with ``--from-json`` (no search run) it gives the same table and names both
    commands.
    """
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "optdesign", "bench", "landscape", "--quick",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "landscape.json").read_text())
    assert len(d["runs"]) == 2 and all(np.isfinite(x["M"]) for x in d["runs"])
    assert "spread" in (tmp_path / "landscape.md").read_text()
    first = (tmp_path / "landscape.md").read_text()
    assert "--study filippeschi2021_paper" in first

    again = tmp_path / "again"
    r = subprocess.run([sys.executable, "-m", "optdesign", "bench", "landscape", "--from-json",
                        str(tmp_path / "landscape.json"), "--out", str(again)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    text = (again / "landscape.md").read_text()
    assert "--from-json" in text and not (again / "landscape.json").exists()
    assert text.split("\n", 3)[3] == first.split("\n", 3)[3]  # the same table
