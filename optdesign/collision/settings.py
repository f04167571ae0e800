"""Settings of the collision verification (SI units, radians), with their defaults.

Every number here is a modelling choice that the papers do not fix; each one is a
parameter of :func:`optdesign.collision.verify_design` and of ``optdesign collide``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from optdesign.errors import InputError

LINK_SHAPES = ("convex", "mesh")


@dataclass(frozen=True)
class CheckSettings:
    """How the robot, the probe and the paths are modelled and sampled.

    Attributes:
        joint_step: Largest joint step between two checked samples of any path [rad]
            (the issue asks for ≤ 1°).
        cart_step: Largest step of the probe point C between two poses of a Cartesian
            (lifted) path before it is tracked by IK [m].
        rot_step: Largest rotation step between two poses of a Cartesian path [rad].
        contact_length: Length of the probe's contact zone, measured from the face at C
            back along the probe axis, that is not checked against the patient [m]. The
            probe touching the skin at C is the task, not a collision. A probe tilted by φ
            from the skin normal keeps its checked part off a flat skin only while
            ``tan φ < contact_length / probe_radius``.
        probe_radius: Radius of the probe body, a cylinder from G to C [m].
        bracket_radius: Radius of the bracket, a cylinder from the flange origin to G [m].
        link_shapes: ``"convex"`` (default): each link mesh is cut into slabs along its long
            axis and every slab replaced by its convex hull (``fcl.Convex``); the union
            contains the mesh, and where two covers touch the contact is decided on the BVH
            meshes (so contacts are the meshes', clearances never larger than theirs).
            ``"mesh"``: the BVH meshes only (exact surfaces, about 30× slower distances).
            The Panda's collision meshes are convex already, so its covers are exact.
        max_aspect: Largest length/width ratio of a slab in the ``convex`` mode [-].
        chest_sections: Number of facets around the elliptic chest polyhedron [-].
        structural_samples: Random configurations used to find body pairs that touch in
            every configuration (structural contact, excluded like adjacent pairs) [-].
        ik_tol_pos: Position tolerance of the path-tracking IK [m].
        ik_tol_rot: Orientation tolerance of the path-tracking IK [rad].
        ik_iterations: Damped least-squares iterations allowed per tracked pose [-].
        ik_damping: Damping λ of the tracking IK, ``dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`` [m].
        seed: Seed of the random configurations used for the structural-contact test.
        workers: Processes sharing the path checks (forked; 1 = in this process) [-].
    """

    joint_step: float = math.radians(1.0)
    cart_step: float = 0.01
    rot_step: float = math.radians(2.0)
    contact_length: float = 0.01
    probe_radius: float = 0.025
    bracket_radius: float = 0.02
    link_shapes: str = "convex"
    max_aspect: float = 0.75
    chest_sections: int = 128
    structural_samples: int = 64
    ik_tol_pos: float = 1e-4
    ik_tol_rot: float = 1e-3
    ik_iterations: int = 20
    ik_damping: float = 1e-2
    seed: int = 0
    workers: int = 2

    def __post_init__(self):
        """Reject non-physical values with the offending field named."""
        positive = ("joint_step", "cart_step", "rot_step", "probe_radius", "bracket_radius",
                    "max_aspect", "ik_tol_pos", "ik_tol_rot", "ik_damping")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"collision setting {name} must be a positive number, got {v!r}")
        if not (math.isfinite(self.contact_length) and self.contact_length >= 0):
            raise InputError(
                f"collision setting contact_length must be >= 0, got {self.contact_length!r}"
            )
        if self.link_shapes not in LINK_SHAPES:
            raise InputError(
                f"collision setting link_shapes must be one of {list(LINK_SHAPES)}, "
                f"got {self.link_shapes!r}"
            )
        for name, low in (("chest_sections", 8), ("structural_samples", 0), ("ik_iterations", 1),
                          ("workers", 1)):
            v = getattr(self, name)
            if not isinstance(v, int) or v < low:
                raise InputError(f"collision setting {name} must be an integer >= {low}, got {v!r}")

    def to_dict(self) -> dict:
        """Plain dictionary of the settings (for the JSON summary)."""
        return asdict(self)
