"""Certification of the multistart IK by closed-form branches (UR5, UR5+1, Panda).

For the UR5 every target has at most eight IK branches (:mod:`.analytic_ur5`); the best by
μ̃ among the κ-feasible ones is the true optimum of the inner problem of Algorithm 1, so we
can report whether the multistart found it. For the UR5+1, fixing θ7 leaves a UR5 with a
tool: a θ7 sweep with the closed form gives the best μ̃ on the sweep grid (an upper bound on
the best over the continuum, tight as the grid is refined). For the Panda, fixing q7 leaves
the geometric closed form of He & Liu (:mod:`.analytic_panda`, up to eight algebraic
branches, usually at most four within the limits): the same sweep over q7.

Which closed form a chain has is decided by its structure, not its name: the convention and
DOF select the candidate, and the decomposition must reproduce the chain's FK on random
configurations (:func:`ur5_parameters`, :func:`panda_parameters`).

Geometry (see :mod:`optdesign.robots.geometry`): ``T_C = T_06(q_1..6; d6) · X(θ7)`` with
``X = Tz(−d6) · tip`` for the UR5 and ``X = Tz(−d6) · P_7 · Rz(θ7) · tip`` for the UR5+1,
where ``T_06`` is the standard-DH UR5 chain with ``α_6 = 0``. Panda:
``T_C = T_06(q_1..6) · P_7 · Rz(q7) · tip`` with ``T_06`` the modified-DH frame 6.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optdesign.errors import InputError
from optdesign.ik.analytic_panda import panda_fk6, panda_ik6
from optdesign.ik.analytic_ur5 import ur5_fk, ur5_ik, wrap_to_limits
from optdesign.index import best_of_ties, mu_kappa_at, torque_weights
from optdesign.robots.transforms import rigid_inverse, rot_z, rot_z_batch, trans


def ur5_parameters(robot) -> dict[str, float]:
    """(d1, a2, a3, d4, d5, d6) of a UR5-like chain; raises InputError otherwise."""
    spec = robot.spec
    if spec.convention != "standard" or robot.nq not in (6, 7):
        raise InputError(f"closed-form certification needs a UR5 or UR5+1, got {robot.name}")
    r = lambda v: spec.resolve(v, robot.design)  # noqa: E731
    j = spec.joints
    par = dict(d1=r(j[0].d), a2=r(j[1].a), a3=r(j[2].a), d4=r(j[3].d), d5=r(j[4].d), d6=r(j[5].d))
    # self-check: the decomposition must reproduce the chain (catches non-UR5 tables)
    rng = np.random.default_rng(0)
    for q in robot.random_configurations(3, rng):
        T = ur5_fk(q[:6], **par) @ tail_transform(robot, par["d6"], q[6] if robot.nq == 7 else 0)
        if np.abs(T - robot.fk(q)).max() > 1e-9:
            raise InputError(f"{robot.name} is not a UR5-type chain; no closed form")
    return par


def tail_transform(robot, d6: float, theta7: float = 0.0) -> np.ndarray:
    """``X(θ7)``: pose of the probe frame at C in the UR5 DH frame 6 (module docstring)."""
    g = robot.geometry
    if robot.nq == 6:
        return trans(z=-d6) @ g.tip
    return trans(z=-d6) @ g.placements[6] @ rot_z(theta7) @ g.tip


def panda_parameters(robot) -> dict[str, float]:
    """(d1, d3, a3, a4, d5) of a Panda-like chain; raises InputError otherwise.

    The chain must be modified DH with seven revolute joints, and
    ``T_06(q_1..6) · P_7 · Rz(q7) · tip`` (:func:`~optdesign.ik.analytic_panda.panda_fk6`)
    must reproduce its FK (catches other tables: offsets, other twists, a moved base).
    """
    spec = robot.spec
    if spec.convention != "modified" or robot.nq != 7 or robot.geometry.prismatic.any():
        raise InputError(f"no Panda-type closed form for {robot.name}: needs 7 revolute "
                         "joints in modified DH")
    r = lambda v: spec.resolve(v, robot.design)  # noqa: E731
    j = spec.joints
    par = dict(d1=r(j[0].d), d3=r(j[2].d), a3=r(j[3].a), a4=r(j[4].a), d5=r(j[4].d))
    rng = np.random.default_rng(0)
    g = robot.geometry
    for q in robot.random_configurations(3, rng):
        T = panda_fk6(q[:6], **par) @ g.placements[6] @ rot_z(q[6]) @ g.tip
        if np.abs(T - robot.fk(q)).max() > 1e-9:
            raise InputError(f"{robot.name} is not a Panda-type chain; no closed form")
    return par


def _closed_form_kind(robot) -> tuple[str, dict[str, float]]:
    """("ur5", parameters) or ("panda", parameters); InputError for other chains."""
    if robot.spec.convention == "standard":
        return "ur5", ur5_parameters(robot)
    return "panda", panda_parameters(robot)


def _redundancy_grid(robot, theta7) -> np.ndarray:
    """The θ7 / q7 grid: 91 values over the joint's limits by default, else validated."""
    if theta7 is None:
        return np.linspace(robot.lower[6], robot.upper[6], 91)
    grid = np.asarray(theta7, dtype=float)
    if grid.ndim != 1 or grid.size == 0 or not np.isfinite(grid).all():
        raise InputError(f"the q7 grid must be a non-empty 1-D array of finite angles, got "
                         f"shape {grid.shape}")
    return grid


