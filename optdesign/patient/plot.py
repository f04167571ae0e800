"""Figure and table of the patient model (paper 001 §3.1, Figure 2).

The figure has a 3-D view of the chest (elliptic cylinder over the torso length) with the
heart, the windows E1 … E5 and their x̃ directions, the sample points P1 … P16 and the
48-point grid, and a top (coronal) view of the same points.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from optdesign.patient.model import Patient  # noqa: E402
from optdesign.patient.targets import lambda_weights  # noqa: E402

_ARROW = 0.04  # [m] length of the drawn x̃ arrows
_C_WIN, _C_P, _C_G, _C_H = "tab:orange", "tab:green", "0.55", "red"


def _clock(h: float) -> str:
    """Clock hour as printed: 0 is shown as 12 (the head)."""
    return f"{12.0 if h == 0 else h:g}"


def _surface(patient: Patient, n_theta: int = 61, n_y: int = 2):
    """Mesh of the upper half of the chest cylinder in Σ_S [m]."""
    a, b = patient.semi_axis_lateral, patient.semi_axis_vertical
    th = np.linspace(0.0, np.pi, n_theta)
    ys = np.linspace(*patient.torso_y_range, n_y)
    TH, Y = np.meshgrid(th, ys)
    return a * np.cos(TH), Y, -b + b * np.sin(TH)


def _draw_3d(ax, patient: Patient) -> None:
    """3-D view: chest, heart, windows with x̃, P points and grid."""
    X, Y, Z = _surface(patient)
    ax.plot_surface(X, Y, Z, color="tab:blue", alpha=0.12, linewidth=0, shade=False)
    a, b = patient.semi_axis_lateral, patient.semi_axis_vertical
    th = np.linspace(0.0, np.pi, 61)
    for y in patient.torso_y_range:  # outline of the end sections
        ax.plot(
            a * np.cos(th),
            np.full_like(th, y),
            -b + b * np.sin(th),
            color="tab:blue",
            lw=0.8,
            alpha=0.6,
        )
    G, P, E = patient.grid48, patient.p_points, patient.window_positions
    ax.scatter(*G.T, s=5, color=_C_G, depthshade=False, label="48-point grid")
    ax.scatter(*P.T, s=22, color=_C_P, depthshade=False, label="P1–P16")
    ax.scatter(*E.T, s=40, color=_C_WIN, edgecolor="k", lw=0.5, depthshade=False, label="E1–E5")
    h = patient.heart
    ax.scatter(*h, s=160, marker="*", color=_C_H, depthshade=False, label="heart H")
    ax.plot(
        [h[0], h[0]], [h[1], h[1]], [h[2], patient.surface_z(h[0])], color=_C_H, ls="--", lw=0.8
    )  # depth of H below the skin
    for w in patient.windows:
        ax.quiver(*w.position, *(_ARROW * w.x_tilde), color="k", lw=1.0, arrow_length_ratio=0.35)
    for i, p in enumerate(P):
        ax.text(p[0], p[1], p[2] + 0.012, f"P{i + 1}", fontsize=6, color="darkgreen")
    for w in patient.windows:
        ax.text(
            w.position[0],
            w.position[1],
            w.position[2] + 0.025,
            w.id,
            fontsize=8,
            color="saddlebrown",
            weight="bold",
        )
    ax.plot([0.0], [0.0], [0.0], "k+", ms=8)
    ax.text(0.0, 0.02, 0.02, "S", fontsize=8)
    ax.set_xlabel("$x_S$ [m] (patient's left)", fontsize=8)
    ax.set_ylabel("$y_S$ [m] (head)", fontsize=8)
    ax.set_zlabel("$z_S$ [m]", fontsize=8)
    ax.tick_params(labelsize=6)
    ax.set_xlim(-a, a)
    ax.set_ylim(*patient.torso_y_range)
    ax.set_zlim(-2 * b, 0.05)
    ax.set_box_aspect((2 * a, patient.torso_length, 2 * b + 0.05))
    ax.view_init(elev=35, azim=-150)  # head to the left, patient's left at the back
    ax.set_title("Chest model in $\\Sigma_S$", fontsize=10)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)


def _draw_top(ax, patient: Patient) -> None:
    """Top (coronal) view: x_S to the right of the image, y_S up (as seen from above)."""
    G, P = patient.grid48, patient.p_points
    ax.scatter(G[:, 0], G[:, 1], s=6, color=_C_G, zorder=2)
    ax.scatter(P[:, 0], P[:, 1], s=24, color=_C_P, zorder=3)
    for i, p in enumerate(P):
        ax.annotate(
            f"P{i + 1}",
            p[:2],
            xytext=(3, 3),
            textcoords="offset points",
            fontsize=7,
            color="darkgreen",
        )
    for w in patient.windows:
        ax.scatter(*w.position[:2], s=50, color=_C_WIN, edgecolor="k", lw=0.5, zorder=4)
        ax.annotate(
            "",
            xy=w.position[:2] + _ARROW * w.x_tilde[:2],
            xytext=w.position[:2],
            arrowprops={"arrowstyle": "->", "lw": 1.0},
            zorder=5,
        )
        # Label beside the window, away from a (near-)vertical arrow.
        left = abs(w.x_tilde[0]) < 0.3
        ax.annotate(
            f"{w.id} {w.name.replace('_', ' ')}\n({_clock(w.clock)} h)",
            w.position[:2],
            xytext=(-6 if left else 5, -16),
            textcoords="offset points",
            fontsize=6.5,
            color="saddlebrown",
            ha="right" if left else "left",
        )
    h = patient.heart
    ax.scatter(h[0], h[1], s=160, marker="*", color=_C_H, zorder=6)
    ax.annotate(
        f"H (depth {patient.heart_depth:.2f} m)",
        h[:2],
        xytext=(6, 4),
        textcoords="offset points",
        fontsize=7,
        color=_C_H,
    )
    ax.plot(0, 0, "k+", ms=8)
    ax.annotate("S", (0, 0), xytext=(-10, 3), textcoords="offset points", fontsize=8)
    ax.set_xlabel("$x_S$ [m] (patient's left →)", fontsize=8)
    ax.set_ylabel("$y_S$ [m] (head ↑)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    lo = np.vstack([G[:, :2], P[:, :2]]).min(axis=0) - 0.03
    hi = np.vstack([G[:, :2], P[:, :2]]).max(axis=0) + 0.03
    ax.set_xlim(lo[0], hi[0] + 0.03)
    ax.set_ylim(lo[1], hi[1] + 0.01)
    ax.set_title("Top (coronal) view; arrows: x̃ (clock, 12 = head)", fontsize=10)


def plot_patient(patient: Patient, out_path: str | Path) -> Path:
    """Draw the patient model like paper 001 Figure 2 and save it as an image.

    Args:
        patient: The patient model.
        out_path: Output file (PNG, or any format matplotlib infers from the suffix).

    Returns:
        The path written.
    """
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(14, 6.4))
    gs = fig.add_gridspec(1, 2, width_ratios=(1.25, 1.0))
    ax3 = fig.add_subplot(gs[0], projection="3d")
    _draw_3d(ax3, patient)
    ax2 = fig.add_subplot(gs[1])
    _draw_top(ax2, patient)
    fig.suptitle(f"Patient model '{patient.name}' (paper 001 §3.1)", fontsize=11)
    fig.tight_layout()
    fig.savefig(out_path, dpi=130)
    plt.close(fig)
    return out_path


def patient_table(patient: Patient) -> str:
    """Markdown table of the heart, the windows and the 21 optimisation points (eqs. 10–11).

    Args:
        patient: The patient model.

    Returns:
        A markdown string: one table of the heart and windows (with the x̃ clock and
        direction), one of E1 … E5, P1 … P16 with x, y, z [m] in Σ_S, nearest window,
        d [m] and λ.
    """
    lines = [
        f"Patient '{patient.name}' ({patient.path.name}); coordinates in Σ_S [m].",
        "",
        "| item | name | x [m] | y [m] | z [m] | x̃ clock [h] | x̃ (Σ_S) |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    h = patient.heart
    lines.append(
        f"| H | heart (depth {patient.heart_depth:.3f}) "
        f"| {h[0]:.4f} | {h[1]:.4f} | {h[2]:.4f} | – | – |"
    )
    for w in patient.windows:
        p, xt = w.position, w.x_tilde
        lines.append(
            f"| {w.id} | {w.name} | {p[0]:.4f} | {p[1]:.4f} | {p[2]:.4f} | {_clock(w.clock)} "
            f"| ({xt[0]:.3f}, {xt[1]:.3f}, {xt[2]:.3f}) |"
        )
    names = [w.id for w in patient.windows] + [f"P{i + 1}" for i in range(len(patient.p_points))]
    pts = np.vstack([patient.window_positions, patient.p_points])
    lam, d, nearest = lambda_weights(pts, patient.windows)
    lines += [
        "",
        "| point | x [m] | y [m] | z [m] | nearest | d [m] | λ |",
        "|---|---:|---:|---:|---|---:|---:|",
    ]
    for n, p, j, di, li in zip(names, pts, nearest, d, lam, strict=True):
        lines.append(
            f"| {n} | {p[0]:.4f} | {p[1]:.4f} | {p[2]:.4f} | {patient.windows[j].id} "
            f"| {di:.4f} | {li:.3f} |"
        )
    return "\n".join(lines) + "\n"
