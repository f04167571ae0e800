"""Closed-form descent (optdesign.optimize.descent) and its refined branches."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import FIXTURE_RESULTS

from optdesign.config import REPO_ROOT
from optdesign.errors import ConfigError, InputError
from optdesign.ik.certify import (
    boundary_refined_best,
    certify,
    closed_form_table,
    window_candidates,
)
from optdesign.index import mu_kappa_at, torque_weights
from optdesign.kinematics.numeric import rotation_angle
from optdesign.optimize.descent import (
    SAME_WINDOW,
    closed_form_M,
    kick_designs,
    kicked_descent,
    local_cma,
    window_swaps,
)
from optdesign.optimize.settings import DescentSettings
from optdesign.robots import Robot
from optdesign.study.config import load_study
from optdesign.study.problem import design_problem

#: The paper study's records: the fixture copies of the committed optima.
RESULTS = FIXTURE_RESULTS / "filippeschi2021_paper"


def committed(robot_name):
    study = load_study("filippeschi2021_paper")
    pb = design_problem(study, robot_name)
    rec = json.loads((RESULTS / f"{robot_name}.json").read_text())
    x = pb.vector(rec["design"])
    p_s, design = pb.split(x)
    return pb, rec, Robot(pb.spec, design), pb.target_poses(p_s)


def test_refined_branches_reach_their_targets_and_are_kappa_feasible():
    """Rule: every refined candidate is an IK solution (1e-9) within the limits, κ < κ̃."""
    pb, _, robot, T = committed("ur5p1")
    mu, q = boundary_refined_best(robot, T, w_u=pb.w_u, kappa_max=pb.kappa_max)
    assert np.isfinite(mu).all()
    F = np.array([robot.fk(qi) for qi in q])
    assert np.abs(F[:, :3, 3] - T[:, :3, 3]).max() < 1e-9
    assert rotation_angle(np.swapaxes(F[:, :3, :3], -1, -2) @ T[:, :3, :3]).max() < 1e-9
    assert ((q >= robot.lower - 1e-12) & (q <= robot.upper + 1e-12)).all()
    mu2, kappa = mu_kappa_at(robot.geometry, q, torque_weights(robot.effort), pb.w_u,
                             robot.length_scale)
    np.testing.assert_allclose(mu2, mu, rtol=1e-9)
    assert (kappa < pb.kappa_max).all()


def test_refined_branches_are_never_worse_than_the_sweep_and_find_the_kappa_boundary():
    """Rule: the refined best is at most the sweep's best at every point.

    And below it where a point's optimum lies on its κ̃ boundary between two sweep values
    (the committed UR5+1 design has such points: the reason for the refinement).
    """
    pb, _, robot, T = committed("ur5p1")
    grid = np.linspace(robot.lower[6], robot.upper[6], 721)
    _, valid, mu_g, kappa_g = closed_form_table(robot, T, w_u=pb.w_u, theta7=grid)
    sweep = np.where(valid & (kappa_g < pb.kappa_max), mu_g, np.inf).min(axis=1)
    mu, _ = boundary_refined_best(robot, T, w_u=pb.w_u, kappa_max=pb.kappa_max,
                                  grid_points=721)
    assert (mu <= sweep).all()
    assert (mu < sweep * (1 - 1e-3)).sum() >= 3


def test_refined_branches_of_the_ur5_are_the_exact_closed_form_optimum():
    """Rule: without redundancy the refinement is the certification's closed-form best."""
    pb, _, robot, T = committed("ur5")
    mu, q = boundary_refined_best(robot, T, w_u=pb.w_u, kappa_max=pb.kappa_max)
    cert = certify(robot, T, np.zeros(len(T)), kappa_max=pb.kappa_max, w_u=pb.w_u)
    np.testing.assert_array_equal(mu, cert.mu_closed_form)
    np.testing.assert_array_equal(q, cert.q_closed_form)


def test_closed_form_M_of_the_ur5_is_the_committed_M():
    """Rule: M_cf is eq. 9 over the exact closed-form optimum of every point.

    So at the committed UR5 design (every point certified best) it equals the committed M.
    """
    pb, rec, _, _ = committed("ur5")
    assert rec["certification"]["found_best_count"] == len(rec["points"])
    assert closed_form_M(pb, pb.vector(rec["design"])) == pytest.approx(rec["M"], rel=1e-9)
    with pytest.raises(InputError):
        closed_form_M(design_problem(load_study("filippeschi2021_paper"), "ur5p1"),
                      np.zeros(6))


