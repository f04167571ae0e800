"""Verification of one design: every target configuration and every transition.

:func:`verify_design` builds the robot's collision model (:mod:`.geometry`), the chest and
table at ``p_s`` (:mod:`.scene`) and checks (:mod:`.checks`):

1. *targets*: each target configuration, every category. The verdict requires no contact
   of the links, the bracket (and added joint, rail) with the chest, of any body with the
   table, and of any pair of non-adjacent bodies; the probe body meets the skin by the
   task's geometry, so its depth in the chest is reported and not required;
2. *transitions* between every pair of targets (210 for 21) or, with ``sequence``,
   consecutive targets of an examination sequence. Each is *lift* at A (C backs off by
   ``lift`` along −z_p, or turned towards the vertical where the arm cannot pull back along
   its axis, :func:`~optdesign.collision.paths.lifts`), a *move* between the two
   lifted configurations, and the lift at B reversed. The move is the straight joint path
   where it is free, else a planned one (:mod:`.plan`: the shortest route on a roadmap of
   the free straight moves whose components are bridged by OMPL RRT-Connect, greedily
   shortcut), densified at ``joint_step`` and checked again. On the move every category
   is required free (the probe is off the skin); on the lifts every category but the
   probe's.

A transition is *free* when both lifts and its move are. One whose end is unusable (no
configuration, contact at the target or on its lift, a lift the tracker cannot follow, a
lifted configuration in contact) is recorded as failed with the reason; a planner time-out
is recorded as ``timeout``. A lift the tracker stops before the full height (a joint at its
limit, a near-singular posture) still serves when the probe is off the skin where it
stopped (the end is then marked "partial lift").
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from optdesign.collision.checks import CATEGORIES, CollisionChecker
from optdesign.collision.geometry import build_robot_geometry
from optdesign.collision.paths import LIFT_TURNS, Lift, densify, joint_path, lifts
from optdesign.collision.plan import build_roadmap, shortcut
from optdesign.collision.report import (
    ARM_CATEGORIES,
    CollisionReport,
    ConfigResult,
    EndResult,
    PathResult,
)
from optdesign.collision.scene import build_scene
from optdesign.collision.settings import DEFAULT_LIFT, CheckSettings
from optdesign.errors import InputError, JointLimitError
from optdesign.kinematics.numeric import chain_frames, tip_poses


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
    if sequence is None:  # every pair of targets, with or without a configuration
        pairs = list(itertools.combinations(range(len(names)), 2))
    else:
        seq = [str(s) for s in sequence]
        unknown = [s for s in seq if s not in names]
        if unknown:
            raise InputError(f"sequence names {unknown} are not among the points {names}")
        ids = [names.index(s) for s in seq]
        pairs = [(a, b) for a, b in zip(ids[:-1], ids[1:], strict=True) if a != b]
    return Q, names, valid, pairs


def wrap_full_turns(robot, Q: np.ndarray) -> np.ndarray:
    """Configurations with every full-turn revolute joint wrapped into [−π, π).

    A joint whose range holds [−π, π] (e.g. the UR5's ±2π) moves the links identically
    at q and q ± 2π, so the wrapped configuration is the same pose; NaN rows stay NaN.
    """
    Q = np.array(Q, dtype=float, copy=True)
    full = (~robot.geometry.prismatic) & (robot.lower <= -np.pi) & (robot.upper >= np.pi)
    Q[:, full] = np.mod(Q[:, full] + np.pi, 2 * np.pi) - np.pi
    return Q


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
    lift: float = DEFAULT_LIFT,
    sequence: Sequence[str] | None = None,
    settings: CheckSettings | None = None,
    plan: bool = True,
    requirement: dict | None = None,
    progress: Callable[[str], None] | None = None,
) -> CollisionReport:
    """Check a design's target configurations and transitions (module docstring).

    Args:
        robot: The robot under the design (:func:`optdesign.load_robot`).
        patient: The patient model (:func:`optdesign.load_patient`).
        p_s: Origin of the patient frame Σ_S in the base frame, shape (3,) [m].
        q_points: (N, nq) chosen IK solutions [rad] / [m]; a row of NaN marks a point
            without configuration (it is reported, not checked).
        names: The N point names (``E1`` … ``P16``).
        lift: Lift height h before and after each move [m] (> 0; along −z_p or
            turned towards the vertical, see :func:`~optdesign.collision.paths.lifts`).
        sequence: Point names of an examination sequence: check the transitions between
            consecutive names only (default: every pair).
        settings: Modelling, sampling and planning settings (default :class:`CheckSettings`).
        plan: Plan the moves whose straight path is in contact (False: record them as
            failed without planning).
        requirement: A study's clearance requirement at the targets, ``{"arm": [m],
            "bracket": [m], "obstacles": ["chest", "table"]}`` (the ``[clearance]`` table's
            ``min_clearance``, ``bracket_clearance``, ``obstacles``): each target's FCL
            clearance of the links and of the bracket to those obstacles is reported
            against it (the probe is exempt). None: not reported.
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
    if not (isinstance(lift, (int, float)) and math.isfinite(lift) and lift > 0):
        raise InputError(f"lift must be a height > 0 [m], got {lift!r}")
    p_s = np.asarray(p_s, dtype=float)
    stored = Q
    if settings.wrap_full_turns:
        Q = wrap_full_turns(robot, Q)
    scene = build_scene(patient, p_s, sections=settings.chest_sections)
    geometry = build_robot_geometry(robot, settings)
    checker = CollisionChecker(geometry, scene)
    idx = np.flatnonzero(valid)
    say(f"{robot.name}: {len(idx)} configurations, {len(pairs)} transitions")

    # 1. targets, lifts, lifted configurations and straight moves, in one batch
    lift_of = dict(zip(idx.tolist(), lifts(robot, Q[idx], lift, settings), strict=True))
    lift_of = _contact_free_lifts(checker, robot, Q, lift_of, lift, settings)
    both = [k for k, (a, b) in enumerate(pairs) if valid[a] and valid[b]]
    straight = [None] * len(pairs)
    for k in both:
        a, b = pairs[k]
        straight[k] = joint_path(lift_of[a].top, lift_of[b].top, settings.joint_step)
    groups = ([Q[i][None] for i in idx] + [lift_of[i].Q for i in idx]
              + [lift_of[i].top[None] for i in idx] + [straight[k] for k in both])
    res = checker.check_groups(groups, workers=settings.workers)
    n = len(idx)
    at_target = dict(zip(idx.tolist(), res[:n], strict=True))
    on_lift = dict(zip(idx.tolist(), res[n:2 * n], strict=True))
    at_top = dict(zip(idx.tolist(), res[2 * n:3 * n], strict=True))
    on_straight = [None] * len(pairs)
    for k, r in zip(both, res[3 * n:], strict=True):
        on_straight[k] = r
    samples = sum(len(g) for g in groups)
    t_check = time.perf_counter() - t0

    Tc = tip_poses(robot.geometry, np.where(valid[:, None], Q, 0.0))
    configs, ends = [], {}
    for i, name in enumerate(names):
        if not valid[i]:
            configs.append(ConfigResult(name, None, None))
            ends[i] = EndResult(name, False, "no configuration", None, None, None)
            continue
        arm, bracket = (body_clearances(checker, Q[i], requirement) if requirement
                        else (None, None))
        configs.append(ConfigResult(name, stored[i].copy(), at_target[i],
                                    _probe_tilt(patient, p_s, Tc[i]), arm, bracket))
        ends[i] = _end(name, at_target[i], lift_of[i], on_lift[i], at_top[i])

    # 2. a roadmap of the lifted configurations: free straight moves, planned bridges
    involved = {i for pair in pairs for i in pair}  # a sequence involves some targets only
    usable = [i for i in idx.tolist() if ends[i].usable and i in involved]
    free_pairs = [(a, b) for k, (a, b) in enumerate(pairs)
                  if ends[a].usable and ends[b].usable
                  and not _contact(on_straight[k], CATEGORIES)]
    t1 = time.perf_counter()
    if plan and usable:
        say(f"{robot.name}: roadmap of {len(usable)} lifted configurations, "
            f"{len(free_pairs)} free straight moves; bridging with OMPL RRT-Connect")
        rm = build_roadmap(checker, {i: lift_of[i].top for i in usable}, free_pairs,
                           settings, batch=2)
        comp = rm.comp = rm.component()
    else:
        rm, comp = None, {}
    # 3. moves in contact between connected ends: route on the roadmap, shortcut, recheck
    routes, before = {}, checker.validity_samples
    for k, (a, b) in enumerate(pairs):
        if (rm is not None and ends[a].usable and ends[b].usable
                and _contact(on_straight[k], CATEGORIES) and comp[a] == comp[b]):
            nodes = rm.route(a, b)
            W = shortcut(checker, rm.waypoints(nodes), settings.joint_step)
            routes[k] = (nodes, W)
    t_plan = time.perf_counter() - t1
    plan_samples = checker.validity_samples - before + sum(
        q.result.samples for q in (rm.queries if rm else ()))
    dense = {k: densify(W, settings.joint_step)[0] for k, (_, W) in routes.items()}
    rechecked = dict(zip(dense, checker.check_groups(list(dense.values()),
                                                     workers=settings.workers), strict=True))
    samples += sum(len(v) for v in dense.values())

    transitions = []
    for k, (a, b) in enumerate(pairs):
        transitions.append(_transition(names, a, b, ends[a], ends[b], lift_of.get(a),
                                       lift_of.get(b), straight[k], on_straight[k], rm,
                                       routes.get(k), dense.get(k), rechecked.get(k), plan))
    return CollisionReport(
        robot=robot.name, design=dict(robot.design), p_s=p_s.copy(), patient=patient.name,
        lift=lift, settings=settings.to_dict(),
        bodies=[(b.name, b.source) for b in geometry.bodies], excluded=list(checker.excluded),
        configurations=tuple(configs), ends=tuple(ends[i] for i in range(len(names))),
        transitions=tuple(transitions), tightest=_tightest(configs),
        elapsed=time.perf_counter() - t0, samples=samples, exact_calls=checker.exact_calls,
        check_time=t_check, plan_time=t_plan, requirement=requirement, queries=tuple(
            (names[q.a], names[q.b], q.seed, q.result) for q in (rm.queries if rm else ())),
        plan_samples=plan_samples,
    )


