"""The design problem of paper 001: what is optimised, over what, under which constraints.

A :class:`DesignProblem` holds everything that defines ``min M(x)`` for one robot of a
study, independent of the method that solves it: the chain, the patient and its target
points with their weights λ_i (eqs. 10–12), the weights W_t and W_u of μ̃ (eqs. 7–8), the
bound κ̃ on the condition number, the design variables ``x = (x_s, y_s, z_s, design…)``
and their bounds, the joint limits, the penalty of an infeasible point and its mode, and
the minimum-clearance constraint when the study has one. The nested evaluator
(:class:`optdesign.study.evaluator.NestedEvaluator`) and the lifted NLP
(:mod:`optdesign.optimize.lifted`) both read it; the study layer builds it
(:func:`optdesign.study.problem.design_problem`).

:class:`DesignEvaluator` is what a solver needs of a design evaluator beside the problem
(the nested evaluation, the IK from the seeds, the closed-form certification);
:class:`Evaluation` is the outcome of one evaluation.

The graded shortfall (how far a point is from feasibility; paper 001 has only the flat
penalty) is defined here once: :meth:`DesignProblem.constraint_shortfall` and
:meth:`DesignProblem.graded_shortfall`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np

from optdesign.errors import InputError

if TYPE_CHECKING:
    from optdesign.clearance.spheres import ClearanceProxy
    from optdesign.ik.certify import Certification
    from optdesign.ik.result import IKResult
    from optdesign.patient import Patient
    from optdesign.robots import ChainSpec

#: Penalty modes of an infeasible point: the paper's ``flat`` μ̃_i = penalty, or ``graded``.
PENALTY_MODES = ("flat", "graded")

#: Shortfall given to a run whose shortfall is not finite (graded penalty).
NON_FINITE_SHORTFALL = 10.0


@dataclass(frozen=True)
class PointSet:
    """Target points in the patient frame with their orientations (independent of ``p_s``)."""

    names: tuple[str, ...]
    positions_patient: np.ndarray  # (N, 3) [m]
    nearest_window: tuple[str, ...]
    lam: np.ndarray  # (N,)
    poses_at_origin: np.ndarray  # (N, 4, 4) poses for p_s = 0

    @classmethod
    def from_targets(cls, target_set) -> PointSet:
        """The points of a :class:`optdesign.patient.TargetSet` built at ``p_s = 0``."""
        return cls(tuple(target_set.names), np.asarray(target_set.positions_patient),
                   tuple(target_set.nearest_window), np.asarray(target_set.lam),
                   np.asarray(target_set.poses))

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


@dataclass(frozen=True, eq=False)
class DesignProblem:
    """``min M(x) = Σ λ_i μ̃_i`` (eq. 9) over the design ``x`` of one robot.

    Attributes:
        spec: The chain (joints, limits, torque limits, length scale L, design names).
        patient: The patient model.
        points: The target points and their weights λ_i.
        variables: Names of ``x``: ``x_s, y_s, z_s`` then the end-effector design.
        lower: (n_x,) lower bounds of ``x`` [m] / [rad].
        upper: (n_x,) upper bounds of ``x`` [m] / [rad].
        w_t: (n,) joint-torque weights, the diagonal of W_t (eq. 7).
        w_u: (6,) probe-frame wrench weights, the diagonal of W_u (eq. 8).
        kappa_max: κ̃: a configuration is feasible when κ(J_s) < κ̃.
        penalty: μ̃ of an infeasible point (paper 001: 1e8).
        penalty_mode: ``"flat"`` (μ̃_i = penalty) or ``"graded"`` (× (1 + shortfall_i)).
        joint_lower: (n,) lower joint limits [rad] / [m].
        joint_upper: (n,) upper joint limits [rad] / [m].
        clearance: The minimum-clearance constraint (sphere proxy), or None.
    """

    spec: ChainSpec
    patient: Patient
    points: PointSet
    variables: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    w_t: np.ndarray
    w_u: np.ndarray
    kappa_max: float
    penalty: float
    penalty_mode: str
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    clearance: ClearanceProxy | None = None

    def __post_init__(self):
        if self.penalty_mode not in PENALTY_MODES:
            raise InputError(f"penalty_mode must be one of {list(PENALTY_MODES)}, got "
                             f"{self.penalty_mode!r}")
        n_x = len(self.variables)
        if np.shape(self.lower) != (n_x,) or np.shape(self.upper) != (n_x,):
            raise InputError(f"bounds must be two vectors of {n_x} values {list(self.variables)},"
                             f" got shapes {np.shape(self.lower)} and {np.shape(self.upper)}")

    # -- sizes ---------------------------------------------------------------------------
    @property
    def robot_name(self) -> str:
        """Name of the chain."""
        return self.spec.name

    @property
    def length_scale(self) -> float:
        """Characteristic length L of the chain [m] (κ of ``diag(I/L, I) J``)."""
        return self.spec.length_scale

    @property
    def n_points(self) -> int:
        """Number of target points N."""
        return len(self.points.names)

    # -- design vectors --------------------------------------------------------------------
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

    def with_points(self, points: PointSet) -> DesignProblem:
        """The same problem over other target points (e.g. ``points.take(idx)``)."""
        return replace(self, points=points)

    def target_poses(self, p_s: np.ndarray) -> np.ndarray:
        """(N, 4, 4) target poses (eq. 12) for the patient frame at ``p_s`` [m]."""
        return self.points.poses(p_s)

    # -- penalty ---------------------------------------------------------------------------
    @property
    def infeasible_from(self) -> float:
        """The smallest M of a design with an infeasible point: penalty × min λ_i.

        Algorithm 1 gives an infeasible point μ̃_i = penalty (× (1 + shortfall) when graded),
        weighted by its λ_i in M = Σ λ_i μ̃_i (eq. 9); λ_i < 1 at points far from the windows
        (eqs. 10–11), so one infeasible point can leave M *below* the penalty. M ≥ this value
        means "not every point is feasible" (feasible μ̃ are many orders of magnitude smaller).
        """
        return float(self.penalty * np.min(self.points.lam))

    def constraint_shortfall(self, kappa: np.ndarray,
                             margin: np.ndarray | None = None) -> np.ndarray:
        """How far converged IK runs are from the constraints (0 when they hold).

        ``max(κ − κ̃, 0)/κ̃``, plus ``max(−margin, 0)/L`` under a clearance requirement
        (``margin`` = proxy clearance minus the requirement [m], NaN counted as 0).
        """
        excess = np.maximum(kappa - self.kappa_max, 0.0) / self.kappa_max
        if margin is not None:
            excess = excess + (np.maximum(-np.nan_to_num(margin, nan=0.0), 0.0)
                               / self.length_scale)
        return excess

    def graded_shortfall(self, ok: np.ndarray, kappa: np.ndarray, pos_err: np.ndarray,
                         rot_err: np.ndarray, margin: np.ndarray | None = None) -> np.ndarray:
        """(N,) how far each point is from feasibility (0 when feasible), graded penalty.

        Over the (N, S) runs of the seeds, the smallest of: :meth:`constraint_shortfall`
        for a converged run (``ok``), else ``1 + ‖e_p‖/L + θ_err`` (so any converged run
        ranks before any failed one); a non-finite value counts as
        :data:`NON_FINITE_SHORTFALL`.
        """
        L = self.length_scale
        excess = self.constraint_shortfall(kappa, margin)
        d = np.where(ok, excess, 1.0 + pos_err / L + rot_err)
        return np.where(np.isfinite(d), d, NON_FINITE_SHORTFALL).min(axis=1)

    def point_penalty(self, ok: np.ndarray, kappa: np.ndarray, pos_err: np.ndarray,
                      rot_err: np.ndarray, margin: np.ndarray | None = None) -> np.ndarray:
        """(N,) μ̃ given to each point if infeasible: penalty, × (1 + shortfall) if graded."""
        penalty = np.full(len(ok), self.penalty)
        if self.penalty_mode == "graded":
            penalty *= 1.0 + self.graded_shortfall(ok, kappa, pos_err, rot_err, margin)
        return penalty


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


class DesignEvaluator(Protocol):
    """What a solver of the design problem needs of a design evaluator.

    :class:`optdesign.study.evaluator.NestedEvaluator` is one.
    """

    problem: DesignProblem

    def evaluate(self, x: np.ndarray, extra_seeds: np.ndarray | None = None) -> Evaluation:
        """The nested evaluation of design ``x`` (Algorithm 1), with extra IK seeds."""

    def solve_from_seeds(self, x: np.ndarray, points: np.ndarray) -> IKResult:
        """IK of the target points ``points`` (indices) at design ``x`` from every seed."""

    def certify(self, x: np.ndarray, mu: np.ndarray | None = None,
                grid_points: int | None = None) -> Certification | None:
        """Closed-form certification at ``x`` (None for chains without a closed form)."""
