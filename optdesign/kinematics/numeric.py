"""Placements → frames, Jacobian of C and the rotation log map, compiled with Numba.

A chain is given by its constant placements (:mod:`optdesign.robots.geometry`)::

    T_0C(q) = P_0 J(q_0) P_1 J(q_1) … P_{n-1} J(q_{n-1}) P_tip

each ``J`` a rotation about (revolute) or a translation along (prismatic) the local z axis.
This module is the one numeric definition of that chain product (:func:`fk_jacobian` for one
configuration, :func:`chain_frames` and :func:`fk_jacobian_batch` for batches), of the
geometric Jacobian of C (paper 001, eq. 1; rows ``v_C`` then ``ω``, base frame Σ_0) and of
the rotation log map ``log: SO(3) → so(3)`` on the whole range 0 ≤ θ ≤ π
(:func:`log_rotation`, :func:`rotation_log`). The compiled functions take plain arrays so
that the IK kernels (:mod:`optdesign.ik.kernels`) call them inside their own compiled loops;
the others take anything with the attributes of
:class:`~optdesign.robots.geometry.ChainGeometry` (``placements``, ``tip``, ``prismatic``).
The CasADi form of the same product is :mod:`optdesign.kinematics.symbolic`; the tests check
both against Pinocchio.

The IK's result depends on the last bit of these functions (its basin selection is
chaotic): keep the order of the floating-point operations when editing them. Numba's cache
of a caller (``cache=True``) in another module is not invalidated by an edit here: clear the
``__pycache__`` ``*.nbi``/``*.nbc`` files after changing this file.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from optdesign.errors import InputError


# -- chain product ---------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def mul_rigid(A, B, out):
    """Out = A @ B for rigid 4×4 transforms (last row implied, not written)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
        out[i, 3] = A[i, 0] * B[0, 3] + A[i, 1] * B[1, 3] + A[i, 2] * B[2, 3] + A[i, 3]


@nb.njit(cache=True, inline="always")
def move_joint(F, prismatic, q, T):
    """T = F · J(q): the joint frame ``F`` moved by ``q`` [rad] / [m] along its z axis.

    Rows 0–2 of ``T`` are written (the last row is implied).
    """
    if prismatic:
        for i in range(3):
            for j in range(3):
                T[i, j] = F[i, j]
            T[i, 3] = F[i, 3] + q * F[i, 2]
    else:
        c = math.cos(q)
        s = math.sin(q)
        for i in range(3):
            T[i, 0] = c * F[i, 0] + s * F[i, 1]
            T[i, 1] = -s * F[i, 0] + c * F[i, 1]
            T[i, 2] = F[i, 2]
            T[i, 3] = F[i, 3]


@nb.njit(cache=True)
def fk_jacobian(P, tip, prismatic, q, T, J, tmp, axes, origins):
    """Pose ``T`` (4×4) of C and its geometric Jacobian ``J`` (6×n, v then ω, base frame).

    Args:
        P: (n, 4, 4) placements ``P_i``.
        tip: (4, 4) ``P_tip``.
        prismatic: (n,) whether each joint is prismatic.
        q: (n,) configuration [rad] / [m].
        T: (4, 4) output, pose of C.
        J: (6, n) output, geometric Jacobian of C.
        tmp: (4, 4) scratch.
        axes: (n, 3) scratch; on return the z axis of every joint frame (base frame).
        origins: (n, 3) scratch; on return the origin of every joint frame [m].
    """
    n = q.shape[0]
    for i in range(4):
        for j in range(4):
            T[i, j] = 1.0 if i == j else 0.0
    for k in range(n):
        mul_rigid(T, P[k], tmp)
        for i in range(3):
            axes[k, i] = tmp[i, 2]
            origins[k, i] = tmp[i, 3]
        move_joint(tmp, prismatic[k], q[k], T)
    mul_rigid(T, tip, tmp)
    for i in range(3):
        for j in range(4):
            T[i, j] = tmp[i, j]
    px, py, pz = T[0, 3], T[1, 3], T[2, 3]
    for k in range(n):
        zx, zy, zz = axes[k, 0], axes[k, 1], axes[k, 2]
        if prismatic[k]:
            J[0, k], J[1, k], J[2, k] = zx, zy, zz
            J[3, k], J[4, k], J[5, k] = 0.0, 0.0, 0.0
        else:
            rx, ry, rz = px - origins[k, 0], py - origins[k, 1], pz - origins[k, 2]
            J[0, k] = zy * rz - zz * ry
            J[1, k] = zz * rx - zx * rz
            J[2, k] = zx * ry - zy * rx
            J[3, k], J[4, k], J[5, k] = zx, zy, zz


