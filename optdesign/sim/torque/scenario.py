"""Torque scenarios (``family = "torque"`` in ``studies/sim/*.toml``), validated on load.

A scenario names the design it simulates (``record``: a study's design record; a record of
the Panda is put on the axis at q₀ = 0 with ``robot = "panda_axis"``, a record of another
robot is simulated as it is, ``robot`` naming it), the plant and skin settings, the
controller's gains (paper 000's as defaults), the reference of its ``kind`` (a table of
that name) and a list of ``[[cases]]`` that vary the controller (the first case is the
scenario's main run). Keys and their meaning are in the shipped files; the shared keys are
:mod:`optdesign.sim.scenario`'s, and :func:`read_scenario` raises
:class:`~optdesign.errors.ConfigError` naming the file, the key, what was expected and what
was found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optdesign.config import REPO_ROOT, Table, check_limits
from optdesign.sim.scenario import Case, Scenario, case_keys, read_cases
from optdesign.sim.torque.controller import AXIS_MODES, FORCE_LAWS, JLA_MODES, MODES
from optdesign.sim.torque.kernels import SINGULAR_DAMPING, SINGULAR_SIGMA
from optdesign.sim.torque.plant import INTEGRATORS
from optdesign.sim.torque.skin import SkinModel

#: The range of every duration, rate and size of a scenario file [s, -]. The shipped
#: scenarios simulate 16–65 s at 1 ms; an hour at 10 μs (:data:`MAX_STEPS`) is the most a
#: file may ask for, so that no accepted scenario fills the memory with its trajectory or
#: runs for days. Leg and press times lie within the duration (checked on load).
LIMITS = {"duration_s": (1e-3, 3_600.0), "plant.timestep": (1e-5, 0.01),
          "plant.record_every": (1, 1_000_000), "*.t_start": (0.0, 3_600.0),
          "*.move_time": (1e-3, 3_600.0), "*.press_time": (1e-3, 3_600.0),
          "*.settle_time": (1e-3, 3_600.0), "examination.joint_speed": (1e-2, 100.0),
          "*.length": (1e-6, 10.0), "*.force": (1e-6, 1e4),
          "force.release_time": (1e-6, 3_600.0)}
#: The most simulated steps (duration / timestep) of one case of a scenario.
MAX_STEPS = 20_000_000
#: More steps than this (all cases together) and ``optdesign simulate`` says so first.
NOTICE_STEPS = 2_000_000
DAMPINGS = ("velocity", "velocity_error")


@dataclass(frozen=True, kw_only=True)
class TorqueCase(Case):
    """One run of a torque scenario: overrides of the controller."""

    mode: str
    jla: str | None = None          # none / classical / adaptive (decoupled mode only)
    K_jla: tuple[float, ...] | None = None
    x_lim: float | None = None
    damping: str | None = None
    jla_scale: float = 1.0          # factor on the applied JLA torque (a sensitivity study)


@dataclass(frozen=True, kw_only=True)
class TorqueScenario(Scenario):
    """A validated torque scenario (module docstring); ``record`` is the Panda's record."""

    timestep: float
    integrator: str
    skin: SkinModel
    K_p: np.ndarray
    K_d: np.ndarray
    K_p_null: np.ndarray
    K_d_null: np.ndarray
    damping: str
    axis: dict
    force: dict
    jla: dict
    reference: dict
    reflex_margin: float | None = None
    record_every: int = 1
    link_contacts: bool = False
    singular: tuple[float, float] = (SINGULAR_SIGMA, SINGULAR_DAMPING)  # projector's (ε, λ_max)


def _positive_vector(t: Table, key: str, n: int | None) -> np.ndarray:
    v = t.vector(key, n)
    if min(v) < 0:
        raise t.error(key, f"{n or 'a list of'} non-negative numbers", v)
    return np.array(v)


