"""Running a study: nested MultiStart, lifted NLP, re-verification, per-robot records.

For every robot of the study:

1. ``nested`` (the paper's method): MultiStart of a local solver on the nested evaluator
   (Algorithm 1), minima merged with FunctionTolerance / XTolerance.
2. ``lifted``: the best distinct nested minima are lifted into one NLP (CasADi + IPOPT) over
   design, joints and wrenches; every lifted design is re-evaluated by the nested evaluator
   (with the paper's six seeds, and with the lifted joints added as seeds). The lifted
   method starts only from the first ``from_starts`` nested runs, so its cost (those runs
   plus its NLP solves, in process-seconds) is compared with the full nested MultiStart.
3. ``hopping``: basin hopping from the lifted optima
   (:mod:`optdesign.optimize.hopping`): perturbed designs lifted in parallel, generation by
   generation, until the best M stops improving; with ``[hopping] chains`` K, K such
   searches, chain c from the lifted minima of nested runs ``c·from_starts`` … (chain 0 is
   the lifted method's), pooled; then the fine stage (``polish_steps``) on the pool, the
   closed-form descent (``[descent]``, :mod:`optdesign.optimize.descent`) from its best
   distinct optima with its design kicks, and the settling solves (``settle_solves``) of
   the best.
4. ``exact`` (studies with ``[clearance]``): CMA-ES from the best design so far,
   every design judged on the exact meshes (:mod:`optdesign.optimize.exact_judge`); its
   design is final when every point passes and its M is lower.
5. The final design (best re-verified M) is evaluated on the 48-point grid (ε) and certified
   by the closed-form IK where it exists (UR5, UR5+1, Panda).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from optdesign.errors import InputError, OptdesignError, SolverError
from optdesign.optimize.checkpoint import CheckpointingExecutor, CheckpointStore
from optdesign.optimize.executor import Executor, InProcessExecutor
from optdesign.optimize.multistart import merge_minima, multistart, start_points
from optdesign.study.config import Study
from optdesign.study.evaluator import Evaluation, NestedEvaluator


def make_evaluator(study: Study, robot_name: str) -> NestedEvaluator:
    """Objective factory for worker processes (picklable arguments)."""
    return NestedEvaluator(study, robot_name)


class Progress:
    """A progress bar on stderr (tqdm): ``[robot] stage k/n, best M``.

    Quiet when disabled (``--no-progress``) or when the stream is not a terminal.
    """

    def __init__(self, label: str, total: int, stream=sys.stderr, enabled: bool = True):
        self.label, self.total, self.done = label, total, 0
        self.best = float("inf")
        self._bar = None
        if enabled and getattr(stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, file=stream, leave=True,
                             dynamic_ncols=True, unit="run")

    def step(self, f: float | None = None) -> None:
        """Advance by one item, remembering the best objective seen."""
        self.done += 1
        if f is not None:
            self.best = min(self.best, f)
        if self._bar is not None:
            self._bar.set_postfix_str(f"best M={self.best:.5g}", refresh=False)
            self._bar.update(1)
            if self.done >= self.total:
                self._bar.close()

    def step_to_end(self) -> None:
        """Finish the bar when the work ended early (the total was an upper bound)."""
        if self._bar is not None:
            self._bar.close()


@dataclass
class RobotOutcome:
    """Everything the study found for one robot (turned into ``<robot>.json``)."""

    robot: str
    evaluator: NestedEvaluator
    runs: list
    minima: list
    lifted: list
    final_method: str
    final: Evaluation
    grid: Evaluation
    certification: object | None
    published: dict
    wall_time: dict
    hopping: object | None = None
    exact: object | None = None
    exchange: list | None = None


class _StageSolver:
    """A solver of one study stage, built once per worker process.

    It holds the robot's nested evaluator and its lifted NLP (built once, reused by every
    solve of the process).
    """

    def __init__(self, study: Study, robot_name: str):
        from optdesign.optimize.lifted import LiftedProblem

        self.study = study
        self.evaluator = make_evaluator(study, robot_name)
        self.problem = LiftedProblem(self.evaluator.problem, study.lifted)


class LiftedSolver(_StageSolver):
    """One lifted solve from a start design, re-verified (built once per worker process).

    ``solver(x0)`` runs :func:`~optdesign.optimize.lifted.lift` (with the study's rounds of
    re-branching) and re-evaluates a converged design with the nested evaluator, with the
    paper's six seeds (``M_paper_seeds``) and with the lifted joints added as seeds
    (``M_reverified``, the M that ranks the design).
    """

    def __call__(self, item) -> dict:
        """The record of one lifted solve from ``x0`` or ``(x0, abandon_above)``.

        ``abandon_above``: stop re-branching once the objective exceeds it (see
        :func:`~optdesign.optimize.lifted.lift`).
        """
        from optdesign.optimize.lifted import lift

        x0, abandon = item if isinstance(item, tuple) else (item, None)
        ev = self.evaluator
        x0 = np.asarray(x0, float)
        try:
            res = lift(ev, x0, self.problem, rounds=self.study.lifted.rounds,
                       abandon_above=abandon)
        except (InputError, SolverError) as exc:  # one failed start must not end the study
            return {"start_x": x0, "result": failed_lift(self.problem, x0, str(exc))}
        rec = {"start_x": x0, "result": res}
        if res.success:
            rec.update(reverified(ev, res))
        return rec


def with_lifted_seeds(ev: NestedEvaluator, res) -> Evaluation:
    """The nested evaluation at a lifted result's design with its joints added as seeds.

    Its M is ``M_reverified``, the M that ranks designs in the study.
    """
    return ev.evaluate(res.x, extra_seeds=np.clip(res.q, ev.joint_lower, ev.joint_upper))


def reverified(ev: NestedEvaluator, res, evaluation: Evaluation | None = None) -> dict:
    """A converged lifted result re-evaluated by the nested evaluator.

    ``M_paper_seeds``: with the paper's six seeds; ``M_reverified`` and ``evaluation``:
    :func:`with_lifted_seeds` (passed in as ``evaluation`` when already computed).
    """
    with_q = with_lifted_seeds(ev, res) if evaluation is None else evaluation
    return {"M_paper_seeds": ev.evaluate(res.x).M, "M_reverified": with_q.M,
            "evaluation": with_q}


def lifted_optima(lifted: list[dict]) -> list:
    """The lifted records as :class:`~optdesign.optimize.hopping.Optimum` (start archive)."""
    from optdesign.optimize.hopping import Optimum

    return [Optimum(r["result"].x, r.get("M_reverified", float("inf")), ("start", k),
                    r["start_x"], r) for k, r in enumerate(lifted)]


class ExchangeSolver(_StageSolver):
    """Branch exchanges (:mod:`optdesign.optimize.exchange`) from one lifted optimum.

    ``solver(result)`` runs :func:`~optdesign.optimize.exchange.exchange_descent` from a
    converged :class:`~optdesign.optimize.lifted.LiftedResult` and returns a record like
    :class:`LiftedSolver`'s (``result``, ``M_reverified``, ``evaluation``) with the
    ``outcome`` (:class:`~optdesign.optimize.exchange.ExchangeOutcome` without its result).
    """

    def __call__(self, start) -> dict:
        """The record of the exchange descent from the lifted result ``start``."""
        from optdesign.optimize.exchange import exchange_descent

        ev = self.evaluator
        # every re-verification, by result object (the returned result is among them and
        # alive, so its id is its own): the final record reuses it instead of evaluating again
        seen: dict[int, Evaluation] = {}

        def reverify(r) -> float:
            seen[id(r)] = with_lifted_seeds(ev, r)
            return seen[id(r)].M

        out = exchange_descent(ev, self.problem, start, reverify, self.study.exchange,
                               rounds=self.study.lifted.rounds)
        rec = {"start_x": np.asarray(start.x, float), "result": out.result,
               "outcome": replace(out, result=None)}
        rec.update(reverified(ev, out.result, seen.get(id(out.result))))
        return rec


class DescentSolver(_StageSolver):
    """The closed-form descent (:mod:`optdesign.optimize.descent`) from one lifted optimum.

    ``solver((result, seed))`` runs :func:`~optdesign.optimize.descent.descend` from a
    converged :class:`~optdesign.optimize.lifted.LiftedResult` and returns a record like
    :class:`LiftedSolver`'s (``result``, ``M_reverified``, ``evaluation``) with the
    ``outcome`` (:class:`~optdesign.optimize.descent.DescentOutcome` without its result).
    """

    def __call__(self, item) -> dict:
        """The record of the descent from ``item = (lifted result, CMA-ES seed)``."""
        from optdesign.optimize.descent import descend

        start, seed = item
        ev = self.evaluator
        try:
            out = descend(ev, self.problem, start, self.study.descent, seed,
                          lift_rounds=self.study.lifted.rounds)
        except (InputError, SolverError) as exc:  # one failed descent must not end the study
            return {"start_x": np.asarray(start.x, float),
                    "result": failed_lift(self.problem, start.x, str(exc))}
        rec = {"start_x": np.asarray(start.x, float), "result": out.result,
               "outcome": replace(out, result=None)}
        rec.update(reverified(ev, out.result))
        return rec


class KickSolver(_StageSolver):
    """One design kick (:func:`~optdesign.optimize.descent.kicked_descent`).

    ``solver((result, x_kick, kick))`` solves from the kicked design ``x_kick`` of the
    converged lifted ``result``; the record is like :class:`DescentSolver`'s.
    """

    def __call__(self, item) -> dict:
        """The record of the kick ``item = (lifted result, kicked design, (variable, ±1))``."""
        from optdesign.optimize.descent import kicked_descent

        start, x_kick, kick = item
        ev = self.evaluator
        try:
            out = kicked_descent(ev, self.problem, start, x_kick, kick, self.study.descent)
        except (InputError, SolverError) as exc:  # one failed kick must not end the study
            return {"start_x": np.asarray(x_kick, float),
                    "result": failed_lift(self.problem, x_kick, str(exc))}
        rec = {"start_x": np.asarray(x_kick, float), "result": out.result,
               "outcome": replace(out, result=None)}
        rec.update(reverified(ev, out.result))
        return rec


class SettleSolver(_StageSolver):
    """One settling solve (step 8 of :mod:`optdesign.optimize.hopping`).

    ``solver((result, evaluation))`` solves the lifted NLP from the converged lifted
    ``result``'s design with the joints of its re-verification ``evaluation`` (the record's
    joints; the result's own where a point has none); the record is like
    :class:`LiftedSolver`'s.
    """

    def __call__(self, item) -> dict:
        """The record of the solve from ``item = (lifted result, its evaluation)``."""
        start, evaluation = item
        ev = self.evaluator
        q = np.where(np.isfinite(evaluation.q), evaluation.q, start.q)
        try:
            res = self.problem.solve(np.asarray(start.x, float),
                                     np.clip(q, ev.joint_lower, ev.joint_upper))
        except (InputError, SolverError) as exc:  # a failed solve must not end the study
            return {"start_x": np.asarray(start.x, float),
                    "result": failed_lift(self.problem, start.x, str(exc))}
        rec = {"start_x": np.asarray(start.x, float), "result": res}
        if res.success:
            rec.update(reverified(ev, res))
        return rec


def failed_lift(problem, x0: np.ndarray, message: str):
    """A :class:`~optdesign.optimize.lifted.LiftedResult` recording a start that raised."""
    from optdesign.optimize.lifted import LiftedResult

    nan = np.full(problem.N, np.nan)
    return LiftedResult(x=x0, q=np.full((problem.N, problem.n), np.nan),
                        w=np.full((problem.N, 6), np.nan), objective=float("inf"),
                        status=f"error: {message}", success=False, iterations=0,
                        wall_time=0.0, mu=nan, kappa=nan, constraint_violation=float("nan"))


def _lift_all(study: Study, ev: NestedEvaluator, runs, executor: Executor,
              progress_enabled: bool, chain: int = 0) -> list[dict]:
    """Lift the best feasible minima of ``from_starts`` nested runs; re-verify each.

    Only the first ``from_starts`` nested starts feed the lifted method, so that its cost
    (those runs plus the NLP solves) can be compared with the full nested MultiStart; chain
    c of the hopping (``[hopping] chains``) lifts those of runs ``c·from_starts`` to
    ``(c+1)·from_starts − 1``.
    """
    ms = study.multistart
    n = study.lifted.from_starts
    minima = merge_minima(runs[chain * n: (chain + 1) * n], ms.function_tolerance,
                          ms.x_tolerance)
    # feasible minima first; if there are too few, the least infeasible ones (the graded
    # penalty ranks them by distance to feasibility), which the NLP may still repair
    feasible = [m for m in minima if m.f < ev.infeasible_from]
    rest = [m for m in minima if m.f >= ev.infeasible_from]
    chosen = (feasible + rest)[: study.lifted.starts]
    if not chosen:
        return []
    bar = Progress(f"[{ev.spec.name}] lifted" + (f" (chain {chain})" if chain else ""),
                   len(chosen), enabled=progress_enabled)
    out = executor.map(LiftedSolver, (study, ev.spec.name), [m.x for m in chosen],
                       progress=lambda r: bar.step(r.get("M_reverified")))
    for m, rec in zip(chosen, out):
        rec["start_M"] = float(m.f)
    return out


def _hop(study: Study, ev: NestedEvaluator, robot_name: str, chain_lifted: list[list[dict]],
         executor: Executor, progress_enabled: bool):
    """Basin hopping (:mod:`optdesign.optimize.hopping`) from each chain's lifted optima."""
    from optdesign.optimize.hopping import pooled_basin_hopping

    hs = study.hopping_for(robot_name)
    most = (len(chain_lifted) * hs.generations
            + (hs.polish_generations if hs.polish_steps else 0))
    bar = Progress(f"[{ev.spec.name}] hopping", most * hs.elite * hs.per_elite,
                   enabled=progress_enabled)  # shrunk to the solves run at the end

    def solve_batch(xs, abandon_above):
        recs = executor.map(LiftedSolver, (study, ev.spec.name),
                            [(x, abandon_above) for x in xs],
                            progress=lambda r: bar.step(r.get("M_reverified")))
        return [(r["result"].x, r.get("M_reverified", float("inf")), r) for r in recs]

    # chain 0 keeps the seed of the single search; the others lie 100 apart (< 1000, the
    # distance between robots)
    first = study.seed + 1000 * robot_index(study, robot_name) + 7
    seeds = [first + 100 * c for c in range(len(chain_lifted))]

    def descend(optima):  # finite M: converged lifted results, re-verified
        dbar = Progress(f"[{ev.spec.name}] descent", len(optima), enabled=progress_enabled)
        recs = executor.map(DescentSolver, (study, ev.spec.name),
                            [(o.payload["result"], seeds[0] + 50 + k)
                             for k, o in enumerate(optima)],
                            progress=lambda r: dbar.step(r.get("M_reverified")))
        return [(r["result"].x, r.get("M_reverified", float("inf")), r) for r in recs]

    ds = study.descent

    def kick(optimum):  # the best of the archive: a converged lifted result, re-verified
        from optdesign.optimize.descent import kick_designs

        res = optimum.payload["result"]
        kicks = kick_designs(res.x, ev.lower, ev.upper, ds.kick_fraction)
        kbar = Progress(f"[{ev.spec.name}] kicks", len(kicks), enabled=progress_enabled)
        recs = executor.map(KickSolver, (study, ev.spec.name),
                            [(res, xk, k) for k, xk in kicks],
                            progress=lambda r: kbar.step(r.get("M_reverified")))
        return [(r["result"].x, r.get("M_reverified", float("inf")), r) for r in recs]

    def settle(optimum):  # the best of the archive: a converged lifted result, re-verified
        rec = executor.map(SettleSolver, (study, ev.spec.name),
                           [(optimum.payload["result"], optimum.payload["evaluation"])])[0]
        return rec["result"].x, rec.get("M_reverified", float("inf")), rec

    kicks_on = ds.kick_passes > 0 and ds.elites > 0 and ev.problem.clearance is None
    result = pooled_basin_hopping(solve_batch, [lifted_optima(L) for L in chain_lifted],
                                  ev.lower, ev.upper, hs, seeds, descend=descend,
                                  descend_elites=ds.elites, descend_distance=ds.x_tolerance,
                                  kick=kick if kicks_on else None, kick_passes=ds.kick_passes,
                                  settle=settle, settle_solves=ds.settle_solves)
    if progress_enabled and bar.done < bar.total:
        bar.total = bar.done
        bar.step_to_end()
    return result


