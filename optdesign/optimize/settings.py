"""Settings of the lifted NLP (``[lifted]``) and the exact-judge search (``[exact]``).

Free of CasADi and FCL, so that loading a study imports neither.
"""

from __future__ import annotations

from dataclasses import dataclass

from optdesign.errors import InputError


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


@dataclass(frozen=True)
class ExactSettings:
    """The ``[exact]`` table of a study (:mod:`optdesign.optimize.exact_judge`).

    Attributes:
        grid_points: Values of the 7th joint's sweep for 7-joint chains [-].
        checks: Candidates checked exactly per point, best first [-].
        evaluations: Designs judged by the search (CMA-ES budget) [-].
        sigma: Initial CMA-ES step, as a fraction of each variable's range [-].
        population: CMA-ES population per generation [-].
        restarts: Further searches while the best design does not pass every point: the
            first from the unconstrained optimum (when the study names one), the next from
            the best design so far with the step divided by ``restart_shrink`` each time [-].
        restart_evaluations: Designs judged by each further search [-].
        restart_shrink: Factor by which each further search from the best design so far
            narrows the initial step [-].
    """

    grid_points: int = 31
    checks: int = 8
    evaluations: int = 400
    sigma: float = 0.25
    population: int = 12
    restarts: int = 0
    restart_evaluations: int = 1200
    restart_shrink: float = 3.0

    def __post_init__(self):
        for name, low in (("grid_points", 2), ("checks", 1), ("evaluations", 1),
                          ("population", 2), ("restarts", 0), ("restart_evaluations", 1)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise InputError(f"[exact] {name}: expected an integer ≥ {low}, found {v!r}")
        if not (isinstance(self.sigma, (int, float)) and 0 < self.sigma <= 1):
            raise InputError(f"[exact] sigma: expected a number in (0, 1], found {self.sigma!r}")
        if not (isinstance(self.restart_shrink, (int, float)) and self.restart_shrink >= 1):
            raise InputError("[exact] restart_shrink: expected a number ≥ 1, found "
                             f"{self.restart_shrink!r}")
