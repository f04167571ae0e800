"""Result records of the collision verification, their JSON form and the markdown report."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from optdesign.collision.checks import CATEGORIES, CategoryResult, Contact

#: Categories that concern the robot and its end-effector, not the probe's contact zone.
ARM_CATEGORIES = ("patient", "table", "self")
CATEGORY_TITLES = {
    "patient": "robot–patient",
    "probe": "probe body–patient",
    "table": "robot–table",
    "self": "self",
}


@dataclass(frozen=True, eq=False)
class ConfigResult:
    """Check of one target configuration.

    Attributes:
        name: Target name (``E1`` … ``P16``).
        q: Configuration [rad] / [m], or None when the study found none.
        categories: ``{category: CategoryResult}``, or None without a configuration.
        probe_tilt: Angle between z_p and the inward skin normal below C [rad], or None.
        arm_clearance: Smallest FCL clearance of the links (not the bracket, not the probe)
            to the required obstacles [m], when a requirement is checked.
        bracket_clearance: Same for the bracket [m].
    """

    name: str
    q: np.ndarray | None
    categories: dict[str, CategoryResult] | None
    probe_tilt: float | None = None
    arm_clearance: float | None = None
    bracket_clearance: float | None = None

    def meets(self, requirement: dict | None) -> bool | None:
        """Whether the target meets a clearance requirement (None: not checked)."""
        if not requirement or self.arm_clearance is None:
            return None
        return bool(self.arm_clearance >= requirement["arm"]
                    and self.bracket_clearance >= requirement["bracket"])

    def in_contact(self, cats=CATEGORIES) -> bool:
        """Whether some category among ``cats`` is in contact."""
        return bool(self.categories) and any(self.categories[c].in_contact for c in cats)

    @property
    def probe_depth(self) -> float | None:
        """Depth of the probe body in the chest [m] (0 when clear), or None."""
        if not self.categories:
            return None
        return max(0.0, -self.categories["probe"].clearance)


@dataclass(frozen=True, eq=False)
class EndResult:
    """Whether transitions can start and end at a target (probe lifted off the skin).

    Attributes:
        name: Target name.
        usable: The target, its lift and the lifted configuration are free (the probe
            exempt at the target and on the lift, required clear at the lifted configuration).
        reason: Why not (when usable: empty, or how the lift fell short).
        lift_clearance: Smallest robot clearance (links, bracket vs chest; table; self) on
            the lift [m], or None without a configuration.
        top_probe_clearance: Probe–chest clearance at the lifted configuration [m], or None.
        top: The lifted configuration, or None.
    """

    name: str
    usable: bool
    reason: str
    lift_clearance: float | None
    top_probe_clearance: float | None
    top: np.ndarray | None


@dataclass(frozen=True, eq=False)
class PathResult:
    """One transition: lift at A, move between the lifted configurations, lower at B.

    Attributes:
        a: Start target name.
        b: End target name.
        kind: How the move was made: ``straight`` (joint path), ``planned`` (OMPL), or
            ``–`` (not attempted: an end is unusable).
        status: ``free``, ``timeout`` (planner budget spent) or ``failed``.
        note: How the path was built or why it failed.
        samples: Checked samples of the move.
        length: Joint-space length Σ‖Δq‖₂ of lift + move + lower [rad] (NaN without path).
        categories: ``{category: CategoryResult}`` of the move (the planned one if planned,
            else the straight one), or None.
        lift_clearance: Smallest robot clearance on the two lifts [m].
        seed: OMPL seed of the first RRT-Connect bridge on its route, or None.
        plan_status: ``route`` (a planned move along free straight moves of the roadmap),
            ``bridge`` (its route uses an RRT-Connect bridge), or "" (not planned).
        waypoints: Planned waypoints (k, nq) of the move, or None.
    """

    a: str
    b: str
    kind: str
    status: str
    note: str
    samples: int
    length: float
    categories: dict[str, CategoryResult] | None
    lift_clearance: float = math.inf
    seed: int | None = None
    plan_status: str = ""
    waypoints: np.ndarray | None = None

    @property
    def free(self) -> bool:
        """Whether the whole transition is free of contact."""
        return self.status == "free"

    @property
    def clearance(self) -> float:
        """Smallest robot clearance (links, bracket; table; self) on lifts and move [m]."""
        if not self.categories:
            return math.nan
        return min(self.lift_clearance, *(self.categories[c].clearance for c in ARM_CATEGORIES))

    @property
    def probe_clearance(self) -> float:
        """Probe–chest clearance on the move [m] (NaN without a move)."""
        return self.categories["probe"].clearance if self.categories else math.nan

    def in_contact(self, cats=CATEGORIES) -> bool:
        """Whether some category among ``cats`` is in contact on the move."""
        return bool(self.categories) and any(self.categories[c].in_contact for c in cats)


@dataclass(frozen=True, eq=False)
class CollisionReport:
    """Verification of one design: every target configuration and every transition.

    Attributes:
        robot: Robot name.
        design: Named design values [m], [rad].
        p_s: Origin of Σ_S in Σ_0 [m].
        patient: Patient model name.
        lift: Lift height h of the transitions [m].
        settings: The :class:`~optdesign.collision.settings.CheckSettings` as a dict.
        bodies: ``(name, geometry source)`` of every robot body.
        excluded: ``(body_a, body_b, reason)`` of the pairs not checked for self-collision.
        configurations: One result per target.
        ends: Per target, whether transitions can start there.
        transitions: One result per transition.
        tightest: Smallest robot clearance (links and bracket vs chest, table, self) over the
            target configurations: ``where``, ``category``, ``clearance``, ``bodies``, ``q``.
        elapsed: Wall time of the verification [s].
        samples: Configurations checked (targets, lifts, moves; planner checks excluded).
        exact_calls: FCL distance calls made in this process.
        check_time: Wall time of the first batch (targets, lifts, straight moves) [s].
        plan_time: Wall time of the planning: bridges and shortcuts [s].
        requirement: The study's clearance requirement the targets were measured against
            (``arm``, ``bracket`` [m], ``obstacles``, ``source``), or None.
        queries: ``(a, b, seed, PlanResult)`` of every RRT-Connect query, in order.
        plan_samples: Configurations searched by the planner's and the shortcuts' validity
            checks in this process.
    """

    robot: str
    design: dict
    p_s: np.ndarray
    patient: str
    lift: float
    settings: dict
    bodies: list
    excluded: list
    configurations: tuple[ConfigResult, ...]
    ends: tuple[EndResult, ...]
    transitions: tuple[PathResult, ...]
    tightest: dict
    elapsed: float
    samples: int
    exact_calls: int
    check_time: float = 0.0
    plan_time: float = 0.0
    requirement: dict | None = None
    queries: tuple = ()
    plan_samples: int = 0

    @property
    def configurations_free(self) -> bool:
        """Every target has a configuration free of robot contact (probe exempt)."""
        return all(r.categories is not None and not r.in_contact(ARM_CATEGORIES)
                   for r in self.configurations)

    @property
    def transitions_free(self) -> bool:
        """Every transition has a contact-free path (straight or planned)."""
        return all(t.free for t in self.transitions)

    @property
    def collision_free(self) -> bool:
        """Targets and transitions free: the collision-free requirement (probe exempt there)."""
        return self.configurations_free and self.transitions_free

    @property
    def robot_collision_free(self) -> bool:
        """Same as :attr:`collision_free` (kept for readers of the earlier JSON)."""
        return self.collision_free

    def counts(self) -> dict:
        """Transitions by outcome: straight, planned (free), timeout, failed, total."""
        t = self.transitions
        return {"straight": sum(p.free and p.kind == "straight" for p in t),
                "planned": sum(p.free and p.kind == "planned" for p in t),
                "timeout": sum(p.status == "timeout" for p in t),
                "failed": sum(p.status == "failed" for p in t),
                "queries": len(self.queries),
                "query_timeouts": sum(r.status == "timeout" for *_, r in self.queries),
                "total": len(t)}

    def meeting_requirement(self) -> int | None:
        """Targets meeting the study's clearance requirement in FCL (None: not checked)."""
        if not self.requirement:
            return None
        return sum(bool(r.meets(self.requirement)) for r in self.configurations)

    def min_clearance(self, category: str, kind: str | None = None) -> float:
        """Smallest clearance of a category [m].

        Over the configurations (``kind=None``) or the moves of a kind (``"straight"``,
        ``"planned"``) of the free transitions.
        """
        items = self.configurations if kind is None else [
            t for t in self.transitions if t.kind == kind and t.free]
        vals = [r.categories[category].clearance for r in items if r.categories]
        return min(vals, default=math.inf)

    def to_dict(self) -> dict:
        """JSON-ready summary (numbers in SI units, radians)."""
        return {
            "robot": self.robot,
            "design": self.design,
            "p_s": list(map(float, self.p_s)),
            "patient": self.patient,
            "lift": self.lift,
            "settings": self.settings,
            "collision_free": self.collision_free,
            "robot_collision_free": self.robot_collision_free,
            "configurations_free": self.configurations_free,
            "transitions_free": self.transitions_free,
            "transition_counts": self.counts(),
            "requirement": self.requirement,
            "targets_meeting_requirement": self.meeting_requirement(),
            "bodies": [{"name": n, "geometry": s} for n, s in self.bodies],
            "excluded_pairs": [{"a": a, "b": b, "reason": r} for a, b, r in self.excluded],
            "min_clearance": {
                "configurations": {c: _num(self.min_clearance(c)) for c in CATEGORIES},
                "straight_moves": {c: _num(self.min_clearance(c, "straight"))
                                   for c in CATEGORIES},
                "planned_moves": {c: _num(self.min_clearance(c, "planned")) for c in CATEGORIES},
            },
            "configurations": [_config_dict(r) for r in self.configurations],
            "ends": [{"name": e.name, "usable": e.usable, "reason": e.reason,
                      "lift_clearance": _num(e.lift_clearance),
                      "top_probe_clearance": _num(e.top_probe_clearance), "top": _list(e.top)}
                     for e in self.ends],
            "transitions": [_path_dict(t) for t in self.transitions],
            "planner_queries": [{"a": a, "b": b, "seed": seed, "status": r.status,
                                 "time_s": r.time, "motion_checks": r.checks,
                                 "samples": r.samples, "raw_waypoints": r.raw_waypoints,
                                 "waypoints": [_list(w) for w in r.waypoints]}
                                for a, b, seed, r in self.queries],
            "tightest": {**self.tightest, "q": _list(self.tightest.get("q"))},
            "elapsed_s": self.elapsed,
            "check_time_s": self.check_time,
            "plan_time_s": self.plan_time,
            "samples": self.samples,
            "plan_samples": self.plan_samples,
            "exact_calls": self.exact_calls,
        }


