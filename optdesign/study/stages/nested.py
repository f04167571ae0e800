"""The ``nested`` stage: the paper's method, MultiStart of a local solver (Algorithm 1).

Uniform start points within the bounds (seeded by the robot's seed), one local solve of
the nested evaluator from each, minima merged with FunctionTolerance / XTolerance
(:mod:`optdesign.optimize.multistart`). It fills the archive's ``runs`` and ``minima``;
its best minimum, re-evaluated, is the first best design.
"""

from __future__ import annotations

from optdesign.study.stages.base import SearchArchive, SearchContext, Stage, StageWork


class NestedStage(Stage):
    """MultiStart of the local solver on the nested evaluator.

    Tables: ``multistart``, the study's ``[multistart]`` table
    (:class:`~optdesign.study.config.MultistartSettings`).
    """

    name = "nested"
    tables = ("multistart",)

    def search(self, context: SearchContext, archive: SearchArchive) -> StageWork:
        """Run the MultiStart; fill ``runs`` and ``minima``; take the best minimum."""
        from optdesign.optimize.multistart import merge_minima, multistart, start_points
        from optdesign.study.solvers import Progress, make_evaluator

        ms, ev = self.multistart, context.evaluator
        starts = start_points(ev.lower, ev.upper, ms.starts, context.seed)
        bar = Progress(f"[{context.robot}] nested", len(starts), enabled=context.progress)
        runs = multistart(make_evaluator, context.worker, starts, ev.lower, ev.upper,
                          executor=context.executor, progress=lambda r: bar.step(r.f),
                          method=ms.local_solver, max_iter=ms.max_local_iterations,
                          max_evaluations=ms.max_local_evaluations,
                          fd_step=ms.fd_step, f_scale=1e4)
        minima = merge_minima(runs, ms.function_tolerance, ms.x_tolerance)
        # cost ledger in process-seconds (independent of the number of workers)
        cost = sum(r.wall_time for r in runs)
        archive.runs, archive.minima = runs, minima
        archive.wall["nested_cost"] = cost
        if minima[0].f >= ev.infeasible_from:
            context.log(f"[{context.robot}] every start ended infeasible (best M = "
                        f"{minima[0].f:.3g} ≥ penalty × min λ = {ev.infeasible_from:.3g}); "
                        "recorded as infeasible")
        archive.take(self.name, ev.evaluate(minima[0].x))
        return StageWork(len(runs), cost, {
            "starts": len(runs), "distinct_minima": len(minima),
            "feasible_minima": sum(m.f < ev.infeasible_from for m in minima),
            "evaluations": int(sum(r.n_evaluations for r in runs))})
