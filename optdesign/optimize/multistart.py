"""MultiStart of local solvers within bounds, as MATLAB's MultiStart does (paper 001 §4).

Start points are drawn uniformly within the bounds (seeded); each is polished by a local
solver; the local minima are merged: two minima are the same when
``|f₁ − f₂| ≤ FunctionTolerance · max(1, |f₂|)`` and ``‖x₁ − x₂‖ ≤ XTolerance · max(1, ‖x₂‖)``
(MATLAB's definitions), and the distinct ones are kept, best first.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import minimize

from optdesign.errors import InputError
from optdesign.optimize.executor import Executor, InProcessExecutor


@dataclass(frozen=True)
class LocalRun:
    """One local solve.

    Attributes:
        start: Index of the start point.
        x0: Start point.
        x: Local minimum found.
        f: Objective there.
        n_evaluations: Objective evaluations used.
        message: The local solver's message.
        wall_time: Seconds.
    """

    start: int
    x0: np.ndarray
    x: np.ndarray
    f: float
    n_evaluations: int
    message: str
    wall_time: float


@dataclass(frozen=True)
class Minimum:
    """A distinct local minimum and the runs that reached it."""

    x: np.ndarray
    f: float
    runs: tuple[int, ...] = field(default_factory=tuple)


def start_points(lower: np.ndarray, upper: np.ndarray, n: int, seed: int) -> np.ndarray:
    """``n`` start points uniform within the bounds (MATLAB ``RandomStartPointSet``)."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if n < 1:
        raise InputError(f"the number of starts must be >= 1, got {n}")
    if not (lower < upper).all():
        i = int(np.flatnonzero(~(lower < upper))[0])
        raise InputError(f"infeasible bounds: variable {i} has lower {lower[i]} >= upper "
                         f"{upper[i]}")
    return np.random.default_rng(seed).uniform(lower, upper, size=(n, len(lower)))


def local_solve(fun: Callable[[np.ndarray], float], x0: np.ndarray, lower: np.ndarray,
                upper: np.ndarray, *, method: str = "L-BFGS-B", max_iter: int = 150,
                fd_step: float = 1e-5, f_scale: float = 1.0, max_evaluations: int = 10**9,
                start: int = 0) -> LocalRun:
    """Polish ``x0`` with a bounded local solver on ``fun`` (scaled by ``f_scale`` inside)."""
    t0 = time.perf_counter()
    count = [0]

    def f(x):
        count[0] += 1
        return f_scale * fun(np.clip(x, lower, upper))

    bounds = list(zip(lower, upper))
    if method == "L-BFGS-B":
        opts = {"maxiter": max_iter, "maxfun": max_evaluations, "eps": fd_step, "ftol": 1e-12,
                "gtol": 1e-10}
    elif method == "Powell":
        opts = {"maxiter": max_iter, "maxfev": max_evaluations, "xtol": 1e-6, "ftol": 1e-10}
    else:
        opts = {"maxiter": max_iter * len(x0), "maxfev": max_evaluations, "xatol": 1e-6,
                "fatol": 1e-12}
    res = minimize(f, x0, method=method, bounds=bounds, options=opts)
    x = np.clip(res.x, lower, upper)
    return LocalRun(start, np.asarray(x0, float), x, float(fun(x)), count[0] + 1,
                    str(res.message), time.perf_counter() - t0)


def merge_minima(runs: list[LocalRun], function_tolerance: float = 1e-7,
                 x_tolerance: float = 1e-4) -> list[Minimum]:
    """Distinct local minima, best first (module docstring for the equality test)."""
    order = sorted(runs, key=lambda r: (r.f, r.start))
    minima: list[Minimum] = []
    for r in order:
        for k, m in enumerate(minima):
            same_f = abs(r.f - m.f) <= function_tolerance * max(1.0, abs(m.f))
            same_x = np.linalg.norm(r.x - m.x) <= x_tolerance * max(1.0, np.linalg.norm(m.x))
            if same_f and same_x:
                minima[k] = Minimum(m.x, m.f, m.runs + (r.start,))
                break
        else:
            minima.append(Minimum(r.x, r.f, (r.start,)))
    return minima


# -- execution ---------------------------------------------------------------------------
class LocalSolver:
    """Worker object of :func:`multistart`: ``solver((i, x0))`` polishes start ``i``.

    Builds the objective ``factory(*factory_args)`` once (per worker process), so that
    compiled kernels and models are not pickled.
    """

    def __init__(self, factory: Callable, factory_args: tuple, lower: np.ndarray,
                 upper: np.ndarray, local_kw: dict):
        self.fun = factory(*factory_args)
        self.lower, self.upper, self.local_kw = lower, upper, local_kw

    def __call__(self, item: tuple[int, np.ndarray]) -> LocalRun:
        """The :class:`LocalRun` of start ``i`` from ``x0`` (``item = (i, x0)``)."""
        i, x0 = item
        return local_solve(self.fun, x0, self.lower, self.upper, start=i, **self.local_kw)


def multistart(factory: Callable, factory_args: tuple, starts: np.ndarray, lower: np.ndarray,
               upper: np.ndarray, *, executor: Executor | None = None,
               progress: Callable | None = None, **local_kw) -> list[LocalRun]:
    """Run a local solve from every start point.

    Args:
        factory: Builds the objective (``factory(*factory_args)``), once per worker.
        factory_args: Its arguments (picklable).
        starts: (K, d) start points.
        lower: Lower bounds (d,).
        upper: Upper bounds (d,).
        executor: Where the local solves run (default: this process). Results do not depend
            on it: each local run is deterministic and the runs come back in start order.
        progress: Called with each finished :class:`LocalRun`.
        **local_kw: Options of :func:`local_solve`.

    Returns:
        The runs, in start order.
    """
    executor = executor if executor is not None else InProcessExecutor()
    return executor.map(LocalSolver, (factory, factory_args, lower, upper, local_kw),
                        list(enumerate(starts)), progress=progress)


def basin_coverage(n_starts: int, n_minima: int) -> tuple[float, float]:
    """Bayesian estimates of how much of the landscape a multistart has seen.

    Boender & Rinnooy Kan (1987), "Bayesian stopping rules for multistart global optimization
    methods", Math. Programming 37:59–80: after ``n`` local solves from independent uniform
    starts that found ``w`` distinct local minima, the posterior expectation of the number of
    local minima is ``w (n − 1) / (n − w − 2)`` (unbounded for ``n ≤ w + 2``), and that of the
    total relative volume of the basins of the minima found is
    ``(n − w − 1)(n + w) / (n (n − 1))`` (taken as 0 where negative). A multistart whose
    minima are almost all distinct has seen a small part of its landscape, whatever its best M.

    Returns:
        ``(expected number of minima, expected covered fraction)``; the first is ``inf`` when
        the estimate is unbounded.

    Raises:
        InputError: ``n_starts < 2`` or ``n_minima`` not in ``1 … n_starts``.
    """
    n, w = int(n_starts), int(n_minima)
    if n < 2 or not 1 <= w <= n:
        raise InputError(f"basin_coverage needs n_starts >= 2 and 1 <= n_minima <= n_starts, "
                         f"got {n_starts} and {n_minima}")
    expected = w * (n - 1) / (n - w - 2) if n > w + 2 else float("inf")
    covered = max(0.0, (n - w - 1) * (n + w) / (n * (n - 1)))
    return expected, covered
