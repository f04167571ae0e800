"""The one interface of a search stage: context, archive of optima, stage report.

A study's search is the list of stages its ``methods`` key names, run in that order on one
:class:`SearchArchive`. Every stage is a :class:`Stage`: built from its own settings, the
study tables its :attr:`Stage.tables` names (:meth:`Stage.from_study` takes those of the
study for the robot, and nothing else of the study reaches the stage), then
:meth:`Stage.run` on the robot's :class:`SearchContext` and the archive returns a
:class:`StageReport`: its name, the best M of the archive before and after it, its NLP
solves and its cost.

Free of CasADi and FCL (a stage imports its solvers when it runs), so that loading a study,
which checks its stage names against the registry, imports neither.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, ClassVar

if TYPE_CHECKING:  # pragma: no cover - type names only
    from optdesign.optimize.executor import Executor
    from optdesign.study.evaluator import Evaluation, NestedEvaluator


def finite_or_none(M: float | None) -> float | None:
    """``M`` as a float, None when it is missing or not finite (no design, a failed solve)."""
    if M is None:
        return None
    M = float(M)
    return M if math.isfinite(M) else None


@dataclass
class StageReport:
    """What one stage of the search did.

    Attributes:
        name: The stage's name (its entry of the study's ``methods``).
        M_before: Best M of the archive before the stage (None: no design yet) [-].
        M_after: Best M of the archive after it (None: still no design) [-].
        solves: Local solves of the stage: NLP solves (IPOPT, every re-branching round and
            every solve inside a descent counted), the nested MultiStart's local solver
            runs, the exact judge's designs judged [-].
        cost_s: The stage's cost in process-seconds, the sum over its solves (independent
            of the number of workers); None where the solves do not time themselves [s].
        wall_s: Wall time of the stage [s].
        details: Further numbers of the stage, JSON values only (e.g. the hopping's steps,
            each ``{"name", "M_before", "M_after", "solves", "cost_s"}``).
    """

    name: str
    M_before: float | None
    M_after: float | None
    solves: int
    cost_s: float | None
    wall_s: float
    details: dict = field(default_factory=dict)


@dataclass
class SearchContext:
    """What a stage runs with for one robot: never the study itself.

    Attributes:
        robot: The robot's name.
        evaluator: Its nested evaluator (design problem, bounds, points, IK seeds).
        worker: The arguments every worker object is built from in its process
            (:mod:`optdesign.study.solvers`); a stage passes them on to the executor and
            does not read them.
        executor: Where the solves run (:class:`~optdesign.optimize.executor.Executor`).
        seed: The robot's seed: the study's seed + 1000 × the robot's place in the study
            file (:func:`~optdesign.study.solvers.robot_index`); each stage adds its own
            offset.
        progress: Show progress bars on stderr.
        log: Where to report notable outcomes (one line each).
        requirement: The clearance requirement the exact judge checks, ``{"arm": m,
            "bracket": m, "obstacles": (...)}``; None in a study without ``[clearance]``.
        compare_with: The results folder of the unconstrained optimum (``[clearance]
            compare_with``), or None.
    """

    robot: str
    evaluator: NestedEvaluator
    worker: tuple
    executor: Executor
    seed: int
    progress: bool = True
    log: Callable[[str], None] = print
    requirement: dict | None = None
    compare_with: Path | None = None

    @property
    def lower(self):
        """Lower bounds of the design [m] / [rad]."""
        return self.evaluator.lower

    @property
    def upper(self):
        """Upper bounds of the design [m] / [rad]."""
        return self.evaluator.upper

    @property
    def problem(self):
        """The robot's design problem (:class:`~optdesign.problem.DesignProblem`)."""
        return self.evaluator.problem


@dataclass
class SearchArchive:
    """The optima found so far for one robot, which every stage reads and adds to.

    Attributes:
        runs: The nested MultiStart's local runs, in start order.
        minima: Their merged minima, best first.
        lifted: The lifted records of the lifted stage (one per lifted start).
        hopping: The basin hopping's result, or None.
        exact: The exact-judge search, or None.
        best: The best design so far (its re-verified nested evaluation), or None.
        best_stage: The stage that found ``best``.
        wall: Wall times and cost ledgers written to the records (``nested``,
            ``nested_cost``, ``lifted``, ``lifted_cost``, …) [s].
        reports: The reports of the stages run, in order.
    """

    runs: list = field(default_factory=list)
    minima: list = field(default_factory=list)
    lifted: list = field(default_factory=list)
    hopping: Any = None
    exact: Any = None
    best: Evaluation | None = None
    best_stage: str = ""
    wall: dict = field(default_factory=dict)
    reports: list[StageReport] = field(default_factory=list)

    @property
    def best_M(self) -> float | None:
        """M of :attr:`best` (None before the first stage)."""
        return None if self.best is None else float(self.best.M)

    def take(self, stage: str, evaluation: Evaluation) -> None:
        """Make ``evaluation`` the best design, found by ``stage``."""
        self.best_stage, self.best = stage, evaluation


