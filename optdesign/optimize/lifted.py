"""Lifted design NLP: design, joints and wrenches of every point in one IPOPT solve.

The nested method (paper 001, Algorithm 1) hides the IK of every point inside the
objective, so the branch of every point is chosen by the IK seeds. Here the joint
configurations are variables of the same NLP as the design, solved by IPOPT with exact
(CasADi SX) derivatives::

    min   Σ_i λ_i w_iᵀ J_p,i W_t J_p,iᵀ w_i                              (eqs. 7, 9)
    over  x = (p_s, p), and per point q_i, w_i, (s_i, u_i, C_i), (t_i, v_i, K_i)
    s.t.  p_C(q_i, p) = P_i + p_s                               position (eq. 12)
          vee(R_iᵀ R(q_i, p) − R(q_i, p)ᵀ R_i) = 0              orientation (eq. 12)
          tr(R_iᵀ R(q_i, p)) ≥ 1                                not the 180° twin
          w_iᵀ W_u w_i = 1                                      unit wrench
          A_i u_i = s_i u_i,  u_iᵀu_i = 1,  A_i − s_i I + γ u_i u_iᵀ = C_i C_iᵀ      s_i = λ_min
          A_i v_i = t_i v_i,  v_iᵀv_i = 1,  t_i I − A_i + γ v_i v_iᵀ = K_i K_iᵀ      t_i = λ_max
          s_i − t_i / κ_c² ≥ 0                                  κ bound
          x_lower ≤ x ≤ x_upper,  q_lower ≤ q_i ≤ q_upper

with ``J_p,i = blockdiag(R_iᵀ, R_iᵀ) J(q_i, p)`` (R_i the constant target orientation, so
J_p,i is the probe-frame Jacobian wherever the orientation constraint holds),
``A_i = J_s J_sᵀ``, ``J_s = diag(I/L, I) J(q_i, p)``, and C_i, K_i lower triangular.

* Minimum over w_i on the ellipsoid ``wᵀ W_u w = 1``: the smallest generalised eigenvalue
  of ``(J_p W_t J_pᵀ, W_u)``, i.e. μ̃_i (eq. 8); so the minimum over everything is min M.
* Orientation: the skew part vanishes for R = R_i and for the rotations by π about any
  axis (trace −1); the trace inequality removes those and is inactive at a solution.
* κ bound, exact (neither conservative nor relaxed): ``κ(J_s)² = λ_max(A)/λ_min(A)``. The
  eigen-equations make (s_i, u_i) an eigenpair; the factorisation ``C Cᵀ`` (positive
  semidefinite for any real C) certifies ``A − s_i I ⪰ 0`` on the complement of u_i, so
  s_i is the *smallest* eigenvalue, and likewise t_i the largest. The factors are
  non-singular while the extreme eigenvalues are simple. ``κ_c = κ̃ (1 − margin)``: a
  relative margin (default 1e-5) so that the nested evaluator's strict test ``κ < κ̃``
  still accepts a point on which the bound is active.

Clearance requirement (the study's ``[clearance]`` table): every point also gets
the proxy's roots ``t_ij`` and the constraints of
:class:`~optdesign.clearance.symbolic.SymbolicClearance` (sphere cover vs chest and table
at q_i, ≥ the required clearance plus ``nlp_margin``); the t variables come after all
the per-point blocks, and each IPOPT call is capped at ``nlp_max_wall_time``. Without
the table the NLP is exactly as above.

The NLP is built once per robot from its :class:`~optdesign.problem.DesignProblem` (no
CasADi parameters) and the IPOPT solver is reused for every start. :func:`lift`
initialises a start from the nested IK solutions at a design (a
:class:`~optdesign.problem.DesignEvaluator`: evaluation, IK from the seeds, closed-form
certification) and solves it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from optdesign.errors import InputError, SolverError
from optdesign.index import condition_number, mu_tilde, probe_frame_jacobian
from optdesign.kinematics.symbolic import symbolic_kinematics
from optdesign.optimize.settings import LiftedSettings
from optdesign.problem import DesignEvaluator, DesignProblem, Evaluation

#: IPOPT return statuses counted as a converged local solve.
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

_TRI = [(r, c) for r in range(6) for c in range(r + 1)]  # 6×6 lower triangle, row-major
_N_TRI = len(_TRI)  # 21
_N_CERT = 2 * (1 + 6 + _N_TRI)  # (s, u, C) and (t, v, K) per point

#: γ of the eigenvalue certificates ``A − λ_min I + γ u uᵀ = C Cᵀ`` (A = J_s J_sᵀ is O(1)).
GAMMA = 1.0


@dataclass(frozen=True)
class LiftedResult:
    """Outcome of one lifted solve (a recorded outcome also when IPOPT fails).

    Attributes:
        x: Design vector in the evaluator's ``variables`` order [m] / [rad].
        q: (N, n) joint configuration of every point [rad] / [m].
        w: (N, 6) probe-frame wrench of every point, ``wᵀ W_u w = 1``.
        objective: ``Σ λ_i w_iᵀ J_p,i W_t J_p,iᵀ w_i`` at the returned point (= M when
            converged: the minimum over w is μ̃).
        status: IPOPT ``return_status`` string.
        success: Whether the status is one of :data:`SUCCESS_STATUSES`.
        iterations: IPOPT iterations.
        wall_time: Wall time of the IPOPT call [s].
        mu: (N,) the per-point terms ``w_iᵀ J_p,i W_t J_p,iᵀ w_i``.
        kappa: (N,) κ of ``J_s`` at the returned point, ``√(λ_max/λ_min)`` of A.
        constraint_violation: Largest absolute equality residual (pose, normalisation,
            eigenvalue certificates) of the full NLP at the returned point.
        history: ``(status, objective)`` of every solve that led here.
    """

    x: np.ndarray
    q: np.ndarray
    w: np.ndarray
    objective: float
    status: str
    success: bool
    iterations: int
    wall_time: float
    mu: np.ndarray
    kappa: np.ndarray
    constraint_violation: float
    history: tuple = ()


def _lower_triangular(v) -> ca.SX:
    """6×6 lower-triangular SX matrix from its 21 entries (row-major)."""
    L = ca.SX.zeros(6, 6)
    for k, (r, c) in enumerate(_TRI):
        L[r, c] = v[k]
    return L


def _tri_entries(S) -> list:
    """The 21 lower-triangle entries (row-major) of a symmetric 6×6 matrix."""
    return [S[r, c] for r, c in _TRI]


def _vee_skew(E) -> ca.SX:
    """vee(E − Eᵀ) of a 3×3 matrix (twice the axis·sin(angle) of a rotation E)."""
    return ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])


def _extreme_eigen(A, lam, u, Cv, sign: float) -> ca.SX:
    """Residuals making ``(lam, u)`` the smallest (sign +1) or largest (sign −1) eigenpair.

    ``A u = lam u``, ``uᵀu = 1`` and ``sign·(A − lam I) + γ u uᵀ = C Cᵀ``: the last is
    positive semidefinite for any real C, and since u is an eigenvector it makes
    ``sign·(A − lam I) ⪰ 0`` on the complement of u, i.e. lam is the extreme eigenvalue.
    """
    M = sign * (A - lam * ca.SX.eye(6)) + GAMMA * (u @ u.T)
    C = _lower_triangular(Cv)
    return ca.vertcat(A @ u - lam * u, ca.sumsqr(u) - 1.0, *_tri_entries(M - C @ C.T))


def _certificate(A: np.ndarray, sign: float) -> np.ndarray:
    """Values ``(lam, u, C entries)`` of :func:`_extreme_eigen` for a numeric A (28,)."""
    vals, vecs = np.linalg.eigh(A)
    k = 0 if sign > 0 else -1
    lam, u = float(vals[k]), vecs[:, k]
    M = sign * (A - lam * np.eye(6)) + GAMMA * np.outer(u, u)
    mv, mV = np.linalg.eigh(M)
    C = np.linalg.cholesky((mV * np.maximum(mv, 1e-12)) @ mV.T)
    return np.concatenate([[lam], u, _tri_entries(C)])


class LiftedProblem:
    """The lifted NLP of one robot of a study, built once and solved from many starts.

    Args:
        problem: The design problem (robot, points, bounds, weights, κ̃, length scale,
            clearance), or a :class:`~optdesign.problem.DesignEvaluator` (its ``problem``).
        settings: IPOPT iteration limit and tolerance (default :class:`LiftedSettings`).
        kappa_margin: Relative margin of the κ bound, ``κ_c = κ̃ (1 − margin)``.
        objective_scale: Factor applied to the objective inside IPOPT (M is of order
            1e-4 for the paper's robots; the scaled objective is then of order 1).
        acceptable_tol: IPOPT ``acceptable_tol`` (default ``max(1e-6, 1e4 · tol)``).
        ipopt_options: Further IPOPT options (override the defaults).

    Attributes:
        n_x: Number of design variables; ``N`` points; ``n`` joints.
        kappa_bound: ``κ_c``, the bound used in the NLP.
        build_time: Wall time to build the NLP and the solver [s].
    """

    def __init__(self, problem: DesignProblem | DesignEvaluator,
                 settings: LiftedSettings | None = None, *,
                 kappa_margin: float = 1e-5, objective_scale: float = 1e4,
                 acceptable_tol: float | None = None, ipopt_options: dict | None = None):
        t0 = time.perf_counter()
        if not isinstance(problem, DesignProblem):
            problem = problem.problem
        if settings is None:
            settings = LiftedSettings()
        if not 0.0 <= kappa_margin < 1.0:
            raise InputError(f"kappa_margin must lie in [0, 1), got {kappa_margin}")
        self.problem = problem
        self.settings = settings
        self.spec = problem.spec
        self.kin = symbolic_kinematics(self.spec)
        self.N = len(problem.points.lam)
        self.n = self.spec.nq
        self.n_x = len(problem.variables)
        self.kappa_bound = float(problem.kappa_max) * (1.0 - kappa_margin)
        self.objective_scale = float(objective_scale)
        self.length_scale = float(self.spec.length_scale)
        self._per_point = self.n + 6 + _N_CERT
        self.clearance = None
        if problem.clearance is not None:
            from optdesign.clearance.symbolic import SymbolicClearance

            self.clearance = SymbolicClearance(problem.clearance)
        chest = self.clearance is not None and problem.clearance.settings.chest
        self._n_t = self.clearance.size if chest else 0
        self._build()
        tol = float(settings.tol)
        ipopt = {
            "print_level": 0,
            "sb": "yes",
            "tol": tol,
            "acceptable_tol": float(acceptable_tol) if acceptable_tol else max(1e-6, 1e4 * tol),
            "acceptable_iter": 10,
            "constr_viol_tol": 1e-10,             # pose residuals [m], [-]: far below IK's
            "acceptable_constr_viol_tol": 1e-9,
            "max_iter": int(settings.max_iter),
            "linear_solver": "mumps",
            "mu_init": 1e-4,                      # starts are IK solutions: near-feasible
            "bound_push": 1e-8,                   # nested IK solutions sit on joint limits:
            "bound_frac": 1e-8,                   # keep them there rather than push them off
            "bound_relax_factor": 0.0,            # bounds and joint limits hold exactly
            "honor_original_bounds": "yes",
        }
        if self.clearance is not None:
            ipopt["max_wall_time"] = float(problem.clearance.settings.nlp_max_wall_time)
        ipopt.update(ipopt_options or {})
        self.solver = ca.nlpsol(f"lifted_{self.spec.name}", "ipopt", self._nlp,
                                {"ipopt": ipopt, "print_time": False, "error_on_fail": False})
        self.build_time = time.perf_counter() - t0

    # -- construction ------------------------------------------------------------------
    def _build(self):
        pb, n, N = self.problem, self.n, self.N
        x = ca.SX.sym("x", self.n_x)
        p_s, p = x[:3], x[3:]
        W_t = ca.DM(np.asarray(pb.w_t, dtype=float))
        W_u = ca.DM(np.asarray(pb.w_u, dtype=float))
        Dl = ca.DM(np.r_[np.full(3, 1.0 / self.length_scale), np.ones(3)])
        kc2 = self.kappa_bound ** 2
        T0 = np.asarray(pb.points.poses_at_origin, dtype=float)
        lam = np.asarray(pb.points.lam, dtype=float)
        z, lbz, ubz = [x], [pb.lower], [pb.upper]
        g, lbg, ubg = [], [], []
        obj_terms, eq_terms = [], []
        zt, lbt, ubt = [], [], []
        free = np.full(6 + _N_CERT, np.inf)
        for i in range(N):
            q = ca.SX.sym(f"q{i}", n)
            w = ca.SX.sym(f"w{i}", 6)
            s, u, Cu = ca.SX.sym(f"s{i}"), ca.SX.sym(f"u{i}", 6), ca.SX.sym(f"C{i}", _N_TRI)
            t, v, Cv = ca.SX.sym(f"t{i}"), ca.SX.sym(f"v{i}", 6), ca.SX.sym(f"K{i}", _N_TRI)
            z += [q, w, s, u, Cu, t, v, Cv]
            lbz += [pb.joint_lower, -free]
            ubz += [pb.joint_upper, free]
            T = self.kin.pose(q, p)
            J = self.kin.jacobian(q, p)
            R_i = ca.DM(T0[i, :3, :3])
            # pose (eq. 12): C = P_i + p_s and R = R_i (skew part; the trace excludes R_i·R_π)
            E = R_i.T @ T[:3, :3]
            pos = T[:3, 3] - (ca.DM(T0[i, :3, 3]) + p_s)
            rot = _vee_skew(E)
            # local index term w_pᵀ J_p W_t J_pᵀ w_p with J_p = blockdiag(R_iᵀ, R_iᵀ) J (eq. 7)
            tau = J.T @ ca.vertcat(R_i @ w[:3], R_i @ w[3:])
            obj_terms.append(ca.sum1(W_t * tau ** 2))
            unit = ca.sum1(W_u * w ** 2) - 1.0
            # κ bound: s = λ_min(A), t = λ_max(A) exactly, then s ≥ t / κ_c²
            Js = Dl * J
            A = Js @ Js.T
            eq = ca.vertcat(pos, rot, unit, _extreme_eigen(A, s, u, Cu, 1.0),
                            _extreme_eigen(A, t, v, Cv, -1.0))
            eq_terms.append(eq)
            g += [eq, ca.trace(E), s - t / kc2]
            lbg += [np.zeros(eq.shape[0]), [1.0], [0.0]]
            ubg += [np.zeros(eq.shape[0]), [np.inf], [np.inf]]
            if self.clearance is not None:
                tc = ca.SX.sym(f"tc{i}", self._n_t)
                zt.append(tc)
                lbt.append(np.full(self._n_t, self.clearance.t_lower))
                ubt.append(np.full(self._n_t, np.inf))
                c_eq, c_in, c_lo = self.clearance.point(q, p, p_s, tc)
                eq_terms.append(c_eq)
                g += [c_eq, c_in]
                lbg += [np.zeros(c_eq.shape[0]), c_lo]
                ubg += [np.zeros(c_eq.shape[0]), np.full(c_in.shape[0], np.inf)]
        z += zt
        lbz += lbt
        ubz += ubt
        Z = ca.vertcat(*z)
        mu = ca.vertcat(*obj_terms)
        self._nlp = {"x": Z, "f": self.objective_scale * ca.dot(ca.DM(lam), mu),
                     "g": ca.vertcat(*g)}
        self._lbz, self._ubz = np.concatenate(lbz), np.concatenate(ubz)
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        self._terms = ca.Function("terms", [Z], [mu, ca.vertcat(*eq_terms)])
        qs, ps = ca.SX.sym("q", n), ca.SX.sym("p", self.n_x - 3)
        self._jac = ca.Function("J", [qs, ps], [self.kin.jacobian(qs, ps)])

    # -- variable layout ---------------------------------------------------------------
    @property
    def n_variables(self) -> int:
        """Number of NLP variables."""
        return self.n_x + self.N * (self._per_point + self._n_t)

    def _cert_slice(self, i: int) -> slice:
        """Variables (s, u, C, t, v, K) of point i."""
        a = self.n_x + i * self._per_point + self.n + 6
        return slice(a, a + _N_CERT)

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Design x, configurations q (N, n) and wrenches w (N, 6) of a variable vector."""
        z = np.asarray(z, dtype=float).ravel()
        blocks = z[self.n_x:self.n_x + self.N * self._per_point].reshape(self.N, self._per_point)
        return z[:self.n_x].copy(), blocks[:, :self.n].copy(), blocks[:, self.n:self.n + 6].copy()

    def _scaled_A(self, x: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(N, 6, 6) ``A_i = J_s J_sᵀ`` at design x and configurations q."""
        Dl = np.r_[np.full(3, 1.0 / self.length_scale), np.ones(3)]
        J = np.array([np.asarray(self._jac(q[i], x[3:])) for i in range(self.N)])
        Js = Dl[:, None] * J
        return Js @ np.swapaxes(Js, 1, 2)

    def _set_certificates(self, z: np.ndarray, points) -> np.ndarray:
        """Recompute the certificate variables of ``points`` from the x, q stored in z."""
        z = z.copy()
        x, q, _ = self.unpack(z)
        A = self._scaled_A(x, q)
        for i in points:
            z[self._cert_slice(i)] = np.concatenate([_certificate(A[i], 1.0),
                                                     _certificate(A[i], -1.0)])
        return z

    def initial_guess(self, x0: np.ndarray, q0: np.ndarray,
                      w0: np.ndarray | None = None) -> np.ndarray:
        """The NLP start from a design and one configuration per point.

        ``w_i`` (unless given) is the minimising wrench of μ̃ at ``q_i`` (eigenvector of the
        smallest generalised eigenvalue, ``wᵀ W_u w = 1``); the certificate variables are
        the extreme eigenpairs of ``A_i`` at ``q_i`` and their factors.

        Args:
            x0: (n_x,) design vector within the bounds [m] / [rad].
            q0: (N, n) joint configurations [rad] / [m], finite; clipped to the joint limits.
            w0: Optional (N, 6) probe-frame wrenches.
        """
        pb = self.problem
        x0 = np.asarray(x0, dtype=float)
        q0 = np.asarray(q0, dtype=float)
        if x0.shape != (self.n_x,) or not np.isfinite(x0).all():
            raise InputError(f"x0 must be {self.n_x} finite values {list(pb.variables)}, "
                             f"got {x0!r}")
        if q0.shape != (self.N, self.n) or not np.isfinite(q0).all():
            raise InputError(f"q0 must be a finite ({self.N}, {self.n}) array (no NaN), got "
                             f"shape {q0.shape}")
        slack = 1e-9 * (pb.upper - pb.lower)  # round-off of a solver's x on a bound
        if ((x0 < pb.lower - slack) | (x0 > pb.upper + slack)).any():
            raise InputError(f"x0 {x0} lies outside the bounds [{pb.lower}, {pb.upper}]")
        x0 = np.clip(x0, pb.lower, pb.upper)
        q0 = np.clip(q0, pb.joint_lower, pb.joint_upper)
        if w0 is None:
            J = np.array([np.asarray(self._jac(q0[i], x0[3:])) for i in range(self.N)])
            R = np.asarray(pb.points.poses_at_origin)[:, :3, :3]
            _, w0 = mu_tilde(probe_frame_jacobian(J, R), pb.w_t, pb.w_u, return_wrench=True)
        w0 = np.asarray(w0, dtype=float)
        if w0.shape != (self.N, 6) or not np.isfinite(w0).all():
            raise InputError(f"w0 must be a finite ({self.N}, 6) array, got shape {w0.shape}")
        blocks = np.zeros((self.N, self._per_point))
        blocks[:, :self.n] = q0
        blocks[:, self.n:self.n + 6] = w0
        parts = [x0, blocks.ravel()]
        if self._n_t:
            p_s, design = pb.split(x0)
            parts.append(np.maximum(pb.clearance.roots(design, p_s, q0),
                                    self.clearance.t_lower).ravel())
        return self._set_certificates(np.concatenate(parts), range(self.N))

    # -- solve -------------------------------------------------------------------------
    def _kappa(self, z: np.ndarray) -> np.ndarray:
        """(N,) κ of J_s at the x, q stored in z (eigenvalues of A)."""
        x, q, _ = self.unpack(z)
        ev = np.linalg.eigvalsh(self._scaled_A(x, q))
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.sqrt(np.where(ev[:, 0] > 0, ev[:, -1] / ev[:, 0], np.inf))

    def solve(self, x0: np.ndarray, q0: np.ndarray, w0: np.ndarray | None = None) -> LiftedResult:
        """Solve the lifted NLP from a design and per-point configurations.

        Args:
            x0: (n_x,) start design within the bounds [m] / [rad].
            q0: (N, n) start configurations [rad] / [m] (e.g. nested IK solutions).
            w0: Optional (N, 6) start wrenches (default: the minimising ones at q0).

        Returns:
            A :class:`LiftedResult`; an IPOPT failure is recorded in ``status``/``success``.

        Raises:
            InputError: Malformed start.
            SolverError: CasADi/IPOPT raised instead of returning a status.
        """
        z0 = self.initial_guess(x0, q0, w0)
        t0 = time.perf_counter()
        try:
            sol = self.solver(x0=z0, lbx=self._lbz, ubx=self._ubz, lbg=self._lbg, ubg=self._ubg)
        except RuntimeError as exc:
            raise SolverError("ipopt", "exception", str(exc)) from exc
        wall = time.perf_counter() - t0
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        z = np.asarray(sol["x"]).ravel()
        x, q, w = self.unpack(z)
        mu, eq = (np.asarray(a).ravel() for a in self._terms(z))
        objective = float(np.dot(self.problem.points.lam, mu))
        return LiftedResult(
            x=x, q=q, w=w,
            objective=objective,
            status=status,
            success=status in SUCCESS_STATUSES,
            iterations=int(stats.get("iter_count", -1)),
            wall_time=wall,
            mu=mu,
            kappa=self._kappa(z),
            constraint_violation=float(np.max(np.abs(eq))),
            history=((status, objective),),
        )


def initial_configurations(evaluator: DesignEvaluator,
                           x0: np.ndarray) -> tuple[np.ndarray, Evaluation]:
    """Start configurations of every point from the nested IK at design ``x0``.

    Feasible points take the evaluator's choice (best μ̃ among κ-feasible solutions).
    An infeasible point takes, among the converged runs of all seeds, the one of smallest
    κ (under a clearance requirement: of smallest ``max(κ − κ̃, 0)/κ̃ + deficit/L``, the
    graded penalty's shortfall, deficit = how far the proxy clearance is below the
    requirement); if none converged, the run of smallest pose error ``‖Δp‖ + L·angle``
    (L the characteristic length).

    Returns:
        (q0 (N, n), the :class:`~optdesign.problem.Evaluation` at x0).
    """
    pb = evaluator.problem
    e = evaluator.evaluate(x0)
    q0 = e.q.copy()
    bad = np.flatnonzero(~e.feasible)
    if bad.size:
        p_s, design = pb.split(x0)
        r = evaluator.solve_from_seeds(x0, bad)
        kappa = condition_number(r.jacobian, pb.spec.length_scale)
        err = r.pos_err + pb.spec.length_scale * r.rot_err
        rank = kappa
        if pb.clearance is not None:
            Qc = np.clip(r.q.reshape(-1, pb.spec.nq), pb.joint_lower, pb.joint_upper)
            margin = pb.clearance.evaluate(design, p_s, Qc).margin.reshape(kappa.shape)
            rank = pb.constraint_shortfall(kappa, margin)
        for k, i in enumerate(bad):
            if r.success[k].any():
                j = int(np.argmin(np.where(r.success[k], rank[k], np.inf)))
            else:
                j = int(np.argmin(err[k]))
            q0[i] = r.q[k, j]
    return q0, e


#: Values of the 7th joint's sweep when closed-form branches serve as start candidates (the
#: NLP then moves that joint continuously, so the grid only has to pick the branch).
CANDIDATE_GRID = 31


def closed_form_best(evaluator: DesignEvaluator,
                     x: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Per point, the best κ-feasible closed-form IK branch at design ``x`` (UR5, UR5+1).

    Returns (μ̃ (N,), q (N, n)) with inf / NaN where no branch is κ-feasible, or None for
    chains without a closed form and under a clearance requirement (the closed form knows
    nothing of clearance).
    """
    if evaluator.problem.clearance is not None:
        return None
    cert = evaluator.certify(x, grid_points=CANDIDATE_GRID)
    return None if cert is None else (cert.mu_closed_form, cert.q_closed_form)


def _with_closed_form(evaluator: DesignEvaluator, x: np.ndarray, mu: np.ndarray,
                      q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Candidates (μ̃, q) per point: ``mu, q``, replaced where a closed-form branch is better."""
    cf = closed_form_best(evaluator, x)
    if cf is None:
        return mu, q
    use = cf[0] < mu
    return np.where(use, cf[0], mu), np.where(use[:, None], cf[1], q)


def _better_branches(evaluator: DesignEvaluator, x: np.ndarray, mu: np.ndarray, q: np.ndarray,
                     extra_seeds: np.ndarray | None, closed_form: bool,
                     tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Points whose best κ-feasible μ̃ at ``x`` beats ``mu`` by more than ``tol``, and q.

    Candidates: the nested IK from the paper's seeds and ``extra_seeds``, and with
    ``closed_form`` every closed-form branch (:func:`closed_form_best`).
    """
    e = evaluator.evaluate(x, extra_seeds=extra_seeds)
    cand_mu, cand_q = np.where(e.feasible, e.mu, np.inf), e.q
    if closed_form:
        cand_mu, cand_q = _with_closed_form(evaluator, x, cand_mu, cand_q)
    better = np.isfinite(cand_mu) & (cand_mu < mu * (1.0 - tol))
    return better, np.where(better[:, None], cand_q, q)


def lift(evaluator: DesignEvaluator, x0: np.ndarray, problem: LiftedProblem | None = None, *,
         rounds: int = 1, rebranch_tol: float = 1e-9, closed_form: bool = True,
         abandon_above: float | None = None) -> LiftedResult:
    """Initialise from the nested IK at ``x0`` and solve the lifted NLP.

    The lifted NLP is local in the joints: it keeps the IK branch of every point it starts
    from. With ``rounds > 1``, after each converged solve the nested evaluator re-solves
    the IK at the new design from its seeds and the lifted configurations; every point
    whose best κ-feasible μ̃ is lower by more than ``rebranch_tol`` (relative) changes
    branch, and the next solve starts there. The start objective of each round is at most
    the previous optimum, so the rounds can only lower M; they stop when no point changes.
    With ``closed_form`` (UR5, UR5+1, no clearance requirement) the closed-form branches
    (:func:`closed_form_best`) are candidates too, also for the first solve: the branch
    choice then no longer depends on which branches the six seeds happen to reach.

    Args:
        evaluator: The robot's nested evaluator.
        x0: (n_x,) start design within the bounds [m] / [rad].
        problem: A :class:`LiftedProblem` to reuse (built from ``evaluator.problem`` with
            the default :class:`LiftedSettings` if None).
        rounds: Maximum number of lifted solves (≥ 1).
        rebranch_tol: Relative improvement of μ̃_i that makes point i change branch.
        closed_form: Use the closed-form branches as candidates where they exist.
        abandon_above: Stop re-branching once a converged round's objective exceeds this
            (a start that is far from the best known optimum is not worth more rounds).

    Returns:
        The result of the last converged round (the first round's if none converged), with
        ``iterations`` and ``wall_time`` summed over all rounds (IK re-selection included)
        and ``history`` holding ``(status, objective)`` of every IPOPT solve.
    """
    if rounds < 1:
        raise InputError(f"rounds must be >= 1, got {rounds}")
    if problem is None:
        problem = LiftedProblem(evaluator.problem)
    t0 = time.perf_counter()
    q0, e0 = initial_configurations(evaluator, x0)
    if closed_form:
        _, q0 = _with_closed_form(evaluator, x0, np.where(e0.feasible, e0.mu, np.inf), q0)
    res = problem.solve(x0, q0)
    return rebranch(evaluator, problem, res, rounds=rounds, rebranch_tol=rebranch_tol,
                    closed_form=closed_form, abandon_above=abandon_above, t0=t0)


def rebranch(evaluator: DesignEvaluator, problem: LiftedProblem, res: LiftedResult, *,
             rounds: int, rebranch_tol: float = 1e-9, closed_form: bool = True,
             abandon_above: float | None = None, t0: float | None = None) -> LiftedResult:
    """Up to ``rounds − 1`` further solves after ``res``, re-choosing IK branches (:func:`lift`).

    Returns the best converged solve (``res`` if none is better), with ``iterations``,
    ``history`` and ``wall_time`` (from ``t0``, default now) covering ``res`` and the rounds.
    """
    t0 = time.perf_counter() if t0 is None else t0
    best, history, iterations = res, list(res.history), res.iterations
    for _ in range(rounds - 1):
        if not res.success or (abandon_above is not None and res.objective > abandon_above):
            break
        q_seed = np.clip(res.q, evaluator.problem.joint_lower, evaluator.problem.joint_upper)
        better, q_next = _better_branches(evaluator, res.x, res.mu, res.q, q_seed, closed_form,
                                          rebranch_tol)
        if not better.any():
            break
        res = problem.solve(res.x, q_next)
        history += res.history
        iterations += res.iterations
        if res.success and res.objective <= best.objective:
            best = res
    return replace(best, iterations=iterations, wall_time=time.perf_counter() - t0,
                   history=tuple(history))
