"""Checkpoints of finished items: an interrupted study resumes at the level of single starts.

A :class:`CheckpointingExecutor` wraps any :class:`~optdesign.optimize.executor.Executor`.
Its :meth:`~CheckpointingExecutor.map` looks every item up in a :class:`CheckpointStore`
first; the items found there are not computed again, the others are computed by the wrapped
executor and each is stored **the moment its result arrives** (in completion order, also on
a process pool or a Dask cluster), as ``<store>/<stage>/<key>.json`` written to a temporary
name and then renamed (:func:`~optdesign.results_format.files.write_atomic`), so that a
SIGKILL leaves either a whole checkpoint or none.

``stage`` is the worker object's name (``LocalSolver``, ``LiftedSolver``, ``make_judge``, …)
and ``key`` is a SHA-256 over

* :func:`source_fingerprint`: the package's source, the robot and patient data files and
  the numerical libraries' versions (changed code never reuses an old result);
* :func:`fingerprint` of the worker object's factory and its arguments (the study settings
  that reach the worker; an object can narrow its part with a ``__checkpoint_key__()``
  method, as :class:`~optdesign.study.config.Study` does);
* :func:`fingerprint` of the item itself (start index and start point bytes, a perturbed
  design and its abandon threshold, …).

Results are stored losslessly (:func:`encode` / :func:`decode`): arrays as their raw bytes
with dtype and shape, floats in ``repr`` form, tuples, dataclasses and numpy scalars tagged.
A resumed map therefore returns bit-for-bit what an uninterrupted one returns, as long as
each item's result depends only on the item (the condition under which results do not
depend on the executor either). A checkpoint that cannot be read or decoded, or whose key
does not match its name, is ignored and the item computed again.
"""

from __future__ import annotations

import base64
import dataclasses
import hashlib
import importlib
import json
import shutil
from collections import Counter
from functools import lru_cache
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from optdesign.optimize.executor import Executor, Factory
from optdesign.results_format.files import write_atomic
from optdesign.results_format.provenance import blas_in_use

#: Packages whose versions enter every key (they compute the stored results).
_LIBRARIES = ("numpy", "scipy", "numba", "casadi", "pinocchio", "cma", "python-fcl")

#: Modules whose dataclasses :func:`decode` may rebuild.
_DECODABLE = "optdesign."


# ----------------------------------------------------------------------------- codec
def encode(obj):
    """A JSON-serialisable, lossless form of ``obj`` (module docstring; :func:`decode`).

    Raises:
        TypeError: ``obj`` holds something other than None, bool, int, float, str, list,
            tuple, dict, numpy arrays (not of object dtype) and scalars, and dataclasses.
    """
    if obj is None or isinstance(obj, (bool, int, str)) and not isinstance(obj, np.generic):
        return obj
    if isinstance(obj, float) and not isinstance(obj, np.generic):
        return obj  # json writes repr(obj): the shortest string that reads back exactly
    if isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            raise TypeError("object arrays are not stored")
        a = np.ascontiguousarray(obj)
        return {"__nd__": a.dtype.str, "shape": list(a.shape),
                "b64": base64.b64encode(a.tobytes()).decode("ascii")}
    if isinstance(obj, np.generic):
        return {"__np__": obj.dtype.str,
                "b64": base64.b64encode(np.asarray(obj).tobytes()).decode("ascii")}
    if isinstance(obj, list):
        return [encode(v) for v in obj]
    if isinstance(obj, tuple):
        return {"__tuple__": [encode(v) for v in obj]}
    if isinstance(obj, dict):
        if all(isinstance(k, str) and not k.startswith("__") for k in obj):
            return {k: encode(v) for k, v in obj.items()}
        return {"__items__": [[encode(k), encode(v)] for k, v in obj.items()]}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        return {"__dc__": f"{cls.__module__}:{cls.__qualname__}",
                "fields": {f.name: encode(getattr(obj, f.name))
                           for f in dataclasses.fields(obj)}}
    raise TypeError(f"cannot store a {type(obj).__qualname__} in a checkpoint")


def decode(data):
    """The object :func:`encode` was given.

    Raises:
        ValueError: ``data`` is not an encoding (a class outside the package, bad bytes).
    """
    if isinstance(data, list):
        return [decode(v) for v in data]
    if not isinstance(data, dict):
        return data
    if "__nd__" in data:
        raw = base64.b64decode(data["b64"], validate=True)
        a = np.frombuffer(raw, dtype=np.dtype(data["__nd__"]))
        return a.reshape(tuple(data["shape"])).copy()  # writeable, owns its memory
    if "__np__" in data:
        raw = base64.b64decode(data["b64"], validate=True)
        return np.frombuffer(raw, dtype=np.dtype(data["__np__"]))[0]
    if "__tuple__" in data:
        return tuple(decode(v) for v in data["__tuple__"])
    if "__items__" in data:
        return {decode(k): decode(v) for k, v in data["__items__"]}
    if "__dc__" in data:
        cls = _dataclass(data["__dc__"])
        obj = object.__new__(cls)  # fields restored as stored, no __init__ re-validation
        names = {f.name for f in dataclasses.fields(cls)}
        if set(data["fields"]) != names:
            raise ValueError(f"{data['__dc__']}: fields changed")
        for k, v in data["fields"].items():
            object.__setattr__(obj, k, decode(v))
        return obj
    return {k: decode(v) for k, v in data.items()}


