"""Branch exchange: a local search over the IK branch of every point.

The lifted NLP (:mod:`optdesign.optimize.lifted`) is local in the design *and* in the IK
branch of every point; its re-branching rounds (:func:`~optdesign.optimize.lifted.rebranch`)
move a point to another branch only where that branch is already better at the current
design. A branch that is worse at the current design (or just above κ̃ there) can still be
the better one once the design has moved with it, and the re-branching never tries it. An
*exchange* does: at a converged lifted optimum (x, q_1..q_N),

1. per point i, the candidates are the closed-form branches b of its target
   (:func:`~optdesign.ik.certify.closed_form_table`; for the UR5+1 and the Panda the best
   value of the 7th joint on its sweep, per branch) with κ_ib < ``kappa_relax`` · κ̃ that
   differ from q_i by more than ``min_joint_change`` in some joint (another branch, not
   the same one);
2. the candidates of all points are tried in the order of ``μ̃_ib(x) − μ̃_i(x)`` (the
   exchange that costs least at the current design first), at most ``candidates`` of
   them: the lifted NLP is solved from (x, q with q_i ← q_ib); if its objective is less
   than ``rebranch_within`` (relative) above the current M, it is re-branched (the design
   moved, so other points may now prefer other branches) and re-verified by the nested
   evaluator with its joints as extra seeds (the M that ranks designs everywhere in the
   study, ``M_reverified``);
3. the first exchange that lowers that M by more than ``rtol`` (relative) is kept and the
   search starts again from step 1 at the new optimum; it stops when none of the tried
   exchanges improves M (a local optimum of the joint space of design and branch
   assignment under single exchanges), or after ``max_exchanges`` kept exchanges.

M can only decrease from the start, every kept design is re-verified, and the search is
deterministic (no random numbers), so its result depends only on its start.
Chains without a closed form, and studies with a clearance requirement (the closed form
knows nothing of clearance), are returned unchanged.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from optdesign.errors import InputError, SolverError
from optdesign.ik.analytic_ur5 import largest_joint_change


@dataclass(frozen=True)
class ExchangeSettings:
    """Branch-exchange budget (the study's ``[exchange]`` table).

    Attributes:
        elites: Distinct best optima of the study's search the exchange starts from.
        elite_distance: Smallest scaled distance between two of them (as in hopping).
        candidates: Exchanges tried at one optimum before it counts as exchange-optimal.
        kappa_relax: Candidates may have κ up to this factor × κ̃ at the current design
            (the NLP then has to restore κ < κ̃ by moving the design).
        min_joint_change: A candidate must differ from the current configuration of its
            point by more than this in some joint [rad].
        max_exchanges: Kept exchanges at most per start.
        rebranch_within: An exchange solve is re-branched only if its objective is less
            than this (relative) above the current M.
        rtol: Relative decrease of M that keeps an exchange.
    """

    elites: int = 2
    elite_distance: float = 0.1
    candidates: int = 40
    kappa_relax: float = 1.5
    min_joint_change: float = 0.3
    max_exchanges: int = 40
    rebranch_within: float = 1.0
    rtol: float = 1e-6

    def __post_init__(self):
        for k in ("elites", "candidates", "max_exchanges"):
            if int(getattr(self, k)) < 1:
                raise InputError(f"exchange {k} must be >= 1, got {getattr(self, k)}")
        if self.kappa_relax < 1.0:
            raise InputError(f"exchange kappa_relax must be >= 1, got {self.kappa_relax}")
        if not self.min_joint_change > 0.0:
            raise InputError(f"exchange min_joint_change must be > 0 rad, got "
                             f"{self.min_joint_change}")
        if not 0.0 <= self.elite_distance <= 1.0:
            raise InputError(f"exchange elite_distance must lie in [0, 1], got "
                             f"{self.elite_distance}")
        if not self.rebranch_within >= 0.0:
            raise InputError(f"exchange rebranch_within must be >= 0, got "
                             f"{self.rebranch_within}")
        if not self.rtol >= 0.0:
            raise InputError(f"exchange rtol must be >= 0, got {self.rtol}")


@dataclass(frozen=True)
class Exchange:
    """One kept exchange: point ``point`` moved to another branch, M before → after."""

    point: int
    M_before: float
    M_after: float
    solves: int


@dataclass(frozen=True)
class ExchangeOutcome:
    """The result of :func:`exchange_descent`.

    Attributes:
        result: The final :class:`~optdesign.optimize.lifted.LiftedResult`.
        M: Its re-verified M (``M_start`` if nothing was kept).
        M_start: Re-verified M of the start.
        exchanges: The kept exchanges, in order.
        solves: Lifted NLP solves run (each with its re-branching rounds).
        stopped: ``"optimal"`` (no tried exchange improves), ``"max_exchanges"``, or
            ``"no closed form"``.
        wall_time: [s].
    """

    result: object
    M: float
    M_start: float
    exchanges: tuple[Exchange, ...]
    solves: int
    stopped: str
    wall_time: float


def exchange_candidates(evaluator, x: np.ndarray, q: np.ndarray, mu: np.ndarray,
                        settings: ExchangeSettings, grid_points: int = 31
                        ) -> list[tuple[float, int, np.ndarray]] | None:
    """The exchanges at a lifted optimum, cheapest first: ``(μ̃_ib − μ̃_i, i, q_ib)``.

    Step 1 of the module docstring. None for a chain without a closed form or under a
    clearance requirement.
    """
    from optdesign.ik.certify import closed_form_table
    from optdesign.robots import Robot

    pb = evaluator.problem
    if pb.clearance is not None:
        return None
    p_s, design = pb.split(x)
    robot = Robot(pb.spec, design)
    grid = None
    if pb.spec.nq == 7:
        grid = np.linspace(pb.joint_lower[6], pb.joint_upper[6], int(grid_points))
    try:
        qc, valid, mu_c, kappa_c = closed_form_table(robot, pb.target_poses(p_s),
                                                     w_u=pb.w_u, theta7=grid)
    except InputError:
        return None
    usable = valid & (kappa_c < settings.kappa_relax * pb.kappa_max)
    mu_c = np.where(usable, mu_c, np.inf)
    n_branch = 8  # entry 8 k + b is branch b at grid value k (closed_form_solutions)
    out = []
    for i in range(qc.shape[0]):
        for b in range(n_branch):
            slots = np.arange(b, qc.shape[1], n_branch)
            j = slots[int(np.argmin(mu_c[i, slots]))]
            if not np.isfinite(mu_c[i, j]):
                continue
            if largest_joint_change(qc[i, j], q[i]) <= settings.min_joint_change:
                continue  # the point's own branch
            out.append((float(mu_c[i, j] - mu[i]), i, qc[i, j].copy()))
    out.sort(key=lambda t: (t[0], t[1]))
    return out


def exchange_descent(evaluator, problem, start, reverify, settings: ExchangeSettings,
                     rounds: int = 8) -> ExchangeOutcome:
    """Branch exchanges from the converged lifted optimum ``start`` (module docstring).

    Args:
        evaluator: The robot's nested evaluator (:class:`~optdesign.problem.DesignEvaluator`).
        problem: Its :class:`~optdesign.optimize.lifted.LiftedProblem`.
        start: A converged :class:`~optdesign.optimize.lifted.LiftedResult`.
        reverify: ``reverify(result) -> M``, the study's re-verified M of a lifted result.
        settings: The budget.
        rounds: Re-branching rounds after each exchange solve.
    """
    from optdesign.optimize.lifted import rebranch

    t0 = time.perf_counter()
    if not start.success:
        raise InputError("exchange_descent needs a converged lifted start")
    best, M = start, float(reverify(start))
    M_start, kept, solves, stopped = M, [], 0, "optimal"
    while True:
        cands = exchange_candidates(evaluator, best.x, best.q, best.mu, settings)
        if cands is None:
            stopped = "no closed form"
            break
        improved = False
        for _, i, q_i in cands[: settings.candidates]:
            q0 = best.q.copy()
            q0[i] = q_i
            solves += 1
            try:
                res = problem.solve(best.x, q0)
                if not res.success or res.objective >= M * (1.0 + settings.rebranch_within):
                    continue  # too far above the current M for re-branching to win it back
                res = rebranch(evaluator, problem, res, rounds=rounds)
            except SolverError:
                continue  # IPOPT raised on this candidate: it cannot lower M
            M_new = float(reverify(res))
            if M_new < M * (1.0 - settings.rtol):
                kept.append(Exchange(i, M, M_new, solves))
                best, M, improved = res, M_new, True
                break
        if not improved:
            break
        if len(kept) >= settings.max_exchanges:
            stopped = "max_exchanges"
            break
    return ExchangeOutcome(best, M, M_start, tuple(kept), solves, stopped,
                           time.perf_counter() - t0)
