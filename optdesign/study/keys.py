"""The keys of a study file (``studies/<name>.toml``), as :mod:`.config` reads them.

The tables of settings held in dataclasses (``[ik]``, ``[multistart]``, ``[lifted]``,
``[hopping]``, ``[exact]``, ``[descent]``, ``[robust]``) are declared in
:mod:`.config` from those dataclasses (:func:`optdesign.keyschema.dataclass_keys`);
``[clearance]`` in :mod:`optdesign.clearance.settings`.
"""

from __future__ import annotations

from optdesign.keyschema import ABSENT, Key, declare

TOP = declare("study", "", (
    Key("name", "string", "The study's name (results, reports)."),
    Key("description", "string", "One line on what the study is.", default=""),
    Key("base", "string", "A study this one inherits from: its keys, with this file's over "
        "them (optdesign.study.inherit).", default=ABSENT),
    Key("patient", "string", "Patient name in patient/ or a path to a patient file.",
        default="average"),
    Key("robots", "list of strings", "Robot names in robots/ (or beside the study) or paths "
        "to robot files."),
    Key("methods", "list of strings", 'The search stages, run in this order on one archive '
        'of optima, drawn from the registered stages "nested", "lifted", "hopping", '
        '"exact" (optdesign.study.stages; "nested" first, each at most once; "hopping" '
        'after "lifted"; "exact" needs [clearance]).',
        default=["nested"]),
    Key("seed", "integer", "Random seed of the MultiStart start points and of every later "
        "stage.", default=0),
    Key("output", "string", "Results folder (relative to the repository).",
        default="results/<name>"),
    Key("robot", "table", "Entries of a robot's file changed for this study, e.g. "
        "[robot.ur5.tool] contact_offset = 0.08 (optdesign.robots.variants): each must exist "
        "in the file; the changed file travels with the results.", default={}),
    Key("bounds", "table", "Bounds of every optimisation variable (see [bounds])."),
    Key("index", "table", "Wrench weights, penalty and κ̃ overrides (see [index]).",
        default={}),
    Key("ik", "table", "Inner IK settings (see [ik]).", default={}),
    Key("multistart", "table", "Outer MultiStart settings (see [multistart]).", default={}),
    Key("lifted", "table", "Lifted NLP settings (see [lifted]).", default={}),
    Key("published", "table", "Table 2 of paper 001 per robot (see [published.<robot>]); "
        "a robot listed here gets the paper-claims section of summary.md.", default={}),
    Key("clearance", "table", "The minimum-clearance requirement (see [clearance]).",
        default=ABSENT),
    Key("hopping", "table", "Basin-hopping settings (see [hopping]).", default={}),
    Key("exact", "table", "Exact-judge search settings (see [exact]).", default={}),
    Key("relaxation", "table", "The relaxation of the design box for a robot with no "
        "buildable design (see [relaxation]).", default={}),
    Key("robust", "table", "Robust design over patient variants (see [robust]).",
        default=ABSENT),
    Key("descent", "table", "Closed-form descent settings (see [descent]).", default={}),
    Key("budget", "table", "The search budget preset (see [budget]).", default={}),
), "The top level of a study file.")

BOUNDS = declare("study", "bounds", (
    Key("<variable>", "[lower, upper]", "Bounds of an optimisation variable: x_s, y_s, z_s "
        "(the base placement p_s) and the robot's design variables; a name ending in _deg "
        "is in degrees.", "m, rad or deg"),
), "Bounds of the optimisation variables (every variable of every robot needs a pair).")

INDEX = declare("study", "index", (
    Key("axial_force", "number", "W_u: the axial probe force the task requires (along z_p).",
        "N", 12.0),
    Key("lateral_force", "number", "W_u: the lateral force (along x_p and y_p).", "N", 5.0),
    Key("lateral_moment", "number", "W_u: the moment about x_p and y_p.", "Nm", 0.5),
    Key("axial_moment", "number", "W_u: the moment about z_p.", "Nm", 0.02),
    Key("penalty", "number", "μ̃ of an infeasible point (paper 001 §3.6).", "-", 1e8),
    Key("penalty_mode", "string", '"flat" (the paper\'s constant) or "graded" (× 1 + how far '
        "the point is from feasibility).", default="flat"),
    Key("kappa_max", "table", "κ̃ per robot, over the robot file's (see "
        "[index.kappa_max]).", default={}),
), "The manipulability index of the study.")

KAPPA_MAX = declare("study", "index.kappa_max", (
    Key("<robot>", "number", "κ̃ of that robot in this study.", "-"),
), "Per-robot κ̃ overrides.")

PUBLISHED = declare("study", "published.<robot>", (
    Key("<value>", "number", "A published value of the robot: its design (x_s … z_G; "
        "beta_deg in degrees), M_1e4 (M in units of 1e-4) and epsilon.", "m, deg or -"),
), "Table 2 of paper 001 for one robot (the robots of the paper).")

BUDGET = declare("study", "budget", (
    Key("preset", "string", '"quick", "default" or "thorough" (optdesign.study.budget); '
        "`optdesign run --budget` wins over it.", default="default"),
), "The search budget in one word.")

HOPPING_ROBOT = declare("study", "hopping.<robot>", (
    Key("<key>", "as in [hopping]", "Any key of [hopping], for that robot only."),
), "A robot's own basin-hopping settings over [hopping]'s.")
