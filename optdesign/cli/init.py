"""``optdesign init DIR``: a starter project folder — one study, one URDF robot, a README.

The study inherits the default study (``base = "filippeschi2021"``) and states only its
name and its robot; the robot is the UFactory xArm7 read from the URDF and SRDF of the
installed example-robot-data package, a 7-joint arm the package does not ship. Run from that
folder, ``optdesign run my_study`` finds both by name (the current folder's ``studies/`` and
``robots/`` come before the shipped ones) and writes ``results/my_study`` there.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from optdesign.cli.arguments import Command
from optdesign.errors import InputError

#: Name of the starter study (its file is ``studies/<name>.toml``).
STUDY = "my_study"
#: Name of the starter robot (its file is ``robots/<name>.toml``).
ROBOT = "xarm7"

STUDY_TEXT = f'''\
# A study of this project: the default study (the shipped studies/filippeschi2021.toml:
# the paper's problem with the collision-free requirement) on this project's robot. A study
# with a base states only what differs from it, plus its own name; every other key
# (patient, bounds, weights, solvers, methods) is the base's.
#
# Run from this folder:   optdesign run {STUDY}
# Results:                results/{STUDY}/ in this folder (`output` to put them elsewhere;
#                         a relative path is taken against the current folder)
base = "filippeschi2021"
name = "{STUDY}"
description = "The default study on the xArm7 of this project's robots/"
robots = ["{ROBOT}"]     # a name in robots/ here (then the shipped ones), or a path to a file
'''

ROBOT_TEXT = f'''\
# UFactory xArm7, read from the URDF of the example-robot-data package (installed with
# optdesign, not one of the robots it ships). The chain runs from `link_base` (our base
# frame) to `link_eef` (the flange: the tool is mounted on it, z out of it); joints, limits
# and efforts are the URDF's, the collision meshes its own. The SRDF's
# <disable_collisions> pairs are the link pairs the self-collision check leaves out.
#
# A URDF of your own: `file = "urdf/my_arm.urdf"` (relative to this file), meshes relative
# to the URDF or `package://example-robot-data/robots/...`. Joints of type continuous are
# taken as revolute joints of range ±2π; every moving joint needs its <limit effort>.
name = "{ROBOT}"
title = "UFactory xArm7 from its URDF, rigid end-effector (design x_A)"
convention = "urdf"
source = "example-robot-data xarm_description/urdf/xarm7.urdf and srdf/xarm7.srdf"

[urdf]
file = "example-robot-data:xarm_description/urdf/xarm7.urdf"
srdf = "example-robot-data:xarm_description/srdf/xarm7.srdf"   # optional
base_link = "link_base"
flange_link = "link_eef"

[design]
# The end-effector's design variables and their default values (lengths in m, angles in
# rad): G = (x_G, y_G, z_G) from the flange, the probe tilted by beta about x.
x_G = 0.0
y_G = 0.0
z_G = 0.1
beta = 0.0

[tool]
# The probe transform: Rx(beta) and G from the flange; the contact point C is
# `contact_offset` beyond G along the probe axis.
x = "x_G"
y = "y_G"
z = "z_G"
beta = "beta"
contact_offset = 0.04

[index]
# κ is computed with the linear Jacobian rows divided by the characteristic length L.
# The bound κ̃ is the shipped robots' 60: `optdesign kappa robots/{ROBOT}.toml` prints the
# median κ near the wrist alignment of joint 6 (about 25 at 5°: a redundant arm's single-joint
# alignment is not singular, as for the Panda).
approach_joint = 6
length_scale = 0.5
kappa_max = 60.0
'''

README_TEXT = f'''\
# An optdesign project

- `studies/{STUDY}.toml` — a study: the default one (`base = "filippeschi2021"`) on
  this project's robot.
- `robots/{ROBOT}.toml` — the robot, read from a URDF (here one of example-robot-data).
- `results/` — written by `optdesign run` (created on the first run).

Run from this folder:

    optdesign robots robots/{ROBOT}.toml      # the chain read from the URDF
    optdesign run {STUDY}                       # → results/{STUDY}/
    optdesign check results/{STUDY}             # recompute the stored optimum
    optdesign collide results/{STUDY}           # the collision verification again

Names are looked up here first (`studies/`, `robots/`, `patient/` of the current folder),
then in the data shipped with optdesign, so `base = "filippeschi2021"` and
`patient = "average"` are the shipped ones. A path inside a file is relative to that file's
folder; a study's results go to `results/<name>` under the current folder. A results folder
keeps copies of the robot file and of the URDF, SRDF and meshes it reads (files of
example-robot-data as references), so it can be moved or sent.
'''

#: The starter project: path inside the folder → text.
FILES = {
    f"studies/{STUDY}.toml": STUDY_TEXT,
    f"robots/{ROBOT}.toml": ROBOT_TEXT,
    "README.md": README_TEXT,
}


def write_project(folder: Path) -> list[Path]:
    """Write the starter project into ``folder`` (created if needed); return the files.

    Raises:
        InputError: One of its files exists already (nothing is written then).
    """
    folder = Path(folder)
    taken = [rel for rel in FILES if (folder / rel).exists()]
    if taken:
        raise InputError(f"{folder}: {taken[0]} exists already (optdesign init writes a new "
                         "project and overwrites nothing)")
    out = []
    for rel, text in FILES.items():
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        out.append(path)
    return out


def _init_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", metavar="DIR", help="the project folder to create (or fill)")


def _init(args) -> int:
    files = write_project(Path(args.folder))
    for f in files:
        print(f"wrote {f}")
    print(f"next: cd {args.folder} && optdesign run {STUDY}")
    return 0


COMMANDS = (
    Command("init", "write a starter project folder: studies/ with one study inheriting the "
            "default, robots/ with one URDF robot, a README", _init_args, _init),
)
