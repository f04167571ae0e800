"""Closed-form descent: the last stage of the design search.

After basin hopping, the best optima of one seed and of another often differ only in the
IK branch and the 7th-joint angle of a few points, not in the funnel. Two things leave a
lifted optimum short of the bottom of its funnel:

* For the UR5+1 (and the Panda) the optimum of a point lies on its κ̃ boundary, where the
  other joints move fast with θ7, so its feasible windows are often narrower than the
  31-value sweep that proposes branches to the lifted NLP (:data:`CANDIDATE_GRID
  <optdesign.optimize.lifted.CANDIDATE_GRID>`): better branches go unseen. Here the
  candidates are :func:`~optdesign.ik.certify.boundary_refined_best` (721 values, every
  change of feasibility bisected onto κ̃), and the lifted NLP is re-solved from them until
  no point has a better one (a fixed point of "best branch at this design" and "best
  design for these branches").
* For the UR5 the closed form is exact and cheap, so M itself,
  ``M_cf(x) = Σ λ_i min_b μ̃_ib(x)`` over the κ-feasible closed-form branches b (eq. 9),
  can be searched directly: a local CMA-ES (Hansen's pycma) with steps of a few percent
  of each range crosses the branch switches between neighbouring basins that a
  gradient-based solve stops at. Its best design is lifted (with re-branching) like any
  start. An infeasible point counts ``penalty · (1 + shortfall)`` there, the shortfall
  being the smallest relative κ excess of its branches (3 without any branch).
* Last, for every chain, the window swaps (:func:`window_swaps`): optima of one funnel
  also differ in the IK windows of a few points, each of which pays only once the design
  has moved for it, so the fixed point's "best window here" does not see them. One point
  at a time is moved to another of its windows, or to a κ dip just above κ̃ where a
  window may open, and the lifted NLP re-solved with the design free; the first that
  lowers M is kept.
* Last of all, the design kicks (:func:`kick_designs`, :func:`kicked_descent`), from the
  best optimum of the whole descent: one variable moved by ``kick_fraction`` of its range,
  each point put on its best window *at the kicked design*, the lifted NLP solved from
  there and the fixed point run. Two funnels of the UR5+1 differ in the windows of about
  eight points at once, several of which exist only near their own design, so no one-point
  swap crosses between them; a kick of a few centimetres puts those windows in reach
  (results/bench/robustness.md). A pass tries every kick; the best kept result starts the
  next pass while a pass lowers M.

Everything here is deterministic for a given seed, so the stage keeps the search
independent of the executor and of the number of workers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from optdesign.errors import InputError
from optdesign.ik.analytic_ur5 import largest_joint_change
from optdesign.ik.certify import boundary_refined_best, closed_form_table, window_candidates
from optdesign.optimize.settings import DescentSettings
from optdesign.robots import Robot

#: Shortfall of a point without any closed-form branch within the limits (CMA objective).
NO_BRANCH = 3.0

#: A window candidate within this many radians of a point's joints (every joint, wrapped)
#: is the window the point already has; it is not tried as a swap [rad].
SAME_WINDOW = 0.3


def closed_form_M(problem, x: np.ndarray) -> float:
    """``M_cf(x)`` of a 6-joint chain (module docstring); InputError for other chains."""
    if problem.spec.nq != 6:
        raise InputError(f"closed_form_M needs a 6-joint chain, got {problem.robot_name}")
    p_s, design = problem.split(x)
    _, valid, mu, kappa = closed_form_table(Robot(problem.spec, design),
                                            problem.target_poses(p_s), w_u=problem.w_u)
    k_max = problem.kappa_max
    mu_best = np.where(valid & (kappa < k_max), mu, np.inf).min(axis=1)
    excess = np.where(valid, np.maximum(kappa - k_max, 0.0) / k_max, np.inf).min(axis=1)
    shortfall = np.where(np.isfinite(excess), excess, NO_BRANCH)
    mu_pt = np.where(np.isfinite(mu_best), mu_best, problem.penalty * (1.0 + shortfall))
    return float(problem.points.lam @ mu_pt)


def local_cma(f, x0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              settings: DescentSettings, seed: int) -> tuple[np.ndarray, float, int]:
    """A local CMA-ES on ``f`` from ``x0`` in the box scaled to [0, 1]^n.

    Step ``cma_sigma`` (of each range), population ``cma_popsize``, at most
    ``cma_evaluations`` evaluations. Returns (best x, its f, evaluations); ``x0`` itself
    when nothing better was found.
    """
    import cma

    lo, span = np.asarray(lower, float), np.asarray(upper, float) - np.asarray(lower, float)
    g = lambda u: f(lo + np.clip(u, 0.0, 1.0) * span)  # noqa: E731
    u0 = np.clip((np.asarray(x0, float) - lo) / span, 0.0, 1.0)
    f0 = g(u0)
    es = cma.CMAEvolutionStrategy(u0, settings.cma_sigma, {
        "bounds": [0.0, 1.0], "seed": int(seed) % (2**31 - 1) + 1, "verbose": -9,
        "maxfevals": settings.cma_evaluations, "popsize": settings.cma_popsize,
        "tolfun": 1e-13, "tolx": 1e-9})
    es.optimize(g)
    n = int(es.result.evaluations) + 1
    if es.result.fbest is not None and es.result.fbest < f0:
        return lo + np.clip(es.result.xbest, 0.0, 1.0) * span, float(es.result.fbest), n
    return np.asarray(x0, float), f0, n


@dataclass(frozen=True)
class DescentOutcome:
    """One closed-form descent (:func:`descend`).

    Attributes:
        result: The best converged lifted result (the start's when nothing was better).
        start_objective: The start's lifted objective.
        cma_start: ``M_cf`` at the start (NaN without the CMA-ES step).
        cma_best: ``M_cf`` at the CMA-ES's best design (NaN without it).
        cma_evaluations: Closed-form designs evaluated.
        rounds: Re-branching solves of the fixed point.
        solves: NLP solves in all (lifts and window swaps included).
        wall_time: Seconds.
        swap_solves: NLP solves of the window swaps (:func:`window_swaps`).
        swaps: Window swaps taken.
        kick: For a design kick (:func:`kicked_descent`), ``(variable index, ±1)``;
            None for a descent.
    """

    result: object
    start_objective: float
    cma_start: float
    cma_best: float
    cma_evaluations: int
    rounds: int
    solves: int
    wall_time: float
    swap_solves: int = 0
    swaps: int = 0
    kick: tuple | None = None


def _fixed_point(evaluator, problem, res, settings: DescentSettings) -> tuple[object, int]:
    """Re-solve from the refined closed-form branches until no point has a better one."""
    pb = evaluator.problem
    rounds = 0
    while rounds < settings.rounds and res.success:
        p_s, design = pb.split(res.x)
        mu_c, q_c = boundary_refined_best(Robot(pb.spec, design), pb.target_poses(p_s),
                                          w_u=pb.w_u, kappa_max=pb.kappa_max,
                                          grid_points=settings.grid_points,
                                          bisections=settings.bisections)
        better = np.isfinite(mu_c) & (mu_c < res.mu * (1.0 - settings.rtol))
        if not better.any():
            break
        rounds += 1
        new = problem.solve(res.x, np.where(better[:, None], q_c, res.q))
        if not (new.success and new.objective < res.objective * (1.0 - settings.rtol)):
            break
        res = new
    return res, rounds


def _swap_trials(pb, res, settings: DescentSettings) -> list[tuple[float, int, np.ndarray]]:
    """The window swaps worth trying at ``res``: (estimated gain, point, joints), best first.

    The estimated gain of moving point i to a window of μ̃ = m is ``λ_i (m − μ̃_i)`` at the
    current design (negative is better); at most ``swap_per_point`` per point.
    """
    p_s, design = pb.split(res.x)
    cands = window_candidates(Robot(pb.spec, design), pb.target_poses(p_s), w_u=pb.w_u,
                              kappa_max=pb.kappa_max, grid_points=settings.grid_points,
                              near=settings.swap_near)
    lam = pb.points.lam
    trials = []
    for c in cands:
        if largest_joint_change(c.q, res.q[c.point]) >= SAME_WINDOW:
            trials.append((float(lam[c.point] * (c.mu - res.mu[c.point])), c.point, c.q))
    trials.sort(key=lambda t: t[0])
    kept, per_point = [], {}
    for t in trials:
        if per_point.get(t[1], 0) < settings.swap_per_point:
            kept.append(t)
            per_point[t[1]] = per_point.get(t[1], 0) + 1
    return kept


def window_swaps(problem, res, settings: DescentSettings) -> tuple[object, int, int]:
    """Move one point at a time to another IK window, while that lowers the lifted M.

    The fixed point (:func:`_fixed_point`) only takes a point's *best* window at the
    current design. But two optima of one funnel can differ in the windows of several
    points, each of which is better only once the design has moved for it; and a window
    that is closed here may open a few millimetres away. So every window of every point
    (:func:`~optdesign.ik.certify.window_candidates`: the feasible ones and the
    near-feasible κ dips) is a trial: the lifted NLP re-solved from the current joints
    with that one point moved to it, design free. Trials go best estimated gain first; the
    first that lowers the objective by ``rtol`` is taken, the windows are found again at
    the new design, and the search goes on until a whole pass takes none or
    ``swap_solves`` NLP solves are spent.

    Args:
        problem: The robot's :class:`~optdesign.optimize.lifted.LiftedProblem`.
        res: A converged lifted result.
        settings: The study's ``[descent]`` table (``swap_*``, ``grid_points``, ``rtol``).

    Returns:
        (result, solves, swaps taken).
    """
    pb = problem.problem
    solves = taken = 0
    improved = True
    while improved and solves < settings.swap_solves and res.success:
        improved = False
        for _, i, q_i in _swap_trials(pb, res, settings):
            if solves >= settings.swap_solves:
                break
            q0 = res.q.copy()
            q0[i] = q_i
            new = problem.solve(res.x, q0)
            solves += 1
            if new.success and new.objective < res.objective * (1.0 - settings.rtol):
                res, taken, improved = new, taken + 1, True
                break
    return res, solves, taken


def descend(evaluator, problem, start, settings: DescentSettings, seed: int,
            lift_rounds: int = 8) -> DescentOutcome:
    """The closed-form descent from a converged lifted result ``start`` (module docstring).

    Args:
        evaluator: The robot's nested evaluator.
        problem: Its :class:`~optdesign.optimize.lifted.LiftedProblem`.
        start: A converged :class:`~optdesign.optimize.lifted.LiftedResult`.
        settings: The study's ``[descent]`` table.
        seed: Seed of the CMA-ES (6-joint chains).
        lift_rounds: Re-branching rounds of the lift from the CMA-ES's design.
    """
    from optdesign.optimize.lifted import lift

    t0 = time.perf_counter()
    if not start.success:
        raise InputError("the closed-form descent starts from a converged lifted result")
    pb = evaluator.problem
    best, solves = start, 0
    cma_start = cma_best = float("nan")
    evaluations = 0
    if pb.spec.nq == 6 and settings.cma_evaluations > 0 and pb.clearance is None:
        x_c, cma_best, evaluations = local_cma(lambda x: closed_form_M(pb, x), start.x,
                                               pb.lower, pb.upper, settings, seed)
        cma_start = closed_form_M(pb, start.x)
        if cma_best < start.objective * (1.0 - settings.rtol):
            res = lift(evaluator, x_c, problem, rounds=lift_rounds)
            solves += max(1, len(res.history))
            if res.success and res.objective < best.objective:
                best = res
    rounds = swap_solves = swaps = 0
    if pb.clearance is None:
        best, rounds = _fixed_point(evaluator, problem, best, settings)
        if settings.swap_solves > 0:
            best, swap_solves, swaps = window_swaps(problem, best, settings)
            if swaps:
                best, more = _fixed_point(evaluator, problem, best, settings)
                rounds += more
        solves += rounds + swap_solves
    return DescentOutcome(replace(best, wall_time=time.perf_counter() - t0),
                          float(start.objective), cma_start, cma_best, evaluations, rounds,
                          solves, time.perf_counter() - t0, swap_solves, swaps)


def kick_designs(x: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 fraction: float) -> list[tuple[tuple[int, int], np.ndarray]]:
    """The design kicks from ``x``: each variable moved by ``± fraction`` of its range.

    Clipped to the bounds; a kick that the bound leaves where it was is dropped. In the
    order variable 0 −, variable 0 +, variable 1 −, …

    Returns:
        ``[((variable index, sign), kicked design), …]``.
    """
    x = np.asarray(x, float)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if not 0.0 < fraction <= 0.5:
        raise InputError(f"kick fraction must lie in (0, 0.5], got {fraction}")
    out = []
    for k in range(x.size):
        for sign in (-1, 1):
            xk = x.copy()
            xk[k] = np.clip(x[k] + sign * fraction * (upper[k] - lower[k]), lower[k], upper[k])
            if abs(xk[k] - x[k]) > 1e-12:
                out.append(((k, sign), xk))
    return out


def kicked_descent(evaluator, problem, start, x_kick: np.ndarray, kick: tuple,
                   settings: DescentSettings) -> DescentOutcome:
    """The lifted NLP from the kicked design ``x_kick`` on its best windows, then the fixed point.

    Each point starts on its best κ-feasible window at ``x_kick``
    (:func:`~optdesign.ik.certify.boundary_refined_best`), or on its joints in ``start``
    where it has none there; the NLP is solved with the design free from ``x_kick``, and
    the fixed point (:func:`_fixed_point`) run from its optimum. The outcome's result is
    that optimum even when it is worse than ``start`` (the caller compares).

    Args:
        evaluator: The robot's nested evaluator.
        problem: Its :class:`~optdesign.optimize.lifted.LiftedProblem`.
        start: The converged lifted result that was kicked.
        x_kick: The kicked design (:func:`kick_designs`).
        kick: ``(variable index, ±1)``, recorded.
        settings: The study's ``[descent]`` table.
    """
    t0 = time.perf_counter()
    pb = evaluator.problem
    if pb.clearance is not None:
        raise InputError("the design kicks do not support the clearance constraint")
    p_s, design = pb.split(np.asarray(x_kick, float))
    mu_c, q_c = boundary_refined_best(Robot(pb.spec, design), pb.target_poses(p_s),
                                      w_u=pb.w_u, kappa_max=pb.kappa_max,
                                      grid_points=settings.grid_points,
                                      bisections=settings.bisections)
    q0 = np.where(np.isfinite(mu_c)[:, None], q_c, start.q)
    res = problem.solve(np.asarray(x_kick, float), q0)
    rounds = 0
    if res.success:
        res, rounds = _fixed_point(evaluator, problem, res, settings)
    wall = time.perf_counter() - t0
    return DescentOutcome(replace(res, wall_time=wall), float(start.objective),
                          float("nan"), float("nan"), 0, rounds, 1 + rounds, wall,
                          kick=tuple(int(v) for v in kick))
