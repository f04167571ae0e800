"""Scenario files ``studies/sim/<name>.toml``: the shared part, read and validated on load.

Every scenario declares the control family that simulates it (``family``, a name of the
registry :mod:`.families`) and, within it, its ``kind``; then ``title``, ``source``,
``notes``, the simulated time ``duration_s`` [s] and the runs ``[[cases]]`` (each with a
unique ``name`` and an optional ``note``; the first case is the scenario's main run). The
rest of the file is the family's (its :attr:`~.families.Family.keys`). A key that neither the
shared part nor the family knows is an error: :func:`load_scenario` raises
:class:`~optdesign.errors.ConfigError` naming the file, the key, what was expected and what
was found (the CLI's exit code 2).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from optdesign.config import Table, load_toml, resolve_named_file
from optdesign.errors import ConfigError

#: The top-level keys every scenario file may hold.
SHARED_KEYS = frozenset({"family", "kind", "title", "source", "notes", "duration_s", "cases"})


@dataclass(frozen=True, kw_only=True)
class Case:
    """One run of a scenario: its name and note; a family adds its overrides."""

    name: str
    note: str = ""


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """The shared fields of a validated scenario file (module docstring).

    Attributes:
        path: The file.
        name: Its stem (the results folder's name).
        family: The control family that simulates it.
        kind: What it simulates, one of the family's kinds.
        title, source, notes: Free text for the report.
        duration: Simulated time [s].
        robot: The chain of ``robots/`` simulated ("" where it is the record's).
        record: A study's design record (JSON) the scenario simulates, or None.
        cases: The runs; the first is the main one.
    """

    path: Path
    name: str
    family: str
    kind: str
    title: str
    source: str
    notes: str
    duration: float
    robot: str
    record: Path | None
    cases: tuple[Case, ...]


def scenario_path(name_or_path: str | Path) -> Path:
    """A bare name in ``studies/sim/`` or a path to a scenario file.

    Raises:
        ConfigError: No such name (the message lists the shipped ones) or no such file.
    """
    return resolve_named_file(name_or_path, "studies", "sim", "scenario")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read and validate a scenario of any family (module docstring).

    Args:
        name_or_path: A name of ``studies/sim/`` or a path to a TOML file.

    Returns:
        The family's :class:`Scenario`.

    Raises:
        ConfigError: Naming the file, the key, what was expected and what was found.
    """
    from optdesign.sim.families import families

    path = scenario_path(name_or_path)
    root = Table(load_toml(path), path)
    registry = families()
    family = registry[root.string("family", choices=tuple(registry))]
    root.unknown_keys(SHARED_KEYS | family.keys)
    shared = {"path": path, "name": path.stem, "family": family.name,
              "kind": root.string("kind", choices=family.kinds),
              "title": root.string("title", ""), "source": root.string("source", ""),
              "notes": root.string("notes", ""),
              "duration": root.number("duration_s", positive=True)}
    return family.read(root, shared)


def read_cases(root: Table, read_case: Callable[[Table], Case],
               default: tuple[Case, ...] = ()) -> tuple[Case, ...]:
    """The ``[[cases]]`` of a scenario, each read by the family's ``read_case``.

    Args:
        root: The file's root table.
        read_case: Reads one case table (its unknown keys included); ``name`` and ``note``
            are the shared keys of a case (:func:`case_keys`).
        default: The cases of a file without ``[[cases]]``.

    Raises:
        ConfigError: A case is malformed, or two share a name.
    """
    if not root.has("cases"):
        if not default:
            raise ConfigError(root.path, "cases", "at least one [[cases]] table", "none")
        return default
    cases = tuple(read_case(t) for t in root.tables("cases"))
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        raise root.error("cases", "unique case names", repr(names))
    if not cases:
        raise root.error("cases", "at least one [[cases]] table", "an empty list")
    return cases


def case_keys(*own: str) -> set[str]:
    """The keys a case table may hold: the shared ``name``, ``note`` and the family's."""
    return {"name", "note", *own}
