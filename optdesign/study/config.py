"""Study settings read from ``studies/*.toml`` (robots, patient, bounds, weights, solvers).

Every size a study file sets (starts, iterations, evaluations, grid sizes, bounds, weights)
has a stated range, :data:`LIMITS`, checked on load: no accepted file runs for days or
exhausts memory unasked. A study whose expected size is large (:func:`expected_solves`
above :data:`NOTICE_SOLVES`) is still accepted; ``optdesign run`` says so before it starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from optdesign.clearance.settings import ClearanceSettings, parse_clearance
from optdesign.config import (
    Table,
    check_limits,
    is_shipped,
    load_toml,
    project_dir,
    resolve_data_file,
)
from optdesign.errors import ConfigError
from optdesign.index import PENALTY, wrench_weights
from optdesign.keyschema import Key, dataclass_keys, declare
from optdesign.optimize.hopping import HoppingSettings
from optdesign.optimize.robust import AGGREGATES
from optdesign.optimize.settings import (
    DESCENT_INTEGERS,
    DESCENT_NUMBERS,
    DescentSettings,
    ExactSettings,
    LiftedSettings,
    RelaxationSettings,
)
from optdesign.patient import load_patient
from optdesign.results_format.output import contained_path, plain_name
from optdesign.robots import read_chain_spec
from optdesign.study import keys as declared
from optdesign.study.budget import PRESETS, apply_budget
from optdesign.study.inherit import study_data
from optdesign.study.seed_count import ADAPTIVE
from optdesign.study.stages import STAGES, check_stage_names

__all__ = ["HoppingSettings", "IKSettings", "LiftedSettings", "MultistartSettings",
           "RobustSettings", "Study", "load_study"]

#: The range of every size and number of a study file (:func:`optdesign.config.check_limits`).
#: The upper ends lie far above the shipped studies' values (64 starts, 400 evaluations, 721
#: grid values) and below what would run for weeks or fill the memory: ~10⁴ starts of ~10⁵
#: evaluations, a grid of 10⁵ values per point. Bounds are in m and rad (``*_deg``: degrees):
#: a placement or a tool beyond 10 m is not a tele-echography cell. Forces, moments and κ̃
#: are positive weights of the index, bounded away from over- and underflow.
LIMITS: dict[str, tuple[float, float]] = {
    "seed": (0, 2**32 - 1),
    "bounds.*_deg": (-720.0, 720.0), "bounds.*": (-10.0, 10.0),
    "index.axial_force": (1e-6, 1e6), "index.lateral_force": (1e-6, 1e6),
    "index.lateral_moment": (1e-6, 1e6), "index.axial_moment": (1e-6, 1e6),
    "index.penalty": (1e-12, 1e12), "index.kappa_max.*": (1.0, 1e8),
    "ik.seeds": (1, 256), "ik.max_iter": (1, 10_000), "ik.seed": (0, 2**32 - 1),
    "ik.tol_pos": (1e-15, 1e-2), "ik.tol_rot": (1e-15, 1e-2),
    "multistart.starts": (1, 10_000), "multistart.max_local_iterations": (1, 100_000),
    "multistart.max_local_evaluations": (1, 100_000),
    "multistart.function_tolerance": (1e-16, 1.0), "multistart.x_tolerance": (1e-12, 1.0),
    "multistart.fd_step": (1e-12, 0.1),
    "lifted.starts": (1, 1_000), "lifted.max_iter": (1, 100_000), "lifted.tol": (1e-14, 1.0),
    "lifted.rounds": (1, 100), "lifted.from_starts": (1, 10_000),
    **{f"hopping{sub}.{k}": (0 if k == "coordinate_moves" else 1, hi) for sub in ("", ".*")
       for k, hi in (("elite", 100), ("per_elite", 1_000), ("generations", 10_000),
                     ("patience", 10_000), ("chains", 1_000),
                     ("coordinate_moves", 1_000))},
    "exact.grid_points": (2, 100_000), "exact.checks": (1, 1_000), "exact.starts": (1, 100),
    "exact.evaluations": (1, 1_000_000), "exact.population": (2, 10_000),
    "exact.restarts": (0, 100), "exact.restart_evaluations": (1, 1_000_000),
    "exact.restart_shrink": (1.0, 1e3), "exact.final_grid_points": (2, 100_000),
    "exact.final_bisections": (0, 200),
    "relaxation.length_step": (1e-4, 1.0), "relaxation.angle_step_deg": (0.01, 90.0),
    "relaxation.max_steps": (0, 100), "relaxation.bounds_tried": (1, 100),
    "relaxation.evaluations": (1, 1_000_000), "relaxation.optimise_evaluations": (1, 1_000_000),
    "descent.elites": (0, 100), "descent.grid_points": (2, 100_000),
    "descent.bisections": (0, 200), "descent.rounds": (0, 1_000),
    "descent.cma_evaluations": (0, 1_000_000), "descent.cma_popsize": (2, 10_000),
    "descent.swap_solves": (0, 100_000), "descent.swap_per_point": (1, 1_000),
    "descent.kick_passes": (0, 1_000), "descent.settle_solves": (0, 100_000),
    "robust.polish_iterations": (1, 10_000),
    "clearance.nlp_max_wall_time": (1e-3, 3_600.0),
}

#: A study expected to need more NLP solves than this (:func:`expected_solves`) is announced
#: by ``optdesign run`` before it starts (the default study needs ~3·10³: hours on 2 cores).
NOTICE_SOLVES = 20_000

#: Keys of ``[hopping]`` and its ``[hopping.<robot>]`` sub-tables that a results folder's
#: copy of its study may hold and that select no setting: :func:`load_study` with
#: ``recorded=True`` drops them; in a study file they are unknown keys.
RECORDED_ONLY_HOPPING_KEYS = ("polish_steps", "polish_generations", "polish_patience")

#: The names of the search stages a study may list in ``methods`` (the registry's).
METHODS = tuple(STAGES)
LOCAL_SOLVERS = ("L-BFGS-B", "Powell", "Nelder-Mead")
PLACEMENT = ("x_s", "y_s", "z_s")
_ANGLES = ("beta",)


@dataclass(frozen=True)
class IKSettings:
    """Inner IK settings (paper 001 §3.6)."""

    seeds: int | str = 6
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
    """Robust design over patient variants (the study's ``[robust]`` table).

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


#: The declared keys of the dataclass-held tables (optdesign.keyschema); the loaders below
#: check each table against its declaration.
IK_KEYS = declare("study", "ik", dataclass_keys(IKSettings, types={
    "seeds": 'integer or "adaptive"'}, meanings={
    "seeds": 'IK seeds per target point: a count (the paper: 6), or "adaptive" '
             "(optdesign.study.seed_count: doubled while the success rate rises).",
    "seed": "Scrambling seed of the Halton sequence of the seeds.",
    "tol_pos": "Position tolerance of a converged IK run [m].",
    "tol_rot": "Rotation tolerance of a converged IK run [rad].",
    "max_iter": "Iteration limit of one IK run.",
    "damping": 'Damped least squares: "chan_lawrence", "nakamura" or "wampler".'}),
    "Inner IK settings (paper 001 §3.6).")
MULTISTART_KEYS = declare("study", "multistart", dataclass_keys(MultistartSettings, meanings={
    "starts": "Uniform start points within the bounds, per robot.",
    "local_solver": 'Local solver: "L-BFGS-B", "Powell" or "Nelder-Mead".',
    "max_local_iterations": "Iteration limit of one local solve.",
    "max_local_evaluations": "Objective evaluations of one local solve.",
    "function_tolerance": "Minima within this relative M are one minimum.",
    "x_tolerance": "Minima within this scaled distance are one minimum.",
    "fd_step": "Finite-difference step of the local solver [m, rad]."}),
    "Outer MultiStart settings (paper 001 §4).")
LIFTED_KEYS = declare("study", "lifted", dataclass_keys(LiftedSettings),
                      "The lifted NLP over design and joints (CasADi + IPOPT).")
HOPPING_KEYS = declare("study", "hopping", (
    *dataclass_keys(HoppingSettings),
    Key("<robot>", "table", "A robot's own settings (see [hopping.<robot>]).", default={})),
    "Basin hopping from the lifted optima.")
EXACT_KEYS = declare("study", "exact", dataclass_keys(ExactSettings),
                     "The exact-judge search (collision-free requirement).")
RELAXATION_KEYS = declare("study", "relaxation", dataclass_keys(
    RelaxationSettings, types={"sigmas": "list of numbers"}),
    "The relaxation of the design box for a robot with no buildable design.")
DESCENT_KEYS = declare("study", "descent", dataclass_keys(DescentSettings),
                       "The closed-form descent after the hopping.")
ROBUST_KEYS = declare("study", "robust", dataclass_keys(RobustSettings),
                      "Robust design over patient variants.")
_DECLARED = {IKSettings: IK_KEYS, MultistartSettings: MULTISTART_KEYS,
             LiftedSettings: LIFTED_KEYS}


@dataclass(frozen=True)
class Study:
    """A validated study configuration.

    Attributes:
        bounds: Named design bounds ``(lower, upper)`` in [m] and [rad].
        w_u: (6,) probe-frame wrench weights (paper 001 §3.1).
        kappa_max: Per-robot overrides of κ̃.
        published: Table 2 values per robot (design in SI units, ``M``, ``epsilon``).
        clearance: The minimum-clearance requirement (``[clearance]``), or None.
        hopping: Basin-hopping settings (``[hopping]``, method ``hopping``).
        hopping_robots: Per robot with a ``[hopping.<robot>]`` sub-table, its own settings
            (the sub-table's keys over ``[hopping]``'s); use :meth:`hopping_for`.
        exact: Exact-judge search settings (``[exact]``, method ``exact``).
        relaxation: The relaxation of the design box for a robot whose best design fails a
            target (``[relaxation]``; :mod:`optdesign.study.relaxation`).
        descent: Closed-form descent after the hopping (``[descent]``).
        bases: The study files this one inherits from (``base = ...``), nearest first;
            empty for a study written out in full (:mod:`optdesign.study.inherit`).
        robot_files: The robot file of each of ``robots``: ``robots/<name>.toml`` beside the
            study file when there is one (a sweep cell's overridden robot), else the current
            folder's, else the shipped one (:func:`optdesign.config.resolve_data_file`); an
            entry given as a path is that file. The records keep the robot's name.
        listed_robots: The names of every robot of the study *file*, in its order (the
            robot's place there derives its seeds; ``robots`` may be a subset).
        robust: Robust design over patient variants (``[robust]``), or None.
        budget: The search budget preset applied (``[budget] preset`` or
            ``optdesign run --budget``; :mod:`optdesign.study.budget`).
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
    exact: ExactSettings = field(default_factory=ExactSettings)
    relaxation: RelaxationSettings = field(default_factory=RelaxationSettings)
    descent: DescentSettings = field(default_factory=DescentSettings)
    robot_files: Mapping[str, Path] = field(default_factory=dict)
    bases: tuple[Path, ...] = ()
    listed_robots: tuple[str, ...] = ()

    def hopping_for(self, robot_name: str) -> HoppingSettings:
        """The basin-hopping settings of one robot: its sub-table's, else ``[hopping]``'s."""
        return self.hopping_robots.get(robot_name, self.hopping)

    def table_for(self, name: str, robot_name: str):
        """The settings of the study attribute ``name`` for one robot.

        ``hopping``: :meth:`hopping_for` (its sub-table's, else ``[hopping]``'s); any other
        name (``multistart``, ``lifted``, ``descent``, ``exact``, …): the study's, the same
        for every robot.

        Raises:
            AttributeError: The study has no attribute ``name``.
        """
        if name == "hopping":
            return self.hopping_for(robot_name)
        return getattr(self, name)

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

    def local_patient(self) -> Path | None:
        """The study's patient file when it is not shipped data (a project's, a sweep cell's).

        It travels with the study's results (``<out>/patient/<file name>``); None for one
        of the shipped patients, which the results name instead. The file is the one the
        patient loader reads for :attr:`patient`.

        Raises:
            ConfigError: The patient names no file (naming it and what was expected).
        """
        f = resolve_data_file(self.patient, "patient")
        return None if is_shipped(f) else Path(f)
    robust: RobustSettings | None = None
    budget: str = "default"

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
        name, description, robot list, output folder, published values, raw text and budget
        name (the settings a preset changes are in the key), which the worker objects
        (evaluators, solvers, judges) do not read. The robot's seeds enter through the items
        (the start points), not through the study.

        The files the study reads enter by their contents, not their paths
        (:func:`input_files_key`): each robot file and the URDF it names, the patient file
        and the ``[robust]`` patients' files; so the same path holding other values (a
        sweep cell's patient or robot written again after a ``[fixed]`` change) never
        reuses a checkpoint, and a moved folder still does.
        """
        skip = ("path", "name", "description", "robots", "output", "published", "raw",
                "robot_files", "patient", "robust", "bases", "budget")
        key = {f: getattr(self, f) for f in self.__dataclass_fields__ if f not in skip}
        key.update(input_files_key(self))
        return key

    def with_overrides(self, **kw) -> Study:
        """A copy with some fields replaced (e.g. ``seed``, ``output``)."""
        return replace(self, **kw)


def _file_bytes(path: str | Path) -> str:
    """SHA-256 of a file's bytes (``"unreadable"`` when it cannot be read)."""
    import hashlib

    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return "unreadable"


def _patient_key(name: str) -> dict:
    """The contents of a patient file named in a study (its name when it does not resolve)."""
    try:
        return {"patient_file": _file_bytes(resolve_data_file(name, "patient"))}
    except (ConfigError, OSError, ValueError):
        return {"patient_name": name}


def input_files_key(study: Study) -> dict:
    """The contents of every file a study reads besides its own: robots, URDFs, patients.

    Returns:
        ``{"robot_files": {name: {"toml": sha, "urdf": sha}}, "patient": {...}, "robust":
        {"settings": …, "patients": [...]}}``: SHA-256 digests of the files' bytes, so that
        equal contents give equal keys wherever the files lie.
    """
    robots = {}
    for n, f in sorted(study.robot_files.items()):
        entry = {"toml": _file_bytes(f)}
        try:
            urdf = read_chain_spec(f).urdf
        except ConfigError:
            urdf = None
        if urdf is not None:
            entry["urdf"] = _file_bytes(urdf.path)
        robots[n] = entry
    robust = None
    if study.robust is not None:
        robust = {"settings": replace(study.robust, patients=()),
                  "patients": [_patient_key(p) for p in study.robust.patients]}
    return {"robot_files": robots, "patient": _patient_key(study.patient), "robust": robust}


def expected_solves(study: Study) -> int:
    """An upper estimate of the NLP solves (and exact judgements) a study runs.

    Per robot: the nested MultiStart's local solves (``multistart.starts``); with
    ``lifted``, ``lifted.starts × lifted.rounds`` IPOPT solves; with ``hopping``, per chain
    ``elite × per_elite`` solves per generation; with
    ``exact``, its evaluations and those of its restarts; with ``[robust]``, the starts once
    per patient. Compared with :data:`NOTICE_SOLVES` by ``optdesign run``.
    """
    total = 0
    for r in study.robots:
        n = study.multistart.starts
        if "lifted" in study.methods:
            n += study.lifted.starts * study.lifted.rounds
        if "hopping" in study.methods:
            h = study.hopping_for(r)
            n += h.chains * h.elite * h.per_elite * h.generations
        if "exact" in study.methods:
            e = study.exact
            n += e.starts * e.evaluations + e.restarts * e.restart_evaluations
        if study.robust is not None:
            n *= len(study.robust.patients)
        total += n
    return total


def _pair(t: Table, key: str) -> tuple[float, float]:
    lo, hi = t.vector(key, 2)
    if not lo < hi:
        raise t.error(key, "[lower, upper] with lower < upper", [lo, hi])
    return lo, hi


def _settings(t: Table | None, cls, ints=(), strings=None):
    if t is None:
        return cls()
    t.unknown_keys(_DECLARED[cls].names)
    kw = {}
    for k in t.data:
        default = getattr(cls(), k)
        if isinstance(default, str):
            kw[k] = t.string(k, choices=(strings or {}).get(k))
        elif cls is IKSettings and k == "seeds" and isinstance(t.raw(k), str):
            if t.raw(k) != ADAPTIVE:  # the count chosen per robot (optdesign.study.seed_count)
                raise t.error(k, f"an integer >= 1 or \"{ADAPTIVE}\"", repr(t.raw(k)))
            kw[k] = ADAPTIVE
        elif isinstance(default, int):
            kw[k] = t.integer(k, minimum=1 if k not in ("seed",) else 0)
        else:
            kw[k] = t.number(k, positive=True)
    return cls(**kw)


def _relaxation(t: Table) -> RelaxationSettings:
    """The ``[relaxation]`` table (:class:`~optdesign.optimize.settings.RelaxationSettings`)."""
    d = RelaxationSettings()
    t.unknown_keys(RELAXATION_KEYS.names)
    kw = {k: t.integer(k, getattr(d, k), minimum=low)
          for k, low in (("max_steps", 0), ("bounds_tried", 1), ("evaluations", 1),
                         ("optimise_evaluations", 1), ("seeds", 1))}
    for k in ("length_step", "angle_step_deg"):
        kw[k] = t.number(k, getattr(d, k), positive=True)
    for k in ("optimise_sigma",):
        kw[k] = t.number(k, getattr(d, k), positive=True)
        if kw[k] > 1.0:
            raise t.error(k, "a fraction of each variable's range in (0, 1]", kw[k])
    sigmas = t.raw("sigmas", list(d.sigmas))
    if (not isinstance(sigmas, list) or not sigmas
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v <= 1
                       for v in sigmas)):
        raise t.error("sigmas", "a non-empty list of fractions of each range in (0, 1]",
                      sigmas)
    return RelaxationSettings(sigmas=tuple(float(v) for v in sigmas), **kw)


