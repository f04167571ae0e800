"""The worker objects of a study's search stages, and what the stages share.

Each worker object (``LiftedSolver``, ``DescentSolver``, …) is built once per worker
process from the arguments ``(study, robot_name)`` (:func:`make_evaluator`) and solves one
item of a stage: a lifted solve from a start design, a closed-form descent, a design kick,
a settling solve. The stages (:mod:`optdesign.study.stages`) hand these objects to their
:class:`~optdesign.optimize.executor.Executor`; :class:`Progress` is their progress bar and
:func:`robot_index` derives a robot's seeds.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from optdesign.errors import InputError, SolverError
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


def robot_index(study: Study, robot_name: str) -> int:
    """The robot's place in the study *file's* robot list (it derives the robot's seeds).

    Taken from the file, not from ``study.robots``, so that ``optdesign run --robots R``
    gives robot R the same starts, and hence the same optimum, as the full study.
    """
    listed = study.listed_robots or (study.raw or {}).get("robots")
    if isinstance(listed, (list, tuple)) and robot_name in listed:
        return listed.index(robot_name)
    return study.robots.index(robot_name)
