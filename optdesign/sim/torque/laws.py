"""Control laws of paper 000 (Gautreau et al. 2022) §3.2 and §4.2, as pure functions.

Symbols as in the paper: ``J`` the m×n task Jacobian (m = 6), ``J⁺ = Jᵀ (J Jᵀ)⁻¹`` its
Moore–Penrose pseudoinverse, ``ℵ = I − Jᵀ J⁺ᵀ`` the null-space projector of the torques
(the paper writes ``I − Jᵀ J⁺``; with J⁺ of size n×m the product that is defined and
projects torques is ``Jᵀ (J⁺)ᵀ``), SI units (N, N m, m, rad).
"""

from __future__ import annotations

import math

import numpy as np


def pseudo_inverse(J: np.ndarray) -> np.ndarray:
    """``J⁺ = Jᵀ (J Jᵀ)⁻¹`` (paper 000 §3.2), n×m; J of full row rank."""
    return np.linalg.solve(J @ J.T, J).T


def null_projector(J: np.ndarray) -> np.ndarray:
    """``ℵ(q) = I − Jᵀ J⁺ᵀ`` (paper 000 eq. 5): torques it passes make no task force.

    ``J⁺ᵀ ℵ τ = 0`` for every τ: the task-space force ``J⁺ᵀ τ`` of a projected torque is
    zero (tested).
    """
    n = J.shape[1]
    return np.eye(n) - J.T @ np.linalg.solve(J @ J.T, J)


def rotation_error(R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Orientation part of ``x_d − x``: the rotation vector of ``R_d Rᵀ`` in Σ_0 [rad]."""
    E = R_d @ R.T
    c = max(-1.0, min(1.0, 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)))
    v = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    s = math.sqrt(float(v @ v))
    angle = math.atan2(s, c)
    if s < 1e-12:
        return v  # small angle: the vector part is the rotation vector
    return v * (angle / s)


def task_force(K_p: np.ndarray, K_d: np.ndarray, error: np.ndarray, xdot: np.ndarray,
               xdot_d: np.ndarray | None = None) -> np.ndarray:
    """``F = K_p (x_d − x) − K_d ẋ`` (paper 000 eq. 3), diagonal gains as vectors.

    With ``xdot_d`` given the damping acts on the velocity error ``ẋ_d − ẋ`` instead (a
    variant, not the paper's law; a scenario says which it uses).
    """
    v = -xdot if xdot_d is None else xdot_d - xdot
    return K_p * error + K_d * v


def null_stabilisation(K_p_null: np.ndarray, K_d_null: np.ndarray, q_init: np.ndarray,
                       q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """The bracket of paper 000 eq. 5: ``K_p,null (q_init − q) − K_d,null q̇``."""
    return K_p_null * (q_init - q) - K_d_null * dq


def jla_gradient(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray) -> np.ndarray:
    """``(∂w_JLA/∂q)ᵀ`` of paper 000 eq. 7 [1/rad].

    ``w_JLA = −1/(2n) Σ ((q_i − q_c,i)/(q_max,i − q_min,i))²`` with ``q_c`` the middle of
    the range, so ``∂w/∂q_i = −(q_i − q_c,i) / (n (q_max,i − q_min,i)²)``.
    """
    n = q.shape[0]
    span = q_max - q_min
    return -(q - 0.5 * (q_min + q_max)) / (n * span * span)


def adaptive_jla_gain(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
                      lim_min: np.ndarray, lim_max: np.ndarray, k_max: np.ndarray
                      ) -> np.ndarray:
    """Adaptive K_JLA of paper 000 §4.2 (Fig. 15, Table 3), per joint.

    Zero between the thresholds ``[q_lim,min, q_lim,max]``, rising linearly to ``k_max`` at
    the mechanical limit, and held at ``k_max`` beyond it.
    """
    up = np.clip((q - lim_max) / (q_max - lim_max), 0.0, 1.0)
    down = np.clip((lim_min - q) / (lim_min - q_min), 0.0, 1.0)
    return k_max * np.maximum(up, down)


def jla_torque(K_jla: np.ndarray, D_jla: np.ndarray, q: np.ndarray, dq: np.ndarray,
               q_min: np.ndarray, q_max: np.ndarray, units: str = "sqrt") -> np.ndarray:
    """``τ_JLA = K_JLA (∂w_JLA/∂q)ᵀ − D_JLA q̇`` (paper 000 eq. 6, before projection).

    The paper gives K_JLA in √(N m rad), which makes eq. 6 dimensionally consistent only if
    the gain that multiplies the gradient [1/rad] is its square [N m rad]: ``units="sqrt"``
    (the default) applies ``K_JLA²``; ``units="linear"`` applies K_JLA as a number in
    N m rad. The scenario files state which.
    """
    gain = K_jla * K_jla if units == "sqrt" else K_jla
    return gain * jla_gradient(q, q_min, q_max) - D_jla * dq


def yoshikawa(J: np.ndarray) -> float:
    """Yoshikawa's manipulability ``sqrt(det(J Jᵀ))`` (paper 000 §3.3, ref. 17)."""
    return math.sqrt(max(0.0, float(np.linalg.det(J @ J.T))))


def switching_targets(y_des: float, s: float, x_lim: float) -> tuple[float, float]:
    """Manipulator/axis switching of paper 000 §4.1 (Figs. 13–14).

    Args:
        y_des: Desired Y of the end-effector in Σ_0 [m] (axis origin at the stroke's middle).
        s: Axis position [m].
        x_lim: The switching limit X_lim [m] (paper: 0.45).

    Returns:
        ``(y_arm, s_des)``: the Y the arm tracks and the axis position wanted. Inside
        ``±X_lim`` the axis holds and the arm follows ``y_des``; beyond, the axis takes the
        excess and the arm holds its Y at the limit relative to the axis.
    """
    excess = y_des - math.copysign(min(abs(y_des), x_lim), y_des)
    return s + max(-x_lim, min(x_lim, y_des - s)), excess
