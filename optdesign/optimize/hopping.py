"""Basin hopping over local NLP solves: the global phase of the design search.

The lifted NLP (:mod:`optdesign.optimize.lifted`) is local in the design and in the IK
branch of every point, and the landscape of ``M`` has many such basins (in the default
study's UR5 run, 84 lifted solves from perturbed designs end in 68 distinct local optima,
M = 1.58–11.6e-4; ``results/filippeschi2021_paper/ur5.json``, ``hopping.solves``). Lifting more
nested minima draws from the same distribution; this module searches *around the best
optima found so far* instead (Wales & Doye 1997, "basin hopping"; Leary 2000, "monotonic
basin hopping"):

1. the archive starts with the given local optima;
2. each generation takes the ``elite`` best optima of the archive that lie at least
   ``elite_distance`` apart (scaled distance ``max_k |Δx_k| / (u_k − l_k)``), perturbs each
   ``per_elite`` times,
   ``x' = clip(x + σ_j (u − l) ∘ ξ)``, ξ ~ N(0, I), σ_j cycling through ``steps``, or
   (``coordinate_moves`` of them) with one variable moved to a bound or re-drawn uniformly,
   and solves the local NLP from every perturbed design (in parallel);
3. it stops after ``patience`` generations without an improvement of the best M by more
   than ``rtol`` (relative), or after ``generations``;
4. with ``chains`` K > 1 (:func:`pooled_basin_hopping`), K such searches run
   independently, each from its own start archive and seed, and their archives are pooled:
   one search ends in one funnel, and K draw K funnels;
5. with a ``descend`` callable (the study's closed-form descent,
   :mod:`optdesign.optimize.descent`), the ``descend_elites`` best distinct optima of the
   final archive are each descended from once, and the outcomes join the archive;
6. with a ``kick`` callable (the descent's design kicks,
   :func:`optdesign.optimize.descent.kick_designs`), the best optimum of the archive is
   kicked and every kick solved; the outcomes join the archive, and while a pass lowers
   the best M (by ``rtol``), the new best is kicked again, at most ``kick_passes`` times;
7. with a ``settle`` callable, the best optimum is solved once more from its own design
   and joints, and again from the outcome while that lowers the best M (by ``rtol``), at
   most ``settle_solves`` times: the answer is then a fixed point of the local solve.
   Added because an optimum can end where one more solve from it still descends (the
   UR5+1's seed 2021: 0.2870e-4, one more solve 0.2857e-4).

The descent follows the generations directly, with no generations of smaller steps in
between: with the settling solves the five seeds of ``results/bench/robustness.md`` end
within 0.11 % (UR5) and 0.01 % (UR5+1, Panda) without them.

The perturbations of generation g come from ``numpy.random.default_rng([seed, g])`` and
the local solves are deterministic, so the result depends neither on the executor nor on
the number of workers. Selection compares M with the relative tolerance ``rtol``, so that
round-off differences between machines cannot swap two optima of equal M.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from optdesign.errors import InputError


@dataclass(frozen=True)
class HoppingSettings:
    """Basin-hopping budget (the study's ``[hopping]`` table).

    Attributes:
        elite: Distinct best optima perturbed per generation.
        per_elite: Perturbations of each elite per generation.
        generations: Maximum number of generations.
        patience: Generations without improvement before stopping.
        steps: Perturbation sizes σ as fractions of each variable's range, cycled.
        coordinate_moves: Of the ``per_elite`` perturbations, how many instead move one
            variable (chosen at random) to a bound or uniformly within them
            (:func:`redraw_one`), the others kept: large single-variable moves between
            basins that lie side by side along one axis, which small steps miss.
        x_tolerance: Scaled distance below which two optima are the same design.
        elite_distance: Smallest scaled distance between two elites of a generation (so
            that the elites are different regions, not neighbours of one basin).
        abandon: A hop stops re-branching once its objective exceeds ``abandon`` × the best
            M (its basin is not a contender; it is still recorded).
        rtol: Relative improvement of M that counts as an improvement.
        chains: Independent searches pooled before the descent
            (:func:`pooled_basin_hopping`; the study gives each its own lifted starts).
    """

    elite: int = 2
    per_elite: int = 6
    generations: int = 10
    patience: int = 3
    steps: tuple[float, ...] = (0.02, 0.05, 0.1)
    coordinate_moves: int = 3
    x_tolerance: float = 1e-3
    elite_distance: float = 0.1
    abandon: float = 1.25
    rtol: float = 1e-6
    chains: int = 1

    def __post_init__(self):
        for k in ("elite", "per_elite", "generations", "patience", "chains"):
            if int(getattr(self, k)) < 1:
                raise InputError(f"hopping {k} must be >= 1, got {getattr(self, k)}")
        if not 0 <= self.coordinate_moves <= self.per_elite:
            raise InputError(f"hopping coordinate_moves must lie in [0, per_elite = "
                             f"{self.per_elite}], got {self.coordinate_moves}")
        if self.abandon <= 1.0:
            raise InputError(f"hopping abandon must be > 1, got {self.abandon}")
        if not self.steps or any(not 0.0 < s <= 1.0 for s in self.steps):
            raise InputError(f"hopping steps must be fractions in (0, 1], got {self.steps}")


@dataclass(frozen=True, eq=False)
class Optimum:
    """One local optimum in the archive.

    Attributes:
        x: Design vector.
        M: Objective (inf for a failed solve).
        origin: Where it came from: ``("start", k)``, ``("hop", generation, k)``, of the
            descent ``("descent", 0, k)``,
            of kick pass p ``("descent", p, k)``, of the s-th settling solve
            ``("settle", s, 0)``.
        start_x: The design the local solve started from.
        payload: Whatever the local solver returned beside x and M (kept for the records).
        chain: The search (of :func:`pooled_basin_hopping`) that found it; 0 for the
            steps on the pool (descent, kicks, settling) and for a single search.
    """

    x: np.ndarray
    M: float
    origin: tuple
    start_x: np.ndarray
    payload: object = None
    chain: int = 0


@dataclass
class HoppingResult:
    """The archive of a basin-hopping search.

    Attributes:
        archive: Every optimum, in the order found (starts first).
        best_history: Best M after the starts, after each generation and after each step
            of the descent, kicks and settling.
        generations: Generations run.
        stopped: Why the generations stopped: ``"patience"`` or ``"generations"``.
        chains: For pooled searches, each chain's own result (its archive, history,
            generations, stop); empty for a single search. ``generations`` and ``stopped``
            are then chain 0's.
    """

    archive: list[Optimum] = field(default_factory=list)
    best_history: list[float] = field(default_factory=list)
    generations: int = 0
    stopped: str = ""
    chains: list["HoppingResult"] = field(default_factory=list)

    def best(self, lower, upper, rtol: float = 1e-6) -> Optimum:
        """The best optimum (the first found among those of equal M to ``rtol``).

        When no solve reached a finite M (every lifted start failed), the first start: the
        hopping then has found nothing, and the record says so with an M of none.
        """
        ranked = distinct(self.archive, lower, upper, 0.0, rtol)
        return ranked[0] if ranked else self.archive[0]


def scaled_distance(a: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """``max_k |a_k − b_k| / (u_k − l_k)``: distance of two designs relative to the box."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)) / (upper - lower)))