def _exact(t: Table) -> ExactSettings:
    """The ``[exact]`` table (:class:`~optdesign.optimize.settings.ExactSettings`)."""
    d = ExactSettings()
    t.unknown_keys(EXACT_KEYS.names)
    kw = {k: t.integer(k, getattr(d, k), minimum=low)
          for k, low in (("grid_points", 2), ("checks", 1), ("starts", 1), ("evaluations", 1),
                         ("population", 2), ("restarts", 0), ("restart_evaluations", 1),
                         ("final_grid_points", 2), ("final_bisections", 0))}
    sigma = t.number("sigma", d.sigma, positive=True)
    if sigma > 1.0:
        raise t.error("sigma", "a fraction of each variable's range in (0, 1]", sigma)
    shrink = t.number("restart_shrink", d.restart_shrink, positive=True)
    if shrink < 1.0:
        raise t.error("restart_shrink", "a number ≥ 1", shrink)
    return ExactSettings(sigma=sigma, restart_shrink=shrink, **kw)


def _without_recorded_only_keys(data: dict) -> dict:
    """``data`` without the recorded-only keys of its ``[hopping]`` table and sub-tables.

    The keys are those of :data:`RECORDED_ONLY_HOPPING_KEYS`; the other tables stay as they are.
    """
    hop = data.get("hopping")
    if not isinstance(hop, dict):
        return data

    def keep(table: dict) -> dict:
        return {k: (keep(v) if isinstance(v, dict) else v) for k, v in table.items()
                if k not in RECORDED_ONLY_HOPPING_KEYS}

    return {**data, "hopping": keep(hop)}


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
    t.unknown_keys(HOPPING_KEYS.names)
    kw = {k: t.integer(k, getattr(d, k), minimum=1)
          for k in ("elite", "per_elite", "generations", "patience", "chains")}
    kw["coordinate_moves"] = t.integer("coordinate_moves", d.coordinate_moves, minimum=0)
    kw.update({k: t.number(k, getattr(d, k), positive=True)
               for k in ("x_tolerance", "elite_distance", "abandon", "rtol")})
    steps = t.raw("steps", list(d.steps))
    if (not isinstance(steps, list) or not steps
            or not all(isinstance(v, (int, float)) and 0 < v <= 1 for v in steps)):
        raise t.error("steps", "a non-empty list of fractions in (0, 1]", repr(steps))
    if kw["coordinate_moves"] > kw["per_elite"]:
        raise t.error("coordinate_moves", f"an integer in [0, per_elite = {kw['per_elite']}]",
                      kw["coordinate_moves"])
    if kw["abandon"] <= 1.0:
        raise t.error("abandon", "a number > 1 (a factor on the best M)", kw["abandon"])
    return HoppingSettings(steps=tuple(float(v) for v in steps), **kw)


