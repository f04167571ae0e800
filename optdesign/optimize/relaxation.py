"""The smallest relaxation of the design box that admits a buildable design.

When no design within the bounds passes the exact judge (:mod:`optdesign.optimize.
exact_judge`) at every target, a robot gets a diagnosis instead of only a penalty: which
bound stands in the way, and by how much. Each bound is moved outwards alone, in steps
(:class:`~optdesign.optimize.settings.RelaxationSettings`: ``length_step`` for the lengths,
``angle_step_deg`` for β) up to ``max_steps``, and in the box so relaxed a buildable design
is searched for by the exact judge itself, every candidate also required to lift off the
skin (the start of every transition), by continuation from an easier problem: first the
*open box* (every bound moved outwards by ``max_steps``) is searched from the best design
found within the bounds — CMA-ES, one search per entry of ``sigmas`` (each from the best of
the one before, the step narrowing), stopping at the first design that passes every point,
up to :data:`OPEN_BOX_CHAINS` times with new seeds and other starts (the nested
MultiStart's best minima) — and its best design, brought into the
relaxed box, is the first start there. With every side open the search can pass around
the designs a single moved bound walls off; the funnel it ends in is then followed into the
box one bound allows. Should that fail, the same searches start from the best design, then
from it with the moved variable in the middle of the new slab. A search from the best
design alone stays in its funnel, next to the old bound (for the Panda it ended 1.2 mm
beyond it, with a self contact of 0.1 mm left). The open box is searched once per robot.

*Which bounds.* The best design within the bounds is a minimum of the graded penalty (the
requirement shortfalls, :class:`~optdesign.optimize.exact_judge.ExactJudge`); a bound it
does not lie against does not hold it there, and a local search from it reaches the
relaxed region of such a bound only by crossing the designs it already beat. So the bounds
tried are those the best design lies within one step of, nearest first, at most
``bounds_tried``; should none of them suffice alone, their pairs, each bound moved by
``max_steps``.

*How many steps.* A buildable design found in the box relaxed by ``max_steps`` lies ``k``
steps beyond its bound (:func:`steps_used`); the box relaxed by ``k − 1`` steps is searched
next, from that design moved back into it, and so on down while a buildable design is
found. The least ``k`` found is the relaxation; the search cannot prove that fewer steps
admit no buildable design, and the record lists every search it made.

*The design.* In the chosen box the design of lowest M is searched for from the buildable
design (CMA-ES with the study's judge, ``optimise_evaluations`` designs), and its
configurations are chosen on the fine candidate set, as in the exact stage
(:func:`~optdesign.optimize.exact_judge.exact_search`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from itertools import combinations

import numpy as np

from optdesign.optimize.exact_judge import (
    ExactSearch,
    Judgement,
    cma_search,
    exact_search,
    make_judge,
)
from optdesign.optimize.executor import Executor, InProcessExecutor
from optdesign.optimize.settings import ExactSettings, RelaxationSettings

#: Design variables that are angles (their bounds move by ``angle_step_deg``).
ANGLES = ("beta",)

#: Searches of the open box, each with its own seed, until one ends at a buildable design:
#: from the best design, then from the best minima of the nested MultiStart (``open_starts``,
#: other funnels of the proxy's problem), then from the best design again. With every side
#: open a search can still end in a funnel that fails a point by a fraction of a millimetre
#: (the Panda's: a self contact at P9); another start's path may pass it by.
OPEN_BOX_CHAINS = 3

#: Rounding allowance when counting the steps a design lies beyond a bound [steps].
STEP_ROUNDING = 1e-9


@dataclass(frozen=True)
class Bound:
    """One side of the design box: the lower or upper bound of a variable.

    Attributes:
        index: The variable's place in the design vector.
        name: The variable's name (``x_s``, …, ``beta``).
        upper: The upper bound (else the lower).
    """

    index: int
    name: str
    upper: bool

    @property
    def label(self) -> str:
        """``"x_s ≥"`` or ``"x_s ≤"``: the bound as the requirement it states."""
        return f"{self.name} {'≤' if self.upper else '≥'}"


@dataclass(frozen=True)
class Attempt:
    """One search for a buildable design in a relaxed box.

    Attributes:
        moves: ``(bound, steps)`` of every bound moved.
        evaluations: Designs judged.
        best: The judgement of the search's best design (lift checked).
    """

    moves: tuple[tuple[Bound, int], ...]
    evaluations: int
    best: Judgement

    @property
    def buildable(self) -> bool:
        """Whether the best design passes every point."""
        return self.best.all_free


@dataclass
class Relaxation:
    """The outcome of :func:`relax`.

    Attributes:
        lower: Lower bounds of the design box it relaxed [m] / [rad].
        upper: Upper bounds of that box [m] / [rad].
        step: (n_x,) step of each variable's bounds [m] / [rad].
        tried: The bounds tried, nearest the best design first.
        attempts: Every search for a buildable design, in order.
        open_box: The search in the open box (every bound moved by ``max_steps``), whose
            best design is the first start of the searches after it (None: no bound tried).
        moves: ``(bound, steps)`` of the smallest relaxation found; None when none was.
        relaxed_lower: Lower bounds of the relaxed box (None without a relaxation).
        relaxed_upper: Upper bounds of the relaxed box (None without a relaxation).
        search: The search for the lowest M in the relaxed box (None without one).
        settings: The settings used.
        runs: ``(seed, moves, M, designs judged)`` of every run of the relaxation made
            for the robot, this one among them (set by the caller that made them).
    """

    lower: np.ndarray
    upper: np.ndarray
    step: np.ndarray
    tried: list[Bound]
    attempts: list[Attempt] = field(default_factory=list)
    open_box: Attempt | None = None
    moves: tuple[tuple[Bound, int], ...] | None = None
    relaxed_lower: np.ndarray | None = None
    relaxed_upper: np.ndarray | None = None
    search: ExactSearch | None = None
    settings: RelaxationSettings = field(default_factory=RelaxationSettings)
    runs: list | None = None

    @property
    def evaluations(self) -> int:
        """Designs judged by every search, the search for the lowest M included."""
        return (sum(a.evaluations for a in self.attempts)
                + (self.open_box.evaluations if self.open_box is not None else 0)
                + (self.search.evaluations if self.search is not None else 0))

    @property
    def best(self) -> Judgement | None:
        """The buildable design of the relaxed box (None without a relaxation)."""
        return None if self.search is None else self.search.best


def bound_steps(names, settings: RelaxationSettings) -> np.ndarray:
    """Each variable's bound step: ``angle_step_deg`` for β [rad], else ``length_step`` [m]."""
    return np.array([math.radians(settings.angle_step_deg) if n in ANGLES
                     else settings.length_step for n in names])


