"""Compiled inner-loop pieces of the controllers (the 1 kHz loop's hot spots).

:func:`projected` is ``ℵ τ`` of :func:`.laws.null_projector` without forming ℵ:
``τ − Jᵀ (J Jᵀ)⁻¹ J τ``; ``tests/test_control_laws.py`` checks it against the readable
version.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def projected(J, tau):  # pragma: no cover - compiled
    """``ℵ(q) τ = τ − Jᵀ (J Jᵀ)⁻¹ J τ`` (paper 000 eq. 5)."""
    JJt = J @ J.T
    y = np.linalg.solve(JJt, J @ tau)
    return tau - J.T @ y


@nb.njit(cache=True)
def rotation_error(R_d, R):  # pragma: no cover - compiled
    """Rotation vector of ``R_d Rᵀ`` in Σ_0 (:func:`.laws.rotation_error`)."""
    E = R_d @ R.T
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    v = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    s = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if s < 1e-12:
        return v
    return v * (np.arctan2(s, c) / s)


@nb.njit(cache=True)
def redundant_torque(J, p, R, q, dq, tau_comp, p_d, R_d, v_d, q_ref, K_p, K_d, K_p_null,
                     K_d_null, depth, velocity_error):  # pragma: no cover - compiled
    """``τ = Jᵀ F + ℵ [K_p,null (q_ref − q) − K_d,null q̇] + τ_comp`` (paper 000 eqs. 3–5).

    The set-point is ``p_d + depth z_p`` (the force loop's offset along the probe axis);
    ``velocity_error`` switches eq. 3's damping from ``−K_d ẋ`` to ``K_d (ẋ_d − ẋ)``.
    Returns ``(τ, τ_ℵ)``.
    """
    e = np.empty(6)
    for i in range(3):
        e[i] = p_d[i] + depth * R[i, 2] - p[i]
    e[3:] = rotation_error(R_d, R)
    xdot = J @ dq
    F = K_p * e - K_d * xdot
    if velocity_error:
        F += K_d * v_d
    null = K_p_null * (q_ref - q) - K_d_null * dq
    tau_null = projected(J, null)
    return J.T @ F + tau_null + tau_comp, tau_null


@nb.njit(cache=True)
def redundant_step(J, H, q, dq, tau_comp, refs, i, gains, depth, velocity_error, Q, DQ, P,
                   Rm, TN):  # pragma: no cover - compiled
    """One step of :func:`redundant_torque` reading packed inputs, recording its row ``i``.

    ``H`` is the 4×4 pose of the probe frame; ``refs[i]`` packs ``(p_d 3, R_d 9 row-major,
    v_d 6, q_ref n)``; ``gains`` packs ``(K_p 6, K_d 6, K_p,null n, K_d,null n)``. Writes
    ``Q[i], DQ[i], P[i], Rm[i], TN[i]`` (the measured state, the pose and τ_ℵ) and returns τ.
    """
    n = q.shape[0]
    r = refs[i]
    R = H[:3, :3].copy()
    p = H[:3, 3].copy()
    tau, tau_null = redundant_torque(
        J, p, R, q, dq, tau_comp, r[0:3], r[3:12].reshape(3, 3), r[12:18], r[18:18 + n],
        gains[0:6], gains[6:12], gains[12:12 + n], gains[12 + n:12 + 2 * n], depth,
        velocity_error)
    Q[i] = q
    DQ[i] = dq
    P[i] = p
    Rm[i] = R
    TN[i] = tau_null
    return tau
