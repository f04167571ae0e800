"""Batched forward kinematics and a damped least-squares tracker, in NumPy.

The collision checks need the frames of tens of thousands of configurations at once, so the
chain product ``T_0k = P_0 J(q_0) … P_{k-1} J(q_{k-1})`` of :mod:`optdesign.robots.geometry`
is evaluated here on whole batches (tested against ``Robot.joint_poses``). The tracker moves
a batch of configurations along batches of probe poses with the damped least-squares step
``dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`` (``e`` = position error of C and the log-map rotation error,
base frame), clamped to the joint limits; it is self-contained so that the collision package
does not depend on the optimiser's IK.
"""

from __future__ import annotations

import numpy as np


def _joint_motion(q: np.ndarray, prismatic: bool) -> np.ndarray:
    M = np.zeros(q.shape + (4, 4))
    M[..., 3, 3] = 1.0
    if prismatic:
        M[..., 0, 0] = M[..., 1, 1] = M[..., 2, 2] = 1.0
        M[..., 2, 3] = q
    else:
        c, s = np.cos(q), np.sin(q)
        M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1] = c, -s, s, c
        M[..., 2, 2] = 1.0
    return M


def batch_frames(robot, Q: np.ndarray) -> np.ndarray:
    """Joint frames of many configurations (``Robot.joint_poses`` layout).

    Args:
        robot: The chain.
        Q: (..., nq) configurations [rad] / [m].

    Returns:
        (..., nq+1, 4, 4): the base and every joint frame after its motion, in Σ_0.
    """
    g = robot.geometry
    Q = np.asarray(Q, dtype=float)
    out = np.empty(Q.shape[:-1] + (robot.nq + 1, 4, 4))
    out[..., 0, :, :] = np.eye(4)
    T = np.broadcast_to(np.eye(4), Q.shape[:-1] + (4, 4))
    for i in range(robot.nq):
        T = (T @ g.placements[i]) @ _joint_motion(Q[..., i], bool(g.prismatic[i]))
        out[..., i + 1, :, :] = T
    return out


def batch_tip(robot, frames: np.ndarray) -> np.ndarray:
    """Probe pose at C from joint frames: ``frames[..., -1] @ tip``, shape (..., 4, 4)."""
    return frames[..., -1, :, :] @ robot.geometry.tip


def batch_jacobian(robot, frames: np.ndarray, tip: np.ndarray) -> np.ndarray:
    """Geometric Jacobian of C (rows v_C then ω, base frame), shape (..., 6, nq)."""
    z = frames[..., 1:, :3, 2]
    o = frames[..., 1:, :3, 3]
    p = tip[..., None, :3, 3]
    prism = robot.geometry.prismatic
    lin = np.where(prism[:, None], z, np.cross(z, p - o))
    ang = np.where(prism[:, None], 0.0, z)
    return np.concatenate([np.swapaxes(lin, -1, -2), np.swapaxes(ang, -1, -2)], axis=-2)


def rotation_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis × angle) of rotation matrices (..., 3, 3), angle < π."""
    w = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                        R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    s = np.linalg.norm(w, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    theta = np.arctan2(s, c)
    scale = np.where(s > 1e-12, theta / np.where(s > 1e-12, s, 1.0), 1.0)
    return w * scale[..., None]


def rotation_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) (Rodrigues)."""
    theta = np.linalg.norm(w, axis=-1)
    k = w / np.where(theta > 1e-12, theta, 1.0)[..., None]
    K = np.zeros(w.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = k[..., 2], -k[..., 1], k[..., 0]
    s, c = np.sin(theta)[..., None, None], np.cos(theta)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def pose_error(target: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Error ``[p_t − p, log(R_t Rᵀ)]`` (base frame), shape (..., 6)."""
    dp = target[..., :3, 3] - T[..., :3, 3]
    dw = rotation_log(target[..., :3, :3] @ np.swapaxes(T[..., :3, :3], -1, -2))
    return np.concatenate([dp, dw], axis=-1)


def track(robot, q0: np.ndarray, targets: np.ndarray, *, tol_pos: float, tol_rot: float,
          iterations: int, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """Follow batches of pose sequences from start configurations by damped least squares.

    Args:
        robot: The chain.
        q0: (B, nq) start configurations [rad] / [m].
        targets: (B, K, 4, 4) probe poses at C to follow, in order.
        tol_pos: Position tolerance [m].
        tol_rot: Orientation tolerance [rad].
        iterations: Iterations allowed per pose.
        damping: λ [m].

    Returns:
        ``(Q, ok)``: (B, K, nq) configurations and (B, K) whether each pose was reached
        within the tolerances. A sequence stops at its first unreached pose: later poses
        are not tracked (``ok`` False, ``Q`` holds the last configuration).
    """
    B, K = targets.shape[:2]
    q = np.array(q0, dtype=float, copy=True)
    Q = np.empty((B, K, robot.nq))
    ok = np.zeros((B, K), dtype=bool)
    alive = np.ones(B, dtype=bool)  # a sequence stops at its first unreached pose
    lam2 = damping**2 * np.eye(6)
    for k in range(K):
        rows = np.flatnonzero(alive)
        if rows.size == 0:
            Q[:, k:] = q[:, None]
            break
        Tt = targets[rows, k]
        qa = q[rows]
        for it in range(iterations + 1):
            F = batch_frames(robot, qa)
            T = batch_tip(robot, F)
            e = pose_error(Tt, T)
            done = (np.linalg.norm(e[:, :3], axis=1) < tol_pos) & (
                np.linalg.norm(e[:, 3:], axis=1) < tol_rot)
            if done.all() or it == iterations:
                break
            act = ~done
            J = batch_jacobian(robot, F[act], T[act])
            A = J @ np.swapaxes(J, -1, -2) + lam2
            dq = np.einsum("bji,bj->bi", J, np.linalg.solve(A, e[act][..., None])[..., 0])
            qa[act] = np.clip(qa[act] + dq, robot.lower, robot.upper)
        q[rows] = qa
        ok[rows, k] = done
        alive[rows[~done]] = False
        Q[:, k] = q
    return Q, ok
