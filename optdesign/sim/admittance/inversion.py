"""Singularity-robust inverse differential kinematics (thesis ch. 6).

Damped least squares (§6.3): ``θ̇ = Jᵀ (J Jᵀ + λ I)⁻¹ ẋ`` (thesis eqs. 6.25–6.28; the SVD form
``V Σ* Uᵀ`` with ``ρ_i/(ρ_i² + λ)``, eqs. 6.30–6.32), with Nakamura's damping from the
manipulability ``w = √det(J Jᵀ)`` (eq. 6.33): ``λ = λ₀ (1 − w/w_t)²`` below ``w_t``, else 0
(eq. 6.34).

Adjoint Jacobian (§6.4): with ``ẋ = v u`` (eq. 6.35, v = ‖ẋ‖ over the six mixed
components as in the thesis), ``θ̇ = σ b (adj J) u`` (eq. 6.40), where ``adj J`` (eq. 6.38)
is ``(−1)ⁿ`` times the null vector of the column-augmented ``H = [J −u]`` (eqs. 6.41–6.48),
so ``J θ̇ = σ b det J · u``: the end effector moves exactly along u and the singularity only
slows it (eq. 6.51). The speed variable b follows eq. 6.52 (``v/|det J|`` while the joint
speed ``‖θ̇‖ <= θ̇_max v/v_max``, else ``(θ̇_max/v_max) v/‖adj J u‖``, eq. 6.54) and the
sign σ = sgn det J (eq. 6.59), held at its last value where det J ≈ 0. At the singularity
the relation is of type A when ``adj J u ≠ 0`` (self-motion, the end effector stands still
while the joints turn) and of type B when ``adj J u = 0`` (§6.4.2); type B needs the
factorised determinant (eqs. 6.55–6.58).

Two implementations:

* :func:`adjoint_wrist` — a chain with a spherical wrist whose wrist Jacobian is the
  PA10-6C's ``J_12 = R_3 M(θ4, θ5)`` with M of eq. 6.60, ``det M = −s5`` (eq. 6.61) and
  ``adj M`` of eq. 6.62. The TCP twist is split at the wrist centre: ``J = T [[A, 0],
  [B, R_3 M]]`` with A the wrist centre's linear Jacobian of joints 1–3 and T unit triangular,
  so ``det J = det A · det M`` (the factorised determinant of eq. 6.55, cf. eq. 6.24) and
  ``adj J u = [det M · adj A w_a; det A · adj M R_3ᵀ w_w]`` without any division. At a
  type-B point (s5 = 0 and the non-singular part ``adj̄_i`` of eq. 6.64 vanishes on the
  wrist's demand) the s5 factor of eq. 6.63 cancels (eq. 6.58) and the wrist rates are the
  finite limit of eq. 6.66, ``θ̇_{4,5,6} = v [u'_z, −(c4 u'_x + s4 u'_y), 0]`` (σ b s5 of
  eq. 6.66 is −v with σ = sgn(−s5)), the arm's rates ``v A⁻¹ w_a``.
* :func:`adjoint_general` — any square J (e.g. the UR5, whose wrist is not spherical and
  whose determinant we do not factorise): ``adj J`` and ``det J`` from the SVD
  (``adj J = det U det V · V diag(∏_{j≠i} ρ_j) Uᵀ``, exact also at a singularity); at a
  type-B point, lacking a factorised determinant, the **stated fallback** is the
  minimum-norm solution of ``J θ̇ = v u`` from the SVD truncated at the vanishing singular
  value, ``v Σ_{i<n} v_i (u_iᵀ u)/ρ_i``; it differs from the factorised solution of
  eq. 6.58 only by a multiple of the null vector v_n (the self-motion direction).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

INVERSIONS = ("exact", "dls", "adjoint", "adjoint_general")
INV_EXACT, INV_DLS, INV_ADJOINT, INV_ADJOINT_GENERAL = range(4)

#: Codes of the velocity relation found by the adjoint methods (recorded per cycle).
REL_REGULAR, REL_RESTRICTED, REL_TYPE_A, REL_TYPE_B = range(4)


@nb.njit(cache=True)
def manipulability(J):  # pragma: no cover - compiled
    """Yoshikawa's ``w = √det(J Jᵀ)`` (thesis eq. 6.33)."""
    d = np.linalg.det(J @ J.T)
    return math.sqrt(d) if d > 0.0 else 0.0


@nb.njit(cache=True)
def nakamura_damping(w, w_t, lam0):  # pragma: no cover - compiled
    """``λ = λ₀ (1 − w/w_t)²`` for ``w < w_t``, else 0 (thesis eq. 6.34)."""
    if w < w_t:
        return lam0 * (1.0 - w / w_t) ** 2
    return 0.0


@nb.njit(cache=True)
def dls(J, xdot, lam):  # pragma: no cover - compiled
    """``θ̇ = Jᵀ (J Jᵀ + λ I)⁻¹ ẋ`` (thesis eqs. 6.27–6.28); λ = 0 gives J⁺ ẋ (eq. 6.29)."""
    m = J.shape[0]
    A = J @ J.T
    for i in range(m):
        A[i, i] += lam
    return J.T @ np.linalg.solve(A, xdot)