def _reference(root: Table, kind: str) -> dict:
    t = root.table(kind)
    if kind == "line":
        t.unknown_keys({"start", "probe_axis", "lateral_axis", "direction", "length",
                        "t_start", "move_time", "ready"})
        out = {k: np.array(t.vector(k, 3)) for k in ("start", "probe_axis", "lateral_axis",
                                                       "direction")}
        for k in ("probe_axis", "lateral_axis", "direction"):
            if np.linalg.norm(out[k]) < 1e-9:
                raise t.error(k, "a non-zero vector", out[k].tolist())
        if abs(out["probe_axis"] @ out["lateral_axis"]) > 1e-6 * np.linalg.norm(
                out["probe_axis"]) * np.linalg.norm(out["lateral_axis"]):
            raise t.error("lateral_axis", "a vector orthogonal to probe_axis",
                          out["lateral_axis"].tolist())
        out["length"] = t.number("length", positive=True)
        out["ready"] = np.array(t.vector("ready", 7))
    elif kind == "self_rotation":
        t.unknown_keys({"window", "beyond_limit_deg", "force", "press_time", "t_start",
                        "move_time"})
        out = {"window": t.string("window"), "beyond_limit": math.radians(
            t.number("beyond_limit_deg", positive=True)), "force": t.number("force", positive=True),
            "press_time": t.number("press_time", positive=True)}
    else:
        t.unknown_keys({"windows", "force", "press_time", "joint_speed", "settle_time",
                        "require_buildable", "reach_time", "band", "rms_max",
                        "torque_fraction_max", "corner_time"})
        w = t.raw("windows")
        if not isinstance(w, list) or len(w) < 2 or not all(isinstance(x, str) for x in w):
            raise t.error("windows", "a list of at least two target names", repr(w))
        out = {"windows": tuple(w), "force": t.number("force", positive=True),
               "press_time": t.number("press_time", positive=True),
               "joint_speed": t.number("joint_speed", positive=True),
               "settle_time": t.number("settle_time", 1.0, positive=True),
               "require_buildable": t.boolean("require_buildable", True),
               "reach_time": t.number("reach_time", 1.0, positive=True),
               "band": t.number("band", 1.0, positive=True),
               "rms_max": t.number("rms_max", 0.5, positive=True),
               "torque_fraction_max": t.number("torque_fraction_max", 0.8, positive=True),
               "corner_time": t.number("corner_time", 0.0)}
        if out["corner_time"] < 0:
            raise t.error("corner_time", "a non-negative number [s]", out["corner_time"])
        return out
    out["t_start"] = t.number("t_start", positive=True)
    out["move_time"] = t.number("move_time", positive=True)
    return out


def _case(t: Table, default_mode: str) -> TorqueCase:
    t.unknown_keys(case_keys("mode", "jla", "K_jla", "x_lim", "damping", "jla_scale"))
    mode = t.string("mode", default_mode, choices=MODES)
    jla = t.string("jla", None, choices=JLA_MODES) if t.has("jla") else None
    if jla is not None and mode != "decoupled":
        raise t.error("jla", "joint-limit avoidance only in mode = \"decoupled\"", jla)
    K = None
    if jla == "classical":
        K = tuple(_positive_vector(t, "K_jla", 7))
    elif t.has("K_jla"):
        raise t.error("K_jla", "K_jla only with jla = \"classical\"", t.raw("K_jla"))
    x_lim = t.number("x_lim", positive=True) if t.has("x_lim") else None
    damping = t.string("damping", choices=DAMPINGS) if t.has("damping") else None
    scale = t.number("jla_scale", 1.0, positive=True)
    if scale != 1.0 and jla is None:
        raise t.error("jla_scale", "jla_scale only with a jla mode", scale)
    return TorqueCase(name=t.string("name"), mode=mode, jla=jla, K_jla=K, x_lim=x_lim,
                      damping=damping, note=t.string("note", ""), jla_scale=scale)


