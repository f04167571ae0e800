"""The ``exact`` stage: the design search judged on the exact meshes (studies with clearance).

CMA-ES over the design, every design judged by the exact judge
(:mod:`optdesign.optimize.exact_judge`): each target's closed-form IK candidates checked on
the FCL meshes against the clearance requirement. The buildable designs lie in many
separate funnels, and one search ends in the funnel of its start; so the stage searches
from ``starts`` designs (:func:`start_designs`): the best design so far, the unconstrained
optimum (the design of the ``compare_with`` results), and the nested minima that the judge
itself ranks best; then ``restarts`` narrower searches from the best of them. Its best
design is taken when its M is lower and every point passes, or when the best design so far
fails a point (then it is the closest to buildable).
"""

from __future__ import annotations

import numpy as np

from optdesign.study.stages.base import SearchArchive, SearchContext, Stage, StageWork


def unconstrained_design(context: SearchContext, settings) -> np.ndarray | None:
    """The design of the ``compare_with`` results for this robot, or None.

    A missing or unreadable record is logged and the start from it skipped.
    """
    from optdesign.errors import OptdesignError
    from optdesign.results_format.files import read_json, record_path

    ref = context.compare_with
    if ref is None:
        return None
    path = record_path(ref, context.robot)
    problem = context.problem
    try:
        design = read_json(path)["design"]
        return problem.vector({k: float(design[k]) for k in problem.variables})
    except (OptdesignError, KeyError, TypeError, ValueError) as exc:
        context.log(f"[{context.robot}] exact search: no start from the unconstrained "
                    f"optimum ({path}: {exc!r})")
        return None


#: Two starts closer than this (largest difference of a variable, as a fraction of its
#: range) are one start: CMA-ES's first step (σ of 0.1–0.3 of the range) covers both.
SAME_START = 0.05


def start_designs(context: SearchContext, archive: SearchArchive, settings, merge
                  ) -> tuple[list[tuple[str, np.ndarray]], int]:
    """The designs the exact search starts from, and the judgements spent choosing them.

    In order: the best design so far (``"study"``), the unconstrained optimum, then — while
    fewer than ``settings.starts`` — the distinct nested minima in the order of the exact
    judge's M at them (``"nested minimum"``; each judged once, the judgements counted).
    The nested method ranks its minima by the conservative sphere proxy, under which most
    are penalised; the judge ranks them by what the search will optimise.
    """
    from optdesign.optimize.exact_judge import make_judge
    from optdesign.optimize.multistart import merge_minima

    span = context.upper - context.lower
    chosen: list[tuple[str, np.ndarray]] = [("study", np.asarray(archive.best.x, float))]
    free = unconstrained_design(context, settings)
    if free is not None:
        chosen.append(("unconstrained", free))

    def new(x) -> bool:
        return all(np.max(np.abs(x - y) / span) > SAME_START for _, y in chosen)

    chosen = chosen[: settings.starts]
    judged = 0
    if len(chosen) < settings.starts and archive.runs:
        minima = [np.asarray(m.x, float) for m in merge_minima(
            archive.runs, merge.function_tolerance, merge.x_tolerance)]
        minima = [x for x in minima if new(x)]
        J = context.executor.map(make_judge, (context.problem, context.requirement, settings),
                                 minima)
        judged = len(J)
        for k in np.argsort([j.evaluation.M for j in J], kind="stable"):
            if len(chosen) >= settings.starts:
                break
            if new(minima[k]):
                chosen.append(("nested minimum", minima[k]))
    return chosen, judged


class ExactStage(Stage):
    """CMA-ES over the design, every design judged on the exact meshes.

    Tables: ``exact``, the ``[exact]`` table (:class:`~optdesign.optimize.settings.
    ExactSettings`); ``multistart``, the ``[multistart]`` table (its tolerances merge the
    nested minima). The study file must have a ``[clearance]`` table (its requirement
    reaches the stage through the context).
    """

    name = "exact"
    requires = ("nested",)
    tables = ("exact", "multistart")
    file_table = "clearance"

    def search(self, context: SearchContext, archive: SearchArchive) -> StageWork:
        """Search from the start designs; take the best design found (module docstring)."""
        from optdesign.collision.settings import DEFAULT_LIFT
        from optdesign.errors import InputError
        from optdesign.optimize.exact_judge import exact_search
        from optdesign.study.solvers import Progress

        s, final = self.exact, archive.best
        most = s.starts * s.evaluations + s.restarts * s.restart_evaluations
        bar = Progress(f"[{context.robot}] exact", most,
                       enabled=context.progress)  # shrunk at the end
        try:
            starts, judged = start_designs(context, archive, s, self.multistart)
            result = exact_search((context.problem, context.requirement, s), starts,
                                  context.lower, context.upper, s, context.seed + 13,
                                  context.executor, progress=bar.step, lift=DEFAULT_LIFT)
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
        return StageWork(result.evaluations + judged, None, {
            "all_free": bool(result.best.all_free), "searches": len(result.searches),
            "starts_judged": judged,
            "points_passed": int(result.best.evaluation.feasible.sum())})
