"""Verification of one design: every target configuration and every transition.

:func:`verify_design` builds the robot's collision model (:mod:`.geometry`), the chest and
table at ``p_s`` (:mod:`.scene`), the transitions (:mod:`.paths`) and checks them all
(:mod:`.checks`). Transitions join every pair of target configurations (210 for 21
targets) or, with ``sequence``, consecutive targets of an examination sequence; each pair
gets a joint path and, unless ``lift`` is None, a lifted path.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from optdesign.collision.checks import CollisionChecker
from optdesign.collision.geometry import build_robot_geometry
from optdesign.collision.kinematics import batch_frames, batch_tip
from optdesign.collision.paths import PHASES, PathSamples, joint_path, lifted_paths
from optdesign.collision.report import (
    ARM_CATEGORIES,
    CollisionReport,
    ConfigResult,
    PathResult,
    phase_names,
)
from optdesign.collision.scene import build_scene
from optdesign.collision.settings import CheckSettings
from optdesign.errors import InputError, JointLimitError


def _check_inputs(robot, q_points, names, sequence):
    Q = np.asarray(q_points, dtype=float)
    names = [str(n) for n in names]
    if Q.ndim != 2 or Q.shape[1] != robot.nq or Q.shape[0] != len(names):
        raise InputError(f"q_points must have shape ({len(names)}, {robot.nq}) for "
                         f"{len(names)} names, got {Q.shape}")
    if len(set(names)) != len(names):
        raise InputError(f"point names must be distinct, got {names}")
    valid = np.isfinite(Q).all(axis=1)
    tol = 1e-9
    for i in np.flatnonzero(valid):
        bad = np.flatnonzero((Q[i] < robot.lower - tol) | (Q[i] > robot.upper + tol))
        if bad.size:
            j = int(bad[0])
            raise JointLimitError(j, Q[i, j], robot.lower[j], robot.upper[j],
                                  what=f"{names[i]}: q")
    if sequence is None:
        idx = np.flatnonzero(valid)
        pairs = list(itertools.combinations(idx.tolist(), 2))
    else:
        seq = [str(s) for s in sequence]
        unknown = [s for s in seq if s not in names]
        if unknown:
            raise InputError(f"sequence names {unknown} are not among the points {names}")
        ids = [names.index(s) for s in seq]
        pairs = [(a, b) for a, b in zip(ids[:-1], ids[1:], strict=True)
                 if valid[a] and valid[b] and a != b]
    return Q, names, valid, pairs


def _probe_tilt(patient, p_s, T: np.ndarray) -> float | None:
    """Angle between z_p and the inward skin normal below C [rad]."""
    x = T[0, 3] - p_s[0]
    a = patient.semi_axis_lateral
    if abs(x) >= a:
        return None
    n = patient.surface_normal(x)
    return float(math.acos(np.clip(-T[:3, 2] @ n, -1.0, 1.0)))


def verify_design(
    robot,
    patient,
    p_s,
    q_points,
    names: Sequence[str],
    *,
    lift: float | None = 0.05,
    sequence: Sequence[str] | None = None,
    settings: CheckSettings | None = None,
    progress: Callable[[str], None] | None = None,
) -> CollisionReport:
    """Check a design's target configurations and transitions for collisions.

    Args:
        robot: The robot under the design (:func:`optdesign.load_robot`).
        patient: The patient model (:func:`optdesign.load_patient`).
        p_s: Origin of the patient frame Σ_S in the base frame, shape (3,) [m].
        q_points: (N, nq) chosen IK solutions [rad] / [m]; a row of NaN marks a point
            without configuration (it is reported, not checked).
        names: The N point names (``E1`` … ``P16``).
        lift: Lift height h of the lifted paths along −z_p [m]; None checks joint paths only.
        sequence: Point names of an examination sequence: check the transitions between
            consecutive names only (default: every pair).
        settings: Modelling and sampling settings (default :class:`CheckSettings`).
        progress: Called with one-line progress messages.

    Returns:
        The :class:`~optdesign.collision.report.CollisionReport`.

    Raises:
        InputError: Shapes, names, sequence or lift are invalid.
        JointLimitError: A configuration lies outside the joint limits.
    """
    t0 = time.perf_counter()
    settings = settings or CheckSettings()
    say = progress or (lambda msg: None)
    Q, names, valid, pairs = _check_inputs(robot, q_points, names, sequence)
    if lift is not None and not (math.isfinite(lift) and lift >= 0):
        raise InputError(f"lift must be a height >= 0 [m] or None, got {lift!r}")
    p_s = np.asarray(p_s, dtype=float)
    scene = build_scene(patient, p_s, sections=settings.chest_sections)
    geometry = build_robot_geometry(robot, settings)
    checker = CollisionChecker(geometry, scene)
    say(f"{robot.name}: {int(valid.sum())} configurations, {len(pairs)} transitions")

    paths: list[PathSamples] = [
        PathSamples(a, b, "joint", P, np.zeros(len(P), int))
        for a, b in pairs for P in [joint_path(Q[a], Q[b], settings.joint_step)]
    ]
    if lift is not None and pairs:
        idx = np.flatnonzero(valid)
        local = {int(i): k for k, i in enumerate(idx)}
        lifted = lifted_paths(robot, patient, p_s, Q[idx],
                              [(local[a], local[b]) for a, b in pairs], lift, settings,
                              labels=[names[i] for i in idx])
        paths += [replace(p, a=int(idx[p.a]), b=int(idx[p.b])) for p in lifted]
    groups = [Q[i][None] for i in np.flatnonzero(valid)] + [p.Q for p in paths if len(p.Q)]
    total = sum(len(g) for g in groups)
    say(f"{robot.name}: checking {total} samples")

    def tick(done, tot):
        say(f"{robot.name}: {done}/{tot} samples checked")

    results = iter(checker.check_groups(groups, progress=tick if total > 20000 else None,
                                        workers=settings.workers))

    Tc = batch_tip(robot, batch_frames(robot, np.where(valid[:, None], Q, 0.0)))
    configs = []
    for i, name in enumerate(names):
        if not valid[i]:
            configs.append(ConfigResult(name, None, None))
            continue
        configs.append(ConfigResult(name, Q[i].copy(), next(results),
                                    _probe_tilt(patient, p_s, Tc[i])))
    transitions = []
    for p in paths:
        cats = next(results) if len(p.Q) else None
        transitions.append(PathResult(
            names[p.a], names[p.b], p.kind, len(p.Q), p.max_step, cats,
            phase_names(p.phase, cats) if cats else {}, p.note, p.tracked, p.reconfigure))

    tightest = _tightest(configs, transitions, paths)
    return CollisionReport(
        robot=robot.name, design=dict(robot.design), p_s=p_s.copy(), patient=patient.name,
        lift=lift, settings=settings.to_dict(),
        bodies=[(b.name, b.source) for b in geometry.bodies], excluded=list(checker.excluded),
        configurations=tuple(configs), transitions=tuple(transitions), tightest=tightest,
        elapsed=time.perf_counter() - t0, samples=total, exact_calls=checker.exact_calls,
    )


def _tightest(configs, transitions, paths) -> dict:
    """The smallest robot clearance over configurations and path samples."""
    best = None
    for r in configs:
        for c in ARM_CATEGORIES if r.categories else ():
            res = r.categories[c]
            if res.closest is not None and (best is None or res.clearance < best[0]):
                best = (res.clearance, f"configuration {r.name}", c, res.closest, r.q)
    for t, p in zip(transitions, paths, strict=True):
        for c in ARM_CATEGORIES if t.categories else ():
            res = t.categories[c]
            if res.closest is not None and (best is None or res.clearance < best[0]):
                s = res.closest.sample
                where = (f"{t.kind} path {t.a}→{t.b}, sample {s}/{t.samples - 1} "
                         f"({PHASES[int(p.phase[s])]})")
                best = (res.clearance, where, c, res.closest, p.Q[s])
    if best is None:
        return {}
    d, where, cat, contact, q = best
    return {"where": where, "category": cat, "clearance": float(d),
            "bodies": [contact.body_a, contact.body_b], "q": np.array(q)}
