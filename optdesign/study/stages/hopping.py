"""The ``hopping`` stage: basin hopping from the lifted optima, then its closing steps.

:func:`~optdesign.optimize.hopping.pooled_basin_hopping`: perturbed designs lifted in
parallel, generation by generation, until the best M stops improving; with ``[hopping]
chains`` K, K such searches, chain c from the lifted minima of nested runs
``c·from_starts`` … (chain 0 starts from the lifted stage's optima), pooled. Then, on the
pool, the closed-form descent (``[descent]``, :mod:`optdesign.optimize.descent`) from its
best distinct optima with its design kicks, and the settling solves (``settle_solves``) of
the best.

Its report lists these steps (``details["steps"]``: coarse, descent, kicks, settle, those
that ran), each with the best M before and after it, its NLP solves and its cost.
"""

from __future__ import annotations

import math

from optdesign.study.stages.base import (
    SearchArchive,
    SearchContext,
    Stage,
    StageWork,
    finite_or_none,
)
from optdesign.study.stages.lifted import lift_minima, nlp_solves


def _lowest(optima) -> float:
    """The lowest M of some hopping optima (inf for none)."""
    return min((o.M for o in optima), default=math.inf)


def _cost(o) -> float:
    """Process-seconds of one hopping optimum: its descent's, else its lifted solve's."""
    outcome = o.payload.get("outcome") if o.payload is not None else None
    if outcome is not None and hasattr(outcome, "wall_time"):
        return float(outcome.wall_time)
    return float(o.payload["result"].wall_time) if o.payload is not None else 0.0


def _solves(o) -> int:
    return nlp_solves(o.payload) if o.payload is not None else 0


def hopping_steps(result, M_start: float | None) -> list[dict]:
    """The steps of a hopping result, from the origins of its archive's optima.

    Steps (those that ran): ``coarse`` (the generations of every chain, and the lifted
    starts of chains 1…), ``descent`` (pass 0), ``kicks`` (the descent's passes ≥ 1),
    ``settle``. Each: ``{"name", "M_before", "M_after", "solves",
    "cost_s"}``, M the best of the archive up to the step's end (None: not finite).

    Args:
        result: A :class:`~optdesign.optimize.hopping.HoppingResult`.
        M_start: The search's best M before the hopping (the coarse step's M before).
    """
    arc = result.archive

    def tag(o):
        return o.origin[0]

    def kick(o):
        return tag(o) == "descent" and int(o.origin[1]) >= 1

    groups = {
        "coarse": [o for o in arc if tag(o) not in ("start", "descent", "settle")
                   or (tag(o) == "start" and o.chain > 0)],
        "descent": [o for o in arc if tag(o) == "descent" and not kick(o)],
        "kicks": [o for o in arc if kick(o)],
        "settle": [o for o in arc if tag(o) == "settle"],
    }
    after = {
        "coarse": _lowest(o for o in arc if tag(o) not in ("descent", "settle")),
        "kicks": _lowest(o for o in arc if tag(o) != "settle"),
        "settle": _lowest(arc),
    }
    after["descent"] = min([after["coarse"]] + [o.M for o in groups["descent"]])
    steps, before = [], M_start
    for name in ("coarse", "descent", "kicks", "settle"):
        members = groups[name]
        if name != "coarse" and not members:
            continue
        steps.append({"name": name, "M_before": finite_or_none(before),
                      "M_after": finite_or_none(after[name]),
                      "solves": sum(_solves(o) for o in members),
                      "cost_s": sum(_cost(o) for o in members)})
        before = after[name]
    return steps


