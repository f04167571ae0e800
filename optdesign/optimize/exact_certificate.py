"""The certificate of a buildable design: no better configuration passes the meshes.

The exact judge (:mod:`optdesign.optimize.exact_judge`) takes at each target the first of
its closed-form candidates, best-first on a coarse grid of the 7th joint and at most
``checks`` of them, that meets the collision-free requirement on the FCL meshes. Its
choice is the best buildable configuration of the point only if no other candidate does
better, and that is what :func:`certify_buildable` checks at a stored design:

* the candidates are every closed-form branch within the joint limits with κ < κ̃, for
  7-joint chains at every value of a fine grid of the 7th joint with every change of
  feasibility bisected onto κ̃ (:func:`optdesign.ik.certify.kappa_feasible_candidates`,
  the closed-form descent's candidates);
* the *rivals* of a point are those with a lower μ̃ (paper 001, eq. 8) than the stored
  configuration's; each is checked on the meshes, best first, against the judge's
  requirement (no contact of arm, bracket or added joint with chest or table, no contact
  between non-adjacent bodies, the arm and bracket clearances) and, with a lift height,
  against the judge's final rule that transitions can start from it (its lift off the skin
  is followed and free);
* the point is certified when its stored configuration passes and no rival does. The
  first rival that passes is the point's *best rival* (the lowest μ̃ of a buildable
  candidate): a lower buildable configuration exists there, and the certificate fails.

A point without a stored configuration (no candidate passed in the search) is certified
only if no candidate at all passes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from optdesign.collision import CollisionChecker, build_robot_geometry, build_scene
from optdesign.errors import InputError
from optdesign.ik.certify import kappa_feasible_candidates
from optdesign.optimize.exact_judge import RIVAL_RTOL, ExactJudge, first_passing
from optdesign.optimize.settings import ExactSettings
from optdesign.problem import DesignProblem
from optdesign.robots import Robot

__all__ = ["RIVAL_RTOL", "BuildableCertificate", "PointCertificate", "certify_buildable",
           "requirement_of"]


@dataclass(frozen=True)
class PointCertificate:
    """The certificate at one target.

    Attributes:
        name: The target's name.
        certified: The stored configuration passes and no rival does.
        stored_passes: The stored configuration meets the requirement (False without one).
        mu_stored: μ̃ of the stored configuration (inf without one).
        candidates: κ-feasible closed-form candidates at the point.
        rivals: Candidates with a lower μ̃ than the stored one.
        checked: Candidates checked on the meshes (the stored configuration not counted).
        best_rival_mu: μ̃ of the first rival that passes (None when none does).
        best_rival_q: Its configuration [rad] (None when none passes).
    """

    name: str
    certified: bool
    stored_passes: bool
    mu_stored: float
    candidates: int
    rivals: int
    checked: int
    best_rival_mu: float | None = None
    best_rival_q: tuple[float, ...] | None = None


@dataclass(frozen=True)
class BuildableCertificate:
    """The certificate of one stored design (:func:`certify_buildable`).

    Attributes:
        points: One :class:`PointCertificate` per target.
        grid_points: Values of the 7th joint's grid (None for 6-joint chains).
        bisections: Bisections onto κ̃ of each change of feasibility (7-joint chains).
        lift: Lift height required of every passing configuration [m], or None.
        wall_time: Time it took [s].
        cpu_time: Processor time it took in this process [s].
        M_stored: M = Σ λ_i μ̃_i (eq. 9) of the stored configurations (the record's μ̃,
            penalties included).
        M_best_rivals: The same sum with each failing point's best rival in place of its
            stored configuration: M at this design with the lowest buildable candidates.
    """

    points: tuple[PointCertificate, ...]
    grid_points: int | None
    bisections: int | None
    lift: float | None
    wall_time: float
    cpu_time: float = 0.0
    M_stored: float | None = None
    M_best_rivals: float | None = None

    @property
    def certified(self) -> bool:
        """Every point is certified."""
        return all(p.certified for p in self.points)

    @property
    def failing(self) -> list[PointCertificate]:
        """The points that are not certified."""
        return [p for p in self.points if not p.certified]

    def as_record(self) -> dict:
        """The JSON form (numbers and lists only)."""
        return {"certified": self.certified,
                "points_certified": sum(p.certified for p in self.points),
                "points": [{"name": p.name, "certified": p.certified,
                            "stored_passes": p.stored_passes,
                            "mu_stored": None if not np.isfinite(p.mu_stored) else p.mu_stored,
                            "candidates": p.candidates, "rivals": p.rivals,
                            "checked": p.checked, "best_rival_mu": p.best_rival_mu,
                            "best_rival_q": None if p.best_rival_q is None
                            else list(p.best_rival_q)} for p in self.points],
                "candidates_checked": sum(p.checked for p in self.points),
                "grid_points": self.grid_points, "bisections": self.bisections,
                "lift": self.lift, "wall_time": self.wall_time, "cpu_time": self.cpu_time,
                "M_stored": self.M_stored, "M_best_rivals": self.M_best_rivals}


def requirement_of(clearance) -> dict:
    """The exact judge's requirement from a study's clearance settings."""
    return {"arm": float(clearance.min_clearance),
            "bracket": float(clearance.bracket_clearance),
            "obstacles": tuple(clearance.obstacles)}


def certify_buildable(problem: DesignProblem, record: dict, clearance, *,
                      grid_points: int = 721, bisections: int = 40,
                      lift: float | None = None) -> BuildableCertificate:
    """Whether each stored configuration is the best buildable one of its point.

    Args:
        problem: The design problem of the record's robot; it must carry the clearance
            requirement (a study with ``[clearance]``).
        record: The robot's study record (``<robot>.json``): its ``design`` and, per
            point, ``name``, ``mu``, ``feasible`` and ``q``.
        clearance: The study's clearance settings (``min_clearance``,
            ``bracket_clearance``, ``obstacles``).
        grid_points: Values of the 7th joint's grid (7-joint chains).
        bisections: Bisections onto κ̃ of each change of feasibility (7-joint chains).
        lift: Lift height [m] every passing configuration must also manage (the exact
            judge's final rule), or None.

    Raises:
        InputError: The problem has no clearance requirement, the chain no closed form, or
            the record's points are not the problem's.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    names = [p["name"] for p in record["points"]]
    if names != list(problem.points.names):
        raise InputError(f"the record's points {names[:3]}… are not the problem's "
                         f"{list(problem.points.names)[:3]}…")
    judge = ExactJudge(problem, requirement_of(clearance), ExactSettings())
    x = problem.vector({k: float(record["design"][k]) for k in problem.variables})
    p_s, design = problem.split(x)
    robot = Robot(problem.spec, design)
    T = problem.target_poses(p_s)
    candidates = kappa_feasible_candidates(robot, T, w_u=problem.w_u,
                                           kappa_max=problem.kappa_max,
                                           grid_points=grid_points, bisections=bisections)
    checker = CollisionChecker(build_robot_geometry(robot), build_scene(problem.patient, p_s))

    points = []
    for i, p in enumerate(record["points"]):
        mu_c, q_c = candidates[i]
        stored = p.get("feasible") and p.get("q") is not None
        q_s = np.asarray(p["q"], dtype=float) if stored else None
        stored = bool(stored and np.isfinite(q_s).all())
        mu_s = float(p["mu"]) if stored else np.inf
        ok = judge.passes(checker, robot, q_s, lift) if stored else False
        rivals = int(np.sum(mu_c < mu_s * (1.0 - RIVAL_RTOL))) if stored else len(mu_c)
        best, checked = first_passing(lambda k: judge.passes(checker, robot, q_c[k], lift),
                                      mu_c, mu_s)
        points.append(PointCertificate(
            p["name"], certified=(ok or not stored) and best is None, stored_passes=ok,
            mu_stored=mu_s,
            candidates=len(mu_c), rivals=rivals, checked=checked,
            best_rival_mu=None if best is None else float(mu_c[best]),
            best_rival_q=None if best is None else tuple(map(float, q_c[best]))))
    stored_mu = np.array([float(p["mu"]) for p in record["points"]])
    best_mu = np.array([s if c.best_rival_mu is None else c.best_rival_mu
                        for s, c in zip(stored_mu, points)])
    lam = problem.points.lam
    return BuildableCertificate(tuple(points), grid_points if problem.spec.nq == 7 else None,
                                bisections if problem.spec.nq == 7 else None, lift,
                                time.perf_counter() - t0, time.process_time() - c0,
                                float(lam @ stored_mu), float(lam @ best_mu))