def _panda_solutions(robot, par: dict, targets, theta7) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form Panda branches over the q7 grid: (N, 8 G, 7) and (N, 8 G), q7-major."""
    from optdesign.ik.solve import check_targets

    T = check_targets(targets)
    grid = _redundancy_grid(robot, theta7)
    g = robot.geometry
    X_inv = rigid_inverse(g.placements[6] @ rot_z_batch(grid) @ g.tip)  # (G, 4, 4)
    q6, valid = panda_ik6(T[:, None] @ X_inv[None], **par)          # (N, G, 8, 6)
    q7 = np.broadcast_to(grid[None, :, None, None], q6.shape[:-1] + (1,))
    q, ok = wrap_to_limits(np.concatenate([q6, q7], axis=-1), robot.lower, robot.upper)
    q, ok = q[..., 0], ok[..., 0]                                    # one copy: spans < 2π
    valid = valid & ok.all(axis=-1)
    q[~valid] = np.nan
    N = T.shape[0]
    return q.reshape(N, -1, 7), valid.reshape(N, -1)


def closed_form_solutions(robot, targets: np.ndarray, theta7: np.ndarray | None = None):
    """All closed-form IK solutions of ``targets`` (N, 4, 4) within the joint limits.

    Args:
        robot: UR5, UR5+1 or Panda chain (detected by structure, module docstring).
        targets: Poses of the probe frame at C in the base frame.
        theta7: For the UR5+1 (θ7) and the Panda (q7), the grid of the 7th joint [rad]
            (default: 91 values over its limits).

    Returns:
        (q, valid): (N, K, n) solutions and (N, K) validity, K = 8 × len(grid), grid-major
        (entry ``8 k + b`` is branch b at grid value k). Invalid Panda entries hold NaN.

    Raises:
        InputError: No closed form for the chain; for the Panda also malformed targets or
            grid.
    """
    kind, par = _closed_form_kind(robot)
    if kind == "panda":
        return _panda_solutions(robot, par, targets, theta7)
    targets = np.asarray(targets, dtype=float)
    if robot.nq == 6:
        T06 = targets @ rigid_inverse(tail_transform(robot, par["d6"]))
        q, valid = ur5_ik(T06, **par)
        ok = valid & np.all((q >= robot.lower) & (q <= robot.upper), axis=-1)
        return q, ok
    grid = np.linspace(robot.lower[6], robot.upper[6], 91) if theta7 is None else theta7
    qs, oks = [], []
    for t7 in grid:
        T06 = targets @ rigid_inverse(tail_transform(robot, par["d6"], t7))
        q, valid = ur5_ik(T06, **par)
        q7 = np.concatenate([q, np.full(q.shape[:-1] + (1,), t7)], axis=-1)
        qs.append(q7)
        oks.append(valid & np.all((q7 >= robot.lower) & (q7 <= robot.upper), axis=-1))
    return np.concatenate(qs, axis=-2), np.concatenate(oks, axis=-1)


def closed_form_table(robot, targets: np.ndarray, *, w_u: np.ndarray,
                      theta7: np.ndarray | None = None):
    """Every closed-form solution of ``targets`` with its μ̃ and κ (eqs. 8, 11).

    Returns:
        (q, valid, mu, kappa): as :func:`closed_form_solutions`, and (N, K) μ̃ and κ, inf
        where a solution is not valid.
    """
    q, valid = closed_form_solutions(robot, targets, theta7)
    # μ̃ and κ of the valid branches only (elementwise, so the same numbers as over all
    # branches; the q7 sweep leaves most of the Panda's 728 slots per target invalid)
    mu, kappa = np.full(valid.shape, np.inf), np.full(valid.shape, np.inf)
    if valid.any():
        mu[valid], kappa[valid] = mu_kappa_at(robot.geometry, q[valid],
                                              torque_weights(robot.effort), w_u,
                                              robot.length_scale)
    return q, valid, mu, kappa


def _pair_solutions(robot, kind: str, par: dict, T: np.ndarray,
                    theta7: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 8 closed-form branches of each target ``T[m]`` with the 7th joint at ``theta7[m]``.

    Returns (M, 8, 7) solutions and (M, 8) validity (within the joint limits); the
    branches are those of :func:`closed_form_solutions` at one grid value.
    """
    g = robot.geometry
    if kind == "ur5":
        X = trans(z=-par["d6"]) @ g.placements[6] @ rot_z_batch(theta7) @ g.tip
        q6, valid = ur5_ik(T @ rigid_inverse(X), **par)
        q = np.concatenate([q6, np.broadcast_to(theta7[:, None, None], q6.shape[:-1] + (1,))],
                           axis=-1)
        return q, valid & np.all((q >= robot.lower) & (q <= robot.upper), axis=-1)
    X = g.placements[6] @ rot_z_batch(theta7) @ g.tip
    q6, valid = panda_ik6(T @ rigid_inverse(X), **par)
    q7 = np.broadcast_to(theta7[:, None, None], q6.shape[:-1] + (1,))
    q, ok = wrap_to_limits(np.concatenate([q6, q7], axis=-1), robot.lower, robot.upper)
    q, ok = q[..., 0], ok[..., 0]
    valid = valid & ok.all(axis=-1)
    q[~valid] = np.nan
    return q, valid


