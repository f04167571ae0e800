"""Nested evaluator of a design (paper 001, Algorithm 1).

For a design vector ``x = (x_s, y_s, z_s, design…)``: build the end-effector, place the
patient at ``p_s``, solve the IK of every target point from the six seeds (``[ik] seeds``: a
count, or ``"adaptive"``, :mod:`optdesign.study.seed_count`), drop solutions
with ``κ ≥ κ̃``, keep the best ``μ̃`` per point (or the penalty 1e8 if none is left) and sum
``M = Σ λ_i μ̃_i`` (eq. 9). The problem (points, weights, bounds, κ̃, penalty) is a
:class:`~optdesign.problem.DesignProblem`; this module adds the IK settings and seeds.

Penalty modes: ``flat`` is the paper's (μ̃_i = 1e8); ``graded`` (our addition, the study
file says which is used) multiplies the penalty by ``1 + shortfall_i``, a measure of how far
point i is from feasibility (:meth:`~optdesign.problem.DesignProblem.graded_shortfall`), so
that a local solver started in an infeasible region has a slope to follow instead of a
plateau. Feasible designs get the same M in both modes.

Clearance requirement (the study's ``[clearance]`` table, absent by default):
after the κ filter, a solution is kept only if its sphere proxy
(:class:`~optdesign.clearance.spheres.ClearanceProxy`) clears the chest and the table by
the required distance; the graded penalty then adds ``deficit / L`` (the worst shortfall
of the proxy clearance, L the characteristic length) to the shortfall of every converged
run. Without the table no proxy is built and every number is as before.
"""

from __future__ import annotations

import numpy as np

from optdesign.errors import InputError
from optdesign.ik.seeds import default_seeds
from optdesign.ik.solve import kernel_options, run_all_pairs, solve_ik
from optdesign.index import best_of_ties
from optdesign.index_fast import mu_kappa
from optdesign.problem import DesignProblem, Evaluation, PointSet
from optdesign.robots import Robot
from optdesign.robots.geometry import chain_geometry
from optdesign.study.config import Study
from optdesign.study.problem import design_problem
from optdesign.study.reasons import point_reasons
from optdesign.study.seed_count import ADAPTIVE, MAX_SEEDS, adapt

__all__ = ["Evaluation", "NestedEvaluator", "PointSet"]