@dataclass
class StageWork:
    """What :meth:`Stage.search` returns: the stage's solves, cost and details.

    ``ran`` False: the stage found nothing to start from (e.g. no lifted optimum); its
    report then says why in ``details["skipped"]`` and its wall time is not recorded.
    """

    solves: int = 0
    cost_s: float | None = 0.0
    details: dict = field(default_factory=dict)
    ran: bool = True


class Stage:
    """One stage of the search: built from its own settings, run on the archive.

    Subclasses set :attr:`name`, :attr:`tables` (which settings of the study the stage
    takes) and implement :meth:`search` (the stage's work on the archive); the one
    constructor keeps each declared table's settings as the attribute of that name
    (``stage.multistart``, …), :meth:`from_study` takes them from the study, and
    :meth:`run` is the one interface the study calls.

    Args:
        *settings: The settings of :attr:`tables`, in that order.
        **named: The same by table name (``multistart=…``).

    Raises:
        TypeError: A declared table is missing, given twice or not declared.

    Attributes:
        name: The stage's entry in a study's ``methods`` list.
        requires: Stages that must be listed before this one (it starts from their optima).
        tables: The study's settings the stage takes, by attribute name of the study
            (:class:`~optdesign.study.config.Study`, e.g. ``("exact", "multistart")``);
            :meth:`from_study` takes the robot's own of each
            (:meth:`~optdesign.study.config.Study.table_for`: for ``hopping``, the robot's
            ``[hopping.<robot>]`` sub-table's keys over ``[hopping]``'s).
        file_table: A table the study file must have for this stage (None: none).
    """

    name: ClassVar[str] = ""
    requires: ClassVar[tuple[str, ...]] = ()
    tables: ClassVar[tuple[str, ...]] = ()
    file_table: ClassVar[str | None] = None

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        clash = [t for t in cls.tables if hasattr(Stage, t)]
        if len(set(cls.tables)) != len(cls.tables) or clash:
            raise TypeError(f"{cls.__name__}.tables {cls.tables!r}: each table once, none "
                            f"named like an attribute of Stage ({clash})")

    def __init__(self, *settings, **named):
        if len(settings) > len(self.tables):
            raise TypeError(f"{type(self).__name__} takes the settings of {self.tables!r}, "
                            f"got {len(settings)} positional")
        given = dict(zip(self.tables, settings))
        twice = set(given) & set(named)
        unknown = set(named) - set(self.tables)
        missing = set(self.tables) - set(given) - set(named)
        if twice or unknown or missing:
            raise TypeError(f"{type(self).__name__} takes the settings of {self.tables!r}: "
                            f"given twice {sorted(twice)}, not declared {sorted(unknown)}, "
                            f"missing {sorted(missing)}")
        given.update(named)
        for t in self.tables:
            setattr(self, t, given[t])

    @classmethod
    def from_study(cls, study, robot: str) -> Stage:
        """The stage with the settings of its :attr:`tables` taken from ``study`` for ``robot``."""
        return cls(*(study.table_for(t, robot) for t in cls.tables))

    def search(self, context: SearchContext, archive: SearchArchive) -> StageWork:
        """The stage's work: add its optima to ``archive``, take a better best design."""
        raise NotImplementedError

    def run(self, context: SearchContext, archive: SearchArchive) -> StageReport:
        """Run the stage on ``archive`` and report it (also appended to ``archive.reports``).

        The wall time is recorded in ``archive.wall[name]`` when the stage ran.
        """
        before = archive.best_M
        t0 = time.perf_counter()
        work = self.search(context, archive)
        wall = time.perf_counter() - t0
        if work.ran:
            archive.wall[self.name] = wall
        report = StageReport(self.name, finite_or_none(before), finite_or_none(archive.best_M),
                             int(work.solves), work.cost_s, wall, dict(work.details))
        archive.reports.append(report)
        return report
