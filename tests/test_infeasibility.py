"""Evidence of infeasibility: scan, failure classes, penetration depth, CLI errors."""

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from conftest import FIXTURE_RESULTS

from optdesign.study.infeasibility import (
    _contact_links,
    failure_kind,
    global_scan,
    penetration_depth,
)


class _FakeJudge:
    """A one-point judge that passes where ``rule(x)`` holds, counting its calls."""

    def __init__(self, name, rule):
        self.problem = SimpleNamespace(points=SimpleNamespace(names=(name,)))
        self.rule, self.calls = rule, 0

    def __call__(self, x):
        self.calls += 1
        return SimpleNamespace(evaluation=SimpleNamespace(feasible=np.array([self.rule(x)])))


def test_scan_counts_designs_passing_every_point_and_stops_at_the_first_failure():
    """Rule: a design counts as passing only if every point passes; a failure ends it."""
    a = _FakeJudge("A", lambda x: x[0] < 0.5)
    b = _FakeJudge("B", lambda x: x[1] < 0.5)
    r = global_scan([a, b], np.zeros(2), np.ones(2), 64, seed=1)
    assert r["samples"] == 64
    # Sobol points are balanced: a quarter lie in [0, 0.5)², a half fail A
    assert r["all_pass"] == 16
    assert sum(r["first_failure"].values()) == 64 - 16
    assert sum(r["passed_before_failure"]) == 64
    assert a.calls + b.calls < 2 * 64  # the second point is not judged after a failure
    with pytest.raises(Exception, match="at least one sample"):
        global_scan([a], np.zeros(2), np.ones(2), 0, seed=1)


def test_failure_classes_and_contact_pairs_are_read_from_the_judges_reasons():
    """Rule: the judge's reason strings map to reach / kappa / patient / self / clearance."""
    assert failure_kind("no closed-form IK solution") == "reach"
    assert failure_kind("no κ-feasible candidate (smallest κ 71.0)") == "kappa"
    assert failure_kind("patient contact panda_link0/chest -10.8 mm") == "patient"
    assert failure_kind("self contact panda_link0/panda_link5 -0.0 mm") == "self"
    assert failure_kind("arm 19.2 mm < 30 mm") == "clearance"
    assert _contact_links("arm 3 mm < 30 mm; self contact a_link/b_link -0.0 mm") == \
        ("a_link", "b_link")
    assert _contact_links("patient contact a/chest -1 mm") is None


def test_penetration_depth_is_the_deepest_vertex_inside_the_other_mesh():
    """Rule: overlapping boxes give the overlap depth, separated boxes 0."""
    a = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    b = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    b.apply_translation((0.9, 0.5, 0.5))  # b's corner (0.4, 0, 0) lies 0.1 inside a
    assert penetration_depth(a, b) == pytest.approx(0.1, abs=1e-9)
    c = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    c.apply_translation((1.5, 0.0, 0.0))
    assert penetration_depth(a, c) == 0.0


def test_cli_rejects_a_robot_or_slice_variable_the_study_does_not_have(capsys):
    """Rule: bad input gives the package's one-line error and exit code 2, nothing written."""
    from optdesign.cli import main

    folder = str(FIXTURE_RESULTS / "filippeschi2021")
    assert main(["infeasibility", folder, "--robot", "pa10", "--samples", "1"]) == 2
    assert "no robot 'pa10'" in capsys.readouterr().err
    assert main(["infeasibility", folder, "--robot", "panda", "--slice", "x_s", "beta",
                 "--samples", "1"]) == 2
    assert "not a design variable" in capsys.readouterr().err