def _descent(t: Table) -> DescentSettings:
    """The ``[descent]`` table (:class:`~optdesign.optimize.settings.DescentSettings`)."""
    d = DescentSettings()
    t.unknown_keys(DESCENT_KEYS.names)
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
    t.unknown_keys(ROBUST_KEYS.names)
    d = RobustSettings(patients=())
    patients = t.raw("patients")
    if (not isinstance(patients, list) or not patients
            or not all(isinstance(p, str) for p in patients)):
        raise t.error("patients", "a non-empty list of patient names or files", repr(patients))
    resolved = []
    for p in patients:
        contained_path(p, t.path, t.key("patients"), "patient name or file")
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


def _robot_variants(root: Table, path: Path, robot_files: dict, own: dict
                    ) -> dict[str, Path]:
    """``[robot.<name>]``: each named robot's file with the table's entries laid over it.

    Every entry must exist in the robot's file, and the changed file must pass the robot
    loader; it is written once (:func:`optdesign.robots.variants.robot_variant`). A table
    inherited from a base study for a robot this study does not run is left out (``own``,
    the file's own keys, tells which are the file's).

    Raises:
        ConfigError: A robot the study does not run named in the file itself, an entry its
            file lacks, or a value the robot loader refuses (naming ``robot.<name>.<key>``).
    """
    from optdesign.robots.variants import flatten, has_entry, robot_variant

    table = root.raw("robot", {})
    if not isinstance(table, dict):
        raise root.error("robot", "a table of robot names ([robot.<name>])", repr(table))
    out = {}
    own_names = own.get("robot", {}) if isinstance(own.get("robot"), dict) else {}
    for name, entries in table.items():
        if name not in robot_files:
            if name not in own_names:
                continue  # the base's robot, not run here
            raise root.error(f"robot.{name}", f"a robot of the study {list(robot_files)}",
                             repr(name))
        if not isinstance(entries, dict) or not entries:
            raise root.error(f"robot.{name}", "a table of the robot file's entries to change",
                             repr(entries))
        values = flatten(entries)
        data = load_toml(robot_files[name])
        for parts in values:
            if not has_entry(data, parts):
                raise root.error(f"robot.{name}.{'.'.join(parts)}",
                                 f"an entry of {Path(robot_files[name]).name}", "no such entry")
        file = robot_variant(Path(robot_files[name]), values, name)
        try:
            read_chain_spec(file)
        except ConfigError as exc:
            raise root.error(f"robot.{name}.{exc.key.replace('<root>', '')}", exc.expected,
                             exc.found) from None
        out[name] = file
    return out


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


