"""Collision meshes of example-robot-data attached to our DH joint frames.

Our chains are built from DH tables (``robots/*.toml``), not from the URDFs, so a URDF
link's mesh is placed on the DH joint frame that moves it through a constant transform

    ``X_k = (T_0k^DH(q))⁻¹ · T_0,link^URDF(q)``

derived with Pinocchio from the URDF (``T_0,link^URDF`` expressed in the URDF frame that
coincides with our base: ``base`` for the UR5, ``panda_link0`` for the Panda). ``X_k`` must
not depend on q; :func:`offset_spread` measures how far it moves over random
configurations (tests/test_collision.py asserts < 1 mm for the UR5, whose DH lengths are the
paper's rounded values (paper 001 Table 1), and < 1e-9 for the Panda). Frame ``k`` is an index into
:meth:`Robot.joint_poses` (0 = base, ``k`` = after joint ``k − 1``).

Chains: ``ur5`` and ``ur5p1`` (its first six links are the UR5's: rows 1–5 are shared,
so the joint frames 0…6 coincide) use ``ur5_robot.urdf``; ``panda`` and ``panda_axis``
(the Panda translated along world Y by the axis, paper 000 §2.2) use ``panda.urdf``; the hand and
fingers are not used (the end-effector is ours). A chain read from a URDF
(``convention = "urdf"``, :mod:`optdesign.robots.urdf_chain`) maps onto its own file: its
base link is the reference, each link with a collision mesh rides on the frame of the moving
joint that carries it, and ``X_k`` is constant by construction (tested to 1e-9).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from optdesign.errors import ConfigError, OptdesignError
from optdesign.kinematics.numeric import rotation_angle
from optdesign.reference_models import urdf_path
from optdesign.robots.transforms import rigid_inverse
from optdesign.robots.urdf_files import mesh_file

_UR5 = ("ur_description/urdf/ur5_robot.urdf", "base",
        ("base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link",
         "wrist_2_link", "wrist_3_link"))
_PANDA = ("panda_description/urdf/panda.urdf", "panda_link0",
          tuple(f"panda_link{i}" for i in range(8)))


@dataclass(frozen=True)
class UrdfChain:
    """How a chain's configuration maps onto a reference URDF.

    Attributes:
        urdf: Path of the URDF inside example-robot-data.
        reference: URDF frame that coincides with our base frame Σ_0 (the axis carriage
            for ``panda_axis``, which is then moved by ``axis_joint``).
        links: URDF links with collision meshes, in chain order.
        frames: Our frame index of each link (into ``Robot.joint_poses``).
        arm: Slice of our q that is the URDF's q (remaining URDF joints are set to 0).
        axis_joint: Index of a prismatic joint translating the URDF base along world Y, or
            None.
        joint_names: Names of the URDF joints that our q drives, in order (a URDF chain;
            None: the first URDF joints in model order, ``arm``).
    """

    urdf: str
    reference: str
    links: tuple[str, ...]
    frames: tuple[int, ...]
    arm: slice
    axis_joint: int | None = None
    joint_names: tuple[str, ...] | None = None


URDF_CHAINS = {
    "ur5": UrdfChain(*_UR5, frames=tuple(range(7)), arm=slice(0, 6)),
    "ur5p1": UrdfChain(*_UR5, frames=tuple(range(7)), arm=slice(0, 6)),
    "panda": UrdfChain(*_PANDA, frames=tuple(range(8)), arm=slice(0, 7)),
    "panda_axis": UrdfChain(*_PANDA, frames=tuple(range(1, 9)), arm=slice(1, 8), axis_joint=0),
}


@dataclass(frozen=True)
class LinkMesh:
    """One URDF collision mesh placed on our DH frames.

    Attributes:
        link: URDF link name.
        mesh: Path of the STL file.
        frame: Our frame index (into ``Robot.joint_poses``).
        offset: (4, 4) pose of the mesh frame in our frame ``frame`` (X_k times the
            URDF collision origin).
    """

    link: str
    mesh: Path
    frame: int
    offset: np.ndarray


def urdf_chain(robot) -> UrdfChain | None:
    """The URDF mapping of a robot: :data:`URDF_CHAINS` by name, or its own URDF, or None."""
    chain = URDF_CHAINS.get(robot.name)
    src = getattr(robot.spec, "urdf", None)
    if chain is not None or src is None:
        return chain
    meshes = _collision_meshes(str(src.path))
    carried = [(link, frame) for link, frame in src.links if link in meshes]
    return UrdfChain(str(src.path), src.base_link, tuple(lk for lk, _ in carried),
                     tuple(f for _, f in carried), slice(0, robot.nq),
                     joint_names=tuple(j.name for j in robot.spec.joints))


@lru_cache(maxsize=None)
def _urdf_model(relative: str):
    path = Path(relative) if Path(relative).is_absolute() else urdf_path(relative)
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:  # Pinocchio's parser: one line, no traceback
        raise ConfigError(path, "<robot>", "a URDF Pinocchio reads",
                          str(exc).strip().splitlines()[-1] if str(exc).strip() else "an error"
                          ) from None
    return path, model


def _origin(el) -> np.ndarray:
    T = np.eye(4)
    if el is None:
        return T
    xyz = [float(v) for v in el.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
    T[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
    T[:3, 3] = xyz
    return T


@lru_cache(maxsize=None)
def _collision_meshes(relative: str) -> dict[str, tuple[Path, np.ndarray]]:
    """``link -> (mesh path, collision origin)`` of the first mesh collision of each link.

    Raises:
        ConfigError: A mesh that is not found (:func:`optdesign.robots.urdf_files.mesh_file`).
    """
    path, _ = _urdf_model(relative)
    root = ET.parse(path).getroot()
    out = {}
    for link in root.iter("link"):
        for col in link.findall("collision"):
            mesh = col.find("geometry/mesh")
            if mesh is None:
                continue
            file = mesh_file(path, link.get("name"), mesh.get("filename", ""))
            out[link.get("name")] = (file, _origin(col.find("origin")))
            break
    return out


def reference_link_poses(chain: UrdfChain, q: np.ndarray) -> np.ndarray:
    """Poses of the chain's URDF links in our base frame Σ_0 at configuration q.

    Args:
        chain: The URDF mapping.
        q: Our configuration [rad] / [m], shape (nq,).

    Returns:
        (len(chain.links), 4, 4) link poses.
    """
    _, model = _urdf_model(chain.urdf)
    data = model.createData()
    qq = pin.neutral(model)
    arm = np.asarray(q, dtype=float)[chain.arm]
    if chain.joint_names is not None:
        for name, v in zip(chain.joint_names, arm, strict=True):
            joint = model.joints[model.getJointId(name)]
            if joint.nq == 2:  # a continuous joint: Pinocchio stores (cos q, sin q)
                qq[joint.idx_q:joint.idx_q + 2] = np.cos(v), np.sin(v)
            else:
                qq[joint.idx_q] = v
    else:
        qq[: len(arm)] = arm
    pin.framesForwardKinematics(model, data, qq)
    ref = rigid_inverse(data.oMf[model.getFrameId(chain.reference)].homogeneous)
    if chain.axis_joint is not None:
        shift = np.eye(4)
        shift[1, 3] = q[chain.axis_joint]
        ref = shift @ ref
    return np.array([ref @ data.oMf[model.getFrameId(n)].homogeneous for n in chain.links])


def link_offsets(robot, chain: UrdfChain, q: np.ndarray | None = None) -> np.ndarray:
    """The transforms ``X_k`` (module docstring) of every link at one configuration.

    Args:
        robot: Our :class:`~optdesign.robots.chain.Robot`.
        chain: Its URDF mapping.
        q: Configuration used for the derivation (default: zeros) [rad] / [m].

    Returns:
        (len(chain.links), 4, 4).
    """
    q = np.zeros(robot.nq) if q is None else np.asarray(q, dtype=float)
    frames = robot.joint_poses(q)[list(chain.frames)]
    return rigid_inverse(frames) @ reference_link_poses(chain, q)


def offset_spread(robot, chain: UrdfChain, Q: np.ndarray) -> tuple[float, float]:
    """Largest change of ``X_k`` over configurations Q, relative to ``X_k`` at q = 0.

    Args:
        robot: Our robot.
        chain: Its URDF mapping.
        Q: (N, nq) configurations.

    Returns:
        ``(position [m], rotation angle [rad])`` maxima over links and configurations.
    """
    X0 = link_offsets(robot, chain)
    dp = dr = 0.0
    for q in Q:
        X = link_offsets(robot, chain, q)
        dp = max(dp, float(np.linalg.norm(X[:, :3, 3] - X0[:, :3, 3], axis=1).max()))
        R = np.einsum("kji,kjl->kil", X0[:, :3, :3], X[:, :3, :3])
        dr = max(dr, float(rotation_angle(R).max()))
    return dp, dr


def link_meshes(robot) -> list[LinkMesh]:
    """The URDF collision meshes of a chain, placed on our frames (empty for other chains).

    Args:
        robot: Our robot; its ``spec.name`` selects the URDF mapping (:data:`URDF_CHAINS`).
    """
    chain = urdf_chain(robot)
    if chain is None:
        return []
    meshes = _collision_meshes(chain.urdf)
    X = link_offsets(robot, chain)
    out = []
    for link, frame, Xk in zip(chain.links, chain.frames, X, strict=True):
        if link not in meshes:
            raise OptdesignError(f"{chain.urdf}: link {link!r} has no collision mesh")
        path, origin = meshes[link]
        out.append(LinkMesh(link, path, frame, Xk @ origin))
    return out
