"""The keys of the torque-control scenario files, registered for ``optdesign reference``.

A thin registration: the scenario loader (:func:`optdesign.sim.scenario.load_scenario`)
keeps its own key sets, and ``tests/test_key_reference.py`` loads every shipped scenario and
checks that each set it checks is one declared here, and each declared one is checked. The
keys of the skin are the :class:`~optdesign.sim.torque.skin.SkinModel` fields.
"""

from __future__ import annotations

from optdesign.keyschema import ABSENT, Key, dataclass_keys, declare
from optdesign.sim.scenario import load_scenario
from optdesign.sim.torque.skin import SkinModel

#: The kind of file, the loader and where its files are (for the test).
FILE = "torque scenario"
LOADER = load_scenario
FOLDER = ("studies", "sim")

_F = FILE
TOP = declare(_F, "", (
    Key("family", "string", 'The control family that simulates the scenario: "torque" for '
        "these files (a name of the family registry)."),
    Key("kind", "string", 'What the family simulates: "line", "self_rotation" or '
        '"examination" (the reference table of that name).'),
    Key("title", "string", "One line on what the scenario shows (free text for the report).",
        default=""),
    Key("source", "string", "Where its settings come from (free text for the report).",
        default=""),
    Key("notes", "string", "Further remarks (free text for the report).", default=""),
    Key("duration_s", "number", "Simulated time (at most 3600 s and 20,000,000 steps of "
        "plant.timestep); the examination's is an upper bound, its run lasts as long as its "
        "legs and presses.", "s"),
    Key("robot", "string", 'The chain of robots/ simulated: "panda_axis" puts a record of '
        "the Panda on the linear axis at q0 = 0; a record of another robot is simulated as it "
        "is, robot naming it.", default="panda_axis"),
    Key("record", "string", "The study's design record the scenario simulates "
        "(results/<study>/<robot>.json, relative to the repository or absolute; must exist)."),
    Key("plant", "table", "The MuJoCo plant (see [plant]).", default={}),
    Key("skin", "table", "The skin contact model (see [skin]).", default={}),
    Key("controller", "table", "The torque controller (see [controller])."),
    Key("axis", "table", "The linear axis' control (see [axis]).", default={}),
    Key("force", "table", "The force control along the probe axis (see [force]).",
        default={}),
    Key("jla", "table", "Joint-limit avoidance (see [jla]).", default={}),
    Key("cases", "array of tables", "Runs that vary the controller (see cases[]); the first "
        'is the main run. Absent: one case "main" with the controller\'s mode.',
        default=ABSENT),
    Key("line", "table", 'The reference of kind = "line" (see [line]).', default=ABSENT),
    Key("self_rotation", "table", 'The reference of kind = "self_rotation" (see '
        "[self_rotation]).", default=ABSENT),
    Key("examination", "table", 'The reference of kind = "examination" (see '
        "[examination]).", default=ABSENT),
), "The top level of a torque-control scenario.")

PLANT = declare(_F, "plant", (
    Key("timestep", "number", "Integration step (at most 0.01 s).", "s", 1e-3),
    Key("integrator", "string", 'MuJoCo integrator: "implicitfast", "Euler" or "implicit".',
        default="implicitfast"),
    Key("limit_reflex_deg", "number", "Margin to a joint limit at which the limit reflex "
        "acts.", "deg", ABSENT),
    Key("record_every", "integer", "Steps between two recorded samples of trajectory.npz "
        "(the metrics use every step).", default=1),
    Key("link_contacts", "boolean", "MuJoCo's contacts on between the robot's links (bracket "
        "included) and the chest and the table, and between the probe and the table; false: "
        "MuJoCo's collision detection is off.", default=False),
), "The MuJoCo plant.")

SKIN = declare(_F, "skin", dataclass_keys(SkinModel), "The skin under the probe.")

CONTROLLER = declare(_F, "controller", (
    Key("mode", "string", '"redundant" or "decoupled" (paper 000).'),
    Key("K_p", "list of 6 numbers", "Task-space stiffness (3 translations, 3 rotations).",
        "N/m, Nm/rad"),
    Key("K_d_factor", "number", "Task damping K_d = factor · sqrt(K_p)."),
    Key("K_p_null", "list of numbers", "Null-space joint stiffness, one per joint of the "
        "simulated chain.", "Nm/rad, N/m"),
    Key("K_d_null_factor", "list of numbers", "Null-space damping = factor · "
        "sqrt(K_p_null) (as many as K_p_null)."),
    Key("damping", "string", '"velocity" or "velocity_error".', default="velocity"),
    Key("singular_sigma", "number", "Below this σ_min(J) the null-space projector of eq. 5 "
        "turns into the damped least-squares one (the singularity-robust projector).", "m, rad",
        0.01),
    Key("singular_damping", "number", "The projector's damping λ at a singularity (λ grows "
        "from 0 at singular_sigma).", "m, rad", 0.01),
), "The torque controller (paper 000's gains).")

AXIS = declare(_F, "axis", (
    Key("mode", "string", '"speed" or "position" control of the linear axis.',
        default="speed"),
    Key("x_lim", "number", "Travel of the axis each way.", "m", 0.45),
    Key("K_v", "number", "Speed-loop gain.", "-", 2000.0),
    Key("K_pos", "number", "Position-loop gain.", "1/s", 5.0),
), "The linear axis under the arm.")

