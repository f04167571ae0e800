"""Figure of a robot pose with the chest and the table (the tightest pose of a report)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from optdesign.collision.geometry import build_robot_geometry
from optdesign.collision.kinematics import batch_frames
from optdesign.collision.report import CATEGORY_TITLES, CollisionReport
from optdesign.collision.scene import build_scene
from optdesign.collision.settings import CheckSettings


def plot_pose(robot, patient, p_s, q, out: str | Path, *, title: str = "",
              highlight: tuple[str, ...] = (), settings: CheckSettings | None = None) -> Path:
    """Draw the robot's collision bodies at q with the chest and the table (3-D, PNG).

    Args:
        robot: The robot under its design.
        patient: The patient model.
        p_s: Origin of Σ_S in Σ_0 [m].
        q: Configuration [rad] / [m].
        out: Output image path.
        title: Figure title.
        highlight: Body names drawn in red (e.g. the closest pair).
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
    F = batch_frames(robot, np.asarray(q, dtype=float)[None])[0]
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    for part, T in zip(geometry.parts, geometry.part_poses(F), strict=True):
        if part.name == "probe_checked":
            continue
        v = part.shape.vertices @ T[:3, :3].T + T[:3, 3]
        body = geometry.bodies[part.body].name
        red = body in highlight
        color = "tab:red" if red else ("tab:orange" if body in ("probe", "bracket")
                                       else "tab:blue")
        ax.add_collection3d(Poly3DCollection(v[part.shape.faces], facecolor=color,
                                             edgecolor="k", linewidths=0.1,
                                             alpha=0.55 if red else 0.3))
    # Chest: the elliptic cylinder of the patient file, and the table box.
    P = patient
    t = np.linspace(0, 2 * np.pi, 60)
    y = np.linspace(*P.torso_y_range, 12)
    Tt, Y = np.meshgrid(t, y)
    X = P.semi_axis_lateral * np.cos(Tt) + p_s[0]
    Z = -P.semi_axis_vertical + P.semi_axis_vertical * np.sin(Tt) + p_s[2]
    chest_color = "tab:red" if "chest" in highlight else "tab:pink"
    ax.plot_surface(X, Y + p_s[1], Z, color=chest_color, alpha=0.25, linewidth=0)
    c, h = scene.table_centre, scene.table_half
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    box = c + corners * h
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    table_color = "tab:red" if "table" in highlight else "tab:gray"
    ax.add_collection3d(Poly3DCollection([box[f] for f in faces], facecolor=table_color,
                                         alpha=0.15, edgecolor="k", linewidths=0.3))
    pts = np.vstack([F[:, :3, 3], scene.chest.vertices, box])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title, fontsize=9)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_tightest(report: CollisionReport, robot, patient, out: str | Path,
                  settings: CheckSettings | None = None) -> Path | None:
    """Draw a report's tightest robot pose (None if the report has none)."""
    t = report.tightest
    if not t or t.get("q") is None:
        return None
    title = (f"{report.robot}: tightest pose — {t['where']}\n"
             f"{CATEGORY_TITLES[t['category']]} {t['clearance'] * 1e3:.1f} mm "
             f"({t['bodies'][0]} / {t['bodies'][1]})")
    return plot_pose(robot, patient, report.p_s, t["q"], out, title=title,
                     highlight=tuple(t["bodies"]), settings=settings)
