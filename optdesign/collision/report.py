"""Result records of the collision verification, their JSON form and the markdown report."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from optdesign.collision.checks import CATEGORIES, CategoryResult, Contact
from optdesign.collision.paths import PHASES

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
    """

    name: str
    q: np.ndarray | None
    categories: dict[str, CategoryResult] | None
    probe_tilt: float | None = None

    def in_contact(self, cats=CATEGORIES) -> bool:
        """Whether some category among ``cats`` is in contact."""
        return bool(self.categories) and any(self.categories[c].in_contact for c in cats)


@dataclass(frozen=True, eq=False)
class PathResult:
    """Check of one transition.

    Attributes:
        a: Start target name.
        b: End target name.
        kind: ``joint`` or ``lifted``.
        samples: Number of checked samples.
        max_step: Largest joint change between consecutive samples [rad] / [m].
        categories: ``{category: CategoryResult}``, or None if the path was not built.
        first_phase: Phase (:data:`~optdesign.collision.paths.PHASES`) of each category's
            first contact.
        note: How the path was built or why it is incomplete.
        tracked: Whether the Cartesian tracking reached every pose (lifted paths).
        reconfigure: Largest joint change of the reconfiguration phase [rad].
    """

    a: str
    b: str
    kind: str
    samples: int
    max_step: float
    categories: dict[str, CategoryResult] | None
    first_phase: dict[str, str] = field(default_factory=dict)
    note: str = ""
    tracked: bool = True
    reconfigure: float = 0.0

    def in_contact(self, cats=CATEGORIES) -> bool:
        """Whether some category among ``cats`` is in contact somewhere on the path."""
        return bool(self.categories) and any(self.categories[c].in_contact for c in cats)


@dataclass(frozen=True, eq=False)
class CollisionReport:
    """Verification of one design: every configuration and every transition.

    Attributes:
        robot: Robot name.
        design: Named design values [m], [rad].
        p_s: Origin of Σ_S in Σ_0 [m].
        patient: Patient model name.
        lift: Lift height of the lifted paths [m], or None if they were not checked.
        settings: The :class:`~optdesign.collision.settings.CheckSettings` as a dict.
        bodies: ``(name, geometry source)`` of every robot body.
        excluded: ``(body_a, body_b, reason)`` of the pairs not checked for self-collision.
        configurations: One result per target.
        transitions: One result per checked path.
        tightest: Smallest robot clearance (categories patient, table, self) over every
            configuration and path sample: ``where``, ``category``, ``clearance``, ``bodies``,
            ``q``.
        elapsed: Wall time of the verification [s].
        samples: Configurations checked in total (configurations + path samples).
        exact_calls: FCL distance calls made.
    """

    robot: str
    design: dict
    p_s: np.ndarray
    patient: str
    lift: float | None
    settings: dict
    bodies: list
    excluded: list
    configurations: tuple[ConfigResult, ...]
    transitions: tuple[PathResult, ...]
    tightest: dict
    elapsed: float
    samples: int
    exact_calls: int

    @property
    def collision_free(self) -> bool:
        """No contact in any category, in any configuration or transition."""
        return not any(r.in_contact() for r in (*self.configurations, *self.transitions))

    @property
    def robot_collision_free(self) -> bool:
        """No contact of the robot (links, bracket, whole probe vs table, self, patient)."""
        items = (*self.configurations, *self.transitions)
        return not any(r.in_contact(ARM_CATEGORIES) for r in items)

    def min_clearance(self, category: str, kind: str | None = None) -> float:
        """Smallest clearance of a category [m].

        Over the configurations (``kind=None``) or the transitions of a kind (``"joint"``,
        ``"lifted"``).
        """
        items = self.configurations if kind is None else [
            t for t in self.transitions if t.kind == kind]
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
            "bodies": [{"name": n, "geometry": s} for n, s in self.bodies],
            "excluded_pairs": [{"a": a, "b": b, "reason": r} for a, b, r in self.excluded],
            "min_clearance": {
                "configurations": {c: _num(self.min_clearance(c)) for c in CATEGORIES},
                "joint_paths": {c: _num(self.min_clearance(c, "joint")) for c in CATEGORIES},
                "lifted_paths": {c: _num(self.min_clearance(c, "lifted")) for c in CATEGORIES},
            },
            "configurations": [_config_dict(r) for r in self.configurations],
            "transitions": [_path_dict(t) for t in self.transitions],
            "tightest": {**self.tightest, "q": _list(self.tightest.get("q"))},
            "elapsed_s": self.elapsed,
            "samples": self.samples,
            "exact_calls": self.exact_calls,
        }