def bounds_to_try(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, step: np.ndarray,
                  names, count: int) -> list[Bound]:
    """The bounds that design ``x`` lies within one step of, nearest first, at most ``count``.

    Ties keep the order of the variables, lower bound before upper.
    """
    near = []
    for i, n in enumerate(names):
        for upper_side, gap in ((False, x[i] - lower[i]), (True, upper[i] - x[i])):
            d = max(float(gap), 0.0) / step[i]
            if d <= 1.0 + STEP_ROUNDING:
                near.append((d, len(near), Bound(i, n, upper_side)))
    return [b for _, _, b in sorted(near, key=lambda t: (t[0], t[1]))][:count]


def relaxed_box(lower: np.ndarray, upper: np.ndarray, step: np.ndarray, moves
                ) -> tuple[np.ndarray, np.ndarray]:
    """The box with each ``(bound, steps)`` of ``moves`` moved outwards by ``steps`` steps."""
    lo, hi = np.array(lower, dtype=float), np.array(upper, dtype=float)
    for b, k in moves:
        if b.upper:
            hi[b.index] += k * step[b.index]
        else:
            lo[b.index] -= k * step[b.index]
    return lo, hi


def steps_used(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, step: np.ndarray,
               bound: Bound) -> int:
    """How many steps beyond ``bound`` of the box (lower, upper) design ``x`` lies (0: inside)."""
    i = bound.index
    beyond = x[i] - upper[i] if bound.upper else lower[i] - x[i]
    return max(0, math.ceil(float(beyond) / step[i] - STEP_ROUNDING))


