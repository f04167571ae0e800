"""A damped least-squares tracker of pose sequences, on whole batches.

The tracker moves a batch of configurations along batches of probe poses with the damped
least-squares step ``dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`` (``e`` = position error of C and the
log-map rotation error, base frame), clamped to the joint limits. Frames, Jacobians and the
pose error come from :mod:`optdesign.kinematics.numeric`; the tracker does not depend on the
optimiser's IK.
"""

from __future__ import annotations

import numpy as np

from optdesign.kinematics.numeric import fk_jacobian_batch, pose_errors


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
            T, J = fk_jacobian_batch(robot.geometry, qa)
            e = pose_errors(Tt, T)
            done = (np.linalg.norm(e[:, :3], axis=1) < tol_pos) & (
                np.linalg.norm(e[:, 3:], axis=1) < tol_rot)
            if done.all() or it == iterations:
                break
            act = ~done
            J = J[act]
            A = J @ np.swapaxes(J, -1, -2) + lam2
            dq = np.einsum("bji,bj->bi", J, np.linalg.solve(A, e[act][..., None])[..., 0])
            qa[act] = np.clip(qa[act] + dq, robot.lower, robot.upper)
        q[rows] = qa
        ok[rows, k] = done
        alive[rows[~done]] = False
        Q[:, k] = q
    return Q, ok