class NestedEvaluator:
    """Algorithm 1 of paper 001 for one robot of a study.

    Args:
        study: The study (bounds, W_u, penalty, κ̃, IK settings).
        robot_name: Robot name or file.
        points: ``"optimisation"`` (the 21 points E1…E5, P1…P16) or ``"grid48"``.

    Attributes:
        problem: The design problem (:func:`optdesign.study.problem.design_problem`); its
            fields (``spec``, ``points``, ``variables``, ``lower``, ``upper``, ``w_t``,
            ``w_u``, ``kappa_max``, ``joint_lower``, ``joint_upper``, ``clearance``) and
            ``split``, ``vector``, ``named``, ``infeasible_from`` are also read here.
        seeds: (S, n) IK seeds (they depend only on the limits and joint types).
    """

    problem: DesignProblem

    def __init__(self, study: Study, robot_name: str, points: str = "optimisation"):
        self.study = study
        self.problem = design_problem(study, robot_name, points)
        ik = study.ik
        self._opts = kernel_options(ik.tol_pos, ik.tol_rot, ik.max_iter, ik.damping,
                                    n=self.spec.nq)
        # seeds depend only on the limits and joint types, not on the design
        self.n_evaluations = 0
        self.seed_adaptation = None
        if ik.seeds == ADAPTIVE:  # as many as the targets need (optdesign.study.seed_count)
            self.seeds = default_seeds(Robot(self.spec), MAX_SEEDS, ik.seed, full_range=True)
            key = (str(study.robot_file(robot_name)), self.spec.path.read_text(), points,
                   study.patient, study.seed, tuple(self.lower), tuple(self.upper),
                   repr(ik), self.kappa_max)
            self.seed_adaptation = adapt(self, key)
            self.seeds = self.seeds[: self.seed_adaptation.count]
        else:
            self.seeds = default_seeds(Robot(self.spec), ik.seeds, ik.seed)

    # -- the problem's fields, read through the evaluator -----------------------------------
    spec = property(lambda self: self.problem.spec, doc="The chain.")
    patient = property(lambda self: self.problem.patient, doc="The patient model.")
    variables = property(lambda self: self.problem.variables, doc="Names of x.")
    lower = property(lambda self: self.problem.lower, doc="Lower bounds of x.")
    upper = property(lambda self: self.problem.upper, doc="Upper bounds of x.")
    w_t = property(lambda self: self.problem.w_t, doc="Joint-torque weights W_t.")
    w_u = property(lambda self: self.problem.w_u, doc="Wrench weights W_u.")
    kappa_max = property(lambda self: self.problem.kappa_max, doc="κ̃.")
    joint_lower = property(lambda self: self.problem.joint_lower, doc="Lower joint limits.")
    joint_upper = property(lambda self: self.problem.joint_upper, doc="Upper joint limits.")
    clearance = property(lambda self: self.problem.clearance,
                         doc="The clearance proxy, or None.")

    @property
    def points(self) -> PointSet:
        """The target points and their weights λ (the problem's)."""
        return self.problem.points

    @points.setter
    def points(self, points: PointSet) -> None:
        """Evaluate other target points from now on (the problem over ``points``)."""
        self.problem = self.problem.with_points(points)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, dict[str, float]]:
        """``p_s`` [m] and the end-effector design of a design vector."""
        return self.problem.split(x)

    def vector(self, named: dict[str, float]) -> np.ndarray:
        """Design vector from named values (all variables required)."""
        return self.problem.vector(named)

    def named(self, x: np.ndarray) -> dict[str, float]:
        """Named design values of a design vector."""
        return self.problem.named(x)

    @property
    def infeasible_from(self) -> float:
        """The smallest M of a design with an infeasible point (see the problem's)."""
        return self.problem.infeasible_from

    # -- evaluation ------------------------------------------------------------------------
    def certify(self, x: np.ndarray, mu: np.ndarray | None = None,
                grid_points: int | None = None):
        """Closed-form certification of the 21 points at design ``x`` (UR5, UR5+1), else None.

        ``mu``: the μ̃ chosen per point (compared with the best closed-form branch; zeros if
        None); ``grid_points``: the number of values of the 7th joint's sweep for 7-joint
        chains (default: the certification's own grid). Returns
        :class:`optdesign.ik.certify.Certification` (None for chains without a closed form).
        """
        from optdesign.ik.certify import certify

        p_s, design = self.split(x)
        mu = np.zeros(len(self.points.names)) if mu is None else mu
        grid = None
        if grid_points is not None and self.spec.nq == 7:
            grid = np.linspace(self.joint_lower[6], self.joint_upper[6], int(grid_points))
        try:
            return certify(Robot(self.spec, design), self.points.poses(p_s), mu,
                           kappa_max=self.kappa_max, w_u=self.w_u, theta7=grid)
        except InputError:
            return None

    def solve_from_seeds(self, x: np.ndarray, points: np.ndarray):
        """IK of the target points ``points`` (indices) at design ``x`` from every seed.

        Returns the :class:`optdesign.ik.result.IKResult` of
        :func:`optdesign.ik.solve_ik` with the study's IK settings.
        """
        p_s, design = self.split(x)
        ik = self.study.ik
        T = self.points.poses(p_s)[points]
        return solve_ik(Robot(self.spec, design), T, self.seeds, tol_pos=ik.tol_pos,
                        tol_rot=ik.tol_rot, max_iter=ik.max_iter, damping=ik.damping)

    def evaluate(self, x: np.ndarray, extra_seeds: np.ndarray | None = None) -> Evaluation:
        """Evaluate a design vector (Algorithm 1); see :class:`Evaluation`."""
        return self._evaluate(x, extra_seeds)[0]

    def evaluate_with_reasons(self, x: np.ndarray, extra_seeds: np.ndarray | None = None
                              ) -> tuple[Evaluation, list[str | None]]:
        """:meth:`evaluate` and, per point, why it is infeasible (None where it is feasible).

        The reasons are those of :func:`optdesign.study.reasons.point_reasons`: joint
        limit, no IK, κ above κ̃, contact.
        """
        e, status, kappa, margin = self._evaluate(x, extra_seeds)
        return e, point_reasons(status, kappa, self.kappa_max, margin)

    def usable_runs(self, x: np.ndarray) -> np.ndarray:
        """(N, S) whether each seed's run converges κ-feasibly at design ``x`` (no clearance)."""
        _, status, kappa, _ = self._evaluate(x, None)
        self.n_evaluations -= 1  # a measurement, not an evaluation of the search
        return (status == 0) & (kappa < self.kappa_max)

    def _evaluate(self, x: np.ndarray, extra_seeds: np.ndarray | None):
        """The evaluation and its (N, S) IK status, κ and proxy margin (or None)."""
        problem = self.problem
        p_s, design = self.split(x)
        g = chain_geometry(self.spec, self.spec.check_design(design))
        T = self.points.poses(p_s)
        seeds = self.seeds if extra_seeds is None else np.vstack([self.seeds, extra_seeds])
        args = (g.placements, g.tip, g.prismatic, self.joint_lower, self.joint_upper, T,
                np.ascontiguousarray(seeds))
        q, status, _, pe, re, J = run_all_pairs(args, self._opts)
        N, S, n = T.shape[0], seeds.shape[0], self.spec.nq
        ok = (status == 0).reshape(N, S)
        # μ̃ and κ of the converged runs only; achieved rotation = target within tolerance
        conv = np.flatnonzero(status == 0)
        mu, kappa = np.full(N * S, np.inf), np.full(N * S, np.inf)
        if conv.size:
            R = T[conv // S, :3, :3]
            mu[conv], kappa[conv] = mu_kappa(J[conv], R, self.w_t, self.w_u,
                                             self.spec.length_scale, self.kappa_max)
        mu, kappa = mu.reshape(N, S), kappa.reshape(N, S)
        usable = ok & (kappa < self.kappa_max)
        margin = None
        if self.clearance is not None:
            margin = np.full(N * S, np.nan)
            conv_q = q.reshape(N * S, n)[conv]
            margin[conv] = self.clearance.evaluate(design, p_s, conv_q, geometry=g).margin
            margin = margin.reshape(N, S)
            usable &= ok & (margin >= 0.0)
        mu_use = np.where(usable, mu, np.inf)
        best = best_of_ties(mu_use)  # seed order decides between tied solutions
        idx = np.arange(N)
        feasible = usable.any(axis=1)
        penalty = problem.point_penalty(ok, kappa, pe.reshape(N, S), re.reshape(N, S), margin)
        mu_i = np.where(feasible, mu_use[idx, best], penalty)
        qb = q.reshape(N, S, n)[idx, best]
        self.n_evaluations += 1
        return (Evaluation(
            x=np.asarray(x, dtype=float).copy(),
            M=float(np.dot(self.points.lam, mu_i)),
            mu=mu_i,
            q=np.where(feasible[:, None], qb, np.nan),
            kappa=np.where(feasible, kappa[idx, best], np.nan),
            pose_err=np.stack([pe.reshape(N, S)[idx, best], re.reshape(N, S)[idx, best]], 1),
            feasible=feasible,
            n_solutions=ok.sum(axis=1),
            clearance=None if margin is None else np.where(feasible, margin[idx, best], np.nan),
        ), status.reshape(N, S), kappa, margin)

    def __call__(self, x: np.ndarray) -> float:
        """M of a design vector (the objective of the outer problem)."""
        return self.evaluate(x).M
