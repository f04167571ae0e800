"""Admittance scenarios (``family = "admittance"`` in ``studies/sim/*.toml``), validated on load.

A scenario has, besides the shared keys of :mod:`optdesign.sim.scenario`, a ``kind``
(``"admittance"`` for the experiments of thesis §5.9 and the tele-echography fixtures,
``"singularity"`` for §6.5), the robot (``[robot]``: a chain of
``robots/`` or a study's design record, the TCP, the start, the joint velocity limits and the
inner-loop lag), the fixture (``[fixture]``), the admittance law (``[law]``), the inversion
(``[inversion]``), the operator (``[operator]``), the thesis' table to compare with
(``[paper]``) and ``[[cases]]`` that override the compensation, the inversion or k_d. Every
key is checked; an error names the file, the key, what was expected and what was found
(:class:`~optdesign.errors.ConfigError`).

Poses in a scenario are given in the *scenario frame*; ``frame_yaw_deg`` is the rotation
about z from it to the robot base frame (``v_base = R_z(yaw) v_scenario``). The thesis'
experiments (§5.9, §6.5) use a frame whose x axis is the y axis of its own kinematics
(eqs. 6.4, 6.8: at θ1 = 0 the arm reaches along +y), e.g. its target p_TAR = (621, 0, 548) mm
is the pose of θ = (0, 15, 100, 0, −25, 0)° at (0, 621, 549) mm; so its scenarios set
``frame_yaw_deg = 90``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from optdesign.config import REPO_ROOT, Table, check_limits
from optdesign.errors import InputError
from optdesign.sim.admittance import fixtures as fx
from optdesign.sim.admittance.admittance import COMPENSATIONS
from optdesign.sim.admittance.inversion import INVERSIONS
from optdesign.sim.admittance.simulate import Inversion, Law, Operator
from optdesign.sim.scenario import Case, Scenario, case_keys, read_cases

CLASSES = ("target", "axis", "rotation", "plane", "two_axes", "cylinder", "cone", "tilt_cone",
           "trajectory")
CURVES = ("sinus", "circle", "knots")
TCPS = ("flange", "probe", "offset")
TABLES = ("5.1", "5.2", "5.3", "5.9.1", "6.1", "6.2", "6.5.2", "echo_spin", "echo_cone")

#: The range of every duration, rate and size of a cooperative scenario file. The shipped
#: scenarios run 30–60 s at 200 Hz; at most an hour at 10 kHz (:data:`MAX_STEPS`), so that
#: no accepted file fills the memory with its trajectory or runs for days. The fixture's
#: counts (``segments``, ``periods``) and lengths [mm] are bounded for the same reason.
LIMITS = {"duration_s": (1e-3, 3_600.0), "rate_hz": (1.0, 10_000.0),
          "robot.inner_lag_s": (1e-4, 10.0), "fixture.segments": (0, 100_000),
          "fixture.periods": (1e-3, 10_000.0), "fixture.*_mm": (-10_000.0, 10_000.0),
          "operator.period_s": (1e-3, 3_600.0), "operator.hold_s": (0.0, 3_600.0),
          "operator.noise_tau_s": (1e-4, 3_600.0), "operator.seed": (0, 2**32 - 1)}
#: The most control steps (duration × rate) of one case of a scenario.
MAX_STEPS = 20_000_000
#: More steps than this (all cases together) and ``optdesign simulate`` says so first.
NOTICE_STEPS = 2_000_000
_ROBOT = {"name", "record", "window", "tcp", "tcp_offset_mm", "tcp_rotation", "q0_deg",
          "start", "start_offset_mm", "velocity_limits_deg_s", "velocity_limits_source",
          "inner_lag_s"}
_FIXTURE = {"class", "target", "position_mm", "rpy_deg", "rotation", "directions", "axes",
            "r_U", "mu_U", "r_V", "mu_V", "n_V", "mu_E", "half_angle_deg", "mu_deg",
            "r_U_deg", "mu_U_deg", "curve", "amplitude_mm", "length_mm", "periods",
            "radius_mm", "arc_deg", "plane", "knots_mm", "segments", "axis"}
_LAW = {"c_U", "c_V", "gain_force", "gain_torque", "compensation", "k_d", "k_V",
        "threshold_p_mm", "threshold_r_deg"}
_INV = {"method", "w_t", "lambda0", "thd_max", "v_max", "eps_s", "tol_b"}
_OP = {"push", "period_s", "phase_deg", "sharpness", "force_noise", "torque_noise",
       "noise_tau_s", "seed", "hold_s"}
_PAPER = {"table", "columns", "rows", "note"}
_CASE = case_keys("compensation", "inversion", "k_d", "torque_noise")


@dataclass(frozen=True, kw_only=True)
class AdmittanceCase(Case):
    """One run of an admittance scenario: the overridden law / inversion / torque noise."""

    law: Law
    inversion: Inversion
    torque_noise: float | None = None


@dataclass(frozen=True, kw_only=True)
class AdmittanceScenario(Scenario):
    """A validated admittance scenario (module docstring).

    Attributes:
        rate: Admittance rate [Hz].
        robot: The chain of ``robots/`` ("" with a design record: the record's chain).
        tcp: ``flange`` (thesis TCP = EE), ``probe`` (point C of the design) or ``offset``.
        tcp_offset: Pose of the TCP in the flange frame (``offset`` only), 4×4 [m].
        q0: Start configuration [rad] (after the optional IK to the target, see runner).
        start: ``q0`` (use q0 as is) or ``target`` (solve the TCP onto the fixture target,
            seeded by q0, then apply ``start_offset``).
        start_offset: Offset of the initial TCP from the target [m] (base frame).
        velocity_limits: [rad/s]; velocity_limits_source: where they come from.
        lag: Inner-loop time constant [s].
        yaw: frame_yaw_deg [rad].
        fixture: The raw ``[fixture]`` table (built by the runner once the robot is known).
        law, inversion, operator: Defaults; cases: the runs.
        paper: ``{"table", "columns", "rows", "note"}`` of the thesis' values.
        record, window: Design record and window of a tele-echography scenario.
    """

    rate: float
    tcp: str
    tcp_offset: np.ndarray
    q0: np.ndarray | None
    start: str
    start_offset: np.ndarray
    velocity_limits: np.ndarray
    velocity_limits_source: str
    lag: float
    yaw: float
    fixture: Table
    law: Law
    inversion: Inversion
    operator: Operator
    paper: dict
    window: str | None


def _law(t: Table, base: Law) -> Law:
    t.unknown_keys(_LAW)

    def comp(key, default):
        if not t.has(key):
            return default
        v = t.raw(key)
        if isinstance(v, list):
            vals = t.vector(key, 6)
        else:
            vals = [t.number(key)]
        if any(not 0 <= x <= 1 for x in vals):
            raise t.error(key, "a compliance in [0, 1] (or 6 of them)", repr(v))
        return tuple(vals) if len(vals) == 6 else vals[0]

    law = Law(
        c_U=comp("c_U", base.c_U), c_V=comp("c_V", base.c_V),
        gain_force=t.number("gain_force", base.gain_force, positive=True),
        gain_torque=t.number("gain_torque", base.gain_torque, positive=True),
        compensation=t.string("compensation", base.compensation, choices=COMPENSATIONS),
        k_d=t.number("k_d", base.k_d),
        k_V=t.number("k_V", base.k_V),
        threshold_p=t.number("threshold_p_mm", base.threshold_p * 1e3, positive=True) * 1e-3,
        threshold_r=math.radians(t.number("threshold_r_deg", math.degrees(base.threshold_r),
                                          positive=True)),
    )
    if not 0 < law.k_d < 1:
        raise t.error("k_d", "a number in (0, 1) (thesis eq. 5.19)", repr(law.k_d))
    if law.k_V < 0:
        raise t.error("k_V", "a number >= 0 (thesis eq. 5.22)", repr(law.k_V))
    return law


def _inversion(t: Table) -> Inversion:
    t.unknown_keys(_INV)
    d = Inversion()
    return Inversion(
        method=t.string("method", d.method, choices=INVERSIONS),
        w_t=t.number("w_t", d.w_t, positive=True),
        lambda0=t.number("lambda0", d.lambda0, positive=True),
        thd_max=t.number("thd_max", d.thd_max, positive=True),
        v_max=t.number("v_max", d.v_max, positive=True),
        eps_s=t.number("eps_s", d.eps_s, positive=True),
        tol_b=t.number("tol_b", d.tol_b, positive=True),
    )


def _operator(t: Table) -> Operator:
    t.unknown_keys(_OP)
    d = Operator()
    return Operator(
        push=t.number("push", d.push, positive=True),
        period=t.number("period_s", d.period, positive=True),
        phase=math.radians(t.number("phase_deg", math.degrees(d.phase))),
        sharpness=t.number("sharpness", d.sharpness, positive=True),
        force_noise=t.number("force_noise", d.force_noise),
        torque_noise=t.number("torque_noise", d.torque_noise),
        noise_tau=t.number("noise_tau_s", d.noise_tau, positive=True),
        seed=t.integer("seed", d.seed, minimum=0),
        hold=t.number("hold_s", d.hold),
    )


def _check_fixture_keys(t: Table) -> None:
    t.unknown_keys(_FIXTURE)
    t.string("class", choices=CLASSES)
    for key in ("r_U", "mu_U", "r_V", "mu_V", "n_V", "mu_E", "half_angle_deg", "mu_deg",
                "r_U_deg", "mu_U_deg", "amplitude_mm", "length_mm", "periods", "radius_mm",
                "arc_deg"):
        if t.has(key):
            t.number(key, positive=key != "mu_E")
    for key in ("r_U", "r_V", "r_U_deg"):
        mu = {"r_U": "mu_U", "r_V": "mu_V", "r_U_deg": "mu_U_deg"}[key]
        if t.has(key) and t.has(mu) and t.number(mu) >= t.number(key):
            raise t.error(mu, f"0 < {mu} < {key} = {t.number(key)} (thesis eqs. 5.16–5.17)",
                          repr(t.number(mu)))
    if t.has("half_angle_deg") and t.has("mu_deg") and \
            t.number("mu_deg") >= t.number("half_angle_deg"):
        raise t.error("mu_deg", f"0 < mu_deg < half_angle_deg = {t.number('half_angle_deg')}",
                      repr(t.number("mu_deg")))
    if t.has("curve"):
        t.string("curve", choices=CURVES)
    if t.has("target") and not isinstance(t.raw("target"), str):
        raise t.error("target", "\"start\", \"pose\" or \"window\"", repr(t.raw("target")))
    if t.has("target"):
        t.string("target", choices=("start", "pose", "window"))
    for key in ("directions", "axes"):
        if t.has(key):
            v = t.raw(key)
            if not isinstance(v, list) or not all(isinstance(x, list) and len(x) == 3 for x in v):
                raise t.error(key, "a list of 3-vectors", repr(v))
            for i, x in enumerate(v):
                Table({"v": x}, t.path, t.key(f"{key}[{i}]")).vector("v", 3)
    if t.has("position_mm"):
        t.vector("position_mm", 3)
    if t.has("rpy_deg"):
        t.vector("rpy_deg", 3)
    if t.has("rotation"):
        v = t.raw("rotation")
        if not isinstance(v, list) or len(v) != 3:
            raise t.error("rotation", "a 3×3 matrix (3 rows)", repr(v))
        for i, row in enumerate(v):
            Table({"r": row}, t.path, t.key(f"rotation[{i}]")).vector("r", 3)
    if t.has("segments"):
        t.integer("segments", minimum=0)
    if t.has("plane"):
        t.string("plane", choices=("xy", "yz", "zx"))
    if t.has("knots_mm"):
        v = t.raw("knots_mm")
        if not isinstance(v, list) or len(v) < 4:
            raise t.error("knots_mm", "a list of at least 4 points (a Catmull–Rom spline)",
                          repr(v)[:60])
    if t.has("axis"):
        t.string("axis", choices=("probe", "heart"))


def _matrix(t: Table, key: str, n: int) -> np.ndarray:
    v = t.raw(key)
    if not isinstance(v, list) or len(v) != n:
        raise t.error(key, f"a {n}×{n} matrix", repr(v)[:60])
    return np.array([Table({"r": row}, t.path, t.key(f"{key}[{i}]")).vector("r", n)
                     for i, row in enumerate(v)])


def read_scenario(root: Table, shared: dict) -> AdmittanceScenario:
    """The admittance settings of a scenario file whose shared fields are read.

    Args:
        root: The file's root table (its top-level keys already checked).
        shared: The shared fields (:func:`optdesign.sim.scenario.load_scenario`).

    Raises:
        ConfigError: A key is missing, unknown or malformed (names file, key, expected and
            found).
    """
    check_limits(root.path, root.data, LIMITS)
    if shared["duration"] * root.number("rate_hz", 200.0) > MAX_STEPS:
        raise root.error("duration_s", f"at most {MAX_STEPS:,} control steps "
                         "(duration_s × rate_hz)", root.raw("duration_s"))
    rob = root.table("robot")
    rob.unknown_keys(_ROBOT)
    record = window = None
    if rob.has("record"):
        record = Path(rob.string("record"))
        if not record.is_absolute():
            record = REPO_ROOT / record
        if not record.is_file():
            raise rob.error("record", "an existing design record (JSON)", str(record))
        window = rob.string("window", "E2")
        name = rob.string("name", "")
    else:
        name = rob.string("name")
    tcp = rob.string("tcp", "flange", choices=TCPS)
    offset = np.eye(4)
    if tcp == "offset":
        offset[:3, 3] = np.array(rob.vector("tcp_offset_mm", 3)) * 1e-3
        R = _matrix(rob, "tcp_rotation", 3) if rob.has("tcp_rotation") else np.eye(3)
        U, _, Vt = np.linalg.svd(R)
        offset[:3, :3] = U @ Vt
    q0 = np.radians(rob.vector("q0_deg")) if rob.has("q0_deg") else None
    if q0 is None and record is None:
        raise rob.error("q0_deg", "the start (or seed) configuration in degrees", "missing")
    start = rob.string("start", "q0", choices=("q0", "target"))
    start_offset = np.array(rob.vector("start_offset_mm", 3, [0.0, 0.0, 0.0])) * 1e-3
    vl = rob.vector("velocity_limits_deg_s")
    if any(v <= 0 for v in vl):
        raise rob.error("velocity_limits_deg_s", "positive joint velocity limits [deg/s]",
                        repr(vl))
    fix = root.table("fixture")
    _check_fixture_keys(fix)
    base_law = _law(root.table("law", {}), Law())
    base_inv = _inversion(root.table("inversion", {}))

    def read_case(c: Table) -> AdmittanceCase:
        c.unknown_keys(_CASE)
        law = base_law
        if c.has("compensation"):
            law = replace(law, compensation=c.string("compensation", choices=COMPENSATIONS))
        if c.has("k_d"):
            kd = c.number("k_d")
            if not 0 < kd < 1:
                raise c.error("k_d", "a number in (0, 1) (thesis eq. 5.19)", repr(kd))
            law = replace(law, k_d=kd)
        inv = base_inv
        if c.has("inversion"):
            inv = replace(inv, method=c.string("inversion", choices=INVERSIONS))
        tn = c.number("torque_noise") if c.has("torque_noise") else None
        if tn is not None and tn < 0:
            raise c.error("torque_noise", "a number >= 0 [N m]", repr(tn))
        return AdmittanceCase(name=c.string("name"), law=law, inversion=inv,
                              note=c.string("note", ""), torque_noise=tn)

    cases = read_cases(root, read_case)
    paper = {}
    if root.has("paper"):
        pt = root.table("paper")
        pt.unknown_keys(_PAPER)
        rows = pt.table("rows", {})
        paper = {"table": pt.string("table", choices=TABLES),
                 "columns": [str(x) for x in pt.raw("columns", [])],
                 "rows": {k: rows.vector(k) for k in rows.data},
                 "note": pt.string("note", "")}
        for k, v in paper["rows"].items():
            if len(v) != len(paper["columns"]):
                raise rows.error(k, f"{len(paper['columns'])} values (one per column)",
                                 repr(v))
    return AdmittanceScenario(
        **shared, rate=root.number("rate_hz", 200.0, positive=True), robot=name,
        record=record, cases=cases, tcp=tcp, tcp_offset=offset, q0=q0, start=start,
        start_offset=start_offset, velocity_limits=np.radians(vl),
        velocity_limits_source=rob.string("velocity_limits_source"),
        lag=rob.number("inner_lag_s", 0.01, positive=True),
        yaw=math.radians(root.number("frame_yaw_deg", 0.0)), fixture=fix, law=base_law,
        inversion=base_inv, operator=_operator(root.table("operator", {})), paper=paper,
        window=window)


# ----------------------------------------------------------------------------- geometry
def rot_z(a: float) -> np.ndarray:
    """R_z(a)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_matrix(rpy) -> np.ndarray:
    """``R = R_z(yaw) R_y(pitch) R_x(roll)`` of roll-pitch-yaw angles [rad].

    Args:
        rpy: (roll, pitch, yaw) [rad].
    """
    r, p, y = rpy
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return rot_z(y) @ Ry @ Rx


def solve_pose(fk_jac, q_seed, T_goal, iters: int = 200, tol: float = 1e-10) -> np.ndarray:
    """Damped Newton IK of the TCP onto ``T_goal`` from ``q_seed`` (for the start pose).

    Args:
        fk_jac: Callable ``q -> (T, J)`` of the TCP (4×4, 6×n base-frame Jacobian).
        q_seed: Seed [rad].
        T_goal: Goal pose 4×4.
        iters: Iteration limit.
        tol: Convergence threshold on the pose error [m, rad].

    Raises:
        InputError: No convergence.
    """
    from optdesign.sim.admittance.admittance import pose_error

    q = np.array(q_seed, float)
    for _ in range(iters):
        T, J = fk_jac(q)
        e = pose_error(T_goal[:3, 3].copy(), np.ascontiguousarray(T_goal[:3, :3]),
                       T[:3, 3].copy(), np.ascontiguousarray(T[:3, :3]))
        if np.linalg.norm(e) < tol:
            return (q + np.pi) % (2 * np.pi) - np.pi     # revolute joints: wrap to (-π, π]
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), e)
    raise InputError(f"start pose not reached by the IK (residual {np.linalg.norm(e):.3g})")


