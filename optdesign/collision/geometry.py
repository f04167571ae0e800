"""Collision geometry of a robot: links, the end-effector bracket and the probe.

Bodies form a serial list (base … last link, bracket, probe); each body is one or more
:class:`Part` s rigidly attached to a frame of :meth:`Robot.joint_poses` (0 = base, ``k`` =
after joint ``k − 1``). Consecutive bodies are *adjacent* (joined by a joint or bolted) and
are not checked against each other.

* UR5, UR5+1 (first six links), Panda, Panda on axis: example-robot-data collision meshes
  (:mod:`.urdf_links`), as convex slab covers or BVH meshes (``CheckSettings.link_shapes``).
* Primitives where there is no mesh, sized as documented in the constants below:
  the UR5+1 added joint (a rod from joint 6 to the added joint along z_6, length
  ``d6 = z_G``, and a housing cylinder on the added axis; the rod's end and the bracket's
  start inside the housing are left to the housing, so that the non-adjacent pair
  wrist_3_link–bracket can be checked); the Panda-axis rail (fixed) and
  carriage; any other chain (PA10): cylinders along the DH segments (first along z_i by
  ``d``, then along x by ``a``) and a sphere at every joint.
* End-effector (every chain): a bracket cylinder (``bracket_radius``) from the flange origin
  to G = ``p_G`` of ``T_p`` (paper 001, eq. 2) and the probe cylinder (``probe_radius``)
  from G along z_p to C (length ‖GC‖), its face at C. Against the patient only the probe
  part more than ``contact_length`` behind the face is checked (category ``probe``); the full
  probe is checked against the table and the robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optdesign.collision import meshes as ms
from optdesign.collision.settings import CheckSettings
from optdesign.collision.urdf_links import link_meshes
from optdesign.robots.geometry import probe_transform
from optdesign.robots.transforms import trans

#: UR5+1 added joint (no drawing in paper 001): a UR5-wrist-sized actuator. Rod from the
#: joint-6 frame along z_6 to the added joint, radius [m]; housing on the added axis,
#: radius and length [m].
UR5P1_ROD_RADIUS = 0.038
UR5P1_HOUSING_RADIUS = 0.038
UR5P1_HOUSING_LENGTH = 0.08
#: Panda-on-axis rail (fixed; paper 000 gives no dimensions): extents (x, y, z) [m] and
#: centre in Σ_0 [m]; the stroke is ±0.45 m plus the carriage length.
RAIL_EXTENTS = (0.20, 1.20, 0.06)
RAIL_CENTRE = (0.0, 0.0, -0.07)
#: Carriage under the Panda base: extents (x, y, z) [m], its top at the Panda base plane.
CARRIAGE_EXTENTS = (0.30, 0.30, 0.04)
#: Link radii of chains without meshes [m], per joint; other chains get PRIMITIVE_RADIUS.
PRIMITIVE_RADII = {"pa10": (0.09, 0.07, 0.06, 0.06, 0.05, 0.04)}
PRIMITIVE_RADIUS = 0.05
#: Base disc of chains without meshes: radius and height above Σ_0 [m].
PRIMITIVE_BASE = (0.09, 0.08)

ROLES_ARM = frozenset({"patient", "table", "self"})
ROLES_PROBE_FULL = frozenset({"table", "self"})
ROLES_PROBE_CHECKED = frozenset({"probe"})


@dataclass(frozen=True, eq=False)
class Part:
    """A shape rigidly attached to a chain frame.

    Attributes:
        name: Part name (``"upper_arm_link[1]"``, ``"probe"``, …).
        body: Index of its body in :attr:`RobotGeometry.bodies`.
        frame: Frame index into ``Robot.joint_poses``.
        offset: (4, 4) pose of the shape frame in that frame.
        shape: The shape (:class:`~optdesign.collision.meshes.Shape`).
        roles: Checks the part takes part in: ``patient`` (arm vs chest), ``probe`` (probe
            minus its contact zone vs chest), ``table``, ``self``.
        surface: The body's whole mesh (a ``mesh`` shape, same frame and offset) when
            ``shape`` is a conservative convex cover of a non-convex mesh, else None. A
            contact of the cover is confirmed on it (see :mod:`.checks`).
    """

    name: str
    body: int
    frame: int
    offset: np.ndarray
    shape: ms.Shape
    roles: frozenset
    surface: ms.Shape | None = None


@dataclass(frozen=True)
class Body:
    """A rigid body of the robot.

    Attributes:
        name: Body name.
        frame: Frame index it is attached to.
        kind: ``link``, ``fixed`` (base, rail), ``bracket`` or ``probe``.
        source: Where its geometry comes from (mesh path or primitive description).
    """

    name: str
    frame: int
    kind: str
    source: str


@dataclass(frozen=True, eq=False)
class RobotGeometry:
    """The collision model of a robot under one design.

    Attributes:
        robot: The robot it was built for.
        bodies: Bodies in chain order (consecutive ones are adjacent).
        parts: Every part of every body.
        settings: Settings used to build it.
    """

    robot: object
    bodies: tuple[Body, ...]
    parts: tuple[Part, ...]
    settings: CheckSettings

    @property
    def adjacent_pairs(self) -> list[tuple[int, int]]:
        """Body index pairs excluded as adjacent (consecutive in the chain)."""
        return [(i, i + 1) for i in range(len(self.bodies) - 1)]

    def part_poses(self, frames: np.ndarray) -> np.ndarray:
        """World poses of every part from the chain frames.

        Args:
            frames: (..., nq+1, 4, 4) joint frames (``Robot.joint_poses`` layout).

        Returns:
            (..., n_parts, 4, 4).
        """
        idx = [p.frame for p in self.parts]
        off = np.array([p.offset for p in self.parts])
        return frames[..., idx, :, :] @ off


class _Builder:
    def __init__(self, settings: CheckSettings):
        self.s = settings
        self.bodies: list[Body] = []
        self.parts: list[Part] = []

    def body(self, name, frame, kind, source) -> int:
        self.bodies.append(Body(name, frame, kind, source))
        return len(self.bodies) - 1

    def part(self, body, name, offset, shape, roles=ROLES_ARM, surface=None) -> None:
        b = self.bodies[body]
        self.parts.append(Part(name, body, b.frame, np.asarray(offset, float), shape, roles,
                               surface))

    def cylinder(self, body, name, frame_offset, p0, p1, radius, roles=ROLES_ARM) -> None:
        length = float(np.linalg.norm(np.subtract(p1, p0)))
        if length < 1e-6:
            self.part(body, name, frame_offset @ trans(*p0), ms.sphere(radius), roles)
            return
        T = frame_offset @ ms.segment_frame(p0, p1)
        self.part(body, name, T, ms.cylinder(radius, length), roles)

    def mesh(self, body, name, offset, path) -> None:
        cover = ms.mesh_cover(str(path), self.s.max_aspect, name)
        if self.s.link_shapes == "mesh":
            self.part(body, name, offset, cover.surface)
            return
        surface = None if cover.convex else cover.surface
        for k, piece in enumerate(cover.pieces):
            self.part(body, f"{name}[{k}]", offset, piece, surface=surface)


def _primitive_links(b: _Builder, robot) -> None:
    """Bodies of a chain without meshes: DH segments as cylinders, spheres at joints."""
    g = robot.geometry
    radii = PRIMITIVE_RADII.get(robot.name, (PRIMITIVE_RADIUS,) * robot.nq)
    r0, h0 = PRIMITIVE_BASE
    base = b.body("base", 0, "fixed", f"primitive: cylinder r={r0} m, h={h0} m")
    b.cylinder(base, "base", np.eye(4), (0, 0, 0), (0, 0, h0), r0)
    for i, joint in enumerate(robot.spec.joints):
        r = radii[i] if i < len(radii) else PRIMITIVE_RADIUS
        nxt = g.placements[i + 1] if i + 1 < robot.nq else g.flange
        p = nxt[:3, 3]
        k = b.body(joint.name, i + 1, "link",
                   f"primitive: DH segments, cylinders r={r} m, joint sphere")
        b.part(k, f"{joint.name}:joint", np.eye(4), ms.sphere(r))
        corner = np.array([0.0, 0.0, p[2]])
        if abs(p[2]) > 1e-6:
            b.cylinder(k, f"{joint.name}:d", np.eye(4), (0, 0, 0), corner, r)
        if np.hypot(p[0], p[1]) > 1e-6:
            b.cylinder(k, f"{joint.name}:a", np.eye(4), corner, p, r)


def _mesh_links(b: _Builder, robot) -> None:
    """Bodies from the URDF meshes, plus the primitives of the UR5+1 and the linear axis."""
    lm = link_meshes(robot)
    if robot.name == "panda_axis":
        rail = b.body("rail", 0, "fixed", f"primitive: box {RAIL_EXTENTS} m")
        b.part(rail, "rail", trans(*RAIL_CENTRE), ms.box(RAIL_EXTENTS))
        car = b.body("carriage", 1, "link", f"primitive: box {CARRIAGE_EXTENTS} m")
        b.part(car, "carriage", lm[0].offset @ trans(z=-CARRIAGE_EXTENTS[2] / 2),
               ms.box(CARRIAGE_EXTENTS))
    for m in lm:
        kind = "fixed" if m.frame == 0 else "link"
        k = b.body(m.link, m.frame, kind, f"mesh: {m.mesh.name} ({b.s.link_shapes})")
        b.mesh(k, m.link, m.offset, m.mesh)
    if robot.name == "ur5p1":
        z_g = robot.geometry.placements[6][2, 3]
        wrist3 = len(b.bodies) - 1
        # the rod's last UR5P1_HOUSING_RADIUS lies inside the housing (adjacent to it), so
        # it is left out: otherwise wrist_3_link would touch the bracket, which starts at
        # the housing centre, in every configuration and the pair could not be checked
        rod_end = z_g - UR5P1_HOUSING_RADIUS if z_g > UR5P1_HOUSING_RADIUS + 1e-3 else z_g
        b.cylinder(wrist3, "added_joint_rod", np.eye(4), (0, 0, 0), (0, 0, rod_end),
                   UR5P1_ROD_RADIUS)
        k = b.body("added_joint", 7, "link",
                   f"primitive: housing cylinder r={UR5P1_HOUSING_RADIUS} m, "
                   f"l={UR5P1_HOUSING_LENGTH} m on the added axis")
        half = UR5P1_HOUSING_LENGTH / 2
        b.cylinder(k, "added_joint_housing", np.eye(4), (0, 0, -half), (0, 0, half),
                   UR5P1_HOUSING_RADIUS)


def _end_effector(b: _Builder, robot) -> None:
    """Bracket from the flange to G and the probe from G to C (module docstring)."""
    s, g, n = b.s, robot.geometry, robot.nq
    T_p = probe_transform(robot.spec, robot.design)
    p_g = T_p[:3, 3]
    gc = robot.spec.tool.contact_offset
    br = b.body("bracket", n, "bracket",
                f"primitive: cylinder r={s.bracket_radius} m, flange → G "
                f"({np.linalg.norm(p_g):.4f} m)")
    start = np.zeros(3)
    length = float(np.linalg.norm(p_g))
    if robot.name == "ur5p1" and length > UR5P1_HOUSING_RADIUS + 1e-3:
        # the bracket leaves the added joint's housing (centred on the flange origin, radius
        # UR5P1_HOUSING_RADIUS ≤ its half-length): the part inside it is the housing's
        start = p_g * (UR5P1_HOUSING_RADIUS / length)
    b.cylinder(br, "bracket", g.flange, start, p_g, s.bracket_radius)
    pr = b.body("probe", n, "probe",
                f"primitive: cylinder r={s.probe_radius} m, G → C ({gc:.4f} m), "
                f"contact zone {s.contact_length:.4f} m")
    G = g.flange @ T_p
    b.cylinder(pr, "probe", G, (0, 0, 0), (0, 0, gc), s.probe_radius, ROLES_PROBE_FULL)
    if gc - s.contact_length > 1e-4:
        b.cylinder(pr, "probe_checked", G, (0, 0, 0), (0, 0, gc - s.contact_length),
                   s.probe_radius, ROLES_PROBE_CHECKED)


def build_robot_geometry(robot, settings: CheckSettings | None = None) -> RobotGeometry:
    """Collision model of a robot under its design (module docstring).

    Args:
        robot: A :class:`~optdesign.robots.chain.Robot`.
        settings: Modelling settings (probe and bracket sizes, mesh mode).

    Returns:
        The :class:`RobotGeometry`.
    """
    settings = settings or CheckSettings()
    b = _Builder(settings)
    if link_meshes(robot):
        _mesh_links(b, robot)
    else:
        _primitive_links(b, robot)
    _end_effector(b, robot)
    return RobotGeometry(robot, tuple(b.bodies), tuple(b.parts), settings)