def test_local_cma_improves_a_smooth_function_and_never_returns_worse_than_its_start():
    """Rule: the local CMA-ES returns its best design, or the start when nothing beat it."""
    lo, hi = np.zeros(3), np.ones(3)
    f = lambda x: float(np.sum((x - 0.3) ** 2))  # noqa: E731
    s = DescentSettings(cma_evaluations=600, cma_sigma=0.1, cma_popsize=8)
    x, fx, n = local_cma(f, np.full(3, 0.6), lo, hi, s, seed=1)
    assert fx < 1e-6 and np.abs(x - 0.3).max() < 1e-3 and n <= 600 + 8 + 1
    spike = lambda x: 0.0 if np.allclose(x, 0.6) else 1.0  # noqa: E731
    x, fx, _ = local_cma(spike, np.full(3, 0.6), lo, hi, s, seed=1)
    assert fx == 0.0 and np.allclose(x, 0.6)
    a = local_cma(f, np.full(3, 0.6), lo, hi, s, seed=4)
    b = local_cma(f, np.full(3, 0.6), lo, hi, s, seed=4)
    np.testing.assert_array_equal(a[0], b[0])


@pytest.mark.parametrize("old, new, key", [
    ("elites = 4\n", "elites = -1\n", "descent.elites"),
    ("cma_sigma = 0.03", "cma_sigma = 2.0", "descent.cma_sigma"),
    ("grid_points = 721", "grid_points = 1", "descent.grid_points"),
    ("bisections = 40", "bisect = 40", "descent.bisect"),
    ("swap_near = 1.3", "swap_near = 1.0", "descent.swap_near"),
    ("swap_per_point = 3", "swap_per_point = 0", "descent.swap_per_point"),
    ("swap_solves = 200", "swap_solves = 2.5", "descent.swap_solves"),
    ("kick_passes = 3", "kick_passes = -1", "descent.kick_passes"),
    ("kick_fraction = 0.05", "kick_fraction = 0.6", "descent.kick_fraction"),
])
def test_invalid_descent_table_names_file_and_key(tmp_path, old, new, key):
    """Rule: an invalid ``[descent]`` raises ConfigError naming the file and the key."""
    text = (REPO_ROOT / "studies" / "filippeschi2021_paper.toml").read_text()
    assert text.count(old) == 1
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new))
    with pytest.raises(ConfigError) as err:
        load_study(p)
    assert err.value.key == key and str(p) in str(err.value)


def test_window_candidates_are_ik_solutions_and_cover_the_sweeps_best():
    """Rule: every window candidate is an IK solution (1e-9) within the limits.

    Feasible ones have κ < κ̃, the near-feasible dips κ̃ ≤ κ < near · κ̃; each point's best
    feasible candidate is its sweep's best (a window's candidate is its least μ̃).
    """
    pb, _, robot, T = committed("ur5p1")
    near, G = 1.3, 91
    cands = window_candidates(robot, T, w_u=pb.w_u, kappa_max=pb.kappa_max, grid_points=G,
                              near=near)
    q = np.array([c.q for c in cands])
    F = np.array([robot.fk(qi) for qi in q])
    Tc = T[[c.point for c in cands]]
    assert np.abs(F[:, :3, 3] - Tc[:, :3, 3]).max() < 1e-9
    assert rotation_angle(np.swapaxes(F[:, :3, :3], -1, -2) @ Tc[:, :3, :3]).max() < 1e-9
    assert ((q >= robot.lower - 1e-12) & (q <= robot.upper + 1e-12)).all()
    mu, kappa = mu_kappa_at(robot.geometry, q, torque_weights(robot.effort), pb.w_u,
                            robot.length_scale)
    np.testing.assert_allclose(mu, [c.mu for c in cands], rtol=1e-9)
    feas = np.array([c.feasible for c in cands])
    assert (kappa[feas] < pb.kappa_max).all()
    assert ((kappa[~feas] >= pb.kappa_max) & (kappa[~feas] < near * pb.kappa_max)).all()
    assert (~feas).any()  # the committed optimum has points near their κ̃ boundary
    grid = np.linspace(robot.lower[6], robot.upper[6], G)
    _, valid, mu_g, kappa_g = closed_form_table(robot, T, w_u=pb.w_u, theta7=grid)
    sweep = np.where(valid & (kappa_g < pb.kappa_max), mu_g, np.inf).min(axis=1)
    best = np.full(len(T), np.inf)
    for c in cands:
        if c.feasible:
            best[c.point] = min(best[c.point], c.mu)
    np.testing.assert_array_equal(best, sweep)


def test_window_candidates_of_the_ur5_are_its_branches_below_near_kappa():
    """Rule: without redundancy a window is a branch within the limits, κ < near · κ̃."""
    pb, _, robot, T = committed("ur5")
    cands = window_candidates(robot, T, w_u=pb.w_u, kappa_max=pb.kappa_max, near=1.3)
    _, valid, _, kappa = closed_form_table(robot, T, w_u=pb.w_u)
    assert len(cands) == int((valid & (kappa < 1.3 * pb.kappa_max)).sum())
    assert sum(c.feasible for c in cands) == int((valid & (kappa < pb.kappa_max)).sum())