def _dataclass(name: str) -> type:
    module, _, qualname = name.partition(":")
    if not module.startswith(_DECODABLE):
        raise ValueError(f"{name}: not a class of the package")
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    if not (isinstance(obj, type) and dataclasses.is_dataclass(obj)):
        raise ValueError(f"{name}: not a dataclass")
    return obj


# ----------------------------------------------------------------------------- keys
def _canonical(obj, stack: tuple = ()):
    """A JSON value that identifies ``obj`` (equal values, equal forms; see :func:`fingerprint`)."""
    if id(obj) in stack:
        raise TypeError("cyclic object")
    stack = stack + (id(obj),)
    hook = getattr(type(obj), "__checkpoint_key__", None)
    if hook is not None and not isinstance(obj, type):
        return {"__key__": type(obj).__qualname__, "v": _canonical(obj.__checkpoint_key__(),
                                                                  stack)}
    if obj is None or isinstance(obj, (bool, int, str)) and not isinstance(obj, np.generic):
        return obj
    if isinstance(obj, float):
        return {"__f__": float(obj).hex()}
    if isinstance(obj, (np.ndarray, np.generic)):
        a = np.asarray(obj)
        if a.dtype.hasobject:
            return {"__nd_obj__": _canonical(a.tolist(), stack), "shape": list(a.shape)}
        return {"__nd__": a.dtype.str, "shape": list(a.shape),
                "sha": hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()}
    if isinstance(obj, (list, tuple)):
        return {"__seq__": type(obj).__name__, "v": [_canonical(v, stack) for v in obj]}
    if isinstance(obj, (set, frozenset)):
        items = [_canonical(v, stack) for v in obj]
        return {"__set__": sorted(items, key=lambda v: json.dumps(v, sort_keys=True))}
    if isinstance(obj, Mapping):
        items = [[_canonical(k, stack), _canonical(v, stack)] for k, v in obj.items()]
        return {"__map__": sorted(items, key=lambda kv: json.dumps(kv[0], sort_keys=True))}
    if isinstance(obj, Path):
        return {"__path__": str(obj)}
    if isinstance(obj, type) or callable(obj) and hasattr(obj, "__qualname__"):
        if "<" in obj.__qualname__:  # a lambda or local function may hold state
            raise TypeError(f"no checkpoint key for {obj.__qualname__}")
        return {"__fn__": f"{obj.__module__}:{obj.__qualname__}"}
    if dataclasses.is_dataclass(obj):
        return {"__dc__": f"{type(obj).__module__}:{type(obj).__qualname__}",
                "v": {f.name: _canonical(getattr(obj, f.name), stack)
                      for f in dataclasses.fields(obj)}}
    if hasattr(obj, "__dict__") and type(obj).__module__.startswith(_DECODABLE):
        return {"__obj__": f"{type(obj).__module__}:{type(obj).__qualname__}",
                "v": {k: _canonical(v, stack) for k, v in sorted(vars(obj).items())}}
    raise TypeError(f"no checkpoint key for a {type(obj).__qualname__}")