class HoppingStage(Stage):
    """Basin hopping from the lifted optima, then its descent, kicks and settling.

    Tables: ``hopping``, the robot's ``[hopping]`` settings
    (:class:`~optdesign.optimize.hopping.HoppingSettings`, its ``[hopping.<robot>]``
    sub-table's keys over ``[hopping]``'s); ``descent``, the ``[descent]`` table
    (:class:`~optdesign.optimize.settings.DescentSettings`); ``lifted``, the ``[lifted]``
    table (chains 1… lift their own nested minima); ``multistart``, the ``[multistart]``
    table (its merge tolerances).
    """

    name = "hopping"
    requires = ("lifted",)
    tables = ("hopping", "descent", "lifted", "multistart")

    def search(self, context: SearchContext, archive: SearchArchive) -> StageWork:
        """Hop from the lifted optima; take the best hopping design when it is lower."""
        if not archive.lifted:
            return StageWork(details={"skipped": "no lifted optimum to start from"},
                             ran=False)
        hs, runs = self.hopping, archive.runs
        chain_lifted = [archive.lifted] + [
            lift_minima(context, self.lifted, self.multistart, runs, c)
            for c in range(1, hs.chains)]
        M_start = archive.best_M
        result = self._hop(context, chain_lifted)
        archive.hopping = result
        n = self.lifted.from_starts
        own_lifts = sum(r["result"].wall_time for L in chain_lifted[1:] for r in L)
        hop_solves = sum(o.payload["result"].wall_time for o in result.archive
                         if o.origin[0] != "start")
        # the ledger of the records: the lifted stage's cost, the nested runs of chains 1…,
        # their lifts and every hopping solve
        archive.wall["hopping_cost"] = archive.wall["lifted_cost"] + sum(
            r.wall_time for r in runs[n:][: (hs.chains - 1) * n]) + own_lifts + hop_solves
        best = result.best(context.lower, context.upper, hs.rtol)
        # the lifted starts of chains 1… are part of the hopping's search
        if (best.origin[0] != "start" or best.chain > 0) and (
                archive.best is None or best.M < archive.best.M):
            archive.take(self.name, best.payload["evaluation"])
        steps = hopping_steps(result, M_start)
        return StageWork(sum(s["solves"] for s in steps), sum(s["cost_s"] for s in steps),
                         {"steps": steps, "chains": len(chain_lifted),
                          "generations": result.generations,
                          "best_M": finite_or_none(best.M)})

    def _hop(self, context: SearchContext, chain_lifted: list[list[dict]]):
        """:func:`~optdesign.optimize.hopping.pooled_basin_hopping` from each chain's optima."""
        from optdesign.optimize.hopping import pooled_basin_hopping
        from optdesign.study.solvers import (
            DescentSolver,
            KickSolver,
            LiftedSolver,
            Progress,
            SettleSolver,
            lifted_optima,
        )

        hs, ds, ev, executor = self.hopping, self.descent, context.evaluator, context.executor
        worker, on = context.worker, context.progress
        most = len(chain_lifted) * hs.generations
        bar = Progress(f"[{ev.spec.name}] hopping", most * hs.elite * hs.per_elite,
                       enabled=on)  # shrunk to the solves run at the end

        def solve_batch(xs, abandon_above):
            recs = executor.map(LiftedSolver, worker, [(x, abandon_above) for x in xs],
                                progress=lambda r: bar.step(r.get("M_reverified")))
            return [(r["result"].x, r.get("M_reverified", float("inf")), r) for r in recs]

        # chain 0 keeps the seed of the single search; the others lie 100 apart (< 1000, the
        # distance between robots)
        first = context.seed + 7
        seeds = [first + 100 * c for c in range(len(chain_lifted))]

        def descend(optima):  # finite M: converged lifted results, re-verified
            dbar = Progress(f"[{ev.spec.name}] descent", len(optima), enabled=on)
            recs = executor.map(DescentSolver, worker,
                                [(o.payload["result"], seeds[0] + 50 + k)
                                 for k, o in enumerate(optima)],
                                progress=lambda r: dbar.step(r.get("M_reverified")))
            return [(r["result"].x, r.get("M_reverified", float("inf")), r) for r in recs]

        def kick(optimum):  # the best of the archive: a converged lifted result, re-verified
            from optdesign.optimize.descent import kick_designs

            res = optimum.payload["result"]
            kicks = kick_designs(res.x, ev.lower, ev.upper, ds.kick_fraction)
            kbar = Progress(f"[{ev.spec.name}] kicks", len(kicks), enabled=on)
            recs = executor.map(KickSolver, worker, [(res, xk, k) for k, xk in kicks],
                                progress=lambda r: kbar.step(r.get("M_reverified")))
            return [(r["result"].x, r.get("M_reverified", float("inf")), r) for r in recs]

        def settle(optimum):  # the best of the archive: a converged lifted result, re-verified
            rec = executor.map(SettleSolver, worker,
                               [(optimum.payload["result"], optimum.payload["evaluation"])])[0]
            return rec["result"].x, rec.get("M_reverified", float("inf")), rec

        kicks_on = ds.kick_passes > 0 and ds.elites > 0 and ev.problem.clearance is None
        result = pooled_basin_hopping(solve_batch, [lifted_optima(L) for L in chain_lifted],
                                      ev.lower, ev.upper, hs, seeds, descend=descend,
                                      descend_elites=ds.elites,
                                      descend_distance=ds.x_tolerance,
                                      kick=kick if kicks_on else None,
                                      kick_passes=ds.kick_passes,
                                      settle=settle, settle_solves=ds.settle_solves)
        if on and bar.done < bar.total:
            bar.total = bar.done
            bar.step_to_end()
        return result
