"""Sweep files: ``studies/sweeps/*.toml`` — a base study and overrides per cell.

A sweep names its base study (``base = "filippeschi2021"``) and gives

* ``[fixed]``: overrides applied to every cell (e.g. ``"multistart.starts" = 8``);
* ``[[axes]]``: the swept parameters; the cells are the product of the axes. An axis is one
  key with ``values = [...]`` or ``range = {start, stop, num}`` (``num`` evenly spaced
  values, both ends included), or several keys varied together, ``zip = [{key, values},
  …]`` (equal lengths).

A key is a dotted path into the study file (``index.kappa_max``, ``multistart.starts``,
``robots``) or, with the prefix ``patient.``, into the study's patient file
(``patient.chest.semi_axis_lateral``); ``robot.<name>.<key>`` overrides a robot data file's
entry (``robot.ur5.tool.contact_offset`` for ‖GC‖). Every key must name an entry that exists
in the file it overrides (a typo is an error, not a new key). :func:`load_sweep` raises
:class:`~optdesign.errors.ConfigError` naming the file, the key, what was expected and what
was found.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path

from optdesign.config import Table, load_toml, resolve_data_file, resolve_named_file
from optdesign.results_format.output import contained_path, plain_name
from optdesign.sweep import keys as declared

PREFIXES = ("patient.", "robot.")

#: The sizes of a sweep file: ``range.num`` values of one axis and the cells in all (each
#: cell a full study; the shipped sweeps have 2 to 9). Each cell's own sizes are the study
#: file's (:data:`optdesign.study.config.LIMITS`), checked when the cells are validated.
LIMITS = {"range_num": (1, 1_000), "cells": (1, 10_000)}


@dataclass(frozen=True)
class Axis:
    """One swept dimension: its keys and, per step, one value per key."""

    keys: tuple[str, ...]
    steps: tuple[tuple, ...]


@dataclass(frozen=True)
class Cell:
    """One study of the sweep: its index, id and overrides (``key -> value``)."""

    index: int
    id: str
    params: dict
    overrides: dict


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file (module docstring)."""

    path: Path
    name: str
    description: str
    base: Path
    fixed: dict
    axes: tuple[Axis, ...]
    figures: bool
    collisions: bool

    def cells(self) -> list[Cell]:
        """The product of the axes, in file order (the last axis varies fastest)."""
        out = []
        for k, combo in enumerate(itertools.product(*(a.steps for a in self.axes))):
            params = {}
            for axis, step in zip(self.axes, combo, strict=True):
                params.update(zip(axis.keys, step, strict=True))
            text = json.dumps(params, sort_keys=True, default=str)
            cid = f"{k:03d}-" + hashlib.sha256(text.encode()).hexdigest()[:8]
            out.append(Cell(k, cid, params, {**self.fixed, **params}))
        return out


def _value_ok(v) -> bool:
    if isinstance(v, bool | int | str):
        return True
    if isinstance(v, float):
        return math.isfinite(v)
    if isinstance(v, list):
        return all(_value_ok(x) for x in v)
    return False


def _axis(t: Table) -> Axis:
    if t.has("zip"):
        t.unknown_keys(declared.ZIP_AXIS_NAMES)
        parts = t.raw("zip")
        if not isinstance(parts, list) or not parts or not all(isinstance(p, dict)
                                                               for p in parts):
            raise t.error("zip", "a non-empty list of {key, values} tables", repr(parts))
        keys, columns = [], []
        for i, p in enumerate(parts):
            sub = Table(p, t.path, t.key(f"zip[{i}]"))
            k, vals = _one(sub)
            keys.append(k)
            columns.append(vals)
        if len({len(c) for c in columns}) != 1:
            raise t.error("zip", "lists of values of equal length",
                          [len(c) for c in columns])
        return Axis(tuple(keys), tuple(zip(*columns, strict=True)))
    k, vals = _one(t)
    return Axis((k,), tuple((v,) for v in vals))


def _one(t: Table) -> tuple[str, list]:
    t.unknown_keys(declared.ZIP.names)
    key = t.string("key")
    if t.has("values") == t.has("range"):
        raise t.error("values", "exactly one of values = [...] or range = {start, stop, num}",
                      "both" if t.has("values") else "neither")
    if t.has("values"):
        vals = t.raw("values")
        if not isinstance(vals, list) or not vals:
            raise t.error("values", "a non-empty list", repr(vals))
        if not all(_value_ok(v) for v in vals):
            raise t.error("values", "numbers, strings, booleans or lists of them", repr(vals))
        return key, list(vals)
    r = t.table("range")
    r.unknown_keys(declared.RANGE.names)
    start, stop = r.number("start"), r.number("stop")
    num = r.integer("num", minimum=1)
    if num > LIMITS["range_num"][1]:
        raise r.error("num", f"an integer in {list(LIMITS['range_num'])}", num)
    if num == 1 and start != stop:
        raise r.error("num", "num >= 2 for a range with start != stop", num)
    vals = [start + (stop - start) * i / (num - 1) if num > 1 else start for i in range(num)]
    return key, vals


def load_sweep(name_or_path: str | Path) -> Sweep:
    """Read and validate a sweep file (``studies/sweeps/<name>.toml`` or a path).

    Raises:
        ConfigError: Naming the file, the key, what was expected and what was found; keys
            that name no entry of the base files are found here too
            (:func:`optdesign.sweep.overrides.check_keys`).
    """
    path = resolve_named_file(name_or_path, "studies", "sweeps", "sweep")
    root = Table(load_toml(path), path)
    root.unknown_keys(declared.TOP.names)
    base = resolve_data_file(
        contained_path(root.string("base"), path, "base", "study name or file"), "studies")
    fixed = dict(root.table("fixed", {}).data)
    for k, v in fixed.items():
        if not _value_ok(v):
            raise root.error(f"fixed.{k}", "a number, string, boolean or list of them", repr(v))
    axes = tuple(_axis(t) for t in root.tables("axes")) if root.has("axes") else ()
    keys = [k for a in axes for k in a.keys]
    dup = sorted({k for k in keys if keys.count(k) > 1} | (set(keys) & set(fixed)))
    if dup:
        raise root.error("axes", "each key swept once and not also fixed", dup)
    cells = math.prod(len(a.steps) for a in axes)
    if cells > LIMITS["cells"][1]:
        raise root.error("axes", f"at most {LIMITS['cells'][1]} cells (the product of the "
                         "axes' lengths)", cells)
    rt = root.table("run", {})
    rt.unknown_keys(declared.RUN.names)
    name = plain_name(root.string("name"), path, "name", "sweep name")  # its folder's name
    sweep = Sweep(path, name, root.string("description", ""), base, fixed, axes,
                  rt.boolean("figures", False), rt.boolean("collisions", True))
    from optdesign.sweep.overrides import check_keys

    check_keys(sweep)
    return sweep