def _lift_in_contact(lft: Lift, on_lift: dict, top: dict) -> bool:
    """Whether transitions cannot start from a lift.

    Not started, arm contact on the way, or any contact at the top (the probe included: it
    is off the skin there).
    """
    return lft.reached <= 0.0 or _contact(on_lift, ARM_CATEGORIES) or _contact(top, CATEGORIES)


def usable_lift(checker, robot, q: np.ndarray, lift: float, settings: CheckSettings,
                turns: tuple[float, ...] = LIFT_TURNS):
    """The lift transitions can start from at configuration ``q``, or None.

    The first direction of ``turns`` (entries of :data:`~optdesign.collision.paths.LIFT_TURNS`)
    that the tracker follows, at least partly, without contact (:func:`_lift_in_contact`) —
    the rule of the verification's ends, and of the exact judge's lift check. With
    ``settings.wrap_full_turns`` the lift starts from ``q`` wrapped as the verification's ends
    are (:func:`wrap_full_turns`), so both track from the same joint values.
    """
    if settings.wrap_full_turns:
        q = wrap_full_turns(robot, q[None])[0]
    for turn in turns:
        t = lifts(robot, q[None], lift, settings, turns=(turn,))[0]
        if t.reached <= 0.0:
            continue
        on_lift, top = checker.check_groups([t.Q, t.top[None]])
        if not _lift_in_contact(t, on_lift, top):
            return t
    return None


