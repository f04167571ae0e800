"""Simulation commands: ``simulate`` (a scenario of ``studies/sim/`` on the chosen design)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from optdesign.cli.arguments import Command


def _simulate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="a scenario of studies/sim/ (its 'family' says which "
                   "simulator runs it: 'torque', e.g. line_redundant, line_decoupled, "
                   "self_rotation, examination (the Panda on its axis), examination_ur5, "
                   "examination_ur5p1; 'admittance', the cooperative_* ones) or a "
                   "path to one")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default results/sim/<scenario>); a torque "
                        "scenario keeps its plant's meshes in DIR/../meshes, shared by the "
                        "scenarios beside it")
    p.add_argument("--force", action="store_true",
                   help="replace the results of an earlier run of the scenario in the folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--dry-run", action="store_true",
                   help="validate the scenario and print its size only")


#: What a scenario run writes into its folder (replaced only with ``--force``).
OUTPUTS = ("trajectory.npz", "metrics.json", "provenance.json", "report.md", "cases", "*.png")


def _steps(scenario) -> tuple[int, int]:
    """``(simulated steps of all cases, the notice threshold)`` of a scenario of either kind."""
    if hasattr(scenario, "timestep"):  # torque family: plant steps
        from optdesign.sim.torque.scenario import NOTICE_STEPS

        per_case = scenario.duration / scenario.timestep
    else:  # admittance family: control steps
        from optdesign.sim.admittance.scenario import NOTICE_STEPS

        per_case = scenario.duration * scenario.rate
    return int(math.ceil(per_case)) * len(scenario.cases), NOTICE_STEPS


def _simulate(args) -> int:
    from optdesign.results_format.output import claim_output, plain_name
    from optdesign.sim.results import results_dir
    from optdesign.sim.runner import run_scenario
    from optdesign.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    # the scenario's and its cases' names become folder names of the output
    plain_name(scenario.name, scenario.path, "name", "scenario name")
    for i, case in enumerate(scenario.cases):
        plain_name(case.name, scenario.path, f"cases[{i}].name", "case name")
    steps, notice = _steps(scenario)
    if args.dry_run:
        n = len(scenario.cases)
        print(f"{scenario.name}: {n} case{'s' if n != 1 else ''}, {steps:,} simulated steps in all")
        return 0
    if steps > notice:
        print(f"note: {scenario.name} is a large run: {steps:,} simulated steps (more than "
              f"{notice:,})", file=sys.stderr)
    out = Path(args.out) if args.out else results_dir(scenario.name)
    with claim_output(out, force=args.force, whole=False, outputs=OUTPUTS):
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
