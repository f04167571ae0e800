"""Velocity-level simulation of cooperative (hands-on) guidance with virtual fixtures.

The loop of thesis Fig. 5.4, one compiled kernel (:func:`_kernel`):

* outer admittance loop at ``rate`` (200 Hz as in the thesis, §5.9): pose of the TCP and its
  Jacobian (:func:`optdesign.kinematics.numeric.fk_jacobian`), the fixture's target and
  projectors (static; cone, eq. 5.25; spline, eqs. 5.27–5.30), errors (eqs. 5.10–5.15),
  boundaries (eqs. 5.16, 5.17, 5.23, 5.24), the compensated admittance law (eqs. 5.19–5.22)
  and the inversion (exact ``J⁻¹``, DLS eqs. 6.28/6.34, adjoint eqs. 6.40–6.66);
* inner joint-velocity loop (the servo driver; 1538 Hz in the thesis): modelled as a
  first-order lag ``τ q̈ = q̇_c − q̇`` on the commanded rates, integrated exactly over each
  outer period for a command held constant (``q̇(t) = q̇_c + (q̇₀ − q̇_c) e^{−t/τ}``). The
  command is first scaled down uniformly (direction kept) so that no joint exceeds its
  velocity limit. The joint position limits are mechanical stops, enforced as a real
  robot's are: a joint that reaches its limit during a period stops there — its position is
  clamped to the limit and the component of its velocity (lag state) that drives it further
  is set to zero — so the recorded ``q`` never leaves ``[lower, upper]``; a command back into
  the range moves it off the stop again. Every cycle records which joints are at a stop
  (:attr:`AdmittanceTrajectory.at_limit`, a bit mask), so the runner can report the hits and mark
  the claims a stopped joint invalidates;
* the operator (:class:`Operator`): a push of scripted magnitude along the fixture's
  intended direction (its first virtual unit, for a trajectory the current tangent; a moment
  for a rotational fixture) plus seeded disturbances — white noise low-pass filtered with
  time constant ``τ_d`` — on all six force/torque components, so a run repeats exactly for a
  given seed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numba as nb
import numpy as np

from optdesign.errors import InputError
from optdesign.kinematics.numeric import fk_jacobian
from optdesign.kinematics.rotations import quaternion
from optdesign.sim.admittance.admittance import (
    boundary_factor_u,
    check_gains,
    compensated_velocity,
    pose_error,
    volume_factor_v,
)
from optdesign.sim.admittance.fixtures import (
    MODE_CONE,
    MODE_SPLINE,
    Fixture,
    compliance,
    projector_u,
)
from optdesign.sim.admittance.inversion import (
    INV_ADJOINT,
    INV_ADJOINT_GENERAL,
    INV_DLS,
    INVERSIONS,
    adjoint_general,
    adjoint_wrist,
    dls,
    manipulability,
    nakamura_damping,
)
from optdesign.sim.admittance.spline import closest_s, point_tangent
from optdesign.sim.trajectory import Trajectory


@dataclass(frozen=True)
class Law:
    """Admittance and compensation settings (thesis eqs. 5.6–5.23).

    Attributes:
        c_U: Diagonal of C_U (eq. 5.7), or a scalar, in [0, 1].
        c_V: Diagonal of C_V, or a scalar, in [0, 1].
        gain_force: λ_f of Λ [m/(N s)].
        gain_torque: λ_τ of Λ [rad/(N m s)].
        compensation: ``none``, ``manual``, ``autonomous`` or ``combined``.
        k_d: Manual gain (eq. 5.19).
        k_V: Autonomous gain [1/s] (eq. 5.22).
        threshold_p: Combined mode's position threshold [m] (§5.10).
        threshold_r: Combined mode's orientation threshold [rad].
    """

    c_U: object = 1.0
    c_V: object = 0.0
    gain_force: float = 0.005
    gain_torque: float = 0.1
    compensation: str = "autonomous"
    k_d: float = 0.9
    k_V: float = 5.0
    threshold_p: float = 0.002
    threshold_r: float = 0.02


@dataclass(frozen=True)
class Inversion:
    """Inverse differential kinematics (thesis ch. 6).

    Attributes:
        method: ``exact`` (J⁻¹ by LU), ``dls``, ``adjoint`` (PA10 wrist factorisation) or
            ``adjoint_general`` (SVD fallback).
        w_t: Nakamura's manipulability threshold (eq. 6.34).
        lambda0: Damping at the singularity λ₀ (eq. 6.34).
        thd_max: θ̇_max of eq. 6.52 [rad/s].
        v_max: v_max of eq. 6.52 [mixed m/s, rad/s].
        eps_s: Singularity threshold (|s5| for ``adjoint``, |det J| for the fallback).
        tol_b: Type-B tolerance (see :func:`~.inversion.adjoint_wrist`).
    """

    method: str = "adjoint"
    w_t: float = 0.02
    lambda0: float = 0.001
    thd_max: float = 1.0
    v_max: float = 0.05
    eps_s: float = 1e-6
    tol_b: float = 0.02


@dataclass(frozen=True)
class Operator:
    """The scripted, seeded operator (module docstring).

    Attributes:
        push: Magnitude of the intended push [N] (a moment [N m] for rotational fixtures).
        period: Period of the back-and-forth pattern [s]; the sign of the push follows
            ``tanh(sharpness · sin(2π t/period + phase))``.
        phase: Phase of the pattern [rad].
        sharpness: How square the pattern is.
        force_noise: Standard deviation of the filtered force disturbance [N].
        torque_noise: Standard deviation of the filtered torque disturbance [N m].
        noise_tau: Time constant τ_d of the disturbance's low-pass filter [s].
        seed: Seed of the disturbances.
        hold: Seconds at the start without a push (the operator grips the handle).
    """

    push: float = 10.0
    period: float = 20.0
    phase: float = 0.0
    sharpness: float = 3.0
    force_noise: float = 1.0
    torque_noise: float = 0.05
    noise_tau: float = 0.2
    seed: int = 1
    hold: float = 0.5

    def profile(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(push(t), disturbance(t))``: the scalar push (N,) and the 6-D disturbance (N, 6).

        Args:
            t: Sample times [s], uniformly spaced.
        """
        s = np.tanh(self.sharpness * np.sin(2 * np.pi * t / self.period + self.phase))
        s = s / np.tanh(self.sharpness)
        push = self.push * s * (t >= self.hold)
        rng = np.random.default_rng(self.seed)
        dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
        a = math.exp(-dt / self.noise_tau)
        w = rng.standard_normal((len(t), 6)) * math.sqrt(1 - a * a)
        d = np.empty_like(w)
        acc = np.zeros(6)
        for k in range(len(t)):
            acc = a * acc + w[k]
            d[k] = acc
        d[:, :3] *= self.force_noise
        d[:, 3:] *= self.torque_noise
        return push, d


