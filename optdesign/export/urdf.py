"""URDF of a chain under a design: the kinematics the study optimised, with meshes.

The joints are our DH chain (``robots/*.toml``) exactly: joint ``k`` sits at the placement
``P_k`` (:mod:`optdesign.robots.geometry`) in the frame of link ``k`` and turns (or slides)
about its local z axis, so that ``T_0C(q) = P_0 J(q_0) … P_{n-1} J(q_{n-1}) P_tip`` is what
Pinocchio computes from the file. The end-effector of the design follows as fixed joints:
``flange`` (the terminal DH frame), ``G`` (``T_p`` of paper 001, eq. 2) and ``probe_tip``
at C (``Tz(‖GC‖)``), with the probe frame's axes.

Meshes and inertias come from the example-robot-data URDF of the arm, attached to our link
frames through the transforms ``X_k`` of :mod:`optdesign.collision.urdf_links` (the UR5's
rounded DH rows differ from that URDF by < 1 mm, so its meshes sit within that of our
joints). The collision STL files serve as visuals too. The bracket (flange origin → G) and
the probe (G → C) are cylinders of the collision check's radii with mass estimates stated
in the file: see :data:`PROBE_MASS` and :data:`BRACKET_LINEAR_DENSITY`.
"""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from optdesign.collision.meshes import segment_frame
from optdesign.collision.settings import CheckSettings
from optdesign.collision.urdf_links import link_meshes, link_offsets, urdf_chain
from optdesign.reference_models import urdf_path
from optdesign.robots.geometry import chain_geometry, probe_transform

#: Mass of the probe body [kg]: cardiac phased-array transducers weigh about 0.15–0.25 kg
#: without cable (the class of e.g. GE M5S-D, Philips S5-1 datasheets); mid value taken.
PROBE_MASS = 0.20

#: Mass per length of the bracket [kg/m]: an aluminium (2700 kg/m³) tube of the collision
#: check's 20 mm radius with 3 mm wall — an estimate, not a drawing.
BRACKET_LINEAR_DENSITY = 2700.0 * math.pi * (0.02**2 - 0.017**2)

#: Joint velocity limit written into the URDF [rad/s, m/s]: the study does not use one; the
#: UR5's and the Panda's datasheets give 3.14 rad/s and 2.17–2.61 rad/s, the axis 1 m/s.
VELOCITY_LIMIT = {"revolute": 2.0, "prismatic": 1.0}


def _origin(parent: ET.Element, T: np.ndarray) -> ET.Element:
    rpy = pin.rpy.matrixToRpy(np.asarray(T[:3, :3], dtype=float))
    return ET.SubElement(parent, "origin", xyz=" ".join(f"{v:.17g}" for v in T[:3, 3]),
                         rpy=" ".join(f"{v:.17g}" for v in rpy))


def _cylinder_inertial(link: ET.Element, T: np.ndarray, mass: float, radius: float,
                       length: float) -> None:
    """Solid-cylinder inertia about its centre, z along its axis, at pose T in the link."""
    inertial = ET.SubElement(link, "inertial")
    _origin(inertial, T)
    ET.SubElement(inertial, "mass", value=f"{mass:.6g}")
    i_xy = mass * (3 * radius**2 + length**2) / 12.0
    i_z = mass * radius**2 / 2.0
    ET.SubElement(inertial, "inertia", ixx=f"{i_xy:.6g}", iyy=f"{i_xy:.6g}", izz=f"{i_z:.6g}",
                  ixy="0", ixz="0", iyz="0")


def _cylinder(link: ET.Element, T: np.ndarray, radius: float, length: float) -> None:
    for tag in ("visual", "collision"):
        el = ET.SubElement(link, tag)
        _origin(el, T)
        g = ET.SubElement(ET.SubElement(el, "geometry"), "cylinder")
        g.set("radius", f"{radius:.6g}")
        g.set("length", f"{length:.17g}")


def _reference_inertials(robot) -> dict[str, ET.Element]:
    """``URDF link -> its <inertial>`` in the example-robot-data URDF of the chain."""
    chain = urdf_chain(robot)
    if chain is None:
        return {}
    root = ET.parse(urdf_path(chain.urdf)).getroot()
    return {link.get("name"): link.find("inertial") for link in root.iter("link")
            if link.find("inertial") is not None}


def _inertial_pose(el: ET.Element) -> np.ndarray:
    o = el.find("origin")
    T = np.eye(4)
    if o is not None:
        T[:3, :3] = pin.rpy.rpyToMatrix(*[float(v) for v in o.get("rpy", "0 0 0").split()])
        T[:3, 3] = [float(v) for v in o.get("xyz", "0 0 0").split()]
    return T


