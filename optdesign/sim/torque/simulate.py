"""The closed loop: controller (Pinocchio model) + plant (MuJoCo) at the control rate.

Each step: measure ``(q, q̇)`` and the skin's force on the probe (the F/T sensor) from the
plant, update the controller's model, compute the torques, step the plant. Every step is
recorded (``t, q, dq, tau, x, x_des, f_contact``: the format of ``trajectory.npz``,
:mod:`optdesign.sim.trajectory`). A run that diverges (a non-finite state, a joint speed above
``max_speed``, or MuJoCo's warning of a non-finite control or acceleration, after which it
zeroes the controls or resets the state) stops with :class:`SimulationDiverged`, naming the
time and the state; no result of it is written.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optdesign.errors import OptdesignError
from optdesign.kinematics.rotations import quaternions
from optdesign.sim.trajectory import Trajectory

#: Joint speed [rad/s] (or [m/s] for the axis) above which a run is taken as diverged:
#: about 4× the Panda's joint speed limits (2.2–2.6 rad/s).
MAX_SPEED = 10.0


#: MuJoCo's warnings that a step left the physical range (it then zeroes the controls or
#: resets the state to the model's reference, which a speed bound alone would not see).
_UNSTABLE = {"non-finite control": "mjWARN_BADCTRL", "non-finite acceleration": "mjWARN_BADQACC",
             "non-finite position": "mjWARN_BADQPOS", "non-finite velocity": "mjWARN_BADQVEL"}


def _warnings(data):
    """``(name, counter)`` of MuJoCo's instability warnings of ``data`` (live views)."""
    import mujoco

    return [(why, data.warning[getattr(mujoco.mjtWarning, w)]) for why, w in _UNSTABLE.items()]


def _check(warnings, t, q, dq):
    """Raise :class:`SimulationDiverged` if one of MuJoCo's ``warnings`` was counted."""
    for why, w in warnings:
        if w.number:
            raise SimulationDiverged(t, q.copy(), dq.copy(), f"MuJoCo: {why}")


class SimulationDiverged(OptdesignError):
    """A simulation left the physical range (module docstring)."""

    def __init__(self, t: float, q: np.ndarray, dq: np.ndarray, why: str):
        self.t, self.q, self.dq = t, q, dq
        super().__init__(
            f"simulation diverged at t = {t:.3f} s ({why}); q = "
            + np.array2string(q, precision=4) + ", dq = " + np.array2string(dq, precision=3)
            + ". Gains too high for the 1 kHz step, or a reference the robot cannot follow;"
            " no results were written")


@dataclass(kw_only=True)
class TorqueTrajectory(Trajectory):
    """A recorded run of the torque loop (the shared arrays of :mod:`optdesign.sim.trajectory`).

    Attributes:
        tau: (N, n) applied joint torques [N m; the axis in N].
        f_contact: (N, 3) the skin's force on the probe in the probe frame [N] (z along the
            probe axis, so a push into the patient reads negative).
        tau_null: (N, n) the null-space torque.
        k_jla: (N, 7) the joint-limit avoidance weights where it ran, else None.
        depth: (N,) the force loop's set-point offset along the probe axis [m].
        reflex_t: The time the joint-limit reflex stopped the robot [s], or None.
        force_phase: (N,) the explicit force law's phase (0 none wanted, 1 approach, 2
            force control), where the compiled loop ran.
        f_ref: (N,) the wanted push of the step [N] (the ramp after the touch; 0: none).
        contacts: MuJoCo's contacts of the run (:attr:`.plant.Plant.contacts`).
        link_contacts: (N,) the number of MuJoCo's contacts at each step (links with chest
            or table, probe with table), where the compiled loop ran.
    """

    tau: np.ndarray
    f_contact: np.ndarray
    tau_null: np.ndarray
    k_jla: np.ndarray | None
    depth: np.ndarray
    reflex_t: float | None = None
    force_phase: np.ndarray | None = None
    f_ref: np.ndarray | None = None
    contacts: dict | None = None
    link_contacts: np.ndarray | None = None

    def extra_arrays(self) -> dict[str, np.ndarray]:
        """``tau``, ``f_contact``, ``tau_null``, ``depth`` and ``k_jla`` where it ran."""
        out = {"tau": self.tau, "f_contact": self.f_contact, "tau_null": self.tau_null,
               "depth": self.depth}
        if self.k_jla is not None:
            out["k_jla"] = self.k_jla
        if self.force_phase is not None:
            out["force_phase"], out["f_ref"] = self.force_phase, self.f_ref
        if self.link_contacts is not None:
            out["link_contacts"] = self.link_contacts
        return out


