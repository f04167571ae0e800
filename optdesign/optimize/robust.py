"""Robust objective over patient variants: mean or worst case of M_k(x).

One design x = (p_s, end-effector design) serves K patients; patient k has its own target
points, weights λ and frame Σ_S, hence its own global index (paper 001, eq. 9)

    M_k(x) = Σ_i λ_i^(k) μ̃_i^(k)(x),

where the base placement p_s is read in each patient's frame Σ_S (the same numbers for
every patient, as a robot placed relative to the suprasternal notch would be). M is
minimised (a smaller μ̃ means less weighted joint torque per unit weighted wrench), so the
aggregates are

* ``mean``:  f(x) = (1/K) Σ_k M_k(x)  — every patient counts alike in absolute M, so a
  patient whose M is larger weighs more;
* ``worst``: f(x) = max_k M_k(x)      — the worst-served patient (not smooth where two
  patients tie).

This module knows nothing of studies: the per-patient objectives are callables
``x → M_k`` (:class:`optdesign.study.evaluator.NestedEvaluator` in a study).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from optdesign.errors import InputError

#: The aggregates of the per-patient M (module docstring).
AGGREGATES = ("mean", "worst")


def aggregate(values: Sequence[float] | np.ndarray, objective: str) -> float:
    """The ``objective`` aggregate (``"mean"`` or ``"worst"``) of per-patient M values.

    Raises:
        InputError: An unknown objective or no values.
    """
    v = np.asarray(values, dtype=float).ravel()
    if objective not in AGGREGATES:
        raise InputError(f"robust objective must be one of {list(AGGREGATES)}, got "
                         f"{objective!r}")
    if v.size == 0:
        raise InputError("a robust objective needs at least one patient")
    return float(v.mean()) if objective == "mean" else float(v.max())


class RobustObjective:
    """f(x) = aggregate over k of M_k(x) (module docstring).

    Args:
        objectives: The per-patient objectives ``x → M_k(x)``, K ≥ 1.
        objective: ``"mean"`` or ``"worst"``.
    """

    def __init__(self, objectives: Sequence[Callable[[np.ndarray], float]], objective: str):
        if not objectives:
            raise InputError("a robust objective needs at least one patient")
        aggregate([0.0], objective)  # validates the name
        self.objectives = tuple(objectives)
        self.objective = objective
        self.n_evaluations = 0

    def values(self, x: np.ndarray) -> np.ndarray:
        """(K,) M_k(x) of every patient at design ``x``."""
        return np.array([float(f(x)) for f in self.objectives])

    def __call__(self, x: np.ndarray) -> float:
        """The aggregate f(x)."""
        self.n_evaluations += 1
        return aggregate(self.values(x), self.objective)