def exchange_starts(study: Study, ev: NestedEvaluator, lifted: list[dict], hopping) -> list:
    """The converged lifted results the exchange starts from: the ``elites`` best distinct.

    From the hopping archive when hopping ran, else from the lifted starts; distinct by
    the exchange's ``elite_distance`` (:func:`~optdesign.optimize.hopping.distinct`).
    """
    from optdesign.optimize.hopping import distinct

    pool = list(hopping.archive) if hopping is not None else lifted_optima(lifted)
    pool = [o for o in pool if o.payload is not None and o.payload["result"].success]
    es = study.exchange
    chosen = distinct(pool, ev.lower, ev.upper, es.elite_distance, study.hopping.rtol)
    return [o.payload["result"] for o in chosen[: es.elites]]


def _exchange(study: Study, ev: NestedEvaluator, lifted: list[dict], hopping,
              executor: Executor, progress_enabled: bool) -> list[dict]:
    """Branch exchanges from the best distinct optima found (:func:`exchange_starts`)."""
    starts = exchange_starts(study, ev, lifted, hopping)
    if not starts:
        return []
    bar = Progress(f"[{ev.spec.name}] exchange", len(starts), enabled=progress_enabled)
    return executor.map(ExchangeSolver, (study, ev.spec.name), starts,
                        progress=lambda r: bar.step(r.get("M_reverified")))


