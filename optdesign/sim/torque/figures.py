"""Figures of a torque scenario, laid out like paper 000's."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> str:
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    tmp.replace(path)
    _plt().close(fig)
    return path.name


def scenario_figures(setup, runs: dict, out: Path) -> list[str]:
    """Write the figures of ``setup.scenario.kind``; returns their file names."""
    return globals()[f"_{setup.scenario.kind}"](setup, runs, out)


def _joints(ax, tr, title):
    for k, n in enumerate(tr.joint_names):
        scale = 1.0 if k == 0 else 180 / math.pi
        ax.plot(tr.t, tr.q[:, k] * scale, label=n.replace("panda_", "") + (" [m]" if k == 0
                                                                             else " [°]"))
    ax.set_xlabel("t [s]")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)


def _line(setup, runs, out):
    plt = _plt()
    from optdesign.sim.torque.claims import _manipulability

    names = []
    name, (case, tr, _) = next(iter(runs.items()))
    fig, ax = plt.subplots(figsize=(8, 4))
    _joints(ax, tr, f"Joint trajectories ({case.mode} mode; cf. paper 000 Fig. 10)")
    names.append(_save(fig, out / "joints.png"))
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k, lab in enumerate("XYZ"):
        axes[0].plot(tr.t, tr.x[:, k], label=f"{lab} performed")
        axes[0].plot(tr.t, tr.x_des[:, k], "--", label=f"{lab} desired")
    axes[0].set_ylabel("position of C [m]")
    axes[0].set_title("Cartesian trajectory (cf. Fig. 11)")
    axes[0].legend(fontsize=7, ncol=3)
    for other, (c, t2, _) in runs.items():
        e = t2.x[:, :3] - t2.x_des[:, :3]
        for k, lab in enumerate("xyz"):
            axes[1].plot(t2.t, e[:, k] * 1e3, label=f"{other}: e_{lab}")
    axes[1].set_ylabel("error [mm]")
    axes[1].set_xlabel("t [s]")
    axes[1].legend(fontsize=7, ncol=3)
    names.append(_save(fig, out / "cartesian.png"))
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for other, (c, t2, _) in runs.items():
        idx, w = _manipulability(setup.model, t2.q, 100)
        ax.plot(t2.t[idx], w[0], label=f"{other}: 8-DoF platform")
        ax.plot(t2.t[idx], w[1], "--", label=f"{other}: 7-DoF arm")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("sqrt(det(J Jᵀ))")
    ax.set_title("Yoshikawa manipulability along the line (cf. Fig. 12)")
    ax.legend(fontsize=7)
    names.append(_save(fig, out / "manipulability.png"))
    if case.mode == "decoupled":
        fig, ax = plt.subplots(figsize=(8, 3.5))
        ax.plot(tr.t, tr.x_des[:, 1], "--", label="desired Y of C")
        ax.plot(tr.t, tr.x[:, 1], label="Y of C")
        ax.plot(tr.t, tr.q[:, 0], label="axis position")
        ax.plot(tr.t, tr.x[:, 1] - tr.q[:, 0], label="Y of C relative to the axis")
        x_lim = setup.controller(case).axis.x_lim
        ax.axhline(x_lim, color="grey", lw=0.8, ls=":", label="X_lim")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("[m]")
        ax.set_title("Manipulator/axis switching (cf. paper 000 Figs. 13-14)")
        ax.legend(fontsize=7)
        names.append(_save(fig, out / "switching.png"))
    return names


def _self_rotation(setup, runs, out):
    plt = _plt()
    from optdesign.sim.torque.claims import rotation_angles

    names = []
    fig, ax = plt.subplots(figsize=(8, 4.5))
    phi_d = None
    for name, (case, tr, _) in runs.items():
        phi_d, phi_r = rotation_angles(tr)
        ax.plot(tr.t, np.degrees(phi_r), label=f"φ_r {name}")
    ax.plot(tr.t, np.degrees(phi_d), "k--", label="φ_d desired")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("self-rotation of the probe [°]")
    ax.set_title("Desired vs executed self-rotation (cf. paper 000 Figs. 17, 19, 20)")
    ax.legend(fontsize=7, ncol=2)
    names.append(_save(fig, out / "rotation.png"))
    adaptive = [n for n, (c, _, _) in runs.items() if c.jla == "adaptive"]
    for name in adaptive[:1]:
        case, tr, _ = runs[name]
        fig, ax = plt.subplots(figsize=(8, 4))
        _joints(ax, tr, "Joint trajectories, adaptive JLA (cf. Fig. 21)")
        names.append(_save(fig, out / "joints_adaptive.png"))
        if tr.k_jla is not None:
            fig, ax = plt.subplots(figsize=(8, 3.5))
            for k in range(tr.k_jla.shape[1]):
                ax.plot(tr.t, tr.k_jla[:, k], label=f"K_JLA,{k + 1}")
            ax.set_xlabel("t [s]")
            ax.set_ylabel("weight [√(N m rad)]")
            ax.set_title("Adaptive JLA weights (cf. Fig. 22)")
            ax.legend(fontsize=7, ncol=4)
            names.append(_save(fig, out / "k_jla.png"))
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for name, (case, tr, _) in runs.items():
        ax.plot(tr.t, -tr.f_contact[:, 2], label=name, lw=0.8)
    ax.axhline(setup.scenario.reference["force"], color="k", ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("push along the probe axis [N]")
    ax.set_title("Contact force during the rotation")
    ax.legend(fontsize=7, ncol=3)
    names.append(_save(fig, out / "contact_force.png"))
    return names


def _examination(setup, runs, out):
    plt = _plt()
    from optdesign.sim.torque.claims import press_blocks

    name, (case, tr, _) = next(iter(runs.items()))
    r = setup.scenario.reference
    push = -tr.f_contact[:, 2]
    k = slice(None, None, 10)  # 100 Hz is enough for the overview
    t_k = tr.t[k]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    axes[0].plot(t_k, push[k], label="push along the probe axis")
    axes[0].plot(t_k, setup.reference.f_d[k], "k--", lw=0.8, label="wanted")
    axes[0].set_ylabel("[N]")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(f"{setup.robot.name}: examination along the verified transitions")
    e = np.linalg.norm(tr.x[:, :3] - tr.x_des[:, :3], axis=1)
    axes[1].plot(t_k, e[k] * 1e3)
    axes[1].set_ylabel("|p_d − p| [mm]\n(incl. the press)")
    frac = np.abs(tr.tau) / setup.model.effort
    for j, n in enumerate(tr.joint_names):
        axes[2].plot(t_k, frac[k, j], lw=0.8, label=n.replace("panda_", ""))
    axes[2].axhline(r["torque_fraction_max"], color="r", ls=":", lw=0.8)
    axes[2].set_ylabel("|τ| / τ_max")
    axes[2].set_xlabel("t [s]")
    axes[2].legend(fontsize=7, ncol=4, loc="upper right")
    t = 0.0
    for kind, d in setup.info.get("segments", []):
        if kind == "press":
            for ax in axes:
                ax.axvspan(t, t + d, color="0.9", zorder=0)
        t += d
    names = [_save(fig, out / "examination.png")]
    fig, ax = plt.subplots(figsize=(8, 4))
    dt = setup.scenario.timestep
    touch = setup.scenario.force["touch_force"]
    for w, (a, b) in zip(r["windows"], press_blocks(setup.reference.f_d), strict=True):
        seg = push[a:b + 1]
        hit = np.flatnonzero(seg >= touch)
        i0 = int(hit[0]) if len(hit) else 0
        ax.plot(np.arange(len(seg) - i0) * dt, seg[i0:], lw=0.8, label=w)
    f, band = r["force"], r["band"]
    ax.axhspan(f - band, f + band, color="0.85", zorder=0)
    ax.axvline(r["reach_time"], color="k", ls=":", lw=0.8)
    ax.set_xlabel("time since the touch [s]")
    ax.set_ylabel("push along the probe axis [N]")
    ax.set_title(f"Every press: 12 ± {band:g} N band (grey), {r['reach_time']:g} s to reach it")
    ax.legend(fontsize=6, ncol=7, loc="lower right")
    names.append(_save(fig, out / "presses.png"))
    return names
