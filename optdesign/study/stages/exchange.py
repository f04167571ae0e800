"""The ``exchange`` stage: branch exchanges from the best distinct optima found.

From the ``elites`` best distinct converged optima (of the hopping archive when the hopping
ran, else of the lifted starts; distinct by ``elite_distance``), one point at a time is
moved to another closed-form IK branch and the lifted NLP solved from there
(:mod:`optdesign.optimize.exchange`); its best design is taken when it lowers M by more
than ``[exchange] rtol``.
"""

from __future__ import annotations

from optdesign.study.stages.base import SearchArchive, SearchContext, Stage, StageWork


def exchange_starts(context: SearchContext, settings, distinct_rtol: float,
                    archive: SearchArchive) -> list:
    """The converged lifted results the exchange starts from: the ``elites`` best distinct.

    From the hopping archive when hopping ran, else from the lifted starts; distinct by
    the exchange's ``elite_distance`` (:func:`~optdesign.optimize.hopping.distinct`, ties
    within ``distinct_rtol``).
    """
    from optdesign.optimize.hopping import distinct
    from optdesign.study.solvers import lifted_optima

    pool = (list(archive.hopping.archive) if archive.hopping is not None
            else lifted_optima(archive.lifted))
    pool = [o for o in pool if o.payload is not None and o.payload["result"].success]
    chosen = distinct(pool, context.lower, context.upper, settings.elite_distance,
                      distinct_rtol)
    return [o.payload["result"] for o in chosen[: settings.elites]]


class ExchangeStage(Stage):
    """Branch exchanges from the best distinct optima.

    Args:
        settings: The ``[exchange]`` table (:class:`~optdesign.optimize.exchange.
            ExchangeSettings`).
        distinct_rtol: Relative M within which two optima tie when the distinct starts are
            chosen (the ``[hopping]`` table's ``rtol``).
    """

    name = "exchange"
    requires = ("lifted",)

    def __init__(self, settings, distinct_rtol: float):
        self.settings, self.distinct_rtol = settings, distinct_rtol

    @classmethod
    def from_study(cls, study, robot: str) -> ExchangeStage:
        """The stage with the study's ``[exchange]`` settings and ``[hopping] rtol``."""
        return cls(study.exchange, study.hopping.rtol)

    def search(self, context: SearchContext, archive: SearchArchive) -> StageWork:
        """Run the exchanges; take their best design when it is lower by ``rtol``."""
        from optdesign.study.solvers import ExchangeSolver, Progress

        if not archive.lifted:
            return StageWork(details={"skipped": "no lifted optimum to start from"},
                             ran=False)
        starts = exchange_starts(context, self.settings, self.distinct_rtol, archive)
        runs = []
        if starts:
            bar = Progress(f"[{context.robot}] exchange", len(starts),
                           enabled=context.progress)
            runs = context.executor.map(ExchangeSolver, context.worker, starts,
                                        progress=lambda r: bar.step(r.get("M_reverified")))
        archive.exchange = runs
        cost = sum(r["outcome"].wall_time for r in runs)
        archive.wall["exchange_cost"] = cost
        ok = [r for r in runs if "evaluation" in r]
        if ok:
            best = min(ok, key=lambda r: r["M_reverified"])
            if archive.best is None or best["M_reverified"] < archive.best.M * (
                    1.0 - self.settings.rtol):
                archive.take(self.name, best["evaluation"])
        return StageWork(sum(r["outcome"].solves for r in runs), cost,
                         {"starts": len(runs),
                          "kept_exchanges": sum(len(r["outcome"].exchanges) for r in runs)})
