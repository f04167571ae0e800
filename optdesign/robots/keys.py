"""The keys of a robot file (``robots/<name>.toml``), as :mod:`.spec` reads them."""

from __future__ import annotations

from optdesign.keyschema import ABSENT, REQUIRED, Key, declare

_NUM_OR_VAR = "number or design-variable name"

TOP = declare("robot", "", (
    Key("name", "string", "The robot's name (records, figures, `--robots`)."),
    Key("title", "string", "One line describing the robot and its end-effector.", default=""),
    Key("convention", "string", 'Kinematic description: "standard" or "modified" DH rows '
        '([[joints]]), or "urdf" (the [urdf] table).'),
    Key("source", "string", "Where the numbers come from (datasheet, URDF).", default=""),
    Key("design", "table", "The end-effector design variables and their default values "
        "(see [design]).", default={}),
    Key("tool", "table", "The probe transform T_p and the contact offset (see [tool])."),
    Key("index", "table", "Normalisation and singularity threshold of the index (see "
        "[index])."),
    Key("joints", "array of tables", "The DH rows, one per joint (see joints[]); not with "
        'convention = "urdf".', default=ABSENT),
    Key("dynamics", "table", "Masses and inertias the URDF/MJCF export adds (see "
        "[dynamics]).", default=ABSENT),
    Key("urdf", "table", 'The URDF the chain is read from (convention = "urdf" only; see '
        "[urdf]).", default=ABSENT),
), "The top level of a robot file.")

DESIGN = declare("robot", "design", (
    Key("<variable>", "number", "Default value of a design variable (x_G, y_G, z_G: m; beta: "
        "rad); its name may stand for a number in joints[] or [tool].", "m or rad"),
), "The end-effector design variables the study optimises besides the base placement.")

JOINT = declare("robot", "joints[]", (
    Key("name", "string", "Joint name (unique; the URDF export's joint names)."),
    Key("type", "string", '"revolute" or "prismatic".'),
    Key("a", _NUM_OR_VAR, "DH link length a.", "m"),
    Key("alpha_deg", "number", "DH link twist α.", "deg"),
    Key("d", _NUM_OR_VAR, "DH link offset d.", "m"),
    Key("theta_deg", "number", "DH joint-angle offset θ.", "deg", 0.0),
    Key("limits_deg", "[lower, upper]", "Joint limits of a revolute joint.", "deg"),
    Key("limits", "[lower, upper]", "Joint limits of a prismatic joint.", "m"),
    Key("effort", "number", "Torque (revolute) or force (prismatic) limit.", "Nm or N"),
), "One DH row per joint, base to flange.")

TOOL = declare("robot", "tool", (
    Key("x", _NUM_OR_VAR, "x of p_G, the flange-to-G offset of T_p (paper 001 eq. 2).", "m"),
    Key("y", _NUM_OR_VAR, "y of p_G.", "m"),
    Key("z", _NUM_OR_VAR, "z of p_G.", "m"),
    Key("beta", _NUM_OR_VAR, "Rotation β of T_p about the flange x axis (or beta_deg).",
        "rad"),
    Key("beta_deg", "number", "β in degrees (instead of beta).", "deg", ABSENT),
    Key("contact_offset", "number", "‖GC‖: the contact point C lies this far from G along "
        "z_p.", "m", 0.04),
), "The probe transform T_p and the contact point C.")

INDEX = declare("robot", "index", (
    Key("length_scale", "number", "Characteristic length L that makes the Jacobian's "
        "columns commensurate (κ and μ̃).", "m"),
    Key("kappa_max", "number", "κ̃: a configuration with κ ≥ κ̃ counts as singular.", "-"),
    Key("approach_joint", "integer", "Joint (1-based) whose zero is the wrist singularity "
        "(`optdesign kappa` sets κ̃ from it).", default=ABSENT),
), "Normalisation and singularity threshold of the manipulability index.")

DYNAMICS = declare("robot", "dynamics", (
    Key("carriage_mass", "number", "Moving mass of a prismatic first joint's carriage.", "kg",
        ABSENT),
    Key("carriage_size", "[x, y, z]", "Box the carriage is modelled as.", "m",
        [0.3, 0.3, 0.05]),
    Key("axis_speed_limit", "number", "Speed limit of the prismatic axis.", "m/s", ABSENT),
    Key("armature", "list of numbers", "Reflected motor inertia per joint.", "kg m² or kg",
        ABSENT),
), "Dynamics the exports add (optional).")

URDF = declare("robot", "urdf", (
    Key("file", "string", 'The URDF: "example-robot-data:<path>" or a path relative to the '
        "robot file."),
    Key("base_link", "string", "The URDF link that is the base frame Σ_0."),
    Key("flange_link", "string", "The URDF link that is the flange (T_p starts there)."),
    Key("srdf", "string", 'The robot\'s SRDF (as MoveIt writes it): its disable_collisions '
        'pairs are left out of the self-collision check; "example-robot-data:<path>" or a '
        "path relative to the robot file.", default=ABSENT),
), 'The URDF a chain with convention = "urdf" is read from.')

__all__ = ["DESIGN", "DYNAMICS", "INDEX", "JOINT", "REQUIRED", "TOOL", "TOP", "URDF"]
