"""``report.md`` of a torque scenario: claims table, per-case numbers, figures."""

from __future__ import annotations

import json
from pathlib import Path

from optdesign.sim.results import write_text


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}: {_fmt(x)}" for k, x in v.items())
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _gains(g: dict) -> list[str]:
    ours, paper = g["ours"], g["paper_000"]
    rows = [("K_p (x, y, z [N/m]; rotations [N m/rad])", paper["K_p"], ours["K_p"]),
            ("K_d", paper["K_d"], f"{_fmt(ours['K_d_factor'])} √K_p"),
            ("K_p,null", paper["K_p_null"], ours["K_p_null"]),
            ("K_d,null", paper["K_d_null"], f"{_fmt(ours['K_d_null_factor'])} √K_p,null"),
            ("damping of eq. 3", "−K_d ẋ", ours["damping"]),
            ("force along the probe axis", paper["force"], _fmt(ours["force"]))]
    out = ["", "## Gains: paper 000 and ours", "", "| gain | paper 000 §3.3 | ours |",
           "|---|---|---|"]
    return out + [f"| {k} | {_fmt(p)} | {_fmt(o)} |" for k, p, o in rows]


def _windows(name: str, m: dict) -> list[str]:
    """The examination's presses, one row per window, with the target's clearances."""
    depth = m.get("skin_depth_at_force_mm")
    lines = [f"### `{name}`: the presses", "",
             "Tilt and clearances are the target configuration's as `optdesign collide` "
             "verified it (FCL, before the press). Pressed with the full force the probe "
             f"sinks {depth:.0f} mm into the skin along its axis, so a bracket closer to the "
             "chest than that at the target meets it during the press." if depth else "", "",
             "| window | probe tilt [°] | bracket clearance [mm] | arm clearance [mm] | "
             "settling [s] | push, last 1 s [N] | push at first contact [N] | "
             "contacts in the press [s] | accepted |", "|---|---|---|---|---|---|---|---|---|"]
    for w in m["windows"]:
        pairs = ", ".join(f"{p} ({t:g})" for p, t in (w.get("link_contact_pairs") or {}).items())
        first = w.get("push_at_first_link_contact_N")
        settle = w["settling_time_s"]
        lines.append(
            f"| {w['window']} | {_fmt(w.get('probe_tilt_deg', '–'))} | "
            f"{_fmt(w.get('bracket_clearance_mm', '–'))} | "
            f"{_fmt(w.get('arm_clearance_mm', '–'))} | "
            f"{'–' if settle is None else f'{settle:.2f}'} | "
            f"{w['push_mean_N']:.2f} | {'–' if first is None else f'{first:.1f}'} | "
            f"{pairs or 'none'} | {'yes' if w['accepted'] else 'no'} |")
    return lines + [""]


def write_report(out: Path, metrics: dict, figures: list[str]) -> Path:
    """Write ``out/report.md`` from ``metrics`` (as in ``metrics.json``)."""
    sc = metrics["scenario"]
    lines = [f"# Control scenario `{sc['name']}`", "", sc.get("title", ""), "",
             f"Source: {sc.get('source', '')}. Design: `{sc['design']}` on `{sc['robot']}`. "
             f"Produced by `optdesign simulate {sc['name']}`; the plant (MuJoCo) and the "
             "controller's model (Pinocchio) are in `plant/`.", "",
             "## Claims of the paper", "",
             "| claim | paper | ours | verdict | why |", "|---|---|---|---|---|"]
    for c in metrics["claims"]:
        lines.append(f"| {c['claim']} | {_fmt(c['paper'])} | {_fmt(c['ours'])} | "
                     f"**{c['verdict']}** | {c['why']} |")
    if "gains" in metrics:
        lines += _gains(metrics["gains"])
    lines += ["", "## Cases", ""]
    for name, m in metrics["cases"].items():
        if m.get("windows"):
            lines += _windows(name, m)
        short = {k: v for k, v in m.items() if k not in ("manipulability",)}
        lines += [f"### `{name}`", "", "```json", json.dumps(short, indent=1, default=str),
                  "```", ""]
    every = metrics.get("stored_every_steps", 1)
    lines += ["## Run", "", f"Simulated {metrics['simulated_s']:.1f} s per case at 1 kHz "
              f"(metrics on every step; `trajectory.npz` keeps every {every}. step); wall "
              + ", ".join(f"{k} {v:.1f} s" for k, v in metrics["wall_s"].items())
              + (f" (set-up {metrics['setup_s']:.1f} s)" if "setup_s" in metrics else "")
              + ".", ""]
    lines += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    return write_text(out / "report.md", "\n".join(lines))