def distinct(optima: Sequence[Optimum], lower, upper, x_tolerance: float,
             rtol: float = 1e-6) -> list[Optimum]:
    """The distinct optima of finite M, best first.

    Sorted by M, where optima whose M agree to ``rtol`` (relative, chained from the best of
    each run) keep their order in ``optima``, so that round-off cannot reorder optima of
    equal M; an optimum within ``x_tolerance`` (scaled distance) of a better one is dropped.
    """
    indexed = sorted(((o.M, k, o) for k, o in enumerate(optima) if np.isfinite(o.M)),
                     key=lambda t: (t[0], t[1]))
    ranked: list[Optimum] = []
    group: list[tuple[int, Optimum]] = []
    for M, k, o in indexed:
        if group and M - group[0][1].M > rtol * abs(group[0][1].M):
            ranked += [g for _, g in sorted(group, key=lambda t: t[0])]
            group = []
        group.append((k, o))
    ranked += [g for _, g in sorted(group, key=lambda t: t[0])]
    out: list[Optimum] = []
    for o in ranked:
        if all(scaled_distance(o.x, d.x, lower, upper) > x_tolerance for d in out):
            out.append(o)
    return out


def perturb(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, sigma: float,
            rng: np.random.Generator) -> np.ndarray:
    """``clip(x + σ (u − l) ∘ ξ, l, u)`` with ξ ~ N(0, I)."""
    return np.clip(x + sigma * (upper - lower) * rng.standard_normal(len(x)), lower, upper)


def redraw_one(x: np.ndarray, lower: np.ndarray, upper: np.ndarray,
               rng: np.random.Generator) -> np.ndarray:
    """``x`` with one variable (uniformly chosen) moved: to one of its bounds or uniformly.

    Half of the moves put the variable on a bound (either, with equal chance), because the
    optima of this problem often lie on bounds (the patient as close to the robot as the
    box allows, the shortest bracket) and a uniform draw almost never lands there.
    """
    y = np.array(x, dtype=float)
    k = int(rng.integers(len(y)))
    u = rng.uniform()
    if u < 0.25:
        y[k] = lower[k]
    elif u < 0.5:
        y[k] = upper[k]
    else:
        y[k] = rng.uniform(lower[k], upper[k])
    return y


