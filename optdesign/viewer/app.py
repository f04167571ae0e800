"""The design viewer: the patient, the table and the robot of a stored optimum.

A viser server shows, in the robot base frame Σ_0, the chest (the collision check's convex
polyhedron at p_s), the table, and the robot with its example-robot-data meshes, bracket and
probe, each mesh a child of its joint frame so that a configuration moves only the frames.
A dropdown chooses one of the stored configurations — the 21 targets and the points of the
48-point grid (``G…``) that have one — and the readout gives its μ̃ and κ from the record. A
second dropdown and a button move the arm from the shown target to another along its
transition path (:mod:`optdesign.viewer.transitions`: lift, the verified straight or planned
move, lower). The μ̃ map is the 48 grid points on the chest coloured by log μ̃ (grey where the
design has no κ-feasible configuration). The robot's bodies in contact at the shown
configuration (robot–patient, robot–table, self; FCL on the same meshes as
``optdesign collide``; the probe's contact with the skin is the task's and is not marked) are
shown in red. Bound to 127.0.0.1 unless told otherwise (``optdesign view --host``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from optdesign.collision import CollisionChecker, build_robot_geometry
from optdesign.collision.meshes import segment_frame
from optdesign.collision.report import ARM_CATEGORIES
from optdesign.collision.scene import build_scene
from optdesign.collision.settings import CheckSettings
from optdesign.collision.urdf_links import link_meshes
from optdesign.errors import InputError
from optdesign.patient import load_patient
from optdesign.results_format import read_design_record, read_json, record_path
from optdesign.robots import load_robot
from optdesign.robots.geometry import chain_geometry, probe_transform
from optdesign.viewer.transitions import TransitionPaths, robot_collisions

#: Colours (RGB) of the robot's bodies, and of a body in contact.
BODY_COLOUR, CONTACT_COLOUR = (90, 110, 140), (220, 30, 30)

#: Seconds between displayed samples of a transition.
PLAY_DELAY = 0.01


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
        self.robot = load_robot(rec.chain, rec.design)
        self.record = read_design_record(path, self.robot.nq)
        raw = read_json(path)
        points = list(raw["points"]) + list(raw.get("grid48") or [])
        self.mu = {p["name"]: p.get("mu") for p in points}
        self.kappa = {p["name"]: p.get("kappa") for p in points}
        self.configurations = {
            p["name"]: np.asarray(p["q"], dtype=float) for p in points
            if p.get("q") is not None and np.isfinite(np.asarray(p["q"], dtype=float)).all()}
        self.targets = list(self.configurations)
        if not self.targets:
            raise InputError(f"{path}: no target configuration to show")
        self.grid = list(raw.get("grid48") or [])
        self.server = server
        self.transitions = TransitionPaths(self.robot, self.configurations,
                                           robot_collisions(results_dir, robot_name))
        self.checker = CollisionChecker(build_robot_geometry(self.robot),
                                        build_scene(load_patient(self.record.patient),
                                                    self.record.p_s))
        self._build()
        self.mu_map = self._mu_map()
        self.current = self.targets[0]
        self.dropdown = server.gui.add_dropdown("target", tuple(self.targets),
                                                initial_value=self.targets[0])
        self.readout = server.gui.add_markdown("")
        self.goto = server.gui.add_dropdown("move to", tuple(self.targets),
                                            initial_value=self.targets[-1])
        self.move_button = server.gui.add_button("move along the transition")
        self.dropdown.on_update(lambda _: self.show(self.dropdown.value))
        self.move_button.on_click(lambda _: self.move(self.goto.value))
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
        # per body: its normal handles and a red copy, shown instead while it is in contact
        self.bodies: dict[str, tuple[list, list]] = {}
        for lm in link_meshes(robot):
            for colour, red in ((BODY_COLOUR, False), (CONTACT_COLOUR, True)):
                mesh = trimesh.load(lm.mesh, force="mesh")
                mesh.visual.face_colors = (*colour, 255)
                h = s.scene.add_mesh_trimesh(
                    f"/robot/frame_{lm.frame}/{lm.link}" + ("_contact" if red else ""), mesh,
                    wxyz=_wxyz(lm.offset[:3, :3]), position=tuple(lm.offset[:3, 3]),
                    visible=not red)
                self.bodies.setdefault(lm.link, ([], []))[int(red)].append(h)
        T_p = probe_transform(robot.spec, robot.design)
        st = CheckSettings()
        self.flange = s.scene.add_frame("/robot/flange", show_axes=False)
        length = float(np.linalg.norm(T_p[:3, 3]))
        if length > 0:
            for colour, red in (((120, 160, 200), False), (CONTACT_COLOUR, True)):
                h = s.scene.add_cylinder(
                    "/robot/flange/bracket" + ("_contact" if red else ""),
                    radius=st.bracket_radius, height=length, color=colour,
                    wxyz=_wxyz(segment_frame(np.zeros(3), T_p[:3, 3])[:3, :3]),
                    position=tuple(0.5 * T_p[:3, 3]), visible=not red)
                self.bodies.setdefault("bracket", ([], []))[int(red)].append(h)
        gc = robot.spec.tool.contact_offset
        self.probe = s.scene.add_frame("/robot/probe_G", show_axes=False)
        s.scene.add_cylinder("/robot/probe_G/probe", radius=st.probe_radius, height=gc,
                             color=(240, 240, 240), position=(0.0, 0.0, gc / 2))
        self.tip = s.scene.add_frame("/robot/probe_tip", axes_length=0.05, axes_radius=0.002)
        self._T_p = T_p

    def _mu_map(self):
        """The 48 grid points on the chest coloured by log μ̃ (grey without a feasible one)."""
        self.mu_range = None
        if not self.grid:
            return None
        from matplotlib import colormaps

        P = np.array([p["position_patient"] for p in self.grid], dtype=float) + self.record.p_s
        mu = np.array([p["mu"] if p.get("feasible") and p.get("mu") else np.nan
                       for p in self.grid], dtype=float)
        colours = np.full((len(P), 3), 150, dtype=np.uint8)
        ok = np.isfinite(mu) & (mu > 0)
        if ok.any():
            lm = np.log10(mu[ok])
            span = max(float(lm.max() - lm.min()), 1e-12)
            rgb = colormaps["viridis"]((lm - lm.min()) / span)[:, :3]
            colours[ok] = (255 * rgb).astype(np.uint8)
            self.mu_range = (float(mu[ok].min()), float(mu[ok].max()))
        return self.server.scene.add_point_cloud("/patient/mu_map", P.astype(np.float32),
                                                 colours, point_size=0.018,
                                                 point_shape="circle")

    def frame_poses(self, q: np.ndarray) -> np.ndarray:
        """(nq + 3, 4, 4): joint frames 0…nq, flange, G, C in Σ_0 at configuration q."""
        F = self.robot.joint_poses(q)
        g = chain_geometry(self.robot.spec, self.robot.design)
        flange = F[-1] @ g.flange
        G = flange @ self._T_p
        return np.concatenate([F, [flange, G, F[-1] @ g.tip]])

    def contacts(self, q: np.ndarray) -> dict[str, str]:
        """Robot bodies in contact at configuration q: ``{body: what it touches}``.

        Robot–patient, robot–table and self contacts (:data:`ARM_CATEGORIES`), the first
        contact of each category as the exact check reports it.
        """
        groups = self.checker.check_groups([np.asarray(q, dtype=float)[None]])[0]
        out: dict[str, str] = {}
        for c in ARM_CATEGORIES:
            f = groups[c].first_contact if c in groups else None
            if f is not None:
                for a, b in ((f.body_a, f.body_b), (f.body_b, f.body_a)):
                    if a in self.bodies:
                        out.setdefault(a, b)
        return out

    def pose(self, q: np.ndarray) -> dict[str, str]:
        """Put the robot in configuration q, its bodies in contact in red; return those."""
        poses = self.frame_poses(q)
        handles = self.frames + [self.flange, self.probe, self.tip]
        for h, T in zip(handles, poses, strict=True):
            h.wxyz, h.position = _wxyz(T[:3, :3]), tuple(T[:3, 3])
        touching = self.contacts(q)
        for body, (normal, red) in self.bodies.items():
            for h in normal:
                h.visible = body not in touching
            for h in red:
                h.visible = body in touching
        return touching

    def show(self, name: str) -> None:
        """Put the robot in the stored configuration of target ``name``."""
        if name not in self.configurations:
            raise InputError(f"no stored configuration for target {name!r}; have {self.targets}")
        touching = self.pose(self.configurations[name])
        self.current = name
        mu, kappa = self.mu.get(name), self.kappa.get(name)
        text = (f"**{name}** — μ̃ = {mu:.4g}, κ = {kappa:.1f}"
                if mu is not None and kappa is not None else f"**{name}**")
        if touching:
            text += "  \n**contact** (red): " + ", ".join(f"{a}–{b}"
                                                          for a, b in touching.items())
        if self.mu_range is not None:
            text += (f"  \nμ̃ map (48 grid points, viridis, log): {self.mu_range[0]:.3g} "
                     f"(dark) … {self.mu_range[1]:.3g} (yellow); grey: no κ-feasible point")
        self.readout.content = text

    def move(self, name: str, delay: float = PLAY_DELAY):
        """Move from the shown target to ``name`` along the transition path, then show it.

        Returns:
            The :class:`~optdesign.viewer.transitions.TransitionPath` followed and the bodies
            in contact met on the way (``{body: what it touched}``).
        """
        import time

        path = self.transitions.path(self.current, name)
        met: dict[str, str] = {}
        for q in path.Q:
            met.update(self.pose(q))
            if delay > 0:
                time.sleep(delay)
        self.dropdown.value = name
        self.show(name)
        return path, met

    def select(self, name: str) -> None:
        """Choose target ``name`` as the dropdown would (sets it and shows it)."""
        if name not in self.configurations:
            raise InputError(f"no stored configuration for target {name!r}; have {self.targets}")
        self.dropdown.value = name
        self.show(name)
