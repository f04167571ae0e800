"""The design viewer (issue 12): the patient, the table and the robot of a stored optimum.

A viser server shows, in the robot base frame Σ_0, the chest (the collision check's convex
polyhedron at p_s), the table, and the robot with its example-robot-data meshes, bracket and
probe, each mesh a child of its joint frame so that a configuration moves only the frames.
A dropdown chooses one of the stored target configurations; the readout gives its μ̃ and κ
from the record. Bound to 127.0.0.1 unless told otherwise (``optdesign view --host``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from optdesign.collision.meshes import segment_frame
from optdesign.collision.scene import build_scene
from optdesign.collision.settings import CheckSettings
from optdesign.collision.urdf_links import link_meshes
from optdesign.errors import InputError
from optdesign.patient import load_patient
from optdesign.results_format import read_design_record, read_json, record_path
from optdesign.robots import load_robot
from optdesign.robots.geometry import chain_geometry, probe_transform


def _wxyz(R: np.ndarray) -> tuple[float, ...]:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return (float(w), float(x), float(y), float(z))


class DesignViewer:
    """The scene of ``RESULTS_DIR/<robot>.json`` on a viser server (module docstring).

    Args:
        results_dir: A study's results folder.
        robot_name: The record's name.
        server: A ``viser.ViserServer``.
    """

    def __init__(self, results_dir: str | Path, robot_name: str, server):
        path = record_path(Path(results_dir), robot_name)
        if not path.exists():
            raise InputError(f"{path}: no record of robot {robot_name!r}")
        rec = read_design_record(path)
        self.robot = load_robot(rec.robot, rec.design)
        self.record = read_design_record(path, self.robot.nq)
        raw = read_json(path)
        self.mu = {p["name"]: p.get("mu") for p in raw["points"]}
        self.kappa = {p["name"]: p.get("kappa") for p in raw["points"]}
        self.targets = [n for n, q in zip(self.record.names, self.record.q, strict=True)
                        if np.isfinite(q).all()]
        if not self.targets:
            raise InputError(f"{path}: no target configuration to show")
        self.server = server
        self._build()
        self.dropdown = server.gui.add_dropdown("target", tuple(self.targets),
                                                initial_value=self.targets[0])
        self.readout = server.gui.add_markdown("")
        self.dropdown.on_update(lambda _: self.show(self.dropdown.value))
        self.show(self.targets[0])

    def _build(self) -> None:
        s, robot = self.server, self.robot
        scene = build_scene(load_patient(self.record.patient), self.record.p_s)
        s.scene.add_mesh_simple("/patient/chest", scene.chest.vertices.astype(np.float32),
                                scene.chest.faces.astype(np.uint32), color=(230, 190, 165),
                                opacity=0.6)
        s.scene.add_box("/patient/table", color=(130, 130, 140),
                        dimensions=tuple(2 * scene.table_half),
                        position=tuple(scene.table_centre))
        # camera: from the robot's side, looking at the middle between base and chest
        mid = 0.5 * (np.zeros(3) + scene.table_centre)
        s.initial_camera.look_at = tuple(mid)
        s.initial_camera.position = tuple(mid + np.array([0.9, -1.3, 0.9]))
        s.initial_camera.up = (0.0, 0.0, 1.0)
        self.frames = [s.scene.add_frame(f"/robot/frame_{k}", show_axes=False)
                       for k in range(robot.nq + 1)]
        for lm in link_meshes(robot):
            mesh = trimesh.load(lm.mesh, force="mesh")
            mesh.visual.face_colors = (90, 110, 140, 255)
            s.scene.add_mesh_trimesh(f"/robot/frame_{lm.frame}/{lm.link}", mesh,
                                     wxyz=_wxyz(lm.offset[:3, :3]),
                                     position=tuple(lm.offset[:3, 3]))
        T_p = probe_transform(robot.spec, robot.design)
        st = CheckSettings()
        self.flange = s.scene.add_frame("/robot/flange", show_axes=False)
        length = float(np.linalg.norm(T_p[:3, 3]))
        if length > 0:
            s.scene.add_cylinder("/robot/flange/bracket", radius=st.bracket_radius,
                                 height=length, color=(120, 160, 200),
                                 wxyz=_wxyz(segment_frame(np.zeros(3), T_p[:3, 3])[:3, :3]),
                                 position=tuple(0.5 * T_p[:3, 3]))
        gc = robot.spec.tool.contact_offset
        self.probe = s.scene.add_frame("/robot/probe_G", show_axes=False)
        s.scene.add_cylinder("/robot/probe_G/probe", radius=st.probe_radius, height=gc,
                             color=(240, 240, 240), position=(0.0, 0.0, gc / 2))
        self.tip = s.scene.add_frame("/robot/probe_tip", axes_length=0.05, axes_radius=0.002)
        self._T_p = T_p

    def frame_poses(self, q: np.ndarray) -> np.ndarray:
        """(nq + 3, 4, 4): joint frames 0…nq, flange, G, C in Σ_0 at configuration q."""
        F = self.robot.joint_poses(q)
        g = chain_geometry(self.robot.spec, self.robot.design)
        flange = F[-1] @ g.flange
        G = flange @ self._T_p
        return np.concatenate([F, [flange, G, F[-1] @ g.tip]])

    def show(self, name: str) -> None:
        """Put the robot in the stored configuration of target ``name``."""
        if name not in self.targets:
            raise InputError(f"no stored configuration for target {name!r}; have {self.targets}")
        q = self.record.q[self.record.names.index(name)]
        poses = self.frame_poses(q)
        handles = self.frames + [self.flange, self.probe, self.tip]
        for h, T in zip(handles, poses, strict=True):
            h.wxyz, h.position = _wxyz(T[:3, :3]), tuple(T[:3, 3])
        mu, kappa = self.mu.get(name), self.kappa.get(name)
        self.readout.content = (f"**{name}** — μ̃ = {mu:.4g}, κ = {kappa:.1f}"
                                if mu is not None and kappa is not None else f"**{name}**")

    def select(self, name: str) -> None:
        """Choose target ``name`` as the dropdown would (sets it and shows it)."""
        if name not in self.targets:
            raise InputError(f"no stored configuration for target {name!r}; have {self.targets}")
        self.dropdown.value = name
        self.show(name)
