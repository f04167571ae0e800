"""Force manipulability index (paper 001 §3.5).

* Local index μ̃ (eqs. 7–8): the minimum over wrenches ``w`` (in the probe frame) of the
  generalised Rayleigh quotient ``μ(w) = wᵀ J W_t Jᵀ w / wᵀ W_u w``, i.e. the smallest
  generalised eigenvalue of ``(J W_t Jᵀ, W_u)``.
* Global index ``M = Σ λ_i μ̃_i`` (eq. 9); uniformity ``ε = max μ̃ / min μ̃`` (eq. 16).
* ``W_t = diag(1/τ_max,i)`` (not squared); ``W_u`` weights the probe-frame wrench
  ``(f_x, f_y, f_z, m_x, m_y, m_z)`` by ``(5, 5, 12, 0.5, 0.5, 0.02)`` (paper 001 §3.1: the
  list 12, 5, 5, 0.5, 0.5, 0.02 is axial force, lateral forces, lateral moments, axial moment).
* κ: condition number of ``J_s = diag(I/L, I) J`` with the characteristic length ``L``.
"""

from __future__ import annotations

import numpy as np

from optdesign.errors import InputError
from optdesign.kinematics.numeric import fk_jacobian_batch

#: Infeasible-point value of μ̃ (paper 001 §3.6): the default of a study's ``index.penalty``.
PENALTY = 1e8

#: Diagonal of W_u in probe-frame order (f_x, f_y, f_z, m_x, m_y, m_z) [N, N, N, Nm, Nm, Nm].
W_U_PROBE = np.array([5.0, 5.0, 12.0, 0.5, 0.5, 0.02])


def wrench_weights(axial_force=12.0, lateral_force=5.0, lateral_moment=0.5, axial_moment=0.02):
    """Diagonal of ``W_u`` in probe-frame order from the paper's task values (paper 001 §3.5)."""
    return np.array(
        [lateral_force, lateral_force, axial_force, lateral_moment, lateral_moment, axial_moment],
        dtype=float,
    )


def torque_weights(effort: np.ndarray) -> np.ndarray:
    """Diagonal of ``W_t = diag(1/t_m,i)`` (paper 001 §3.5) from the joint torque limits [Nm]."""
    effort = np.asarray(effort, dtype=float)
    if (effort <= 0).any():
        raise InputError(f"torque limits must be positive, got {effort}")
    return 1.0 / effort


