"""Settings of the collision verification (SI units, radians), with their defaults.

Every number here is a modelling choice that the papers do not fix; each one is a
parameter of :func:`optdesign.collision.verify_design` and of ``optdesign collide``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from optdesign.errors import InputError

LINK_SHAPES = ("convex", "mesh")

#: Lift height h of a transition: the probe backs off this far along −z_p before a move and
#: comes down as far after it [m].
DEFAULT_LIFT = 0.05


@dataclass(frozen=True)
class CheckSettings:
    """How the robot, the probe and the paths are modelled and sampled.

    Attributes:
        joint_step: Largest joint step between two checked samples of any path [rad]
            (≤ 1°, so that no link passes through an obstacle thinner than its own
            motion between two samples: about 1 cm at a 0.6 m reach).
        cart_step: Largest step of the probe point C between two poses of a Cartesian
            (lifted) path before it is tracked by IK [m].
        rot_step: Largest rotation step between two poses of a Cartesian path [rad].
        contact_length: Length of the probe's contact zone, measured from the face at C
            back along the probe axis, left out of the ``probe`` category [m]. Default 0:
            the whole probe body, so that category gives the probe's depth in the chest.
            The probe touching the skin is the task: the probe–chest pair is reported at
            the targets and on the lift/lower phases but not required clear there; on the
            move between the lifted configurations it must be clear (probe off the skin).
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
        workers: Processes sharing the path checks and the planning (forked; 1 = in this
            process) [-].
        plan_time: Wall-time cap of one OMPL planning query (RRT-Connect and
            simplification) [s]; reaching it gives the verdict ``timeout``. A safety net
            only: 120 s is far above what ``plan_checks`` motion checks take on a loaded
            2-core machine (~10 s), so that the deterministic cap acts and the verdicts do
            not depend on the machine's load.
        plan_checks: Motion checks allowed per planning query [-] (a deterministic cap:
            reaching it gives ``timeout`` too, the same on every machine). 4000: with 400,
            two queries between the buildable UR5+1's roadmap components stop short, which
            leaves 20 of its 210 transitions without a path; 4000 connect them, and a
            query still costs seconds.
        plan_budget: Wall time after which no further RRT-Connect query is started for a
            design [s]; the transitions left without a path are recorded as ``timeout``.
            A safety net too (600 s; the shipped designs plan in under 20 s).
        plan_seed: Seed of OMPL's random number generator; query k (k-th transition
            in the report's order) is seeded with ``plan_seed + k`` so that a result does
            not depend on the order or the worker that plans it.
        plan_box: Half-width of the planner's joint box around the two end configurations
            [rad] / [m], intersected with the joint limits (the UR5's ±2π ranges would
            otherwise make most samples irrelevant turns).
        wrap_full_turns: Transitions start and end at the target configurations with every
            revolute joint whose range spans a full turn (the UR5's ±2π) wrapped into
            [−π, π): the same poses (the link placements are identical), but joint paths
            between them never unwind a whole turn (the stored IK solutions are spread over
            ±2π; e.g. an elbow at −3.58 rad reaches −2.8 rad only by folding the forearm
            through the upper arm, its equivalent 2.70 rad by opening it). False: the
            stored joint values as given.
        plan_range: RRT-Connect's largest extension (Euclidean, joint space) [rad]: short
            enough to leave a lifted configuration whose probe is a few mm off the skin.
    """

    joint_step: float = math.radians(1.0)
    cart_step: float = 0.01
    rot_step: float = math.radians(2.0)
    contact_length: float = 0.0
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
    plan_time: float = 120.0
    plan_checks: int = 4000
    plan_budget: float = 600.0
    plan_seed: int = 1
    plan_box: float = math.pi
    plan_range: float = 0.5
    wrap_full_turns: bool = True

    def __post_init__(self):
        """Reject non-physical values with the offending field named."""
        positive = ("joint_step", "cart_step", "rot_step", "probe_radius", "bracket_radius",
                    "max_aspect", "ik_tol_pos", "ik_tol_rot", "ik_damping", "plan_time",
                    "plan_box", "plan_range", "plan_budget")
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
                          ("workers", 1), ("plan_checks", 1), ("plan_seed", 1)):
            v = getattr(self, name)
            if not isinstance(v, int) or v < low:
                raise InputError(f"collision setting {name} must be an integer >= {low}, got {v!r}")

    def to_dict(self) -> dict:
        """Plain dictionary of the settings (for the JSON summary)."""
        return asdict(self)