def _redundant_loop(plant, model, controller, reference, max_speed, progress, arrays):
    """The fully redundant mode's loop with one compiled step per control period.

    :func:`.kernels.redundant_step` does the force loop, the control law, the skin contact
    and the records in one call; the same equations and order as the general loop in
    :func:`run` (tested equal): ``mj_step1`` (the plant's kinematics at the state), the
    model at the measured state, the step, ``mj_step2``.
    """
    import mujoco
    import pinocchio as pin

    from optdesign.sim.torque.kernels import STATE_SIZE, pack_step_parameters, redundant_step

    Q, DQ, TAU, TN, P, Rm, F, depth = arrays
    N, n, dt = reference.steps, model.nq, reference.dt
    refs = np.hstack([reference.p, reference.R.reshape(-1, 9), reference.v, reference.q_ref,
                      reference.f_d[:, None]])
    g, fl = controller.gains, controller.force
    m, d = plant.model, plant.data
    skin = plant._skin if plant.skin_on else np.zeros(5)  # k = 0: no skin
    chest = plant._chest if plant.skin_on else np.ones(7)
    par = pack_step_parameters(controller.packed_gains(), g.damping == "velocity_error",
                               np.array([fl.k_f, fl.max_depth, fl.release_time, dt]), skin,
                               chest, m.actuator_ctrlrange, fl.explicit_parameters(),
                               g.singular)
    state = np.zeros(STATE_SIZE)
    state[0] = controller.depth
    rec = np.zeros((N, 4 * n + 18))
    ncon = np.zeros(N, dtype=np.int32)
    pm, pd, frame = model.model, model.data, model.frame
    lwa = pin.LOCAL_WORLD_ALIGNED
    jac, nle, oMf = pin.computeFrameJacobian, pin.nonLinearEffects, pd.oMf
    step1, step2 = mujoco.mj_step1, mujoco.mj_step2
    body = plant.body
    xpos, xmat, wrench = plant._xpos, plant._xmat, plant._wrench
    cvel, body_com = d.cvel[body], d.xipos[body]
    root_com = d.subtree_com[m.body_rootid[body]]
    ctrl, qpos, qvel = d.ctrl, d.qpos, d.qvel
    warnings = _warnings(d)
    for i in range(N):
        q, dq = qpos, qvel  # views: read before mj_step2 changes them
        step1(m, d)
        J = jac(pm, pd, q, frame, lwa)
        tau_comp = nle(pm, pd, q, dq)
        if d.ncon:
            ncon[i] = d.ncon
            plant.note_contacts(i * dt)
        redundant_step(J, oMf[frame].homogeneous, q, dq, tau_comp, refs, i, par, state,
                       xpos, xmat, cvel, root_com, body_com, ctrl, wrench, rec)
        step2(m, d)
        _check(warnings, i * dt, q, dq)
        if i % 10 == 0 and not (np.isfinite(dq).all() and np.abs(dq).max() < max_speed):
            q, dq = q.copy(), dq.copy()
            why = "non-finite state" if not np.isfinite(dq).all() else (
                f"joint speed {np.abs(dq).max():.1f} > {max_speed}")
            raise SimulationDiverged(i * dt, q, dq, why)
        if progress is not None and i % 1000 == 999:
            progress(i + 1)
    controller.depth = float(state[0])
    plant.push = float(state[1])
    Q[:], DQ[:] = rec[:, :n], rec[:, n:2 * n]
    P[:], Rm[:] = rec[:, 2 * n:2 * n + 3], rec[:, 2 * n + 3:2 * n + 12].reshape(N, 3, 3)
    TN[:], TAU[:] = rec[:, 2 * n + 12:3 * n + 12], rec[:, 3 * n + 12:4 * n + 12]
    F[:], depth[:] = rec[:, 4 * n + 12:4 * n + 15], rec[:, 4 * n + 15]
    phase, f_ref = rec[:, 4 * n + 16], rec[:, 4 * n + 17]
    controller.last_null = TN[-1]
    x = np.hstack([P, quaternions(Rm)])
    x_des = np.hstack([reference.p, quaternions(reference.R)])
    f_probe = np.einsum("nji,nj->ni", Rm, F)
    return TorqueTrajectory(t=reference.t, q=Q, dq=DQ, tau=TAU, x=x, x_des=x_des,
                            f_contact=f_probe, tau_null=TN, k_jla=None, depth=depth,
                            joint_names=list(model.joint_names), force_phase=phase,
                            f_ref=f_ref, contacts=dict(plant.contacts), link_contacts=ncon)


