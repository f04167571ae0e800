"""Closed-form inverse kinematics of the Franka Emika Panda for a given q7, vectorised.

Method: the geometric solver of Y. He and S. Liu, "Analytical Inverse Kinematics for Franka
Emika Panda — a Geometrical Solver for 7-DOF Manipulators with Unconventional Design",
ICCCR 2021: fixing the redundancy parameter q7 fixes the pose of frame 6, and the remaining
six joints follow in closed form. Written here from the derivation below (own code).

Kinematic model: Craig's *modified* DH table of ``robots/panda.toml`` (paper 001 Table 1),
``A_i = Rx(α_{i-1}) Tx(a_{i-1}) Rz(q_i) Tz(d_i)`` with zero joint offsets::

    i   a_{i-1}  α_{i-1}  d_i
    1   0        0        d1 (0.333)
    2   0        −π/2     0
    3   0        +π/2     d3 (0.316)
    4   a3       +π/2     0    (a3 = 0.0825)
    5   a4       −π/2     d5   (a4 = −0.0825, d5 = 0.384)
    6   0        +π/2     0
    7   (row 7 and the tool are not needed here: the caller passes the pose of frame 6)

``T06 = A_1 ⋯ A_6`` is the pose of DH frame 6 in the base frame; for a given q7 it is
``T_target · (P_7 Rz(q7) P_tip)⁻¹`` (:mod:`optdesign.ik.certify`).

Derivation (``O_i`` the origin of frame i; axes 1, 2, 3 all pass through the shoulder point
``O2 = (0, 0, d1)``, and ``O5 = O6`` is the wrist point):

* q4 — joints 1–3 rotate about axes through O2, so ``|O6 − O2|`` depends on q4 only:
  ``|O6 − O2|² = K + 2 (A cos q4 + B sin q4)`` with ``K = a3² + a4² + d3² + d5²``,
  ``A = a3 a4 + d3 d5``, ``B = a4 d3 − a3 d5``: ``q4 = atan2(B, A) ± acos(·)``.
* q6, q5 — for the same reason the coordinates ``p = (px, py, pz)`` of O2 in frame 6 depend
  on q4, q5, q6 only. With ``u = −a3 cos q4 − d3 sin q4``, ``v = a3 sin q4 − d3 cos q4``,
  ``w = u − a4`` (O2 in frame 4 is ``(u, v, 0)``) they satisfy
  ``px sin q6 + py cos q6 = v − d5`` (q6 = atan2(px, py) ± acos(·)) and
  ``(w cos q5, −w sin q5) = (px cos q6 − py sin q6, −pz)``.
* q1, q2, q3 — ``R03 = Rz(q1) Rx(−π/2) Rz(q2) Rx(π/2) Rz(q3) = Rz(q1) Ry(q2) Rz(q3)`` is a
  ZYZ Euler rotation, ``R03 = R06 R36ᵀ``: ``q2 = atan2(±hypot(r13, r23), r33)``,
  ``q1 = atan2(±r23, ±r13)``, ``q3 = atan2(±r32, ∓r31)``.

Branches (index ``b = 4 i4 + 2 i6 + i2``): ``i4 = 0/1`` the ``+/−`` root of q4, ``i6`` that of
q6, ``i2 = 0/1`` ``sin q2 ≥ 0 / ≤ 0`` (shoulder flip: q1, q3 turn by π). These are eight
algebraic branches. Within the Panda's limits (q4 ∈ [−176°, −4°], atan2(B, A) ≈ −26.8°) both
q4 roots survive only when their half-distance acos(·) is below 22.8°, near full stretch;
otherwise at most four remain — He & Liu's four branches per q7. (On 2000 random in-limit
configurations at their own q7: 1–4 branches within all limits for 88 %, 5–8 for 12 %.)

Conventions at the boundaries and singularities (as :mod:`.analytic_ur5`):

* A branch is *invalid* (NaN, ``valid = False``) when its q4 or q6 equation has no real root
  (argument beyond ±1 by more than ``reach_tol``; within it, clipped) or O2 lies on the
  axis of joint 6 (q6 undetermined, measure zero).
* Shoulder singularity (``|sin q2| < shoulder_tol``, axes 1 and 3 aligned): only q1 ± q3 is
  determined; the convention is q1 = 0.
* Angles are wrapped to (−π, π]; the caller maps them into the joint limits.
"""