def dls_svd(J, xdot, lam):
    """The same solution from the SVD, ``V Σ* Uᵀ ẋ`` with ``ρ_i/(ρ_i² + λ)`` (eqs. 6.31–6.32).

    Args:
        J: Jacobian (m × n).
        xdot: Commanded twist (m,).
        lam: Damping λ >= 0.
    """
    U, s, Vt = np.linalg.svd(np.asarray(J, float), full_matrices=False)
    return Vt.T @ ((s / (s * s + lam)) * (U.T @ np.asarray(xdot, float)))


@nb.njit(cache=True)
def adjugate(J):  # pragma: no cover - compiled
    """``adj J`` (thesis eq. 6.38) and ``det J`` of a square matrix, from its SVD.

    ``J = U Σ Vᵀ`` gives ``adj J = adj(Vᵀ) adj(Σ) adj(U) = det V det U · V diag(∏_{j≠i} ρ_j)
    Uᵀ``, which stays exact where J is singular (no division).
    """
    n = J.shape[0]
    U, s, Vt = np.linalg.svd(J)
    sign = np.linalg.det(U) * np.linalg.det(Vt)
    sign = 1.0 if sign > 0 else -1.0
    c = np.empty(n)
    for i in range(n):
        p = 1.0
        for j in range(n):
            if j != i:
                p *= s[j]
        c[i] = p
    adj = sign * (Vt.T * c) @ U.T
    det = sign * np.prod(s)
    return adj, det


def null_vector_augmented(J, u):
    """Bedrossian's null vector of ``H = [J −u]`` (thesis eqs. 6.43–6.47).

    ``C_p = (−1)^{p+1} det H_p`` with column p removed (eq. 6.45); the first n entries are
    ``(−1)ⁿ (adj J) u`` (eq. 6.48) and the last is ``(−1)ⁿ det J`` (eq. 6.46).

    Args:
        J: Square Jacobian (n × n).
        u: Unit direction (n,).
    """
    J = np.asarray(J, float)
    H = np.hstack([J, -np.asarray(u, float).reshape(-1, 1)])
    n = J.shape[0]
    return np.array([(-1) ** p * np.linalg.det(np.delete(H, p, axis=1)) for p in range(n + 1)])


@nb.njit(cache=True)
def _speed_select(n_vec, det, v, thd_max, v_max, sigma):  # pragma: no cover - compiled
    """θ̇ of eq. 6.40 with b of eq. 6.52; returns (θ̇, relation code)."""
    nn = math.sqrt(np.sum(n_vec * n_vec))
    limit = thd_max / v_max
    if abs(det) > 0.0 and nn / abs(det) <= limit:
        return sigma * (v / abs(det)) * n_vec, REL_REGULAR                  # eq. 6.53
    if nn == 0.0:
        return np.zeros(n_vec.shape[0]), REL_TYPE_B
    return sigma * v * limit * n_vec / nn, REL_RESTRICTED                   # eq. 6.54


@nb.njit(cache=True)
def adjoint_general(J, xdot, sigma_prev, thd_max, v_max, eps_det,
                    eps_adj):  # pragma: no cover - compiled
    """Adjoint-Jacobian joint rates for any square J (module docstring; the fallback).

    Args:
        J: Square Jacobian at the TCP (rows v, ω in Σ_0).
        xdot: Commanded twist.
        sigma_prev: σ of the previous cycle (±1).
        thd_max: θ̇_max of eq. 6.52 [rad/s].
        v_max: v_max of eq. 6.52 (same mixed unit as v).
        eps_det: |det J| below which the configuration counts as singular.
        eps_adj: ‖adj J u‖ below which, at a singularity, the relation is of type B.

    Returns:
        ``(θ̇, σ, relation, det J)``.
    """
    n = J.shape[0]
    v = math.sqrt(np.sum(xdot * xdot))
    if v == 0.0:
        return np.zeros(n), sigma_prev, REL_REGULAR, 0.0
    u = xdot / v
    adj, det = adjugate(J)
    sigma = sigma_prev
    if abs(det) > eps_det:
        sigma = 1.0 if det > 0 else -1.0                                   # eq. 6.59
    n_vec = adj @ u
    nn = math.sqrt(np.sum(n_vec * n_vec))
    if abs(det) <= eps_det and nn <= eps_adj:
        # type B without a factorised determinant: truncated-SVD minimum-norm solution
        U, s, Vt = np.linalg.svd(J)
        y = U.T @ u
        th = np.zeros(n)
        for i in range(n - 1):
            if s[i] > 0:
                th += Vt[i] * (y[i] / s[i])
        th *= v
        nt = math.sqrt(np.sum(th * th))
        cap = thd_max * v / v_max
        if nt > cap:
            th *= cap / nt
        return th, sigma, REL_TYPE_B, det
    th, rel = _speed_select(n_vec, det, v, thd_max, v_max, sigma)
    if abs(det) <= eps_det and rel != REL_TYPE_B:
        rel = REL_TYPE_A
    return th, sigma, rel, det