def test_window_swaps_bring_a_point_back_to_its_better_window():
    """Rule: window swaps never raise M, and undo a point moved to a worse window.

    From the committed UR5+1 optimum, each of its three most-weighted points (λ μ̃) in
    turn is moved to its worst other feasible window and the lifted NLP re-solved (M
    higher). Within 30 solves the swaps must lower M every time, and return to the
    committed M (1e-4 relative) or below it at least once: a moved point also moves the
    design, which
    can close the point's old window or open a path to another optimum, so not every
    perturbation comes back.
    """
    from optdesign.optimize.lifted import LiftedProblem

    study = load_study("filippeschi2021_paper")
    pb, rec, robot, T = committed("ur5p1")
    lp = LiftedProblem(pb, study.lifted)
    x = pb.vector(rec["design"])
    q_opt = np.array([p["q"] for p in rec["points"]])
    cands = window_candidates(robot, T, w_u=pb.w_u, kappa_max=pb.kappa_max)
    s = DescentSettings(swap_solves=30)
    back = 0
    for i in np.argsort(-pb.points.lam * np.array([p["mu"] for p in rec["points"]]))[:3]:
        other = [c for c in cands if c.point == i and c.feasible
                 and np.abs(np.angle(np.exp(1j * (c.q - q_opt[i])))).max() >= SAME_WINDOW]
        assert other, f"point {i} has another feasible window"
        q = q_opt.copy()
        q[i] = max(other, key=lambda c: c.mu).q
        start = lp.solve(x, q)
        assert start.success and start.objective > rec["M"] * (1 + 1e-3), i
        res, solves, taken = window_swaps(lp, start, s)
        assert solves <= 30 and taken >= 1 and res.objective < start.objective, i
        back += res.objective <= rec["M"] * (1 + 1e-4)  # back, or on to a better optimum
    assert back >= 1, back


def test_kick_designs_move_one_variable_by_the_fraction_within_the_bounds():
    """Rule: each kick moves exactly one variable by ± fraction of its range, clipped.

    A variable on its lower bound has no "−" kick (the bound leaves it in place), one near
    its upper bound is clipped to it; the order is variable 0 −, 0 +, 1 −, …; a fraction
    outside (0, 0.5] is refused.
    """
    lo, hi = np.array([0.0, -1.0, 10.0]), np.array([1.0, 1.0, 20.0])
    x = np.array([0.0, 0.98, 15.0])
    kicks = kick_designs(x, lo, hi, 0.05)
    assert [k for k, _ in kicks] == [(0, 1), (1, -1), (1, 1), (2, -1), (2, 1)]
    for (k, sign), xk in kicks:
        others = np.arange(3) != k
        np.testing.assert_array_equal(xk[others], x[others])
        assert lo[k] <= xk[k] <= hi[k]
    np.testing.assert_allclose([xk[k] for (k, _), xk in kicks],
                               [0.05, 0.88, 1.0, 14.5, 15.5], atol=1e-12)
    for bad in (0.0, 0.51):
        with pytest.raises(InputError):
            kick_designs(x, lo, hi, bad)


def test_a_design_kick_crosses_from_the_ur5p1s_other_funnel_to_the_best_known_optimum():
    """Rule: a kick of 5 % of one range reaches the funnel no one-point swap reaches.

    With window swaps but no design kicks, seeds 2 and 3 of the robustness benchmark ended
    in another funnel of the UR5+1 (x_s ≈ 0.381 m against 0.353 m; the fixture
    ``tests/fixtures/ur5p1_funnels.json`` keeps seed 2's design). From that design on its best
    windows (the fixed point there: M ≥ 1.05 × the best known M), the kicks of
    ``kick_designs`` at the default study's fraction include one (y_G − 5 %) whose kicked
    descent returns the best known M (1e-4 relative: the M every seed reached with the
    kicks, the fixture's ``best_M``); each kicked descent's result is a converged lifted
    solve.
    """
    from optdesign.optimize.descent import _fixed_point
    from optdesign.optimize.lifted import LiftedProblem
    from optdesign.study.run import make_evaluator

    study = load_study("filippeschi2021_paper")
    ev = make_evaluator(study, "ur5p1")
    pb = ev.problem
    lp = LiftedProblem(pb, study.lifted)
    funnels = json.loads((Path(__file__).parent / "fixtures" / "ur5p1_funnels.json").read_text())
    assert funnels["variables"] == list(pb.variables), "precondition: the fixture's variables"
    best = funnels["best_M"]
    x2 = np.array(funnels["other_funnel"]["x"])
    s = study.descent
    p_s, design = pb.split(x2)
    mu, q = boundary_refined_best(Robot(pb.spec, design), pb.target_poses(p_s), w_u=pb.w_u,
                                  kappa_max=pb.kappa_max, grid_points=s.grid_points,
                                  bisections=s.bisections)
    assert np.isfinite(mu).all()
    base, _ = _fixed_point(ev, lp, lp.solve(x2, q), s)
    assert base.success and base.objective > 1.05 * best
    kicks = dict(kick_designs(base.x, pb.lower, pb.upper, s.kick_fraction))
    y_G = pb.variables.index("y_G")
    out = kicked_descent(ev, lp, base, kicks[(y_G, -1)], (y_G, -1), s)
    assert out.result.success and out.kick == (y_G, -1)
    assert out.result.objective == pytest.approx(best, rel=1e-4)