def boundary_refined_best(robot, targets: np.ndarray, *, w_u: np.ndarray, kappa_max: float,
                          grid_points: int = 721, bisections: int = 40
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Per target, the best κ-feasible closed-form solution, κ̃ boundaries included.

    For 7-joint chains the optimum of a point typically lies *on* its κ̃ boundary: μ̃
    falls as the arm nears a singularity, and near one the other joints move fast with
    θ7 / q7, so the feasible windows of a branch can be narrower than a grid step (the
    certification in ``results/filippeschi2021_paper/summary.md`` shows it for the UR5+1: its
    91-value sweep sums to far more than the lifted choice). So, besides every grid value,
    every change of feasibility of one branch between adjacent grid values (both within
    the limits) is bisected ``bisections`` times onto the κ̃ boundary, and its feasible
    end is a candidate too. For the UR5 this
    is the exact closed-form optimum (no redundancy).

    Returns:
        (mu (N,), q (N, n)): the best μ̃ and its configuration per target (inf / NaN where
        no solution is κ-feasible).
    """
    T = np.asarray(targets, dtype=float)
    grid = (np.linspace(robot.lower[6], robot.upper[6], int(grid_points))
            if robot.nq == 7 else None)
    q, valid, mu, kappa = closed_form_table(robot, T, w_u=w_u, theta7=grid)
    N = q.shape[0]
    feasible = valid & (kappa < kappa_max)
    flat = np.where(feasible, mu, np.inf)
    j = best_of_ties(flat)
    best_mu, best_q = flat[np.arange(N), j], q[np.arange(N), j].copy()
    best_q[~np.isfinite(best_mu)] = np.nan
    if grid is None:
        return best_mu, best_q
    i, mu_ok, q_ok = _boundary_ends(robot, T, grid, q, valid, mu, feasible,
                                    w_u=w_u, kappa_max=kappa_max, bisections=bisections)
    for m in np.argsort(mu_ok, kind="stable"):  # best first: the first wins per point
        if mu_ok[m] < best_mu[i[m]]:
            best_mu[i[m]], best_q[i[m]] = mu_ok[m], q_ok[m]
    return best_mu, best_q


def _boundary_ends(robot, T: np.ndarray, grid: np.ndarray, q, valid, mu, feasible, *,
                   w_u: np.ndarray, kappa_max: float, bisections: int):
    """The κ̃ boundaries of every branch between adjacent 7th-joint grid values, bisected.

    Every change of feasibility of one branch between adjacent grid values (both within
    the limits) is bisected ``bisections`` times onto the κ̃ boundary
    (:func:`boundary_refined_best`).

    Returns:
        (i (B,), mu (B,), q (B, n)): per bracket its target index and the μ̃ and
        configuration of its feasible end.
    """
    kind, par = _closed_form_kind(robot)
    N, n = q.shape[0], q.shape[-1]
    G = grid.size
    feas, val = feasible.reshape(N, G, 8), valid.reshape(N, G, 8)
    i, k, b = np.nonzero(val[:, :-1] & val[:, 1:] & (feas[:, :-1] != feas[:, 1:]))
    left = feas[i, k, b]                       # the feasible end of each bracket
    th_ok = np.where(left, grid[k], grid[k + 1])
    th_bad = np.where(left, grid[k + 1], grid[k])
    qg, mug = q.reshape(N, G, 8, n), mu.reshape(N, G, 8)
    q_ok = np.where(left[:, None], qg[i, k, b], qg[i, k + 1, b])
    mu_ok = np.where(left, mug[i, k, b], mug[i, k + 1, b])
    rows, w_t = np.arange(len(b)), torque_weights(robot.effort)
    for _ in range(int(bisections) if len(b) else 0):
        mid = 0.5 * (th_ok + th_bad)
        qm, vm = _pair_solutions(robot, kind, par, T[i], mid)
        qm, vm = qm[rows, b], vm[rows, b]
        mu_m, kap_m = np.full(len(b), np.inf), np.full(len(b), np.inf)
        if vm.any():
            mu_m[vm], kap_m[vm] = mu_kappa_at(robot.geometry, qm[vm], w_t, w_u,
                                              robot.length_scale)
        ok = vm & (kap_m < kappa_max)
        th_ok, th_bad = np.where(ok, mid, th_ok), np.where(ok, th_bad, mid)
        mu_ok, q_ok = np.where(ok, mu_m, mu_ok), np.where(ok[:, None], qm, q_ok)
    return i, mu_ok, q_ok


def kappa_feasible_candidates(robot, targets: np.ndarray, *, w_u: np.ndarray,
                              kappa_max: float, grid_points: int = 721, bisections: int = 40
                              ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per target, every κ-feasible closed-form solution, κ̃ boundaries included.

    The candidates :func:`boundary_refined_best` takes the best of: every branch within
    the limits with κ < κ̃ (for 7-joint chains at each of ``grid_points`` values of the
    7th joint), and for 7-joint chains the feasible end of every bisected κ̃ boundary.

    Returns:
        One ``(mu (K,), q (K, n))`` per target: μ̃ and configuration of each candidate, in
        grid order, then the boundary ends (K = 0 where none is κ-feasible).
    """
    T = np.asarray(targets, dtype=float)
    grid = (np.linspace(robot.lower[6], robot.upper[6], int(grid_points))
            if robot.nq == 7 else None)
    q, valid, mu, kappa = closed_form_table(robot, T, w_u=w_u, theta7=grid)
    feasible = valid & (kappa < kappa_max)
    out = [(mu[t][feasible[t]], q[t][feasible[t]]) for t in range(q.shape[0])]
    if grid is None:
        return out
    i, mu_ok, q_ok = _boundary_ends(robot, T, grid, q, valid, mu, feasible, w_u=w_u,
                                    kappa_max=kappa_max, bisections=bisections)
    return [(np.concatenate([m, mu_ok[i == t]]), np.concatenate([Q, q_ok[i == t]]))
            for t, (m, Q) in enumerate(out)]




@dataclass(frozen=True)
class WindowCandidate:
    """One IK window of one target: a start for the lifted NLP (:func:`window_candidates`).

    Attributes:
        point: Index of the target.
        mu: μ̃ of ``q`` [-].
        kappa: κ of ``q`` [-].
        q: The configuration (n,) [rad].
        feasible: Whether ``κ < κ̃`` at ``q`` (False for a near-feasible dip).
    """

    point: int
    mu: float
    kappa: float
    q: np.ndarray
    feasible: bool


def window_candidates(robot, targets: np.ndarray, *, w_u: np.ndarray, kappa_max: float,
                      grid_points: int = 721, near: float = 1.3) -> list[WindowCandidate]:
    """Every IK window of every target at this design, as a start for the lifted NLP.

    A window is a run of adjacent 7th-joint sweep values over which one closed-form
    branch is κ-feasible; its candidate is the sweep value of least μ̃ in the run. A
    *near-feasible dip* is a sweep value where a branch within the limits has a local
    minimum of κ along the sweep with ``κ̃ ≤ κ < near · κ̃``: no window at this design,
    but one may open as the design moves (the optimum's windows are often that narrow:
    :func:`boundary_refined_best`). For 6-joint chains the "sweep" is one value, so each
    branch within the limits with ``κ < near · κ̃`` is a candidate.

    Returns:
        The candidates of all targets, in target, branch, sweep order.
    """
    T = np.asarray(targets, dtype=float)
    G = int(grid_points) if robot.nq == 7 else 1
    grid = np.linspace(robot.lower[6], robot.upper[6], G) if robot.nq == 7 else None
    q, valid, mu, kappa = closed_form_table(robot, T, w_u=w_u, theta7=grid)
    N, n = q.shape[0], q.shape[-1]
    # (N, 8, G): branch-major along the sweep
    q = q.reshape(N, G, 8, n).transpose(0, 2, 1, 3)
    valid, mu, kappa = (a.reshape(N, G, 8).transpose(0, 2, 1) for a in (valid, mu, kappa))
    feasible = valid & (kappa < kappa_max)
    out: list[WindowCandidate] = []

    def add(i, b, k, ok):
        out.append(WindowCandidate(int(i), float(mu[i, b, k]), float(kappa[i, b, k]),
                                   q[i, b, k].copy(), ok))

    k_near = np.where(valid & ~feasible & (kappa < near * kappa_max), kappa, np.inf)
    left = np.concatenate([np.full((N, 8, 1), np.inf), k_near[..., :-1]], axis=-1)
    right = np.concatenate([k_near[..., 1:], np.full((N, 8, 1), np.inf)], axis=-1)
    dip = np.isfinite(k_near) & (k_near <= left) & (k_near <= right)
    if G > 1:  # a dip needs a neighbour on each side; at the ends it is the limit's
        dip[..., 0] = dip[..., -1] = False
    for i in range(N):
        for b in range(8):
            f = feasible[i, b]
            if f.any():
                edges = np.flatnonzero(np.diff(np.concatenate([[0], f.astype(int), [0]])))
                for start, stop in zip(edges[::2], edges[1::2]):
                    add(i, b, start + int(np.argmin(mu[i, b, start:stop])), True)
            for k in np.flatnonzero(dip[i, b]):
                add(i, b, k, False)
    return out


@dataclass(frozen=True)
class Certification:
    """Per-target comparison of the multistart's choice with the closed-form optimum.

    Attributes:
        mu_closed_form: (N,) best μ̃ over κ-feasible closed-form branches (inf if none).
        q_closed_form: (N, n) that branch (NaN if none).
        n_feasible: (N,) number of κ-feasible closed-form branches.
        mu_multistart: (N,) μ̃ of the multistart's choice (inf if it found none).
        found_best: (N,) multistart within ``rtol`` of the closed-form optimum (or better,
            which can happen only on the θ7 / q7 grid of the UR5+1 and the Panda).
    """

    mu_closed_form: np.ndarray
    q_closed_form: np.ndarray
    n_feasible: np.ndarray
    mu_multistart: np.ndarray
    found_best: np.ndarray


def certify(robot, targets: np.ndarray, mu_multistart: np.ndarray, *, kappa_max: float,
            w_u: np.ndarray, theta7: np.ndarray | None = None,
            rtol: float = 1e-6) -> Certification:
    """Compare the multistart's best μ̃ per target with the closed-form best (module doc).

    Raises:
        InputError: No closed form for the chain (see :func:`closed_form_solutions`).
    """
    q, valid, mu, kappa = closed_form_table(robot, targets, w_u=w_u, theta7=theta7)
    feasible = valid & (kappa < kappa_max)
    mu = np.where(feasible, mu, np.inf)
    best = best_of_ties(mu)  # branch order decides between tied branches
    idx = np.arange(len(best))
    mu_cf = mu[idx, best]
    q_cf = np.where(np.isfinite(mu_cf)[:, None], q[idx, best], np.nan)
    mu_ms = np.asarray(mu_multistart, dtype=float)
    found = mu_ms <= mu_cf * (1 + rtol)
    return Certification(mu_cf, q_cf, feasible.sum(axis=1), mu_ms, found)
