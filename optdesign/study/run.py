"""Running a study for one robot: its search stages, then the final design's checks.

For every robot of the study, the stages its ``methods`` key lists
(:mod:`optdesign.study.stages`, one module each) run in that order on one archive of
optima, each from its own settings and the robot's search context:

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
   the lifted method's), pooled; then, on the pool, the closed-form descent
   (``[descent]``, :mod:`optdesign.optimize.descent`) from its best distinct optima with
   its design kicks, and the settling solves (``settle_solves``) of the best.
4. ``exact`` (studies with ``[clearance]``): CMA-ES from the best design so far,
   every design judged on the exact meshes (:mod:`optdesign.optimize.exact_judge`); its
   design is final when every point passes and its M is lower.

Each stage returns a report (:class:`~optdesign.study.stages.StageReport`: M before and
after, NLP solves, cost). The final design (the archive's best) is evaluated on the
48-point grid (ε) and certified by the closed-form IK where it exists (UR5, UR5+1, Panda).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from optdesign.errors import InputError
from optdesign.optimize.checkpoint import CheckpointingExecutor, CheckpointStore
from optdesign.optimize.executor import Executor, InProcessExecutor
from optdesign.study.config import Study
from optdesign.study.evaluator import Evaluation, NestedEvaluator
from optdesign.study.solvers import (  # noqa: F401 - the names run.py has always offered
    DescentSolver,
    KickSolver,
    LiftedSolver,
    Progress,
    SettleSolver,
    failed_lift,
    lifted_optima,
    make_evaluator,
    reverified,
    robot_index,
    with_lifted_seeds,
)
from optdesign.study.stages import SearchArchive, SearchContext, StageReport, build_stages


@dataclass
class RobotOutcome:
    """Everything the study found for one robot (turned into ``<robot>.json``).

    ``stages``: the report of every stage run, in order.
    """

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
    stages: list[StageReport] = field(default_factory=list)


def search_context(study: Study, robot_name: str, executor: Executor,
                   progress_enabled: bool = True,
                   log: Callable[[str], None] = print) -> SearchContext:
    """The search context of one robot: what its stages run with (never the study).

    The worker objects are built from ``(study, robot_name)`` in every process; the seed is
    the study's + 1000 × the robot's place in the study file (:func:`robot_index`); the
    clearance requirement and ``compare_with`` come from ``[clearance]``.
    """
    c = study.clearance
    requirement = None if c is None else {"arm": c.min_clearance,
                                          "bracket": c.bracket_clearance,
                                          "obstacles": tuple(c.obstacles)}
    return SearchContext(
        robot=robot_name, evaluator=make_evaluator(study, robot_name),
        worker=(study, robot_name), executor=executor,
        seed=study.seed + 1000 * robot_index(study, robot_name), progress=progress_enabled,
        log=log, requirement=requirement,
        compare_with=None if c is None else c.compare_with)


def run_robot(study: Study, robot_name: str, *, executor: Executor | None = None,
              progress_enabled: bool = True,
              log: Callable[[str], None] = print,
              checkpoints: CheckpointStore | None = None) -> RobotOutcome:
    """Run the study's stages for one robot (see module docstring).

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
    context = search_context(study, robot_name, executor, progress_enabled, log)
    ev = context.evaluator
    archive = SearchArchive()
    for stage in build_stages(study, robot_name):
        stage.run(context, archive)
    final = archive.best
    grid_ev = NestedEvaluator(study, robot_name, points="grid48")
    grid = grid_ev.evaluate(final.x, extra_seeds=_finite_rows(final.q))
    cert = certify_design(ev, final)
    published = evaluate_published(study, ev, robot_name)
    if stored is not None and sum(stored.reused.values()):
        log(f"[{robot_name}] {resume_line(stored)}")
    return RobotOutcome(robot_name, ev, archive.runs, archive.minima, archive.lifted,
                        archive.best_stage, final, grid, cert, published, archive.wall,
                        archive.hopping, archive.exact, archive.reports)


def resume_line(stored: CheckpointingExecutor) -> str:
    """``resumed: R of T solves from checkpoints (stage r/t, …)``: what a resumed run reused."""
    stages = sorted(set(stored.reused) | set(stored.computed) | set(stored.repeated))
    reused = sum(stored.reused.values())
    asked = {s: stored.reused[s] + stored.computed[s] + stored.repeated[s] for s in stages}
    total = sum(asked.values())
    per = ", ".join(f"{s} {stored.reused[s]}/{asked[s]}" for s in stages)
    return f"resumed: {reused} of {total} solves from checkpoints ({per})"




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

