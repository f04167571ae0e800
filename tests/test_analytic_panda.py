"""Closed-form Panda IK over a q7 sweep (optdesign.ik.analytic_panda, optdesign.ik.certify).

Every random draw is seeded; each test's docstring states the rule it checks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import optdesign
from optdesign.errors import InputError
from optdesign.ik import solve_ik
from optdesign.ik.analytic_panda import PANDA_PAPER_DH, panda_fk6, panda_ik6
from optdesign.ik.certify import certify, closed_form_solutions, panda_parameters
from optdesign.index import W_U_PROBE, mu_kappa_at, torque_weights
from optdesign.kinematics.numeric import fk_jacobian_batch, rotation_angle
from optdesign.robots import load_robot

DESIGN = {"x_G": 0.02, "y_G": 0.07, "z_G": 0.15}
GRID = 91


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", DESIGN)


def _targets(robot, rng, n):
    Q = robot.random_configurations(n, rng)
    return Q, fk_jacobian_batch(robot.geometry, Q)[0]


def _pose_errors(robot, q, valid, T):
    Tq = fk_jacobian_batch(robot.geometry, np.where(valid[..., None], q, 0.0))[0]
    pe = np.linalg.norm(Tq[..., :3, 3] - T[:, None, :3, 3], axis=-1)
    re = rotation_angle(np.swapaxes(T[:, None, :3, :3], -1, -2) @ Tq[..., :3, :3])
    return pe[valid], re[valid]


def test_every_branch_reproduces_its_target_within_the_limits(panda, rng):
    """Rule: every branch of the q7 sweep reproduces its target to 1e-9, within the limits.

    Position [m] and rotation angle [rad]; every target has at least one branch.
    """
    _, T = _targets(panda, rng, 60)
    q, valid = closed_form_solutions(panda, T)
    assert q.shape == (60, 8 * GRID, 7) and valid.shape == (60, 8 * GRID)
    pe, re = _pose_errors(panda, q, valid, T)
    assert valid.any(axis=1).all()
    assert pe.max() < 1e-9 and re.max() < 1e-9
    qv = q[valid]
    assert ((qv >= panda.lower) & (qv <= panda.upper)).all()
    assert np.isnan(q[~valid]).all()


def test_six_joint_solver_inverts_its_own_fk():
    """Rule: panda_ik6 inverts panda_fk6: one branch is q (mod 2π), all reproduce the pose.

    Frame-6 pose to 1e-12 for each of the eight algebraic branches.
    """
    rng = np.random.default_rng(7)
    q = rng.uniform(-np.pi, np.pi, size=(200, 6))
    q[:, 3] = rng.uniform(-3.0, -0.1, 200)            # away from q4 = 0 (w = 0)
    T = panda_fk6(q, **PANDA_PAPER_DH)
    sol, valid = panda_ik6(T, **PANDA_PAPER_DH)
    Tb = panda_fk6(np.where(valid[..., None], sol, 0.0), **PANDA_PAPER_DH)
    assert np.abs(Tb - T[:, None])[valid].max() < 1e-12
    d = np.abs((sol - q[:, None] + np.pi) % (2 * np.pi) - np.pi).max(axis=-1)
    assert (np.where(valid, d, np.inf).min(axis=1) < 1e-8).all()


def test_original_configuration_is_a_branch_at_its_own_q7(panda, rng):
    """Rule: with the true q7 in the grid, the original configuration is a branch (1e-8)."""
    Q, T = _targets(panda, rng, 80)
    q, valid = closed_form_solutions(panda, T, theta7=Q[:, 6])
    n = len(Q)
    q = q.reshape(n, n, 8, 7)[np.arange(n), np.arange(n)]
    valid = valid.reshape(n, n, 8)[np.arange(n), np.arange(n)]
    d = np.where(valid, np.abs(q - Q[:, None]).max(axis=-1), np.inf).min(axis=1)
    assert d.max() < 1e-8


def _continuation(robot, T1, q0, t_end, steps=32):
    """Follow the branch through ``q0`` in q7 from ``q0[6]`` to ``t_end`` (None if it ends)."""
    cur = q0
    for t in np.linspace(q0[6], t_end, steps + 1)[1:]:
        qa, va = closed_form_solutions(robot, T1[None], theta7=np.array([t]))
        d = np.where(va[0], np.abs(qa[0] - cur).max(axis=-1), np.inf)
        b = int(np.argmin(d))
        if not np.isfinite(d[b]) or d[b] > 0.5:
            return None
        cur = qa[0, b]
    return cur


def _on_grid_up_to_one_step(robot, T, Q):
    """Per configuration: 'grid', 'ends' or 'MISSING' (on the default grid up to one step).

    'grid' if its branch continued to a neighbouring grid value of q7 (over less than one grid
    step) is one of the grid's branches there, 'ends' if the branch leaves the limits (or the
    valid set) before both neighbours, 'MISSING' otherwise.
    """
    grid = np.linspace(robot.lower[6], robot.upper[6], GRID)
    q, valid = closed_form_solutions(robot, T)
    qg, vg = q.reshape(len(T), GRID, 8, 7), valid.reshape(len(T), GRID, 8)
    out = []
    for i in range(len(T)):
        j = int(np.clip(np.searchsorted(grid, Q[i, 6]), 1, GRID - 1))
        kind = "ends"
        for k in sorted((j - 1, j), key=lambda k: abs(grid[k] - Q[i, 6])):
            end = _continuation(robot, T[i], Q[i], grid[k])
            if end is None:
                continue
            d = np.where(vg[i, k], np.abs(qg[i, k] - end).max(axis=-1), np.inf).min()
            kind = "grid" if d < 1e-9 else "MISSING"
            break
        out.append(kind)
    return np.array(out)


def test_original_configuration_is_on_the_grid_up_to_one_grid_step(panda):
    """Rule: the original configuration is on the default q7 grid's branches up to one step.

    Its self-motion continued to a neighbouring grid value of q7 is a grid branch, unless that
    self-motion leaves the joint limits within the step (allowed for ≤ 5 % of the targets).
    """
    rng = np.random.default_rng(11)
    Q, T = _targets(panda, rng, 60)
    kind = _on_grid_up_to_one_step(panda, T, Q)
    assert not (kind == "MISSING").any()
    assert (kind == "ends").mean() <= 0.05


def test_dls_solution_is_among_the_branches_up_to_the_grid_step(panda):
    """Rule: a DLS solution (solve_ik) is among the branches up to the q7 grid step.

    It is a closed-form branch at its own q7 to 1e-5 rad (the DLS solution meets the pose to
    1e-9 only, which near a singular posture leaves joint differences of order 1e-6), and on
    the default q7 grid up to one grid step as in the rule above.
    """
    rng = np.random.default_rng(12)
    _, T = _targets(panda, rng, 60)
    res = solve_ik(panda, T)
    i, s = np.nonzero(res.success)
    first = np.unique(i, return_index=True)[1]
    i, s = i[first], s[first]
    Q = res.q[i, s]
    T = T[i]
    n = len(Q)
    q, valid = closed_form_solutions(panda, T, theta7=Q[:, 6])
    q = q.reshape(n, n, 8, 7)[np.arange(n), np.arange(n)]
    valid = valid.reshape(n, n, 8)[np.arange(n), np.arange(n)]
    d = np.where(valid, np.abs(q - Q[:, None]).max(axis=-1), np.inf).min(axis=1)
    assert d.max() < 1e-5
    kind = _on_grid_up_to_one_step(panda, T, Q)
    assert not (kind == "MISSING").any()
    assert (kind == "ends").mean() <= 0.05


def test_certification_of_the_panda_finds_the_best_branch(panda, rng):
    """Rule: certify() works for the Panda: found_best for the optimum, not for 1 % worse.

    Same dataclass as for the UR5; no branch where none is κ-feasible.
    """
    _, T = _targets(panda, rng, 21)
    q, valid = closed_form_solutions(panda, T)
    mu, kappa = mu_kappa_at(panda.geometry, np.where(valid[..., None], q, 0), torque_weights(
        panda.effort), W_U_PROBE, panda.length_scale)
    mu = np.where(valid & (kappa < panda.kappa_max), mu, np.inf)
    best = certify(panda, T, mu.min(axis=1), kappa_max=panda.kappa_max, w_u=W_U_PROBE)
    ok = np.isfinite(best.mu_closed_form)
    assert ok.sum() >= 15 and best.found_best[ok].all()
    assert best.q_closed_form.shape == (21, 7) and np.isnan(best.q_closed_form[~ok]).all()
    assert (best.n_feasible == (np.isfinite(mu)).sum(axis=1)).all()
    worse = certify(panda, T, mu.min(axis=1) * 1.01, kappa_max=panda.kappa_max, w_u=W_U_PROBE)
    assert not worse.found_best[ok].any()


def test_closed_form_is_detected_by_structure_not_name(tmp_path, rng):
    """Rule: the closed form is detected by the chain's structure, not by its name.

    A Panda table under another name with another d5 has one (with that d5, branches exact to
    1e-9); a table with another twist, the 8-DOF Panda on an axis and the PA10 have none
    (InputError).
    """
    robot = load_robot("panda", DESIGN)
    assert panda_parameters(robot) == pytest.approx(PANDA_PAPER_DH)
    src = (Path(optdesign.__file__).parents[1] / "robots" / "panda.toml").read_text()
    longer = tmp_path / "arm7.toml"
    longer.write_text(src.replace('name = "panda"', 'name = "arm7"')
                      .replace("d = 0.384", "d = 0.420"))
    arm = load_robot(longer, DESIGN)
    assert panda_parameters(arm)["d5"] == pytest.approx(0.42)
    _, T = _targets(arm, rng, 10)
    q, valid = closed_form_solutions(arm, T, theta7=np.linspace(-2, 2, 9))
    pe, re = _pose_errors(arm, q, valid, T)
    assert valid.any() and pe.max() < 1e-9 and re.max() < 1e-9
    twisted = tmp_path / "twisted.toml"
    rows = src.split("[[joints]]")
    rows[6] = rows[6].replace("alpha_deg = 90.0", "alpha_deg = -90.0")
    twisted.write_text("[[joints]]".join(rows))
    for path in (twisted, "panda_axis", "pa10"):
        with pytest.raises(InputError, match="closed form"):
            closed_form_solutions(load_robot(path), np.eye(4)[None])


def test_bad_input_raises_input_error(panda):
    """Rule: malformed targets (shape, not rigid) and a malformed q7 grid raise InputError."""
    T = fk_jacobian_batch(panda.geometry, np.zeros((1, 7)) + panda.lower * 0.5)[0]
    with pytest.raises(InputError, match="shape"):
        closed_form_solutions(panda, T[:, :3, :])
    bad = T.copy()
    bad[0, 0, 0] += 0.1
    with pytest.raises(InputError, match="rigid"):
        closed_form_solutions(panda, bad)
    for grid in (np.array([np.nan]), np.zeros((2, 2)), np.array([])):
        with pytest.raises(InputError, match="grid"):
            closed_form_solutions(panda, T, theta7=grid)


def test_branches_agree_with_eaik_with_q7_fixed(panda):
    """Rule: at a fixed q7 our in-limit branches are EAIK's in-limit solutions (mod 2π, 1e-7).

    EAIK (independent, subproblem decomposition) solves the Panda with joint 7 locked, from
    the joint axes and offsets of our chain at q = 0; its pose is the flange's with the
    zero-configuration flange orientation taken out.
    """
    hp = pytest.importorskip("eaik.IK_HP", reason="EAIK not installed (pip install eaik)")
    g = panda.geometry
    F, H, O = np.eye(4), [], []
    for i in range(7):
        F = F @ g.placements[i]
        H.append(F[:3, 2].copy())
        O.append(F[:3, 3].copy())
    flange = F @ g.flange
    P = [O[0]] + [O[i] - O[i - 1] for i in range(1, 7)] + [flange[:3, 3] - O[6]]
    tip_in_flange = np.linalg.inv(g.flange) @ g.tip
    rng = np.random.default_rng(8)
    for q7 in (-2.0, 0.7):
        bot = hp.HPRobot(np.array(H), np.array(P), fixed_axes=[(6, q7)])
        Q = panda.random_configurations(50, rng)
        Q[:, 6] = q7
        T = fk_jacobian_batch(g, Q)[0]
        ours, valid = closed_form_solutions(panda, T, theta7=np.array([q7]))
        for i in range(len(T)):
            Tf = T[i] @ np.linalg.inv(tip_in_flange)
            Tf[:3, :3] = Tf[:3, :3] @ flange[:3, :3].T
            sol = bot.IK(Tf)
            theirs = np.array(sol.Q).reshape(-1, 7)[~np.array(sol.is_LS, dtype=bool)]
            theirs = panda.lower + np.mod(theirs - panda.lower, 2 * np.pi)
            theirs = theirs[(theirs <= panda.upper).all(axis=1)]
            mine = ours[i][valid[i]]
            same = np.abs(theirs[:, None] - mine[None]).max(axis=-1) < 1e-7
            assert len(mine) and same.any(axis=0).all() and same.any(axis=1).all(), i
