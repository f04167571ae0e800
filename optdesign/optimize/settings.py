"""Settings of the lifted NLP (the study's ``[lifted]`` table), free of CasADi."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LiftedSettings:
    """Lifted NLP settings (the study's ``[lifted]`` table).

    Attributes:
        starts: Distinct nested minima lifted.
        max_iter: IPOPT iteration limit of one solve.
        tol: IPOPT tolerance.
        rounds: Maximum lifted solves per start (re-branching between them,
            :func:`optdesign.optimize.lifted.lift`).
        from_starts: Only the first ``from_starts`` nested runs feed the lifted method.
    """

    starts: int = 6
    max_iter: int = 500
    tol: float = 1e-10
    rounds: int = 3
    from_starts: int = 16