def _contact_free_lifts(checker, robot, Q, lift_of: dict, lift: float, settings) -> dict:
    """Lifts in contact replaced by the first direction that is followed and free.

    A lift in contact (:func:`_lift_in_contact`) from a target configuration that is itself
    free is replaced by :func:`usable_lift` over every direction of
    :data:`~optdesign.collision.paths.LIFT_TURNS` other than its own (a partial lift that is
    free serves before a full one in contact, as in the exact judge's lift check), with a
    note saying why; others are left as they are.
    """
    keys = list(lift_of)
    res = checker.check_groups([Q[i][None] for i in keys] + [lift_of[i].Q for i in keys]
                               + [lift_of[i].top[None] for i in keys], workers=settings.workers)
    n = len(keys)
    out = dict(lift_of)
    for k, i in enumerate(keys):
        if (_contact(res[k], ARM_CATEGORIES)
                or not _lift_in_contact(lift_of[i], res[n + k], res[2 * n + k])):
            continue
        t = usable_lift(checker, robot, Q[i], lift, settings,
                        turns=tuple(u for u in LIFT_TURNS if u != lift_of[i].turn))
        if t is not None:
            was = lift_of[i]
            why = f"the {_direction(was.turn)} lift is in contact" + (
                f" ({was.note})" if was.note else "")
            where = ("vertically" if t.turn == 1.0 else "along −z_p" if t.turn == 0.0
                     else f"turned {t.turn:.0%} of the way from −z_p to the vertical")
            out[i] = Lift(t.Q, t.ok, f"lifted {where}: {why}"
                          + (f"; {t.note}" if t.note else ""), t.reached, t.direction, t.turn)
    return out


