"""A torque scenario's run: set up the design, simulate every case, evaluate the claims.

The design comes from a study's record (``record = "results/<study>/<robot>.json"``): the
end-effector and the base placement ``p_s`` beside the patient. A record of the Panda with
``robot = "panda_axis"`` is mounted on the linear axis of ``robots/panda_axis.toml`` with the
axis at the middle of its stroke (q₀ = 0, where the axis chain equals the Panda's); with
``robot = "panda"``, and a record of another robot (the UR5, the UR5+1), it is simulated as
it is, the null space of the fully redundant mode then being that
of its own chain (empty for six joints). The plant and the controller's model are exported
into ``OUT/plant/``, their meshes into the store beside it, ``OUT/../meshes``
(:func:`.plant.export_design`). Per kind (``line`` and ``self_rotation``
are paper 000's and need the Panda on its axis):

* ``line``: the start configuration solves the Panda's IK (``optdesign.ik``) for the start
  pose from the ``ready`` seed; the reference is the line (:func:`.references.line`);
* ``self_rotation``: the record's configuration at ``window``; the probe is rotated about
  its axis by ``(q7_max − q7) + beyond_limit`` — ``beyond_limit`` past what joint 7 alone
  can do — while 12 N are held;
* ``examination``: the windows are visited in order along the transitions that ``optdesign
  collide`` verified for the record (lift, move, lower: :mod:`optdesign.viewer.transitions`),
  pressing at each. With ``require_buildable`` (the default) the record must have the
  buildable verdict of ``optdesign collide`` (``collision_free`` in the ``collisions.json``
  beside it) and every transition used must be verified free.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from optdesign.errors import ConfigError, InputError
from optdesign.patient import load_patient
from optdesign.results_format import read_design_record
from optdesign.robots import Robot, load_robot, read_chain_spec
from optdesign.sim.families import Outcome
from optdesign.sim.results import repo_relative
from optdesign.sim.torque import claims as claims_mod
from optdesign.sim.torque import references
from optdesign.sim.torque.controller import (
    AxisServo,
    Controller,
    ForceLoop,
    Gains,
    JointLimitAvoidance,
)
from optdesign.sim.torque.model import ControllerModel
from optdesign.sim.torque.plant import Plant, export_design
from optdesign.sim.torque.scenario import TorqueCase, TorqueScenario
from optdesign.sim.torque.simulate import run as simulate
from optdesign.sim.torque.skin import Chest
from optdesign.sim.trajectory import case_file, write_trajectory

#: The folder beside every scenario's folder that keeps the plants' meshes once
#: (:func:`.plant.share_meshes`).
MESH_STORE = "meshes"

#: The Panda on its linear axis (paper 000), the chain ``robot = "panda_axis"`` names.
AXIS_CHAIN = "panda_axis"
#: Records that may be simulated on the axis: a Panda record is mounted on it with
#: ``robot = "panda_axis"``, or simulated on its fixed base with ``robot = "panda"``.
AXIS_RECORDS = ("panda", "panda_axis")


class Setup:
    """The exported design, its plant and model, and the scenario's start and reference."""

    def __init__(self, scenario: TorqueScenario, out_dir: Path):
        rec = read_design_record(scenario.record)
        sc = scenario
        self.scenario, self.record = scenario, rec
        self.on_axis = rec.robot in AXIS_RECORDS and sc.robot == AXIS_CHAIN
        self._check_robot()
        # the record's own chain (its robot file, which may not be the shipped one of that
        # name); on the axis the record's Panda rides the axis chain with its own tool
        # (T_p and ‖GC‖: the end-effector the study designed)
        self.arm = load_robot("panda" if rec.robot == AXIS_CHAIN else rec.chain, rec.design)
        if self.on_axis:
            axis = read_chain_spec(sc.robot)
            self.robot = Robot(replace(axis, tool=self.arm.spec.tool), rec.design)
        else:
            self.robot = self.arm
        self._check_gains()
        self.patient = load_patient(rec.patient)
        axis0 = [0.0] if self.on_axis and rec.robot == "panda" else []
        self.configurations = {n: np.r_[axis0, q] for n, q in zip(rec.names, rec.q, strict=True)
                               if np.isfinite(q).all()}
        self.collisions = None
        if sc.kind == "examination":
            self.collisions = self._check_examination()
        files = export_design(self.robot, self.patient, rec.p_s, self.configurations,
                              out_dir / "plant", mesh_store=Path(out_dir).parent / MESH_STORE)
        self.files = files
        dyn = self.robot.spec.extra.get("dynamics", {})
        self.armature = dyn.get("armature")
        self.model = ControllerModel(files.urdf, self.armature)
        self.plant = Plant(files.mjcf, self.model.joint_names, Chest.of(self.patient, rec.p_s),
                           scenario.skin, scenario.timestep, scenario.integrator,
                           link_contacts=scenario.link_contacts)
        self.speed_limit = float(dyn.get("axis_speed_limit", 0.01))
        self.info: dict = {}
        self.q0, self.reference = getattr(self, f"_{scenario.kind}")()

    def _check_robot(self) -> None:
        sc, rec = self.scenario, self.record
        want = ([AXIS_CHAIN, rec.robot] if rec.robot == "panda"
                else [AXIS_CHAIN] if rec.robot in AXIS_RECORDS else [rec.robot])
        if sc.robot not in want:
            raise ConfigError(sc.path, "robot", f"{' or '.join(map(repr, want))}, the chain of "
                              f"the record's robot {rec.robot!r} ({repo_relative(sc.record)})",
                              repr(sc.robot))
        if not self.on_axis and sc.kind != "examination":
            raise ConfigError(sc.path, "kind", 'a kind for this robot ("examination"; line '
                              "and self_rotation are paper 000's, of the Panda on its axis)",
                              repr(sc.kind))
        modes = {c.mode for c in sc.cases}
        if not self.on_axis and modes != {"redundant"}:
            raise ConfigError(sc.path, "controller.mode", '"redundant" (the decoupled mode '
                              "is the Panda's with its axis)", sorted(modes))

    def _check_gains(self) -> None:
        sc, n = self.scenario, self.robot.nq
        if len(sc.K_p_null) != n:
            raise ConfigError(sc.path, "controller.K_p_null", f"{n} numbers, one per joint of "
                              f"{sc.robot}", f"{len(sc.K_p_null)} numbers")

    def _check_examination(self) -> dict | None:
        """The windows are stored targets; the record is buildable where required."""
        from optdesign.viewer.transitions import robot_collisions

        sc, r = self.scenario, self.scenario.reference
        missing = [w for w in r["windows"] if w not in self.configurations]
        if missing:
            raise ConfigError(sc.path, "examination.windows", "targets of the record "
                              f"{repo_relative(sc.record)} (with a stored configuration)",
                              missing)
        collisions = robot_collisions(sc.record.parent, self.record.robot)
        if r["require_buildable"] and not (collisions or {}).get("collision_free"):
            found = ("no collisions.json entry for it" if collisions is None
                     else "collision_free = false")
            raise ConfigError(sc.path, "record", "a design record with the buildable verdict "
                              "of `optdesign collide` (collisions.json beside it, "
                              f"collision_free = true for {self.record.robot})",
                              f"{repo_relative(sc.record)}: {found}")
        return collisions

    def _line(self):
        sc, r = self.scenario, self.scenario.reference
        z = r["probe_axis"] / np.linalg.norm(r["probe_axis"])
        x = r["lateral_axis"] / np.linalg.norm(r["lateral_axis"])
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        T[:3, 3] = r["start"]
        from optdesign.ik import solve_ik

        ready = np.clip(r["ready"], self.arm.lower, self.arm.upper)
        res = solve_ik(self.arm, T[None], seeds=ready[None])
        if not res.success[0, 0]:
            raise InputError(f"{sc.path}: line.start: the Panda cannot reach the start pose "
                             f"{r['start'].tolist()} from the ready seed (IK failed)")
        q0 = np.r_[0.0, res.q[0, 0]]
        p0, R0 = self.model.pose(q0)
        T_end = T.copy()
        T_end[:3, 3] = p0 + r["length"] * r["direction"] / np.linalg.norm(r["direction"])
        end = solve_ik(self.robot, T_end[None], seeds=np.vstack([q0, np.r_[0.3, q0[1:]]]))
        if not end.success[0].any():
            raise InputError(f"{sc.path}: line: the end of the line {T_end[:3, 3].round(3)} m "
                             f"is outside the reachable space of {self.robot.name} (IK of the "
                             "whole platform failed); shorten it or move its start")
        ref = references.line(p0, R0, r["direction"], r["length"], r["t_start"],
                              r["move_time"], sc.duration, q0, sc.timestep)
        self.info.update(start_q=q0, start_p=p0)
        return q0, ref

    def _self_rotation(self):
        sc, r = self.scenario, self.scenario.reference
        if r["window"] not in self.configurations:
            raise InputError(f"{sc.path}: self_rotation.window: no stored configuration "
                             f"{r['window']!r} in {sc.record}")
        q0 = self.configurations[r["window"]]
        p0, R0 = self.model.pose(q0)
        angle = (self.model.upper[-1] - q0[-1]) + r["beyond_limit"]
        ref = references.self_rotation(p0, R0, angle, r["t_start"], r["move_time"],
                                       sc.duration, q0, r["force"], r["press_time"],
                                       sc.timestep)
        self.info.update(window=r["window"], angle=angle, start_q=q0)
        return q0, ref

    def _examination(self):
        from optdesign.viewer.transitions import TransitionPaths

        sc, r = self.scenario, self.scenario.reference
        cut = 1 if self.on_axis else 0  # the transitions are the arm's (no axis column)
        arm_q = {n: q[cut:] for n, q in self.configurations.items()}
        paths = TransitionPaths(self.arm, arm_q, self.collisions)
        segments = [("press", self.configurations[r["windows"][0]][None], r["press_time"],
                     r["force"])]
        legs = []
        for a, b in zip(r["windows"][:-1], r["windows"][1:], strict=True):
            tp = paths.path(a, b)
            if r["require_buildable"] and tp.status != "free":
                raise ConfigError(sc.path, "examination.windows", "consecutive windows joined "
                                  "by a transition that `optdesign collide` verified free",
                                  f"{a} → {b}: {tp.kind} {tp.status or 'unverified'}")
            Q = np.hstack([np.zeros((len(tp.Q), cut)), tp.Q])
            span = np.abs(np.diff(Q, axis=0)).sum(axis=0).max()
            duration = max(1.0, 1.875 * span / r["joint_speed"])  # min-jerk peak = 1.875 × mean
            segments += [("move", Q, duration, 0.0), ("press", Q, r["press_time"], r["force"])]
            legs.append({"a": a, "b": b, "kind": tp.kind, "status": tp.status,
                         "duration": duration})
        ref = references.joint_path_reference(self.model, segments, sc.timestep,
                                               r.get("corner_time", 0.0))
        q0 = self.configurations[r["windows"][0]]
        self.info.update(legs=legs, segments=[(k, d) for k, _, d, _ in segments])
        if ref.steps * sc.timestep > sc.duration:
            raise ConfigError(sc.path, "duration_s", "at least the legs' and presses' time",
                              f"{sc.duration:g} s < {ref.steps * sc.timestep:.1f} s")
        return q0, ref

    def controller(self, case: TorqueCase) -> Controller:
        """The controller of ``case`` with the scenario's gains."""
        sc = self.scenario
        gains = Gains(sc.K_p, sc.K_d, sc.K_p_null, sc.K_d_null, case.damping or sc.damping,
                      sc.singular)
        ax = sc.axis
        axis = AxisServo(ax["mode"], self.speed_limit, case.x_lim or ax["x_lim"], ax["K_v"],
                         ax["K_pos"])
        jla = None
        if case.jla is not None:
            lo, hi = self.model.lower[1:], self.model.upper[1:]  # decoupled: on the axis
            m, j = sc.jla["margin"], sc.jla
            K = np.array(case.K_jla) if case.K_jla is not None else np.zeros(7)
            jla = JointLimitAvoidance(case.jla, K, np.full(7, j["D"]), lo + m, hi - m,
                                      np.full(7, j["k_max"]), j["units"], case.jla_scale)
        return Controller(case.mode, gains, self.model.lower, self.model.upper, jla, axis,
                          ForceLoop(**sc.force))


