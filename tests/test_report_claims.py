"""The headline claims of paper 001 in summary.md (optdesign.study.report._claims)."""

from optdesign.study.report import _claims

PUBLISHED = {"ur5": {"M": 5.56e-4, "epsilon": 8.54}, "ur5p1": {"M": 1.97e-4, "epsilon": 3.23},
             "panda": {"M": 5.28e-4, "epsilon": 14.1}}


def _inputs(eps_ur5, infeasible_ur5):
    rows = {"ur5": {"M": 1.3e-4, "epsilon": eps_ur5}, "ur5p1": {"M": 0.3e-4, "epsilon": 61.0},
            "panda": {"M": 5.5e-4, "epsilon": 124.0}}
    grid = {k: [{"feasible": True}] * 48 for k in rows}
    grid["ur5"] = [{"feasible": i >= infeasible_ur5} for i in range(48)]
    records = {k: {"grid48": grid[k], "on_bound": []} for k in rows}
    return rows, records


def test_epsilon_claim_says_why_it_is_not_evaluable():
    """Rule: a claim on an undefined ε is reported as not evaluable, not silently dropped.

    The line names the robot and its number of grid points without a κ-feasible IK solution.
    """
    line = next(c for c in _claims(*_inputs(None, 11), PUBLISHED) if "ε smallest" in c)
    assert "not evaluable" in line and "ur5 (11 of 48 grid points" in line


def test_epsilon_claim_is_judged_when_every_epsilon_exists():
    """Rule: with every ε defined the ordering UR5+1 < UR5 < Panda is judged."""
    line = next(c for c in _claims(*_inputs(100.0, 0), PUBLISHED) if "ε smallest" in c)
    assert line.endswith("→ reproduced.")
