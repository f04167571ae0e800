"""Chain definition read from a robot TOML file (``robots/*.toml``).

A chain is a list of Denavit–Hartenberg rows in one of two conventions (paper 001 Table 1):

* ``standard``: ``A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)``;
* ``modified`` (Craig): ``A_i = Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i) Tz(d_i)``, where row ``i``
  of the file carries the ``a_{i-1}, α_{i-1}`` that precede joint ``i``.

or a URDF (``convention = "urdf"`` with a ``[urdf]`` table naming the ``file``, ``base_link``
and ``flange_link``, and optionally an ``srdf`` whose ``<disable_collisions>`` pairs the
self-collision check leaves out; :mod:`optdesign.robots.urdf_chain`,
:mod:`optdesign.robots.urdf_files`), whose joints then carry their constant
transforms ``pre``/``post`` instead of DH numbers, and whose limits and efforts are the
URDF's. Either is followed by the probe transform ``T_p`` (paper 001, eq. 2) and the contact
offset ``‖GC‖`` along ``z_p``. Any of ``a``, ``d`` of a row and ``x, y, z, beta`` of the tool may be
the name of a design variable instead of a number (UR5+1: row 6's ``d`` is ``z_G``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from optdesign.config import Table, check_limits, load_toml, resolve_data_file
from optdesign.errors import ConfigError, InputError
from optdesign.robots import keys as declared
from optdesign.robots import urdf_files

CONVENTIONS = ("standard", "modified", "urdf")

#: The range of every number of a robot file (SI: m, kg, N or N m; ``*_deg``: degrees). A
#: link, a tool offset or a design default beyond 10 m, an effort beyond 10⁶, a joint range
#: beyond two turns is not a robot of this problem; the index's κ̃ and length scale are
#: bounded away from over- and underflow.
LIMITS = {"design.*": (-10.0, 10.0), "joints.a": (-10.0, 10.0), "joints.d": (-10.0, 10.0),
          "joints.*_deg": (-720.0, 720.0), "joints.limits": (-10.0, 10.0),
          "joints.effort": (1e-6, 1e6), "tool.*_deg": (-720.0, 720.0),
          "tool.contact_offset": (0.0, 1.0), "tool.*": (-10.0, 10.0),
          "index.length_scale": (1e-3, 10.0), "index.kappa_max": (1.0, 1e8),
          "dynamics.carriage_mass": (1e-6, 1e4), "dynamics.carriage_size": (1e-6, 10.0),
          "dynamics.axis_speed_limit": (1e-6, 100.0), "dynamics.armature": (0.0, 1e3)}

#: Prefix of a ``[urdf] file`` inside the installed example-robot-data package.
EXAMPLE_ROBOT_DATA = urdf_files.EXAMPLE_ROBOT_DATA
JOINT_TYPES = ("revolute", "prismatic")

#: A number, or the name of a design variable.
Param = float | str


@dataclass(frozen=True)
class JointRow:
    """One DH row: its joint and the constant geometry around it (SI units, radians).

    A URDF chain's rows have zero DH numbers and carry ``pre``/``post`` instead: the
    constant 4×4 transforms before and after the joint's motion, flattened row-major.
    """

    name: str
    type: str
    a: Param
    alpha: float
    d: Param
    theta: float
    lower: float
    upper: float
    effort: float
    pre: tuple[float, ...] | None = None
    post: tuple[float, ...] | None = None


@dataclass(frozen=True)
class UrdfSource:
    """Where a URDF chain comes from (the ``[urdf]`` table).

    Attributes:
        path: The URDF file.
        base_link: The link that is our base frame Σ_0.
        flange_link: The link the tool is mounted on.
        links: ``(link, frame)`` of the chain's links (our frame index carrying each).
        srdf: The SRDF file (``[urdf] srdf``), or None.
        disabled_collisions: The SRDF's ``<disable_collisions>`` pairs between the chain's
            links (empty without an SRDF).
    """

    path: Path
    base_link: str
    flange_link: str
    links: tuple[tuple[str, int], ...]
    srdf: Path | None = None
    disabled_collisions: tuple[urdf_files.DisabledPair, ...] = ()


@dataclass(frozen=True)
class ToolSpec:
    """Probe transform ``T_p`` (paper 001, eq. 2) and the contact offset ``‖GC‖`` [m]."""

    x: Param
    y: Param
    z: Param
    beta: Param
    contact_offset: float


@dataclass(frozen=True)
class ChainSpec:
    """A serial chain as read from its data file."""

    path: Path
    name: str
    title: str
    convention: str
    source: str
    joints: tuple[JointRow, ...]
    tool: ToolSpec
    design_defaults: Mapping[str, float]
    length_scale: float
    kappa_max: float
    approach_joint: int | None = None
    extra: Mapping[str, object] = field(default_factory=dict)
    urdf: UrdfSource | None = None

    @property
    def nq(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def design_names(self) -> tuple[str, ...]:
        """Names of the end-effector design variables, in file order."""
        return tuple(self.design_defaults)

    def resolve(self, value: Param, design: Mapping[str, float]) -> float:
        """Numeric value of a parameter under a design."""
        return float(design[value]) if isinstance(value, str) else float(value)

    def check_design(self, design: Mapping[str, float] | None) -> dict[str, float]:
        """Complete a (partial) design with the defaults; reject unknown names.

        Args:
            design: Named design values in [m] and [rad], or None for the defaults.

        Raises:
            InputError: An unknown design name or a non-finite value.
        """
        out = dict(self.design_defaults)
        for k, v in (design or {}).items():
            if k not in out:
                raise InputError(
                    f"robot '{self.name}' has no design variable '{k}'; "
                    f"valid: {list(self.design_names)}"
                )
            if not math.isfinite(float(v)):
                raise InputError(f"design variable '{k}' must be finite, got {v!r}")
            out[k] = float(v)
        return out


def _param(t: Table, key: str, design: Mapping[str, float], default=None) -> Param:
    v = t.raw(key, default) if default is not None else t.raw(key)
    if isinstance(v, str):
        if v not in design:
            raise t.error(key, f"a number or a design variable in {sorted(design)}", repr(v))
        return v
    return t.number(key, default) if default is not None else t.number(key)


def _angle(t: Table, key: str, design: Mapping[str, float], default: float | None = None):
    """An angle given as ``key`` [rad] (number or design name) or ``key_deg`` [deg]."""
    if t.has(f"{key}_deg"):
        if t.has(key):
            raise t.error(key, f"only one of '{key}' and '{key}_deg'", "both")
        return math.radians(t.number(f"{key}_deg"))
    if t.has(key):
        return _param(t, key, design)
    if default is None:
        raise t.error(f"{key}_deg", "an angle in degrees", "missing")
    return default


def _joint(t: Table, design: Mapping[str, float]) -> JointRow:
    t.unknown_keys(declared.JOINT.names)
    kind = t.string("type", choices=JOINT_TYPES)
    if kind == "revolute":
        lim = [math.radians(v) for v in t.vector("limits_deg", 2)]
        key = "limits_deg"
    else:
        lim = t.vector("limits", 2)
        key = "limits"
    if not lim[0] < lim[1]:
        raise t.error(key, "[lower, upper] with lower < upper", t.raw(key))
    alpha = math.radians(t.number("alpha_deg"))
    return JointRow(
        name=t.string("name"),
        type=kind,
        a=_param(t, "a", design),
        alpha=alpha,
        d=_param(t, "d", design),
        theta=math.radians(t.number("theta_deg", 0.0)),
        lower=lim[0],
        upper=lim[1],
        effort=t.number("effort", positive=True),
    )


def _approach_joint(t: Table, n: int) -> int | None:
    if not t.has("approach_joint"):
        return None
    j = t.integer("approach_joint", minimum=1)
    if j > n:
        raise t.error("approach_joint", f"a joint number in 1..{n}", j)
    return j


def read_chain_spec(name_or_path: str | Path) -> ChainSpec:
    """Read and validate a robot data file.

    Args:
        name_or_path: A name in ``robots/`` (``ur5``, ``ur5p1``, ``panda``, ``panda_axis``,
            ``pa10``) or a path to a TOML file.

    Raises:
        ConfigError: Naming the file, the key, what was expected and what was found.
    """
    path = resolve_data_file(name_or_path, "robots")
    root = Table(load_toml(path), path)
    check_limits(path, root.data, LIMITS)
    root.unknown_keys(declared.TOP.names)
    dtab = root.table("design", {})
    design = {k: dtab.number(k) for k in dtab.data}
    convention = root.string("convention", choices=CONVENTIONS)
    urdf = None
    if convention == "urdf":
        joints, urdf = _urdf_joints(root, path)
    else:
        if root.has("urdf"):
            raise root.error("urdf", "a [urdf] table only with convention = \"urdf\"",
                             "a [urdf] table")
        joints = tuple(_joint(t, design) for t in root.tables("joints"))
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise ConfigError(path, "joints.name", "unique joint names", names)
    tt = root.table("tool")
    tt.unknown_keys(declared.TOOL.names)
    tool = ToolSpec(
        x=_param(tt, "x", design),
        y=_param(tt, "y", design),
        z=_param(tt, "z", design),
        beta=_angle(tt, "beta", design),
        contact_offset=tt.number("contact_offset", 0.04),
    )
    if tool.contact_offset < 0:
        raise tt.error("contact_offset", "a non-negative length ‖GC‖ [m]", tool.contact_offset)
    it = root.table("index")
    it.unknown_keys(declared.INDEX.names)
    return ChainSpec(
        path=path,
        name=root.string("name"),
        title=root.string("title", ""),
        convention=convention,
        source=root.string("source", ""),
        joints=joints,
        tool=tool,
        design_defaults=design,
        length_scale=it.number("length_scale", positive=True),
        kappa_max=it.number("kappa_max", positive=True),
        approach_joint=_approach_joint(it, len(joints)),
        extra={"dynamics": _dynamics(root)} if root.has("dynamics") else {},
        urdf=urdf,
    )


def _dynamics(root: Table) -> dict[str, object]:
    """The ``[dynamics]`` table: the moving mass of a prismatic axis and its speed limit.

    Keys (all optional): ``carriage_mass`` [kg], ``carriage_size`` (3 lengths of the box it
    is modelled as [m]), ``axis_speed_limit`` [m/s], ``armature`` (reflected motor inertia
    per joint [kg m²] or [kg]).
    """
    t = root.table("dynamics")
    t.unknown_keys(declared.DYNAMICS.names)
    if t.has("armature"):
        arm = t.vector("armature", len(root.tables("joints")) if root.has("joints") else None)
        if min(arm) < 0:
            raise t.error("armature", "non-negative numbers", arm)
        out_arm = tuple(arm)
    else:
        out_arm = None
    out: dict[str, object] = {}
    for key in ("carriage_mass", "axis_speed_limit"):
        if t.has(key):
            out[key] = t.number(key, positive=True)
    if t.has("carriage_size"):
        size = t.vector("carriage_size", 3)
        if min(size) <= 0:
            raise t.error("carriage_size", "three positive lengths [m]", size)
        out["carriage_size"] = tuple(size)
    if out_arm is not None:
        out["armature"] = out_arm
    return out


def _urdf_joints(root: Table, path: Path) -> tuple[tuple[JointRow, ...], UrdfSource]:
    """The joints of a ``convention = "urdf"`` robot file (:mod:`.urdf_chain`)."""
    from optdesign.robots.urdf_chain import read_urdf_chain

    if root.has("joints"):
        raise root.error("joints", "no [[joints]] rows with convention = \"urdf\" (the URDF "
                         "gives them)", "[[joints]] rows")
    t = root.table("urdf")
    t.unknown_keys(declared.URDF.names)
    urdf = urdf_files.reference_file(t.string("file"), path, t.key("file"), "URDF")
    chain = read_urdf_chain(urdf, t.string("base_link"), t.string("flange_link"))
    urdf_files.check_collision_meshes(urdf, [lk for lk, _ in chain.links])
    srdf, disabled = None, ()
    if t.has("srdf"):
        srdf = urdf_files.reference_file(t.string("srdf"), path, t.key("srdf"), "SRDF")
        disabled = urdf_files.read_srdf(srdf, {lk for lk, _ in chain.links})
    rows = tuple(JointRow(name=j.name, type=j.type, a=0.0, alpha=0.0, d=0.0, theta=0.0,
                          lower=j.lower, upper=j.upper, effort=j.effort,
                          pre=tuple(float(v) for v in j.pre.ravel()),
                          post=tuple(float(v) for v in j.post.ravel()))
                 for j in chain.joints)
    return rows, UrdfSource(chain.path, chain.base, chain.flange, chain.links, srdf, disabled)
