"""Study settings read from ``studies/*.toml`` (robots, patient, bounds, weights, solvers)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from optdesign.clearance.settings import ClearanceSettings, parse_clearance
from optdesign.config import Table, is_shipped, project_dir, resolve_data_file
from optdesign.errors import ConfigError
from optdesign.index import PENALTY, wrench_weights
from optdesign.optimize.exchange import ExchangeSettings
from optdesign.optimize.hopping import HoppingSettings
from optdesign.optimize.robust import AGGREGATES
from optdesign.optimize.settings import (
    DESCENT_INTEGERS,
    DESCENT_NUMBERS,
    DescentSettings,
    ExactSettings,
    LiftedSettings,
)
from optdesign.patient import load_patient
from optdesign.robots import read_chain_spec
from optdesign.study.inherit import study_data

__all__ = ["HoppingSettings", "IKSettings", "LiftedSettings", "MultistartSettings",
           "RobustSettings", "Study", "load_study"]

METHODS = ("nested", "lifted", "hopping", "exchange", "exact")
LOCAL_SOLVERS = ("L-BFGS-B", "Powell", "Nelder-Mead")
PLACEMENT = ("x_s", "y_s", "z_s")
_ANGLES = ("beta",)


@dataclass(frozen=True)
class IKSettings:
    """Inner IK settings (paper 001 §3.6)."""

    seeds: int = 6
    seed: int = 0
    tol_pos: float = 1e-9
    tol_rot: float = 1e-9
    max_iter: int = 100
    damping: str = "chan_lawrence"


@dataclass(frozen=True)
class MultistartSettings:
    """Outer MultiStart settings (paper 001 §4)."""

    starts: int = 64
    local_solver: str = "L-BFGS-B"
    max_local_iterations: int = 150
    max_local_evaluations: int = 400
    function_tolerance: float = 1e-7
    x_tolerance: float = 1e-4
    fd_step: float = 1e-5


@dataclass(frozen=True)
class RobustSettings:
    """Robust design over patient variants (the study's ``[robust]`` table, issue 15).

    Attributes:
        patients: Patient names or files (``patient/<name>.toml``, e.g.
            ``"variants/chest_small"``); the study's own ``patient`` is one of them.
        objectives: Aggregates of the per-patient M optimised, each giving one robust
            design (:data:`optdesign.optimize.robust.AGGREGATES`: ``"mean"``, ``"worst"``).
        polish: Polish the worst-case design by the epigraph NLP
            ``min t s.t. M_k(x) ≤ t`` (SLSQP), which the max's kinks stall L-BFGS-B on.
        polish_iterations: SLSQP iteration limit of that polish.
    """

    patients: tuple[str, ...]
    objectives: tuple[str, ...] = ("mean", "worst")
    polish: bool = True
    polish_iterations: int = 30


@dataclass(frozen=True)
class Study:
    """A validated study configuration.

    Attributes:
        bounds: Named design bounds ``(lower, upper)`` in [m] and [rad].
        w_u: (6,) probe-frame wrench weights (SPEC §4).
        kappa_max: Per-robot overrides of κ̃.
        published: Table 2 values per robot (design in SI units, ``M``, ``epsilon``).
        clearance: The minimum-clearance requirement (``[clearance]``, issue 5), or None.
        hopping: Basin-hopping settings (``[hopping]``, method ``hopping``).
        hopping_robots: Per robot with a ``[hopping.<robot>]`` sub-table, its own settings
            (the sub-table's keys over ``[hopping]``'s); use :meth:`hopping_for`.
        exchange: Branch-exchange settings (``[exchange]``, method ``exchange``, issue 9).
        exact: Exact-judge search settings (``[exact]``, method ``exact``, issue 10).
        descent: Closed-form descent after the hopping (``[descent]``, issue 9).
        bases: The study files this one inherits from (``base = ...``), nearest first;
            empty for a study written out in full (:mod:`optdesign.study.inherit`).
        robot_files: The robot file of each of ``robots``: ``robots/<name>.toml`` beside the
            study file when there is one (a sweep cell's overridden robot), else the current
            folder's, else the shipped one (:func:`optdesign.config.resolve_data_file`); an
            entry given as a path is that file. The records keep the robot's name.
        listed_robots: The names of every robot of the study *file*, in its order (the
            robot's place there derives its seeds; ``robots`` may be a subset).
        robust: Robust design over patient variants (``[robust]``, issue 15), or None.
    """

    path: Path
    name: str
    description: str
    patient: str
    robots: tuple[str, ...]
    methods: tuple[str, ...]
    seed: int
    output: Path
    bounds: Mapping[str, tuple[float, float]]
    w_u: np.ndarray
    penalty: float
    penalty_mode: str
    kappa_max: Mapping[str, float]
    ik: IKSettings
    multistart: MultistartSettings
    lifted: LiftedSettings
    published: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    raw: Mapping[str, object] = field(default_factory=dict)
    clearance: ClearanceSettings | None = None
    hopping: HoppingSettings = field(default_factory=HoppingSettings)
    hopping_robots: Mapping[str, HoppingSettings] = field(default_factory=dict)
    exchange: ExchangeSettings = field(default_factory=ExchangeSettings)
    exact: ExactSettings = field(default_factory=ExactSettings)
    descent: DescentSettings = field(default_factory=DescentSettings)
    robot_files: Mapping[str, Path] = field(default_factory=dict)
    bases: tuple[Path, ...] = ()
    listed_robots: tuple[str, ...] = ()

    def hopping_for(self, robot_name: str) -> HoppingSettings:
        """The basin-hopping settings of one robot: its sub-table's, else ``[hopping]``'s."""
        return self.hopping_robots.get(robot_name, self.hopping)

    def robot_file(self, robot_name: str) -> str | Path:
        """The robot file of one of the study's robots (``robot_files``), else the name."""
        return self.robot_files.get(robot_name, robot_name)

    def robot_name(self, entry: str) -> str | None:
        """The name of a robot given by its name or by the entry of the file's ``robots``.

        None when the study has no such robot.
        """
        if entry in self.robots:
            return entry
        for n, f in self.robot_files.items():
            try:
                if n in self.robots and Path(resolve_data_file(entry, "robots",
                                                                near=self.path.parent)
                                             ).resolve() == Path(f).resolve():
                    return n
            except ConfigError:
                return None
        return None

    def local_robots(self) -> dict[str, Path]:
        """The robots whose files are not shipped data: a project's, a sweep cell's own.

        They travel with the study's results (``<out>/robots/<name>.toml``).
        """
        return {n: Path(f) for n, f in self.robot_files.items() if not is_shipped(f)}
    robust: RobustSettings | None = None

    def variables(self, robot_name: str) -> tuple[str, ...]:
        """Optimisation variables of a robot: ``x_s, y_s, z_s`` then its design names."""
        spec = read_chain_spec(self.robot_file(robot_name))
        return PLACEMENT + spec.design_names

    def bounds_of(self, robot_name: str) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of :meth:`variables`, each (n_x,)."""
        names = self.variables(robot_name)
        missing = [n for n in names if n not in self.bounds]
        if missing:
            raise ConfigError(self.path, f"bounds.{missing[0]}", "a [lower, upper] pair", "missing")
        lo = np.array([self.bounds[n][0] for n in names])
        hi = np.array([self.bounds[n][1] for n in names])
        return lo, hi

    def __checkpoint_key__(self) -> dict:
        """What identifies the study in a worker's checkpoint key.

        See :mod:`optdesign.optimize.checkpoint`: every setting except the file's location,
        name, description, robot list, output folder, published values and raw text, which
        the worker objects (evaluators, solvers, judges) do not read. The robot's seeds
        enter through the items (the start points), not through the study.
        """
        skip = ("path", "name", "description", "robots", "output", "published", "raw",
                "robot_files", "bases")
        key = {f: getattr(self, f) for f in self.__dataclass_fields__ if f not in skip}
        # a robot file beside the study (a sweep cell's override) by its text, not its path
        key["robot_files"] = {n: Path(f).read_text() for n, f in sorted(self.robot_files.items())}
        return key

    def with_overrides(self, **kw) -> Study:
        """A copy with some fields replaced (e.g. ``seed``, ``output``)."""
        return replace(self, **kw)


def _pair(t: Table, key: str) -> tuple[float, float]:
    lo, hi = t.vector(key, 2)
    if not lo < hi:
        raise t.error(key, "[lower, upper] with lower < upper", [lo, hi])
    return lo, hi


def _settings(t: Table | None, cls, ints=(), strings=None):
    if t is None:
        return cls()
    allowed = set(cls.__dataclass_fields__)
    t.unknown_keys(allowed)
    kw = {}
    for k in t.data:
        default = getattr(cls(), k)
        if isinstance(default, str):
            kw[k] = t.string(k, choices=(strings or {}).get(k))
        elif isinstance(default, int):
            kw[k] = t.integer(k, minimum=1 if k not in ("seed",) else 0)
        else:
            kw[k] = t.number(k, positive=True)
    return cls(**kw)


def _exact(t: Table) -> ExactSettings:
    """The ``[exact]`` table (:class:`~optdesign.optimize.settings.ExactSettings`)."""
    d = ExactSettings()
    t.unknown_keys(set(ExactSettings.__dataclass_fields__))
    kw = {k: t.integer(k, getattr(d, k), minimum=low)
          for k, low in (("grid_points", 2), ("checks", 1), ("evaluations", 1),
                         ("population", 2), ("restarts", 0), ("restart_evaluations", 1))}
    sigma = t.number("sigma", d.sigma, positive=True)
    if sigma > 1.0:
        raise t.error("sigma", "a fraction of each variable's range in (0, 1]", sigma)
    shrink = t.number("restart_shrink", d.restart_shrink, positive=True)
    if shrink < 1.0:
        raise t.error("restart_shrink", "a number ≥ 1", shrink)
    return ExactSettings(sigma=sigma, restart_shrink=shrink, **kw)


def _hopping(t: Table, robots: tuple[str, ...]
             ) -> tuple[HoppingSettings, dict[str, HoppingSettings]]:
    """The ``[hopping]`` table and its ``[hopping.<robot>]`` sub-tables.

    A sub-table named after a robot overrides keys of ``[hopping]`` for that robot only (a
    search budget per robot); every other key comes from ``[hopping]``. The robot need not be
    among the study's ``robots`` (a study cut down to fewer robots keeps its sub-tables), but
    it must be a robot: one of the study's, or a robot file beside the study or in the
    repository's ``robots/``.

    Returns:
        The settings of ``[hopping]`` and, per robot with a sub-table, its own.
    """
    subs = [k for k, v in t.data.items() if isinstance(v, dict)]
    for k in subs:
        if k in robots:
            continue
        try:
            resolve_data_file(k, "robots", near=t.path.parent)
        except ConfigError:
            raise t.error(k, f"a [hopping] key, or a sub-table named after a robot (the "
                          f"study's: {list(robots)})", f"a table [{t.key(k)}]") from None
    base = _hopping_settings(Table({k: v for k, v in t.data.items() if k not in subs},
                                   t.path, t.prefix), HoppingSettings())
    return base, {k: _hopping_settings(t.table(k), base) for k in subs}


def _hopping_settings(t: Table, d: HoppingSettings) -> HoppingSettings:
    """Hopping settings from the keys of ``t``, the others from ``d``."""
    t.unknown_keys(set(HoppingSettings.__dataclass_fields__))
    kw = {k: t.integer(k, getattr(d, k), minimum=1)
          for k in ("elite", "per_elite", "generations", "patience", "polish_generations",
                    "polish_patience", "chains")}
    kw["coordinate_moves"] = t.integer("coordinate_moves", d.coordinate_moves, minimum=0)
    kw.update({k: t.number(k, getattr(d, k), positive=True)
               for k in ("x_tolerance", "elite_distance", "abandon", "rtol")})
    steps = t.raw("steps", list(d.steps))
    if (not isinstance(steps, list) or not steps
            or not all(isinstance(v, (int, float)) and 0 < v <= 1 for v in steps)):
        raise t.error("steps", "a non-empty list of fractions in (0, 1]", repr(steps))
    polish = t.raw("polish_steps", list(d.polish_steps))
    if (not isinstance(polish, list)
            or not all(isinstance(v, (int, float)) and 0 < v <= 1 for v in polish)):
        raise t.error("polish_steps", "a list of fractions in (0, 1] (empty: no fine stage)",
                      repr(polish))
    kw["polish_steps"] = tuple(float(v) for v in polish)
    if kw["coordinate_moves"] > kw["per_elite"]:
        raise t.error("coordinate_moves", f"an integer in [0, per_elite = {kw['per_elite']}]",
                      kw["coordinate_moves"])
    if kw["abandon"] <= 1.0:
        raise t.error("abandon", "a number > 1 (a factor on the best M)", kw["abandon"])
    return HoppingSettings(steps=tuple(float(v) for v in steps), **kw)


def _exchange(t: Table) -> ExchangeSettings:
    """The ``[exchange]`` table (:class:`~optdesign.optimize.exchange.ExchangeSettings`)."""
    d = ExchangeSettings()
    t.unknown_keys(set(ExchangeSettings.__dataclass_fields__))
    kw = {k: t.integer(k, getattr(d, k), minimum=1)
          for k in ("elites", "candidates", "max_exchanges")}
    kw.update({k: t.number(k, getattr(d, k), positive=True)
               for k in ("min_joint_change", "kappa_relax", "rtol")})
    kw["elite_distance"] = t.number("elite_distance", d.elite_distance)
    kw["rebranch_within"] = t.number("rebranch_within", d.rebranch_within)
    if kw["rebranch_within"] < 0.0:
        raise t.error("rebranch_within", "a number ≥ 0 (relative to M)", kw["rebranch_within"])
    if kw["kappa_relax"] < 1.0:
        raise t.error("kappa_relax", "a factor ≥ 1 on κ̃", kw["kappa_relax"])
    if not 0.0 <= kw["elite_distance"] <= 1.0:
        raise t.error("elite_distance", "a scaled distance in [0, 1]", kw["elite_distance"])
    return ExchangeSettings(**kw)


def _descent(t: Table) -> DescentSettings:
    """The ``[descent]`` table (:class:`~optdesign.optimize.settings.DescentSettings`)."""
    d = DescentSettings()
    t.unknown_keys(set(DescentSettings.__dataclass_fields__))
    kw = {k: t.integer(k, getattr(d, k), minimum=low) for k, low in DESCENT_INTEGERS}
    for k, lo, hi in DESCENT_NUMBERS:
        kw[k] = t.number(k, getattr(d, k), positive=True)
        if not lo < kw[k] <= hi:
            raise t.error(k, f"a number in ({lo}, {hi}]", kw[k])
    return DescentSettings(**kw)


def _robust(t: Table, patient: str, methods: list) -> RobustSettings:
    """The ``[robust]`` table (:class:`RobustSettings`); ``patient`` is the study's.

    Every patient file is read by the patient loader, so a malformed variant is reported
    before any optimisation; the study's patient must be listed (the average-patient design
    is compared with the robust ones on it); only the nested method is supported.
    """
    t.unknown_keys(set(RobustSettings.__dataclass_fields__))
    d = RobustSettings(patients=())
    patients = t.raw("patients")
    if (not isinstance(patients, list) or not patients
            or not all(isinstance(p, str) for p in patients)):
        raise t.error("patients", "a non-empty list of patient names or files", repr(patients))
    resolved = []
    for p in patients:
        try:
            resolved.append(resolve_data_file(p, "patient").resolve())
            load_patient(p)
        except (ConfigError, OSError, ValueError) as exc:  # ValueError: a NUL in a path
            raise t.error("patients", f"patient names or files ({exc})", repr(p)) from None
    if len(set(resolved)) != len(resolved):
        raise t.error("patients", "distinct patients", repr(patients))
    try:
        own = resolve_data_file(patient, "patient").resolve()
    except (ConfigError, OSError, ValueError) as exc:
        raise ConfigError(t.path, "patient", f"a patient name or file ({exc})",
                          repr(patient)) from None
    if own not in resolved:
        raise t.error("patients", f"a list holding the study's patient {patient!r} (the "
                      "average-patient design is compared on it)", repr(patients))
    objectives = t.raw("objectives", list(d.objectives))
    if (not isinstance(objectives, list) or not objectives
            or any(o not in AGGREGATES for o in objectives)
            or len(set(objectives)) != len(objectives)):
        raise t.error("objectives", f"a non-empty list of distinct names from {list(AGGREGATES)}",
                      repr(objectives))
    if list(methods) != ["nested"]:
        raise ConfigError(t.path, "methods", "[\"nested\"] beside [robust] (the robust design "
                          "runs the nested MultiStart only; lifted, hopping and exact are not "
                          "supported)", repr(list(methods)))
    return RobustSettings(patients=tuple(patients), objectives=tuple(objectives),
                          polish=t.boolean("polish", d.polish),
                          polish_iterations=t.integer("polish_iterations",
                                                      d.polish_iterations, minimum=1))


def _is_name(entry: str) -> bool:
    """Whether a ``robots`` entry is a bare name (``ur5``), not a path to a robot file."""
    return not entry.endswith(".toml") and len(Path(entry).parts) == 1


def _patient_entry(root: Table, path: Path) -> str:
    """``patient``: a name as it is, a path made absolute against the study file's folder."""
    entry = root.string("patient", "average")
    if _is_name(entry):
        return entry
    try:
        return str(resolve_data_file(entry, "patient", near=path.parent).resolve())
    except ConfigError as exc:
        raise root.error("patient", f"a patient name or file ({exc})", repr(entry)) from None


def load_study(name_or_path: str | Path) -> Study:
    """Read and validate a study file (``studies/<name>.toml`` or a path).

    A study name is looked up in the current folder's ``studies/``, then in the shipped
    ones. A robot of ``robots`` is a name (looked up in ``robots/`` beside the study file,
    then the current folder's ``robots/``, then the shipped ones) or a path to a robot file
    (relative to the study file's folder, else to the current folder); a robot given by
    path is known by the ``name`` in its file. The results go to ``output``, a path relative
    to the *current* folder (default ``results/<name>``), never inside the package.

    Raises:
        ConfigError: Naming the file, the key, what was expected and what was found.
    """
    path = resolve_data_file(name_or_path, "studies")
    data, chain = study_data(path)
    root = Table(data, path)
    root.unknown_keys({"name", "description", "patient", "robots", "methods", "seed", "output",
                       "bounds", "index", "ik", "multistart", "lifted", "published", "clearance",
                       "hopping", "exchange", "exact", "robust", "descent"})
    robots = root.raw("robots")
    if not isinstance(robots, list) or not robots or not all(isinstance(r, str) for r in robots):
        raise root.error("robots", "a non-empty list of robot names", repr(robots))
    robot_files = {}
    for r in robots:
        try:
            file = resolve_data_file(r, "robots", near=path.parent)
            spec = read_chain_spec(file)
        except ConfigError as exc:
            raise root.error("robots", f"robot names or files ({exc})", repr(r)) from None
        name = r if _is_name(r) else spec.name
        if name in robot_files:
            raise root.error("robots", "distinct robots (each known by its name)",
                             f"{name!r} twice")
        robot_files[name] = file
    robots = list(robot_files)
    methods = root.raw("methods", ["nested"])
    if not isinstance(methods, list) or not methods or any(m not in METHODS for m in methods):
        raise root.error("methods", f"a list drawn from {list(METHODS)}", repr(methods))
    if "nested" not in methods:
        raise root.error("methods", "a list containing 'nested' (the lifted NLP starts there)",
                         repr(methods))
    if "hopping" in methods and "lifted" not in methods:
        raise root.error("methods", "'lifted' beside 'hopping' (basin hopping starts from the "
                         "lifted optima)", repr(methods))
    if "exchange" in methods and "lifted" not in methods:
        raise root.error("methods", "'lifted' beside 'exchange' (branch exchanges start from "
                         "lifted optima)", repr(methods))
    if "exact" in methods and not root.has("clearance"):
        raise root.error("methods", "a [clearance] table beside 'exact' (the exact judge checks "
                         "the clearance requirement)", repr(methods))
    bt = root.table("bounds")
    bounds: dict[str, tuple[float, float]] = {}
    for k in bt.data:
        if k.endswith("_deg"):
            lo, hi = _pair(bt, k)
            bounds[k[:-4]] = (math.radians(lo), math.radians(hi))
        else:
            bounds[k] = _pair(bt, k)
    it = root.table("index", {})
    it.unknown_keys({"axial_force", "lateral_force", "lateral_moment", "axial_moment",
                     "penalty", "penalty_mode", "kappa_max"})
    w_u = wrench_weights(
        it.number("axial_force", 12.0, positive=True),
        it.number("lateral_force", 5.0, positive=True),
        it.number("lateral_moment", 0.5, positive=True),
        it.number("axial_moment", 0.02, positive=True),
    )
    kt = it.table("kappa_max", {})
    kappa = {k: kt.number(k, positive=True) for k in kt.data}
    pt = root.table("published", {})
    published = {}
    for rname in pt.data:
        t = pt.table(rname)
        vals = {}
        for k in t.data:
            v = t.number(k)
            if k.endswith("_deg"):
                vals[k[:-4]] = math.radians(v)
            elif k == "M_1e4":
                vals["M"] = v * 1e-4
            else:
                vals[k] = v
        published[rname] = vals
    out = Path(root.string("output", f"results/{root.string('name')}"))
    hopping, hopping_robots = (_hopping(root.table("hopping"), tuple(robots))
                               if root.has("hopping") else (HoppingSettings(), {}))
    study = Study(
        path=path,
        name=root.string("name"),
        description=root.string("description", ""),
        patient=_patient_entry(root, path),
        robots=tuple(robots),
        methods=tuple(methods),
        seed=root.integer("seed", 0, minimum=0),
        output=out if out.is_absolute() else project_dir() / out,
        bounds=bounds,
        w_u=w_u,
        penalty=it.number("penalty", PENALTY, positive=True),
        penalty_mode=it.string("penalty_mode", "flat", choices=("flat", "graded")),
        kappa_max=kappa,
        ik=_settings(root.table("ik") if root.has("ik") else None, IKSettings,
                     strings={"damping": ("chan_lawrence", "nakamura", "wampler")}),
        multistart=_settings(root.table("multistart") if root.has("multistart") else None,
                             MultistartSettings, strings={"local_solver": LOCAL_SOLVERS}),
        lifted=_settings(root.table("lifted") if root.has("lifted") else None, LiftedSettings),
        published=published,
        raw=root.data,
        clearance=parse_clearance(root.table("clearance")) if root.has("clearance") else None,
        hopping=hopping,
        hopping_robots=hopping_robots,
        exchange=(_exchange(root.table("exchange")) if root.has("exchange")
                  else ExchangeSettings()),
        exact=_exact(root.table("exact")) if root.has("exact") else ExactSettings(),
        descent=_descent(root.table("descent")) if root.has("descent") else DescentSettings(),
        robot_files=robot_files,
        bases=chain[1:],
        listed_robots=tuple(robots),
        robust=(_robust(root.table("robust"), root.string("patient", "average"), methods)
                if root.has("robust") else None),
    )
    for r in study.robots:
        study.bounds_of(r)  # every variable of every robot must have bounds
    for r in (None, *study.hopping_robots):
        chains = (study.hopping if r is None else study.hopping_for(r)).chains
        if ("hopping" in methods and chains > 1
                and chains * study.lifted.from_starts > study.multistart.starts):
            t = root.table("hopping")
            raise (t if r is None else t.table(r)).error(
                "chains", f"at most multistart.starts / lifted.from_starts = "
                f"{study.multistart.starts} / {study.lifted.from_starts} chains (each chain "
                f"lifts the minima of its own {study.lifted.from_starts} nested starts)",
                chains)
    return study