from __future__ import annotations

import numpy as np

from optdesign.ik.analytic_ur5 import flatten_poses

__all__ = ["PANDA_ALPHAS", "PANDA_PAPER_DH", "panda_fk6", "panda_ik6"]

#: Lengths of ``robots/panda.toml`` (m), keyword arguments of :func:`panda_ik6`/:func:`panda_fk6`.
PANDA_PAPER_DH = {"d1": 0.333, "d3": 0.316, "a3": 0.0825, "a4": -0.0825, "d5": 0.384}

#: α_{i-1} of rows 1–6 [rad]: the structure this closed form assumes.
PANDA_ALPHAS = (0.0, -0.5 * np.pi, 0.5 * np.pi, 0.5 * np.pi, -0.5 * np.pi, 0.5 * np.pi)

_ALPHA_CS = ((1.0, 0.0), (0.0, -1.0), (0.0, 1.0), (0.0, 1.0), (0.0, -1.0), (0.0, 1.0))


def _mdh(theta: np.ndarray, ca: float, sa: float, a: float, d: float) -> np.ndarray:
    """Modified-DH transforms ``Rx(α) Tx(a) Rz(θ) Tz(d)``, shape ``theta.shape + (4, 4)``."""
    ct, st = np.cos(theta), np.sin(theta)
    A = np.zeros(theta.shape + (4, 4))
    A[..., 0, 0] = ct
    A[..., 0, 1] = -st
    A[..., 0, 3] = a
    A[..., 1, 0] = st * ca
    A[..., 1, 1] = ct * ca
    A[..., 1, 2] = -sa
    A[..., 1, 3] = -sa * d
    A[..., 2, 0] = st * sa
    A[..., 2, 1] = ct * sa
    A[..., 2, 2] = ca
    A[..., 2, 3] = ca * d
    A[..., 3, 3] = 1.0
    return A


