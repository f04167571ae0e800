"""Run a cooperative scenario and write ``results/control/<scenario>/`` (issue 14).

Files (the format of the control simulator I, with ``f_op`` instead of ``f_contact``):

* ``trajectory.npz`` of the first case (``cases/<case>/trajectory.npz`` for the others),
  stored at 50 Hz (every 4th cycle of the 200 Hz loop; the metrics use every cycle):
  ``t`` (N,) [s]; ``q``, ``dq`` (N, n) [rad, rad/s]; ``x``, ``x_des`` (N, 7): position [m]
  and unit quaternion w-x-y-z of the TCP and of its nearest allowed pose on the fixture,
  in the robot base frame; ``f_op`` (N, 6) operator force [N] and moment [N m]; ``e_V``
  (N, 6) the error across U [m, rad]; ``relation`` (N,) the adjoint method's velocity
  relation; ``at_limit`` (N,) the joints at a position stop (bit 2i lower, 2i+1 upper
  stop of joint i; the simulator stops a joint at its limit); ``joint_names``;
* ``metrics.json``: per case the errors of thesis eq. 5.31 (mean / max ‖e_Vp‖ in mm,
  ‖e_Vr‖ in deg), the kernel's wall time, joint-limit and velocity checks
  (``joint_limit_hits``: per joint that reached a stop, its first time and the cycles spent
  there; ``joint_limit_violation_deg``: how far q left the limits, 0 by construction), and
  ``claims`` (``{"claim", "paper", "ours", "verdict", "why"}``; a claim resting on a case
  that hit a joint limit is "not reproduced", :func:`~.report.claims_for`);
* ``report.md`` with the thesis' table beside ours, and figures ``positions.png``,
  ``errors.png``, ``joint_velocities.png``.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from optdesign.config import REPO_ROOT
from optdesign.cooperative.report import claims_for, write_figures, write_report
from optdesign.cooperative.scenario import Scenario, build_fixture, load_scenario, solve_pose
from optdesign.cooperative.simulate import Trajectory, limit_hits, simulate
from optdesign.errors import InputError
from optdesign.kinematics.numeric import fk_jacobian
from optdesign.results_format.files import write_atomic, write_json


def write_trajectory(path: str | Path, tr: Trajectory, every: int = 1) -> Path:
    """Write a run as a compressed ``trajectory.npz`` (module docstring).

    Args:
        path: Destination file.
        tr: The run.
        every: Keep every ``every``-th cycle (the shipped results keep 50 Hz; the metrics
            are computed from every cycle before).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    k = slice(None, None, max(1, int(every)))
    arrays = {"t": tr.t[k], "q": tr.q[k], "dq": tr.dq[k], "x": tr.x[k], "x_des": tr.x_des[k],
              "f_op": tr.f_op[k], "e_V": tr.e_V[k], "relation": tr.relation[k],
              "at_limit": tr.at_limit[k], "joint_names": np.array(tr.joint_names)}
    for k, v in arrays.items():
        if v.dtype.kind == "f" and not np.isfinite(v).all():
            raise InputError(f"trajectory array {k!r} holds non-finite values; not written")

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **{k: (v.astype(np.float32) if v.dtype.kind == "f"
                                           and k != "t" else v) for k, v in arrays.items()})

    write_atomic(path, write)
    return path


def _fk_jac(robot, tip):
    g = robot.geometry
    n = robot.nq

    def f(q):
        T, J = np.eye(4), np.zeros((6, n))
        fk_jacobian(np.ascontiguousarray(g.placements), np.ascontiguousarray(tip), g.prismatic,
                    np.asarray(q, float), T, J, np.eye(4), np.zeros((n, 3)), np.zeros((n, 3)))
        return T, J

    return f


