"""Where the local solves run: an :class:`Executor` maps a worker object over items.

Every parallel step of a study (the nested MultiStart, the lifted starts, each basin-hopping
generation) is ``[f(item) for item in items]`` with ``f = factory(*factory_args)`` an
object that is expensive to build (compiled kernels, a CasADi/IPOPT solver) and cheap to
call. An executor builds ``f`` once per worker, calls it on every item, and returns the
results **in the order of the items** whatever the number of workers, so that a study's
results do not depend on where it ran as long as ``f`` is deterministic.

* :class:`InProcessExecutor` — in this process (one object at a time is kept);
* :class:`LocalProcessPool` — a pool of spawned local processes, each with its own
  object cache (:func:`local_executor` picks one of the two by the number of workers).

A Dask executor (the sweeps) implements the same :meth:`Executor.map`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Callable, Sequence

from optdesign.errors import InputError

#: A worker object's factory: ``factory(*factory_args)`` builds it, ``f(item)`` runs one item.
Factory = Callable[..., Callable]


def object_key(factory: Factory, factory_args: tuple) -> tuple:
    """The cache key of ``factory(*factory_args)``: its module, name and arguments' repr."""
    return (factory.__module__, factory.__qualname__, repr(factory_args))


class Executor(ABC):
    """Runs ``factory(*factory_args)(item)`` for every item, results in item order."""

    #: Number of items that can run at the same time.
    workers: int = 1

    @abstractmethod
    def map(self, factory: Factory, factory_args: tuple, items: Sequence, *,
            progress: Callable | None = None) -> list:
        """``[f(item) for item in items]`` with ``f = factory(*factory_args)``.

        Args:
            factory: Builds the worker object; a module-level callable (picklable).
            factory_args: Its arguments (picklable).
            items: The items, submitted in this order.
            progress: Called with each result as it arrives (in completion order).

        Returns:
            The results, in the order of ``items``.
        """

    def close(self) -> None:
        """Release the workers (nothing to release by default)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class InProcessExecutor(Executor):
    """Runs every item in this process; keeps the last worker object for the next map."""

    workers = 1

    def __init__(self):
        self._objects: dict = {}

    def map(self, factory: Factory, factory_args: tuple, items: Sequence, *,
            progress: Callable | None = None) -> list:
        """See :meth:`Executor.map`."""
        key = object_key(factory, factory_args)
        if key not in self._objects:
            self._objects.clear()  # one object at a time in this process
            self._objects[key] = factory(*factory_args)
        fun = self._objects[key]
        out = []
        for item in items:
            out.append(fun(item))
            if progress:
                progress(out[-1])
        return out


# -- worker side of LocalProcessPool ------------------------------------------------------
_WORKER_OBJECTS: dict = {}  # the objects built in this worker process, by object_key


def _init_worker() -> None:
    import numba

    numba.set_num_threads(1)  # one process per core; no nested threading


def _call_in_worker(payload):
    key, factory, factory_args, item = payload
    if key not in _WORKER_OBJECTS:  # build each object once per process
        _WORKER_OBJECTS[key] = factory(*factory_args)
    return _WORKER_OBJECTS[key](item)


class LocalProcessPool(Executor):
    """A pool of ``workers`` spawned processes (fork is unsafe with Numba threads).

    Each process builds a worker object the first time it is given an item for it and
    keeps it for later items and later maps.
    """

    def __init__(self, workers: int):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        if int(workers) < 1:
            raise InputError(f"workers must be a positive integer, got {workers}")
        self.workers = int(workers)
        self._pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"),
                                         initializer=_init_worker)

    def map(self, factory: Factory, factory_args: tuple, items: Sequence, *,
            progress: Callable | None = None) -> list:
        """See :meth:`Executor.map`."""
        from concurrent.futures import as_completed

        key = object_key(factory, factory_args)
        futures = {self._pool.submit(_call_in_worker, (key, factory, factory_args, item)): k
                   for k, item in enumerate(items)}
        out = [None] * len(items)
        for fut in as_completed(futures):
            out[futures[fut]] = fut.result()
            if progress:
                progress(out[futures[fut]])
        return out

    def close(self) -> None:
        """Shut the processes down."""
        self._pool.shutdown()


def local_executor(workers: int) -> Executor:
    """:class:`InProcessExecutor` for one worker, else a :class:`LocalProcessPool`."""
    if int(workers) < 1:
        raise InputError(f"workers must be a positive integer, got {workers}")
    return InProcessExecutor() if int(workers) == 1 else LocalProcessPool(int(workers))


class DaskExecutor(Executor):
    """Items on a Dask distributed cluster: the engine for work beyond one machine.

    Args:
        address: A scheduler address (``tcp://host:8786``), or ``"local"`` for a
            ``LocalCluster`` of ``workers`` single-threaded processes on this machine.
        workers: Worker processes of the local cluster (ignored with an address).

    Each Dask worker process builds a worker object the first time it is given an item for
    it (the same per-process cache as :class:`LocalProcessPool`); results come back in the
    order of the items. Point it at a cluster with ``dask scheduler`` / ``dask worker ADDRESS
    --nthreads 1`` by hand, or with dask-jobqueue (SLURM, PBS) — README, "Sweeps".
    """

    def __init__(self, address: str, workers: int = 2):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - dask is a dependency
            raise InputError(f"--scheduler needs dask[distributed] installed ({exc})") from None
        self._cluster = None
        if address == "local":
            if int(workers) < 1:
                raise InputError(f"workers must be a positive integer, got {workers}")
            self._cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1,
                                         processes=True, dashboard_address=None)
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(address, timeout="20s")
            except OSError as exc:
                raise InputError(f"no Dask scheduler at {address!r}: {exc}") from None
        self.workers = max(1, sum(self._client.nthreads().values()))

    def map(self, factory: Factory, factory_args: tuple, items: Sequence, *,
            progress: Callable | None = None) -> list:
        """See :meth:`Executor.map`."""
        from dask.distributed import as_completed

        key = object_key(factory, factory_args)
        futures = [self._client.submit(_call_in_worker, (key, factory, factory_args, item),
                                       pure=False) for item in items]
        index = {f.key: k for k, f in enumerate(futures)}
        out = [None] * len(items)
        for fut in as_completed(futures):
            out[index[fut.key]] = fut.result()
            if progress:
                progress(out[index[fut.key]])
        return out

    def close(self) -> None:
        """Disconnect; stop the local cluster if this executor started it."""
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_executor(workers: int, scheduler: str | None = None) -> Executor:
    """The executor of ``--workers`` / ``--scheduler``: local unless a scheduler is named."""
    if scheduler:
        return DaskExecutor(scheduler, workers)
    return local_executor(workers)
