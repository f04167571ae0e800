"""Settings of the lifted NLP, the exact-judge search and the closed-form descent.

The study's ``[lifted]``, ``[exact]`` and ``[descent]`` tables.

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
        starts: Designs the search starts from, one CMA-ES search each: the best design of
            the study's other methods, the unconstrained optimum (when the study names
            one), then the nested minima the judge ranks best [-].
        evaluations: Designs judged by the search from each start (CMA-ES budget) [-].
        sigma: Initial CMA-ES step, as a fraction of each variable's range [-].
        population: CMA-ES population per generation [-].
        restarts: Further searches after those, each from the best design so far with the
            step divided by ``restart_shrink`` once more [-].
        restart_evaluations: Designs judged by each further search [-].
        restart_shrink: Factor by which each further search from the best design so far
            narrows the initial step [-].
        final_grid_points: Values of the 7th joint's grid on which the final design's
            configurations are chosen (:func:`~optdesign.optimize.exact_judge.finest_choice`;
            7-joint chains) [-].
        final_bisections: Bisections onto κ̃ of each change of feasibility on that grid [-].
    """

    grid_points: int = 31
    checks: int = 8
    starts: int = 1
    evaluations: int = 400
    sigma: float = 0.25
    population: int = 12
    restarts: int = 0
    restart_evaluations: int = 1200
    restart_shrink: float = 3.0
    final_grid_points: int = 721
    final_bisections: int = 40

    def __post_init__(self):
        for name, low in (("grid_points", 2), ("checks", 1), ("starts", 1), ("evaluations", 1),
                          ("population", 2), ("restarts", 0), ("restart_evaluations", 1),
                          ("final_grid_points", 2), ("final_bisections", 0)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise InputError(f"[exact] {name}: expected an integer ≥ {low}, found {v!r}")
        if not (isinstance(self.sigma, (int, float)) and 0 < self.sigma <= 1):
            raise InputError(f"[exact] sigma: expected a number in (0, 1], found {self.sigma!r}")
        if not (isinstance(self.restart_shrink, (int, float)) and self.restart_shrink >= 1):
            raise InputError("[exact] restart_shrink: expected a number ≥ 1, found "
                             f"{self.restart_shrink!r}")


@dataclass(frozen=True)
class RelaxationSettings:
    """The ``[relaxation]`` table of a study (:mod:`optdesign.optimize.relaxation`).

    Attributes:
        length_step: Step by which a bound of a length (x_s, y_s, z_s, x_G, y_G, z_G) moves
            outwards [m].
        angle_step_deg: Step by which a bound of an angle (β) moves outwards [deg].
        max_steps: Steps a bound may move at most; 0 turns the relaxation off [-].
        bounds_tried: Bounds tried one at a time, those the best design lies nearest first,
            of those it lies within one step of [-].
        evaluations: Designs judged by each CMA-ES search for a buildable design [-].
        sigmas: Initial CMA-ES steps of the searches for a buildable design, one search
            each, each from the best design of the one before, as fractions of each
            variable's range [-].
        optimise_evaluations: Designs judged by the search for the lowest M in the relaxed
            box, from the buildable design found [-].
        optimise_sigma: Initial CMA-ES step of that search, fraction of each range [-].
        seeds: Runs of the whole relaxation, each with its own seed; the smallest
            relaxation found is kept (fewest steps, then the lowest M). Each search ends in
            the funnel of its start, so whether one is found depends on the seed [-].
    """

    length_step: float = 0.025
    angle_step_deg: float = 5.0
    max_steps: int = 4
    bounds_tried: int = 2
    evaluations: int = 144
    sigmas: tuple[float, ...] = (0.05, 0.02, 0.01)
    optimise_evaluations: int = 120
    optimise_sigma: float = 0.02
    seeds: int = 1

    def __post_init__(self):
        for name, low in (("max_steps", 0), ("bounds_tried", 1), ("evaluations", 1),
                          ("optimise_evaluations", 1), ("seeds", 1)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise InputError(f"[relaxation] {name}: expected an integer ≥ {low}, "
                                 f"found {v!r}")
        for name in ("length_step", "angle_step_deg"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0):
                raise InputError(f"[relaxation] {name}: expected a positive number, "
                                 f"found {v!r}")
        steps = tuple(self.sigmas)
        if not steps or not all(isinstance(v, (int, float)) and 0 < v <= 1 for v in steps):
            raise InputError("[relaxation] sigmas: expected a non-empty list of numbers in "
                             f"(0, 1], found {self.sigmas!r}")
        object.__setattr__(self, "sigmas", tuple(float(v) for v in steps))
        if not (isinstance(self.optimise_sigma, (int, float)) and 0 < self.optimise_sigma <= 1):
            raise InputError("[relaxation] optimise_sigma: expected a number in (0, 1], "
                             f"found {self.optimise_sigma!r}")


#: The ``[descent]`` integers and their least values.
DESCENT_INTEGERS = (("elites", 0), ("grid_points", 2), ("bisections", 0), ("rounds", 0),
                    ("cma_evaluations", 0), ("cma_popsize", 2), ("swap_solves", 0),
                    ("swap_per_point", 1), ("kick_passes", 0), ("settle_solves", 0))
#: The ``[descent]`` numbers and their open-closed ranges (lo, hi].
DESCENT_NUMBERS = (("x_tolerance", 0.0, 1.0), ("rtol", 0.0, 0.1), ("cma_sigma", 0.0, 1.0),
                   ("swap_near", 1.0, 10.0), ("kick_fraction", 0.0, 0.5))


@dataclass(frozen=True)
class DescentSettings:
    """The ``[descent]`` table of a study (:mod:`optdesign.optimize.descent`).

    Attributes:
        elites: Best distinct optima of the hopping archive descended from (0: no descent).
        x_tolerance: Scaled distance under which two of them are one design [-].
        grid_points: Values of the 7th joint's sweep of the refined candidates [-].
        bisections: Bisections of each κ̃ boundary between adjacent sweep values [-].
        rounds: Maximum re-branching solves of the fixed point [-].
        rtol: Relative improvement of a point's μ̃ (and of the objective) that counts [-].
        cma_evaluations: Closed-form designs of the local CMA-ES (6-joint chains; 0: none).
        cma_sigma: Its initial step, as a fraction of each variable's range [-].
        cma_popsize: Its population [-].
        swap_solves: NLP solves of the window swaps after the fixed point (0: none) [-].
        swap_per_point: Window swaps tried per point and pass, best estimated gain first [-].
        swap_near: A branch's κ dip below ``swap_near · κ̃`` is a near-feasible window [-].
        kick_passes: Passes of the design kicks from the best optimum after the descent
            (:func:`~optdesign.optimize.descent.kick_designs`; 0: none; only with a
            descent, ``elites`` ≥ 1, and without the clearance constraint) [-].
        kick_fraction: A kick moves one variable by this fraction of its range [-].
        settle_solves: Last, at most this many re-solves of the lifted NLP from the best
            optimum's own design and joints, while one lowers M (0: none; step 8 of
            :mod:`optdesign.optimize.hopping`) [-].
    """

    elites: int = 0
    x_tolerance: float = 0.02
    grid_points: int = 721
    bisections: int = 40
    rounds: int = 8
    rtol: float = 1e-4
    cma_evaluations: int = 3000
    cma_sigma: float = 0.03
    cma_popsize: int = 16
    swap_solves: int = 0
    swap_per_point: int = 3
    swap_near: float = 1.3
    kick_passes: int = 0
    kick_fraction: float = 0.05
    settle_solves: int = 0

    def __post_init__(self):
        for name, low in DESCENT_INTEGERS:
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise InputError(f"[descent] {name}: expected an integer ≥ {low}, found {v!r}")
        for name, lo, hi in DESCENT_NUMBERS:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and lo < v <= hi):
                raise InputError(f"[descent] {name}: expected a number in ({lo}, {hi}], found "
                                 f"{v!r}")