def setup(sc: Scenario):
    """Robot, TCP, start configuration, fixture and window geometry of a scenario.

    Args:
        sc: The scenario.

    Returns:
        ``(robot, tip, q0, fixture, window)``; window is None unless a design record is used.
    """
    from optdesign.robots import load_robot

    window = None
    if sc.record is not None:
        from optdesign.patient import load_patient
        from optdesign.results_format import read_design_record

        rec = read_design_record(sc.record)
        robot = load_robot(rec.chain, rec.design)
        if sc.window not in rec.names:
            raise InputError(f"{sc.path}: window {sc.window!r} not in the record {rec.names}")
        q0 = rec.q[rec.names.index(sc.window)]
        if not np.isfinite(q0).all():
            raise InputError(f"{sc.record}: no configuration for {sc.window}")
        pat = load_patient(rec.patient)
        p = pat.window(sc.window).position + rec.p_s
        heart = pat.heart + rec.p_s
        z_p = (heart - p) / np.linalg.norm(heart - p)
        window = {"p": p, "heart": heart, "z_p": z_p, "p_s": rec.p_s, "record": rec}
    else:
        robot = load_robot(sc.robot_name, sc.design or None)
        q0 = sc.q0
    tip = {"flange": robot.geometry.flange, "probe": robot.geometry.tip,
           "offset": robot.geometry.flange @ sc.tcp_offset}[sc.tcp]
    fkj = _fk_jac(robot, tip)
    T0, _ = fkj(q0)
    fixture = build_fixture(sc, T0, window)
    if sc.start == "target":
        T_goal = np.eye(4)
        T_goal[:3, :3] = fixture.R_tar
        T_goal[:3, 3] = fixture.p_tar
        q0 = solve_pose(fkj, q0, T_goal)
        if np.any(sc.start_offset != 0):
            T_goal[:3, 3] = fixture.p_tar + sc.start_offset
            q0 = solve_pose(fkj, q0, T_goal)
    robot.check_q(np.asarray(q0, float), limits=True)   # JointLimitError names the joint
    return robot, tip, np.asarray(q0, float), fixture, window


def case_metrics(tr: Trajectory, robot) -> dict:
    """Errors of thesis eq. 5.31 and checks of one run.

    Args:
        tr: The run.
        robot: Its robot (joint limits).
    """
    ep = np.linalg.norm(tr.e_V[:, :3], axis=1) * 1e3
    er = np.degrees(np.linalg.norm(tr.e_V[:, 3:], axis=1))
    viol = np.maximum(tr.q - robot.upper, robot.lower - tr.q).max()
    rel = np.bincount(tr.relation, minlength=4)
    return {
        "mean_position_error_mm": float(ep.mean()), "max_position_error_mm": float(ep.max()),
        "mean_orientation_error_deg": float(er.mean()),
        "max_orientation_error_deg": float(er.max()),
        "wall_time_s": float(tr.wall_time), "simulated_s": float(tr.t[-1] + tr.t[1] - tr.t[0]),
        "samples": int(len(tr.t)),
        "joint_limit_violation_deg": float(max(0.0, math.degrees(viol))),
        "joint_limit_hits": limit_hits(tr),
        "max_joint_speed_deg_s": [float(v) for v in np.degrees(np.abs(tr.dq).max(axis=0))],
        "min_abs_det_J": float(np.abs(tr.det).min()),
        "min_abs_s5": float(np.abs(np.sin(tr.q[:, 4])).min()),
        "tcp_travel_mm": float(np.linalg.norm(np.diff(tr.x[:, :3], axis=0), axis=1).sum()
                               * 1e3),
        "tcp_range_mm": [float(v) for v in (np.ptp(tr.x[:, :3], axis=0) * 1e3)],
        "rotation_range_deg": float(np.degrees(np.ptp(np.unwrap(
            2 * np.arctan2(tr.x[:, 6], tr.x[:, 3]))))),
        "relations": {"regular": int(rel[0]), "restricted": int(rel[1]), "type_A": int(rel[2]),
                      "type_B": int(rel[3])},
        "compensation_share_autonomous": float(np.mean(tr.comp_mode == 2)),
    }


