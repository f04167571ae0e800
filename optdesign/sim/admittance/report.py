"""Claims, tables and figures of an admittance scenario (thesis Tables 5.1–5.3, 6.1–6.2).

Every claim states its criterion in ``why``; the verdict is ``reproduced`` when our numbers
meet it. The thesis' numbers come from the scenario's ``[paper]`` table. A claim resting on
a case whose run stopped at a joint limit (``joint_limit_hits`` of its metrics) is "not
reproduced" whatever its numbers: the motion the thesis' experiment performed was not, and
the errors of a stopped joint measure the stop, not the controller.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from optdesign.sim.claims import NOT_REPRODUCED, claim

COLUMN_KEYS = {
    "mean position error (mm)": "mean_position_error_mm",
    "max position error (mm)": "max_position_error_mm",
    "mean orientation error (deg)": "mean_orientation_error_deg",
    "max orientation error (deg)": "max_orientation_error_deg",
}


def _col(cases, name, key):
    return round(cases[name][key], 4)


def claims_for(sc, cases: dict, metrics: dict) -> list[dict]:
    """The claims of a scenario's thesis table, plus the timing claim of 60-s runs.

    Args:
        sc: The scenario.
        cases: Per-case metrics.
        metrics: The scenario's metrics so far (window geometry of tele-echography runs).
    """
    out = []

    def add(rests_on, c):
        """Append claim ``c``, made void when a case it rests on hit a joint limit."""
        hit = {k: cases[k].get("joint_limit_hits") for k in rests_on
               if cases[k].get("joint_limit_hits")}
        if hit:
            where = "; ".join(f"{k}: " + ", ".join(
                f"{h['joint']} at its {h['side']} limit from t = {h['first_time_s']:.2f} s"
                for h in v) for k, v in hit.items())
            c = {**c, "verdict": NOT_REPRODUCED,
                 "why": f"void: the run(s) it rests on stopped at a joint limit ({where}), so "
                        "the motion the comparison needs was not performed; criterion was: "
                        + c["why"]}
        out.append(c)

    rows = sc.paper.get("rows", {})
    tab = sc.paper.get("table")
    P, R = "mean_position_error_mm", "mean_orientation_error_deg"
    MP, MR = "max_position_error_mm", "max_orientation_error_deg"

    def paper_of(name, i):
        return rows[name][i] if name in rows else None

    if tab == "5.1":
        m, a = _col(cases, "manual", R), _col(cases, "autonomous", R)
        add(("manual", "autonomous"), claim(
            "Translational VF: autonomous compensation keeps the orientation error below manual "
            "compensation (Table 5.1)",
            {"manual_deg": paper_of("manual", 1), "autonomous_deg": paper_of("autonomous", 1)},
            {"manual_deg": m, "autonomous_deg": a}, a < 0.5 * m,
            "mean ‖e_Vr‖ (eq. 5.31) of autonomous < 0.5 × manual's (thesis: 0.24×)"))
        pm, pa = _col(cases, "manual", P), _col(cases, "autonomous", P)
        add(("manual", "autonomous"), claim(
            "Translational VF: manual and autonomous compensation give position errors of the "
            "same order (Table 5.1)",
            {"manual_mm": paper_of("manual", 0), "autonomous_mm": paper_of("autonomous", 0)},
            {"manual_mm": pm, "autonomous_mm": pa}, 1 / 3 <= pm / max(pa, 1e-12) <= 3,
            "ratio of the mean ‖e_Vp‖ within [1/3, 3] (thesis: 0.99)"))
    elif tab == "5.2":
        pm, pa, pn = (_col(cases, k, P) for k in ("manual", "autonomous", "none"))
        add(("none", "manual", "autonomous"), claim(
            "Rotational VF: autonomous compensation reduces the position error that manual "
            "compensation leaves (Table 5.2)",
            {"none_mm": paper_of("none", 0), "manual_mm": paper_of("manual", 0),
             "autonomous_mm": paper_of("autonomous", 0)},
            {"none_mm": pn, "manual_mm": pm, "autonomous_mm": pa}, pa < 0.5 * pm,
            "mean ‖e_Vp‖ of autonomous < 0.5 × manual's (thesis: 0.12×)"))
        rm, ra, rn = (_col(cases, k, R) for k in ("manual", "autonomous", "none"))
        add(("none", "manual", "autonomous"), claim(
            "Rotational VF: manual and autonomous compensation both reduce the orientation "
            "error below no compensation (Table 5.2)",
            {"none_deg": paper_of("none", 1), "manual_deg": paper_of("manual", 1),
             "autonomous_deg": paper_of("autonomous", 1)},
            {"none_deg": rn, "manual_deg": rm, "autonomous_deg": ra},
            rm < 0.5 * rn and ra < 0.5 * rn,
            "mean ‖e_Vr‖ of manual and of autonomous each < 0.5 × none's"))
    elif tab == "5.3":
        pm, pa = _col(cases, "manual", P), _col(cases, "autonomous", P)
        rm, ra = _col(cases, "manual", R), _col(cases, "autonomous", R)
        add(("manual", "autonomous"), claim(
            f"Reference trajectory ({sc.name}): the error is smaller with autonomous "
            "compensation (Table 5.3)",
            {"manual": rows.get("manual"), "autonomous": rows.get("autonomous")},
            {"manual": [pm, rm], "autonomous": [pa, ra]}, pa < pm and ra < rm,
            "mean ‖e_Vp‖ and mean ‖e_Vr‖ of autonomous both below manual's"))
    elif tab == "5.9.1":
        names = sorted(cases, key=lambda k: cases[k]["k_d"] if cases[k]["compensation"]
                       != "none" else -1)
        pos = [_col(cases, k, P) for k in names]
        manual = [k for k in names if cases[k]["compensation"] != "none"]
        ori = [_col(cases, k, R) for k in manual]
        add(names, claim(
            "Manual compensation: a larger k_d compensates the 6 mm position offset faster "
            "(§5.9.1, Fig. 5.16)", "qualitative (figures only)",
            dict(zip(names, pos)), all(b < a for a, b in zip(pos, pos[1:])),
            "mean ‖e_Vp‖ falls strictly with k_d (none = k_d 0 first)"))
        add(manual, claim(
            "Manual compensation: the orientation error is not influenced by k_d during a "
            "translation (§5.9.1, Fig. 5.15)", "qualitative (figures only)",
            dict(zip(manual, ori)), max(ori) <= 1.5 * min(ori) + 1e-3,
            "mean ‖e_Vr‖ of every k_d > 0 within a factor 1.5 (+0.001°) of each other"))
    elif tab in ("6.1", "6.2"):
        d, a = _col(cases, "dls", MP), _col(cases, "adjoint", MP)
        where = "passing through" if tab == "6.1" else "passing near"
        add(("dls", "adjoint"), claim(
            f"Wrist singularity, {where}: the adjoint Jacobian's maximum position error is well "
            f"below DLS's (Table {tab})",
            {"dls_mm": paper_of("dls", 0), "adjoint_mm": paper_of("adjoint", 0)},
            {"dls_mm": d, "adjoint_mm": a}, a < 0.5 * d,
            f"max ‖e_Vp‖ of adjoint < 0.5 × DLS's (thesis: "
            f"{paper_of('adjoint', 0) / paper_of('dls', 0):.2f}×)" if rows else
            "max ‖e_Vp‖ of adjoint < 0.5 × DLS's"))
        d, a = _col(cases, "dls", MR), _col(cases, "adjoint", MR)
        add(("dls", "adjoint"), claim(
            f"Wrist singularity, {where}: the adjoint Jacobian's maximum orientation error is "
            f"below DLS's (Table {tab})",
            {"dls_deg": paper_of("dls", 2), "adjoint_deg": paper_of("adjoint", 2)},
            {"dls_deg": d, "adjoint_deg": a}, a < d, "max ‖e_Vr‖ of adjoint < DLS's"))
    elif tab == "6.5.2":
        d, a = _col(cases, "dls", MP), _col(cases, "adjoint", MP)
        dr, ar = _col(cases, "dls", MR), _col(cases, "adjoint", MR)
        add(("dls", "adjoint"), claim(
            "Escaping the wrist singularity along the singular direction: DLS deviates, the "
            "adjoint Jacobian escapes by self-motion without significant deviation (§6.5.2)",
            {"dls": [7.9, 24.0], "adjoint": [0.86, 0.36]},
            {"dls": [d, dr], "adjoint": [a, ar],
             "adjoint_type_A_cycles": cases["adjoint"]["relations"]["type_A"],
             "adjoint_type_B_cycles": cases["adjoint"]["relations"]["type_B"],
             "tcp_range_mm": {k: [round(v, 2) for v in cases[k]["tcp_range_mm"]]
                              for k in ("dls", "adjoint")}},
            a < 0.5 * d and ar < 0.5 * dr,
            "max ‖e_Vp‖ and max ‖e_Vr‖ of adjoint each < 0.5 × DLS's (thesis: 0.11×, 0.015×)"))
    elif tab == "echo_spin":
        for name, m in cases.items():
            add((name,), claim(
                f"Tele-echography ({name}): the probe turns about its axis at the window while "
                "the contact point stays there", "not in the thesis (our use of §5.8.3)",
                {"rotation_range_deg": round(m["rotation_range_deg"], 2),
                 "max_contact_drift_mm": round(m["max_contact_drift_mm"], 4)},
                m["max_contact_drift_mm"] < 1.0 and m["rotation_range_deg"] > 30,
                "contact point within 1 mm of the window and at least 30° of spin"))
    elif tab == "echo_cone":
        phi = sc.fixture.number("half_angle_deg")
        for name, m in cases.items():
            add((name,), claim(
                f"Tele-echography ({name}): the probe tilt about the window's direction to the "
                f"heart stays inside the {phi:g}° cone", "not in the thesis (our use of §5.8.6)",
                {"max_tilt_deg": round(m["max_tilt_from_heart_axis_deg"], 3),
                 "max_contact_drift_mm": round(m["max_contact_drift_mm"], 4)},
                m["max_tilt_from_heart_axis_deg"] <= phi + 0.5
                and m["max_contact_drift_mm"] < 1.0,
                f"max tilt <= φ + 0.5° = {phi + 0.5:g}° and contact within 1 mm of the window"))
    if sc.duration >= 60.0 and sc.kind == "admittance":
        walls = {k: round(m["wall_time_s"], 4) for k, m in cases.items()}
        out.append(claim(
            "A 60 s admittance run simulates in <= 1 s (the simulator's speed target)", "<= 1 s",
            {"simulated_s": sc.duration, "wall_s": walls}, max(walls.values()) <= 1.0,
            "wall time of the compiled loop (after JIT compilation; numba cache on disk) "
            "for every case <= 1 s"))
    return out


def write_figures(out: Path, sc, runs: dict) -> None:
    """Positions, errors and joint velocities of every case (PNG, dpi 100).

    Args:
        out: Results folder.
        sc: The scenario.
        runs: Case name → trajectory.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for name, tr in runs.items():
        for i, lab in enumerate("xyz"):
            ax[i].plot(tr.t, tr.x[:, i] * 1e3, label=name, lw=0.9)
            ax[i].set_ylabel(f"{lab} [mm]")
    ax[0].legend(fontsize=7)
    ax[0].set_title(f"{sc.name}: TCP position (base frame)")
    ax[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "positions.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for name, tr in runs.items():
        ax[0].plot(tr.t, np.linalg.norm(tr.e_V[:, :3], axis=1) * 1e3, label=name, lw=0.9)
        ax[1].plot(tr.t, np.degrees(np.linalg.norm(tr.e_V[:, 3:], axis=1)), label=name, lw=0.9)
    ax[0].set_ylabel("‖e_Vp‖ [mm]")
    ax[1].set_ylabel("‖e_Vr‖ [deg]")
    ax[0].legend(fontsize=7)
    ax[0].set_title(f"{sc.name}: error across U (thesis eq. 5.31)")
    ax[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "errors.png", dpi=100)
    plt.close(fig)

    n = len(runs)
    fig, ax = plt.subplots(n, 1, figsize=(7, 2.2 * n + 0.6), sharex=True, squeeze=False)
    for k, (name, tr) in enumerate(runs.items()):
        for j, jn in enumerate(tr.joint_names):
            ax[k, 0].plot(tr.t, np.degrees(tr.dq[:, j]), label=jn, lw=0.8)
        ax[k, 0].set_ylabel(f"{name}\nq̇ [deg/s]")
    ax[0, 0].legend(fontsize=6, ncol=6)
    ax[0, 0].set_title(f"{sc.name}: joint velocities")
    ax[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "joint_velocities.png", dpi=100)
    plt.close(fig)


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _hits(m: dict) -> str:
    hits = m.get("joint_limit_hits") or []
    if not hits:
        return "none"
    return ", ".join(f"{h['joint']} {h['side']} from {h['first_time_s']:.2f} s" for h in hits)


def write_report(out: Path, sc, metrics: dict) -> None:
    """``report.md``: setup, the thesis' table beside ours, the claims.

    Args:
        out: Results folder.
        sc: The scenario.
        metrics: The scenario's metrics (with claims).
    """
    cases = metrics["cases"]
    lines = [f"# {sc.title}", "", f"Scenario `{sc.path.relative_to(sc.path.parents[2])}` "
             f"(kind `{sc.kind}`), source: {sc.source}.", "",
             f"Robot `{metrics['robot']}`, TCP `{sc.tcp}`, start q₀ = "
             f"{np.round(metrics['q0_deg'], 2).tolist()}°, {sc.duration:g} s at "
             f"{sc.rate:g} Hz, inner loop: first-order lag τ = {sc.lag:g} s with velocity limits "
             f"{np.round(metrics['velocity_limits_deg_s'], 1).tolist()} °/s "
             f"({sc.velocity_limits_source}). Simulator: {metrics['simulator']}.", ""]
    if sc.notes:
        lines += [sc.notes.strip(), ""]
    cols = sc.paper.get("columns") or list(COLUMN_KEYS)
    rows = sc.paper.get("rows", {})
    tab = sc.paper.get("table", "")
    lines += [f"## Table {tab} layout: thesis beside ours" if tab else "## Errors", ""]
    head = "| case | " + " | ".join(f"{c} thesis | {c} ours" for c in cols) + " |"
    lines += [head, "|" + "---|" * (1 + 2 * len(cols))]
    for name, m in cases.items():
        paper = rows.get(name, [None] * len(cols))
        cells = []
        for c, pv in zip(cols, paper):
            key = COLUMN_KEYS.get(c)
            cells += [_fmt(pv), _fmt(m[key]) if key else "–"]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    if sc.paper.get("note"):
        lines += ["", sc.paper["note"]]
    lines += ["", "## Per case", "", "| case | compensation | inversion | mean e_p mm | max e_p mm "
              "| mean e_r deg | max e_r deg | wall s | min abs s5 | relations (reg/restr/A/B) | "
              "joint-limit hits |", "|" + "---|" * 11]
    for name, m in cases.items():
        r = m["relations"]
        lines.append(
            f"| {name} | {m['compensation']} | {m['inversion']} | "
            f"{m['mean_position_error_mm']:.4f} | {m['max_position_error_mm']:.4f} | "
            f"{m['mean_orientation_error_deg']:.4f} | {m['max_orientation_error_deg']:.4f} | "
            f"{m['wall_time_s']:.3f} | {m['min_abs_s5']:.2e} | "
            f"{r['regular']}/{r['restricted']}/{r['type_A']}/{r['type_B']} | "
            f"{_hits(m)} |")
    lines += ["", "## Claims", ""]
    for c in metrics["claims"]:
        lines.append(f"- **{c['verdict']}** — {c['claim']}. Thesis: {c['paper']}; ours: "
                     f"{c['ours']}. Criterion: {c['why']}.")
    lines += ["", "Figures: `positions.png`, `errors.png`, `joint_velocities.png`.", ""]
    text = "\n".join(lines)
    tmp = out / "report.md.tmp"
    tmp.write_text(text)
    tmp.replace(out / "report.md")


__all__ = ["claim", "claims_for", "write_figures", "write_report"]
