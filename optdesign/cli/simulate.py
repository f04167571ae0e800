"""Simulation commands: ``simulate`` (a scenario of ``studies/sim/`` on the chosen design)."""

from __future__ import annotations

import argparse

from optdesign.cli.arguments import Command


def _simulate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="a scenario of studies/sim/ (its 'family' says which "
                   "simulator runs it: 'torque', e.g. line_redundant, line_decoupled, "
                   "self_rotation, examination (the Panda on its axis), examination_ur5, "
                   "examination_ur5p1; 'admittance', the cooperative_* ones) or a "
                   "path to one")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default results/sim/<scenario>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _simulate(args) -> int:
    from pathlib import Path

    from optdesign.sim.results import results_dir
    from optdesign.sim.runner import run_scenario
    from optdesign.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    out = Path(args.out) if args.out else results_dir(scenario.name)
    metrics = run_scenario(scenario, out, progress=not args.no_progress)
    for c in metrics["claims"]:
        print(f"{c['verdict']:>15}: {c['claim']}")
    print(f"wrote {out}/report.md, metrics.json, trajectory.npz and figures")
    return 0


COMMANDS = (
    Command("simulate", "run a scenario (studies/sim/*.toml) on the chosen design with the "
            "simulator of its family (torque: MuJoCo plant from the exported MJCF, Pinocchio "
            "controller model; admittance: velocity-level kinematic model); writes "
            "trajectory.npz, metrics.json (claims of the paper), figures and report.md",
            _simulate_args, _simulate),
)