def run_scenario(scenario, out_dir=None, progress: bool = False) -> dict:
    """Simulate every case of a scenario and write its results (module docstring).

    Args:
        scenario: A :class:`~.scenario.Scenario`, a path or a bare ``cooperative_*`` name.
        out_dir: Results folder; default ``results/control/<scenario>/``.
        progress: Print one line per case.

    Returns:
        The metrics dict (also written to ``metrics.json``), with the list ``claims``.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    out = Path(out_dir) if out_dir is not None else Path.cwd() / "results" / "control" / sc.name
    out.mkdir(parents=True, exist_ok=True)
    robot, tip, q0, fixture, window = setup(sc)
    runs: dict[str, Trajectory] = {}
    cases: dict[str, dict] = {}
    t0 = time.perf_counter()   # compile (or load the numba cache) before timing
    simulate(robot, tip, q0, fixture, sc.cases[0].law, sc.cases[0].inversion, sc.operator,
             2.0 / sc.rate, sc.velocity_limits, rate=sc.rate, lag=sc.lag)
    first_call = time.perf_counter() - t0
    for case in sc.cases:
        op = sc.operator if case.torque_noise is None else replace(
            sc.operator, torque_noise=case.torque_noise)
        tr = simulate(robot, tip, q0, fixture, case.law, case.inversion, op,
                      sc.duration, sc.velocity_limits, rate=sc.rate, lag=sc.lag)
        runs[case.name] = tr
        m = case_metrics(tr, robot)
        m.update({"compensation": case.law.compensation, "inversion": case.inversion.method,
                  "k_d": case.law.k_d, "note": case.note, "torque_noise": op.torque_noise})
        cases[case.name] = m
        if progress:
            print(f"{sc.name}/{case.name}: e_p mean {m['mean_position_error_mm']:.4f} mm, "
                  f"e_r mean {m['mean_orientation_error_deg']:.4f} deg, "
                  f"{m['wall_time_s']:.3f} s wall")
    first = sc.cases[0].name
    every = max(1, int(round(sc.rate / 50.0)))     # files stored at 50 Hz
    write_trajectory(out / "trajectory.npz", runs[first], every)
    for name, tr in runs.items():
        if name != first:
            write_trajectory(out / "cases" / name / "trajectory.npz", tr, every)
    extra = {}
    if window is not None:
        T0, _ = _fk_jac(robot, tip)(q0)
        extra = {"record": str(sc.record.relative_to(REPO_ROOT)) if sc.record.is_relative_to(
                     REPO_ROOT) else str(sc.record), "window": sc.window,
                 "window_point_m": window["p"].tolist(), "heart_m": window["heart"].tolist(),
                 "start_probe_axis_to_heart_deg": float(np.degrees(np.arccos(np.clip(
                     T0[:3, 2] @ window["z_p"], -1, 1)))),
                 "start_contact_to_window_mm": float(np.linalg.norm(T0[:3, 3] - window["p"])
                                                     * 1e3)}
        for name, tr in runs.items():
            R = _quat_z(tr.x[:, 3:])
            tilt = np.degrees(np.arccos(np.clip(R @ window["z_p"], -1, 1)))
            cases[name]["max_tilt_from_heart_axis_deg"] = float(tilt.max())
            cases[name]["max_contact_drift_mm"] = float(
                np.linalg.norm(tr.x[:, :3] - window["p"], axis=1).max() * 1e3)
    metrics = {
        "scenario": sc.name, "kind": sc.kind, "title": sc.title, "source": sc.source,
        "robot": robot.name, "tcp": sc.tcp, "q0_deg": np.degrees(q0).tolist(),
        "duration_s": sc.duration, "rate_hz": sc.rate, "inner_lag_s": sc.lag,
        "velocity_limits_deg_s": np.degrees(sc.velocity_limits).tolist(),
        "velocity_limits_source": sc.velocity_limits_source, "fixture": fixture.kind,
        "operator": {"push": sc.operator.push, "period_s": sc.operator.period,
                     "force_noise": sc.operator.force_noise,
                     "torque_noise": sc.operator.torque_noise, "seed": sc.operator.seed},
        "paper": sc.paper, "cases": cases, "jit_or_cache_load_s": first_call,
        "simulator": "velocity-level kinematic model (optdesign.cooperative.simulate); "
        "no MuJoCo", **extra,
    }
    metrics["claims"] = claims_for(sc, cases, metrics)
    write_json(out / "metrics.json", metrics)
    from optdesign.results_format.provenance import FILE, provenance

    write_json(out / FILE, provenance(Path(sc.path).read_text(), seed=None,
                                      command=f"optdesign simulate {sc.name}"))
    write_figures(out, sc, runs)
    write_report(out, sc, metrics)
    return metrics


def _quat_z(qw):
    """Z axes of the rotations of unit quaternions (N, 4) w-x-y-z."""
    w, x, y, z = qw[:, 0], qw[:, 1], qw[:, 2], qw[:, 3]
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)