def basin_hopping(solve_batch: Callable[[list[np.ndarray], float],
                                         list[tuple[np.ndarray, float, object]]],
                  starts: Sequence[Optimum], lower: np.ndarray, upper: np.ndarray,
                  settings: HoppingSettings, seed: int,
                  progress: Callable[[int, float], None] | None = None,
                  descend: Callable | None = None, descend_elites: int = 0,
                  descend_distance: float = 0.0, kick: Callable | None = None,
                  kick_passes: int = 0, settle: Callable | None = None,
                  settle_solves: int = 0) -> HoppingResult:
    """Monotonic basin hopping from ``starts``, then the descent (module doc).

    Args:
        solve_batch: ``solve_batch(designs, abandon_above)`` solves the local problem from
            each design of a list (giving up re-branching above ``abandon_above``); returns,
            per design and in the same order, ``(x, M, payload)`` (M = inf when it failed).
        starts: The initial archive (local optima already found).
        lower: Lower bounds of the design.
        upper: Upper bounds.
        settings: Budget.
        seed: Seed of the perturbations.
        progress: Called with (generation, best M) after each generation.
        descend: ``descend(optima)`` returns ``(x, M, payload)`` per optimum of a list,
            in order (step 5 of the module docstring); None: no descent.
        descend_elites: How many of the best distinct optima it descends from.
        descend_distance: Scaled distance within which two optima count as one there.
        kick: ``kick(optimum)`` returns ``(x, M, payload)`` per design kick from it
            (step 6 of the module docstring); None: no kicks.
        kick_passes: At most this many passes of kicks.
        settle: ``settle(optimum)`` returns ``(x, M, payload)`` of the local solve from
            the optimum's own design and joints (step 7); None: no settling.
        settle_solves: At most this many settling solves.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    out = HoppingResult(archive=list(starts))
    if not any(np.isfinite(o.M) for o in out.archive):
        out.stopped = "no finite start"
        return out
    out.best_history.append(out.best(lower, upper, settings.rtol).M)
    s = settings
    out.generations, out.stopped = _stage(
        out, solve_batch, lower, upper, s, "hop", s.steps, s.coordinate_moves,
        s.elite_distance, s.generations, s.patience, lambda g: [seed, g], progress)
    _descent_stage(out, descend, descend_elites, descend_distance, lower, upper, s.rtol)
    _kick_stage(out, kick, kick_passes, lower, upper, s.rtol)
    _settle_stage(out, settle, settle_solves, lower, upper, s.rtol)
    return out


def pooled_basin_hopping(solve_batch, chain_starts: Sequence[Sequence[Optimum]],
                         lower: np.ndarray, upper: np.ndarray, settings: HoppingSettings,
                         seeds: Sequence[int],
                         progress: Callable[[int, float], None] | None = None,
                         descend: Callable | None = None, descend_elites: int = 0,
                         descend_distance: float = 0.0, kick: Callable | None = None,
                         kick_passes: int = 0, settle: Callable | None = None,
                         settle_solves: int = 0) -> HoppingResult:
    """``len(chain_starts)`` independent searches, pooled, then one descent.

    Chain c runs the generations of :func:`basin_hopping` from ``chain_starts[c]`` with
    seed ``seeds[c]``; the pooled archive is chain 0's, then chain 1's, … (so that ties of
    equal M go to the lower chain), every optimum tagged with its chain; the descent, kicks
    and settling solves run on the pooled archive. One chain gives exactly
    :func:`basin_hopping`'s result. ``best_history`` is chain 0's, then (for several chains)
    the pooled best, then the descent's, kicks' and settling's. ``descend``,
    ``descend_elites``, ``descend_distance``, ``kick``, ``kick_passes``, ``settle`` and
    ``settle_solves`` as for :func:`basin_hopping`, on the pool.
    """
    descent = dict(descend=descend, descend_elites=descend_elites,
                   descend_distance=descend_distance, kick=kick, kick_passes=kick_passes,
                   settle=settle, settle_solves=settle_solves)
    if len(chain_starts) != len(seeds) or not chain_starts:
        raise InputError(f"one seed per chain: {len(chain_starts)} chains, {len(seeds)} seeds")
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if len(chain_starts) == 1:
        return basin_hopping(solve_batch, chain_starts[0], lower, upper, settings, seeds[0],
                             progress, **descent)
    chains = [basin_hopping(solve_batch, st, lower, upper, settings, sd, progress)
              for st, sd in zip(chain_starts, seeds)]
    out = HoppingResult(
        archive=[replace(o, chain=c) for c, r in enumerate(chains) for o in r.archive],
        best_history=list(chains[0].best_history), generations=chains[0].generations,
        stopped=chains[0].stopped, chains=chains)
    if not any(np.isfinite(o.M) for o in out.archive):
        return out
    out.best_history.append(out.best(lower, upper, settings.rtol).M)
    _descent_stage(out, descend, descend_elites, descend_distance, lower, upper,
                   settings.rtol)
    _kick_stage(out, kick, kick_passes, lower, upper, settings.rtol)
    _settle_stage(out, settle, settle_solves, lower, upper, settings.rtol)
    return out


def _descent_stage(out: HoppingResult, descend, elites: int, x_tolerance: float, lower,
                   upper, rtol: float) -> None:
    """Step 5 of the module docstring on ``out``'s archive, if ``descend`` and ``elites``."""
    if descend is None or elites < 1 or not any(np.isfinite(o.M) for o in out.archive):
        return
    starts = distinct(out.archive, lower, upper, x_tolerance, rtol)[:elites]
    for k, (o, (x, M, payload)) in enumerate(zip(starts, descend(starts))):
        out.archive.append(Optimum(np.asarray(x, float), float(M), ("descent", 0, k), o.x,
                                   payload))
    out.best_history.append(out.best(lower, upper, rtol).M)