def robot_index(study: Study, robot_name: str) -> int:
    """The robot's place in the study *file's* robot list (it derives the robot's seeds).

    Taken from the file, not from ``study.robots``, so that ``optdesign run --robots R``
    gives robot R the same starts, and hence the same optimum, as the full study.
    """
    listed = study.listed_robots or (study.raw or {}).get("robots")
    if isinstance(listed, (list, tuple)) and robot_name in listed:
        return listed.index(robot_name)
    return study.robots.index(robot_name)


def run_robot(study: Study, robot_name: str, *, executor: Executor | None = None,
              progress_enabled: bool = True,
              log: Callable[[str], None] = print,
              checkpoints: CheckpointStore | None = None) -> RobotOutcome:
    """Run the study's methods for one robot (see module docstring).

    Args:
        study: The study.
        robot_name: One of its robots.
        executor: Where the local solves run
            (:class:`~optdesign.optimize.executor.Executor`; default: this process).
        progress_enabled: Show a progress bar on stderr.
        log: Where to report notable outcomes.
        checkpoints: Where every finished start of every stage (nested local solve, lifted
            start, hopping solve, exact judgement) is stored the moment it finishes, and
            taken from instead of being computed again
            (:class:`~optdesign.optimize.checkpoint.CheckpointingExecutor`); None: none.
    """
    executor = executor if executor is not None else InProcessExecutor()
    stored = None
    if checkpoints is not None:
        executor = stored = CheckpointingExecutor(executor, checkpoints)
    ev = make_evaluator(study, robot_name)
    ms = study.multistart
    seed = study.seed + 1000 * robot_index(study, robot_name)
    starts = start_points(ev.lower, ev.upper, ms.starts, seed)
    bar = Progress(f"[{robot_name}] nested", len(starts), enabled=progress_enabled)
    t0 = time.perf_counter()
    runs = multistart(make_evaluator, (study, robot_name), starts, ev.lower, ev.upper,
                      executor=executor, progress=lambda r: bar.step(r.f),
                      method=ms.local_solver, max_iter=ms.max_local_iterations,
                      max_evaluations=ms.max_local_evaluations,
                      fd_step=ms.fd_step, f_scale=1e4)
    minima = merge_minima(runs, ms.function_tolerance, ms.x_tolerance)
    wall = {"nested": time.perf_counter() - t0,
            # cost ledger in process-seconds (independent of the number of workers)
            "nested_cost": sum(r.wall_time for r in runs)}
    if minima[0].f >= ev.infeasible_from:
        log(f"[{robot_name}] every start ended infeasible (best M = {minima[0].f:.3g} ≥ "
            f"penalty × min λ = {ev.infeasible_from:.3g}); recorded as infeasible")
    best_nested = ev.evaluate(minima[0].x)
    final_method, final = "nested", best_nested
    lifted: list[dict] = []
    hopping = None
    if "lifted" in study.methods:
        t1 = time.perf_counter()
        lifted = _lift_all(study, ev, runs, executor, progress_enabled)
        wall["lifted"] = time.perf_counter() - t1
        n_from = min(study.lifted.from_starts, len(runs))
        wall["lifted_cost"] = (sum(r.wall_time for r in runs[:n_from])
                               + sum(r["result"].wall_time for r in lifted))
        ok = [r for r in lifted if "evaluation" in r]
        if ok:
            best = min(ok, key=lambda r: r["M_reverified"])
            if best["M_reverified"] < final.M:
                final_method, final = "lifted", best["evaluation"]
    if "hopping" in study.methods and lifted:
        t2 = time.perf_counter()
        hs = study.hopping_for(robot_name)
        chain_lifted = [lifted] + [_lift_all(study, ev, runs, executor, progress_enabled, c)
                                   for c in range(1, hs.chains)]
        hopping = _hop(study, ev, robot_name, chain_lifted, executor, progress_enabled)
        wall["hopping"] = time.perf_counter() - t2
        n_other = (hs.chains - 1) * study.lifted.from_starts
        wall["hopping_cost"] = wall["lifted_cost"] + sum(
            r.wall_time for r in runs[study.lifted.from_starts:][:n_other]) + sum(
            r["result"].wall_time for L in chain_lifted[1:] for r in L) + sum(
            o.payload["result"].wall_time for o in hopping.archive if o.origin[0] != "start")
        best = hopping.best(ev.lower, ev.upper, hs.rtol)
        # the lifted starts of chains 1… are part of the hopping's search
        if (best.origin[0] != "start" or best.chain > 0) and best.M < final.M:
            final_method, final = "hopping", best.payload["evaluation"]
    exchange = None
    if "exchange" in study.methods and lifted:
        t4 = time.perf_counter()
        exchange = _exchange(study, ev, lifted, hopping, executor, progress_enabled)
        wall["exchange"] = time.perf_counter() - t4
        wall["exchange_cost"] = sum(r["outcome"].wall_time for r in exchange)
        ok = [r for r in exchange if "evaluation" in r]
        if ok:
            best = min(ok, key=lambda r: r["M_reverified"])
            if best["M_reverified"] < final.M * (1.0 - study.exchange.rtol):
                final_method, final = "exchange", best["evaluation"]
    exact = None
    if "exact" in study.methods:
        t3 = time.perf_counter()
        exact = _exact_search(study, ev, robot_name, final, executor, progress_enabled, log)
        wall["exact"] = time.perf_counter() - t3
        # a design failing a point is final only when no method found a feasible one: then
        # it is the closest to buildable by the exact judge (lower graded M)
        if exact is not None and exact.best.evaluation.M < final.M and (
                exact.best.all_free or not final.all_feasible):
            final_method, final = "exact", exact.best.evaluation
    grid_ev = NestedEvaluator(study, robot_name, points="grid48")
    grid = grid_ev.evaluate(final.x, extra_seeds=_finite_rows(final.q))
    cert = certify_design(ev, final)
    published = evaluate_published(study, ev, robot_name)
    if stored is not None and sum(stored.reused.values()):
        log(f"[{robot_name}] {resume_line(stored)}")
    return RobotOutcome(robot_name, ev, runs, minima, lifted, final_method, final, grid, cert,
                        published, wall, hopping, exact, exchange)


