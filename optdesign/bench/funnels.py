"""Funnels and coverage of a search, from what its study record keeps.

A study record (``<robot>.json``) keeps more than its final design: the nested MultiStart's
distinct minima, every lifted start (its start and its end), and — by method — every NLP
solve of the basin hopping and of its closed-form descent, or the start and best design of
each search of the exact judge. :func:`visited` gathers them: the *optima* (designs a local
phase ended at, with their M) and the *evaluated* designs (those and the starts).

*Funnels*: optima are grouped into funnels by their distance in the design box scaled to
``[0, 1]`` per variable (:func:`scaled`), greedily best-first (:func:`funnels`): the best
optimum not yet grouped opens a funnel and takes every ungrouped optimum within
``distance`` of it in every scaled variable (the Chebyshev norm). Greedy by M, a funnel is
represented by its best design and cannot chain far away along a ridge of close optima.

*Coverage* (:func:`coverage`): the fraction of the cells of a grid of ``cells`` equal parts
per variable of the scaled box that the evaluated designs touch — how much of the design
space the search looked at.
"""

from __future__ import annotations

import numpy as np

#: Scaled distance within which two optima are one funnel: 5 % of each variable's range,
#: for the study's bounds 27 mm of x_s (0.55 m), 15 mm of x_G (0.3 m) and 13.5° of β
#: (270°): designs that close are one build for whoever mounts the robot.
FUNNEL_DISTANCE = 0.05
#: Parts per variable of the coverage grid: thirds (3⁷ = 2187 cells for 7 variables).
COVERAGE_CELLS = 3


#: Decimals kept of a visited design's values (0.1 µm, 1e-7 rad): far below any funnel's
#: size, and the benchmark's JSON holds hundreds of designs per run.
DECIMALS = 7


def _finite(M) -> bool:
    return M is not None and np.isfinite(M)


def visited(record: dict) -> dict:
    """The optima and evaluated designs a study record keeps (module docstring).

    Returns:
        ``{"optima": [{"x", "M", "stage"}], "starts": [x, …]}``: the optima (final design
        included, stage ``"final"``), and the designs a local phase started from.
    """
    names = record["variables"]
    optima, starts = [], []

    def add(x, M, stage):
        if x is not None and _finite(M):
            optima.append({"x": [round(float(v), DECIMALS) for v in x], "M": float(M),
                           "stage": stage})

    def start(x):
        if x is not None:
            starts.append([round(float(v), DECIMALS) for v in x])

    add([record["design"][k] for k in names], record["M"], "final")
    for m in (record.get("nested") or {}).get("minima") or []:
        add(m["x"], m["M"], "nested")
    for s in (record.get("lifted") or {}).get("starts") or []:
        start(s.get("start_x"))
        add(s.get("x"), s.get("M_reverified"), "lifted")
    hop = record.get("hopping") or {}
    for s in hop.get("solves") or []:
        start(s.get("start_x"))
        add(s.get("x"), s.get("M_reverified"), "hopping")
    for s in (hop.get("descent") or {}).get("starts") or []:
        start(s.get("start_x"))
        add(s.get("x"), s.get("M_reverified"), "descent")
    for d in (hop.get("near_best") or {}).get("designs") or []:
        add([d["design"][k] for k in names], d["M"], "hopping")
    ex = record.get("exact") or {}
    for key in ("start", "best"):
        j = ex.get(key)
        if j:
            add([j["design"][k] for k in names], j["M"], "exact")
    return {"optima": optima, "starts": starts}


def scaled(X, lower, upper) -> np.ndarray:
    """Designs ``X`` (k, d) scaled to the unit box of the bounds (clipped to it)."""
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    span = np.where(hi > lo, hi - lo, 1.0)
    return np.clip((np.asarray(X, dtype=float).reshape(-1, lo.size) - lo) / span, 0.0, 1.0)


def funnels(U: np.ndarray, M, distance: float = FUNNEL_DISTANCE) -> np.ndarray:
    """The funnel of each scaled optimum ``U[k]`` (module docstring), 0 = the best funnel.

    Args:
        U: (k, d) optima in the scaled box.
        M: (k,) their M (lower is better).
        distance: Chebyshev distance within which an optimum joins a funnel.

    Returns:
        (k,) funnel labels, numbered in the order the funnels are opened (by their best M).
    """
    U, M = np.asarray(U, dtype=float), np.asarray(M, dtype=float)
    labels = np.full(len(M), -1)
    n = 0
    for k in np.argsort(M, kind="stable"):
        if labels[k] >= 0:
            continue
        near = (labels < 0) & (np.abs(U - U[k]).max(axis=1) <= distance)
        labels[near] = n
        n += 1
    return labels


def coverage(U: np.ndarray, cells: int = COVERAGE_CELLS) -> float:
    """Fraction of the ``cells``-per-variable grid of the unit box that ``U`` touches."""
    U = np.asarray(U, dtype=float)
    if U.size == 0:
        return 0.0
    idx = np.minimum((U * cells).astype(int), cells - 1)
    return len({tuple(r) for r in idx}) / float(cells) ** U.shape[1]