def _direction(turn: float) -> str:
    """A lift direction of :data:`~optdesign.collision.paths.LIFT_TURNS` in words."""
    if turn == 0.0:
        return "−z_p"
    return "vertical" if turn == 1.0 else f"{turn:.0%}-turned"


def body_clearances(checker, q, requirement, enough: float = math.inf) -> tuple[float, float]:
    """Smallest FCL clearance of the links and of the bracket to the required obstacles [m].

    Args:
        checker: The :class:`~optdesign.collision.checks.CollisionChecker`.
        q: (n,) configuration [rad] / [m].
        requirement: Its ``"obstacles"`` (default chest and table).
        enough: A clearance [m] beyond which the exact value does not matter: a pair whose
            conservative lower bound (bounding spheres) is at least ``enough`` is not
            measured, so a returned value ≥ ``enough`` may exceed the true smallest one.
            Values below ``enough`` are exact. Default: every pair measured.
    """
    g = checker.geometry
    F = chain_frames(checker.robot.geometry, q[None])[0]
    R, t = checker.part_poses(F[None])
    bounds = checker.lower_bounds(F[None]) if math.isfinite(enough) else None
    obstacles = requirement.get("obstacles", ("chest", "table"))
    cats = [c for c, o in (("patient", "chest"), ("table", "table")) if o in obstacles]
    arm = bracket = math.inf
    for cat in cats:
        for k, (i, _) in enumerate(checker.pairs[cat]):
            kind = g.bodies[g.parts[i].body].kind
            if kind == "probe":
                continue
            if bounds is not None and bounds[cat][0, k] >= enough:
                d = float(bounds[cat][0, k])  # at least this far: no need to measure
            else:
                d = checker._distance(cat, k, R[0], t[0])
            if kind == "bracket":
                bracket = min(bracket, d)
            else:
                arm = min(arm, d)
    return arm, bracket


def _contact(cats: dict, which) -> bool:
    return any(cats[c].in_contact for c in which)


def _min_arm(cats: dict) -> float:
    return min(cats[c].clearance for c in ARM_CATEGORIES)


def _end(name, target, lift, on_lift, top) -> EndResult:
    """Whether transitions can start or end at a target (module docstring)."""
    arm = _min_arm(on_lift)
    probe = top["probe"].clearance
    if _contact(target, ARM_CATEGORIES):
        c = next(target[c].first_contact for c in ARM_CATEGORIES if target[c].in_contact)
        return EndResult(name, False, f"contact at the target ({c.body_a}/{c.body_b} "
                                      f"{c.clearance * 1e3:.1f} mm)", arm, probe, lift.top)
    if lift.reached <= 0.0:
        return EndResult(name, False, lift.note, arm, probe, lift.top)
    partial = (lift.note if lift.ok else f"partial lift: {lift.note}")  # turned or partial
    if _contact(on_lift, ARM_CATEGORIES):
        c = next(on_lift[c].first_contact for c in ARM_CATEGORIES if on_lift[c].in_contact)
        return EndResult(name, False, f"contact on the lift ({c.body_a}/{c.body_b})"
                         + (f"; {partial}" if partial else ""), arm, probe, lift.top)
    if _contact(top, CATEGORIES):
        c = next(top[c].first_contact for c in CATEGORIES if top[c].in_contact)
        return EndResult(name, False, f"lifted configuration in contact ({c.body_a}/"
                                      f"{c.body_b})" + (f"; {partial}" if partial else ""),
                         arm, probe, lift.top)
    return EndResult(name, True, partial, arm, probe, lift.top)


