"""Designs judged by the exact collision check: closed-form branches, FCL best-first.

The sphere proxy of the clearance requirement (:mod:`optdesign.clearance.spheres`) contains
the FCL collision model, so it is conservative: it rejects configurations that the exact check
passes (the UR5+1 bracket's end at G, a few mm "into" the chest at P15 for every design), and
it leaves to the exact check the pairs of bodies one place apart in the chain (the UR5+1
wrist 3 against the bracket), which it cannot judge. Here the exact check is the judge.

For a design ``x`` every target's closed-form IK candidates — every branch, and for 7-joint
chains every value of the redundancy grid (:func:`optdesign.ik.certify.closed_form_solutions`)
— with κ < κ̃ are checked in the order of :func:`check_order`: the ``checks`` of lowest μ̃
(paper 001, eq. 8) first, then, should none of them pass, a few that the proxy prefers.
They are checked on the exact meshes (FCL, :class:`optdesign.collision.CollisionChecker`,
the same model as ``optdesign collide``) against the study's requirement: no contact of
the arm, bracket or
added joint with chest or table, no contact between non-adjacent bodies, arm links at least
``min_clearance`` and the bracket at least ``bracket_clearance`` from the obstacles. The
first that passes is the point's configuration. A point that none passes gets the graded
penalty ``μ̃_i = penalty · (1 + d_i / L)``, ``d_i`` the smallest requirement shortfall [m]
among its checked candidates (2 L with no κ-feasible candidate, 3 L with no IK at all), so
that ``M = Σ λ_i μ̃_i`` (eq. 9) ranks infeasible designs by how far they are from passing.

The search (:func:`exact_search`) is CMA-ES (pycma, Hansen's implementation) over the design
scaled to the unit box, from several start designs in turn (each search ends in the funnel
of its start), then narrower from the best; each generation is judged through the study's
executor. Each search's best design is judged once more with every chosen configuration
also required to be liftable off the skin (the start of every transition,
:func:`optdesign.collision.verify.usable_lift`): too dear inside the search, decisive at the
end.

The search's judge sees a coarse grid of the 7th joint and at most ``checks`` +
:data:`FALLBACK_CHECKS` candidates per point, so its choice at a point need not be the best
buildable one there. The final
design's configurations are therefore chosen once more (:func:`finest_choice`) on the
certificate's candidate set — every branch, for 7-joint chains a fine grid of the 7th joint
with every κ̃ boundary bisected — checked on the meshes in order of μ̃, the first that
passes (lift included) taken. That choice is the lowest-μ̃ buildable candidate of each
point by construction, which is what :mod:`optdesign.optimize.exact_certificate` certifies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from optdesign.collision import CollisionChecker, build_robot_geometry, build_scene
from optdesign.collision.report import ARM_CATEGORIES
from optdesign.collision.settings import CheckSettings
from optdesign.collision.verify import body_clearances, usable_lift
from optdesign.errors import InputError
from optdesign.ik.certify import closed_form_solutions, kappa_feasible_candidates
from optdesign.index import mu_kappa_at, order_with_ties
from optdesign.kinematics.numeric import rotation_angle, tip_poses
from optdesign.optimize.executor import Executor, InProcessExecutor
from optdesign.optimize.settings import ExactSettings
from optdesign.problem import DesignProblem, Evaluation
from optdesign.robots import Robot
from optdesign.robots.geometry import chain_geometry

#: Candidates of a point checked after its ``checks`` of lowest μ̃ all failed: the proxy's
#: preferred ones (:func:`check_order`). Few, because at a design far from buildable every
#: point's checks are spent in vain, and each costs an FCL query of the whole chain.
FALLBACK_CHECKS = 4
#: Shortfalls [in units of L] of points without a κ-feasible candidate and without any IK.
NO_KAPPA_FEASIBLE, NO_IK = 2.0, 3.0

#: ``checks`` that means every κ-feasible candidate of a point (the exhaustive judgement).
EVERY_CANDIDATE = 10**9

#: Shortfall [m] of a candidate that passes at the target but cannot be lifted off the skin.
NO_LIFT = 1e-3

#: Relative margin below a stored μ̃ for a candidate to count as better: the stored
#: configuration is itself among the candidates, its μ̃ recomputed to rounding.
RIVAL_RTOL = 1e-9


@dataclass(frozen=True)
class Judgement:
    """The exact judge's verdict on one design.

    Attributes:
        evaluation: M, μ̃, the chosen configurations (NaN where no candidate passed), κ, pose
            errors, ``feasible`` = the point passed, ``n_solutions`` = κ-feasible candidates,
            ``clearance`` = the proxy margin of the chosen configuration [m].
        deficit: (N,) requirement shortfall d_i [m] (0 where the point passed).
        checked: (N,) candidates checked exactly.
        reason: (N,) why a point did not pass (empty where it passed).
        nearest: (N, n) the checked candidate with the smallest shortfall at each point that
            did not pass (NaN elsewhere): the configuration that comes closest.
    """

    evaluation: Evaluation
    deficit: np.ndarray
    checked: np.ndarray
    reason: tuple[str, ...]
    nearest: np.ndarray | None = None

    @property
    def all_free(self) -> bool:
        """Whether every point has a configuration that passes the exact check."""
        return self.evaluation.all_feasible


class ExactJudge:
    """Judges designs of one robot by the exact check (module docstring).

    Args:
        problem: The design problem; it must carry a clearance requirement.
        requirement: ``{"arm": m, "bracket": m}`` clearances required from the obstacles
            (``"obstacles"``: which, default chest and table).
        settings: The ``[exact]`` settings.
    """

    def __init__(self, problem: DesignProblem, requirement: dict, settings: ExactSettings):
        if problem.clearance is None:
            raise InputError("the exact judge needs a study with a [clearance] requirement")
        self.problem, self.settings = problem, settings
        self.requirement = {"arm": float(requirement["arm"]),
                            "bracket": float(requirement["bracket"])}
        self.obstacles = tuple(requirement.get("obstacles", ("chest", "table")))
        self.grid = None
        if problem.spec.nq == 7:
            self.grid = np.linspace(problem.joint_lower[6], problem.joint_upper[6],
                                    settings.grid_points)

    def __call__(self, item) -> Judgement:
        """The judgement of design ``x`` (item ``x``), or of ``(x, lift)``.

        With a lift height [m], a candidate passes only if transitions can also start from
        it: its lift off the skin is followed and free
        (:func:`optdesign.collision.verify.usable_lift`, the verification's rule).
        """
        x, lift = item if isinstance(item, tuple) else (item, None)
        pb, st = self.problem, self.settings
        p_s, design = pb.split(x)
        robot = Robot(pb.spec, design)
        geometry = chain_geometry(pb.spec, design)
        T = pb.target_poses(p_s)
        q_all, valid = closed_form_solutions(robot, T, self.grid)  # InputError: no closed form
        checker = CollisionChecker(build_robot_geometry(robot), build_scene(pb.patient, p_s))
        N, n = len(T), pb.spec.nq
        L = pb.spec.length_scale
        mu, kappa = np.full(N, np.nan), np.full(N, np.nan)
        q, margin = np.full((N, n), np.nan), np.full(N, np.nan)
        deficit, checked = np.zeros(N), np.zeros(N, dtype=int)
        n_ok, reason = np.zeros(N, dtype=int), [""] * N
        nearest = np.full((N, n), np.nan)
        for i in range(N):
            if not valid[i].any():
                deficit[i], reason[i] = NO_IK * L, "no closed-form IK solution"
                continue
            Q = q_all[i][valid[i]]
            m, k = mu_kappa_at(geometry, Q, pb.w_t, pb.w_u, L)
            ok = k < pb.kappa_max
            n_ok[i] = int(ok.sum())
            if not ok.any():
                deficit[i] = NO_KAPPA_FEASIBLE * L
                reason[i] = f"no κ-feasible candidate (smallest κ {k.min():.1f})"
                continue
            def margins(idx, Q=Q):  # the proxy's margins, only of candidates that need one
                return pb.clearance.evaluate(design, p_s, Q[idx], geometry=geometry).margin

            best_d, why = math.inf, ""
            for j in candidate_order(m, margins, ok, st.checks):
                checked[i] += 1
                d, what = self._shortfall(checker, robot, Q[j])
                if d == 0.0 and lift is not None and not self._liftable(checker, robot, Q[j],
                                                                        lift):
                    d, what = NO_LIFT, f"no usable lift of {lift * 1e3:.0f} mm"
                if d == 0.0:
                    mu[i], kappa[i], q[i] = m[j], k[j], Q[j]
                    break
                if d < best_d:
                    best_d, why, nearest[i] = d, what, Q[j]
            else:
                deficit[i], reason[i] = best_d, why
        passed = np.isfinite(mu)
        if passed.any():  # the proxy margins of the chosen configurations, in one batch
            margin[passed] = pb.clearance.evaluate(design, p_s, q[passed],
                                                   geometry=geometry).margin
        mu_i = np.where(passed, mu, pb.penalty * (1.0 + deficit / L))
        pose_err = np.full((N, 2), np.nan)
        if passed.any():
            Tq = tip_poses(geometry, q[passed])
            pose_err[passed, 0] = np.linalg.norm(Tq[:, :3, 3] - T[passed, :3, 3], axis=1)
            pose_err[passed, 1] = rotation_angle(np.swapaxes(T[passed, :3, :3], 1, 2)
                                                 @ Tq[:, :3, :3])
        ev = Evaluation(x=np.asarray(x, dtype=float).copy(), M=float(pb.points.lam @ mu_i),
                        mu=mu_i, q=q, kappa=kappa, pose_err=pose_err, feasible=passed,
                        n_solutions=n_ok, clearance=margin)
        return Judgement(ev, deficit, checked, tuple(reason), nearest)

    @staticmethod
    def _liftable(checker, robot, q, lift: float) -> bool:
        return usable_lift(checker, robot, q, lift, CheckSettings()) is not None

    def passes(self, checker, robot, q, lift: float | None) -> bool:
        """Whether configuration q meets the requirement (and, with ``lift``, lifts free)."""
        d, _ = self._shortfall(checker, robot, q)
        return d == 0.0 and (lift is None or self._liftable(checker, robot, q, lift))

    def _shortfall(self, checker, robot, q) -> tuple[float, str]:
        """Requirement shortfall [m] of configuration q by FCL (0 when it passes), and why."""
        g = checker.check_groups([q[None]])[0]
        d, what = 0.0, []
        for c in ARM_CATEGORIES:
            if g[c].in_contact:
                d += -min(g[c].clearance, 0.0) + 1e-3  # contact: at least 1 mm short
                f = g[c].first_contact
                what.append(f"{c} contact {f.body_a}/{f.body_b} {g[c].clearance * 1e3:.1f} mm")
        # a clearance at or beyond the larger requirement adds no shortfall: not measured
        enough = max(self.requirement.values())
        arm, bracket = body_clearances(checker, q, {"obstacles": self.obstacles}, enough)
        for name, have in (("arm", arm), ("bracket", bracket)):
            need = self.requirement[name]
            if have < need:
                d += need - max(have, 0.0)
                what.append(f"{name} {have * 1e3:.1f} mm < {need * 1e3:.0f} mm")
        return d, "; ".join(what)


def check_order(mu: np.ndarray, margin: np.ndarray, ok: np.ndarray, checks: int
                ) -> np.ndarray:
    """Which candidates of a point the judge checks on the meshes, in order.

    The objective decides first: the ``checks`` κ-feasible candidates of lowest μ̃
    (paper 001, eq. 8), whatever the proxy says of them, so that the judged M is the one
    the design would be built with. Should none of them pass, up to
    :data:`FALLBACK_CHECKS` more follow, the proxy's choice: those it passes by μ̃, then
    the others by proxy margin, largest first (the proxy contains the meshes, so a
    candidate it passes nearly always passes them; the others only grade the shortfall).

    Args:
        mu: (K,) μ̃ of the candidates.
        margin: (K,) proxy clearance margin of the candidates [m] (≥ 0: the proxy passes).
        ok: (K,) whether each candidate has κ < κ̃.
        checks: Candidates checked in the first round.
    """
    return np.array(list(candidate_order(mu, lambda idx: margin[idx], ok, checks)),
                    dtype=int)


def candidate_order(mu: np.ndarray, margins, ok: np.ndarray, checks: int):
    """The candidates of :func:`check_order`, in its order, one at a time.

    ``margins(idx)`` gives the proxy margins [m] of candidates ``idx``; it is called only
    when the ``checks`` of lowest μ̃ have all been taken, for the candidates after them (a
    point whose candidate passes among the first needs no proxy at all).
    """
    feasible = np.flatnonzero(ok)
    by_mu = feasible[order_with_ties(mu[feasible])]
    yield from (int(j) for j in by_mu[:checks])
    later = by_mu[checks:]
    if not later.size:
        return
    marg = np.asarray(margins(later), dtype=float)
    good = later[marg >= 0.0]
    rest, rest_margin = later[marg < 0.0], marg[marg < 0.0]
    fallback = np.concatenate([good, rest[np.argsort(-rest_margin, kind="stable")]])
    yield from (int(j) for j in fallback[:FALLBACK_CHECKS])


def first_passing(passes, mu: np.ndarray, below: float = math.inf) -> tuple[int | None, int]:
    """The lowest-μ̃ candidate that passes among those with μ̃ below ``below``.

    Args:
        passes: ``passes(j) -> bool`` for candidate j (the mesh check).
        mu: (K,) μ̃ of the candidates.
        below: Only candidates with ``μ̃ < below · (1 − RIVAL_RTOL)`` are considered.

    Returns:
        ``(j, checked)``: the candidate's index (None when none passes) and how many
        candidates were checked, in increasing μ̃ (ties in the given order).
    """
    rivals = np.flatnonzero(mu < below * (1.0 - RIVAL_RTOL)) if math.isfinite(below) \
        else np.arange(len(mu))
    checked = 0
    for j in rivals[np.argsort(mu[rivals], kind="stable")]:
        checked += 1
        if passes(int(j)):
            return int(j), checked
    return None, checked


@dataclass(frozen=True)
class FinestChoice:
    """What :func:`finest_choice` changed at the final design.

    Attributes:
        judgement: The judgement with the re-chosen configurations.
        M_before: M of the judgement it started from.
        changed: Names of the points whose configuration changed (a lower μ̃, or a pass
            where the search's judge found none).
        candidates_checked: Candidates checked on the meshes.
        grid_points: Values of the 7th joint's grid (None for 6-joint chains).
        bisections: Bisections onto κ̃ (None for 6-joint chains).
        wall_time: Time it took [s].
    """

    judgement: Judgement
    M_before: float
    changed: tuple[str, ...]
    candidates_checked: int
    grid_points: int | None
    bisections: int | None
    wall_time: float


def finest_choice(judge: ExactJudge, j: Judgement, lift: float | None, grid_points: int,
                  bisections: int) -> FinestChoice:
    """Each point's configuration re-chosen as its lowest-μ̃ buildable candidate.

    The candidates are the certificate's (:func:`optdesign.ik.certify.
    kappa_feasible_candidates`: every branch within the limits with κ < κ̃, for 7-joint
    chains at ``grid_points`` values of the 7th joint and the feasible ends of the κ̃
    boundaries bisected ``bisections`` times). At a point that passed, those with a lower
    μ̃ (paper 001, eq. 8) than its configuration are checked on the meshes in increasing
    μ̃ and the first that passes (with ``lift``, also liftable off the skin) replaces it;
    at a point that did not pass, every candidate is checked so. M = Σ λ_i μ̃_i (eq. 9)
    is summed again, the penalties of points that still fail kept.
    """
    import time

    t0 = time.perf_counter()
    pb = judge.problem
    ev = j.evaluation
    p_s, design = pb.split(ev.x)
    robot = Robot(pb.spec, design)
    geometry = chain_geometry(pb.spec, design)
    T = pb.target_poses(p_s)
    candidates = kappa_feasible_candidates(robot, T, w_u=pb.w_u, kappa_max=pb.kappa_max,
                                           grid_points=grid_points, bisections=bisections)
    checker = CollisionChecker(build_robot_geometry(robot), build_scene(pb.patient, p_s))
    mu, q, kappa = ev.mu.copy(), ev.q.copy(), ev.kappa.copy()
    margin = None if ev.clearance is None else ev.clearance.copy()
    feasible, deficit = ev.feasible.copy(), j.deficit.copy()
    reason, nearest = list(j.reason), None if j.nearest is None else j.nearest.copy()
    changed, checked = [], 0
    for i, (mu_c, q_c) in enumerate(candidates):
        below = float(ev.mu[i]) if ev.feasible[i] else math.inf
        best, n = first_passing(lambda k: judge.passes(checker, robot, q_c[k], lift), mu_c,
                                below)
        checked += n
        if best is None:
            continue
        Q = q_c[best][None]
        m, k = mu_kappa_at(geometry, Q, pb.w_t, pb.w_u, pb.spec.length_scale)
        mu[i], kappa[i], q[i] = float(m[0]), float(k[0]), q_c[best]
        if margin is not None:
            margin[i] = float(pb.clearance.evaluate(design, p_s, Q, geometry=geometry).margin[0])
        feasible[i], deficit[i], reason[i] = True, 0.0, ""
        if nearest is not None:
            nearest[i] = np.nan
        changed.append(pb.points.names[i])
    pose_err = ev.pose_err.copy()
    if feasible.any():
        Tq = tip_poses(geometry, q[feasible])
        pose_err[feasible, 0] = np.linalg.norm(Tq[:, :3, 3] - T[feasible, :3, 3], axis=1)
        pose_err[feasible, 1] = rotation_angle(np.swapaxes(T[feasible, :3, :3], 1, 2)
                                               @ Tq[:, :3, :3])
    new = replace(ev, M=float(pb.points.lam @ mu), mu=mu, q=q, kappa=kappa,
                  pose_err=pose_err, feasible=feasible, clearance=margin)
    seven = pb.spec.nq == 7
    return FinestChoice(Judgement(new, deficit, j.checked, tuple(reason), nearest), ev.M,
                        tuple(changed), checked, grid_points if seven else None,
                        bisections if seven else None, time.perf_counter() - t0)


def make_judge(problem: DesignProblem, requirement: dict, settings: ExactSettings
               ) -> ExactJudge:
    """Judge factory for worker processes (picklable arguments)."""
    return ExactJudge(problem, requirement, settings)


@dataclass
class ExactSearch:
    """The outcome of :func:`exact_search`.

    Attributes:
        start: The judgement of the start design.
        best: The best design found (lowest M; the start if nothing was better), judged with
            the lift check when the search had a lift height.
        evaluations: Designs judged by all searches.
        history: Best M after each generation (all searches in turn).
        settings: The settings used.
        searched: The search's best judgement before the lift check (``best`` without one).
        searches: One entry per CMA-ES search: where it started (``"study"``,
            ``"unconstrained"`` or ``"best so far"``), its initial step, designs judged, and
            the M and points passing of its start and of its best.
        exhaustive: When ``best`` fails a point: ``best`` judged again with every κ-feasible
            candidate of every point checked (not only the first ``checks``), the evidence
            that the failing points have no passing configuration at that design.
        finest: The final choice of configurations at the best design
            (:func:`finest_choice`); ``best`` is its judgement. None when not made.
    """

    start: Judgement
    best: Judgement
    evaluations: int
    history: list[float] = field(default_factory=list)
    settings: ExactSettings = field(default_factory=ExactSettings)
    searched: Judgement | None = None
    searches: list[dict] = field(default_factory=list)
    exhaustive: Judgement | None = None
    finest: FinestChoice | None = None


def _passed(j: Judgement) -> int:
    return int(j.evaluation.feasible.sum())


def cma_search(judge_all, x0, lower, upper, sigma: float, budget: int, population: int, seed: int,
         done=None):
    """One CMA-ES search of ``budget`` judgements from ``x0``: (start, best, n, history).

    ``done(best) -> bool``: stop after the generation in which it first holds (None: the
    whole budget).
    """
    import cma

    span = upper - lower
    start = judge_all([np.asarray(x0, dtype=float)])[0]
    best, n, history = start, 1, []
    if done is not None and done(best):
        return start, best, n, history
    es = cma.CMAEvolutionStrategy(np.clip((x0 - lower) / span, 0.0, 1.0), sigma,
                                  {"bounds": [0.0, 1.0], "popsize": population,
                                   "seed": int(seed) % (2**31 - 1) + 1, "verbose": -9,
                                   "maxfevals": budget - 1})
    while not es.stop() and n < budget:
        U = es.ask()
        U = U[: budget - n]
        J = judge_all([lower + np.clip(u, 0.0, 1.0) * span for u in U])
        n += len(J)
        for j in J:  # the first of equal M is kept: the result repeats with the seed
            if j.evaluation.M < best.evaluation.M:
                best = j
        history.append(best.evaluation.M)
        if done is not None and done(best):
            break
        if len(U) < population:
            break  # budget spent mid-generation: the partial generation is judged, not told
        es.tell(U, [np.log(j.evaluation.M) for j in J])
    return start, best, n, history


def exact_search(factory_args: tuple, starts: list[tuple[str, np.ndarray]],
                 lower: np.ndarray, upper: np.ndarray, settings: ExactSettings, seed: int,
                 executor: Executor | None = None, progress=None,
                 lift: float | None = None) -> ExactSearch:
    """CMA-ES over the design from each start, each design judged by :class:`ExactJudge`.

    One search of ``settings.evaluations`` designs from each of ``starts`` (in turn), then
    ``settings.restarts`` searches of ``settings.restart_evaluations`` designs from the best
    design so far, each with the initial step narrowed by ``settings.restart_shrink``. The
    buildable designs lie in many separate funnels, so which one a single search ends in
    depends on its start; the searches from several starts are what makes the answer
    depend less on where one began. Every search's best is judged with the lift check; the
    lowest M of those is ``best``, and its configurations are chosen at the end on the fine
    candidate set (:func:`finest_choice`).

    Args:
        factory_args: ``(problem, requirement, settings)`` for :func:`make_judge`.
        starts: ``(origin, x)`` of every start: where it comes from (e.g. ``"study"``,
            ``"unconstrained"``, ``"nested minimum"``) and its design (clipped to the bounds).
        lower: Lower bounds of the design [m] / [rad].
        upper: Upper bounds of the design [m] / [rad].
        settings: Budget and CMA-ES settings.
        seed: Seed of CMA-ES (runs repeat with it; search k uses ``seed + k``).
        executor: Where the judgements run (default: this process).
        progress: Called with each judgement's M.
        lift: Lift height [m]: each search's best design is judged once more with each
            point's candidate required to be liftable off the skin (``best``; ``searched``
            is the search's own best). None: no lift check.
    """
    if not starts:
        raise InputError("the exact search needs at least one start design")
    executor = executor if executor is not None else InProcessExecutor()

    def judge_all(X):
        return executor.map(make_judge, factory_args, [np.asarray(x) for x in X],
                            progress=(lambda j: progress(j.evaluation.M)) if progress
                            else None)

    def lift_checked(j: Judgement) -> Judgement:
        if lift is None:
            return j
        return executor.map(make_judge, factory_args, [(j.evaluation.x, lift)])[0]

    plan = [(origin, np.clip(np.asarray(x, dtype=float), lower, upper), settings.sigma,
             settings.evaluations) for origin, x in starts]
    first = best = searched = None
    n_total, history, searches = 0, [], []
    step = settings.sigma
    for k in range(len(plan) + settings.restarts):
        if k < len(plan):
            origin, x_start, sigma, budget = plan[k]
        else:
            step = step / settings.restart_shrink
            origin, x_start, sigma, budget = ("best so far", best.evaluation.x, step,
                                              settings.restart_evaluations)
        start, found, n, hist = cma_search(judge_all, x_start, lower, upper, sigma, budget,
                                     settings.population, seed + k)
        first = start if first is None else first
        checked = lift_checked(found)
        n_total += n
        history += hist
        searches.append({"origin": origin, "sigma": sigma, "evaluations": n,
                         "start_M": start.evaluation.M, "start_passed": _passed(start),
                         "best_M": checked.evaluation.M, "best_passed": _passed(checked)})
        if best is None or checked.evaluation.M < best.evaluation.M:
            best, searched = checked, found
    exhaustive = None
    if not best.all_free:
        problem, requirement, _ = factory_args
        every = replace(settings, checks=EVERY_CANDIDATE)
        item = (best.evaluation.x, lift) if lift is not None else best.evaluation.x
        exhaustive = executor.map(make_judge, (problem, requirement, every), [item])[0]
    problem, requirement, _ = factory_args
    finest = finest_choice(ExactJudge(problem, requirement, settings), best, lift,
                           settings.final_grid_points, settings.final_bisections)
    return ExactSearch(first, finest.judgement, n_total, history, settings, searched,
                       searches, exhaustive, finest)
