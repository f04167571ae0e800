"""Compiled inner-loop pieces of the controllers (the 1 kHz loop's hot spots).

:func:`projected` is ``ℵ τ`` of :func:`.laws.null_projector` without forming ℵ:
``τ − Jᵀ (J Jᵀ)⁻¹ J τ``; ``tests/test_sim_torque.py`` checks it against the readable
version away from singularities, and that it stays finite at one.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from optdesign.sim.torque.skin import skin_kernel

#: Near a singularity ``J Jᵀ`` loses its inverse and ℵ is not defined; the projector then
#: uses ``(J Jᵀ + λ² I)⁻¹`` (damped least squares with variable damping): λ² grows from 0
#: at the smallest Cholesky pivot ``ε²`` (``SINGULAR_SIGMA²`` by default) to ``λ_max²``
#: (``SINGULAR_DAMPING²``) at 0. The smallest pivot is at least σ_min(J)², so the
#: projector turns robust only where σ_min < ε; how far below depends on the lost task
#: direction's share of J's last rows (a lost translation, J's first rows, leaves the pivot
#: at tens of σ_min²). Away from the singularities ℵ is eq. 5's exactly; near one it passes
#: the null-space torque in the direction the task has lost (the joint motion that does not
#: move the probe), which the task's stiffness no longer holds.
SINGULAR_SIGMA = 0.01     # ε [m or rad] (the default; a scenario may set its own)
SINGULAR_DAMPING = 0.01   # λ_max [m or rad] (the default)


@nb.njit(cache=True)
def _cholesky(A, lam2):  # pragma: no cover - compiled
    """``(L, smallest pivot)`` of ``A + lam2 I = L Lᵀ`` (pivots clamped at 0)."""
    m = A.shape[0]
    L = np.zeros((m, m))
    low = np.inf
    for r in range(m):
        for c in range(r + 1):
            acc = A[r, c] + (lam2 if r == c else 0.0)
            for k in range(c):
                acc -= L[r, k] * L[c, k]
            if r == c:
                low = min(low, acc)
                L[r, c] = np.sqrt(max(acc, 1e-300))
            else:
                L[r, c] = acc / L[c, c]
    return L, low


@nb.njit(cache=True)
def projected(J, tau, singular):  # pragma: no cover - compiled
    """``ℵ(q) τ = τ − Jᵀ (J Jᵀ)⁻¹ J τ`` (paper 000 eq. 5); ``singular = (ε, λ_max)``.

    Written out for the small sizes of the loop (J is m×n, m ≤ 6): ``J Jᵀ`` by loops and
    solved by Cholesky (it is symmetric positive definite for a J of full row rank); BLAS
    and LAPACK calls cost more than the arithmetic here. Near a singularity (σ_min(J) below
    ε, :data:`SINGULAR_SIGMA` by default) ``J Jᵀ + λ² I`` is solved instead.
    """
    m, n = J.shape
    A = np.empty((m, m))
    b = np.empty(m)
    for r in range(m):
        acc = 0.0
        for k in range(n):
            acc += J[r, k] * tau[k]
        b[r] = acc
        for c in range(r + 1):
            acc = 0.0
            for k in range(n):
                acc += J[r, k] * J[c, k]
            A[r, c] = acc
    L, low = _cholesky(A, 0.0)
    eps2 = singular[0] * singular[0]
    if low < eps2:
        lam2 = singular[1] * singular[1] * (1.0 - max(low, 0.0) / eps2)
        L, low = _cholesky(A, lam2)
    y = np.empty(m)
    for r in range(m):  # L z = b
        acc = b[r]
        for k in range(r):
            acc -= L[r, k] * y[k]
        y[r] = acc / L[r, r]
    for r in range(m - 1, -1, -1):  # Lᵀ y = z
        acc = y[r]
        for k in range(r + 1, m):
            acc -= L[k, r] * y[k]
        y[r] = acc / L[r, r]
    out = tau.copy()
    for k in range(n):
        acc = 0.0
        for r in range(m):
            acc += J[r, k] * y[r]
        out[k] -= acc
    return out


@nb.njit(cache=True)
def rotation_error(R_d, R):  # pragma: no cover - compiled
    """Rotation vector of ``R_d Rᵀ`` in Σ_0 (:func:`.laws.rotation_error`)."""
    E = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            E[a, b] = R_d[a, 0] * R[b, 0] + R_d[a, 1] * R[b, 1] + R_d[a, 2] * R[b, 2]
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    v = np.empty(3)
    v[0] = 0.5 * (E[2, 1] - E[1, 2])
    v[1] = 0.5 * (E[0, 2] - E[2, 0])
    v[2] = 0.5 * (E[1, 0] - E[0, 1])
    s = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if s < 1e-12:
        return v
    return v * (np.arctan2(s, c) / s)


@nb.njit(cache=True)
def _with_null_space(J, F, q, dq, tau_comp, q_ref, K_p_null, K_d_null,
                     singular):  # pragma: no cover - compiled
    """``(τ, τ_ℵ)``: ``τ = Jᵀ F + τ_ℵ + τ_comp`` with the null-space torque of eq. 5.

    ``τ_ℵ`` is the projection (:func:`projected`) of the joint impedance
    ``K_p,ℵ (q_ref − q) − K_d,ℵ q̇``; shared by :func:`redundant_torque` and
    :func:`hybrid_torque`.
    """
    m, n = J.shape
    null = np.empty(n)
    for k in range(n):
        null[k] = K_p_null[k] * (q_ref[k] - q[k]) - K_d_null[k] * dq[k]
    tau_null = projected(J, null, singular)
    tau = np.empty(n)
    for k in range(n):
        acc = 0.0
        for r in range(m):
            acc += J[r, k] * F[r]
        tau[k] = acc + tau_null[k] + tau_comp[k]
    return tau, tau_null


@nb.njit(cache=True)
def redundant_torque(J, p, R, q, dq, tau_comp, p_d, R_d, v_d, q_ref, K_p, K_d, K_p_null,
                     K_d_null, depth, velocity_error, singular):  # pragma: no cover
    """``τ = Jᵀ F + ℵ [K_p,null (q_ref − q) − K_d,null q̇] + τ_comp`` (paper 000 eqs. 3–5).

    The set-point is ``p_d + depth z_p`` (the force loop's offset along the probe axis);
    ``velocity_error`` switches eq. 3's damping from ``−K_d ẋ`` to ``K_d (ẋ_d − ẋ)``;
    ``singular`` is the projector's ``(ε, λ_max)`` (:func:`projected`). Returns ``(τ, τ_ℵ)``.
    """
    m, n = J.shape
    e = np.empty(6)
    for i in range(3):
        e[i] = p_d[i] + depth * R[i, 2] - p[i]
    e[3:] = rotation_error(R_d, R)
    F = np.empty(m)
    for r in range(m):
        xdot = 0.0
        for k in range(n):
            xdot += J[r, k] * dq[k]
        F[r] = K_p[r] * e[r] - K_d[r] * xdot
        if velocity_error:
            F[r] += K_d[r] * v_d[r]
    return _with_null_space(J, F, q, dq, tau_comp, q_ref, K_p_null, K_d_null, singular)


@nb.njit(cache=True)
def hybrid_torque(J, p, R, q, dq, tau_comp, p_d, R_d, v_d, q_ref, K_p, K_d, K_p_null,
                  K_d_null, f_cmd, D_f, velocity_error, singular):  # pragma: no cover
    """:func:`redundant_torque` with explicit force control along the probe axis ``z_p``.

    The translational part of eq. 3, ``K_p (p_d − p) − K_d v``, is projected off ``z_p``
    and ``z_p (f_cmd − D_f z_pᵀ v)`` is added (:mod:`.controller`, ``law = "explicit"``);
    the rotation part and the null space are eqs. 3 and 5. Returns ``(τ, τ_ℵ)``.
    """
    m, n = J.shape
    e = np.empty(6)
    for i in range(3):
        e[i] = p_d[i] - p[i]
    e[3:] = rotation_error(R_d, R)
    F = np.empty(m)
    xd = np.empty(m)
    for r in range(m):
        xdot = 0.0
        for k in range(n):
            xdot += J[r, k] * dq[k]
        xd[r] = xdot
        F[r] = K_p[r] * e[r] - K_d[r] * xdot
        if velocity_error:
            F[r] += K_d[r] * v_d[r]
    fz = F[0] * R[0, 2] + F[1] * R[1, 2] + F[2] * R[2, 2]
    vz = xd[0] * R[0, 2] + xd[1] * R[1, 2] + xd[2] * R[2, 2]
    for i in range(3):
        F[i] += (f_cmd - D_f * vz - fz) * R[i, 2]
    return _with_null_space(J, F, q, dq, tau_comp, q_ref, K_p_null, K_d_null, singular)


#: Entries of the force loop's state in :func:`redundant_step`: offset d [m], measured push
#: [N], phase (0 no force wanted, 1 approach, 2 force control), integral term [N], time since
#: the touch [s], push at the touch [N], wanted force f_r of the step [N], the probe's
#: position along z_p at the touch [m].
STATE_SIZE = 8


def pack_step_parameters(gains: np.ndarray, velocity_error: bool, force_loop: np.ndarray,
                         skin: np.ndarray, chest: np.ndarray, ctrl_range: np.ndarray,
                         explicit: np.ndarray | None = None,
                         singular: tuple[float, float] = (SINGULAR_SIGMA, SINGULAR_DAMPING)
                         ) -> np.ndarray:
    """The constant inputs of :func:`redundant_step` in one array (fewer arguments to pass).

    ``(K_p 6, K_d 6, K_p,null n, K_d,null n, velocity_error, force loop 4, skin 5, chest 7,
    ctrl_range n×2, explicit force law 9, projector's (ε, λ_max) 2)`` (the explicit law from
    :meth:`.controller.ForceLoop.explicit_parameters`; zeros: the setpoint law).
    """
    ex = np.zeros(9) if explicit is None else np.asarray(explicit, dtype=float)
    return np.concatenate([gains, [1.0 if velocity_error else 0.0], force_loop, skin, chest,
                           np.asarray(ctrl_range, dtype=float).ravel(), ex,
                           np.asarray(singular, dtype=float)])


@nb.njit(cache=True)
def redundant_step(J, H, q, dq, tau_comp, refs, i, par, state, site_pos, site_mat, cvel,
                   root_com, body_com, ctrl, wrench, rec):  # pragma: no cover - compiled
    """One 1 kHz step of the fully redundant mode, contact included, for the fast loop.

    The same equations and order as the general loop (:func:`optdesign.sim.torque.simulate.
    run`): the force loop's set-point offset (:meth:`.controller.Controller.update_depth`),
    the torque of :func:`redundant_torque`, the skin's force (:func:`.skin.skin_kernel`) at
    the plant's state after ``mj_step1``. ``refs[i] = (p_d 3, R_d 9, v_d 6, q_ref n, f_d)``;
    ``par`` from :func:`pack_step_parameters`; ``state`` (:data:`STATE_SIZE` entries) is
    updated. The probe's
    velocity is MuJoCo's: ``cvel`` of its body (rotation, then the linear velocity at the
    centre of mass ``root_com`` of its tree) moved to the site. Writes the motor torques into
    ``ctrl`` and the skin's wrench into ``wrench`` (``xfrc_applied`` of the probe body, its
    moment about the body's centre of mass ``body_com``), and
    records row ``i`` of ``rec``: ``q, dq, p, R (9), τ_ℵ, τ applied (clipped), F_skin, d``,
    the force loop's phase and its wanted force of the step (0 where none is wanted).
    """
    n = q.shape[0]
    r = refs[i]
    o = 12 + 2 * n
    velocity_error = par[o] > 0.5
    k_f, max_depth, release, dt = par[o + 1], par[o + 2], par[o + 3], par[o + 4]
    skin = par[o + 5:o + 10]
    chest = par[o + 10:o + 17]
    ctrl_range = par[o + 17:o + 17 + 2 * n]
    x = o + 17 + 2 * n
    explicit = par[x] > 0.5
    singular = par[x + 9:x + 11]
    f_d = r[18 + n]
    d = state[0]
    R = np.empty((3, 3))
    p = np.empty(3)
    for a in range(3):
        p[a] = H[a, 3]
        for b in range(3):
            R[a, b] = H[a, b]
    p_d = r[0:3]
    force_control = False
    f_cmd = 0.0
    if not explicit:
        if f_d == f_d:
            d = min(max_depth, max(-max_depth, d + dt * k_f * (f_d - state[1])))
        else:
            d -= dt * d / release
        state[6] = f_d if f_d == f_d else 0.0
    else:
        k_p, k_i, ramp = par[x + 1], par[x + 2], par[x + 4]
        touch, v_app, i_lim, k_ff = par[x + 5], par[x + 6], par[x + 7], par[x + 8]
        push = state[1]
        z = 0.0  # the probe's position along z_p from the press pose
        for a in range(3):
            z += R[a, 2] * (p[a] - p_d[a])
        if f_d == f_d:
            if state[2] < 1.5:
                if push >= touch:  # the touch: switch to force control
                    state[2], state[3], state[4], state[5] = 2.0, 0.0, 0.0, push
                    state[7] = z
                else:  # approach: the set-point moves along z_p until the touch
                    state[2] = 1.0
                    d = min(max_depth, d + dt * v_app)
            if state[2] > 1.5:
                force_control = True
                state[4] += dt
                tau_r = min(1.0, state[4] / ramp)
                s = tau_r * tau_r * tau_r * (10.0 - 15.0 * tau_r + 6.0 * tau_r * tau_r)
                f_r = state[5] + (f_d - state[5]) * s
                err = f_r - push
                if tau_r >= 1.0:  # integrate once the ramp is done (no wind-up on it)
                    state[3] = min(i_lim, max(-i_lim, state[3] + dt * k_i * err))
                f_cmd = f_r + k_p * err + state[3]
                if k_ff > 0.0 and tau_r < 1.0:
                    # the probe's speed the ramp needs, ḟ_r / k̂, is not damped: k̂ the
                    # contact's secant stiffness along z_p since the touch, in [k_ff / 8, k_ff]
                    df_r = (f_d - state[5]) * 30.0 * tau_r * tau_r * (1.0 - tau_r) ** 2 / ramp
                    k_hat = k_ff
                    if z - state[7] > 1e-3:
                        k_hat = min(k_ff, max(k_ff / 8.0, (push - state[5]) / (z - state[7])))
                    f_cmd += par[x + 3] * df_r / k_hat
                state[6] = f_r
                d = z  # the set-point follows the probe along z_p
            else:
                state[6] = 0.0
        else:
            state[2], state[3] = 0.0, 0.0
            state[6] = 0.0
            d -= dt * d / release
    state[0] = d
    if force_control:
        tau, tau_null = hybrid_torque(
            J, p, R, q, dq, tau_comp, p_d, r[3:12].reshape(3, 3), r[12:18], r[18:18 + n],
            par[0:6], par[6:12], par[12:12 + n], par[12 + n:12 + 2 * n], f_cmd,
            par[x + 3], velocity_error, singular)
    else:
        tau, tau_null = redundant_torque(
            J, p, R, q, dq, tau_comp, p_d, r[3:12].reshape(3, 3), r[12:18], r[18:18 + n],
            par[0:6], par[6:12], par[12:12 + n], par[12 + n:12 + 2 * n], d, velocity_error,
            singular)
    vel = np.empty(6)  # (ω, v) of the site, as mj_objectVelocity gives it
    w0, w1, w2 = cvel[0], cvel[1], cvel[2]
    rx, ry, rz = (site_pos[0] - root_com[0], site_pos[1] - root_com[1],
                  site_pos[2] - root_com[2])
    vel[0], vel[1], vel[2] = w0, w1, w2
    vel[3] = cvel[3] + w1 * rz - w2 * ry
    vel[4] = cvel[4] + w2 * rx - w0 * rz
    vel[5] = cvel[5] + w0 * ry - w1 * rx
    out = np.empty(10)
    depth = skin_kernel(skin, chest, site_pos, site_mat, vel, body_com, out) if \
        skin[0] > 0.0 else 0.0
    if depth > 0.0:
        for k in range(3):
            wrench[k] = out[k]
            wrench[3 + k] = out[7 + k]
        state[1] = out[6]
    else:
        for k in range(6):
            wrench[k] = 0.0
        state[1] = 0.0
    row = rec[i]
    row[0:n] = q
    row[n:2 * n] = dq
    row[2 * n:2 * n + 3] = p
    row[2 * n + 3:2 * n + 12] = R.ravel()
    row[2 * n + 12:3 * n + 12] = tau_null
    for k in range(n):
        ctrl[k] = tau[k]
        row[3 * n + 12 + k] = min(ctrl_range[2 * k + 1], max(ctrl_range[2 * k], tau[k]))
    for k in range(3):
        row[4 * n + 12 + k] = out[k] if depth > 0.0 else 0.0
    row[4 * n + 15] = d
    row[4 * n + 16] = state[2]
    row[4 * n + 17] = state[6]
