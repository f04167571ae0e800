"""The simulated robot: MuJoCo, from the scene that ``optdesign export`` writes.

:func:`export_design` writes the design's URDF (the controller's model, :mod:`.model`) and
MJCF scene (the plant) with :mod:`optdesign.export`, the same writers as ``optdesign
export``; :class:`Plant` loads the MJCF. Plant settings, stated where a user sees them
(the scenario file's ``[plant]`` table):

* 1 kHz step (``timestep = 0.001``), MuJoCo's ``implicitfast`` integrator by default;
* torque- (force-) limited motors on every joint: ``ctrlrange = ±`` the data file's limit
  (the axis: 1508 N, 3 N m through 12.5 mm/rev);
* joint ranges are the mechanical limits (a joint that reaches one stops there);
* no joint friction or armature (paper 000 eq. 2's τ_f is not modelled; the controller's
  model has none either);
* the probe on the skin is the skin model, :mod:`.skin`, applied as the probe body's
  external wrench (``xfrc_applied``);
* ``link_contacts = false`` (the default): MuJoCo's collision detection is off; contacts
  between links and with the table are the collision verification's business (``optdesign
  collide``, on the exact meshes);
* ``link_contacts = true`` (the examination): MuJoCo's contacts are on between the robot's
  links (bracket included) and the chest and the table, and between the probe and the
  table (:data:`CONTACT_BITS`). Not between the probe and the chest: that contact is the
  skin model. Not between the robot's own links: MuJoCo collides the convex hulls of the
  meshes, which overlap where the exact meshes do not (the UR5's ``link_0``–``link_2``
  by 2–3 mm and ``link_3``–``link_5`` by 2.4 mm at targets the exact check finds free);
  self-collision is the exact-mesh verification's (``optdesign collide``). Every contact
  MuJoCo finds is recorded (:attr:`Plant.contacts`).

The mesh files of the plant are kept once for every scenario written beside it: with a
``mesh_store`` (the runner's is ``<scenario folder>/../meshes``) :func:`share_meshes` moves
them there under names that carry their content's hash, so a file of that name always
holds those bytes: one is written only when absent, none is ever overwritten or removed.

The step is split (``mj_step1`` → skin force and motor torques → ``mj_step2``), so the skin
force is computed from the same state the integrator starts from.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optdesign.export.mjcf import scene_mjcf
from optdesign.export.urdf import robot_urdf
from optdesign.sim.torque.skin import Chest, SkinModel, skin_kernel, skin_parameters

INTEGRATORS = ("implicitfast", "Euler", "implicit")

#: ``(contype, conaffinity)`` per geom class with ``link_contacts``: MuJoCo collides two
#: geoms if one's contype shares a bit with the other's conaffinity; so links touch chest
#: and table, the probe touches the table, nothing else (module docstring).
CONTACT_BITS = {"chest": (2, 0), "table": (4, 0), "link": (1, 6), "probe": (8, 4)}

#: Bodies of the probe: the frame G (the probe's cylinder) and C below it.
PROBE_BODIES = ("G", "probe_tip")


@dataclass(frozen=True)
class DesignFiles:
    """The exported design: controller URDF and plant MJCF."""

    urdf: Path
    mjcf: Path


def export_design(robot, patient, p_s: np.ndarray, keyframes: dict[str, np.ndarray],
                  out_dir: str | Path, mesh_store: str | Path | None = None) -> DesignFiles:
    """Write ``<robot>.urdf`` and ``<robot>_scene.xml`` into ``out_dir``, with the meshes.

    The meshes go into ``out_dir/meshes``, or with ``mesh_store`` into that shared folder
    (:func:`share_meshes`).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meshes = out / "meshes"
    urdf = out / f"{robot.name}.urdf"
    urdf.write_text(robot_urdf(robot, mesh_dir=meshes))
    mjcf = out / f"{robot.name}_scene.xml"
    mjcf.write_text(scene_mjcf(robot, patient, p_s, keyframes, meshes))
    files = DesignFiles(urdf, mjcf)
    if mesh_store is not None:
        share_meshes(files, meshes, Path(mesh_store))
    return files


