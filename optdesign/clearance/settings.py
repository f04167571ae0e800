"""The study's ``[clearance]`` table: a minimum-clearance requirement.

Absent table = no requirement, and every result of the study is what it was without the
option. Lengths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from optdesign.config import REPO_ROOT, Table
from optdesign.keyschema import Key, dataclass_keys, declare

#: What the clearance is required from.
OBSTACLES = ("chest", "table")


@dataclass(frozen=True)
class ClearanceSettings:
    """Minimum-clearance requirement and the settings of its proxy.

    Attributes:
        min_clearance: Required clearance of the arm (every link, the UR5+1 added joint) to
            each obstacle at every target configuration [m].
        bracket_clearance: Required clearance of the bracket (flange → G) [m]. The bracket
            ends at G, ‖GC‖ = 40 mm behind the probe face touching the skin, with the probe
            orientation fixed by the task, so it cannot be held as far as the arm.
        bracket_free_length: Length of the bracket before G left out of the chest/table
            proxy, like the probe it joins [m] (see :mod:`optdesign.clearance.spheres`);
            0 (default): the whole bracket, up to G, is covered.
        self_clearance: Required distance between the spheres of every checked pair of
            non-adjacent bodies, bracket and probe included [m]
            (:func:`optdesign.clearance.spheres.build_self_model` lists the pairs), or None
            for no self-collision term. Default 5 mm: the spheres contain the FCL model,
            which contains the example-robot-data collision meshes, so 0 would already
            mean "no contact of the meshes"; the 5 mm are for joint deflection under the
            probe force (~1 mm at the wrist for 12 N) and the few mm by which the
            collision meshes may miss the real casings.
        self_slab_thickness: Slice thickness of the (coarser) sphere cover used for the
            self-collision term [m]: the term has one sphere–sphere distance per pair of
            spheres, so its cover is coarser than the chest/table one.
        obstacles: Obstacles that count, drawn from :data:`OBSTACLES`.
        slab_thickness: Thickness of the slices of each convex link piece that the proxy
            encloses in one sphere [m] (smaller: tighter, more spheres).
        segment_spacing: Largest spacing of the spheres along cylinders [m].
        nlp_margin: The lifted NLP requires ``min_clearance + nlp_margin`` so that its
            solutions, re-verified by the nested evaluator, meet the strict requirement [m].
        nlp_max_wall_time: IPOPT wall-time cap of one lifted solve under the clearance
            constraints [s] (some starts crawl at ~1 s per iteration; a capped solve is a
            recorded failure, status ``Maximum_WallTime_Exceeded``).
        compare_with: Results folder of the unconstrained optimum (for ``clearance.md``),
            or None.
    """

    min_clearance: float
    bracket_clearance: float = 0.0
    bracket_free_length: float = 0.0
    obstacles: tuple[str, ...] = OBSTACLES
    slab_thickness: float = 0.02
    segment_spacing: float = 0.02
    self_clearance: float | None = 0.005
    self_slab_thickness: float = 0.05
    nlp_margin: float = 1e-6
    nlp_max_wall_time: float = 20.0
    compare_with: Path | None = None

    @property
    def chest(self) -> bool:
        """Whether the chest counts."""
        return "chest" in self.obstacles

    @property
    def table(self) -> bool:
        """Whether the table counts."""
        return "table" in self.obstacles


#: The declared keys of ``[clearance]`` (:mod:`optdesign.keyschema`): the dataclass's
#: fields and the switch of the self-collision term.
CLEARANCE_KEYS = declare("study", "clearance", (
    *dataclass_keys(ClearanceSettings, types={"self_clearance": "number",
                                              "compare_with": "string"}),
    Key("self_collision", "boolean", "Whether the self-collision term counts (false: "
        "self_clearance is ignored).", default=True)),
    "The minimum-clearance requirement (the sphere proxy of the nested and lifted methods).")


def _length(t: Table, key: str, default=None, *, positive: bool) -> float:
    v = t.raw(key, default)
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if not ok or (v <= 0 if positive else v < 0) or v > 1.0:
        expected = "a length in (0, 1] m" if positive else "a length in [0, 1] m"
        raise t.error(key, expected, repr(v))
    return float(v)


def parse_clearance(t: Table) -> ClearanceSettings:
    """Validate a ``[clearance]`` table.

    Raises:
        ConfigError: Naming the file, the key, what was expected and what was found.
    """
    t.unknown_keys(CLEARANCE_KEYS.names)
    if not t.has("min_clearance"):
        raise t.error("min_clearance", "a length in [0, 1] m", "missing")
    obstacles = t.raw("obstacles", list(OBSTACLES))
    if (not isinstance(obstacles, list) or not obstacles
            or any(o not in OBSTACLES for o in obstacles) or len(set(obstacles)) != len(obstacles)):
        raise t.error("obstacles", f"a non-empty list of distinct names from {list(OBSTACLES)}",
                      repr(obstacles))
    compare = t.raw("compare_with", None)
    if compare is not None:
        if not isinstance(compare, str) or not compare:
            raise t.error("compare_with", "a results folder path (string)", repr(compare))
        compare = Path(compare)
        if not compare.is_absolute():  # the current folder's results, else the repository's
            compare = (Path.cwd() / compare if (Path.cwd() / compare).exists()
                       else REPO_ROOT / compare)
    self_on = t.raw("self_collision", True)
    if not isinstance(self_on, bool):
        raise t.error("self_collision", "true or false", repr(self_on))
    return ClearanceSettings(
        min_clearance=_length(t, "min_clearance", positive=False),
        bracket_clearance=_length(t, "bracket_clearance", 0.0, positive=False),
        bracket_free_length=_length(t, "bracket_free_length", 0.0, positive=False),
        obstacles=tuple(o for o in OBSTACLES if o in obstacles),
        slab_thickness=_length(t, "slab_thickness", 0.02, positive=True),
        segment_spacing=_length(t, "segment_spacing", 0.02, positive=True),
        self_clearance=(_length(t, "self_clearance", 0.005, positive=False) if self_on
                        else None),
        self_slab_thickness=_length(t, "self_slab_thickness", 0.05, positive=True),
        nlp_margin=_length(t, "nlp_margin", 1e-6, positive=False),
        nlp_max_wall_time=t.number("nlp_max_wall_time", 20.0, positive=True),
        compare_with=compare,
    )