def probe_frame_jacobian(J: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Express a base-frame Jacobian of C in the probe frame: ``blockdiag(Rᵀ, Rᵀ) J``.

    Args:
        J: (..., 6, n) Jacobian, rows ``v_C`` then ``ω`` in Σ_0.
        R: (..., 3, 3) orientation of the probe frame in Σ_0.
    """
    Rt = np.swapaxes(R, -1, -2)
    return np.concatenate([Rt @ J[..., :3, :], Rt @ J[..., 3:, :]], axis=-2)


def _check(J: np.ndarray, w_t: np.ndarray, w_u: np.ndarray):
    J = np.asarray(J, dtype=float)
    w_t = np.asarray(w_t, dtype=float)
    w_u = np.asarray(w_u, dtype=float)
    if J.shape[-2] != 6 or w_t.shape != (J.shape[-1],) or w_u.shape != (6,):
        raise InputError(
            f"shapes: J (...,6,n) with W_t (n,) and W_u (6,), got {J.shape}, {w_t.shape}, "
            f"{w_u.shape}"
        )
    if (w_u <= 0).any() or (w_t <= 0).any():
        raise InputError("W_t and W_u must be positive definite (positive diagonals)")
    return J, w_t, w_u


def mu_tilde(J_p: np.ndarray, w_t: np.ndarray, w_u: np.ndarray = W_U_PROBE, *,
             return_wrench: bool = False):
    """Local force index μ̃ (paper 001, eqs. 7–8): smallest eigenvalue of ``(J W_t Jᵀ, W_u)``.

    Args:
        J_p: (..., 6, n) Jacobian of C in the probe frame (see :func:`probe_frame_jacobian`).
        w_t: (n,) diagonal of ``W_t`` [1/Nm].
        w_u: (6,) diagonal of ``W_u`` in probe-frame order.
        return_wrench: Also return the minimising wrench, normalised so ``wᵀ W_u w = 1``.

    Returns:
        μ̃ with shape ``J_p.shape[:-2]`` (and the (..., 6) wrench if asked).
    """
    J, w_t, w_u = _check(J_p, w_t, w_u)
    s = 1.0 / np.sqrt(w_u)
    Js = J * s[:, None]                           # W_u^{-1/2} J
    A = (Js * w_t) @ np.swapaxes(Js, -1, -2)      # W_u^{-1/2} J W_t Jᵀ W_u^{-1/2}
    vals, vecs = np.linalg.eigh(A)
    mu = vals[..., 0]
    if return_wrench:
        return mu, vecs[..., :, 0] * s
    return mu


def rayleigh_quotient(J_p: np.ndarray, w_t: np.ndarray, w_u: np.ndarray, w: np.ndarray):
    """``μ(w) = wᵀ J W_t Jᵀ w / wᵀ W_u w`` (paper 001, eq. 7) for wrenches ``w`` (..., 6)."""
    J, w_t, w_u = _check(J_p, w_t, w_u)
    tau = np.einsum("...ij,...i->...j", J, w)     # τ = Jᵀ w (eq. 6)
    return np.einsum("...j,j,...j->...", tau, w_t, tau) / np.einsum("...i,i,...i->...", w, w_u, w)


def condition_number(J: np.ndarray, length_scale: float) -> np.ndarray:
    """κ of ``diag(I/L, I) J``; frame-independent, depends on the point C.

    Paper 001 §3.6 leaves the units of κ open: L makes the linear rows dimensionless.
    """
    J = np.asarray(J, dtype=float)
    Js = np.concatenate([J[..., :3, :] / length_scale, J[..., 3:, :]], axis=-2)
    sv = np.linalg.svd(Js, compute_uv=False)
    with np.errstate(divide="ignore"):
        return np.where(sv[..., -1] > 0, sv[..., 0] / sv[..., -1], np.inf)


def global_index(lam: np.ndarray, mu: np.ndarray) -> float:
    """Global index ``M = Σ λ_i μ̃_i`` (paper 001, eq. 9)."""
    return float(np.dot(np.asarray(lam, dtype=float), np.asarray(mu, dtype=float)))


#: Relative band within which two μ̃ are a tie (:func:`best_of_ties`): far above round-off
#: (1e-16…1e-13), far below any difference between distinct solutions that matters.
TIE_RTOL = 1e-9


def best_of_ties(mu: np.ndarray, rtol: float = TIE_RTOL) -> np.ndarray:
    """Per row of ``mu`` (…, K), the index of the best (smallest) μ̃, ties to the first.

    Equivalent IK solutions of one pose (a joint shifted by 2π, a wrist flip under which μ̃
    is symmetric) have μ̃ equal up to round-off, so a plain ``argmin`` picks between them by
    the last bits — which change with the machine's kernels and library versions, and with
    them the stored configuration and its collision verdict. Here every candidate
    within ``rtol`` of the row's minimum is a tie, and the first of them (the lowest seed or
    branch index) is chosen. Rows without a finite entry give 0.
    """
    mu = np.asarray(mu, dtype=float)
    low = mu.min(axis=-1, keepdims=True)
    with np.errstate(invalid="ignore"):
        tie = mu <= low + rtol * np.abs(low)
    return np.argmax(tie, axis=-1)


def order_with_ties(mu: np.ndarray, rtol: float = TIE_RTOL) -> np.ndarray:
    """Indices that sort the 1-D ``mu`` ascending, ties (:func:`best_of_ties`) by index.

    Runs of values within ``rtol`` of the run's first (smallest) value are one tie and keep
    their original order, so the ranking does not follow round-off either.
    """
    mu = np.asarray(mu, dtype=float)
    idx = np.argsort(mu, kind="stable")
    out, k = [], 0
    while k < idx.size:
        head = mu[idx[k]]
        end = k + 1
        while end < idx.size and mu[idx[end]] <= head + rtol * abs(head):
            end += 1
        out.extend(sorted(idx[k:end].tolist()))
        k = end
    return np.asarray(out, dtype=int)


def uniformity(mu: np.ndarray) -> float:
    """Uniformity ``ε = max μ̃ / min μ̃`` (paper 001, eq. 16)."""
    mu = np.asarray(mu, dtype=float)
    return float(mu.max() / mu.min())


def force_index(robot, q: np.ndarray, w_u: np.ndarray = W_U_PROBE) -> float:
    """μ̃ of ``robot`` at configuration ``q`` (probe frame at C, W_t from its torque limits)."""
    T = robot.fk(q)
    J_p = probe_frame_jacobian(robot.jacobian(q), T[:3, :3])
    return float(mu_tilde(J_p, torque_weights(robot.effort), w_u))


def mu_kappa_at(geometry, Q: np.ndarray, w_t: np.ndarray, w_u: np.ndarray = W_U_PROBE,
                length_scale: float = 0.5):
    """μ̃ and κ at configurations ``Q`` (…, n) of a chain with placements ``geometry``.

    Returns:
        (mu, kappa), each of shape ``Q.shape[:-1]``.
    """
    T, J = fk_jacobian_batch(geometry, Q)
    mu = mu_tilde(probe_frame_jacobian(J, T[..., :3, :3]), w_t, w_u)
    return mu, condition_number(J, length_scale)