def run(scenario: TorqueScenario, out: Path, progress: bool = False) -> Outcome:
    """Run every case of ``scenario``, write their trajectories into ``out``.

    Returns:
        The metrics (with the claims) and the writer of the figures and ``report.md``.
    """
    fresh = not (out / "plant").exists()
    t_setup = time.perf_counter()
    try:  # nothing is written but the plant before every case has run; on failure not that
        setup = Setup(scenario, out)
        t_setup = time.perf_counter() - t_setup
        runs = {}
        for case in scenario.cases:
            ctl = setup.controller(case)
            bar = _bar(progress, f"{scenario.name}/{case.name}", setup.reference.steps)
            t0 = time.perf_counter()
            tr = simulate(setup.plant, setup.model, ctl, setup.reference, setup.q0,
                          reflex_margin=scenario.reflex_margin,
                          progress=(lambda i, b=bar: b.update(1000)) if bar else None)
            wall = time.perf_counter() - t0
            if bar:
                bar.close()
            runs[case.name] = (case, tr, wall)
    except BaseException:
        if fresh and (out / "plant").exists():
            import shutil

            shutil.rmtree(out / "plant")
        raise
    for k, (name, (_, tr, _)) in enumerate(runs.items()):
        write_trajectory(case_file(out, name, k == 0), tr, scenario.record_every)
    metrics = claims_mod.evaluate(setup, runs)
    metrics["scenario"] = {"name": scenario.name, "file": repo_relative(scenario.path),
                           "kind": scenario.kind, "title": scenario.title,
                           "source": scenario.source, "design": repo_relative(scenario.record),
                           "robot": scenario.robot}
    metrics["wall_s"] = {name: wall for name, (_, _, wall) in runs.items()}
    metrics["setup_s"] = t_setup
    metrics["simulated_s"] = float(setup.reference.steps * scenario.timestep)
    metrics["realtime_factor"] = {name: metrics["simulated_s"] / w
                                  for name, w in metrics["wall_s"].items()}
    metrics["stored_every_steps"] = scenario.record_every

    def finish():
        from optdesign.sim.torque.figures import scenario_figures
        from optdesign.sim.torque.report import write_report

        write_report(out, metrics, scenario_figures(setup, runs, out))

    return Outcome(metrics, finish)


def _bar(enabled: bool, desc: str, total: int):
    if not enabled:
        return None
    import sys

    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", unit_scale=True, leave=False)