def _num(x: float | None):
    return None if x is None or not math.isfinite(x) else float(x)


def _list(q):
    return None if q is None else [float(v) for v in q]


def _contact_dict(c: Contact | None):
    if c is None:
        return None
    return {"sample": c.sample, "clearance": _num(c.clearance), "bodies": [c.body_a, c.body_b]}


def _cats_dict(cats):
    if cats is None:
        return None
    return {c: {"clearance": _num(r.clearance), "closest": _contact_dict(r.closest),
                "first_contact": _contact_dict(r.first_contact)} for c, r in cats.items()}


def _config_dict(r: ConfigResult) -> dict:
    return {"name": r.name, "q": _list(r.q), "probe_tilt": _num(r.probe_tilt),
            "free": r.categories is not None and not r.in_contact(ARM_CATEGORIES),
            "arm_clearance": _num(r.arm_clearance),
            "bracket_clearance": _num(r.bracket_clearance),
            "probe_depth": _num(r.probe_depth), "categories": _cats_dict(r.categories)}


def _path_dict(t: PathResult) -> dict:
    return {"a": t.a, "b": t.b, "kind": t.kind, "status": t.status, "note": t.note,
            "samples": t.samples, "length": _num(t.length), "clearance": _num(t.clearance),
            "probe_clearance": _num(t.probe_clearance),
            "lift_clearance": _num(t.lift_clearance), "seed": t.seed,
            "plan_status": t.plan_status,
            "waypoints": None if t.waypoints is None else [_list(w) for w in t.waypoints],
            "categories": _cats_dict(t.categories)}


