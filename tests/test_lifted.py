"""Lifted design NLP: optimality and feasibility checked by independent re-evaluation.

The start design is UR5+1 at x = (0.6, 0.3, −0.05, 0, 0, 0.15), where the nested evaluator
finds a κ-feasible solution for every one of the 21 points (checked below), so the nested
start is feasible for the lifted NLP and its M bounds the lifted optimum from above.
"""

from dataclasses import replace

import numpy as np
import pytest

from optdesign.errors import InputError
from optdesign.index import (
    condition_number,
    global_index,
    mu_tilde,
    probe_frame_jacobian,
    rayleigh_quotient,
)
from optdesign.kinematics.numeric import rotation_angle
from optdesign.optimize.lifted import LiftedProblem, LiftedSettings, lift
from optdesign.robots import Robot
from optdesign.study.config import load_study
from optdesign.study.evaluator import NestedEvaluator

X0 = np.array([0.6, 0.3, -0.05, 0.0, 0.0, 0.15])


@pytest.fixture(scope="module")
def evaluator():
    return NestedEvaluator(load_study("filippeschi2021_paper"), "ur5p1")


@pytest.fixture(scope="module")
def problem(evaluator):
    return LiftedProblem(evaluator.problem, evaluator.study.lifted)


@pytest.fixture(scope="module")
def start(evaluator):
    e = evaluator.evaluate(X0)
    assert e.all_feasible, "precondition: every point feasible at the start design"
    return e


@pytest.fixture(scope="module")
def result(evaluator, problem, start):
    return lift(evaluator, X0, problem)


def _robot(evaluator, x):
    _, design = evaluator.split(x)
    return Robot(evaluator.spec, design)


def test_optimum_satisfies_pose_bounds_limits_and_normalisation(evaluator, result):
    """Pose errors < 1e-8 by independent Pinocchio FK; bounds, limits, wᵀW_u w = 1, κ ≤ κ̃."""
    assert result.success, result.status
    ev, x, q = evaluator, result.x, result.q
    robot = _robot(ev, x)
    targets = ev.points.poses(x[:3])
    for i in range(len(q)):
        T = robot.fk(q[i])
        assert np.linalg.norm(T[:3, 3] - targets[i, :3, 3]) < 1e-8
        assert rotation_angle(targets[i, :3, :3].T @ T[:3, :3]) < 1e-8
    assert np.all(x >= ev.lower) and np.all(x <= ev.upper)
    assert np.all(q >= ev.joint_lower) and np.all(q <= ev.joint_upper)
    np.testing.assert_allclose(np.einsum("ij,j,ij->i", result.w, ev.w_u, result.w), 1.0,
                               atol=1e-9)
    kappa = np.array([condition_number(robot.jacobian(qi), ev.spec.length_scale) for qi in q])
    assert np.all(kappa < ev.kappa_max)
    np.testing.assert_allclose(result.kappa, kappa, rtol=1e-6)


def test_objective_is_global_index_at_returned_configurations(evaluator, result):
    """Optimality in w: the objective is Σ λ_i μ̃_i (optdesign.index) at the returned q."""
    ev = evaluator
    robot = _robot(ev, result.x)
    J_p = np.array([probe_frame_jacobian(robot.jacobian(qi), robot.fk(qi)[:3, :3])
                    for qi in result.q])
    mu = mu_tilde(J_p, ev.w_t, ev.w_u)
    np.testing.assert_allclose(result.mu, mu, rtol=1e-6)
    np.testing.assert_allclose(rayleigh_quotient(J_p, ev.w_t, ev.w_u, result.w), mu, rtol=1e-6)
    assert result.objective == pytest.approx(global_index(ev.points.lam, mu), rel=1e-6)


def test_lifted_optimum_improves_on_the_nested_start(evaluator, problem, start, result):
    """From a feasible nested start the lifted M can only go down; re-branching rounds too."""
    assert result.objective <= start.M
    more = lift(evaluator, X0, problem, rounds=3)
    assert more.success, more.status
    assert more.objective <= result.objective * (1 + 1e-9)
    objectives = [f for _, f in more.history]
    assert all(b <= a * (1 + 1e-9) for a, b in zip(objectives, objectives[1:]))


def test_nested_reevaluation_from_lifted_configurations_reproduces_m(evaluator, result):
    """Independent re-evaluation: the nested evaluator seeded with the lifted q finds M ≤ ours."""
    q_seed = np.clip(result.q, evaluator.joint_lower, evaluator.joint_upper)
    e = evaluator.evaluate(result.x, extra_seeds=q_seed)
    assert e.all_feasible
    assert e.M <= result.objective * (1 + 1e-6)


def test_ipopt_failure_is_a_recorded_outcome(evaluator):
    """An iteration limit (max_iter = 1) gives success False and IPOPT's status, no raise."""
    settings = replace(LiftedSettings(), max_iter=1)
    res = lift(evaluator, X0, LiftedProblem(evaluator.problem, settings))
    assert not res.success
    assert res.status == "Maximum_Iterations_Exceeded"
    assert res.iterations == 1


def test_start_with_nan_configurations_is_rejected(evaluator, problem):
    """A start with NaN joints (an infeasible nested point) is an input error, not a solve."""
    q0 = np.full((problem.N, problem.n), np.nan)
    with pytest.raises(InputError, match="finite"):
        problem.solve(X0, q0)


def test_closed_form_candidates_are_kappa_feasible_and_no_worse_than_the_seeds():
    """Rule: a closed-form candidate hits its target, has κ < κ̃ and μ̃ ≤ the seeds' best.

    The closed form enumerates all 8 UR5 branches, the seeds reach only some of them.
    """
    from optdesign.optimize.lifted import closed_form_best

    ev = NestedEvaluator(load_study("filippeschi2021_paper"), "ur5")
    x = np.array([0.55, 0.35, 0.0, 0.0, -0.05, 0.12, -1.0])
    e = ev.evaluate(x)
    assert e.feasible.sum() >= 10                 # the premise: a mostly reachable design
    mu_cf, q_cf = closed_form_best(ev, x)
    have = np.isfinite(mu_cf)
    assert (have | ~e.feasible).all()             # wherever a seed found a branch, so did it
    p_s, design = ev.split(x)
    robot = Robot(ev.spec, design)
    targets = ev.points.poses(p_s)
    for i in np.flatnonzero(have):
        T = robot.fk(q_cf[i])
        assert np.linalg.norm(T[:3, 3] - targets[i, :3, 3]) < 1e-9
        assert rotation_angle(targets[i, :3, :3].T @ T[:3, :3]) < 1e-9
        J = robot.jacobian(q_cf[i])
        assert condition_number(J, ev.spec.length_scale) < ev.kappa_max
        J_p = probe_frame_jacobian(J, T[:3, :3])
        assert mu_cf[i] == pytest.approx(mu_tilde(J_p, ev.w_t, ev.w_u), rel=1e-9)
    both = have & e.feasible
    assert (mu_cf[both] <= e.mu[both] * (1 + 1e-9)).all()
    assert (mu_cf[both] < e.mu[both] * (1 - 1e-6)).any()   # and better where seeds miss
    # the Panda has one too (q7 sweep): a candidate wherever the seeds found a branch
    ev_p = NestedEvaluator(load_study("filippeschi2021_paper"), "panda")
    x_p = np.array([0.4, 0.2, 0.0, 0.0, 0.0, 0.1])
    mu_p, _ = closed_form_best(ev_p, x_p)
    assert (np.isfinite(mu_p) | ~ev_p.evaluate(x_p).feasible).all()
