"""Compiled (Numba) kernels of the damped least-squares IK.

The chain is given as its constant placements (see :mod:`optdesign.robots.geometry`); its
pose, Jacobian and pose error come from :mod:`optdesign.kinematics.numeric` (compiled into
these loops). One call solves many (target, seed) pairs in parallel, so the Python overhead
is paid once per batch.

Weighted damped least squares (Nakamura & Hanafusa 1986, the method paper 001 cites):

    Δq = W_q⁻¹ Jᵀ (J W_q⁻¹ Jᵀ + λ² W_e⁻¹)⁻¹ e

which minimises ``‖e − J Δq‖²_{W_e} + λ² ‖Δq‖²_{W_q}``. ``e = (p_t − p, log(R_t Rᵀ))`` is the
pose error in the base frame (position [m], rotation vector [rad]). Damping schedules λ²:

* ``DAMP_ERROR`` (Chan & Lawrence 1988, error-damped; with Sugihara's bias):
  ``λ² = g · ½ eᵀ W_e e + b``;
* ``DAMP_NAKAMURA`` (Nakamura & Hanafusa 1986, manipulability-based):
  ``λ² = λ₀² (1 − w/w₀)²`` if ``w = √det(J W_q⁻¹ Jᵀ) < w₀`` else 0;
* ``DAMP_CONSTANT`` (Wampler 1986, fixed damping): ``λ² = λ₀²``.

Joints at a limit whose step would push outwards are frozen (their ``W_q⁻¹`` entry set to
zero and the step recomputed); revolute joints whose range spans a full turn (the UR5's ±2π)
wrap by 2π instead, since q and q ∓ 2π are the same pose. Every step is projected onto the
joint limits and accepted only if it lowers ``E = ½ eᵀ W_e e`` (backtracking by halving, at
most ``MAX_HALVINGS`` trials). A run that makes little progress (E falls by less than 10 % for
``MAX_SLOW`` iterations in a row) is abandoned as stalled, so a hopeless seed costs few
iterations. The constants and the default bias of the error-damped schedule were chosen on
FK of 10,000 random configurations (``optdesign bench ik``): they set how soon a seed caught
in a local minimum of E is given up, which is where most of the time of a batch goes.

The parallel loops hand each thread interleaved shares of the work, so that slow (failing)
and fast runs spread evenly over the threads; scratch arrays are allocated once per share.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from optdesign.kinematics.numeric import fk_jacobian, normal_matrix, pose_error

DAMP_ERROR = 0
DAMP_NAKAMURA = 1
DAMP_CONSTANT = 2

STATUS_CONVERGED = 0
STATUS_NO_CONVERGENCE = 1
STATUS_LIMIT_BOUND = 2
STATUS_SINGULAR = 3

MAX_HALVINGS = 6
MAX_STEP = 1.0  # largest joint step per iteration [rad] / [m]
SLOW_RATIO = 0.9  # an iteration that keeps more than this share of E is "slow"
MAX_SLOW = 5  # consecutive slow iterations before a run is abandoned as stalled
TWO_PI = 2.0 * math.pi
WRAP_MARGIN = 1e-9  # a joint wraps if its range is at least 2π + this [rad]
PARALLEL_CHUNKS = 64  # work items of the parallel loops (each an interleaved share)


@nb.njit(cache=True)
def _cholesky_solve(A, b, x):
    """Solve the SPD system A x = b in place (A is overwritten); False if not SPD."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if s <= 0.0:
            return False
        A[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / A[j, j]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * x[k]
        x[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= A[k, i] * x[k]
        x[i] = s / A[i, i]
    return True


@nb.njit(cache=True)
def _sqrt_det(A):
    """√det(A) of a symmetric PSD 6×6 matrix via Cholesky (0 if not positive definite)."""
    B = A.copy()
    w = 1.0
    for j in range(6):
        s = B[j, j]
        for k in range(j):
            s -= B[j, k] * B[j, k]
        if s <= 0.0:
            return 0.0
        B[j, j] = math.sqrt(s)
        w *= B[j, j]
        for i in range(j + 1, 6):
            t = B[i, j]
            for k in range(j):
                t -= B[i, k] * B[j, k]
            B[i, j] = t / B[j, j]
    return w


@nb.njit(cache=True)
def _weighted_energy(e, w_e):
    E = 0.0
    for i in range(6):
        E += w_e[i] * e[i] * e[i]
    return 0.5 * E


@nb.njit(cache=True)
def work_arrays(n):
    """Scratch arrays of :func:`solve_one` for an n-joint chain (allocated once per thread)."""
    return (np.empty((4, 4)), np.empty((4, 4)), np.empty((n, 3)), np.empty((n, 3)),
            np.empty(6), np.empty(6), np.empty((6, 6)), np.empty(6), np.empty(n),
            np.empty(n), np.empty((6, n)), np.empty(n))


@nb.njit(cache=True, inline="always")
def _project(q, dq, alpha, lower, upper, wrap, q_new):
    """q_new = q + α dq, wrapped by 2π on full-turn joints, then clipped to the limits."""
    for k in range(q.shape[0]):
        v = q[k] + alpha * dq[k]
        if wrap[k]:
            if v > upper[k]:
                v -= TWO_PI
            elif v < lower[k]:
                v += TWO_PI
        q_new[k] = min(max(v, lower[k]), upper[k])


@nb.njit(cache=True)
def wrap_flags(lower, upper, prismatic):
    """Revolute joints whose range spans a full turn: q and q ∓ 2π are the same pose."""
    n = lower.shape[0]
    wrap = np.zeros(n, dtype=np.bool_)
    for k in range(n):
        wrap[k] = (not prismatic[k]) and upper[k] - lower[k] >= TWO_PI + WRAP_MARGIN
    return wrap


@nb.njit(cache=True)
def solve_one(P, tip, prismatic, lower, upper, wrap, Tt, q, w_e, wq_inv, tol_p, tol_r,
              max_iter, damping, lam0, w0, bias, gain, J, work):
    """Solve one target from the seed in ``q`` (overwritten with the result).

    ``work`` comes from :func:`work_arrays`; ``wrap`` from :func:`wrap_flags`.
    Returns (status, iterations, position error [m], rotation error [rad]).
    """
    n = q.shape[0]
    T, tmp, axes, origins, e, e_new, A, y, dq, q_new, J_new, wq = work
    for k in range(n):
        q[k] = min(max(q[k], lower[k]), upper[k])
    fk_jacobian(P, tip, prismatic, q, T, J, tmp, axes, origins)
    ep, er = pose_error(Tt, T, e)
    E = _weighted_energy(e, w_e)
    it = 0
    slow = 0
    status = STATUS_NO_CONVERGENCE
    while True:
        if ep < tol_p and er < tol_r:
            status = STATUS_CONVERGED
            break
        if it >= max_iter:
            break
        it += 1
        # joints at a limit whose step would push outwards are frozen (active set);
        # full-turn joints wrap instead and are never frozen
        for k in range(n):
            wq[k] = wq_inv[k]
        singular = False
        for _pass in range(n + 1):
            normal_matrix(J, wq, A)
            if damping == DAMP_ERROR:
                lam2 = gain * E + bias
            elif damping == DAMP_NAKAMURA:
                w = _sqrt_det(A)  # w = √det(J W_q⁻¹ Jᵀ)
                lam2 = lam0 * lam0 * (1.0 - w / w0) ** 2 if w < w0 else 0.0
                lam2 += bias
            else:
                lam2 = lam0 * lam0
            for i in range(6):
                A[i, i] += lam2 / w_e[i]
            if not _cholesky_solve(A, e, y):
                singular = True
                break
            frozen = False
            for k in range(n):
                s = 0.0
                for i in range(6):
                    s += J[i, k] * y[i]
                dq[k] = wq[k] * s
                if wq[k] > 0.0 and not wrap[k] and ((q[k] <= lower[k] and dq[k] < 0.0)
                                                    or (q[k] >= upper[k] and dq[k] > 0.0)):
                    wq[k] = 0.0
                    frozen = True
            if not frozen:
                break
        if singular:
            status = STATUS_SINGULAR
            break
        big = 0.0
        for k in range(n):
            big = max(big, abs(dq[k]))
        if big > MAX_STEP:
            for k in range(n):
                dq[k] *= MAX_STEP / big
        alpha = 1.0
        accepted = False
        for _h in range(MAX_HALVINGS):
            _project(q, dq, alpha, lower, upper, wrap, q_new)
            fk_jacobian(P, tip, prismatic, q_new, T, J_new, tmp, axes, origins)
            ep_new, er_new = pose_error(Tt, T, e_new)
            E_new = _weighted_energy(e_new, w_e)
            if E_new < E:
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            # stalled: at a limit pushing outwards, or a local minimum / singular region
            status = STATUS_NO_CONVERGENCE
            for k in range(n):
                if not wrap[k] and ((q[k] <= lower[k] and dq[k] < 0.0)
                                    or (q[k] >= upper[k] and dq[k] > 0.0)):
                    status = STATUS_LIMIT_BOUND
            break
        slow = slow + 1 if E_new > SLOW_RATIO * E else 0
        for k in range(n):
            q[k] = q_new[k]
        for i in range(6):
            e[i] = e_new[i]
            for k in range(n):
                J[i, k] = J_new[i, k]
        ep, er, E = ep_new, er_new, E_new
        if slow >= MAX_SLOW and not (ep < tol_p and er < tol_r):
            break  # stalled in a local minimum of E (or creeping along a limit)
    if status == STATUS_NO_CONVERGENCE:
        for k in range(n):
            if not wrap[k] and (q[k] <= lower[k] + 1e-12 or q[k] >= upper[k] - 1e-12):
                status = STATUS_LIMIT_BOUND
    return status, it, ep, er


@nb.njit(cache=True, parallel=True)
def solve_pairs(P, tip, prismatic, lower, upper, targets, seeds, target_of, seed_of, w_e,
                wq_inv, tol_p, tol_r, max_iter, damping, lam0, w0, bias, gain,
                q_out, status, iters, pos_err, rot_err, J_out):
    """Solve every (target_of[k], seed_of[k]) pair in parallel; results indexed by k."""
    m = target_of.shape[0]
    n = lower.shape[0]
    wrap = wrap_flags(lower, upper, prismatic)
    n_chunks = min(m, PARALLEL_CHUNKS)
    for c in nb.prange(n_chunks):
        work = work_arrays(n)
        for k in range(c, m, n_chunks):  # interleaved: hard and easy pairs spread evenly
            q = q_out[k]
            q[:] = seeds[seed_of[k]]
            st, it, ep, er = solve_one(P, tip, prismatic, lower, upper, wrap,
                                       targets[target_of[k]], q, w_e, wq_inv, tol_p, tol_r,
                                       max_iter, damping, lam0, w0, bias, gain, J_out[k], work)
            status[k] = st
            iters[k] = it
            pos_err[k] = ep
            rot_err[k] = er


@nb.njit(cache=True)
def seed_order(Tt, seed_positions, order):
    """Seeds sorted by the distance of their probe position to the target's (nearest first)."""
    S = seed_positions.shape[0]
    d = np.empty(S)
    for s in range(S):
        dx = Tt[0, 3] - seed_positions[s, 0]
        dy = Tt[1, 3] - seed_positions[s, 1]
        dz = Tt[2, 3] - seed_positions[s, 2]
        d[s] = dx * dx + dy * dy + dz * dz
        order[s] = s
    for i in range(1, S):  # insertion sort, stable (ties keep the given order)
        j = i
        while j > 0 and d[order[j - 1]] > d[order[j]]:
            order[j - 1], order[j] = order[j], order[j - 1]
            j -= 1


@nb.njit(cache=True, parallel=True)
def solve_first(P, tip, prismatic, lower, upper, targets, seeds, seed_positions, w_e, wq_inv,
                tol_p, tol_r, max_iter, damping, lam0, w0, bias, gain, q_out, status, iters,
                pos_err, rot_err, used):
    """Per target, try the seeds and stop at the first converged one.

    With ``seed_positions`` (S, 3) (the probe position of every seed) the seeds are tried
    nearest first; with an empty (0, 3) array, in the given order.
    """
    N = targets.shape[0]
    S = seeds.shape[0]
    n = lower.shape[0]
    wrap = wrap_flags(lower, upper, prismatic)
    n_chunks = min(N, PARALLEL_CHUNKS)
    for c in nb.prange(n_chunks):
        work = work_arrays(n)
        J = np.empty((6, n))
        order = np.empty(S, dtype=np.int64)
        for t in range(c, N, n_chunks):
            if seed_positions.shape[0] == S:
                seed_order(targets[t], seed_positions, order)
            else:
                for s in range(S):
                    order[s] = s
            total = 0
            q = q_out[t]
            for r in range(S):
                q[:] = seeds[order[r]]
                st, it, ep, er = solve_one(P, tip, prismatic, lower, upper, wrap, targets[t],
                                           q, w_e, wq_inv, tol_p, tol_r, max_iter, damping,
                                           lam0, w0, bias, gain, J, work)
                total += it
                status[t] = st
                pos_err[t] = ep
                rot_err[t] = er
                used[t] = r + 1
                if st == STATUS_CONVERGED:
                    break
            iters[t] = total


@nb.njit(cache=True)
def rigid_flags(T, tol, ok):
    """ok[k] = whether T[k] is a rigid transform within ``tol`` (compiled ``is_rigid``).

    Rigid: RᵀR = I, det R = 1, last row [0 0 0 1], all entries finite.
    """
    for k in range(T.shape[0]):
        A = T[k]
        good = True
        for i in range(4):
            for j in range(4):
                if not math.isfinite(A[i, j]):
                    good = False
        if good:
            good = (abs(A[3, 0]) < tol and abs(A[3, 1]) < tol and abs(A[3, 2]) < tol
                    and abs(A[3, 3] - 1.0) < tol)
        if good:
            for i in range(3):
                for j in range(3):
                    s = A[0, i] * A[0, j] + A[1, i] * A[1, j] + A[2, i] * A[2, j]
                    if abs(s - (1.0 if i == j else 0.0)) >= tol:
                        good = False
        if good:
            det = (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
                   - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
                   + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))
            good = abs(det - 1.0) < tol
        ok[k] = good