def stored_mesh_name(path: Path) -> str:
    """``<stem>-<first 12 hex digits of its SHA-256><suffix>``: the name in a mesh store."""
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:12]
    return f"{path.stem}-{digest}{path.suffix}"


def share_meshes(files: DesignFiles, meshes: Path, store: Path) -> dict[str, str]:
    """Move the files of ``meshes`` into ``store``, named by content; point both files there.

    A file already in the store under its name holds the same bytes (the name is its
    hash), so it is kept and the copy dropped. The URDF's ``filename="meshes/<name>"`` and
    the MJCF's ``meshdir``/``file`` are rewritten to the store's relative path.

    Returns:
        ``{original name: stored name}``.
    """
    import os

    store.mkdir(parents=True, exist_ok=True)
    renamed = {}
    for f in sorted(meshes.iterdir()):
        name = stored_mesh_name(f)
        target = store / name
        if target.exists():
            f.unlink()
        else:
            f.replace(target)
        renamed[f.name] = name
    meshes.rmdir()
    rel = Path(os.path.relpath(store.resolve(), files.urdf.parent.resolve())).as_posix()
    urdf = files.urdf.read_text()
    for old, new in renamed.items():
        urdf = urdf.replace(f'filename="meshes/{old}"', f'filename="{rel}/{new}"')
    files.urdf.write_text(urdf)
    xml = files.mjcf.read_text().replace('meshdir="meshes"', f'meshdir="{rel}"', 1)
    xml = re.sub(r'file="([^"]+)"', lambda m: f'file="{renamed.get(m.group(1), m.group(1))}"',
                 xml)
    files.mjcf.write_text(xml)
    return renamed


