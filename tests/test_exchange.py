"""Branch exchange: other IK branches of the same targets, kept only if M drops.

Candidates are other closed-form IK branches of the same targets, and the descent keeps
only exchanges that lower the re-verified M.

The start is a UR5 design near a basin-hopping optimum of the default study (M = 1.3003e-4,
hard-coded as ``X0``: one seed's optimum of ``optdesign bench robustness``), lifted once
from there.
"""

from dataclasses import replace

import numpy as np
import pytest

from optdesign.errors import ConfigError, InputError
from optdesign.optimize.exchange import (
    ExchangeSettings,
    exchange_candidates,
    exchange_descent,
)
from optdesign.optimize.lifted import LiftedProblem, lift
from optdesign.robots import Robot
from optdesign.study.config import load_study
from optdesign.study.evaluator import NestedEvaluator
from optdesign.study.run import reverified

X0 = np.array([0.6569, 0.1, -0.3916, 0.0145, 0.1178, 0.0574, 2.0358])

#: The ``[exchange]`` table added to the default study to make an exchange study.
EXCHANGE_TABLE = """
[exchange]
elites = 2
elite_distance = 0.1
candidates = 40
kappa_relax = 1.5
min_joint_change = 0.3   # rad
max_exchanges = 40
rebranch_within = 1.0
rtol = 1e-6
"""


def exchange_study_text() -> str:
    """The paper's problem with the method ``exchange`` and :data:`EXCHANGE_TABLE`."""
    text = load_study("filippeschi2021_paper").path.read_text()
    methods = 'methods = ["nested", "lifted", "hopping"]'
    assert methods in text, "precondition: the paper study's methods line"
    return (text.replace(methods, 'methods = ["nested", "lifted", "hopping", "exchange"]')
            + EXCHANGE_TABLE)


@pytest.fixture(scope="module")
def evaluator():
    return NestedEvaluator(load_study("filippeschi2021_paper"), "ur5")


@pytest.fixture(scope="module")
def problem(evaluator):
    return LiftedProblem(evaluator.problem, evaluator.study.lifted)


@pytest.fixture(scope="module")
def start(evaluator, problem):
    res = lift(evaluator, X0, problem, rounds=8)
    assert res.success, "precondition: the lifted start converges"
    return res


def M_of(evaluator):
    return lambda r: reverified(evaluator, r)["M_reverified"]


def test_candidates_are_other_branches_of_the_same_targets_cheapest_first(evaluator, start):
    """Rule: candidates are other branches of the same targets, cheapest first.

    Every candidate reaches its point's target (FK to 1e-9), lies within the joint
    limits, differs from the point's configuration by more than min_joint_change, has
    κ < kappa_relax · κ̃, and the list is sorted by μ̃_ib − μ̃_i.
    """
    from optdesign.index import condition_number

    s = ExchangeSettings()
    cands = exchange_candidates(evaluator, start.x, start.q, start.mu, s)
    assert cands, "a UR5 design has other branches"
    p_s, design = evaluator.problem.split(start.x)
    robot = Robot(evaluator.spec, design)
    targets = evaluator.problem.target_poses(p_s)
    costs = [c[0] for c in cands]
    assert costs == sorted(costs)
    for dmu, i, q in cands:
        np.testing.assert_allclose(robot.fk(q), targets[i], atol=1e-9)
        assert np.all(q >= evaluator.joint_lower) and np.all(q <= evaluator.joint_upper)
        d = np.arctan2(np.sin(q - start.q[i]), np.cos(q - start.q[i]))
        assert np.max(np.abs(d)) > s.min_joint_change
        kappa = condition_number(robot.jacobian(q)[None], evaluator.spec.length_scale)[0]
        assert kappa < s.kappa_relax * evaluator.kappa_max * (1 + 1e-9)


def test_descent_keeps_only_improving_exchanges_and_reports_the_reverified_m(evaluator, problem,
                                                                           start):
    """Rule: M never rises, and the outcome's M is the re-verified one.

    Each kept exchange lowers M by more than rtol; the outcome's M is the nested
    evaluator's re-verified M of the returned design.
    """
    s = ExchangeSettings(candidates=12, max_exchanges=2)
    out = exchange_descent(evaluator, problem, start, M_of(evaluator), s)
    assert out.M <= out.M_start
    assert out.M == pytest.approx(M_of(evaluator)(out.result), rel=1e-12)
    before = out.M_start
    for e in out.exchanges:
        assert e.M_before == before and e.M_after < e.M_before * (1 - s.rtol)
        before = e.M_after
    assert out.solves >= len(out.exchanges)
    assert out.stopped in ("optimal", "max_exchanges")
    if out.stopped == "max_exchanges":
        assert len(out.exchanges) == s.max_exchanges