@dataclass(kw_only=True)
class AdmittanceTrajectory(Trajectory):
    """One simulated run of the admittance loop (arrays of :func:`simulate`).

    The shared arrays are :class:`optdesign.sim.trajectory.Trajectory`'s; ``x``, ``x_des``
    are the TCP and its nearest allowed pose on the fixture.

    Attributes:
        f_op: (N, 6) operator force/torque [N, N m].
        e_V: (N, 6) error across U [m, rad].
        xdot: (N, 6) commanded twist.
        det: (N,) det J.
        relation: (N,) velocity relation of the adjoint methods (0 regular, 1 restricted,
            2 type A, 3 type B).
        comp_mode: (N,) compensation applied (0 none, 1 manual, 2 autonomous).
        s_hat: (N,) arc length of the closest point of a trajectory fixture [m].
        at_limit: (N,) bit mask of the joints at a position limit in ``q[k]``: bit 2i set,
            joint i is at its lower stop; bit 2i+1, at its upper stop (see
            :func:`limit_hits`).
        wall_time: seconds spent in the kernel.
    """

    f_op: np.ndarray
    e_V: np.ndarray
    xdot: np.ndarray
    det: np.ndarray
    relation: np.ndarray
    comp_mode: np.ndarray
    s_hat: np.ndarray
    at_limit: np.ndarray
    wall_time: float

    def extra_arrays(self) -> dict[str, np.ndarray]:
        """``f_op``, ``e_V``, ``relation`` and ``at_limit`` (the file's own arrays)."""
        return {"f_op": self.f_op, "e_V": self.e_V, "relation": self.relation,
                "at_limit": self.at_limit}