def _length(*paths) -> float:
    """Joint-space length Σ‖Δq‖₂ of consecutive paths [rad] (metres for prismatic joints)."""
    return float(sum(np.linalg.norm(np.diff(P, axis=0), axis=1).sum() for P in paths
                     if P is not None and len(P) > 1))


def _transition(names, a, b, end_a, end_b, lift_a, lift_b, straight, on_straight, rm, route,
                dense, rechecked, plan) -> PathResult:
    lifts_len = _length(lift_a.Q if lift_a else None, lift_b.Q if lift_b else None)
    lift_clear = min((e.lift_clearance for e in (end_a, end_b)
                      if e.lift_clearance is not None), default=math.inf)
    common = dict(a=names[a], b=names[b], lift_clearance=lift_clear)
    if not (end_a.usable and end_b.usable):
        why = "; ".join(f"{e.name}: {e.reason}" for e in (end_a, end_b) if not e.usable)
        return PathResult(**common, kind="–", status="failed", note=why, samples=0,
                          length=math.nan, categories=None)
    if not _contact(on_straight, CATEGORIES):
        return PathResult(**common, kind="straight", status="free", note="",
                          samples=len(straight), length=_length(straight) + lifts_len,
                          categories=on_straight)
    first = next(on_straight[c].first_contact for c in CATEGORIES if on_straight[c].in_contact)
    hit = f"straight move in contact ({first.body_a}/{first.body_b})"
    if not plan:
        return PathResult(**common, kind="straight", status="failed",
                          note=hit + "; not planned", samples=len(straight),
                          length=_length(straight) + lifts_len, categories=on_straight)
    if route is None:
        comp = rm.comp
        tried = [q for q in rm.queries if {comp[q.a], comp[q.b]} == {comp[a], comp[b]}]
        status = ("timeout" if rm.budget_spent or any(q.result.status == "timeout"
                                                      for q in tried) else "failed")
        what = (", ".join(f"{names[q.a]}–{names[q.b]} {q.result.status}" for q in tried)
                or ("none: planning budget spent" if rm.budget_spent else "none left to try"))
        return PathResult(**common, kind="planned", status=status,
                          note=f"{hit}; no path between the roadmap components of "
                               f"{names[a]} and {names[b]} (RRT-Connect queries: {what})",
                          samples=len(straight), length=math.nan, categories=on_straight)
    nodes, W = route
    via = [names[n] for n in nodes[1:-1]]
    bridges = [q for q in rm.queries if q.result.solved and any(
        {q.a, q.b} == {u, v} for u, v in zip(nodes[:-1], nodes[1:], strict=True))]
    how = (f"via {', '.join(via)}" if via else "direct") + (
        f", RRT-Connect bridge {', '.join(f'{names[q.a]}–{names[q.b]}' for q in bridges)}"
        if bridges else "")
    free = not _contact(rechecked, CATEGORIES)
    return PathResult(**common, kind="planned", status="free" if free else "failed",
                      note=(f"{hit}; roadmap {how}; {len(W)} waypoints after shortcutting"
                            + ("" if free else "; in contact at the check resolution")),
                      samples=len(dense), length=_length(dense) + lifts_len,
                      categories=rechecked, waypoints=W,
                      plan_status="bridge" if bridges else "route",
                      seed=bridges[0].seed if bridges else None)


def _tightest(configs) -> dict:
    """The smallest robot clearance (links, bracket, table, self) over the target configurations."""
    best = None
    for r in configs:
        for c in ARM_CATEGORIES if r.categories else ():
            res = r.categories[c]
            if res.closest is not None and (best is None or res.clearance < best[0]):
                best = (res.clearance, f"target {r.name}", c, res.closest, r.q)
    if best is None:
        return {}
    d, where, cat, contact, q = best
    return {"where": where, "category": cat, "clearance": float(d),
            "bodies": [contact.body_a, contact.body_b], "q": np.array(q)}
