"""The registry of control families: what simulates a scenario of a declared ``family``.

Each sub-package of :mod:`optdesign.sim` registers one :class:`Family` when it is imported:
its name (the value of ``family`` in a scenario file), its scenario kinds, the top-level keys
its files may hold besides the shared ones, the reader of its settings and its runner. The
reader and the runner import the family's simulator on first use, so reading the registry
loads neither MuJoCo nor the compiled kernels.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: The sub-packages that hold a family (each registers itself on import).
PACKAGES = ("optdesign.sim.torque", "optdesign.sim.admittance")


@dataclass(frozen=True)
class Outcome:
    """What a family's run gives the shared runner.

    Attributes:
        metrics: The content of ``metrics.json`` (with the list ``claims``).
        finish: Writes the figures and ``report.md`` once ``metrics.json`` is written.
    """

    metrics: dict
    finish: Callable[[], Any]


@dataclass(frozen=True)
class Family:
    """One control family (module docstring).

    Attributes:
        name: The ``family`` of its scenario files.
        summary: One line for the command's help.
        kinds: The values its scenarios' ``kind`` may take.
        keys: Top-level keys of its scenario files besides :data:`~.scenario.SHARED_KEYS`.
        read: ``(root, shared) -> Scenario``: the family's settings of a file, given its root
            table and the shared fields already read (:func:`~.scenario.load_scenario`).
        run: ``(scenario, out_dir, progress) -> Outcome``: simulate every case, write the
            trajectories into ``out_dir`` and return the metrics.
    """

    name: str
    summary: str
    kinds: tuple[str, ...]
    keys: frozenset[str]
    read: Callable[..., Any]
    run: Callable[[Any, Path, bool], Outcome]


_REGISTRY: dict[str, Family] = {}


def register(family: Family) -> Family:
    """Add ``family`` to the registry.

    Raises:
        ValueError: A family of that name is registered already (two sub-packages claiming
            one ``family`` value would make a scenario file ambiguous).
    """
    if family.name in _REGISTRY:
        raise ValueError(f"control family {family.name!r} is registered twice")
    _REGISTRY[family.name] = family
    return family


def families() -> dict[str, Family]:
    """Every registered family by name (imports the sub-packages of :data:`PACKAGES`)."""
    for name in PACKAGES:
        importlib.import_module(name)
    return dict(_REGISTRY)
