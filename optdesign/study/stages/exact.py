"""The ``exact`` stage: the design search judged on the exact meshes (studies with clearance).

CMA-ES from the best design so far, every design judged by the exact judge
(:mod:`optdesign.optimize.exact_judge`): each target's closed-form IK candidates checked on
the FCL meshes against the clearance requirement; while no design passes every point, up
to ``restarts`` further searches, the first from the unconstrained optimum (the design of
the ``compare_with`` results). Its best design is taken when its M is lower and every point
passes, or when the best design so far fails a point (then it is the closest to buildable).
"""

from __future__ import annotations

import numpy as np

from optdesign.study.stages.base import SearchArchive, SearchContext, Stage, StageWork


def unconstrained_design(context: SearchContext, settings) -> np.ndarray | None:
    """The design of the ``compare_with`` results for this robot, or None.

    Only read when the search may restart (``[exact] restarts > 0``); a missing or
    unreadable record is logged and the restart from it skipped.
    """
    from optdesign.errors import OptdesignError
    from optdesign.results_format.files import read_json, record_path

    ref = context.compare_with
    if settings.restarts == 0 or ref is None:
        return None
    path = record_path(ref, context.robot)
    problem = context.problem
    try:
        design = read_json(path)["design"]
        return problem.vector({k: float(design[k]) for k in problem.variables})
    except (OptdesignError, KeyError, TypeError, ValueError) as exc:
        context.log(f"[{context.robot}] exact search: no restart from the unconstrained "
                    f"optimum ({path}: {exc!r})")
        return None


class ExactStage(Stage):
    """CMA-ES over the design, every design judged on the exact meshes.

    Args:
        settings: The ``[exact]`` table (:class:`~optdesign.optimize.settings.ExactSettings`).
    """

    name = "exact"
    requires = ("nested",)
    table = "clearance"

    def __init__(self, settings):
        self.settings = settings

    @classmethod
    def from_study(cls, study, robot: str) -> ExactStage:
        """The stage with the study's ``[exact]`` settings."""
        return cls(study.exact)

    def search(self, context: SearchContext, archive: SearchArchive) -> StageWork:
        """Search from the best design so far; take its best design (class docstring)."""
        from optdesign.collision.settings import DEFAULT_LIFT
        from optdesign.errors import InputError
        from optdesign.optimize.exact_judge import exact_search
        from optdesign.study.solvers import Progress

        s, final = self.settings, archive.best
        most = s.evaluations + s.restarts * s.restart_evaluations
        bar = Progress(f"[{context.robot}] exact", most,
                       enabled=context.progress)  # shrunk at the end
        unconstrained = unconstrained_design(context, s)
        try:
            result = exact_search((context.problem, context.requirement, s), final.x,
                                  context.lower, context.upper, s, context.seed + 13,
                                  context.executor, progress=bar.step, lift=DEFAULT_LIFT,
                                  unconstrained=unconstrained)
        except InputError as exc:  # a chain without a closed form: the judge has no candidates
            bar.step_to_end()
            context.log(f"[{context.robot}] exact judge skipped: {exc}")
            return StageWork(cost_s=None, details={"skipped": str(exc)})
        if context.progress and bar.done < bar.total:
            bar.total = bar.done
            bar.step_to_end()
        archive.exact = result
        # a design failing a point is final only when no method found a feasible one: then
        # it is the closest to buildable by the exact judge (lower graded M)
        if result.best.evaluation.M < final.M and (
                result.best.all_free or not final.all_feasible):
            archive.take(self.name, result.best.evaluation)
        return StageWork(result.evaluations, None, {
            "all_free": bool(result.best.all_free), "searches": len(result.searches),
            "points_passed": int(result.best.evaluation.feasible.sum())})
