"""Export commands: ``export`` (the chosen design as a URDF and an MJCF scene)."""

from __future__ import annotations

import argparse

from optdesign.cli.arguments import Command, add_results_dir


def _export_args(p: argparse.ArgumentParser) -> None:
    add_results_dir(p, "folder with the study's <robot>.json records")
    p.add_argument("--robot", required=True, help="the record to export (ur5, ur5p1, panda, …)")
    p.add_argument("--format", nargs="+", choices=("urdf", "mjcf"), default=["urdf", "mjcf"],
                   help="urdf and/or mjcf (the MuJoCo scene: patient, table, motors, "
                        "keyframes); default both")
    p.add_argument("--out", metavar="DIR", help="output folder (default RESULTS_DIR/export_R)")
    p.add_argument("--force", action="store_true",
                   help="replace the files of an earlier export in the output folder")


def _export(args) -> int:
    from optdesign.export import export_record

    command = " ".join(["optdesign export", args.results_dir, "--robot", args.robot, "--format",
                        *args.format] + (["--out", args.out] if args.out else []))
    for f in export_record(args.results_dir, args.robot, args.out, tuple(args.format),
                           force=args.force, command=command):
        print(f"wrote {f}")
    return 0


COMMANDS = (
    Command("export", "write a stored optimum as a URDF (DH kinematics of the study, meshes, "
            "end-effector of the design, probe_tip at C), an MJCF scene and "
            "configurations.json",
            _export_args, _export),
)