@nb.njit(cache=True, parallel=True)
def batch_fk_jacobian(P, tip, prismatic, Q, T_out, J_out):
    """Pose of C and its Jacobian (base frame) for every row of ``Q`` (M, n)."""
    M = Q.shape[0]
    n = Q.shape[1]
    for k in nb.prange(M):
        tmp = np.empty((4, 4))
        axes = np.empty((n, 3))
        origins = np.empty((n, 3))
        T = np.empty((4, 4))
        J = np.empty((6, n))
        fk_jacobian(P, tip, prismatic, Q[k], T, J, tmp, axes, origins)
        T_out[k] = T
        J_out[k] = J


@nb.njit(cache=True)
def _frames_kernel(P, prismatic, tail, Q, out):
    """out[b] = (Σ_0, the n joint frames after their motion, then the constant tail links)."""
    n = Q.shape[1]
    tmp = np.empty((4, 4))
    for b in range(Q.shape[0]):
        F = out[b]
        for i in range(4):
            for j in range(4):
                F[0, i, j] = 1.0 if i == j else 0.0
        for k in range(n):
            mul_rigid(F[k], P[k], tmp)
            move_joint(tmp, prismatic[k], Q[b, k], F[k + 1])
        for m in range(tail.shape[0]):
            mul_rigid(F[n + m], tail[m], F[n + m + 1])
        for k in range(1, F.shape[0]):
            F[k, 3, 0], F[k, 3, 1], F[k, 3, 2], F[k, 3, 3] = 0.0, 0.0, 0.0, 1.0


def chain_frames(geometry, Q: np.ndarray, tail=()) -> np.ndarray:
    """Frames of the chain at configurations ``Q`` in Σ_0 (``Robot.joint_poses`` layout).

    Args:
        geometry: The chain's placements (``robot.geometry``).
        Q: (…, n) configurations [rad] / [m].
        tail: Constant 4×4 links chained after the last joint frame, each on the previous
            one (``(geometry.tip,)`` gives C; ``(geometry.flange, T_p)`` the flange and G).

    Returns:
        (…, n+1+len(tail), 4, 4): the base, every joint frame after its motion, the tail.
    """
    Q = np.asarray(Q, dtype=float)
    lead, n = Q.shape[:-1], Q.shape[-1]
    links = np.ascontiguousarray(np.asarray(tail, dtype=float).reshape(-1, 4, 4))
    flat = np.ascontiguousarray(Q.reshape(-1, n))
    out = np.empty((flat.shape[0], n + 1 + links.shape[0], 4, 4))
    _frames_kernel(np.ascontiguousarray(geometry.placements),
                   np.ascontiguousarray(geometry.prismatic), links, flat, out)
    return out.reshape(*lead, *out.shape[1:])


def tip_poses(geometry, Q: np.ndarray) -> np.ndarray:
    """Poses (…, 4, 4) of the probe frame at C in Σ_0 for configurations ``Q`` (…, n)."""
    return chain_frames(geometry, Q, (geometry.tip,))[..., -1, :, :]


