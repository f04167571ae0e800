"""Study figures: every PNG is written from records built here, infeasible data included."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from optdesign.results_format import json_float as _f
from optdesign.results_format import json_list as _arr
from optdesign.study.config import load_study
from optdesign.study.evaluator import NestedEvaluator
from optdesign.study.figures import write_figures
from optdesign.study.records import evaluation_record, patient_record

ROBOT = "ur5p1"


def _feasible_design(ev: NestedEvaluator):
    """The brief's design, else seeded random designs in the bounds (≤ 50 tries)."""
    x = np.array([0.6, 0.3, -0.05, 0.0, 0.0, 0.15])
    e = ev.evaluate(x)
    rng = np.random.default_rng(0)
    tries = 0
    while not e.all_feasible and tries < 50:
        x = rng.uniform(ev.lower, ev.upper)
        e = ev.evaluate(x)
        tries += 1
    return x, e


@pytest.fixture(scope="module")
def study():
    return load_study("filippeschi2021_paper")


@pytest.fixture(scope="module")
def record(study):
    ev = NestedEvaluator(study, ROBOT)
    x, e = _feasible_design(ev)
    p_s, _ = ev.split(x)
    rec = evaluation_record(ev, e)
    gev = NestedEvaluator(study, ROBOT, points="grid48")
    g = gev.evaluate(x)
    rec.update({
        "robot": ROBOT, "method": "nested", "study": study.name,
        "epsilon": _f(g.epsilon), "penalty": study.penalty,
        "patient": patient_record(ev, p_s),
        "grid48": [{"name": n, "position_patient": _arr(gev.points.positions_patient[i]),
                    "q": _arr(g.q[i]), "mu": float(g.mu[i]),
                    "feasible": bool(g.feasible[i]), "kappa": _f(g.kappa[i])}
                   for i, n in enumerate(gev.points.names)],
        "nested": {"starts": 5, "best_M": e.M, "distinct_minima": 4, "feasible_minima": 3,
                   "minima": [{"M": e.M, "x": _arr(x), "runs": [0, 3]},
                              {"M": 1.5 * e.M, "x": _arr(x), "runs": [1]},
                              {"M": 4.0 * e.M, "x": _arr(x), "runs": [2]},
                              {"M": 3.0 * study.penalty, "x": _arr(x), "runs": [4]}]},
        "lifted": {"starts": [
            {"start_M": 1.5 * e.M, "M_reverified": 0.8 * e.M, "success": True},
            {"start_M": e.M, "M_reverified": e.M, "success": True},
            {"start_M": 3.0 * study.penalty, "M_reverified": 0.9 * e.M, "success": True},
            {"start_M": 4.0 * e.M, "M_reverified": None, "success": False}]},
    })
    return json.loads(json.dumps(rec))  # exactly what a <robot>.json round trip gives


def _all_infeasible(rec: dict, penalty: float) -> dict:
    bad = copy.deepcopy(rec)
    for key in ("points", "grid48"):
        for p in bad[key]:
            p.update(feasible=False, mu=penalty, kappa=None, q=[None] * len(p["q"]))
    bad.update(M=21 * penalty, epsilon=None, epsilon_21=None, all_feasible=False)
    bad["nested"]["minima"] = [{"M": k * penalty, "x": m["x"], "runs": m["runs"]}
                               for k, m in enumerate(bad["nested"]["minima"], start=5)]
    bad["lifted"]["starts"] = [{"start_M": 5 * penalty, "M_reverified": None,
                                "success": False}]
    return bad


def _check(paths, out, names):
    assert sorted(p.name for p in paths) == sorted(names)
    for p in paths:
        assert p.parent == out and p.stat().st_size > 1000
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_figure_is_written(study, record, tmp_path):
    """Rule: every figure of every record is a PNG, an all-infeasible record's included.

    One μ̃-grid and one pose figure per robot, the combined μ̃ figure and the minima figure;
    infeasible points (μ̃ = penalty, q = null) are drawn as marks, not on a colour scale.
    """
    bad = _all_infeasible(record, study.penalty)
    records = {ROBOT: record, "broken": bad}
    paths = write_figures(study, records, tmp_path)
    _check(paths, tmp_path, [f"mu48_{ROBOT}.png", "mu48_broken.png", "mu48_all.png",
                             "minima.png", f"pose_{ROBOT}.png", "pose_broken.png"])


def test_all_infeasible_alone_does_not_crash(study, record, tmp_path):
    """Rule: a study whose only record has no feasible point and no lift still gets its PNGs."""
    bad = _all_infeasible(record, study.penalty)
    bad["lifted"] = {"starts": []}
    out = tmp_path / "sub"
    paths = write_figures(study, {"broken": bad}, out)
    _check(paths, out, ["mu48_broken.png", "mu48_all.png", "minima.png", "pose_broken.png"])
