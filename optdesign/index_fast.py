"""Compiled μ̃ and κ for many Jacobians at once (the evaluator's hot path).

Same definitions as :mod:`optdesign.index` (tested against it): μ̃ is the smallest
eigenvalue of ``W_u^{-1/2} J_p W_t J_pᵀ W_u^{-1/2}`` with ``J_p = blockdiag(Rᵀ, Rᵀ) J``
(paper 001, eq. 8); κ = √(λ_max/λ_min) of ``J_s J_sᵀ``, ``J_s = diag(I/L, I) J``. The
eigenvalues of these 6×6 symmetric matrices come from cyclic Jacobi sweeps, which are
accurate to relative precision also for the small eigenvalues.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from optdesign.kinematics.numeric import normal_matrix

CHUNKS = 64  # work items of the parallel loop (each an interleaved share)


@nb.njit(cache=True)
def _jacobi_extremes(A):
    """(λ_min, λ_max) of a symmetric 6×6 matrix (A is overwritten)."""
    n = 6
    for _sweep in range(30):
        off = 0.0
        diag = 0.0
        for i in range(n):
            diag += A[i, i] * A[i, i]
            for j in range(i + 1, n):
                off += A[i, j] * A[i, j]
        if off <= 1e-26 * diag:
            break
        for p in range(n - 1):
            for r in range(p + 1, n):
                apr = A[p, r]
                if abs(apr) < 1e-300:
                    continue
                theta = (A[r, r] - A[p, p]) / (2.0 * apr)
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp = A[k, p]
                    akr = A[k, r]
                    A[k, p] = c * akp - s * akr
                    A[k, r] = s * akp + c * akr
                for k in range(n):
                    apk = A[p, k]
                    ark = A[r, k]
                    A[p, k] = c * apk - s * ark
                    A[r, k] = s * apk + c * ark
    lo = A[0, 0]
    hi = A[0, 0]
    for i in range(1, n):
        lo = min(lo, A[i, i])
        hi = max(hi, A[i, i])
    return lo, hi


@nb.njit(cache=True)
def _mu_kappa_one(J, R, w_t, w_u, length_scale, kappa_max, Jp, A):
    """κ of one Jacobian of C, and μ̃ if κ < κ_max (else inf: the evaluator drops it)."""
    n = J.shape[1]
    for i in range(6):
        si = 1.0 / length_scale if i < 3 else 1.0
        for j in range(i + 1):
            sj = 1.0 / length_scale if j < 3 else 1.0
            s = 0.0
            for k in range(n):
                s += J[i, k] * J[j, k]
            A[i, j] = s * si * sj
            A[j, i] = A[i, j]
    lo, hi = _jacobi_extremes(A)
    kappa = math.sqrt(hi / lo) if lo > 0.0 else np.inf
    if not kappa < kappa_max:
        return np.inf, kappa
    for k in range(n):
        for i in range(3):
            sv = 0.0
            sw = 0.0
            for j in range(3):
                sv += R[j, i] * J[j, k]
                sw += R[j, i] * J[3 + j, k]
            Jp[i, k] = sv / math.sqrt(w_u[i])
            Jp[3 + i, k] = sw / math.sqrt(w_u[3 + i])
    normal_matrix(Jp, w_t, A)  # W_u^{-1/2} J_p W_t J_pᵀ W_u^{-1/2}
    lo, _ = _jacobi_extremes(A)
    return lo, kappa


@nb.njit(cache=True, parallel=True)
def mu_kappa_kernel(J, R, w_t, w_u, length_scale, kappa_max, mu_out, kappa_out):
    """μ̃ and κ of Jacobians ``J`` (M, 6, n) of C with probe orientations ``R`` (M, 3, 3)."""
    M = J.shape[0]
    n = J.shape[2]
    n_chunks = min(M, CHUNKS)
    for c in nb.prange(n_chunks):
        Jp = np.empty((6, n))
        A = np.empty((6, 6))
        for m in range(c, M, n_chunks):
            mu_out[m], kappa_out[m] = _mu_kappa_one(J[m], R[m], w_t, w_u, length_scale,
                                                    kappa_max, Jp, A)


def mu_kappa(J: np.ndarray, R: np.ndarray, w_t: np.ndarray, w_u: np.ndarray,
             length_scale: float, kappa_max: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """μ̃ and κ for (M, 6, n) Jacobians of C (base frame) and (M, 3, 3) probe orientations.

    With ``kappa_max``, μ̃ is computed only where κ < κ_max and is inf elsewhere (Algorithm 1
    drops those solutions, so their μ̃ is never used).
    """
    J = np.ascontiguousarray(J, dtype=float)
    R = np.ascontiguousarray(R, dtype=float)
    mu = np.empty(J.shape[0])
    kappa = np.empty(J.shape[0])
    if J.shape[0]:
        mu_kappa_kernel(J, R, np.asarray(w_t, float), np.asarray(w_u, float),
                        float(length_scale), float(kappa_max), mu, kappa)
    return mu, kappa
