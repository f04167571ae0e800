"""``optdesign collide RESULTS_DIR``: collision verification of a results folder.

The work is :func:`optdesign.collision.results.verify_results`.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

from optdesign.cli.arguments import (
    Command,
    add_lift,
    add_results_dir,
    add_robots,
    add_workers,
    float_in,
    int_in,
)
from optdesign.collision.settings import DEFAULT_LIFT, LINK_SHAPES, CheckSettings


def _args(p: argparse.ArgumentParser) -> None:
    d = CheckSettings()
    add_results_dir(p, "folder with the study's <robot>.json records")
    add_lift(p)
    p.add_argument("--no-plan", action="store_true",
                   help="do not plan: moves whose straight path is in contact fail")
    p.add_argument("--plan-time", type=float_in(1e-3, 3600.0), default=d.plan_time,
                   help=f"wall-time cap of one planning query [s] (default {d.plan_time})")
    p.add_argument("--plan-checks", type=int_in(1, 10**8), default=d.plan_checks,
                   help=f"motion checks allowed per planning query (default {d.plan_checks})")
    p.add_argument("--plan-budget", type=float_in(0.0, 86_400.0), default=d.plan_budget,
                   help=f"planning time per robot after which no query starts [s] "
                        f"(default {d.plan_budget})")
    p.add_argument("--plan-seed", type=int_in(0, 2**31 - 1), default=d.plan_seed,
                   help=f"OMPL seed of the first query (default {d.plan_seed})")
    p.add_argument("--sequence", nargs="+", metavar="POINT",
                   help="point names of an examination sequence: check consecutive "
                        "transitions only (default: every pair)")
    p.add_argument("--contact-length", type=float_in(0.0, 1.0), default=d.contact_length,
                   help=f"probe contact zone not checked against the chest [m] "
                        f"(default {d.contact_length})")
    p.add_argument("--probe-radius", type=float_in(0.0, 1.0), default=d.probe_radius,
                   help=f"probe body radius [m] (default {d.probe_radius})")
    p.add_argument("--joint-step-deg", type=float_in(1e-3, 90.0),
                   default=math.degrees(d.joint_step),
                   help="largest joint step between path samples [deg] (default 1)")
    p.add_argument("--link-shapes", choices=LINK_SHAPES, default=d.link_shapes,
                   help="convex slab covers confirmed on the meshes, or BVH meshes only")
    add_workers(p, what="processes")
    p.add_argument("--patient", help="patient name or file replacing the records'")
    add_robots(p, help="robot names (default: every record)")
    p.add_argument("--out", help="output folder (default: RESULTS_DIR)")
    p.add_argument("--force", action="store_true",
                   help="replace the collision verification already in the output folder")
    p.add_argument("--no-plot", action="store_true", help="skip the tightest-target figures")


def _collide(args) -> int:
    settings = replace(CheckSettings(), contact_length=args.contact_length,
                       probe_radius=args.probe_radius,
                       joint_step=math.radians(args.joint_step_deg),
                       link_shapes=args.link_shapes, workers=args.workers,
                       plan_time=args.plan_time, plan_checks=args.plan_checks,
                       plan_budget=args.plan_budget, plan_seed=args.plan_seed)
    cmd = "optdesign collide " + " ".join(
        [args.results_dir] + [f"--{k} {v}" for k, v in (
            ("lift", None if args.lift == DEFAULT_LIFT else args.lift),
            ("sequence", " ".join(args.sequence) if args.sequence else None),
            ("robots", " ".join(args.robots) if args.robots else None)) if v is not None]
        + (["--no-plan"] if args.no_plan else []))
    from optdesign.collision.results import OUTPUTS, verify_results
    from optdesign.results_format.output import claim_output

    # by default the reports go beside the records read, in a folder that may be made by hand
    with claim_output(args.out or args.results_dir, force=args.force, whole=False,
                      outputs=OUTPUTS, beside_input=args.out is None):
        verify_results(args.results_dir, lift=args.lift, plan=not args.no_plan,
                       sequence=args.sequence, settings=settings, patient=args.patient,
                       robots=args.robots, out_dir=args.out, plot=not args.no_plot,
                       command_line=cmd)
    return 0


COMMANDS = (
    Command("collide", "collision verification (FCL) of every configuration and transition "
            "of the robots in RESULTS_DIR", _args, _collide),
)
