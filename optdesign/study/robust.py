"""Robust design of one robot over patient variants (the study's ``[robust]``).

For design x the objective of patient k is the study's global index M_k(x) (paper 001,
eq. 9), evaluated by the nested evaluator (Algorithm 1) of the study with ``patient = k``;
the base placement p_s is read in each patient's own frame Σ_S, the end-effector design is
shared. The robust objectives aggregate them (:mod:`optdesign.optimize.robust`): ``mean``
or ``worst`` (max over k). Method: the nested MultiStart (the paper's, uniform starts and a
local solver, minima merged with FunctionTolerance / XTolerance), run

1. on the study's own patient alone: the **average-patient design** x_avg, from the same
   starts and local budget as the robust searches, so that the comparison is fair;
2. for each robust objective in the order listed: the same starts **plus every design found
   before** (x_avg, then the mean-case design for ``worst``), and the best of the merged
   minima and of those earlier designs is kept. Hence, by construction,
   ``f_obj(x_obj) ≤ f_obj(x_avg)``: the robust design is no worse on its own objective
   than the average-patient design (and ``worst`` is no worse than the mean design's
   worst case). The earlier designs cost the robust search one start each more;
3. ``worst`` only, with ``polish = true``: an epigraph polish ``min t s.t. M_k(x) ≤ t ∀k``
   (SLSQP, finite-difference gradients with the study's ``fd_step``) from the best design,
   kept only if its worst case is lower — the max has kinks where two patients tie, on
   which L-BFGS-B stops;
4. an exchange (:func:`exchange`): a search whose objective is lower at another search's
   design runs its local solver from there, until no design improves. The average-patient
   design then gets the robust searches' extra start too, and every design is the best of
   the compared designs on its own objective (``f_s(x_s) ≤ f_s(x_d)`` for every pair): what
   a design loses on the others' objectives is a loss, not a search accident.

Finally every design is evaluated on every patient (the cross table of
:mod:`optdesign.study.robust_report`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from optdesign.errors import InputError
from optdesign.optimize.executor import Executor, InProcessExecutor
from optdesign.optimize.multistart import local_solve, merge_minima, multistart, start_points
from optdesign.optimize.robust import RobustObjective, aggregate
from optdesign.study.config import Study
from optdesign.study.evaluator import Evaluation, NestedEvaluator
from optdesign.study.run import Progress, make_evaluator, robot_index

#: Scale of the objective inside the local solver (as in :func:`optdesign.study.run.run_robot`).
F_SCALE = 1e4


def patient_study(study: Study, patient: str) -> Study:
    """The study with ``patient`` in place of its own (every other setting unchanged)."""
    return study.with_overrides(patient=patient)


def make_robust_objective(study: Study, robot_name: str, objective: str) -> RobustObjective:
    """The ``objective`` aggregate over the study's ``[robust] patients`` (a worker factory).

    Its arguments are picklable, so that worker processes build it themselves.
    """
    if study.robust is None:
        raise InputError(f"study {study.name!r} has no [robust] table")
    evaluators = [NestedEvaluator(patient_study(study, p), robot_name)
                  for p in study.robust.patients]
    return RobustObjective(evaluators, objective)


@dataclass
class DesignSearch:
    """One design search: the average-patient design or a robust objective's.

    Attributes:
        name: ``"average"`` (the study's patient alone) or the robust objective.
        x: The design found (n_x,).
        f: Its objective (M of the study's patient, or the aggregate).
        source: Where it came from: ``"multistart"``, ``"earlier design <name>"``, or
            ``"polish"``.
        runs: The local runs of the MultiStart (start order).
        n_minima: Distinct minima.
        polish: The polish record (``worst`` only) or None.
        wall_time: Seconds of this search.
    """

    name: str
    x: np.ndarray
    f: float
    source: str
    runs: list
    n_minima: int
    polish: dict | None = None
    wall_time: float = 0.0


@dataclass
class RobustOutcome:
    """Everything the robust study found for one robot (turned into ``robust.json``).

    Attributes:
        robot: The robot.
        patients: The patient names of ``[robust] patients``.
        searches: The searches, average-patient design first.
        cross: ``cross[design][patient]``: the :class:`Evaluation` of that design on that
            patient.
        variables: The design variables' names.
        lower: Lower bounds.
        upper: Upper bounds.
        wall_time: Seconds per search, of the exchange and of everything.
        exchange: ``{"rounds", "converged"}`` of :func:`exchange`.
    """

    robot: str
    patients: tuple[str, ...]
    searches: list[DesignSearch]
    cross: dict[str, dict[str, Evaluation]]
    variables: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    wall_time: dict = field(default_factory=dict)
    exchange: dict = field(default_factory=dict)


def polish_worst(values: Callable[[np.ndarray], np.ndarray], x0: np.ndarray,
                 lower: np.ndarray, upper: np.ndarray, *, fd_step: float, max_iter: int
                 ) -> dict:
    """Epigraph polish of the worst case: ``min t s.t. t − M_k(x) ≥ 0 ∀k`` (SLSQP).

    Variables (x, t), t started at max_k M_k(x0); M is scaled by :data:`F_SCALE` inside.
    The per-patient values are cached per x, so a constraint Jacobian by finite differences
    costs n_x + 1 evaluations of every patient.

    Returns:
        ``{"x", "worst", "start_worst", "iterations", "evaluations", "message"}``: ``x`` the
        design of lowest max_k M_k among every design the polish evaluated (finite-difference
        points included; SLSQP's iterates are not monotone in it), ``worst`` that value.
    """
    from scipy.optimize import minimize

    cache: dict[bytes, np.ndarray] = {}
    count = [0]
    best = [np.inf, np.asarray(x0, float).copy()]  # the lowest worst case evaluated, and where

    def m_of(x):
        x = np.clip(x, lower, upper)
        key = x.tobytes()
        if key not in cache:
            count[0] += 1
            cache[key] = F_SCALE * np.asarray(values(x), float)
            if cache[key].max() < best[0]:
                best[0], best[1] = float(cache[key].max()), x.copy()
        return cache[key]

    n = len(x0)

    def cons(z):
        return z[n] - m_of(z[:n])

    def cons_jac(z):
        x = z[:n]
        base = m_of(x)
        J = np.zeros((base.size, n + 1))
        J[:, n] = 1.0
        for j in range(n):
            h = fd_step if x[j] + fd_step <= upper[j] else -fd_step
            e = x.copy()
            e[j] += h
            J[:, j] = -(m_of(e) - base) / h
        return J

    start = float(np.max(m_of(x0)))
    z0 = np.append(np.asarray(x0, float), start)
    bounds = list(zip(lower, upper)) + [(None, None)]
    res = minimize(lambda z: z[n], z0, jac=lambda z: np.eye(n + 1)[n], method="SLSQP",
                   bounds=bounds, constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                   options={"maxiter": max_iter, "ftol": 1e-12})
    m_of(res.x[:n])  # SLSQP's last iterate need not be its best: keep the best evaluated
    return {"x": best[1], "worst": best[0] / F_SCALE, "start_worst": start / F_SCALE,
            "iterations": int(res.nit), "evaluations": count[0], "message": str(res.message)}


def _search(study: Study, robot_name: str, name: str, factory, factory_args: tuple,
            starts: np.ndarray, earlier: list[DesignSearch], lower, upper,
            executor: Executor, progress_enabled: bool, objective_of) -> DesignSearch:
    """MultiStart from ``starts`` plus the earlier designs; the best minimum or earlier design."""
    ms = study.multistart
    items = np.vstack([starts] + [d.x[None] for d in earlier]) if earlier else starts
    bar = Progress(f"[{robot_name}] {name}", len(items), enabled=progress_enabled)
    t0 = time.perf_counter()
    runs = multistart(factory, factory_args, items, lower, upper, executor=executor,
                      progress=lambda r: bar.step(r.f), method=ms.local_solver,
                      max_iter=ms.max_local_iterations, max_evaluations=ms.max_local_evaluations,
                      fd_step=ms.fd_step, f_scale=F_SCALE)
    minima = merge_minima(runs, ms.function_tolerance, ms.x_tolerance)
    best = DesignSearch(name, minima[0].x, float(minima[0].f), "multistart", runs, len(minima))
    for d in earlier:  # the guarantee of the module docstring, whatever the local solver did
        f = objective_of(d.x)
        if f < best.f:
            best.x, best.f, best.source = d.x.copy(), f, f"earlier design {d.name}"
    best.wall_time = time.perf_counter() - t0
    return best


def exchange(searches: list[DesignSearch], objectives: dict[str, Callable], local,
             max_rounds: int = 10, rtol: float = 1e-9) -> tuple[int, bool]:
    """Make every design the best of all found designs on its own objective.

    Round after round, for each search s: if another design d has a lower objective of s
    than s's own design, s's local solver runs from d (``local(name, x0) → (x, f)``) and s
    keeps the better of d and that local minimum. Stops after a round without a change
    (then ``f_s(x_s) ≤ (1 + rtol) f_s(x_d)`` for every pair s, d) or after ``max_rounds``.

    Returns:
        ``(rounds, converged)``.
    """
    for r in range(1, max_rounds + 1):
        changed = False
        for s in searches:
            f = objectives[s.name]
            f_d, d = min(((f(d.x), d) for d in searches if d is not s), key=lambda v: v[0])
            if f_d < s.f - rtol * abs(s.f):
                x, fx = local(s.name, d.x)
                s.x, s.f = (x, fx) if fx < f_d else (d.x.copy(), f_d)
                s.source = f"exchange from {d.name}"
                changed = True
        if not changed:
            return r, True
    return max_rounds, False


def run_robust(study: Study, robot_name: str, *, executor: Executor | None = None,
               progress_enabled: bool = True,
               log: Callable[[str], None] = print) -> RobustOutcome:
    """Average-patient and robust designs of one robot, and their cross table (module docstring).

    Args:
        study: A study with a ``[robust]`` table.
        robot_name: One of its robots.
        executor: Where the local solves run (default: this process).
        progress_enabled: Show progress bars on stderr.
        log: Where to report each design.

    Raises:
        InputError: The study has no ``[robust]`` table.
    """
    if study.robust is None:
        raise InputError(f"study {study.name!r} has no [robust] table")
    executor = executor if executor is not None else InProcessExecutor()
    rs = study.robust
    evaluators = {p: NestedEvaluator(patient_study(study, p), robot_name) for p in rs.patients}
    ev = make_evaluator(study, robot_name)
    lower, upper = ev.lower, ev.upper
    seed = study.seed + 1000 * robot_index(study, robot_name)
    starts = start_points(lower, upper, study.multistart.starts, seed)
    t0 = time.perf_counter()

    def values(x):
        return np.array([evaluators[p](x) for p in rs.patients])

    searches = [_search(study, robot_name, "average", make_evaluator, (study, robot_name),
                        starts, [], lower, upper, executor, progress_enabled, ev)]
    log(f"[{robot_name}] average-patient design: M = {searches[0].f:.6g}")
    for obj in rs.objectives:
        found = _search(study, robot_name, obj, make_robust_objective,
                        (study, robot_name, obj), starts, list(searches), lower, upper,
                        executor, progress_enabled,
                        lambda x, obj=obj: aggregate(values(x), obj))
        if obj == "worst" and rs.polish:
            t1 = time.perf_counter()
            pol = polish_worst(values, found.x, lower, upper, fd_step=study.multistart.fd_step,
                               max_iter=rs.polish_iterations)
            pol["kept"] = pol["worst"] < found.f
            if pol["kept"]:
                found.x, found.f, found.source = pol["x"], pol["worst"], "polish"
            found.polish = pol
            found.wall_time += time.perf_counter() - t1
        searches.append(found)
        log(f"[{robot_name}] robust design ({obj}): {obj} M = {found.f:.6g} ({found.source})")
    objectives = {"average": ev, **{o: make_robust_objective(study, robot_name, o)
                                    for o in rs.objectives}}
    ms = study.multistart

    def local(name, x0):
        run = local_solve(objectives[name], x0, lower, upper, method=ms.local_solver,
                          max_iter=ms.max_local_iterations,
                          max_evaluations=ms.max_local_evaluations, fd_step=ms.fd_step,
                          f_scale=F_SCALE)
        return run.x, run.f

    t1 = time.perf_counter()
    rounds, converged = exchange(searches, objectives, local)
    if not converged:
        log(f"[{robot_name}] the exchange of designs did not settle in {rounds} rounds")
    cross = {s.name: {p: evaluators[p].evaluate(s.x) for p in rs.patients} for s in searches}
    wall = {"all": time.perf_counter() - t0, "exchange": time.perf_counter() - t1,
            **{s.name: s.wall_time for s in searches}}
    return RobustOutcome(robot_name, rs.patients, searches, cross, ev.variables, lower, upper,
                         wall, {"rounds": rounds, "converged": converged})