@nb.njit(cache=True)
def _rotvec_apply(w, R):  # pragma: no cover - compiled
    """``exp([w]×) R``."""
    th = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    if th < 1e-15:
        return R.copy()
    k = w / th
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    E = np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * (K @ K)
    return E @ R


@nb.njit(cache=True)
def _kernel(P, tip, prismatic, q0, dt, N, tau, vlim, q_lo, q_hi,
            mode, D, p_tar0, R_tar, r_U, mu_U, r_V, mu_V, n_V, mu_E, cone_axis, cone_tan,
            ctrl, t_knots, L_spline,
            intent, intent_torque, push, dist,
            c_U, c_V, gain, comp, k_d, k_V, thr_p, thr_r,
            inv, w_t, lam0, thd_max, v_max, eps_s, tol_b):  # pragma: no cover - compiled
    n = q0.shape[0]
    Q = np.empty((N, n))
    DQ = np.empty((N, n))
    X = np.empty((N, 7))
    XD = np.empty((N, 7))
    F = np.empty((N, 6))
    EV = np.empty((N, 6))
    XDOT = np.empty((N, 6))
    DET = np.empty(N)
    REL = np.zeros(N, dtype=np.int64)
    CM = np.zeros(N, dtype=np.int64)
    SH = np.zeros(N)
    AT = np.zeros(N, dtype=np.int64)
    T = np.empty((4, 4))
    J = np.empty((6, n))
    tmp = np.empty((4, 4))
    axes = np.empty((n, 3))
    origins = np.empty((n, 3))
    q = q0.copy()
    dq = np.zeros(n)
    sigma = 1.0
    a = math.exp(-dt / tau)
    P_U0 = projector_u(D)
    p_tar = p_tar0.copy()
    q_prev = np.array([1.0, 0.0, 0.0, 0.0])
    qd_prev = np.array([1.0, 0.0, 0.0, 0.0])
    for k in range(N):
        fk_jacobian(P, tip, prismatic, q, T, J, tmp, axes, origins)
        p = T[:3, 3].copy()
        R = T[:3, :3].copy()
        # -- fixture: target and projectors
        P_U = P_U0
        u_int = intent.copy()
        if mode == MODE_SPLINE:
            win = 0.02 if k > 0 else 0.0          # warm start: ±20 mm of the last ŝ
            s_hat = closest_s(ctrl, t_knots, L_spline, p, 1e-9, SH[k - 1] if k > 0 else -1.0,
                              win)                                         # eq. 5.27
            p_tar, l_tan = point_tangent(ctrl, t_knots, L_spline, s_hat)   # eqs. 5.26, 5.29
            Dk = np.zeros((6, 1))
            Dk[:3, 0] = l_tan
            P_U = projector_u(Dk)
            u_int = l_tan
            SH[k] = s_hat
        e = pose_error(p_tar, R_tar, p, R)                                 # eqs. 5.10, 5.13
        P_V = np.eye(6) - P_U
        e_V = P_V @ e                                                      # eq. 5.14
        d_U = P_U @ e                                                      # eq. 5.15
        # -- operator
        gam = dist[k].copy()
        if intent_torque:
            for i in range(3):
                gam[3 + i] += push[k] * u_int[i]
        else:
            for i in range(3):
                gam[i] += push[k] * u_int[i]
        # -- boundaries
        cU = c_U.copy()
        cV = c_V.copy()
        if mode == MODE_SPLINE:
            along = gam[0] * u_int[0] + gam[1] * u_int[1] + gam[2] * u_int[2]
            room = (L_spline - SH[k]) if along > 0 else SH[k]
            fu = boundary_factor_u(room / mu_U, False)                     # eq. 5.16 on the arc
        else:
            nd = math.sqrt(np.sum(d_U * d_U))
            fu = boundary_factor_u((r_U - nd) / mu_U, np.dot(gam, d_U) > 0.0)  # eq. 5.16
        if mu_E > 0.0:
            ne = math.sqrt(np.sum(e_V * e_V))
            if ne <= mu_E:
                fu = min(fu, ne / mu_E)                                    # eq. 5.23
        cU *= fu
        e_comp = e_V.copy()
        rV = r_V
        if mode == MODE_CONE:
            ax_dist = -(d_U[0] * cone_axis[0] + d_U[1] * cone_axis[1] + d_U[2] * cone_axis[2])
            rV = ax_dist * cone_tan if ax_dist >= 0.0 else 0.0             # eq. 5.24
        if rV < 1e300:
            dv = math.sqrt(e_V[0] ** 2 + e_V[1] ** 2 + e_V[2] ** 2)
            outward = (gam[0] * e_V[0] + gam[1] * e_V[1] + gam[2] * e_V[2]) < 0.0
            fv = volume_factor_v(c_V[0], dv, rV, mu_V, n_V, outward)       # eq. 5.17
            for i in range(3):
                cV[i] = fv
            scale = max(0.0, 1.0 - rV / dv) if dv > 0 else 0.0
            for i in range(3):
                e_comp[i] = e_V[i] * scale        # inside the volume there is no error
        if mode == MODE_CONE:
            ep = e[:3]
            nep = math.sqrt(np.sum(ep * ep))
            Dk = np.zeros((6, 1))
            if nep > 1e-9:
                Dk[:3, 0] = ep / nep                                       # S^l = {e_p}
            else:
                Dk[:3, 0] = cone_axis
            P_U = projector_u(Dk)                                          # P̃_U of eq. 5.25
        xdot, cm = compensated_velocity(gam, P_U, e_comp, cU, cV, gain, comp, k_d, k_V,
                                        thr_p, thr_r)
        # -- inversion
        det = 0.0
        rel = 0
        if inv == INV_DLS:
            w = manipulability(J)                                          # eq. 6.33
            lam = nakamura_damping(w, w_t, lam0)                           # eq. 6.34
            qc = dls(J, xdot, lam)                                         # eq. 6.28
            det = np.linalg.det(J)
        elif inv == INV_ADJOINT:
            r = p - origins[n - 1]
            qc, sigma, rel, det = adjoint_wrist(J, q, r, xdot, sigma, thd_max, v_max, eps_s,
                                                tol_b)
        elif inv == INV_ADJOINT_GENERAL:
            qc, sigma, rel, det = adjoint_general(J, xdot, sigma, thd_max, v_max, eps_s,
                                                  eps_s)
        else:
            qc = np.linalg.solve(J, xdot)
            det = np.linalg.det(J)
        # -- record the sample
        qq = quaternion(R)
        if np.dot(qq, q_prev) < 0:
            qq = -qq
        q_prev = qq
        Rd = _rotvec_apply(e_comp[3:], R)
        qd = quaternion(Rd)
        if np.dot(qd, qd_prev) < 0:
            qd = -qd
        qd_prev = qd
        for i in range(3):
            X[k, i] = p[i]
            XD[k, i] = p[i] + e_comp[i]
        for i in range(4):
            X[k, 3 + i] = qq[i]
            XD[k, 3 + i] = qd[i]
        Q[k] = q
        DQ[k] = dq
        F[k] = gam
        EV[k] = e_comp
        XDOT[k] = xdot
        DET[k] = det
        REL[k] = rel
        CM[k] = cm
        bits = 0
        for i in range(n):
            if q[i] <= q_lo[i]:
                bits |= 1 << (2 * i)
            elif q[i] >= q_hi[i]:
                bits |= 1 << (2 * i + 1)
        AT[k] = bits
        # -- inner loop: velocity limits, first-order lag, exact integration
        smax = 0.0
        for i in range(n):
            smax = max(smax, abs(qc[i]) / vlim[i])
        if smax > 1.0:
            qc = qc / smax
        for i in range(n):
            q[i] = q[i] + qc[i] * dt + (dq[i] - qc[i]) * tau * (1.0 - a)
            dq[i] = qc[i] + (dq[i] - qc[i]) * a
            # -- mechanical stops: the joint stops at its limit
            if q[i] >= q_hi[i]:
                q[i] = q_hi[i]
                if dq[i] > 0.0:
                    dq[i] = 0.0
            elif q[i] <= q_lo[i]:
                q[i] = q_lo[i]
                if dq[i] < 0.0:
                    dq[i] = 0.0
    return Q, DQ, X, XD, F, EV, XDOT, DET, REL, CM, SH, AT


