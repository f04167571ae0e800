"""Certification of the multistart IK by the UR5's closed-form branches.

For the UR5 every target has at most eight IK branches (:mod:`.analytic_ur5`); the best by
μ̃ among the κ-feasible ones is the true optimum of the inner problem of Algorithm 1, so we
can report whether the multistart found it. For the UR5+1, fixing θ7 leaves a UR5 with a
tool: a θ7 sweep with the closed form gives the best μ̃ on the sweep grid (an upper bound on
the best over the continuum, tight as the grid is refined).

Geometry (see :mod:`optdesign.robots.geometry`): ``T_C = T_06(q_1..6; d6) · X(θ7)`` with
``X = Tz(−d6) · tip`` for the UR5 and ``X = Tz(−d6) · P_7 · Rz(θ7) · tip`` for the UR5+1,
where ``T_06`` is the standard-DH UR5 chain with ``α_6 = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optdesign.errors import InputError
from optdesign.ik.analytic_ur5 import ur5_fk, ur5_ik
from optdesign.index import mu_kappa_at, torque_weights
from optdesign.robots.transforms import rigid_inverse, rot_z, trans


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


def closed_form_solutions(robot, targets: np.ndarray, theta7: np.ndarray | None = None):
    """All closed-form IK solutions of ``targets`` (N, 4, 4).

    Args:
        robot: UR5 or UR5+1 chain.
        targets: Poses of the probe frame at C in the base frame.
        theta7: For the UR5+1, the θ7 grid [rad] (default: 91 values over its limits).

    Returns:
        (q, valid): (N, K, n) solutions and (N, K) validity, K = 8 × len(θ7 grid).
    """
    par = ur5_parameters(robot)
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


@dataclass(frozen=True)
class Certification:
    """Per-target comparison of the multistart's choice with the closed-form optimum.

    Attributes:
        mu_closed_form: (N,) best μ̃ over κ-feasible closed-form branches (inf if none).
        q_closed_form: (N, n) that branch (NaN if none).
        n_feasible: (N,) number of κ-feasible closed-form branches.
        mu_multistart: (N,) μ̃ of the multistart's choice (inf if it found none).
        found_best: (N,) multistart within ``rtol`` of the closed-form optimum (or better,
            which can happen only on the UR5+1's θ7 grid).
    """

    mu_closed_form: np.ndarray
    q_closed_form: np.ndarray
    n_feasible: np.ndarray
    mu_multistart: np.ndarray
    found_best: np.ndarray


def certify(robot, targets: np.ndarray, mu_multistart: np.ndarray, *, kappa_max: float,
            w_u: np.ndarray, theta7: np.ndarray | None = None,
            rtol: float = 1e-6) -> Certification:
    """Compare the multistart's best μ̃ per target with the closed-form best (module doc)."""
    q, valid = closed_form_solutions(robot, targets, theta7)
    q_safe = np.where(valid[..., None], q, 0.0)
    mu, kappa = mu_kappa_at(robot.geometry, q_safe, torque_weights(robot.effort), w_u,
                            robot.length_scale)
    feasible = valid & (kappa < kappa_max)
    mu = np.where(feasible, mu, np.inf)
    best = np.argmin(mu, axis=1)
    idx = np.arange(len(best))
    mu_cf = mu[idx, best]
    q_cf = np.where(np.isfinite(mu_cf)[:, None], q[idx, best], np.nan)
    mu_ms = np.asarray(mu_multistart, dtype=float)
    found = mu_ms <= mu_cf * (1 + rtol)
    return Certification(mu_cf, q_cf, feasible.sum(axis=1), mu_ms, found)