def test_descent_is_deterministic(evaluator, problem, start):
    """Rule: no random numbers: the same start gives the same design and M."""
    s = ExchangeSettings(candidates=4, max_exchanges=1)
    a = exchange_descent(evaluator, problem, start, M_of(evaluator), s)
    b = exchange_descent(evaluator, problem, start, M_of(evaluator), s)
    assert a.M == b.M and np.array_equal(a.result.x, b.result.x)


def test_a_failed_start_is_refused(evaluator, problem, start):
    """Rule: the descent starts only from a converged lifted result."""
    with pytest.raises(InputError):
        exchange_descent(evaluator, problem, replace(start, success=False), M_of(evaluator),
                         ExchangeSettings())


def test_a_candidate_whose_solve_raises_is_skipped_not_fatal(evaluator, problem, start):
    """Rule: one candidate on which IPOPT raises (SolverError) does not end the descent.

    The first candidate's solve raises; the descent goes on with the others and counts the
    failed one among its solves.
    """
    from optdesign.errors import SolverError

    class FirstSolveRaises:
        def __init__(self, inner):
            self.inner, self.calls = inner, 0

        def solve(self, *a, **k):
            self.calls += 1
            if self.calls == 1:
                raise SolverError("ipopt", "exception", "injected")
            return self.inner.solve(*a, **k)

        def __getattr__(self, name):
            return getattr(self.inner, name)

    s = ExchangeSettings(candidates=3, max_exchanges=1)
    wrapped = FirstSolveRaises(problem)
    out = exchange_descent(evaluator, wrapped, start, M_of(evaluator), s)
    assert wrapped.calls >= 2, "the descent stopped at the failing candidate"
    assert out.solves >= 2 and out.M <= M_of(evaluator)(start)


@pytest.mark.parametrize("kw", [dict(elites=0), dict(candidates=0), dict(kappa_relax=0.9),
                                dict(min_joint_change=0.0), dict(elite_distance=1.5),
                                dict(rebranch_within=-0.1), dict(max_exchanges=0)])
def test_bad_settings_raise_input_error(kw):
    """Rule: settings outside their ranges are refused with InputError."""
    with pytest.raises(InputError):
        ExchangeSettings(**kw)


@pytest.mark.parametrize("edit, key", [
    (lambda t: t.replace("candidates = 40", "candidates = 0"), "exchange.candidates"),
    (lambda t: t.replace("kappa_relax = 1.5", "kappa_relax = 0.5"), "exchange.kappa_relax"),
    (lambda t: t.replace("rebranch_within = 1.0\n", "rebranch_within = 1.0\nbudget = 3\n"),
     "exchange.budget"),
    (lambda t: t.replace('methods = ["nested", "lifted", "hopping", "exchange"]',
                         'methods = ["nested", "exchange"]'), "methods"),
])
def test_invalid_exchange_table_names_file_and_key(tmp_path, edit, key):
    """Rule: a bad [exchange] table raises ConfigError naming the file and the key.

    So does the method 'exchange' without 'lifted'.
    """
    text = exchange_study_text()
    p = tmp_path / "bad.toml"
    p.write_text(edit(text))
    assert p.read_text() != text, "precondition: the edit applies"
    with pytest.raises(ConfigError) as err:
        load_study(p)
    assert err.value.key == key and str(p) in str(err.value)


def test_an_exchange_table_changes_only_the_methods_and_the_exchange(tmp_path):
    """Rule: the default study plus an [exchange] table is the default study plus the exchange.

    Adding the method and the table sets the exchange's settings and leaves every other
    setting of the study as it was.
    """
    p = tmp_path / "exchange.toml"
    p.write_text(exchange_study_text())
    a, b = load_study("filippeschi2021_paper"), load_study(p)
    assert b.methods == a.methods + ("exchange",)
    assert b.exchange == ExchangeSettings(candidates=40)
    for f in ("bounds", "robots", "seed", "patient", "multistart", "lifted", "hopping", "ik",
              "penalty", "penalty_mode", "descent"):
        assert getattr(a, f) == getattr(b, f), f
    np.testing.assert_array_equal(a.w_u, b.w_u)