def load_study(name_or_path: str | Path, budget: str | None = None,
               recorded: bool = False) -> Study:
    """Read and validate a study file (``studies/<name>.toml`` or a path).

    A study name is looked up in the current folder's ``studies/``, then in the shipped
    ones. A robot of ``robots`` is a name (looked up in ``robots/`` beside the study file,
    then the current folder's ``robots/``, then the shipped ones) or a path to a robot file
    (relative to the study file's folder, else to the current folder); a robot given by
    path is known by the ``name`` in its file. The results go to ``output``, a path relative
    to the *current* folder (default ``results/<name>``), never inside the package.

    Args:
        name_or_path: A study name in ``studies/`` or a path to a TOML file.
        budget: The search budget preset (:data:`optdesign.study.budget.PRESETS`); None:
            the file's ``[budget] preset``, else ``"default"`` (the file's own settings).
        recorded: The file is a results folder's ``study.toml`` (the study as it ran): the
            keys of :data:`RECORDED_ONLY_HOPPING_KEYS` are dropped before validation.

    Raises:
        ConfigError: Naming the file, the key, what was expected and what was found.
    """
    path = resolve_data_file(name_or_path, "studies")
    data, chain = study_data(path)
    if recorded:
        data = _without_recorded_only_keys(data)
    root = Table(data, path)
    check_limits(path, root.data, LIMITS)
    root.unknown_keys(declared.TOP.names)
    robots = root.raw("robots")
    if not isinstance(robots, list) or not robots or not all(isinstance(r, str) for r in robots):
        raise root.error("robots", "a non-empty list of robot names", repr(robots))
    robot_files = {}
    for r in robots:  # a robot's name becomes its record's and checkpoints' file names
        if _is_name(r):  # a robot file given by path is only read: its name is checked below
            plain_name(r, path, "robots", "robot name")
        try:
            file = resolve_data_file(r, "robots", near=path.parent)
            spec = read_chain_spec(file)
        except ConfigError as exc:
            raise root.error("robots", f"robot names or files ({exc})", repr(r)) from None
        name = r if _is_name(r) else plain_name(spec.name, file, "name", "robot name")
        if name in robot_files:
            raise root.error("robots", "distinct robots (each known by its name)",
                             f"{name!r} twice")
        robot_files[name] = file
    robots = list(robot_files)
    robot_files.update(_robot_variants(root, path, robot_files, load_toml(path)))
    if isinstance(data.get("robot"), dict):  # a base's tables for robots not run here go
        kept = {n: t for n, t in data["robot"].items() if n in robot_files}
        if kept:
            data["robot"] = kept
        else:
            data.pop("robot")
    # the search stages, by name from the registry (optdesign.study.stages)
    methods = list(check_stage_names(root.raw("methods", ["nested"]), path, root.data))
    bt = root.table("bounds")
    bounds: dict[str, tuple[float, float]] = {}
    for k in bt.data:
        if k.endswith("_deg"):
            lo, hi = _pair(bt, k)
            bounds[k[:-4]] = (math.radians(lo), math.radians(hi))
        else:
            bounds[k] = _pair(bt, k)
    it = root.table("index", {})
    it.unknown_keys(declared.INDEX.names)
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
    name = plain_name(root.string("name"), path, "name", "study name")
    out = Path(contained_path(root.string("output", f"results/{name}"), path, "output",
                              "results folder"))
    contained_path(root.string("patient", "average"), path, "patient", "patient name or file")
    hopping, hopping_robots = (_hopping(root.table("hopping"), tuple(robots))
                               if root.has("hopping") else (HoppingSettings(), {}))
    study = Study(
        path=path,
        name=name,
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
        exact=_exact(root.table("exact")) if root.has("exact") else ExactSettings(),
        relaxation=(_relaxation(root.table("relaxation")) if root.has("relaxation")
                    else RelaxationSettings()),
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
    if root.has("budget"):
        bt = root.table("budget")
        bt.unknown_keys(declared.BUDGET.names)
        preset = bt.string("preset", "default", choices=PRESETS)
    else:
        preset = "default"
    return apply_budget(study, budget if budget is not None else preset)