def simulate(robot, tip: np.ndarray, q0, fixture: Fixture, law: Law, inversion: Inversion,
             operator: Operator, duration: float, velocity_limits, rate: float = 200.0,
             lag: float = 0.01) -> AdmittanceTrajectory:
    """Run the cooperative loop (module docstring) and return its samples.

    Args:
        robot: A :class:`~optdesign.robots.Robot` (its placements are used).
        tip: Pose of the TCP in the last joint's frame (4×4), e.g. ``robot.geometry.flange``
            for the flange or ``robot.geometry.tip`` for the probe point C.
        q0: Initial configuration [rad], shape (n,).
        fixture: The virtual fixture.
        law: Admittance and compensation settings.
        inversion: Inverse kinematics settings.
        operator: The scripted operator.
        duration: Simulated time [s].
        velocity_limits: Joint velocity limits [rad/s], shape (n,), all > 0.
        rate: Admittance loop rate [Hz] (200 in the thesis).
        lag: Time constant τ of the inner joint-velocity loop [s].

    The joints stop at ``robot.lower`` / ``robot.upper`` (module docstring); q0 must lie
    within them.

    Raises:
        InputError: A velocity limit <= 0, a bad shape, q0 outside the joint limits, or
            settings out of range.
    """
    n = robot.nq
    q0 = robot.check_q(np.asarray(q0, float), limits=True)
    vlim = np.asarray(velocity_limits, dtype=float)
    if vlim.shape != (n,) or not np.isfinite(vlim).all():
        raise InputError(f"velocity_limits must be {n} finite values, got {velocity_limits!r}")
    if (vlim <= 0).any():
        i = int(np.flatnonzero(vlim <= 0)[0])
        raise InputError(f"velocity limit of joint {i} ({robot.joint_names[i]}) is "
                         f"{vlim[i]!r} rad/s; it must be positive")
    if not (rate > 0 and duration > 0 and lag > 0):
        raise InputError(f"rate, duration and lag must be positive (got {rate}, {duration}, "
                         f"{lag})")
    if inversion.method not in INVERSIONS:
        raise InputError(f"inversion {inversion.method!r} is not one of {list(INVERSIONS)}")
    if inversion.method == "adjoint" and n != 6:
        raise InputError("the factorised adjoint method is written for the PA10-6C's 6-joint "
                         "spherical wrist; use 'adjoint_general'")
    if n != 6:
        raise InputError(f"the cooperative simulator inverts a square 6×6 Jacobian; {robot.name}"
                         f" has {n} joints")
    comp = check_gains(law.compensation, law.k_d, law.k_V, law.threshold_p, law.threshold_r)
    if not (law.gain_force > 0 and law.gain_torque > 0):
        raise InputError("the admittance gains λ_f, λ_τ must be positive")
    if not (inversion.thd_max > 0 and inversion.v_max > 0 and inversion.w_t > 0
            and inversion.lambda0 >= 0):
        raise InputError("θ̇_max, v_max and w_t must be positive, λ₀ >= 0 (eqs. 6.34, 6.52)")
    dt = 1.0 / rate
    N = int(round(duration * rate))
    t = np.arange(N) * dt
    push, dist = operator.profile(t)
    intent, torque = fixture.intent()
    D = fixture.D if fixture.kind != "cone" else np.zeros((6, 1))
    if fixture.kind == "cone":
        D[:3, 0] = fixture.cone_axis
    spl = fixture.spline
    ctrl = spl.ctrl if spl is not None else np.zeros((5, 3))
    tk = spl.t_knots if spl is not None else np.zeros(2)
    L = spl.length if spl is not None else 1.0
    gain = np.array([law.gain_force] * 3 + [law.gain_torque] * 3)
    r_V = fixture.r_V if math.isfinite(fixture.r_V) else 1e301
    if fixture.kind == "cone":
        r_V = 0.0  # replaced every cycle by eq. 5.24
    r_U = fixture.r_U if math.isfinite(fixture.r_U) else 1e301
    inv = INVERSIONS.index(inversion.method)
    t0 = time.perf_counter()
    out = _kernel(np.ascontiguousarray(robot.geometry.placements), np.ascontiguousarray(tip),
                  robot.geometry.prismatic, q0, dt, N, lag, vlim,
                  np.ascontiguousarray(robot.lower, dtype=float),
                  np.ascontiguousarray(robot.upper, dtype=float),
                  fixture.mode, np.ascontiguousarray(D), fixture.p_tar,
                  np.ascontiguousarray(fixture.R_tar), r_U, fixture.mu_U, r_V, fixture.mu_V,
                  fixture.n_V, fixture.mu_E, np.asarray(fixture.cone_axis, float),
                  math.tan(fixture.cone_half_angle), ctrl, tk, L,
                  np.ascontiguousarray(intent), torque, push, dist,
                  compliance(law.c_U, "c_U"), compliance(law.c_V, "c_V"), gain, comp,
                  law.k_d, law.k_V, law.threshold_p, law.threshold_r,
                  inv, inversion.w_t, inversion.lambda0, inversion.thd_max, inversion.v_max,
                  inversion.eps_s, inversion.tol_b)
    wall = time.perf_counter() - t0
    Q, DQ, X, XD, F, EV, XDOT, DET, REL, CM, SH, AT = out
    return AdmittanceTrajectory(t=t, q=Q, dq=DQ, x=X, x_des=XD, f_op=F, e_V=EV, xdot=XDOT,
                                det=DET, relation=REL, comp_mode=CM, s_hat=SH, at_limit=AT,
                                joint_names=list(robot.joint_names), wall_time=wall)


def limit_hits(tr: AdmittanceTrajectory) -> list[dict]:
    """The joints of a run that reached a position limit, in the order of their first hit.

    Args:
        tr: The run.

    Returns:
        One ``{"joint", "index", "side", "first_time_s", "cycles_at_limit"}`` per joint
        that was at a stop in some cycle (``side``: ``lower`` or ``upper``, of its first hit);
        empty when the run stayed inside the limits.
    """
    hits = []
    for i, name in enumerate(tr.joint_names):
        side = (tr.at_limit >> (2 * i)) & 3
        at = side != 0
        if not at.any():
            continue
        k = int(np.flatnonzero(at)[0])
        hits.append({"joint": name, "index": i, "side": "lower" if side[k] == 1 else "upper",
                     "first_time_s": float(tr.t[k]), "cycles_at_limit": int(at.sum())})
    return sorted(hits, key=lambda h: h["first_time_s"])