def _num(x: float):
    return None if x is None or not math.isfinite(x) else float(x)


def _list(q):
    return None if q is None else [float(v) for v in q]


def _contact_dict(c: Contact | None):
    if c is None:
        return None
    return {"sample": c.sample, "clearance": _num(c.clearance), "bodies": [c.body_a, c.body_b]}


def _cats_dict(cats, samples: int = 1, phases=None):
    if cats is None:
        return None
    out = {}
    for c, r in cats.items():
        first = _contact_dict(r.first_contact)
        if first is not None and samples > 1:
            first["fraction"] = r.first_contact.sample / (samples - 1)
            if phases:
                first["phase"] = phases.get(c)
        out[c] = {"clearance": _num(r.clearance), "closest": _contact_dict(r.closest),
                  "first_contact": first}
    return out


def _config_dict(r: ConfigResult) -> dict:
    return {"name": r.name, "q": _list(r.q), "probe_tilt": _num(r.probe_tilt),
            "categories": _cats_dict(r.categories)}


def _path_dict(t: PathResult) -> dict:
    return {"a": t.a, "b": t.b, "kind": t.kind, "samples": t.samples,
            "max_step": t.max_step, "tracked": t.tracked, "reconfigure": t.reconfigure,
            "note": t.note, "categories": _cats_dict(t.categories, t.samples, t.first_phase)}


# --------------------------------------------------------------------------- markdown
def _mm(x: float) -> str:
    if not math.isfinite(x):
        return "–"
    return f"{x * 1e3:.1f}"


def _cell(r: CategoryResult | None) -> str:
    if r is None or r.closest is None:
        return "–"
    txt = _mm(r.clearance)
    if r.in_contact:
        txt = f"**{txt} contact** ({r.first_contact.body_a}/{r.first_contact.body_b})"
    return txt


def _first(t: PathResult, cat: str) -> str:
    r = t.categories[cat]
    f = r.first_contact
    frac = f.sample / max(t.samples - 1, 1)
    phase = t.first_phase.get(cat, "")
    return (f"{cat}: sample {f.sample}/{t.samples - 1} ({frac:.0%}{', ' + phase if phase else ''})"
            f" {f.body_a}/{f.body_b}")


