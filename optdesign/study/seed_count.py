"""How many IK seeds a chain needs on a study's targets: ``[ik] seeds = "adaptive"``.

Paper 001 solves every target from six configurations spanning the joint space (§3.6). Six
suffice for the paper's arms on its targets; a new arm — other limits, offsets, a
different workspace — may leave target points without any converged, κ-feasible solution
from all six at designs where one exists, and then the search sees a penalty instead of the
point's μ̃. With ``seeds = "adaptive"`` the count is chosen per robot, before the search:

1. the study's first :data:`DESIGNS` MultiStart start designs (uniform within the bounds,
   the study's seed, :func:`optdesign.optimize.multistart.start_points`) and its target
   points are solved from the first :data:`MAX_SEEDS` seeds of the Halton sequence
   (:func:`optdesign.ik.seeds.default_seeds`: the first k of them are the k-seed set),
   drawn from each joint's whole range (``full_range``: a revolute range such as
   ``[0.8, 5.5]`` rad is not cut at π; arms whose ranges hold ``[−π, π]`` keep the
   paper's box, hence its six seeds);
2. the success rate of k seeds is the fraction of (design, point) pairs with a converged,
   κ-feasible solution among the first k runs;
3. k starts at six (the paper's) and doubles while doubling raises the success rate by at
   least :data:`MIN_GAIN`; the last k is the robot's seed count.

The count, the rates and the designs used are stated in the robot's record (``ik``). The
choice is opt-in (a study key) rather than automatic so that the paper's studies keep their
six seeds and their results bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optdesign.ik.seeds import DEFAULT_SEED_COUNT

#: The study key's value that asks for the adaptation.
ADAPTIVE = "adaptive"

#: Start designs the success rate is measured at.
DESIGNS = 8

#: Most seeds tried (six doubled three times).
MAX_SEEDS = 48

#: Smallest rise of the success rate (a fraction of the design–point pairs) worth doubling
#: the seeds for: one pair in a hundred.
MIN_GAIN = 0.01


@dataclass(frozen=True)
class SeedAdaptation:
    """The chosen seed count and the evidence for it.

    Attributes:
        count: Seeds per target point.
        rates: ``k -> success rate`` of every count tried, in increasing k.
        designs: Start designs the rates were measured at.
    """

    count: int
    rates: dict[int, float]
    designs: int

    def record(self) -> dict:
        """The entry of the robot record (JSON)."""
        return {"rule": f"doubled from {DEFAULT_SEED_COUNT} while the success rate rose by "
                        f">= {MIN_GAIN:g} (optdesign.study.seed_count)",
                "count": self.count, "designs": self.designs,
                "success_rate": {str(k): v for k, v in self.rates.items()}}


def choose_count(usable: np.ndarray) -> SeedAdaptation:
    """The count (module docstring) from ``usable``: (D, N, S) feasible runs per seed."""
    D, _, S = usable.shape
    rates = {}
    k = DEFAULT_SEED_COUNT
    rates[k] = float(usable[:, :, :k].any(axis=2).mean())
    while 2 * k <= S and rates[k] < 1.0:
        rate = float(usable[:, :, :2 * k].any(axis=2).mean())
        rates[2 * k] = rate
        if rate - rates[k] < MIN_GAIN:
            break
        k *= 2
    return SeedAdaptation(count=k, rates=rates, designs=D)


_CACHE: dict = {}


def adapt(evaluator, key) -> SeedAdaptation:
    """The adaptation of one evaluator's robot and targets (cached per ``key`` per process).

    Args:
        evaluator: A :class:`~optdesign.study.evaluator.NestedEvaluator` whose seeds are the
            first :data:`MAX_SEEDS` of the sequence.
        key: What identifies the robot, targets, bounds and IK settings.
    """
    if key not in _CACHE:
        from optdesign.optimize.multistart import start_points

        X = start_points(evaluator.lower, evaluator.upper, DESIGNS, evaluator.study.seed)
        usable = np.stack([evaluator.usable_runs(x) for x in X])
        _CACHE[key] = choose_count(usable)
    return _CACHE[key]