def build_fixture(sc: AdmittanceScenario, T_start: np.ndarray,
                  window: dict | None = None) -> fx.Fixture:
    """The fixture of a scenario in the base frame (its ``[fixture]`` table).

    Args:
        sc: The scenario.
        T_start: TCP pose at the start configuration (the target when ``target = "start"``).
        window: For a tele-echography scenario, ``{"p": contact point, "heart": heart point,
            "z_p": probe axis}`` in the base frame [m].

    Raises:
        ConfigError: A key is inconsistent with the class (names file and key).
    """
    t = sc.fixture
    Rz = rot_z(sc.yaw)
    cls = t.string("class")
    tgt = t.string("target", "start")
    if tgt == "pose":
        p = Rz @ (np.array(t.vector("position_mm", 3)) * 1e-3)
        if t.has("rotation"):
            U, _, Vt = np.linalg.svd(_matrix(t, "rotation", 3))
            R = Rz @ (U @ Vt)
        else:
            R = Rz @ rpy_matrix(np.radians(t.vector("rpy_deg", 3)))
    elif tgt == "window":
        if window is None:
            raise t.error("target", "\"window\" only with a design record", repr(tgt))
        p, R = window["p"], T_start[:3, :3]
    else:
        p, R = T_start[:3, 3].copy(), T_start[:3, :3].copy()

    def dirs(key):
        return [Rz @ np.array(v, float) for v in t.raw(key, [])]

    inf = math.inf
    try:
        if cls == "target":
            return fx.reference_target(p, R, t.number("mu_E", 0.0) * 1e-3)
        if cls == "axis":
            return fx.move_along_axis(p, R, dirs("directions")[0], t.number("r_U", inf),
                                      t.number("mu_U", 1.0))
        if cls == "rotation":
            axes = dirs("axes") if t.has("axes") else [window["z_p"]]
            r = math.radians(t.number("r_U_deg", inf)) if t.has("r_U_deg") else inf
            mu = math.radians(t.number("mu_U_deg", 10.0))
            return fx.rotate_about_axis(p, R, axes[0], r, mu)
        if cls == "plane":
            d = dirs("directions")
            return fx.move_along_plane(p, R, d[0], d[1], t.number("r_U", inf),
                                       t.number("mu_U", 1.0))
        if cls == "two_axes":
            a = dirs("axes")
            return fx.rotate_about_two_axes(p, R, a[0], a[1], t.number("r_U", inf),
                                            t.number("mu_U", 1.0))
        if cls == "cylinder":
            return fx.cylinder(p, R, dirs("directions")[0], t.number("r_U"), t.number("mu_U"),
                               t.number("r_V"), t.number("mu_V"), t.number("n_V", 1.0))
        if cls == "cone":
            return fx.cone(p, R, dirs("directions")[0], math.radians(t.number("half_angle_deg")),
                           t.number("mu_V"), t.number("n_V", 1.0))
        if cls == "tilt_cone":
            axis = window["z_p"] if window is not None else dirs("axes")[0]
            return fx.tilt_cone(p, R, axis, math.radians(t.number("half_angle_deg")),
                                math.radians(t.number("mu_deg")))
        # trajectory
        curve = t.string("curve", choices=CURVES)
        if curve == "knots":
            K = np.array(t.raw("knots_mm"), float) * 1e-3 @ Rz.T
        else:
            plane = t.string("plane", "zx")
            ax = {"xy": (0, 1), "yz": (1, 2), "zx": (0, 2)}[plane]
            e1, e2 = np.eye(3)[ax[0]], np.eye(3)[ax[1]]
            if curve == "sinus":
                Lc = t.number("length_mm") * 1e-3
                A = t.number("amplitude_mm") * 1e-3
                per = t.number("periods", 1.0)
                s = np.linspace(-Lc / 2, Lc / 2, 41)
                K = p + np.outer(s, Rz @ e1) + np.outer(A * np.sin(2 * np.pi * per *
                                                                   (s + Lc / 2) / Lc), Rz @ e2)
            else:
                rad = t.number("radius_mm") * 1e-3
                arc = math.radians(t.number("arc_deg", 300.0))
                a = np.linspace(-arc / 2, arc / 2, 41)
                c0 = p - rad * (Rz @ e1)
                K = c0 + np.outer(rad * np.cos(a), Rz @ e1) + np.outer(rad * np.sin(a), Rz @ e2)
        return fx.reference_trajectory(K, R, t.number("mu_U", 0.005), t.integer("segments", 0))
    except (IndexError, KeyError, TypeError):
        raise t.error("class", f"the keys the class {cls!r} needs (directions / axes …)",
                      "missing or too few") from None
