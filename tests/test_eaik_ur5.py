"""Cross-check of the closed-form UR5 IK (optdesign.ik.analytic_ur5) against EAIK.

EAIK (Ostermeier et al., ``pip install eaik``, in the ``test`` extra) solves the same
standard-DH chain by an independent method: decomposition into Paden–Kahan subproblems.
Every random draw is seeded; each test's docstring states the rule it checks.
"""

from __future__ import annotations

import numpy as np
import pytest

from optdesign.ik.analytic_ur5 import UR5_PAPER_DH, ur5_fk, ur5_ik

eaik_dh = pytest.importorskip("eaik.IK_DH", reason="EAIK not installed (pip install eaik)")

TOL_Q = 1e-7  # [rad], two solutions are the same branch
TOL_T = 1e-9  # pose reproduction


def _eaik_robot(par):
    alpha = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
    a = np.array([0.0, par["a2"], par["a3"], 0.0, 0.0, 0.0])
    d = np.array([par["d1"], 0.0, 0.0, par["d4"], par["d5"], par["d6"]])
    return eaik_dh.DhRobot(alpha, a, d)


def _eaik_solutions(bot, T):
    """EAIK's exact solutions of pose T (its least-squares ones are not solutions)."""
    sol = bot.IK(T)
    Q = np.array(sol.Q).reshape(-1, 6)
    return Q[~np.array(sol.is_LS, dtype=bool).reshape(-1)]


def _same(a, b):
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi).max() < TOL_Q


@pytest.mark.parametrize("d6", [UR5_PAPER_DH["d6"], 0.05, 0.2])
def test_every_eaik_solution_is_one_of_ours_and_vice_versa(d6):
    """Rule: on random poses, EAIK's and our UR5 branch sets agree modulo 2π (1e-7 rad).

    Poses are FK of configurations uniform in (−π, π]⁶ (the UR5's stock d6 and two other
    d6 of the UR5 variants); both engines' solutions reproduce the pose to 1e-9.
    """
    par = dict(UR5_PAPER_DH, d6=d6)
    bot = _eaik_robot(par)
    rng = np.random.default_rng(20210108)
    Q = rng.uniform(-np.pi, np.pi, size=(300, 6))
    T = ur5_fk(Q, **par)
    assert np.abs(bot.fwdKin(Q[0]) - T[0]).max() < 1e-12       # the same chain
    ours, valid = ur5_ik(T, **par)
    for i in range(len(T)):
        mine = ours[i][valid[i]]
        theirs = _eaik_solutions(bot, T[i])
        assert len(theirs) > 0
        assert np.abs(ur5_fk(theirs, **par) - T[i]).max() < TOL_T
        assert np.abs(ur5_fk(mine, **par) - T[i]).max() < TOL_T
        for q in theirs:
            assert any(_same(q, m) for m in mine), (i, q)
        for m in mine:
            assert any(_same(m, q) for q in theirs), (i, m)


def test_unreachable_poses_have_no_solution_in_either():
    """Rule: a pose out of reach has no exact solution in EAIK and no valid branch in ours."""
    par = dict(UR5_PAPER_DH)
    bot = _eaik_robot(par)
    rng = np.random.default_rng(3)
    T = ur5_fk(rng.uniform(-np.pi, np.pi, size=(20, 6)), **par)
    u = rng.normal(size=(20, 3))
    T[:, :3, 3] = 2.0 * u / np.linalg.norm(u, axis=1, keepdims=True)   # 2 m: beyond ~1 m reach
    _, valid = ur5_ik(T, **par)
    assert not valid.any()
    assert all(len(_eaik_solutions(bot, t)) == 0 for t in T)
