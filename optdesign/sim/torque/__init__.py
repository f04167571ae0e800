"""The torque family: paper 000's Cartesian impedance of the Panda on its linear axis.

MuJoCo is the plant (:mod:`.plant`, from the MJCF that ``optdesign export`` writes),
Pinocchio the controller's model (:mod:`.model`, from the exported URDF); the laws of paper
000 are in :mod:`.laws` (readable) and :mod:`.kernels` (compiled inner loop), the torque
controllers in :mod:`.controller`, the skin contact in :mod:`.skin`, the references in
:mod:`.references`, the loop in :mod:`.simulate`. A scenario with ``family = "torque"``
(:mod:`.scenario`) is run by :mod:`.runner`; its claims are :mod:`.claims`, its figures
:mod:`.figures` and its report :mod:`.report`.
"""

from optdesign.sim.families import Family, register

#: The scenario kinds, each with a reference table of its name.
KINDS = ("line", "self_rotation", "examination")

#: The top-level keys of a torque scenario besides the shared ones.
KEYS = frozenset({"robot", "record", "plant", "skin", "controller", "axis", "force", "jla",
                  "line", "self_rotation", "examination"})


def _read(root, shared):
    from optdesign.sim.torque.scenario import read_scenario

    return read_scenario(root, shared)


def _run(scenario, out, progress):
    from optdesign.sim.torque.runner import run

    return run(scenario, out, progress)


FAMILY = register(Family(
    name="torque", summary="torque-level Cartesian impedance (paper 000) on a MuJoCo plant",
    kinds=KINDS, keys=KEYS, read=_read, run=_run))