FORCE = declare(_F, "force", (
    Key("law", "string", '"setpoint": the impedance set-point moves along the probe axis to '
        'regulate the push; "explicit": a PI force controller along the probe axis with a '
        'contact switch (needs controller.mode = "redundant" and no plant.limit_reflex_deg).',
        default="setpoint"),
    Key("k_f", "number", "Setpoint law: set-point speed along the probe axis per newton of "
        "force error.", "m/(N s)", 0.01),
    Key("release_time", "number", "Time constant of the set-point's return to the surface "
        "after a press.", "s", 0.3),
    Key("max_depth", "number", "Bound on the set-point's offset along the probe axis.", "m",
        0.08),
    Key("k_p", "number", "Explicit law: proportional gain on the force error (non-negative).",
        "N/N", 0.0),
    Key("k_i", "number", "Explicit law: integral gain on the force error, once the ramp is "
        "done (non-negative).", "1/s", 0.0),
    Key("D_f", "number", "Explicit law: damping along the probe axis (non-negative).",
        "N s/m", 0.0),
    Key("ramp_time", "number", "Explicit law: duration of the minimum-jerk ramp of the wanted "
        "force after the touch.", "s", 0.5),
    Key("touch_force", "number", "Explicit law: the push that counts as a touch and switches "
        "the approach to force control.", "N", 1.0),
    Key("approach_speed", "number", "Explicit law: the set-point's speed along the probe axis "
        "before the touch.", "m/s", 0.02),
    Key("integral_limit", "number", "Explicit law: bound on the integral term k_i ∫ (f_r − f) "
        "(anti-windup).", "N", 6.0),
    Key("feedforward_stiffness", "number", "Explicit law: upper bound of the contact "
        "stiffness k̂ along the probe axis in the ramp's speed feed-forward D_f ḟ_r / k̂ "
        "(k̂ the secant stiffness since the touch, at least an eighth of the bound); 0: no "
        "feed-forward (non-negative).", "N/m", 0.0),
), "Force control along the probe axis.")

JLA = declare(_F, "jla", (
    Key("D", "number", "Shape of the joint-limit avoidance potential.", "-", 2.0),
    Key("units", "string", '"sqrt" or "linear" scaling of the potential.', default="sqrt"),
    Key("margin_deg", "number", "Distance to a limit where the avoidance starts.", "deg",
        30.0),
    Key("k_max", "number", "Largest avoidance gain.", "-", 20.0),
), "Joint-limit avoidance.")

LINE = declare(_F, "line", (
    Key("start", "[x, y, z]", "Start of the line in the base frame.", "m"),
    Key("probe_axis", "[x, y, z]", "Probe axis z_p along the line (non-zero)."),
    Key("lateral_axis", "[x, y, z]", "Lateral axis x_p (orthogonal to probe_axis)."),
    Key("direction", "[x, y, z]", "Direction of the motion (non-zero)."),
    Key("length", "number", "Length of the line.", "m"),
    Key("t_start", "number", "When the motion starts.", "s"),
    Key("move_time", "number", "Duration of the motion (t_start + move_time ≤ "
        "duration_s).",
        "s"),
    Key("ready", "list of 7 numbers", "The arm's configuration before the motion.", "rad"),
), 'The reference of kind = "line".')

SELF_ROTATION = declare(_F, "self_rotation", (
    Key("window", "string", "The window the probe turns on (E1…E5)."),
    Key("beyond_limit_deg", "number", "How far the commanded turn goes beyond the joint "
        "limit.", "deg"),
    Key("force", "number", "Contact force held during the turn.", "N"),
    Key("press_time", "number", "Time to build up the force.", "s"),
    Key("t_start", "number", "When the turn starts.", "s"),
    Key("move_time", "number", "Duration of the turn.", "s"),
), 'The reference of kind = "self_rotation".')

EXAMINATION = declare(_F, "examination", (
    Key("windows", "list of strings", "The windows visited in order (at least two)."),
    Key("force", "number", "Contact force pressed at each window.", "N"),
    Key("press_time", "number", "Duration of each press.", "s"),
    Key("joint_speed", "number", "Mean speed of the largest joint move per leg.", "rad/s"),
    Key("settle_time", "number", "The force is judged over the last settle_time of each "
        "press.", "s", 1.0),
    Key("require_buildable", "boolean", "The record must have the buildable verdict of "
        "optdesign collide and every transition used must be verified free.", default=True),
    Key("reach_time", "number", "Acceptance: the push reaches force ± band within reach_time "
        "of the touch.", "s", 1.0),
    Key("band", "number", "Acceptance: the band about force the push stays in after "
        "reach_time, and the largest overshoot allowed.", "N", 1.0),
    Key("rms_max", "number", "Acceptance: the largest RMS force error over the rest of the "
        "press.", "N", 0.5),
    Key("torque_fraction_max", "number", "Bound on every joint's peak |torque| / its limit "
        "during the examination.", "-", 0.8),
    Key("corner_time", "number", "Each move's sampled joint path is averaged over a window of "
        "corner_time: the corners of the verified path, where its velocity jumps, are rounded "
        "(0: followed as sampled).", "s", 0.0),
), 'The reference of kind = "examination".')

CASE = declare(_F, "cases[]", (
    Key("name", "string", "The case's name (unique)."),
    Key("mode", "string", '"redundant" or "decoupled".', default="the controller's"),
    Key("jla", "string", '"none", "classical" or "adaptive" (decoupled mode only).',
        default=ABSENT),
    Key("K_jla", "list of 7 numbers", 'Joint-limit avoidance gains (jla = "classical").',
        default=ABSENT),
    Key("x_lim", "number", "The axis travel of this case.", "m", ABSENT),
    Key("damping", "string", '"velocity" or "velocity_error".', default=ABSENT),
    Key("note", "string", "What the case shows.", default=""),
    Key("jla_scale", "number", "Factor on the applied avoidance torque (with a jla mode).",
        "-", 1.0),
), "One run of the scenario.")