def _carriage(root: ET.Element, spec) -> None:
    """The moving mass of a prismatic first joint (``[dynamics] carriage_mass``), if stated.

    A fixed child ``carriage`` of ``link_1`` at its origin, a solid box of ``carriage_size``
    (the robot's base sits on it); the mass is the data file's estimate.
    """
    dyn = spec.extra.get("dynamics", {})
    if "carriage_mass" not in dyn:
        return
    if spec.joints[0].type != "prismatic":
        raise ValueError(f"{spec.path}: carriage_mass needs a prismatic first joint")
    mass = float(dyn["carriage_mass"])
    sx, sy, sz = dyn.get("carriage_size", (0.3, 0.3, 0.05))
    link = ET.SubElement(root, "link", name="carriage")
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{mass:.17g}")
    ET.SubElement(inertial, "inertia", ixx=f"{mass * (sy**2 + sz**2) / 12:.17g}",
                  iyy=f"{mass * (sx**2 + sz**2) / 12:.17g}",
                  izz=f"{mass * (sx**2 + sy**2) / 12:.17g}", ixy="0", ixz="0", iyz="0")
    joint = ET.SubElement(root, "joint", name="carriage_joint", type="fixed")
    ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(joint, "parent", link="link_1")
    ET.SubElement(joint, "child", link="carriage")


def robot_urdf(robot, mesh_dir: str | Path | None = None, mesh_prefix: str = "meshes/",
               settings: CheckSettings | None = None) -> str:
    """The URDF text of ``robot`` (a :class:`~optdesign.robots.chain.Robot` with its design).

    Args:
        robot: The chain under its design.
        mesh_dir: Where to copy the mesh files (None: not copied; the file names the meshes
            ``mesh_prefix`` + file name all the same).
        mesh_prefix: Path of the meshes relative to the URDF file.
        settings: Radii of the bracket and probe cylinders (the collision check's).

    Returns:
        The URDF document (links ``link_0`` … ``link_n``, ``flange``, ``G``, ``probe_tip``;
        joints named as in ``robots/<name>.toml``).
    """
    settings = settings or CheckSettings()
    spec, g = robot.spec, chain_geometry(robot.spec, robot.design)
    root = ET.Element("robot", name=f"{robot.name}_design")
    root.append(ET.Comment(
        f" optdesign export of '{robot.name}' with design "
        + ", ".join(f"{k}={v:.6g}" for k, v in robot.design.items())
        + ". Joints: the DH rows of robots/" + spec.path.name + " (the study's kinematics)."
        + " Link meshes and inertias: example-robot-data, attached through the URDF-to-DH"
        + " transforms of optdesign.collision.urdf_links. Bracket and probe: cylinders;"
        + f" probe mass {PROBE_MASS} kg (cardiac phased-array probes: 0.15-0.25 kg),"
        + f" bracket {BRACKET_LINEAR_DENSITY:.3f} kg/m (aluminium tube estimate)."
        + " Velocity limits are placeholders (the study uses none). "))
    links = [ET.SubElement(root, "link", name=f"link_{k}") for k in range(robot.nq + 1)]
    if mesh_dir is not None:
        Path(mesh_dir).mkdir(parents=True, exist_ok=True)
    inertials = _reference_inertials(robot)
    chain = urdf_chain(robot)
    offsets = dict(zip(chain.links, link_offsets(robot, chain), strict=True)) if chain else {}
    for lm in link_meshes(robot):
        link = links[lm.frame]
        if lm.link in inertials:
            ref = inertials[lm.link]
            inertial = ET.SubElement(link, "inertial")
            _origin(inertial, offsets[lm.link] @ _inertial_pose(ref))
            inertial.append(ref.find("mass"))
            inertial.append(ref.find("inertia"))
        for tag in ("visual", "collision"):
            el = ET.SubElement(link, tag)
            _origin(el, lm.offset)
            ET.SubElement(ET.SubElement(el, "geometry"), "mesh",
                          filename=f"{mesh_prefix}{lm.mesh.name}")
        if mesh_dir is not None:
            shutil.copyfile(lm.mesh, Path(mesh_dir) / lm.mesh.name)
    for k, j in enumerate(spec.joints):
        joint = ET.SubElement(root, "joint", name=j.name, type=j.type)
        _origin(joint, g.placements[k])
        ET.SubElement(joint, "parent", link=f"link_{k}")
        ET.SubElement(joint, "child", link=f"link_{k + 1}")
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(joint, "limit", lower=f"{j.lower:.17g}", upper=f"{j.upper:.17g}",
                      effort=f"{j.effort:.6g}", velocity=f"{VELOCITY_LIMIT[j.type]:g}")
    _carriage(root, spec)
    # end-effector: flange (Σ_n), G (T_p, eq. 2) with the bracket, probe_tip (C) with the probe
    T_p = probe_transform(spec, robot.design)
    gc = spec.tool.contact_offset
    T_gc = np.eye(4)
    T_gc[2, 3] = gc
    for name, parent, T in (("flange", f"link_{robot.nq}", g.flange), ("G", "flange", T_p),
                            ("probe_tip", "G", T_gc)):
        link = ET.SubElement(root, "link", name=name)
        joint = ET.SubElement(root, "joint", name=f"{name}_joint", type="fixed")
        _origin(joint, T)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=name)
        if name == "flange":  # the bracket: flange origin → G
            length = float(np.linalg.norm(T_p[:3, 3]))
            if length > 0:
                C = segment_frame(np.zeros(3), T_p[:3, 3])
                _cylinder(link, C, settings.bracket_radius, length)
                _cylinder_inertial(link, C, BRACKET_LINEAR_DENSITY * length,
                                   settings.bracket_radius, length)
        if name == "G":  # the probe: G → C along z_p
            C = np.eye(4)
            C[2, 3] = gc / 2
            _cylinder(link, C, settings.probe_radius, gc)
            _cylinder_inertial(link, C, PROBE_MASS, settings.probe_radius, gc)
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