def robot_markdown(rep: CollisionReport, max_rows: int = 40) -> str:
    """Markdown section of one robot's verification."""
    lines = [f"## {rep.robot}", ""]
    if rep.collision_free:
        verdict = "**collision-free** (every configuration and every transition)"
    elif rep.robot_collision_free:
        verdict = ("**robot collision-free**; the probe body (outside its contact zone) "
                   "meets the chest")
    else:
        verdict = "**not collision-free**"
    d = ", ".join(f"{k} = {v:.4g}" for k, v in rep.design.items())
    lines += [
        f"Verdict: {verdict}.", "",
        f"Design: {d}; p_s = ({', '.join(f'{v:.4f}' for v in rep.p_s)}) m; patient "
        f"`{rep.patient}`; lift h = {_mm(rep.lift) if rep.lift is not None else '–'} mm; "
        f"{rep.samples} configurations checked in {rep.elapsed:.2f} s "
        f"({rep.exact_calls} FCL distance calls).", "",
        "Minimum clearance [mm] (≤ 0: contact):", "",
        "| | " + " | ".join(CATEGORY_TITLES[c] for c in CATEGORIES) + " |",
        "|---|" + "---|" * len(CATEGORIES),
    ]
    for label, kind in (("configurations", None), ("joint paths", "joint"),
                        ("lifted paths", "lifted")):
        lines.append(f"| {label} | " + " | ".join(_mm(rep.min_clearance(c, kind))
                                                  for c in CATEGORIES) + " |")
    t = rep.tightest
    if t:
        lines += ["", f"Tightest robot pose: {t['where']} — {CATEGORY_TITLES[t['category']]} "
                      f"{_mm(t['clearance'])} mm between {t['bodies'][0]} and {t['bodies'][1]}."]
    lines += ["", "### Configurations", "",
              "| point | " + " | ".join(CATEGORY_TITLES[c] for c in CATEGORIES)
              + " | probe tilt [deg] |",
              "|---|" + "---|" * (len(CATEGORIES) + 1)]
    for r in rep.configurations:
        if r.categories is None:
            lines.append(f"| {r.name} | no configuration |" + " |" * len(CATEGORIES))
            continue
        tilt = f"{math.degrees(r.probe_tilt):.1f}" if r.probe_tilt is not None else "–"
        lines.append(f"| {r.name} | " + " | ".join(_cell(r.categories[c]) for c in CATEGORIES)
                     + f" | {tilt} |")
    lines += ["", "### Transitions", ""]
    for kind in ("joint", "lifted"):
        paths = [p for p in rep.transitions if p.kind == kind]
        if not paths:
            continue
        built = [p for p in paths if p.categories is not None]
        hit = {c: sum(p.categories[c].in_contact for p in built) for c in CATEGORIES}
        lines.append(f"{kind} paths: {len(paths)} ({len(built)} built, "
                     f"{sum(p.samples for p in built)} samples, largest joint step "
                     f"{math.degrees(max((p.max_step for p in built), default=0)):.3f} deg); "
                     "paths with contact: "
                     + ", ".join(f"{CATEGORY_TITLES[c]} {hit[c]}" for c in CATEGORIES) + ".")
        if kind == "lifted":
            untracked = [p for p in paths if not p.tracked]
            if untracked:
                lines.append(f"Lifted paths not fully tracked: {len(untracked)} "
                             f"(e.g. {untracked[0].a}→{untracked[0].b}: {untracked[0].note}).")
        lines.append("")
        bad = [p for p in built if p.in_contact(ARM_CATEGORIES)]
        if bad:
            lines += [f"Robot contacts on {kind} paths (first contact per category):", "",
                      "| path | first contact | min clearance [mm] |", "|---|---|---|"]
            for p in bad[:max_rows]:
                first = "; ".join(_first(p, c) for c in ARM_CATEGORIES
                                  if p.categories[c].in_contact)
                clear = min(p.categories[c].clearance for c in ARM_CATEGORIES)
                lines.append(f"| {p.a}→{p.b} | {first} | {_mm(clear)} |")
            if len(bad) > max_rows:
                lines.append(f"| … {len(bad) - max_rows} more in collisions.json | | |")
            lines.append("")
    lines += ["### Model", "", "Bodies (in chain order; consecutive bodies are adjacent):", ""]
    lines += [f"- {n}: {s}" for n, s in rep.bodies]
    lines += ["", "Pairs not checked for self-collision:", ""]
    lines += [f"- {a} – {b}: {r}" for a, b, r in rep.excluded]
    return "\n".join(lines) + "\n"


def phase_names(phase: np.ndarray, cats: dict[str, CategoryResult]) -> dict[str, str]:
    """Phase name of each category's first contact on a path."""
    return {c: PHASES[int(phase[r.first_contact.sample])] for c, r in cats.items()
            if r.first_contact is not None and len(phase)}
