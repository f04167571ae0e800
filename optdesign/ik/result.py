"""Result of a batched IK solve: every (target, seed) outcome, with reasons for failures."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optdesign.ik.kernels import (
    STATUS_CONVERGED,
    STATUS_LIMIT_BOUND,
    STATUS_NO_CONVERGENCE,
    STATUS_SINGULAR,
)

#: Status of a result entry that was not run (the restart column of a target the seeds solved).
STATUS_NOT_RUN = -1

REASONS = {
    STATUS_NOT_RUN: "not run",
    STATUS_CONVERGED: "converged",
    STATUS_NO_CONVERGENCE: "no convergence",
    STATUS_LIMIT_BOUND: "limit-bound",
    STATUS_SINGULAR: "singular",
}


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`optdesign.ik.solve_ik` for N targets × S seeds.

    With restarts and without ``stop_at_first`` the runs are S + 1 per target: the last
    column is the restart search (status "not run", q NaN, errors inf where the S seeds
    solved the target); with ``stop_at_first`` the single column is the run that was kept.

    Attributes:
        q: (N, S, n) final configuration of every run [rad] / [m].
        success: (N, S) pose error below both tolerances (and q within limits).
        status: (N, S) status codes (see :data:`REASONS`).
        pos_err: (N, S) position error ‖p_t − p‖ [m].
        rot_err: (N, S) rotation angle of R_tᵀ R [rad] (log map).
        iterations: (N, S) DLS iterations used.
        jacobian: (N, S, 6, n) Jacobian of C at the final q (base frame), or None.
        tol_pos: Position tolerance [m].
        tol_rot: Orientation tolerance [rad].
        seeds: (S, n) the seeds used.
        revolute: (n,) which joints are revolute (for 2π-equivalence in :meth:`distinct`).
        restart_seeds: (R, n) the restart seeds (tried only for targets no seed solved).
        seeds_used: (N,) searches run per target (seeds and restarts), or None.
    """

    q: np.ndarray
    success: np.ndarray
    status: np.ndarray
    pos_err: np.ndarray
    rot_err: np.ndarray
    iterations: np.ndarray
    jacobian: np.ndarray | None
    tol_pos: float
    tol_rot: float
    seeds: np.ndarray
    revolute: np.ndarray
    restart_seeds: np.ndarray | None = None
    seeds_used: np.ndarray | None = None

    @property
    def any_success(self) -> np.ndarray:
        """(N,) whether at least one seed solved each target."""
        return self.success.any(axis=1)

    @property
    def success_rate(self) -> float:
        """Fraction of targets solved by at least one seed."""
        return float(self.any_success.mean())

    def reasons(self, i: int) -> list[str]:
        """Outcome of every seed of target ``i`` as words."""
        return [REASONS[int(s)] for s in self.status[i]]

    def failure_reason(self, i: int) -> str | None:
        """None if target ``i`` was solved, else the most frequent failure reason."""
        if self.success[i].any():
            return None
        ran = self.status[i][self.status[i] != STATUS_NOT_RUN]
        codes, counts = np.unique(ran, return_counts=True)
        return REASONS[int(codes[np.argmax(counts)])]

    def distinct(self, i: int, tol: float = 1e-6, modulo_2pi: bool = True) -> np.ndarray:
        """Distinct converged solutions of target ``i``, shape (K, n).

        Args:
            i: Target index.
            tol: Two solutions are the same if every joint differs by less than this.
            modulo_2pi: Compare revolute joints modulo 2π (same arm posture).
        """
        qs = self.q[i][self.success[i]]
        out: list[np.ndarray] = []
        for q in qs:
            if not any(self._same(q, r, tol, modulo_2pi) for r in out):
                out.append(q)
        return np.array(out).reshape(len(out), self.q.shape[-1])

    def _same(self, a: np.ndarray, b: np.ndarray, tol: float, modulo_2pi: bool) -> bool:
        d = a - b
        if modulo_2pi:
            d = np.where(self.revolute, (d + np.pi) % (2 * np.pi) - np.pi, d)
        return bool(np.all(np.abs(d) < tol))