def _kick_stage(out: HoppingResult, kick, passes: int, lower, upper, rtol: float) -> None:
    """Step 6 of the module docstring: kicks from the best optimum while a pass improves it.

    Pass p's optima are tagged ``("descent", p, k)`` (p ≥ 1; the descent's own are pass 0),
    so that they count as the descent's in the records.
    """
    _from_best_while_better(out, kick, passes, lambda p, k: ("descent", p, k), lower, upper,
                            rtol)


def _settle_stage(out: HoppingResult, settle, solves: int, lower, upper, rtol: float) -> None:
    """Step 7 of the module docstring: re-solve the best optimum while that lowers M."""
    _from_best_while_better(out, None if settle is None else lambda best: [settle(best)],
                            solves, lambda s, _: ("settle", s, 0), lower, upper, rtol)


def _from_best_while_better(out: HoppingResult, step, passes: int, tag, lower, upper,
                            rtol: float) -> None:
    """Steps from the best optimum while a pass lowers M (steps 6 and 7 of the module doc).

    Pass p = 1, 2, …: ``step(best)`` gives ``(x, M, payload)`` per new optimum, tagged
    ``tag(p, k)``; repeated from the new best while a pass lowers the best M by ``rtol``,
    at most ``passes`` times.
    """
    if step is None or passes < 1 or not any(np.isfinite(o.M) for o in out.archive):
        return
    best = out.best(lower, upper, rtol)
    for p in range(1, passes + 1):
        for k, (x, M, payload) in enumerate(step(best)):
            out.archive.append(Optimum(np.asarray(x, float), float(M), tag(p, k), best.x,
                                       payload))
        new = out.best(lower, upper, rtol)
        out.best_history.append(new.M)
        if not new.M < best.M * (1.0 - rtol):
            return
        best = new


def _stage(out: HoppingResult, solve_batch, lower, upper, settings: HoppingSettings,
           label: str, steps, coordinate_moves: int, elite_distance: float,
           generations: int, patience: int, rng_key, progress) -> tuple[int, str]:
    """Generations of perturb-and-solve on ``out``'s archive; (generations run, why stopped).

    The perturbations of generation g come from ``numpy.random.default_rng(rng_key(g))``.
    """
    best = out.best(lower, upper, settings.rtol).M
    stall = 0
    for g in range(generations):
        elites = distinct(out.archive, lower, upper, elite_distance,
                          settings.rtol)[: settings.elite]
        rng = np.random.default_rng(rng_key(g))
        proposals = []
        for e in elites:
            for k in range(settings.per_elite - coordinate_moves):
                proposals.append(perturb(e.x, lower, upper, steps[k % len(steps)], rng))
            for _ in range(coordinate_moves):
                proposals.append(redraw_one(e.x, lower, upper, rng))
        results = solve_batch(proposals, settings.abandon * best)
        for k, (x0, (x, M, payload)) in enumerate(zip(proposals, results)):
            out.archive.append(Optimum(np.asarray(x, float), float(M), (label, g, k),
                                       x0, payload))
        new_best = out.best(lower, upper, settings.rtol).M
        out.best_history.append(new_best)
        if progress:
            progress(g, new_best)
        if new_best < best * (1.0 - settings.rtol):
            best, stall = new_best, 0
        else:
            stall += 1
            if stall >= patience:
                return g + 1, "patience"
    return generations, "generations"