def resume_line(stored: CheckpointingExecutor) -> str:
    """``resumed: R of T solves from checkpoints (stage r/t, …)``: what a resumed run reused."""
    stages = sorted(set(stored.reused) | set(stored.computed) | set(stored.repeated))
    reused = sum(stored.reused.values())
    asked = {s: stored.reused[s] + stored.computed[s] + stored.repeated[s] for s in stages}
    total = sum(asked.values())
    per = ", ".join(f"{s} {stored.reused[s]}/{asked[s]}" for s in stages)
    return f"resumed: {reused} of {total} solves from checkpoints ({per})"


def _exact_search(study: Study, ev: NestedEvaluator, robot_name: str, final: Evaluation,
                  executor, progress_enabled: bool, log):
    """The exact-judge search (:mod:`optdesign.optimize.exact_judge`) from the best design.

    None (and a log line) for a chain without a closed form.
    """
    from optdesign.collision.settings import DEFAULT_LIFT
    from optdesign.optimize.exact_judge import exact_search

    c = study.clearance
    requirement = {"arm": c.min_clearance, "bracket": c.bracket_clearance,
                   "obstacles": tuple(c.obstacles)}
    most = study.exact.evaluations + study.exact.restarts * study.exact.restart_evaluations
    bar = Progress(f"[{robot_name}] exact", most, enabled=progress_enabled)  # shrunk at the end
    seed = study.seed + 1000 * robot_index(study, robot_name) + 13
    unconstrained = _unconstrained_design(study, ev, robot_name, log)
    try:
        result = exact_search((ev.problem, requirement, study.exact), final.x, ev.lower,
                              ev.upper, study.exact, seed, executor, progress=bar.step,
                              lift=DEFAULT_LIFT, unconstrained=unconstrained)
    except InputError as exc:  # a chain without a closed form: the judge has no candidates
        bar.step_to_end()
        log(f"[{robot_name}] exact judge skipped: {exc}")
        return None
    if progress_enabled and bar.done < bar.total:
        bar.total = bar.done
        bar.step_to_end()
    return result