def fk_jacobian_batch(geometry, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses (…, 4, 4) of the probe frame at C and Jacobians (…, 6, n) for configurations Q.

    Args:
        geometry: The chain's placements (``robot.geometry``).
        Q: (…, n) joint configurations [rad] / [m].
    """
    Q = np.asarray(Q, dtype=float)
    lead, n = Q.shape[:-1], Q.shape[-1]
    flat = np.ascontiguousarray(Q.reshape(-1, n))
    T = np.empty((flat.shape[0], 4, 4))
    J = np.empty((flat.shape[0], 6, n))
    batch_fk_jacobian(np.ascontiguousarray(geometry.placements), np.ascontiguousarray(geometry.tip),
                      np.ascontiguousarray(geometry.prismatic), flat, T, J)
    T[:, 3, :] = (0.0, 0.0, 0.0, 1.0)
    return T.reshape(*lead, 4, 4), J.reshape(*lead, 6, n)


@nb.njit(cache=True)
def normal_matrix(J, wq, A):
    """A = J diag(wq) Jᵀ (6×6) of a 6×n Jacobian ``J`` and weights ``wq`` (n,)."""
    n = J.shape[1]
    for i in range(6):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += J[i, k] * wq[k] * J[j, k]
            A[i, j] = s
            A[j, i] = s


# -- log map ---------------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def log_rotation(m00, m01, m02, m10, m11, m12, m20, m21, m22):
    """Rotation vector ``θ a`` of the rotation matrix ``M = [m_ij]``, and θ [rad].

    ``θ = atan2(‖w‖/2, (tr M − 1)/2)`` with ``w = vee(M − Mᵀ) = 2 sin θ a``, accurate near 0
    and near π; ``θ a = θ/(2 sin θ) w`` except near π (sin θ ≤ 1e-7, cos θ < 0), where
    ``|a_i|`` come from the diagonal ``M_ii = cos θ + (1 − cos θ) a_i²``, their relative
    signs from the symmetric part and the overall sign from ``w``. At θ = π exactly both
    ``±π a`` are logs of M; the one returned has a largest component ≥ 0. ``exp`` of the
    result is M to ~1e-12, except just above the switch (1e-7 < sin θ < 1e-5, cos θ < 0)
    where the axis from the small ``w`` is accurate to ~ε/sin θ (≤ 3e-9 at sin θ = 1e-7);
    moving the switch would change the IK's results in their last bits, so it stays.

    Returns:
        ``(ωx, ωy, ωz, θ)`` with 0 ≤ θ ≤ π.
    """
    wx = m21 - m12
    wy = m02 - m20
    wz = m10 - m01
    s = 0.5 * math.sqrt(wx * wx + wy * wy + wz * wz)
    c = 0.5 * (m00 + m11 + m22 - 1.0)
    theta = math.atan2(s, c)
    if s > 1e-7 or c > 0.0:
        f = 0.5 if s < 1e-12 else 0.5 * theta / s  # θ/(2 sin θ) → 1/2 as θ → 0
        return f * wx, f * wy, f * wz, theta
    # θ ≈ π: |axis| from the diagonal, relative signs from the symmetric part,
    # overall sign from the (small) skew part w = 2 sin θ a
    d = 1.0 - c
    ax = math.sqrt(max(0.0, (m00 - c) / d))
    ay = math.sqrt(max(0.0, (m11 - c) / d))
    az = math.sqrt(max(0.0, (m22 - c) / d))
    if ax >= ay and ax >= az:
        ay = math.copysign(ay, m01 + m10)
        az = math.copysign(az, m02 + m20)
    elif ay >= az:
        ax = math.copysign(ax, m01 + m10)
        az = math.copysign(az, m12 + m21)
    else:
        ax = math.copysign(ax, m02 + m20)
        ay = math.copysign(ay, m12 + m21)
    if ax * wx + ay * wy + az * wz < 0.0:
        ax, ay, az = -ax, -ay, -az
    return theta * ax, theta * ay, theta * az, theta


@nb.njit(cache=True)
def pose_error(Tt, T, e):
    """``e = (p_t − p, log(R_t Rᵀ))`` (base frame); returns (‖e_p‖ [m], rotation angle [rad])."""
    for i in range(3):
        e[i] = Tt[i, 3] - T[i, 3]
    # M = R_t Rᵀ (scalars: no allocation in the inner loop)
    m00 = Tt[0, 0] * T[0, 0] + Tt[0, 1] * T[0, 1] + Tt[0, 2] * T[0, 2]
    m01 = Tt[0, 0] * T[1, 0] + Tt[0, 1] * T[1, 1] + Tt[0, 2] * T[1, 2]
    m02 = Tt[0, 0] * T[2, 0] + Tt[0, 1] * T[2, 1] + Tt[0, 2] * T[2, 2]
    m10 = Tt[1, 0] * T[0, 0] + Tt[1, 1] * T[0, 1] + Tt[1, 2] * T[0, 2]
    m11 = Tt[1, 0] * T[1, 0] + Tt[1, 1] * T[1, 1] + Tt[1, 2] * T[1, 2]
    m12 = Tt[1, 0] * T[2, 0] + Tt[1, 1] * T[2, 1] + Tt[1, 2] * T[2, 2]
    m20 = Tt[2, 0] * T[0, 0] + Tt[2, 1] * T[0, 1] + Tt[2, 2] * T[0, 2]
    m21 = Tt[2, 0] * T[1, 0] + Tt[2, 1] * T[1, 1] + Tt[2, 2] * T[1, 2]
    m22 = Tt[2, 0] * T[2, 0] + Tt[2, 1] * T[2, 1] + Tt[2, 2] * T[2, 2]
    e[3], e[4], e[5], theta = log_rotation(m00, m01, m02, m10, m11, m12, m20, m21, m22)
    return math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]), theta


@nb.njit(cache=True)
def _log_kernel(R, w, theta):
    for k in range(R.shape[0]):
        M = R[k]
        w[k, 0], w[k, 1], w[k, 2], theta[k] = log_rotation(
            M[0, 0], M[0, 1], M[0, 2], M[1, 0], M[1, 1], M[1, 2], M[2, 0], M[2, 1], M[2, 2])


@nb.njit(cache=True)
def _pose_error_kernel(Tt, T, e):
    for k in range(T.shape[0]):
        pose_error(Tt[k], T[k], e[k])


def _log_and_angle(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise InputError(f"rotation matrices must have shape (…, 3, 3), got {R.shape}")
    flat = np.ascontiguousarray(R.reshape(-1, 3, 3))
    w, theta = np.empty((flat.shape[0], 3)), np.empty(flat.shape[0])
    _log_kernel(flat, w, theta)
    return w.reshape(*R.shape[:-2], 3), theta.reshape(R.shape[:-2])


def rotation_log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors ``θ a`` (…, 3) of rotation matrices (…, 3, 3), 0 ≤ θ ≤ π."""
    return _log_and_angle(R)[0]


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Rotation angle θ [rad] of rotation matrices (…, 3, 3): the norm of the log map."""
    return _log_and_angle(R)[1]


def rotation_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (…, 3, 3) of rotation vectors (…, 3) (Rodrigues).

    ``exp([θ k]) = I + sin θ [k] + (1 − cos θ) [k]²`` with ``k`` the unit axis; below
    θ = 1e-12, ``I + [w]`` (exact to θ²).
    """
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)
    big = theta > 1e-12
    k = w / np.where(big, theta, 1.0)[..., None]
    K = np.zeros(w.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = k[..., 2], -k[..., 1], k[..., 0]
    s = np.where(big, np.sin(theta), 1.0)[..., None, None]  # tiny θ: K = [w], sin θ/θ = 1
    c = np.cos(theta)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def pose_errors(targets: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Errors ``[p_t − p, log(R_t Rᵀ)]`` (base frame) of poses (…, 4, 4), shape (…, 6)."""
    targets, T = np.broadcast_arrays(np.asarray(targets, dtype=float), np.asarray(T, dtype=float))
    lead = T.shape[:-2]
    e = np.empty((int(np.prod(lead, dtype=np.int64)), 6))
    _pose_error_kernel(np.ascontiguousarray(targets.reshape(-1, 4, 4)),
                       np.ascontiguousarray(T.reshape(-1, 4, 4)), e)
    return e.reshape(*lead, 6)