# --------------------------------------------------------------------------- markdown
def _mm(x: float | None) -> str:
    if x is None or not math.isfinite(x):
        return "–"
    return f"{x * 1e3:.1f}"


def _cell(r: CategoryResult | None) -> str:
    if r is None or r.closest is None:
        return "–"
    txt = _mm(r.clearance)
    if r.in_contact:
        txt = f"**{txt} contact** ({r.first_contact.body_a}/{r.first_contact.body_b})"
    return txt


def verdict_line(rep: CollisionReport) -> str:
    """One-line verdict of a robot (targets and transitions)."""
    free_cfg = sum(r.categories is not None and not r.in_contact(ARM_CATEGORIES)
                   for r in rep.configurations)
    c = rep.counts()
    word = "**collision-free**" if rep.collision_free else "**not collision-free**"
    return (f"{word}: {free_cfg}/{len(rep.configurations)} targets free of robot contact; "
            f"{c['straight'] + c['planned']}/{c['total']} transitions free ({c['straight']} "
            f"straight, {c['planned']} planned), {c['timeout']} planner time-outs, "
            f"{c['failed']} failed")


def robot_markdown(rep: CollisionReport) -> str:
    """Markdown section of one robot's verification."""
    lines = [f"## {rep.robot}", ""]
    c = rep.counts()
    d = ", ".join(f"{k} = {v:.4g}" for k, v in rep.design.items())
    lines += [
        f"Verdict: {verdict_line(rep)}.", "",
        f"Design: {d}; p_s = ({', '.join(f'{v:.4f}' for v in rep.p_s)}) m; patient "
        f"`{rep.patient}`; lift h = {_mm(rep.lift)} mm. {rep.samples} configurations "
        f"checked; {c['planned']} moves planned ({c['queries']} RRT-Connect queries, "
        f"{c['query_timeouts']} time-outs; {rep.plan_samples} configurations searched by the "
        f"planner and the shortcuts) in {rep.elapsed:.2f} s wall: {rep.check_time:.2f} s "
        f"targets, lifts and straight moves, {rep.plan_time:.2f} s planning.", "",
    ]
    t = rep.tightest
    if t:
        lines += [f"Tightest target: {t['where']} — {CATEGORY_TITLES[t['category']]} "
                  f"{_mm(t['clearance'])} mm between {t['bodies'][0]} and {t['bodies'][1]} "
                  f"(`collision_{rep.robot}.png`).", ""]
    req = rep.requirement
    lines += ["### Targets", "",
              "Required: no contact in the first three columns (links, bracket, added joint, "
              "rail vs chest; every body vs table; non-adjacent pairs). Reported only: the "
              "probe body's depth in the chest (the task puts it on the skin, tilted)."
              + (f" Last column: the study's requirement (`{req['source']}`, [clearance]: "
                 f"links ≥ {req['arm'] * 1e3:.0f} mm, bracket ≥ {req['bracket'] * 1e3:.0f} mm "
                 f"from {' and '.join(req['obstacles'])}) against the FCL clearances — "
                 f"{rep.meeting_requirement()}/{len(rep.configurations)} targets meet it (the "
                 "UR5's covers make its FCL clearances conservative by up to ~1–2 cm; the "
                 "study's proxy leaves out the bracket's last "
                 f"{req.get('bracket_free_length', 0) * 1e3:.0f} mm before G)." if req else ""),
              "",
              "| point | robot–patient [mm] | robot–table [mm] | self [mm] | verdict | probe "
              "depth [mm] | probe tilt [deg] | transitions from here |"
              + (" study requirement: links / bracket [mm] |" if req else ""),
              "|---|---|---|---|---|---|---|---|" + ("---|" if req else "")]
    for r, e in zip(rep.configurations, rep.ends, strict=True):
        if r.categories is None:
            lines.append(f"| {r.name} | – | – | – | no configuration | – | – | {e.reason} |"
                         + (" – |" if req else ""))
            continue
        tilt = f"{math.degrees(r.probe_tilt):.1f}" if r.probe_tilt is not None else "–"
        ok = "free" if not r.in_contact(ARM_CATEGORIES) else "**contact**"
        end = (f"usable (probe {_mm(e.top_probe_clearance)} mm off the skin when lifted"
               + (f"; {e.reason}" if e.reason else "") + ")" if e.usable else e.reason)
        met = ""
        if req:
            met = (f" {'met' if r.meets(req) else '**not met**'}: {_mm(r.arm_clearance)} / "
                   f"{_mm(r.bracket_clearance)} |")
        lines.append(f"| {r.name} | " + " | ".join(_cell(r.categories[c])
                                                    for c in ARM_CATEGORIES)
                     + f" | {ok} | {_mm(r.probe_depth)} | {tilt} | {end} |" + met)
    lines += ["", "### Transitions", "",
              "Lift at A, move between the lifted configurations (straight joint path, or "
              "planned where the straight one is in contact), lower at B. Length: Σ‖Δq‖₂ of "
              "the whole transition in joint space [rad]; clearance: smallest robot clearance "
              "on lifts and move (links, bracket vs chest; table; self) [mm]; probe: the "
              "probe's clearance from the chest on the move [mm].", "",
              "| transition | path | status | length [rad] | clearance [mm] | probe [mm] | "
              "note |", "|---|---|---|---|---|---|---|"]
    for p in rep.transitions:
        length = f"{p.length:.2f}" if math.isfinite(p.length) else "–"
        status = p.status if p.free else f"**{p.status}**"
        lines.append(f"| {p.a}→{p.b} | {p.kind} | {status} | {length} | "
                     f"{_mm(p.clearance) if p.free else '–'} | "
                     f"{_mm(p.probe_clearance) if p.free else '–'} | {p.note} |")
    if rep.queries:
        lines += ["", "RRT-Connect queries (bridges between components of the roadmap of "
                  "free straight moves):", "",
                  "| query | seed | status | time [s] | motion checks | waypoints (raw → "
                  "simplified) |", "|---|---|---|---|---|---|"]
        for a, b, seed, r in rep.queries:
            lines.append(f"| {a}→{b} | {seed} | {r.status} | {r.time:.2f} | {r.checks} | "
                         f"{r.raw_waypoints} → {len(r.waypoints)} |")
    lines += ["", "### Model", "", "Bodies (in chain order; consecutive bodies are adjacent):",
              ""]
    lines += [f"- {n}: {s}" for n, s in rep.bodies]
    lines += ["", "Pairs not checked for self-collision (every other pair of bodies is):", ""]
    lines += [f"- {a} – {b}: {r}" for a, b, r in rep.excluded]
    return "\n".join(lines) + "\n"
