"""Front end of the batched weighted damped least-squares IK (see :mod:`.kernels`)."""

from __future__ import annotations

import numpy as np

from optdesign.errors import InputError, JointLimitError
from optdesign.ik.batch import fk_jacobian_batch
from optdesign.ik.kernels import (
    DAMP_CONSTANT,
    DAMP_ERROR,
    DAMP_NAKAMURA,
    STATUS_CONVERGED,
    rigid_flags,
    solve_first,
    solve_pairs,
)
from optdesign.ik.result import IKResult
from optdesign.ik.seeds import DEFAULT_SEED_COUNT, default_seeds

SEED_ORDERS = ("nearest", "given")
DAMPING = {"chan_lawrence": DAMP_ERROR, "nakamura": DAMP_NAKAMURA, "wampler": DAMP_CONSTANT}

#: Default tolerances: tight enough that the optimiser's pose constraints hold.
TOL_POS = 1e-9  # [m]
TOL_ROT = 1e-9  # [rad]


def check_targets(targets: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Validate (N,4,4) or (4,4) targets as rigid transforms; returns (N,4,4) float64."""
    T = np.asarray(targets, dtype=float)
    if T.ndim == 2:
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InputError(f"targets must have shape (N, 4, 4), got {np.shape(targets)}")
    T = np.ascontiguousarray(T)
    ok = np.empty(T.shape[0], dtype=np.bool_)
    rigid_flags(T, float(tol), ok)
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        raise InputError(
            f"target {i} is not a rigid transform (R orthonormal with det 1, last row "
            f"[0 0 0 1], finite) within {tol:g}"
        )
    return T


def check_seeds(robot, seeds) -> np.ndarray:
    """Resolve ``seeds`` (None, a count or an (S, n) array) to an (S, n) array in limits."""
    if seeds is None:
        return default_seeds(robot, DEFAULT_SEED_COUNT)
    if isinstance(seeds, (int, np.integer)):
        return default_seeds(robot, int(seeds))
    S = np.asarray(seeds, dtype=float)
    if S.ndim == 1:
        S = S[None]
    if S.ndim != 2 or S.shape[1] != robot.nq or not np.isfinite(S).all():
        raise InputError(
            f"seeds must be a count or an (S, {robot.nq}) array of finite values, "
            f"got shape {np.shape(seeds)}"
        )
    bad = np.argwhere((S < robot.lower) | (S > robot.upper))
    if bad.size:
        s, j = map(int, bad[0])
        raise JointLimitError(j, S[s, j], robot.lower[j], robot.upper[j], what=f"seeds[{s}]")
    return np.ascontiguousarray(S)


def kernel_options(tol_pos=TOL_POS, tol_rot=TOL_ROT, max_iter=100, damping="chan_lawrence",
                   lam0=0.05, w0=1e-3, bias=1e-10, gain=0.01, w_e=None, w_q=None, n=6) -> tuple:
    """The option tuple of the kernels (see :func:`solve_ik` for the meaning)."""
    w_e = np.ones(6) if w_e is None else np.asarray(w_e, dtype=float)
    w_q = np.ones(n) if w_q is None else np.asarray(w_q, dtype=float)
    return (w_e, 1.0 / w_q, float(tol_pos), float(tol_rot), int(max_iter), DAMPING[damping],
            float(lam0), float(w0), float(bias), float(gain))


def run_all_pairs(args: tuple, opts: tuple):
    """Solve every (target, seed) pair with the kernel; no validation (internal, hot path).

    Args:
        args: ``(placements, tip, prismatic, lower, upper, targets (N,4,4), seeds (S,n))``.
        opts: From :func:`kernel_options`.

    Returns:
        Flat arrays over the N·S pairs (target-major): q, status, iterations, position
        error, rotation error, Jacobian.
    """
    T, S = args[5], args[6]
    N, nS, n = T.shape[0], S.shape[0], S.shape[1]
    m = N * nS
    target_of = np.repeat(np.arange(N), nS)
    seed_of = np.tile(np.arange(nS), N)
    q = np.empty((m, n))
    status = np.empty(m, dtype=np.int64)
    iters = np.empty(m, dtype=np.int64)
    pe, re = np.empty(m), np.empty(m)
    J = np.empty((m, 6, n))
    solve_pairs(*args, target_of, seed_of, *opts, q, status, iters, pe, re, J)
    return q, status, iters, pe, re, J


def solve_ik(
    robot,
    targets: np.ndarray,
    seeds=None,
    *,
    tol_pos: float = TOL_POS,
    tol_rot: float = TOL_ROT,
    max_iter: int = 100,
    damping: str = "chan_lawrence",
    lam0: float = 0.05,
    w0: float = 1e-3,
    bias: float = 1e-10,
    gain: float = 0.01,
    task_weights=None,
    joint_weights=None,
    stop_at_first: bool = False,
    seed_order: str = "nearest",
    return_jacobian: bool = True,
) -> IKResult:
    """Solve the full 6-D pose of the probe frame at C for many targets from many seeds.

    Args:
        robot: A :class:`~optdesign.robots.chain.Robot`.
        targets: (N, 4, 4) poses of the probe frame at C in the base frame.
        seeds: None (the paper's six spanning seeds), a count, or an (S, n) array in limits.
        tol_pos: Success tolerance on ‖p_t − p‖ [m].
        tol_rot: Success tolerance on the rotation angle of R_tᵀ R [rad].
        max_iter: DLS iterations per (target, seed).
        damping: ``chan_lawrence`` (λ² = E + bias, default), ``nakamura``
            (manipulability-based, λ₀ and w₀) or ``wampler`` (constant λ₀).
        lam0: λ₀ of the Nakamura and constant schedules.
        w0: Manipulability threshold w₀ of the Nakamura schedule.
        bias: Bias added to the error-damped λ² (Sugihara 2011) [m²].
        gain: Factor g of the error term of the error-damped schedule.
        task_weights: (6,) diagonal of W_e (position rows [1/m²], rotation rows [1/rad²]).
        joint_weights: (n,) diagonal of W_q.
        stop_at_first: Per target, stop at the first seed that converges (S runs become
            "up to S"); the result then has S = 1 holding that run.
        seed_order: With ``stop_at_first``: ``nearest`` tries first the seeds whose probe
            position is nearest the target's (the same seeds, a per-target order), ``given``
            keeps the order of ``seeds``. Without ``stop_at_first`` every seed is run.
        return_jacobian: Keep the Jacobian of C at every final q (used by the evaluator).

    Returns:
        An :class:`~optdesign.ik.result.IKResult`.
    """
    T = check_targets(targets)
    S = check_seeds(robot, seeds)
    if seed_order not in SEED_ORDERS:
        raise InputError(f"seed_order must be one of {SEED_ORDERS}, got {seed_order!r}")
    if damping not in DAMPING:
        raise InputError(f"damping must be one of {sorted(DAMPING)}, got {damping!r}")
    if not (tol_pos > 0 and tol_rot > 0 and max_iter >= 1):
        raise InputError("tolerances must be positive and max_iter >= 1")
    n, N, nS = robot.nq, T.shape[0], S.shape[0]
    w_e = np.ones(6) if task_weights is None else np.asarray(task_weights, dtype=float)
    w_q = np.ones(n) if joint_weights is None else np.asarray(joint_weights, dtype=float)
    if w_e.shape != (6,) or w_q.shape != (n,) or (w_e <= 0).any() or (w_q <= 0).any():
        raise InputError(f"task_weights must be 6 and joint_weights {n} positive values")
    g = robot.geometry
    args = (np.ascontiguousarray(g.placements), np.ascontiguousarray(g.tip),
            np.ascontiguousarray(g.prismatic), robot.lower.copy(), robot.upper.copy(), T, S)
    opts = kernel_options(tol_pos, tol_rot, max_iter, damping, lam0, w0, bias, gain, w_e, w_q, n)
    if stop_at_first:
        q = np.empty((N, n))
        status = np.empty(N, dtype=np.int64)
        iters = np.empty(N, dtype=np.int64)
        pe, re = np.empty(N), np.empty(N)
        used = np.empty(N, dtype=np.int64)
        if seed_order == "nearest":
            seed_positions = fk_jacobian_batch(g, S)[0][:, :3, 3].copy()
        else:
            seed_positions = np.empty((0, 3))
        solve_first(*args, seed_positions, *opts, q, status, iters, pe, re, used)
        shape, jac = (N, 1), None
    else:
        q, status, iters, pe, re, J = run_all_pairs(args, opts)
        shape = (N, nS)
        jac = J.reshape(N, nS, 6, n) if return_jacobian else None
    status = status.reshape(shape)
    return IKResult(
        q=q.reshape(*shape, n),
        success=status == STATUS_CONVERGED,
        status=status,
        pos_err=pe.reshape(shape),
        rot_err=re.reshape(shape),
        iterations=iters.reshape(shape),
        jacobian=jac,
        tol_pos=float(tol_pos),
        tol_rot=float(tol_rot),
        seeds=S,
        revolute=~g.prismatic,
    )