def read_scenario(root: Table, shared: dict) -> TorqueScenario:
    """The torque settings of a scenario file whose shared fields are read.

    Args:
        root: The file's root table (its top-level keys already checked).
        shared: The shared fields (:func:`optdesign.sim.scenario.load_scenario`).

    Raises:
        ConfigError: Naming the file, the key, what was expected and what was found.
    """
    check_limits(root.path, root.data, LIMITS)
    kind = shared["kind"]
    record = Path(root.string("record"))
    if not record.is_absolute():
        record = REPO_ROOT / record
    if not record.exists():
        raise root.error("record", "a study's design record (e.g. results/<study>/panda.json)",
                         f"{record} (no such file)")
    pt = root.table("plant", {})
    pt.unknown_keys({"timestep", "integrator", "limit_reflex_deg", "record_every",
                     "link_contacts"})
    record_every = pt.integer("record_every", 1, minimum=1)
    reflex = (math.radians(pt.number("limit_reflex_deg", positive=True))
              if pt.has("limit_reflex_deg") else None)
    timestep = pt.number("timestep", 1e-3, positive=True)
    if timestep > 0.01:
        raise pt.error("timestep", "a step of at most 0.01 s", timestep)
    st = root.table("skin", {})
    st.unknown_keys({"stiffness", "damping", "friction", "slip_velocity", "face_radius"})
    d = SkinModel()
    skin = SkinModel(*(st.number(k, getattr(d, k), positive=(k != "friction"))
                       for k in ("stiffness", "damping", "friction", "slip_velocity",
                                 "face_radius")))
    if skin.friction < 0:
        raise st.error("friction", "a non-negative number", skin.friction)
    ct = root.table("controller")
    ct.unknown_keys({"mode", "K_p", "K_d_factor", "K_p_null", "K_d_null_factor", "damping",
                     "singular_sigma", "singular_damping"})
    K_p = _positive_vector(ct, "K_p", 6)
    K_d = ct.number("K_d_factor", positive=True) * np.sqrt(K_p)
    K_p_null = _positive_vector(ct, "K_p_null", None)  # one per joint: checked at the set-up
    K_d_null_factor = _positive_vector(ct, "K_d_null_factor", None)
    if len(K_d_null_factor) != len(K_p_null):
        raise ct.error("K_d_null_factor", f"{len(K_p_null)} numbers (as K_p_null)",
                       K_d_null_factor.tolist())
    K_d_null = K_d_null_factor * np.sqrt(K_p_null)
    singular = (ct.number("singular_sigma", SINGULAR_SIGMA, positive=True),
                ct.number("singular_damping", SINGULAR_DAMPING, positive=True))
    mode = ct.string("mode", choices=MODES)
    at = root.table("axis", {})
    at.unknown_keys({"mode", "x_lim", "K_v", "K_pos"})
    axis = {"mode": at.string("mode", "speed", choices=AXIS_MODES),
            "x_lim": at.number("x_lim", 0.45, positive=True),
            "K_v": at.number("K_v", 2000.0, positive=True),
            "K_pos": at.number("K_pos", 5.0, positive=True)}
    ft = root.table("force", {})
    ft.unknown_keys({"k_f", "release_time", "max_depth", "law", "k_p", "k_i", "D_f",
                     "ramp_time", "touch_force", "approach_speed", "integral_limit",
                     "feedforward_stiffness"})
    force = {k: ft.number(k, v, positive=True) for k, v in
             (("k_f", 0.01), ("release_time", 0.3), ("max_depth", 0.08),
              ("ramp_time", 0.5), ("touch_force", 1.0), ("approach_speed", 0.02),
              ("integral_limit", 6.0))}
    for k, field in (("k_p", "k_p"), ("k_i", "k_i"), ("D_f", "damping"),
                     ("feedforward_stiffness", "feedforward_stiffness")):
        force[field] = ft.number(k, 0.0)
        if force[field] < 0:
            raise ft.error(k, "a non-negative number", force[field])
    force["law"] = ft.string("law", "setpoint", choices=FORCE_LAWS)
    if force["law"] == "explicit" and (ct.string("mode", choices=MODES) != "redundant"
                                       or pt.has("limit_reflex_deg")):
        raise ft.error("law", 'the explicit law with controller.mode = "redundant" and no '
                       "plant.limit_reflex_deg (it runs in the compiled loop)", "explicit")
    jt = root.table("jla", {})
    jt.unknown_keys({"D", "units", "margin_deg", "k_max"})
    jla = {"D": jt.number("D", 2.0, positive=True),
           "units": jt.string("units", "sqrt", choices=("sqrt", "linear")),
           "margin": math.radians(jt.number("margin_deg", 30.0, positive=True)),
           "k_max": jt.number("k_max", 20.0, positive=True)}
    cases = read_cases(root, lambda t: _case(t, mode), (TorqueCase(name="main", mode=mode),))
    duration = shared["duration"]
    if duration / timestep > MAX_STEPS:
        raise root.error("duration_s", f"at most {MAX_STEPS:,} steps of plant.timestep = "
                         f"{timestep:g} s (duration_s / timestep)", duration)
    reference = _reference(root, kind)
    for key in ("t_start",):
        if key in reference and reference[key] + reference["move_time"] > duration:
            raise root.error(f"{kind}.move_time",
                             f"t_start + move_time within duration_s = {duration} s",
                             reference[key] + reference["move_time"])
    return TorqueScenario(
        **shared, robot=root.string("robot", "panda_axis"), record=record, cases=cases,
        timestep=timestep, integrator=pt.string("integrator", "implicitfast",
                                                choices=INTEGRATORS),
        skin=skin, K_p=K_p, K_d=K_d, K_p_null=K_p_null, K_d_null=K_d_null,
        damping=ct.string("damping", "velocity", choices=DAMPINGS), axis=axis, force=force,
        jla=jla, reference=reference, reflex_margin=reflex, record_every=record_every,
        link_contacts=pt.boolean("link_contacts", False), singular=singular)