@nb.njit(cache=True)
def wrist_adjugate(th4, th5):  # pragma: no cover - compiled
    """``M(θ4, θ5)`` of eq. 6.60, ``det M = −s5`` (eq. 6.61) and ``adj M`` (eq. 6.62)."""
    c4, s4, c5, s5 = math.cos(th4), math.sin(th4), math.cos(th5), math.sin(th5)
    M = np.array([[0.0, -c4, -s4 * s5], [0.0, -s4, c4 * s5], [1.0, 0.0, c5]])
    adj = np.array([[-s4 * c5, c4 * c5, -s5], [c4 * s5, s4 * s5, 0.0], [s4, -c4, 0.0]])
    return M, adj, -s5


@nb.njit(cache=True)
def pa10_R3(q):  # pragma: no cover - compiled
    """``⁰R_3 = R(Z, θ1) R(−X, θ2 + θ3)`` of the PA10-6C (thesis eq. 6.3)."""
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
    return np.array([[c1, -s1 * c23, -s1 * s23], [s1, c1 * c23, c1 * s23], [0.0, -s23, c23]])


@nb.njit(cache=True)
def adjoint_wrist(J, q, r, xdot, sigma_prev, thd_max, v_max, eps_s,
                  tol_b):  # pragma: no cover - compiled
    """Adjoint-Jacobian joint rates with the PA10-6C's factorised determinant (docstring).

    Args:
        J: 6×6 Jacobian at the TCP (rows v, ω in Σ_0).
        q: Joint angles θ1 … θ6 [rad] (thesis convention, as in ``robots/pa10.toml``).
        r: ``p_TCP − p_wr``, TCP relative to the wrist centre [m].
        xdot: Commanded twist.
        sigma_prev: σ of the previous cycle.
        thd_max: θ̇_max of eq. 6.52 [rad/s].
        v_max: v_max of eq. 6.52.
        eps_s: |s5| below which the wrist counts as singular.
        tol_b: Type B when ``|s4 u'_x − c4 u'_y| <= tol_b ‖u'‖`` at the singularity (the
            non-vanishing row of adj̄_i, eq. 6.64).

    Returns:
        ``(θ̇, σ, relation, det J)``.
    """
    v = math.sqrt(np.sum(xdot * xdot))
    if v == 0.0:
        return np.zeros(6), sigma_prev, REL_REGULAR, 0.0
    u = xdot / v
    # split at the wrist centre: v_wr = v − ω × r
    w_a = np.empty(3)
    w_a[0] = u[0] - (u[4] * r[2] - u[5] * r[1])
    w_a[1] = u[1] - (u[5] * r[0] - u[3] * r[2])
    w_a[2] = u[2] - (u[3] * r[1] - u[4] * r[0])
    A = np.empty((3, 3))
    for i in range(3):
        for k in range(3):
            # linear rows at the wrist centre: J_v + [r]× J_ω
            A[i, k] = J[i, k]
    for k in range(3):
        wx, wy, wz = J[3, k], J[4, k], J[5, k]
        A[0, k] += r[1] * wz - r[2] * wy
        A[1, k] += r[2] * wx - r[0] * wz
        A[2, k] += r[0] * wy - r[1] * wx
    B = J[3:, :3]
    det_A = np.linalg.det(A)
    th_arm = np.linalg.solve(A, w_a)                 # A⁻¹ w_a (arm regular: d^h l2 l3 s3 ≠ 0)
    w_w = u[3:] - B @ th_arm
    R3 = pa10_R3(q)
    up = R3.T @ w_w                                  # wrist demand in frame {3} (eq. 6.60)
    M, adjM, det_M = wrist_adjugate(q[3], q[4])
    det = det_A * det_M                              # eq. 6.55 (cf. eq. 6.24)
    sigma = sigma_prev
    if abs(det_M) > eps_s:
        sigma = 1.0 if det > 0 else -1.0             # eq. 6.59
    c4, s4 = math.cos(q[3]), math.sin(q[3])
    if abs(det_M) <= eps_s:
        nu = math.sqrt(np.sum(up * up))
        bar = abs(s4 * up[0] - c4 * up[1])           # adj̄_i J_12 u' (eq. 6.64), row 3
        if bar <= tol_b * max(nu, 1e-300):
            th = np.empty(6)                         # type B: eqs. 6.58, 6.66
            th[:3] = v * th_arm
            th[3] = v * up[2]
            th[4] = -v * (c4 * up[0] + s4 * up[1])
            th[5] = 0.0
            nt = math.sqrt(np.sum(th * th))
            cap = thd_max * v / v_max
            if nt > cap:
                th *= cap / nt
            return th, sigma, REL_TYPE_B, det
    n_vec = np.empty(6)                              # adj J u without division
    n_vec[:3] = det_M * det_A * th_arm
    n_vec[3:] = det_A * (adjM @ up)
    th, rel = _speed_select(n_vec, det, v, thd_max, v_max, sigma)
    if abs(det_M) <= eps_s and rel != REL_TYPE_B:
        rel = REL_TYPE_A                             # self-motion, eq. 6.65
    return th, sigma, rel, det
