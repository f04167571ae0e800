"""MultiStart of local solvers within bounds, as MATLAB's MultiStart does (paper 001 §4).

Start points are drawn uniformly within the bounds (seeded); each is polished by a local
solver; the local minima are merged: two minima are the same when
``|f₁ − f₂| ≤ FunctionTolerance · max(1, |f₂|)`` and ``‖x₁ − x₂‖ ≤ XTolerance · max(1, ‖x₂‖)``
(MATLAB's definitions), and the distinct ones are kept, best first.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import minimize

from optdesign.errors import InputError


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


# -- parallel execution ----------------------------------------------------------------
_WORKER_OBJECTIVES: dict = {}


def _init_worker() -> None:
    import numba

    numba.set_num_threads(1)  # one process per core; no nested threading


def _run_in_worker(payload):
    key, factory, factory_args, i, x0, lower, upper, kw = payload
    if key not in _WORKER_OBJECTIVES:  # build each objective once per process
        _WORKER_OBJECTIVES[key] = factory(*factory_args)
    return local_solve(_WORKER_OBJECTIVES[key], x0, lower, upper, start=i, **kw)


def _call_in_worker(payload):
    key, factory, factory_args, item = payload
    if key not in _WORKER_OBJECTIVES:
        _WORKER_OBJECTIVES[key] = factory(*factory_args)
    return _WORKER_OBJECTIVES[key](item)


def pool_map(factory: Callable, factory_args: tuple, items: list, *,
             pool: ProcessPoolExecutor | None = None,
             progress: Callable | None = None) -> list:
    """``[f(item) for item in items]`` with ``f = factory(*factory_args)`` built once per process.

    Results come back in the order of ``items`` whatever the pool, so they do not depend on
    the number of workers as long as ``f`` is deterministic. ``progress`` is called with
    each result as it arrives.
    """
    if pool is None:
        key = (factory.__module__, factory.__qualname__, repr(factory_args))
        if key not in _LOCAL_OBJECTS:
            _LOCAL_OBJECTS.clear()  # one object at a time in this process
            _LOCAL_OBJECTS[key] = factory(*factory_args)
        fun = _LOCAL_OBJECTS[key]
        out = []
        for item in items:
            out.append(fun(item))
            if progress:
                progress(out[-1])
        return out
    from concurrent.futures import as_completed

    key = (factory.__module__, factory.__qualname__, repr(factory_args))
    futures = {pool.submit(_call_in_worker, (key, factory, factory_args, item)): k
               for k, item in enumerate(items)}
    out = [None] * len(items)
    for fut in as_completed(futures):
        out[futures[fut]] = fut.result()
        if progress:
            progress(out[futures[fut]])
    return out


_LOCAL_OBJECTS: dict = {}


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool for :func:`multistart` (spawned: fork is unsafe with Numba threads)."""
    import multiprocessing as mp

    return ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"),
                               initializer=_init_worker)


def multistart(factory: Callable, factory_args: tuple, starts: np.ndarray, lower: np.ndarray,
               upper: np.ndarray, *, pool: ProcessPoolExecutor | None = None,
               progress: Callable | None = None, **local_kw) -> list[LocalRun]:
    """Run a local solve from every start point.

    Args:
        factory: Builds the objective (``factory(*factory_args)``), once per process, so
            that compiled kernels and models are not pickled.
        factory_args: Its arguments (picklable).
        starts: (K, d) start points.
        lower: Lower bounds (d,).
        upper: Upper bounds (d,).
        pool: A :func:`worker_pool`, or None to run in this process. Results do not depend
            on it: each local run is deterministic.
        progress: Called with each finished :class:`LocalRun`.
        **local_kw: Options of :func:`local_solve`.

    Returns:
        The runs, in start order.
    """
    runs: list[LocalRun | None] = [None] * len(starts)
    if pool is None:
        fun = factory(*factory_args)
        for i, x0 in enumerate(starts):
            runs[i] = local_solve(fun, x0, lower, upper, start=i, **local_kw)
            if progress:
                progress(runs[i])
        return runs  # type: ignore[return-value]
    key = (factory.__module__, factory.__qualname__, repr(factory_args))
    payloads = [(key, factory, factory_args, i, x0, lower, upper, local_kw)
                for i, x0 in enumerate(starts)]
    futures = [pool.submit(_run_in_worker, p) for p in payloads]
    from concurrent.futures import as_completed

    for fut in as_completed(futures):
        r = fut.result()
        runs[r.start] = r
        if progress:
            progress(r)
    return runs  # type: ignore[return-value]