def relax(factory_args: tuple, x_best: np.ndarray, names, lower: np.ndarray,
          upper: np.ndarray, settings: RelaxationSettings, seed: int, lift: float | None,
          executor: Executor | None = None, progress=None,
          open_starts=()) -> Relaxation:
    """The smallest relaxation of the box that admits a buildable design, and its design.

    :func:`find_relaxation`, then in the relaxed box the design of lowest M searched for
    from the buildable design found (module docstring).

    Args:
        factory_args: ``(problem, requirement, exact settings)`` of the study's judge.
        x_best: The best design found within the bounds (it fails a point).
        names: The design variables' names, in the order of the design vector.
        lower: Lower bounds of the design [m] / [rad].
        upper: Upper bounds of the design [m] / [rad].
        settings: The ``[relaxation]`` settings.
        seed: Seed of CMA-ES (search k uses ``seed + k``).
        lift: Lift height [m] every chosen configuration must lift off the skin by (None:
            no lift check).
        executor: Where the judgements run (default: this process).
        progress: Called with each judgement's M.
        open_starts: Further starts of the open box's searches, best first (e.g. the
            minima of the nested MultiStart), after ``x_best``.
    """
    executor = executor if executor is not None else InProcessExecutor()
    out, chosen, next_seed = find_relaxation(factory_args, x_best, names, lower, upper,
                                             settings, seed, lift, executor, progress,
                                             open_starts=open_starts)
    if chosen is None:
        return out
    problem, requirement, exact = factory_args
    search = replace(exact, starts=1, evaluations=settings.optimise_evaluations,
                     sigma=settings.optimise_sigma, restarts=0)
    start = [("relaxation", chosen.best.evaluation.x)]
    out.search = exact_search((problem, requirement, search), start, out.relaxed_lower,
                              out.relaxed_upper, search, next_seed, executor,
                              progress=progress, lift=lift)
    if not out.search.best.all_free:  # its best does not lift off the skin: keep the start
        keep = replace(search, evaluations=1)
        out.search = exact_search((problem, requirement, keep), start, out.relaxed_lower,
                                  out.relaxed_upper, keep, next_seed, executor, lift=lift)
    return out


