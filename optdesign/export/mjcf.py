"""MJCF scene of a stored optimum: robot, patient, motors, target keyframes.

The robot is that of the URDF export, placed with the patient; torque-limited motors; a
keyframe per target configuration.

Built with MuJoCo's own URDF reader and ``mujoco.MjSpec`` from :func:`~.urdf.robot_urdf`
(one kinematic source: the study's DH rows), with ``fusestatic`` off so that the fixed
frames ``flange``, ``G`` and ``probe_tip`` stay bodies; a site ``probe_tip`` at C. The chest
(the convex polyhedron of :func:`optdesign.collision.scene.build_scene`) and the table box
are world geoms at the study's base placement p_s (Σ_0 is the world frame). Each joint has a
motor with ``ctrlrange = ±`` its torque limit (``robots/<name>.toml``); the keyframes are the
stored target configurations. This is the scene the control simulators start from.

MuJoCo reads binary STL meshes; every other mesh (Collada, OBJ, ASCII STL) is given to it as
a binary STL copy in the mesh folder (:mod:`.mesh_formats`), the URDF keeps the originals.
An input MuJoCo refuses is an :class:`~optdesign.errors.InputError` naming the robot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from optdesign.collision.scene import build_scene
from optdesign.collision.urdf_links import link_meshes
from optdesign.errors import InputError
from optdesign.export.mesh_formats import write_mujoco_mesh
from optdesign.export.urdf import robot_urdf

#: The MuJoCo compiler extension put into the URDF before MuJoCo reads it.
_COMPILER = ('<mujoco><compiler fusestatic="false" discardvisual="true" strippath="true" '
             'meshdir="{meshdir}" angle="radian"/></mujoco>')


def scene_mjcf(robot, patient, p_s: np.ndarray, keyframes: dict[str, np.ndarray],
               mesh_dir: str | Path, mesh_ref: str = "meshes") -> str:
    """The MJCF text of the scene (module docstring).

    Args:
        robot: The chain under its design.
        patient: The patient model.
        p_s: Origin of Σ_S in Σ_0 [m].
        keyframes: ``name -> (nq,)`` configurations.
        mesh_dir: Folder the mesh files are copied to.
        mesh_ref: How the MJCF names that folder, relative to the MJCF file.
    """
    import mujoco

    mesh_dir = Path(mesh_dir).resolve()
    urdf = robot_urdf(robot, mesh_dir=mesh_dir)
    for lm in link_meshes(robot):  # the meshes as MuJoCo reads them (module docstring)
        name = write_mujoco_mesh(lm.mesh, mesh_dir, lm.link)
        urdf = urdf.replace(f'filename="meshes/{lm.mesh.name}"', f'filename="meshes/{name}"')
    head = f'<robot name="{robot.name}_design">'
    urdf = urdf.replace(head, head + "\n  " + _COMPILER.format(meshdir=mesh_dir), 1)
    try:
        spec = mujoco.MjSpec.from_string(urdf)
    except ValueError as exc:
        raise InputError(f"MuJoCo cannot read the URDF of robot {robot.name!r}: "
                         f"{str(exc).strip()}") from None
    spec.modelname = f"{robot.name}_design_scene"
    site = spec.body("probe_tip").add_site()
    site.name = "probe_tip"
    scene = build_scene(patient, np.asarray(p_s, dtype=float))
    chest = spec.add_mesh()
    chest.name = "chest"
    chest.uservert = scene.chest.vertices.astype(float).ravel().tolist()
    world = spec.worldbody
    g = world.add_geom()
    g.name, g.type, g.meshname = "chest", mujoco.mjtGeom.mjGEOM_MESH, "chest"
    g.rgba = [0.9, 0.75, 0.65, 0.6]
    t = world.add_geom()
    t.name, t.type = "table", mujoco.mjtGeom.mjGEOM_BOX
    t.pos, t.size = scene.table_centre.tolist(), scene.table_half.tolist()
    t.rgba = [0.5, 0.5, 0.55, 1.0]
    armature = robot.spec.extra.get("dynamics", {}).get("armature")
    if armature is not None:  # reflected motor inertia ([dynamics] of robots/<name>.toml)
        for j, value in zip(robot.spec.joints, armature, strict=True):
            spec.joint(j.name).armature = float(value)
    for j in robot.spec.joints:
        a = spec.add_actuator()
        a.name, a.target, a.trntype = j.name, j.name, mujoco.mjtTrn.mjTRN_JOINT
        a.ctrllimited, a.ctrlrange = True, [-j.effort, j.effort]
    for name, q in keyframes.items():
        k = spec.add_key()
        k.name, k.qpos = name, [float(v) for v in q]
    try:
        model = spec.compile()
    except ValueError as exc:
        raise InputError(f"MuJoCo cannot compile the scene of robot {robot.name!r}: "
                         f"{str(exc).strip()}") from None
    xml = spec.to_xml().replace(f'meshdir="{mesh_dir}', f'meshdir="{mesh_ref}')
    return _full_precision(xml, model)


def _num(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.ravel(v))


def _full_precision(xml: str, model) -> str:
    """Kinematic and inertial numbers and keyframes rewritten from the compiled model.

    To 17 digits: MuJoCo's XML writer rounds to ~6 digits, 6e-6 m at the probe and ~1e-6
    relative in the mass matrix (the control simulators compare the plant's dynamics with a
    Pinocchio model of the same URDF).
    """
    import xml.etree.ElementTree as ET

    import mujoco

    root = ET.fromstring(xml)

    def ident(kind, name):
        return mujoco.mj_name2id(model, kind, name)

    for b in root.iter("body"):
        i = ident(mujoco.mjtObj.mjOBJ_BODY, b.get("name"))
        b.set("pos", _num(model.body_pos[i]))
        b.set("quat", _num(model.body_quat[i]))
        inertial = b.find("inertial")
        if inertial is not None:
            inertial.set("pos", _num(model.body_ipos[i]))
            inertial.set("quat", _num(model.body_iquat[i]))
            inertial.set("mass", _num(model.body_mass[i]))
            inertial.set("diaginertia", _num(model.body_inertia[i]))
    for s in root.iter("site"):
        i = ident(mujoco.mjtObj.mjOBJ_SITE, s.get("name"))
        s.set("pos", _num(model.site_pos[i]))
        s.set("quat", _num(model.site_quat[i]))
    for j in root.iter("joint"):
        i = ident(mujoco.mjtObj.mjOBJ_JOINT, j.get("name"))
        if j.get("range") is not None:
            j.set("range", _num(model.jnt_range[i]))
    for k in root.iter("key"):
        i = ident(mujoco.mjtObj.mjOBJ_KEY, k.get("name"))
        k.set("qpos", _num(model.key_qpos[i]))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"
