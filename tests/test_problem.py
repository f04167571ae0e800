"""The design problem (optdesign.problem) and the executors (optdesign.optimize.executor)."""

import operator

import numpy as np
import pytest

from optdesign.errors import InputError
from optdesign.optimize.executor import InProcessExecutor, LocalProcessPool, local_executor
from optdesign.problem import NON_FINITE_SHORTFALL, DesignProblem
from optdesign.study.config import load_study
from optdesign.study.evaluator import NestedEvaluator
from optdesign.study.problem import design_problem


@pytest.fixture(scope="module")
def study():
    return load_study("filippeschi2021_paper")


@pytest.fixture(scope="module")
def problem(study) -> DesignProblem:
    return design_problem(study, "ur5")


def test_problem_holds_the_study_settings_of_its_robot(study, problem):
    """Rule: a robot's problem has the study's bounds, W_u, penalty and the robot's κ̃, L."""
    lo, hi = study.bounds_of("ur5")
    assert problem.variables == study.variables("ur5")
    np.testing.assert_array_equal(problem.lower, lo)
    np.testing.assert_array_equal(problem.upper, hi)
    np.testing.assert_array_equal(problem.w_u, study.w_u)
    assert problem.penalty == study.penalty and problem.penalty_mode == study.penalty_mode
    assert problem.kappa_max == study.kappa_max.get("ur5", problem.spec.kappa_max)
    assert problem.length_scale == problem.spec.length_scale
    assert problem.n_points == 21 and problem.w_t.shape == (6,)
    assert problem.clearance is None  # the default study has no [clearance] table


def test_evaluator_reads_the_problem(study):
    """Rule: the nested evaluator's points, bounds, κ̃ and design vectors are its problem's."""
    ev = NestedEvaluator(study, "ur5")
    assert ev.points is ev.problem.points and ev.lower is ev.problem.lower
    assert ev.kappa_max == ev.problem.kappa_max
    x = (ev.lower + ev.upper) / 2
    assert ev.named(x) == ev.problem.named(x)
    np.testing.assert_array_equal(ev.vector(ev.named(x)), x)


def test_design_vector_round_trip_and_errors(problem):
    """Rule: split/vector/named round-trip; a wrong-length vector or missing name raises."""
    x = np.linspace(0.1, 0.7, len(problem.variables))
    p_s, design = problem.split(x)
    np.testing.assert_array_equal(p_s, x[:3])
    np.testing.assert_array_equal(problem.vector({**dict(zip(("x_s", "y_s", "z_s"), p_s)),
                                                  **design}), x)
    with pytest.raises(InputError, match="design vector"):
        problem.split(x[:-1])
    with pytest.raises(InputError, match="missing design values"):
        problem.vector({"x_s": 0.0})


def test_target_poses_move_with_the_base_position(problem):
    """Rule: the target poses at p_s are those at 0 translated by p_s, rotations unchanged."""
    p_s = np.array([0.5, -0.2, 0.1])
    T0, T = problem.target_poses(np.zeros(3)), problem.target_poses(p_s)
    np.testing.assert_array_equal(T[:, :3, :3], T0[:, :3, :3])
    np.testing.assert_allclose(T[:, :3, 3] - T0[:, :3, 3], np.broadcast_to(p_s, (21, 3)),
                               atol=1e-15)


def test_graded_shortfall_ranks_converged_before_failed_runs(problem):
    """Rule: shortfall 0 when feasible; any converged run ranks before any failed one."""
    k = problem.kappa_max
    ok = np.array([[True, False], [False, False], [True, True], [False, False]])
    kappa = np.array([[0.5 * k, np.inf], [np.inf, np.inf], [2 * k, 3 * k], [np.inf, np.inf]])
    pe = np.array([[0.0, 0.1], [0.2, 0.05], [0.0, 0.0], [np.nan, np.inf]])
    re = np.zeros_like(pe)
    s = problem.graded_shortfall(ok, kappa, pe, re)
    L = problem.length_scale
    np.testing.assert_allclose(s, [0.0, 1.0 + 0.05 / L, 1.0, NON_FINITE_SHORTFALL])
    penalty = problem.point_penalty(ok, kappa, pe, re)
    graded = problem.penalty_mode == "graded"
    np.testing.assert_allclose(penalty, problem.penalty * (1.0 + s) if graded
                               else np.full(4, problem.penalty))


def test_clearance_deficit_adds_to_the_shortfall(problem):
    """Rule: a negative proxy margin adds −margin/L; a NaN margin (not converged) adds 0."""
    kappa = np.array([0.5, 2.0]) * problem.kappa_max
    margin = np.array([-0.01, np.nan])
    s = problem.constraint_shortfall(kappa, margin)
    np.testing.assert_allclose(s, [0.01 / problem.length_scale, 1.0])


def test_executors_return_results_in_item_order():
    """Rule: in-process and process-pool executors give the same results, in item order."""
    items = [(k, k * k) for k in range(12)]
    expected = [k * k for k in range(12)]
    seen = []
    with InProcessExecutor() as ex:
        assert ex.map(operator.itemgetter, (1,), items, progress=seen.append) == expected
    assert sorted(seen) == expected
    with LocalProcessPool(2) as ex:
        assert ex.map(operator.itemgetter, (1,), items) == expected


def test_local_executor_rejects_a_non_positive_worker_count():
    """Rule: 0 workers is an InputError naming what was expected and what was found."""
    with pytest.raises(InputError, match="positive integer, got 0"):
        local_executor(0)
    assert isinstance(local_executor(1), InProcessExecutor)
