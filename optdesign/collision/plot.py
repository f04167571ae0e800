"""Figure of a robot at its tightest target: two 3-D views zoomed on the arm.

The robot's collision surfaces (the example-robot-data meshes themselves, not their convex
covers; bracket and probe cylinders) are drawn large, with the part of the chest and of the
table inside the zoom box. The closest pair (or the contact pair) of the tightest category
is marked: both bodies in red/orange, FCL's witness points joined by a line, and the
clearance written beside them and in the title.
"""

from __future__ import annotations

from pathlib import Path

import fcl
import numpy as np

from optdesign.collision.geometry import build_robot_geometry
from optdesign.collision.report import CATEGORY_TITLES, CollisionReport
from optdesign.collision.scene import build_scene
from optdesign.collision.settings import CheckSettings
from optdesign.kinematics.numeric import chain_frames

VIEWS = ((22, -55), (8, 35))  # (elevation, azimuth) of the two panels [deg]


def body_surfaces(geometry, F):
    """(body name, kind, world vertices, faces) of every body surface to draw."""
    poses = geometry.part_poses(F)
    seen, out = set(), []
    for part, T in zip(geometry.parts, poses, strict=True):
        if part.name == "probe_checked":
            continue
        shape = part.surface if part.surface is not None else part.shape
        key = (part.body, id(shape))
        if key in seen:
            continue
        seen.add(key)
        body = geometry.bodies[part.body]
        out.append((body.name, body.kind, shape.vertices @ T[:3, :3].T + T[:3, 3], shape.faces))
    return out


def witness(geometry, scene, F, body_a: str, body_b: str):
    """Signed distance and witness points of the closest parts of two bodies.

    Args:
        geometry: The robot's collision model.
        scene: Chest and table.
        F: (nq+1, 4, 4) joint frames.
        body_a: A robot body.
        body_b: A robot body, ``chest`` or ``table``.

    Returns:
        ``(distance [m], point on a, point on b)`` in Σ_0, or None if no part pair exists.
    """
    poses = geometry.part_poses(F)
    names = [b.name for b in geometry.bodies]

    def objs(body):
        if body == "chest":
            return [fcl.CollisionObject(scene.chest.fcl_geometry())]
        if body == "table":
            T = scene.table_pose
            return [fcl.CollisionObject(scene.table.fcl_geometry(),
                                        fcl.Transform(T[:3, :3], T[:3, 3]))]
        k = names.index(body)
        out = []
        for p, T in zip(geometry.parts, poses, strict=True):
            if p.body == k and p.name != "probe_checked":
                out.append(fcl.CollisionObject(p.shape.fcl_geometry(),
                                               fcl.Transform(T[:3, :3], T[:3, 3])))
        return out

    req = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    best = None
    for oa in objs(body_a):
        for ob in objs(body_b):
            res = fcl.DistanceResult()
            d = fcl.distance(oa, ob, req, res)
            if best is None or d < best[0]:
                best = (d, np.array(res.nearest_points[0]), np.array(res.nearest_points[1]))
    return best


