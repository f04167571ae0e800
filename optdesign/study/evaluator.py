"""Nested evaluator of a design (paper 001, Algorithm 1).

For a design vector ``x = (x_s, y_s, z_s, design…)``: build the end-effector, place the
patient at ``p_s``, solve the IK of every target point from the six seeds, drop solutions
with ``κ ≥ κ̃``, keep the best ``μ̃`` per point (or the penalty 1e8 if none is left) and sum
``M = Σ λ_i μ̃_i`` (eq. 9).

Penalty modes: ``flat`` is the paper's (μ̃_i = 1e8); ``graded`` (our addition, the study
file says which is used) multiplies the penalty by ``1 + shortfall_i``, a measure of how far
point i is from feasibility, so that a local solver started in an infeasible region has a
slope to follow instead of a plateau. Feasible designs get the same M in both modes.

Clearance requirement (issue 5, the study's ``[clearance]`` table, absent by default):
after the κ filter, a solution is kept only if its sphere proxy
(:class:`~optdesign.clearance.spheres.ClearanceProxy`) clears the chest and the table by
the required distance; the graded penalty then adds ``deficit / L`` (the worst shortfall
of the proxy clearance, L the characteristic length) to the shortfall of every converged
run. Without the table no proxy is built and every number is as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optdesign.errors import InputError
from optdesign.ik.seeds import default_seeds
from optdesign.ik.solve import kernel_options, run_all_pairs
from optdesign.index import torque_weights
from optdesign.index_fast import mu_kappa
from optdesign.patient import grid_targets, load_patient, optimisation_targets
from optdesign.robots import Robot, read_chain_spec
from optdesign.robots.geometry import chain_geometry
from optdesign.study.config import Study


@dataclass(frozen=True)
class PointSet:
    """Target points in the patient frame with their orientations (independent of ``p_s``)."""

    names: tuple[str, ...]
    positions_patient: np.ndarray  # (N, 3) [m]
    nearest_window: tuple[str, ...]
    lam: np.ndarray  # (N,)
    poses_at_origin: np.ndarray  # (N, 4, 4) poses for p_s = 0

    def take(self, idx) -> PointSet:
        """The points ``idx`` (a sequence of indices), in that order."""
        idx = np.asarray(idx, dtype=int)
        return PointSet(tuple(self.names[i] for i in idx), self.positions_patient[idx],
                        tuple(self.nearest_window[i] for i in idx), self.lam[idx],
                        self.poses_at_origin[idx])

    def poses(self, p_s: np.ndarray) -> np.ndarray:
        """Target poses (eq. 12) for the patient frame placed at ``p_s`` [m] (eq. 3)."""
        T = self.poses_at_origin.copy()
        T[:, :3, 3] += p_s
        return T


def _point_set(target_set) -> PointSet:
    return PointSet(tuple(target_set.names), np.asarray(target_set.positions_patient),
                    tuple(target_set.nearest_window), np.asarray(target_set.lam),
                    np.asarray(target_set.poses))


@dataclass(frozen=True)
class Evaluation:
    """Outcome of one design evaluation.

    Attributes:
        x: Design vector (``variables`` order) in [m] / [rad].
        M: Global index (eq. 9), penalties included.
        mu: (N,) μ̃ of every point (penalty where infeasible).
        q: (N, n) chosen configurations (NaN where infeasible).
        kappa: (N,) κ of the chosen configurations (NaN where infeasible).
        pose_err: (N, 2) position [m] and rotation [rad] error of the chosen configurations.
        feasible: (N,) whether a κ-feasible IK solution exists.
        n_solutions: (N,) number of converged seeds.
        clearance: (N,) proxy clearance margin of the chosen configurations [m] (clearance
            minus requirement, NaN where infeasible), or None without a requirement.
    """

    x: np.ndarray
    M: float
    mu: np.ndarray
    q: np.ndarray
    kappa: np.ndarray
    pose_err: np.ndarray
    feasible: np.ndarray
    n_solutions: np.ndarray
    clearance: np.ndarray | None = None

    @property
    def all_feasible(self) -> bool:
        """Whether every point has a κ-feasible solution."""
        return bool(self.feasible.all())

    @property
    def epsilon(self) -> float:
        """Uniformity ε = max μ̃ / min μ̃ (eq. 16) over these points (inf if infeasible)."""
        return float(self.mu.max() / self.mu.min()) if self.all_feasible else float("inf")


class NestedEvaluator:
    """Algorithm 1 of paper 001 for one robot of a study.

    Args:
        study: The study (bounds, W_u, penalty, κ̃, IK settings).
        robot_name: Robot name or file.
        points: ``"optimisation"`` (the 21 points E1…E5, P1…P16) or ``"grid48"``.
    """

    def __init__(self, study: Study, robot_name: str, points: str = "optimisation"):
        self.study = study
        self.spec = read_chain_spec(robot_name)
        self.variables = study.variables(robot_name)
        self.lower, self.upper = study.bounds_of(robot_name)
        self.patient = load_patient(study.patient)
        maker = {"optimisation": optimisation_targets, "grid48": grid_targets}[points]
        self.points = _point_set(maker(self.patient, np.zeros(3)))
        self.kappa_max = study.kappa_max.get(self.spec.name, self.spec.kappa_max)
        self.w_u = study.w_u
        self.w_t = torque_weights([j.effort for j in self.spec.joints])
        self.joint_lower = np.array([j.lower for j in self.spec.joints])
        self.joint_upper = np.array([j.upper for j in self.spec.joints])
        ik = study.ik
        self._opts = kernel_options(ik.tol_pos, ik.tol_rot, ik.max_iter, ik.damping,
                                    n=self.spec.nq)
        # seeds depend only on the limits and joint types, not on the design
        self.seeds = default_seeds(Robot(self.spec), ik.seeds, ik.seed)
        self.n_evaluations = 0
        self.clearance = None
        if study.clearance is not None:
            from optdesign.clearance.spheres import ClearanceProxy

            self.clearance = ClearanceProxy(robot_name, self.patient, study.clearance,
                                            (self.lower[3:], self.upper[3:]))

    def split(self, x: np.ndarray) -> tuple[np.ndarray, dict[str, float]]:
        """``p_s`` [m] and the end-effector design of a design vector."""
        x = np.asarray(x, dtype=float)
        if x.shape != (len(self.variables),) or not np.isfinite(x).all():
            raise InputError(f"design vector must be {len(self.variables)} finite values "
                             f"{list(self.variables)}, got {x!r}")
        return x[:3].copy(), dict(zip(self.variables[3:], map(float, x[3:])))

    def vector(self, named: dict[str, float]) -> np.ndarray:
        """Design vector from named values (all variables required)."""
        missing = [v for v in self.variables if v not in named]
        if missing:
            raise InputError(f"missing design values {missing}; need {list(self.variables)}")
        return np.array([float(named[v]) for v in self.variables])

    def named(self, x: np.ndarray) -> dict[str, float]:
        """Named design values of a design vector."""
        return dict(zip(self.variables, map(float, x)))

    @property
    def infeasible_from(self) -> float:
        """The smallest M of a design with an infeasible point: penalty × min λ_i.

        Algorithm 1 gives an infeasible point μ̃_i = penalty (× (1 + shortfall) when graded),
        weighted by its λ_i in M = Σ λ_i μ̃_i (eq. 9); λ_i < 1 at points far from the windows
        (eqs. 10–11), so one infeasible point can leave M *below* the penalty. M ≥ this value
        means "not every point is feasible" (feasible μ̃ are many orders of magnitude smaller).
        """
        return float(self.study.penalty * np.min(self.points.lam))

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

    def evaluate(self, x: np.ndarray, extra_seeds: np.ndarray | None = None) -> Evaluation:
        """Evaluate a design vector (Algorithm 1); see :class:`Evaluation`."""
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
        best = np.argmin(mu_use, axis=1)
        idx = np.arange(N)
        feasible = usable.any(axis=1)
        penalty = np.full(N, self.study.penalty)
        if self.study.penalty_mode == "graded":
            penalty *= 1.0 + self._shortfall(ok, kappa, pe.reshape(N, S), re.reshape(N, S),
                                             margin)
        mu_i = np.where(feasible, mu_use[idx, best], penalty)
        qb = q.reshape(N, S, n)[idx, best]
        self.n_evaluations += 1
        return Evaluation(
            x=np.asarray(x, dtype=float).copy(),
            M=float(np.dot(self.points.lam, mu_i)),
            mu=mu_i,
            q=np.where(feasible[:, None], qb, np.nan),
            kappa=np.where(feasible, kappa[idx, best], np.nan),
            pose_err=np.stack([pe.reshape(N, S)[idx, best], re.reshape(N, S)[idx, best]], 1),
            feasible=feasible,
            n_solutions=ok.sum(axis=1),
            clearance=None if margin is None else np.where(feasible, margin[idx, best], np.nan),
        )

    def _shortfall(self, ok, kappa, pe, re, margin=None) -> np.ndarray:
        """How far each point is from feasibility (0 when feasible), for the graded penalty.

        The smallest over seeds of: ``(κ − κ̃)/κ̃`` (plus ``max(0, −margin)/L`` under a
        clearance requirement) for a converged run, else ``1 + ‖e_p‖/L + θ_err`` (so any
        converged run ranks before any failed one).
        """
        L = self.spec.length_scale
        excess = np.maximum(kappa - self.kappa_max, 0.0) / self.kappa_max
        if margin is not None:
            excess = excess + np.maximum(-np.nan_to_num(margin, nan=0.0), 0.0) / L
        d = np.where(ok, excess, 1.0 + pe / L + re)
        return np.where(np.isfinite(d), d, 10.0).min(axis=1)

    def __call__(self, x: np.ndarray) -> float:
        """M of a design vector (the objective of the outer problem)."""
        return self.evaluate(x).M