def _unconstrained_design(study: Study, ev: NestedEvaluator, robot_name: str, log
                          ) -> np.ndarray | None:
    """The design of the study's ``compare_with`` results for this robot, or None.

    Only read when the exact search may restart (``[exact] restarts > 0``); a missing or
    unreadable record is logged and the restart from it skipped.
    """
    ref = study.clearance.compare_with
    if study.exact.restarts == 0 or ref is None:
        return None
    from optdesign.results_format.files import read_json, record_path

    path = record_path(ref, robot_name)
    try:
        design = read_json(path)["design"]
        return ev.problem.vector({k: float(design[k]) for k in ev.problem.variables})
    except (OptdesignError, KeyError, TypeError, ValueError) as exc:
        log(f"[{robot_name}] exact search: no restart from the unconstrained optimum "
            f"({path}: {exc!r})")
        return None


def _finite_rows(q: np.ndarray) -> np.ndarray | None:
    rows = q[np.isfinite(q).all(axis=1)]
    return rows if len(rows) else None


def certify_design(ev: NestedEvaluator, evaluation: Evaluation):
    """Closed-form certification of a design's 21 IK choices (UR5, UR5+1, Panda), else None."""
    return ev.certify(evaluation.x, evaluation.mu)


#: Readings of Table 2's p_s considered (it lies outside the bounds of paper 001 §4): as
#: printed, and sign flips.
CONVENTIONS = {
    "as printed": np.array([1.0, 1.0, 1.0]),
    "y_s, z_s negated": np.array([1.0, -1.0, -1.0]),
    "p_s negated (base in patient frame)": np.array([-1.0, -1.0, -1.0]),
}


