"""Simulation commands: ``simulate`` (issue 13: control modes of the chosen design)."""

from __future__ import annotations

import argparse
from pathlib import Path

from optdesign.cli.arguments import Command


def _simulate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="a scenario of studies/control/ (simulator I: "
                   "line_redundant, line_decoupled, self_rotation, examination; simulator II: "
                   "cooperative_*) or a path to one")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default results/control/<scenario>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


#: Scenario kinds of control simulator II (issue 14, :mod:`optdesign.cooperative`).
COOPERATIVE_KINDS = ("admittance", "singularity")


def _kind(name: str) -> str | None:
    """The ``kind`` of a scenario file, or None when it cannot be read (the loader says why)."""
    from optdesign.config import data_dir, load_toml
    from optdesign.errors import ConfigError

    p = Path(name)
    if not name.endswith(".toml") and "/" not in name:
        p = data_dir("studies") / "control" / f"{name}.toml"
    try:
        return load_toml(p).get("kind") if p.is_file() else None
    except ConfigError:
        return None


def _simulate(args) -> int:
    from optdesign.config import project_dir

    if _kind(args.scenario) in COOPERATIVE_KINDS:
        from optdesign.cooperative.runner import run_scenario
        from optdesign.cooperative.scenario import load_scenario
    else:
        from optdesign.control.runner import run_scenario
        from optdesign.control.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    out = Path(args.out) if args.out else project_dir() / "results" / "control" / scenario.name
    metrics = run_scenario(scenario, out, progress=not args.no_progress)
    for c in metrics["claims"]:
        print(f"{c['verdict']:>15}: {c['claim']}")
    print(f"wrote {out}/report.md, metrics.json, trajectory.npz and figures")
    return 0


COMMANDS = (
    Command("simulate", "run a control scenario (studies/control/*.toml) on the chosen design: "
            "MuJoCo plant from the exported MJCF, Pinocchio controller model; writes "
            "trajectory.npz, metrics.json (claims of the paper), figures and report.md",
            _simulate_args, _simulate),
)