class Plant:
    """MuJoCo plant of the exported scene (module docstring)."""

    def __init__(self, mjcf: str | Path, joint_names: list[str], chest: Chest | None,
                 skin: SkinModel, timestep: float = 1e-3, integrator: str = "implicitfast",
                 energy: bool = False, link_contacts: bool = False):
        import mujoco

        self._mj = mujoco
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {list(INTEGRATORS)}, got {integrator!r}")
        m = mujoco.MjModel.from_xml_path(str(mjcf))
        m.opt.timestep = timestep
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        self.link_contacts = link_contacts
        if link_contacts:
            self._contact_classes(m)
        else:
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        self._raw_contacts: dict = {}  # (geom, geom) -> [steps, first t, deepest]
        if energy:
            m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
        names = [m.joint(i).name for i in range(m.njnt)]
        if names != list(joint_names):
            raise ValueError(f"{mjcf}: joints {names} differ from the model's {joint_names}")
        self.model, self.data = m, mujoco.MjData(m)
        self.nq = m.nq
        self.site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "probe_tip")
        self.body = int(m.site_bodyid[self.site])
        self.chest, self.skin = chest, skin
        self.ctrl_low = m.actuator_ctrlrange[:, 0].copy()
        self.ctrl_high = m.actuator_ctrlrange[:, 1].copy()
        self._vel = np.zeros(6)
        self._out = np.zeros(10)
        self._site_type = mujoco.mjtObj.mjOBJ_SITE
        self.force = np.zeros(3)
        self.push = 0.0
        self._touching = False
        self.skin_on = chest is not None
        self._xpos = self.data.site_xpos[self.site]  # views into MjData's fixed buffers
        self._xmat = self.data.site_xmat[self.site]
        self._com = self.data.xipos[self.body]
        self._wrench = self.data.xfrc_applied[self.body]
        self._skin = skin_parameters(skin)
        self._chest = chest.packed() if chest is not None else None

    def _contact_classes(self, m) -> None:
        mj = self._mj
        probe = {mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, b) for b in PROBE_BODIES} - {-1}
        for g in range(m.ngeom):
            name, body = m.geom(g).name, int(m.geom_bodyid[g])
            kind = name if name in ("chest", "table") and body == 0 else (
                "probe" if body in probe else "link")
            if body == 0 and kind == "link":
                kind = "table"  # any other fixed geometry of the scene: an obstacle
            m.geom_contype[g], m.geom_conaffinity[g] = CONTACT_BITS[kind]

    def note_contacts(self, t: float) -> None:
        """Record MuJoCo's current contacts (after ``mj_step1``) at time ``t``.

        Kept by geom pair (integers: this runs inside the 1 kHz loop); :attr:`contacts`
        names them.
        """
        c = self.data.contact
        seen = set()
        gap = 1.5 * float(self.model.opt.timestep)
        for a, b, dist in zip(c.geom1.tolist(), c.geom2.tolist(), c.dist.tolist(),
                              strict=True):
            key = (a, b) if a < b else (b, a)
            e = self._raw_contacts.get(key)
            if e is None:
                self._raw_contacts[key] = e = [0, t, 0.0, []]
            if key not in seen:
                e[0] += 1
                seen.add(key)
                spans = e[3]
                if spans and t - spans[-1][1] <= gap:
                    spans[-1][1] = t
                else:
                    spans.append([t, t])
            e[2] = max(e[2], -dist)

    @property
    def contacts(self) -> dict:
        """MuJoCo's contacts so far, by named pair.

        ``{"body/geom – body/geom": {"steps", "first_t", "deepest_m", "spans_s"}}``;
        ``steps`` is the number of steps with the pair in contact, ``spans_s`` the
        ``[first, last]`` time of each run of consecutive steps in contact.
        """
        m = self.model

        def label(g):
            return f"{m.body(int(m.geom_bodyid[g])).name}/{m.geom(g).name or f'geom {g}'}"

        return {" – ".join(sorted((label(a), label(b)))): {
            "steps": n, "first_t": t, "deepest_m": deep, "spans_s": [list(x) for x in spans]}
            for (a, b), (n, t, deep, spans) in self._raw_contacts.items()}

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    def reset(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        """Set the state (and time 0)."""
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q
        self.data.qvel[:] = 0.0 if dq is None else dq
        self.data.xfrc_applied[:] = 0.0
        self.force[:] = 0.0
        self.push, self._touching = 0.0, False
        self._raw_contacts = {}
        self._mj.mj_forward(self.model, self.data)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured ``(q, q̇)`` (copies)."""
        return self.data.qpos.copy(), self.data.qvel.copy()

    def energy(self) -> float:
        """Potential plus kinetic energy [J] at the start of the last step.

        Needs ``energy=True`` at construction.
        """
        return float(self.data.energy[0] + self.data.energy[1])

    def step(self, tau: np.ndarray) -> float:
        """One step under motor torques ``tau`` (MuJoCo clips them to ``ctrlrange``).

        After it, :attr:`force` holds the skin's force on the probe in Σ_0 [N] and
        :attr:`push` its component against the probe axis, ``−z_pᵀ F`` [N] (what a force
        sensor at the probe reads), both at the state the step started from;
        ``data.actuator_force`` the torques applied.

        Returns:
            The depth δ of the probe face in the skin [m] (0 when not touching).
        """
        mj, m, d = self._mj, self.model, self.data
        mj.mj_step1(m, d)
        if d.ncon:
            self.note_contacts(float(d.time))
        depth = 0.0
        if self.skin_on:
            mj.mj_objectVelocity(m, d, self._site_type, self.site, self._vel, 0)
            out = self._out
            depth = skin_kernel(self._skin, self._chest, self._xpos, self._xmat, self._vel,
                                self._com, out)
            if depth > 0.0:
                self.force[:] = out[:3]
                self._wrench[:3] = out[:3]
                self._wrench[3:] = out[7:10]
                self.push = float(out[6])
                self._touching = True
            elif self._touching:
                self._wrench[:] = 0.0
                self.force[:] = 0.0
                self.push = 0.0
                self._touching = False
        d.ctrl[:] = tau
        mj.mj_step2(m, d)
        return depth