def find_relaxation(factory_args: tuple, x_best: np.ndarray, names, lower: np.ndarray,
                    upper: np.ndarray, settings: RelaxationSettings, seed: int,
                    lift: float | None, executor: Executor, progress=None,
                    factory=make_judge, open_starts=()
                    ) -> tuple[Relaxation, Attempt | None, int]:
    """The searches for a buildable design in relaxed boxes (module docstring).

    Arguments as :func:`relax`; ``factory`` builds the judge from ``factory_args`` (a
    module-level callable; its judgement of ``(x, lift)`` decides).

    Returns:
        ``(relaxation, attempt, seed)``: the relaxation (its ``moves`` and relaxed box set
        when one was found, no ``search`` yet), the attempt whose design is buildable in
        that box (None when none was found), and the next unused CMA-ES seed.
    """
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    x_best = np.clip(np.asarray(x_best, dtype=float), lower, upper)
    step = bound_steps(names, settings)
    exact: ExactSettings = factory_args[2]
    out = Relaxation(lower, upper, step, [], settings=settings)
    if settings.max_steps == 0:
        return out, None, seed
    out.tried = bounds_to_try(x_best, lower, upper, step, names, settings.bounds_tried)
    counter = [seed]

    def judge_all(X):
        return executor.map(factory, factory_args, [(np.asarray(x), lift) for x in X],
                            progress=(lambda j: progress(j.evaluation.M)) if progress
                            else None)

    def chain(lo, hi, x):
        """The searches of narrowing step from x: (best judgement, designs judged)."""
        n, best = 0, None
        for sigma in settings.sigmas:
            _, found, k, _ = cma_search(judge_all, x, lo, hi, sigma, settings.evaluations,
                                        exact.population, counter[0],
                                        done=lambda j: j.all_free)
            counter[0] += 1
            n += k
            if best is None or found.evaluation.M < best.evaluation.M:
                best = found
            x = best.evaluation.x
            if best.all_free:
                break
        return best, n

    def from_starts(moves, starts) -> Attempt:
        """The best of :func:`chain` from each start in the box of ``moves``.

        Starts are taken in turn (a callable is called first) until one ends at a
        buildable design.
        """
        lo, hi = relaxed_box(lower, upper, step, moves)
        n, best = 0, None
        for x0 in starts:
            x0 = x0() if callable(x0) else x0
            found, k = chain(lo, hi, np.clip(x0, lo, hi))
            n += k
            if best is None or found.evaluation.M < best.evaluation.M:
                best = found
            if best.all_free:
                break
        return Attempt(tuple(moves), n, best)

    def open_start() -> np.ndarray:
        """The best design of the open box (searched on the first call)."""
        if out.open_box is None:
            every = [(Bound(i, nm, side), settings.max_steps)
                     for i, nm in enumerate(names) for side in (False, True)]
            others = [np.asarray(x, dtype=float) for x in open_starts]
            starts = ([x_best, *others] + [x_best] * OPEN_BOX_CHAINS)[:OPEN_BOX_CHAINS]
            out.open_box = from_starts(every, starts)
        return out.open_box.best.evaluation.x

    def attempt(moves, starts) -> Attempt:
        a = from_starts(moves, starts)
        out.attempts.append(a)
        return a

    def into_slab(moves) -> np.ndarray:
        """The best design with each moved variable in the middle of its new slab."""
        x = x_best.copy()
        for b, k in moves:
            i = b.index
            x[i] = (upper[i] + 0.5 * k * step[i]) if b.upper else (lower[i] - 0.5 * k * step[i])
        return x

    found: list[Attempt] = []
    for b in out.tried:  # each bound alone, then fewer steps while a design is found
        moves = [(b, settings.max_steps)]
        a = attempt(moves, [open_start, x_best, into_slab(moves)])
        while a.buildable:
            found.append(a)
            k = steps_used(a.best.evaluation.x, lower, upper, step, b)
            if k <= 1:
                break
            a = attempt([(b, k - 1)], [a.best.evaluation.x])
    if not found:  # no bound alone: the pairs
        for b, c in combinations(out.tried, 2):
            moves = [(b, settings.max_steps), (c, settings.max_steps)]
            a = attempt(moves, [open_start, x_best, into_slab(moves)])
            if a.buildable:
                found.append(a)
    if not found:
        return out, None, counter[0]
    out.moves = min((_used_moves(a, lower, upper, step) for a in found),
                    key=lambda m: (sum(k for _, k in m), len(m)))
    chosen = next(a for a in found if _used_moves(a, lower, upper, step) == out.moves)
    out.relaxed_lower, out.relaxed_upper = relaxed_box(lower, upper, step, out.moves)
    return out, chosen, counter[0]


def _used_moves(a: Attempt, lower, upper, step) -> tuple[tuple[Bound, int], ...]:
    """The moves of an attempt cut to the steps its design uses (bounds it does not use dropped)."""
    x = a.best.evaluation.x
    used = tuple((b, steps_used(x, lower, upper, step, b)) for b, _ in a.moves)
    return tuple((b, k) for b, k in used if k > 0)