def run(plant, model, controller, reference, q0: np.ndarray, *, max_speed: float = MAX_SPEED,
        reflex_margin: float | None = None, progress=None) -> TorqueTrajectory:
    """Simulate ``reference.steps`` control steps from ``q0`` at rest.

    Args:
        plant: The :class:`~.plant.Plant`.
        model: The controller's :class:`~.model.ControllerModel`.
        controller: The :class:`~.controller.Controller`.
        reference: The :class:`~.references.Reference` (its length sets the run's).
        q0: Start configuration.
        max_speed: Divergence bound on the joint speeds.
        reflex_margin: If given, the robot's joint-limit reflex [rad]: when a joint comes
            within this margin of its mechanical limit the robot stops, brakes engaged, for
            the rest of the run (the Franka aborts the motion on a joint-limit violation);
            the time is :attr:`TorqueTrajectory.reflex_t`.
        progress: Optional callable ``(done_steps)`` called every 1000 steps.

    Raises:
        SimulationDiverged: See the module docstring.
    """
    N, n, dt = reference.steps, model.nq, reference.dt
    if abs(plant.model.opt.timestep - dt) > 1e-12:
        raise ValueError(f"reference step {dt} s differs from the plant's "
                         f"{plant.model.opt.timestep} s")
    plant.reset(q0)
    Q, DQ, TAU, TN = (np.zeros((N, n)) for _ in range(4))
    P, Rm, F = np.empty((N, 3)), np.empty((N, 3, 3)), np.zeros((N, 3))
    depth = np.empty(N)
    K = np.zeros((N, n - 1)) if controller.jla is not None else None
    rp, rR, rv, rq, rf = reference.p, reference.R, reference.v, reference.q_ref, reference.f_d
    data = plant.data
    arm_only = controller.mode != "redundant"
    warnings = _warnings(data)
    if not arm_only and reflex_margin is None:
        return _redundant_loop(plant, model, controller, reference, max_speed, progress,
                               (Q, DQ, TAU, TN, P, Rm, F, depth))
    reflex_t = None
    if reflex_margin is not None:
        lo = plant.model.jnt_range[:, 0] + reflex_margin
        hi = plant.model.jnt_range[:, 1] - reflex_margin
    for i in range(N):
        if reflex_t is not None:  # braked: the state holds
            Q[i], DQ[i], TAU[i], P[i], Rm[i], F[i] = Q[i - 1], 0.0, 0.0, P[i - 1], Rm[i - 1], \
                F[i - 1]
            depth[i] = depth[i - 1]
            continue
        q = data.qpos.copy()
        dq = data.qvel.copy()
        st = model.update(q, dq)
        tau = controller.torque(q, dq, st, rp[i], rR[i], rv[i], rq[i], rf[i], plant.push, dt)
        plant.step(tau)
        _check(warnings, i * dt, q, dq)
        Q[i], DQ[i], TAU[i] = q, dq, data.actuator_force
        P[i], Rm[i], F[i] = st.p, st.R, plant.force
        if arm_only:
            TN[i, 1:] = controller.last_null
            if K is not None:
                K[i] = controller.last_k_jla
        else:
            TN[i] = controller.last_null
        depth[i] = controller.depth
        if reflex_margin is not None and ((q < lo) | (q > hi)).any():
            reflex_t = i * dt
        if i % 10 == 0 and not (np.isfinite(dq).all() and np.abs(dq).max() < max_speed):
            why = "non-finite state" if not np.isfinite(dq).all() else (
                f"joint speed {np.abs(dq).max():.1f} > {max_speed}")
            raise SimulationDiverged(i * dt, q, dq, why)
        if progress is not None and i % 1000 == 999:
            progress(i + 1)
    x = np.hstack([P, quaternions(Rm)])
    x_des = np.hstack([reference.p, quaternions(reference.R)])
    f_probe = np.einsum("nji,nj->ni", Rm, F)  # Rᵀ F: the skin's force in the probe frame
    names = list(model.joint_names)
    return TorqueTrajectory(t=reference.t, q=Q, dq=DQ, tau=TAU, x=x, x_des=x_des,
                            f_contact=f_probe, tau_null=TN, k_jla=K, depth=depth,
                            joint_names=names, reflex_t=reflex_t,
                            contacts=dict(plant.contacts))
