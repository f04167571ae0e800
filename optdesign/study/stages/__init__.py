"""The search stages of a study, behind one interface, and their registry.

A study's ``methods`` key lists the stages of its search, run in that order on one archive
of optima (:class:`~optdesign.study.stages.base.SearchArchive`); each stage is one module
here, a :class:`~optdesign.study.stages.base.Stage` registered by name in :data:`STAGES`:

* ``nested`` (:mod:`.nested`): the paper's MultiStart of a local solver;
* ``lifted`` (:mod:`.lifted`): the best distinct nested minima lifted into one NLP each;
* ``hopping`` (:mod:`.hopping`): basin hopping from the lifted optima, its closed-form
  descent, design kicks and settling solves;
* ``exact`` (:mod:`.exact`): the design search judged on the exact meshes.

Every stage returns a :class:`~optdesign.study.stages.base.StageReport` (name, M before and
after, NLP solves, cost); the records keep them as ``stages``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from optdesign.errors import ConfigError
from optdesign.study.stages.base import (
    SearchArchive,
    SearchContext,
    Stage,
    StageReport,
    StageWork,
    finite_or_none,
)
from optdesign.study.stages.exact import ExactStage
from optdesign.study.stages.hopping import HoppingStage
from optdesign.study.stages.lifted import LiftedStage
from optdesign.study.stages.nested import NestedStage

__all__ = ["STAGES", "SearchArchive", "SearchContext", "Stage", "StageReport", "StageWork",
           "build_stages", "check_stage_names", "finite_or_none", "stage_class"]

#: The registered stages by name, in the order a full search runs them.
STAGES: dict[str, type[Stage]] = {cls.name: cls for cls in (
    NestedStage, LiftedStage, HoppingStage, ExactStage)}

#: The stage every search starts with (it fills the archive the others start from).
FIRST = "nested"


def stage_class(name: str, path: str | Path, key: str = "methods") -> type[Stage]:
    """The registered stage called ``name``.

    Raises:
        ConfigError: No stage has that name (naming the file ``path`` and the ``key``).
    """
    if not isinstance(name, str) or name not in STAGES:
        raise ConfigError(path, key, f"a list drawn from {list(STAGES)}", repr(name))
    return STAGES[name]


def check_stage_names(names, path: str | Path, tables: Iterable[str],
                      key: str = "methods") -> tuple[str, ...]:
    """Check a study's list of stages; return it as a tuple.

    Every name must be registered (:data:`STAGES`), the list must start with
    ``nested``, list each stage at most once and after the stages it requires, and the
    file must have the tables a stage needs (``exact``: ``[clearance]``).

    Args:
        names: The value of the ``methods`` key.
        path: The study file (named in the error).
        tables: The top-level tables of the file.
        key: The key (named in the error).

    Raises:
        ConfigError: Naming the file and the key, what was expected and what was found.
    """
    if not isinstance(names, list) or not names:
        raise ConfigError(path, key, f"a list drawn from {list(STAGES)}", repr(names))
    for n in names:
        stage_class(n, path, key)
    if len(set(names)) != len(names):
        raise ConfigError(path, key, "each stage at most once", repr(names))
    if names[0] != FIRST:
        raise ConfigError(path, key, f"a list starting with '{FIRST}' (the lifted NLP starts "
                          "there)", repr(names))
    tables = set(tables)
    for k, n in enumerate(names):
        cls = STAGES[n]
        for r in cls.requires:
            if r not in names[:k]:
                raise ConfigError(path, key, f"'{r}' before '{n}' ({n} starts from the {r} "
                                  "optima)", repr(names))
        if cls.file_table is not None and cls.file_table not in tables:
            raise ConfigError(path, key, f"a [{cls.file_table}] table beside '{n}' (the {n} "
                              "stage reads it)", repr(names))
    return tuple(names)


def build_stages(study, robot: str) -> list[Stage]:
    """The study's stages for ``robot``, each built from the study tables it declares."""
    return [STAGES[n].from_study(study, robot) for n in study.methods]
