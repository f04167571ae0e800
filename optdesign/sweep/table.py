"""The sweep's table (``table.csv``, ``table.md``) and plots against the swept parameters.

One line per cell and robot: the cell's parameters, the robot, the final method, the design
variables, M, ε, the largest κ at the optimum, feasibility, the collision verdict (targets
and transitions free) and the cell's wall time; a failing cell has its error instead.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from optdesign.config import load_toml

DESIGN_KEYS = ("x_s", "y_s", "z_s", "x_G", "y_G", "z_G", "beta")
#: Columns that measure the run, not its result (left out when tables are compared).
WALL_CLOCK_COLUMNS = ("wall_s",)


def robot_order(sweep) -> list[str]:
    """The cells' robots in the study's order (the sweep's ``[fixed] robots``, else the base's).

    A row read back from ``row.json`` (a resumed sweep) has its robots in key order, a row
    just computed in the study's; the table lists them in the study's order either way.
    """
    return list(sweep.fixed.get("robots") or load_toml(sweep.base).get("robots", []))


def table_lines(sweep, rows: list[dict]) -> tuple[list[str], list[dict]]:
    """``(columns, lines)`` of the table, each cell's robots in the base study's order."""
    params = [k for a in sweep.axes for k in a.keys]
    cols = ["cell", *params, "robot", "method", *DESIGN_KEYS, "M", "epsilon", "kappa_max",
            "feasible", "collision_free", "targets_free", "transitions_free", "wall_s", "error"]
    order = robot_order(sweep)
    lines = []
    for r in rows:
        base = {"cell": r["cell"], **{k: _plain(r["params"].get(k)) for k in params},
                "wall_s": round(r.get("wall_s", 0.0), 1), "error": r.get("error") or ""}
        if not r.get("robots"):
            lines.append(base)
            continue
        for name in sorted(r["robots"], key=lambda n: (order.index(n) if n in order
                                                        else len(order), n)):
            v = r["robots"][name]
            line = dict(base, robot=name, method=v["method"], M=v["M"], epsilon=v["epsilon"],
                        kappa_max=v["kappa_max"], feasible=v["feasible"],
                        collision_free=v["collision_free"], targets_free=v["targets_free"],
                        transitions_free=v["transitions_free"])
            line.update({k: v["design"].get(k) for k in DESIGN_KEYS})
            lines.append(line)
    return cols, lines


def _plain(v):
    return "|".join(map(str, v)) if isinstance(v, list) else v


def csv_text(sweep, rows: list[dict]) -> str:
    """The text of ``table.csv``."""
    cols, lines = table_lines(sweep, rows)
    buf = io.StringIO()
    w = csv.DictWriter(buf, cols, lineterminator="\n")
    w.writeheader()
    for line in lines:
        w.writerow({k: ("" if line.get(k) is None else line.get(k)) for k in cols})
    return buf.getvalue()


def _fmt(v) -> str:
    if v is None or v == "":
        return "–"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def markdown_text(sweep, rows: list[dict]) -> str:
    """The text of ``table.md``."""
    cols, lines = table_lines(sweep, rows)
    shown = [c for c in cols if c not in ("error",)] + (["error"] if any(
        line.get("error") for line in lines) else [])
    out = [f"# Sweep `{sweep.name}`", "", sweep.description, "",
           f"Base study `{Path(sweep.base).name}`; {len(rows)} cells; produced by "
           f"`optdesign sweep {sweep.name}`. M in the study's units (not scaled); the "
           "optimum of each cell carries the seed dependence measured in "
           "`results/bench/robustness.md`.", "",
           "| " + " | ".join(shown) + " |", "|" + "---|" * len(shown)]
    for line in lines:
        out.append("| " + " | ".join(_fmt(line.get(c)) for c in shown) + " |")
    return "\n".join(out) + "\n"


def write_table(sweep, rows: list[dict], out: Path) -> list[Path]:
    """Write ``table.csv``, ``table.md`` and the plots into ``out``."""
    out = Path(out)
    files = []
    for name, text in (("table.csv", csv_text(sweep, rows)),
                       ("table.md", markdown_text(sweep, rows))):
        tmp = out / (name + ".tmp")
        tmp.write_text(text)
        os.replace(tmp, out / name)
        files.append(out / name)
    files += _plots(sweep, rows, out)
    return files


def _plots(sweep, rows, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, lines = table_lines(sweep, rows)
    robots = sorted({line["robot"] for line in lines if line.get("robot")})
    files = []
    for axis in sweep.axes:
        key = axis.keys[0]
        xs = [line.get(key) for line in lines]
        if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in xs):
            continue  # plotted against numeric parameters only
        quantities = ["M", *DESIGN_KEYS]
        fig, axes = plt.subplots(2, 4, figsize=(13, 6))
        for ax, q in zip(axes.ravel(), quantities, strict=True):
            for robot in robots:
                pts = sorted((line[key], line[q]) for line in lines
                             if line.get("robot") == robot and line.get(q) is not None)
                if pts:
                    ax.plot(*zip(*pts, strict=True), "o-", label=robot)
            ax.set_xlabel(key)
            ax.set_title(q)
            if q == "M":
                ax.set_yscale("log")
        axes.ravel()[0].legend(fontsize=7)
        fig.suptitle(f"Sweep {sweep.name}: optimum against {key}")
        fig.tight_layout()
        path = out / f"sweep_{key.replace('.', '_')}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        files.append(path)
    return files