def plot_pose(robot, patient, p_s, q, out: str | Path, *, title: str = "",
              highlight: tuple[str, ...] = (), clearance: float | None = None,
              settings: CheckSettings | None = None) -> Path:
    """Draw the robot's collision surfaces at q in two zoomed 3-D views (PNG).

    Args:
        robot: The robot under its design.
        patient: The patient model.
        p_s: Origin of Σ_S in Σ_0 [m].
        q: Configuration [rad] / [m].
        out: Output image path.
        title: Figure title.
        highlight: Two body names to mark (robot bodies, ``chest`` or ``table``): the pair
            whose witness points are drawn.
        clearance: The reported clearance of that pair [m], written beside it.
        settings: The geometry settings used by the check.

    Returns:
        The path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    settings = settings or CheckSettings()
    geometry = build_robot_geometry(robot, settings)
    scene = build_scene(patient, p_s, sections=settings.chest_sections)
    F = chain_frames(robot.geometry, np.asarray(q, dtype=float)[None])[0]
    surfaces = body_surfaces(geometry, F)
    pts = np.vstack([v for _, kind, v, _ in surfaces if kind != "fixed"] or
                    [v for _, _, v, _ in surfaces])
    lo, hi = pts.min(axis=0) - 0.05, pts.max(axis=0) + 0.05
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2
    box_lo, box_hi = mid - half, mid + half
    wit = witness(geometry, scene, F, *highlight) if len(highlight) == 2 else None

    fig = plt.figure(figsize=(15, 7.5))
    for k, (elev, azim) in enumerate(VIEWS):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d", computed_zorder=False)
        for body, kind, v, faces in surfaces:
            if body in highlight:
                color, alpha = ("tab:red" if body == highlight[0] else "darkorange"), 0.85
            elif kind == "probe":
                color, alpha = "tab:green", 0.6
            elif kind == "bracket":
                color, alpha = "goldenrod", 0.6
            else:
                color, alpha = "lightsteelblue", 0.35
            ax.add_collection3d(Poly3DCollection(v[faces], facecolor=color, alpha=alpha,
                                                 edgecolor="none"))
        # chest surface inside the zoom box
        P = patient
        t = np.linspace(0, 2 * np.pi, 180)
        y = np.linspace(*P.torso_y_range, 40) + p_s[1]
        Tt, Y = np.meshgrid(t, y)
        X = P.semi_axis_lateral * np.cos(Tt) + p_s[0]
        Z = -P.semi_axis_vertical + P.semi_axis_vertical * np.sin(Tt) + p_s[2]
        inside = ((X >= box_lo[0]) & (X <= box_hi[0]) & (Y >= box_lo[1]) & (Y <= box_hi[1])
                  & (Z >= box_lo[2]) & (Z <= box_hi[2]))
        if inside.any():
            Zm = np.where(inside, Z, np.nan)
            ax.plot_surface(X, Y, Zm, color="red" if "chest" in highlight else "pink",
                            alpha=0.3, linewidth=0, zorder=0)
        c, h = scene.table_centre, scene.table_half
        top = c[2] + h[2]
        if box_lo[2] <= top <= box_hi[2]:
            xs = np.clip([c[0] - h[0], c[0] + h[0]], box_lo[0], box_hi[0])
            ys = np.clip([c[1] - h[1], c[1] + h[1]], box_lo[1], box_hi[1])
            quad = [[(xs[0], ys[0], top), (xs[1], ys[0], top), (xs[1], ys[1], top),
                     (xs[0], ys[1], top)]]
            ax.add_collection3d(Poly3DCollection(quad, facecolor="gray", alpha=0.2))
        if wit is not None:
            d, pa, pb = wit
            seg = np.stack([pa, pb])
            ax.plot(*seg.T, color="k", lw=2.5, zorder=10)
            ax.scatter(*seg.T, color=["tab:red", "darkorange"], s=90, edgecolor="k",
                       depthshade=False, zorder=11)
            shown = clearance if clearance is not None else d
            ax.text(*(0.5 * (pa + pb) + 0.03), f"{shown * 1e3:.1f} mm\n{highlight[0]} / "
                    f"{highlight[1]}", fontsize=11, weight="bold", color="k", zorder=12,
                    bbox=dict(facecolor="white", alpha=0.8, edgecolor="k"))
        ax.set_xlim(box_lo[0], box_hi[0])
        ax.set_ylim(box_lo[1], box_hi[1])
        ax.set_zlim(box_lo[2], box_hi[2])
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(f"view {k + 1}: elevation {elev}°, azimuth {azim}°", fontsize=9)
    fig.suptitle(title, fontsize=12)
    fig.text(0.5, 0.02, "red / orange: the pair marked (black line: FCL witness points); "
             "blue: other links; gold: bracket; green: probe; pink: chest; grey: table top",
             ha="center", fontsize=9)
    fig.subplots_adjust(left=0.0, right=1.0, top=0.9, bottom=0.06, wspace=0.0)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_tightest(report: CollisionReport, robot, patient, out: str | Path,
                  settings: CheckSettings | None = None) -> Path | None:
    """Draw a report's tightest target configuration (None if the report has none)."""
    t = report.tightest
    if not t or t.get("q") is None:
        return None
    word = "contact" if t["clearance"] <= 0 else "closest pair"
    title = (f"{report.robot}: tightest {t['where']} — {CATEGORY_TITLES[t['category']]} "
             f"{word} {t['bodies'][0]} / {t['bodies'][1]}: {t['clearance'] * 1e3:.1f} mm "
             "(≤ 0: penetration depth)")
    return plot_pose(robot, patient, report.p_s, t["q"], out, title=title,
                     highlight=tuple(t["bodies"]), clearance=t["clearance"],
                     settings=settings)