def fingerprint(obj) -> str:
    """SHA-256 (hex) of a canonical form of ``obj``: equal for equal values, bit for bit.

    Floats and arrays enter exactly (``float.hex``, array bytes with dtype and shape);
    functions and classes by module and name; dataclasses and the package's objects by
    their fields (or their ``__checkpoint_key__()``).

    Raises:
        TypeError: ``obj`` holds something without a canonical form (e.g. a C object).
    """
    text = json.dumps(_canonical(obj), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@lru_cache(maxsize=1)
def source_fingerprint() -> str:
    """SHA-256 of the code and data that compute a stored result.

    The package's ``*.py``, the ``robots/`` and ``patient/`` files, the versions of the
    numerical libraries (:data:`_LIBRARIES`) and the BLAS kernels and threads in use
    (:func:`~optdesign.results_format.provenance.blas_in_use`).
    """
    from importlib.metadata import PackageNotFoundError, version

    from optdesign.config import data_dir

    h = hashlib.sha256()
    package = Path(__file__).resolve().parents[1]
    files = [(p.relative_to(package.parent), p) for p in sorted(package.rglob("*.py"))]
    for kind in ("robots", "patient"):
        files += [(p.relative_to(data_dir(kind).parent), p)
                  for p in sorted(data_dir(kind).rglob("*")) if p.is_file()]
    for name, p in files:
        h.update(str(name).encode())
        h.update(hashlib.sha256(p.read_bytes()).digest())
    for lib in _LIBRARIES:
        try:
            h.update(f"{lib}={version(lib)}".encode())
        except PackageNotFoundError:
            h.update(f"{lib}=absent".encode())
    # the BLAS kernels and threads in use change the round-off, and so the results
    h.update(json.dumps(blas_in_use(), sort_keys=True).encode())
    return h.hexdigest()


# ----------------------------------------------------------------------------- store
class CheckpointStore:
    """Finished results on disk: ``<root>/<stage>/<key>.json`` (module docstring).

    Args:
        root: The store's folder (created when the first checkpoint is written).
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def scope(self, name: str) -> CheckpointStore:
        """The store of a sub-folder (e.g. one robot of a study)."""
        return CheckpointStore(self.root / name)

    @staticmethod
    def key(*parts) -> str:
        """The key of ``parts`` (the source fingerprint included); TypeError if it has none."""
        return hashlib.sha256((source_fingerprint() + fingerprint(parts)).encode()).hexdigest()

    def path(self, stage: str, key: str) -> Path:
        """Where the checkpoint of ``key`` at ``stage`` is (or would be) stored."""
        return self.root / stage / f"{key}.json"

    def load(self, stage: str, key: str) -> tuple[bool, object]:
        """``(True, result)`` for a readable checkpoint of ``key``, else ``(False, None)``.

        A file that is truncated, not JSON, not an encoding, or stored under another key is
        treated as missing (the item is computed again and the file replaced).
        """
        p = self.path(stage, key)
        try:
            data = json.loads(p.read_text())
            if not isinstance(data, dict) or data.get("key") != key:
                return False, None
            return True, decode(data["value"])
        except FileNotFoundError:
            return False, None
        except (OSError, ValueError, KeyError, TypeError, AttributeError, ImportError):
            return False, None

    def save(self, stage: str, key: str, result) -> bool:
        """Store ``result`` under ``key`` (atomically); False if it cannot be encoded."""
        try:
            text = json.dumps({"key": key, "stage": stage, "value": encode(result)},
                              separators=(",", ":"))
        except TypeError:
            return False
        p = self.path(stage, key)
        p.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(p, lambda tmp: tmp.write_text(text))
        return True

    def clear(self, keep: Sequence[str] = ()) -> None:
        """Remove every stage folder except those named in ``keep``."""
        if not self.root.is_dir():
            return
        for p in self.root.iterdir():
            if p.name not in keep:
                shutil.rmtree(p) if p.is_dir() else p.unlink()


class _Indexed:
    """Worker object of :class:`CheckpointingExecutor`: ``(k, item) → (k, f(item))``."""

    def __init__(self, factory: Factory, factory_args: tuple):
        self.fun = factory(*factory_args)

    def __call__(self, pair):
        k, item = pair
        return k, self.fun(item)


class CheckpointingExecutor(Executor):
    """An executor whose items are looked up in, and stored into, a checkpoint store.

    Args:
        inner: The executor that computes the items not stored (it is not closed here).
        store: Where the results are kept.

    Attributes:
        reused: Items taken from the store that an earlier run wrote (a resume), per stage.
        repeated: Items taken from the store that this executor wrote itself (the same item
            asked for twice in one run, e.g. one design judged twice), per stage.
        computed: Items computed (and stored), per stage.
    """

    def __init__(self, inner: Executor, store: CheckpointStore):
        self.inner, self.store = inner, store
        self.workers = inner.workers
        self.reused: Counter = Counter()
        self.repeated: Counter = Counter()
        self.computed: Counter = Counter()
        self._written: set[tuple[str, str]] = set()

    def map(self, factory: Factory, factory_args: tuple, items: Sequence, *,
            progress: Callable | None = None) -> list:
        """See :meth:`Executor.map`; stored items come from disk, the others are stored."""
        stage = getattr(factory, "__qualname__", type(factory).__qualname__)
        try:
            base = fingerprint((factory, factory_args))
            keys = [self.store.key(stage, base, item) for item in items]
        except TypeError:  # no canonical form: run without checkpoints
            return self.inner.map(factory, factory_args, items, progress=progress)
        out = [None] * len(items)
        todo = []
        for k, key in enumerate(keys):
            found, value = self.store.load(stage, key)
            if found:
                out[k] = value
                if (stage, key) in self._written:
                    self.repeated[stage] += 1
                else:
                    self.reused[stage] += 1
                if progress:
                    progress(value)
            else:
                todo.append(k)
        if not todo:
            return out

        def arrived(pair):
            k, result = pair
            self.store.save(stage, keys[k], result)  # the moment it finishes
            self._written.add((stage, keys[k]))
            self.computed[stage] += 1
            if progress:
                progress(result)

        got = self.inner.map(_Indexed, (factory, factory_args),
                             [(k, items[k]) for k in todo], progress=arrived)
        for k, result in got:
            out[k] = result
        return out