def evaluate_published(study: Study, ev: NestedEvaluator, robot_name: str) -> dict:
    """Table 2's optimum of a robot evaluated in our model under each reading of p_s."""
    pub = study.published.get(robot_name)
    if not pub:
        return {}
    out = {}
    for name, sign in CONVENTIONS.items():
        named = dict(pub)
        x = ev.vector({k: named[k] for k in ev.variables})
        x[:3] = x[:3] * sign
        inside = bool(np.all((x >= ev.lower - 1e-12) & (x <= ev.upper + 1e-12)))
        e = ev.evaluate(x)
        out[name] = {"x": x, "inside_bounds": inside, "evaluation": e,
                     "closed_form_unreachable": _closed_form_unreachable(ev, x)}
    return out


def _closed_form_unreachable(ev: NestedEvaluator, x: np.ndarray) -> int | None:
    """Number of the 21 target poses with no closed-form IK branch, None without a closed form.

    Whether the chain has a closed form is decided by its structure
    (:func:`optdesign.ik.certify.closed_form_solutions` raises InputError otherwise).
    """
    from optdesign.ik.certify import closed_form_solutions
    from optdesign.robots import Robot

    p_s, design = ev.split(x)
    try:
        _, valid = closed_form_solutions(Robot(ev.spec, design), ev.points.poses(p_s))
    except InputError:
        return None
    return int(np.sum(~valid.any(axis=1)))