def panda_fk6(q: np.ndarray, d1: float, d3: float, a3: float, a4: float,
              d5: float) -> np.ndarray:
    """Pose ``T06`` of modified-DH frame 6 for joints 1–6 ``q`` of shape ``(..., 6)``.

    Raises:
        ValueError: If the last axis of ``q`` is not 6.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim < 1 or q.shape[-1] != 6:
        raise ValueError(f"q must have shape (..., 6), got {q.shape}")
    a_prev = (0.0, 0.0, 0.0, a3, a4, 0.0)
    ds = (d1, 0.0, d3, 0.0, d5, 0.0)
    T = _mdh(q[..., 0], *_ALPHA_CS[0], a_prev[0], ds[0])
    for i in range(1, 6):
        T = T @ _mdh(q[..., i], *_ALPHA_CS[i], a_prev[i], ds[i])
    return T


def _rz(t: np.ndarray) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    R = np.zeros(t.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


#: Rx(+π/2) and Rx(−π/2), exact.
_RX_P = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
_RX_M = _RX_P.T


def panda_ik6(T06: np.ndarray, d1: float, d3: float, a3: float, a4: float, d5: float, *,
              reach_tol: float = 1e-10,
              shoulder_tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """Joints 1–6 of every branch reaching the frame-6 pose(s) ``T06`` (module docstring).

    Args:
        T06: Pose(s) of modified-DH frame 6 in the base frame, ``(4, 4)`` or ``(..., 4, 4)``.
            Only the rotation block and the position are read (rotation assumed orthonormal).
        d1: Row-1 offset (m).
        d3: Row-3 offset (m).
        a3: Row-4 length ``a_3`` (m).
        a4: Row-5 length ``a_4`` (m, negative on the Panda).
        d5: Row-5 offset (m).
        reach_tol: Tolerance of the q4 and q6 equations' ``|cos| ≤ 1`` (clipped within it).
        shoulder_tol: ``|sin q2|`` below which the shoulder is singular and q1 = 0.

    Returns:
        ``(q, valid)``: ``q`` of shape ``(..., 8, 6)`` in (−π, π] (branch order of the module
        docstring), ``valid`` of shape ``(..., 8)``; invalid branches hold NaN.

    Raises:
        ValueError: If ``T06`` does not have shape ``(..., 4, 4)``.
    """
    T, lead = flatten_poses(T06)
    n = T.shape[0]
    R6 = T[:, :3, :3].reshape(n, 1, 1, 1, 3, 3)
    D = T[:, :3, 3] - np.array([0.0, 0.0, d1])          # O6 − O2
    p = -np.einsum("nji,nj->ni", T[:, :3, :3], D)        # O2 in frame 6
    px, py, pz = (p[:, k].reshape(n, 1, 1, 1) for k in range(3))
    L2 = np.einsum("ni,ni->n", D, D).reshape(n, 1, 1, 1)

    sgn4 = np.array([1.0, -1.0]).reshape(1, 2, 1, 1)
    sgn6 = np.array([1.0, -1.0]).reshape(1, 1, 2, 1)
    sgn2 = np.array([1.0, -1.0]).reshape(1, 1, 1, 2)
    K = a3 * a3 + a4 * a4 + d3 * d3 + d5 * d5
    A, B = a3 * a4 + d3 * d5, a4 * d3 - a3 * d5

    with np.errstate(divide="ignore", invalid="ignore"):
        # --- q4 from the shoulder–wrist distance.
        c = (L2 - K) / (2.0 * np.hypot(A, B))
        ok4 = np.abs(c) <= 1.0 + reach_tol
        q4 = np.arctan2(B, A) + sgn4 * np.arccos(np.clip(c, -1.0, 1.0))
        c4, s4 = np.cos(q4), np.sin(q4)
        w = -a3 * c4 - d3 * s4 - a4
        h = a3 * s4 - d3 * c4 - d5

        # --- q6, q5 from the shoulder point seen in frame 6.
        rho = np.hypot(px, py)
        r6 = h / rho
        ok6 = (np.abs(r6) <= 1.0 + reach_tol) & (rho > 0)
        q6 = np.arctan2(px, py) + sgn6 * np.arccos(np.clip(r6, -1.0, 1.0))
        c6, s6 = np.cos(q6), np.sin(q6)
        sw = np.where(w < 0, -1.0, 1.0)
        q5 = np.arctan2(sw * pz, sw * (px * c6 - py * s6))

        # --- q1, q2, q3: ZYZ Euler angles of R03 = R06 R36ᵀ.
        R36 = _RX_P @ _rz(q4) @ _RX_M @ _rz(q5) @ _RX_P @ _rz(q6)   # (n, 2, 2, 1, 3, 3)
        R03 = R6 @ np.swapaxes(R36, -1, -2)
        r13, r23, r33 = R03[..., 0, 2], R03[..., 1, 2], R03[..., 2, 2]
        r31, r32 = R03[..., 2, 0], R03[..., 2, 1]
        s2abs = np.hypot(r13, r23)
        singular = s2abs < shoulder_tol
        q2 = np.arctan2(sgn2 * s2abs, r33)
        q1 = np.where(singular, 0.0, np.arctan2(sgn2 * r23, sgn2 * r13))
        q3 = np.where(singular, np.arctan2(R03[..., 1, 0], R03[..., 0, 0]),
                      np.arctan2(sgn2 * r32, -sgn2 * r31))

    shape = (n, 2, 2, 2)
    qs = np.stack([np.broadcast_to(t, shape) for t in (q1, q2, q3, q4, q5, q6)], axis=-1)
    qs = np.pi - np.mod(np.pi - qs.reshape(n, 8, 6), 2.0 * np.pi)
    valid = np.broadcast_to(ok4 & ok6, shape).reshape(n, 8) & np.isfinite(qs).all(axis=-1)
    qs[~valid] = np.nan
    return qs.reshape(lead + (8, 6)), valid.reshape(lead + (8,))
