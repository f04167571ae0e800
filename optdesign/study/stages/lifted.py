"""The ``lifted`` stage: the best distinct nested minima lifted into one NLP each.

One NLP (CasADi + IPOPT, :mod:`optdesign.optimize.lifted`) over design, joints of every
point and a unit wrench per point, from each of the ``starts`` best distinct minima of the
first ``from_starts`` nested runs (feasible ones first); every lifted design is re-verified
by the nested evaluator (with the paper's six seeds, and with the lifted joints added as
seeds: ``M_reverified``, the M that ranks it). Only the first ``from_starts`` runs feed it,
so that its cost (those runs plus its NLP solves, in process-seconds; the records'
``lifted.cost_process_seconds``) compares with the whole nested MultiStart.
"""

from __future__ import annotations

from optdesign.study.stages.base import SearchArchive, SearchContext, Stage, StageWork


def nlp_solves(rec: dict) -> int:
    """IPOPT solves behind one lifted record: its rounds, or its descent's solves."""
    if "outcome" in rec and hasattr(rec["outcome"], "solves"):
        return int(rec["outcome"].solves)
    return len(rec["result"].history)


def lift_minima(context: SearchContext, settings, merge, runs, chain: int = 0) -> list[dict]:
    """Lift the best feasible minima of ``from_starts`` nested runs; re-verify each.

    Chain c of the hopping (``[hopping] chains``) lifts those of runs ``c·from_starts`` to
    ``(c+1)·from_starts − 1``; chain 0 is this stage's.

    Args:
        context: The robot's search context.
        settings: The ``[lifted]`` settings (:class:`~optdesign.optimize.settings.
            LiftedSettings`).
        merge: The ``[multistart]`` settings, whose ``function_tolerance`` and
            ``x_tolerance`` merge the runs' minima.
        runs: The nested runs, in start order.
        chain: Which ``from_starts`` runs to lift from.

    Returns:
        One record per lifted start (:class:`~optdesign.study.solvers.LiftedSolver`'s, with
        ``start_M``, the nested minimum's M).
    """
    from optdesign.optimize.multistart import merge_minima
    from optdesign.study.solvers import LiftedSolver, Progress

    ev = context.evaluator
    n = settings.from_starts
    minima = merge_minima(runs[chain * n: (chain + 1) * n], merge.function_tolerance,
                          merge.x_tolerance)
    # feasible minima first; if there are too few, the least infeasible ones (the graded
    # penalty ranks them by distance to feasibility), which the NLP may still repair
    feasible = [m for m in minima if m.f < ev.infeasible_from]
    rest = [m for m in minima if m.f >= ev.infeasible_from]
    chosen = (feasible + rest)[: settings.starts]
    if not chosen:
        return []
    bar = Progress(f"[{ev.spec.name}] lifted" + (f" (chain {chain})" if chain else ""),
                   len(chosen), enabled=context.progress)
    out = context.executor.map(LiftedSolver, context.worker, [m.x for m in chosen],
                               progress=lambda r: bar.step(r.get("M_reverified")))
    for m, rec in zip(chosen, out):
        rec["start_M"] = float(m.f)
    return out


class LiftedStage(Stage):
    """Lifted NLP solves from the best distinct nested minima.

    Tables: ``lifted``, the ``[lifted]`` table (:class:`~optdesign.optimize.settings.
    LiftedSettings`); ``multistart``, the ``[multistart]`` table (its merge tolerances).
    """

    name = "lifted"
    requires = ("nested",)
    tables = ("lifted", "multistart")

    def search(self, context: SearchContext, archive: SearchArchive) -> StageWork:
        """Lift, re-verify, and take the best re-verified design when it is lower."""
        runs = archive.runs
        lifted = lift_minima(context, self.lifted, self.multistart, runs)
        archive.lifted = lifted
        n_from = min(self.lifted.from_starts, len(runs))
        own = sum(r["result"].wall_time for r in lifted)
        archive.wall["lifted_cost"] = sum(r.wall_time for r in runs[:n_from]) + own
        ok = [r for r in lifted if "evaluation" in r]
        if ok:
            best = min(ok, key=lambda r: r["M_reverified"])
            if archive.best is None or best["M_reverified"] < archive.best.M:
                archive.take(self.name, best["evaluation"])
        return StageWork(sum(nlp_solves(r) for r in lifted), own, {
            "starts": len(lifted), "converged": len(ok),
            "cost_with_nested_starts_s": archive.wall["lifted_cost"]})
