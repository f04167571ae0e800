"""Front end of the batched weighted damped least-squares IK (see :mod:`.kernels`)."""

from __future__ import annotations

import numba
import numpy as np

from optdesign.errors import InputError, JointLimitError
from optdesign.ik.kernels import (
    DAMP_CONSTANT,
    DAMP_ERROR,
    DAMP_NAKAMURA,
    STATUS_CONVERGED,
    rigid_flags,
    solve_first,
    solve_pairs,
)
from optdesign.ik.result import STATUS_NOT_RUN, IKResult
from optdesign.ik.seeds import DEFAULT_SEED_COUNT, default_seeds
from optdesign.kinematics.numeric import fk_jacobian_batch

SEED_ORDERS = ("nearest", "given")
DAMPING = {"chan_lawrence": DAMP_ERROR, "nakamura": DAMP_NAKAMURA, "wampler": DAMP_CONSTANT}

#: Further seeds tried by default for the targets that no seed solved (``restarts=None`` with
#: seeds given as None or a count): with the paper's six, 48 searches at most per target.
DEFAULT_RESTARTS = 42
#: Up to this many targets to restart, the restart pass runs on the calling thread only.
SERIAL_RESTARTS = 64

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


def restart_count(seeds, restarts) -> int:
    """Number of restart seeds of :func:`solve_ik` for its ``seeds`` and ``restarts``.

    ``restarts`` itself, or by default (None) :data:`DEFAULT_RESTARTS` when ``seeds`` is None
    or a count and 0 for an explicit seed array (exactly those seeds).
    """
    if restarts is None:
        explicit = seeds is not None and not isinstance(seeds, (int, np.integer))
        return 0 if explicit else DEFAULT_RESTARTS
    if not isinstance(restarts, (int, np.integer)) or isinstance(restarts, bool) or restarts < 0:
        raise InputError(f"restarts must be a count >= 0 or None, got {restarts!r}")
    return int(restarts)


def restart_seeds(robot, n_seeds: int, count: int) -> np.ndarray:
    """The ``count`` restart seeds that follow ``n_seeds`` seeds, shape (count, n).

    Points ``n_seeds, n_seeds + 1, …`` of the seeds' scrambled Halton sequence, so after
    ``seeds=k`` they continue ``default_seeds(robot, k)``.
    """
    return np.ascontiguousarray(default_seeds(robot, n_seeds + count)[n_seeds:])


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
    restarts: int | None = None,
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
        restarts: Further seeds, tried one after another (in ``seed_order``, stopping at the
            first success) only for the targets that none of ``seeds`` solved: the next
            points of the seeds' scrambled Halton sequence (:func:`restart_seeds`). None
            (default): :data:`DEFAULT_RESTARTS` when ``seeds`` is None or a count, 0 when it
            is an explicit array (then exactly those seeds run, as the nested evaluator's
            callers expect). Without ``stop_at_first`` the restart search is one extra
            column of the result (status "not run" where the seeds solved the target).
        return_jacobian: Keep the Jacobian of C at every final q (used by the evaluator).

    Returns:
        An :class:`~optdesign.ik.result.IKResult`.
    """
    T = check_targets(targets)
    S = check_seeds(robot, seeds)
    n_restarts = restart_count(seeds, restarts)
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
        solve_first(*args, _seed_positions(g, S, seed_order), *opts, q, status, iters, pe, re,
                    used)
        shape, jac = (N, 1), None
    else:
        q, status, iters, pe, re, J = run_all_pairs(args, opts)
        shape = (N, nS)
        jac = J.reshape(N, nS, 6, n) if return_jacobian else None
        used = np.full(N, nS, dtype=np.int64)
    status = status.reshape(shape)
    q, pe, re, iters = q.reshape(*shape, n), pe.reshape(shape), re.reshape(shape), \
        iters.reshape(shape)
    R = restart_seeds(robot, nS, n_restarts) if n_restarts else np.empty((0, n))
    if n_restarts:
        fail = np.flatnonzero(~(status == STATUS_CONVERGED).any(axis=1))
        if not stop_at_first:  # one more column: the restart search
            q = np.concatenate([q, np.full((N, 1, n), np.nan)], axis=1)
            status = np.concatenate([status, np.full((N, 1), STATUS_NOT_RUN)], axis=1)
            pe = np.concatenate([pe, np.full((N, 1), np.inf)], axis=1)
            re = np.concatenate([re, np.full((N, 1), np.inf)], axis=1)
            iters = np.concatenate([iters, np.zeros((N, 1), dtype=np.int64)], axis=1)
            if jac is not None:
                jac = np.concatenate([jac, np.full((N, 1, 6, n), np.nan)], axis=1)
        if fail.size:
            m = fail.size
            q2, st2 = np.empty((m, n)), np.empty(m, dtype=np.int64)
            it2, used2 = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
            pe2, re2 = np.empty(m), np.empty(m)
            args2 = args[:5] + (np.ascontiguousarray(T[fail]), R)
            # a few failures are cheaper on this thread than waking the pool on a busy host
            threads = numba.get_num_threads()
            numba.set_num_threads(1 if m <= SERIAL_RESTARTS else threads)
            try:
                solve_first(*args2, _seed_positions(g, R, seed_order), *opts, q2, st2, it2,
                            pe2, re2, used2)
            finally:
                numba.set_num_threads(threads)
            q[fail, -1], status[fail, -1], pe[fail, -1], re[fail, -1] = q2, st2, pe2, re2
            iters[fail, -1] += it2
            used[fail] += used2
            if jac is not None:
                jac[fail, -1] = fk_jacobian_batch(g, q2)[1]
    return IKResult(
        q=q,
        success=status == STATUS_CONVERGED,
        status=status,
        pos_err=pe,
        rot_err=re,
        iterations=iters,
        jacobian=jac,
        tol_pos=float(tol_pos),
        tol_rot=float(tol_rot),
        seeds=S,
        revolute=~g.prismatic,
        restart_seeds=R,
        seeds_used=used,
    )


def _seed_positions(g, S: np.ndarray, seed_order: str) -> np.ndarray:
    """Probe positions of the seeds for the nearest-first order (empty: the given order)."""
    if seed_order == "nearest":
        return fk_jacobian_batch(g, S)[0][:, :3, 3].copy()
    return np.empty((0, 3))
