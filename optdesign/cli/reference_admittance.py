"""The keys of the admittance scenario files, registered for ``optdesign reference``.

A thin registration, as :mod:`optdesign.cli.reference_scenarios` for the torque family:
the admittance loader (:func:`optdesign.sim.scenario.load_scenario` with ``family =
"admittance"``, :mod:`optdesign.sim.admittance.scenario`) keeps its own key sets, and
``tests/test_key_reference.py`` loads every shipped admittance scenario and checks that each
set it checks is one declared here, and each declared one is checked. Fixture poses are in
the scenario frame (``frame_yaw_deg`` turns it into the robot base frame).
"""

from __future__ import annotations

import math

from optdesign.keyschema import ABSENT, Key, declare
from optdesign.sim.admittance.simulate import Inversion, Law, Operator
from optdesign.sim.scenario import load_scenario

#: The kind of file, the loader and where its files are (for the test).
FILE = "admittance scenario"
LOADER = load_scenario
FOLDER = ("studies", "sim")
#: The ``family`` of the files this registration covers.
FAMILY = "admittance"

_F = FILE
_LAW, _INV, _OP = Law(), Inversion(), Operator()
TOP = declare(_F, "", (
    Key("family", "string", 'The control family that simulates the scenario: "admittance" '
        "for these files (a name of the family registry)."),
    Key("kind", "string", '"admittance" (the admittance experiments and the '
        'tele-echography fixtures) or "singularity" (the singularity experiments).'),
    Key("title", "string", "One line on what the scenario shows (free text for the report).",
        default=""),
    Key("source", "string", "Where its settings come from (free text for the report).",
        default=""),
    Key("notes", "string", "Further remarks (free text for the report).", default=""),
    Key("duration_s", "number", "Simulated time (at most 3600 s and 20,000,000 control steps "
        "duration_s × rate_hz).", "s"),
    Key("rate_hz", "number", "Rate of the admittance loop.", "Hz", 200.0),
    Key("frame_yaw_deg", "number", "Rotation about z from the scenario frame to the robot "
        "base frame (v_base = R_z(yaw) v_scenario).", "deg", 0.0),
    Key("robot", "table", "The robot, its TCP, start and joint velocity limits (see "
        "[robot])."),
    Key("fixture", "table", "The virtual fixture (see [fixture])."),
    Key("law", "table", "The admittance law (see [law]).", default={}),
    Key("inversion", "table", "The inverse differential kinematics (see [inversion]).",
        default={}),
    Key("operator", "table", "The scripted, seeded operator (see [operator]).", default={}),
    Key("paper", "table", "The thesis' table to compare with (see [paper]).", default=ABSENT),
    Key("cases", "array of tables", "The runs (see cases[]; at least one); the first is the "
        "main run."),
), "The top level of an admittance scenario.")

ROBOT = declare(_F, "robot", (
    Key("name", "string", "The chain of robots/ simulated (required without record).",
        default=""),
    Key("record", "string", "A study's design record (JSON, relative to the repository or "
        "absolute; must exist): the robot and window of a tele-echography scenario.",
        default=ABSENT),
    Key("window", "string", "The record's window the scenario starts at (with record).",
        default="E2"),
    Key("tcp", "string", '"flange" (the flange), "probe" (the design\'s probe point) or '
        '"offset" (tcp_offset_mm, tcp_rotation).', default="flange"),
    Key("tcp_offset_mm", "[x, y, z]", 'Position of the TCP in the flange frame (tcp = '
        '"offset").', "mm", ABSENT),
    Key("tcp_rotation", "3×3 matrix", 'Orientation of the TCP in the flange frame (tcp = '
        '"offset"; made orthonormal by SVD).', default="identity"),
    Key("q0_deg", "list of numbers", "The start (or IK seed) configuration (required "
        "without record).", "deg", ABSENT),
    Key("start", "string", '"q0" (start at q0 as is) or "target" (solve the TCP onto the '
        "fixture's target, seeded by q0, then apply start_offset_mm).", default="q0"),
    Key("start_offset_mm", "[x, y, z]", "Offset of the initial TCP from the target (base "
        "frame).", "mm", [0.0, 0.0, 0.0]),
    Key("velocity_limits_deg_s", "list of numbers", "Joint velocity limits (positive).",
        "deg/s"),
    Key("velocity_limits_source", "string", "Where the velocity limits come from (free text "
        "for the report)."),
    Key("inner_lag_s", "number", "Time constant of the inner joint-velocity loop (first-order "
        "lag).", "s", 0.01),
), "The simulated robot.")

FIXTURE = declare(_F, "fixture", (
    Key("class", "string", '"target", "axis", "rotation", "plane", "two_axes", "cylinder", '
        '"cone", "tilt_cone" or "trajectory".'),
    Key("target", "string", '"start" (the TCP pose at the start), "pose" (position_mm with '
        'rpy_deg or rotation) or "window" (the record\'s contact point).', default="start"),
    Key("position_mm", "[x, y, z]", 'Target position (target = "pose").', "mm", ABSENT),
    Key("rpy_deg", "[roll, pitch, yaw]", 'Target orientation R_z(yaw) R_y(pitch) R_x(roll) '
        '(target = "pose", without rotation).', "deg", ABSENT),
    Key("rotation", "3×3 matrix", 'Target orientation (target = "pose"; made orthonormal by '
        "SVD).", default=ABSENT),
    Key("directions", "list of [x, y, z]", "Preferred translation directions (axis: one, "
        "plane: two, cylinder and cone: the axis), scenario frame.", default=ABSENT),
    Key("axes", "list of [x, y, z]", "Preferred rotation axes (rotation: one, the window's "
        "probe axis when absent; two_axes: two; tilt_cone: the axis without a record).",
        default=ABSENT),
    Key("r_U", "number", "Boundary along the preferred directions (axis: half-length, plane: "
        "disc radius [m]; two_axes: largest rotation [rad]; cylinder: half-length, required); "
        "absent: no boundary.", "m or rad", ABSENT),
    Key("mu_U", "number", "Width of the transition before the r_U boundary (trajectory: "
        "before the curve's ends, default 0.005 m); below r_U.", "m or rad", 1.0),
    Key("r_V", "number", "Cylinder: radius.", "m", ABSENT),
    Key("mu_V", "number", "Cylinder and cone: transition width before the periphery / "
        "mantle; below r_V.", "m", ABSENT),
    Key("n_V", "number", "Cylinder and cone: exponent n of the volumetric boundary.", "-",
        1.0),
    Key("mu_E", "number", "Target class: transition radius around the target (0: none).",
        "mm", 0.0),
    Key("half_angle_deg", "number", "Cone and tilt_cone: opening half-angle.", "deg",
        ABSENT),
    Key("mu_deg", "number", "Tilt_cone: transition width before the boundary, below "
        "half_angle_deg.", "deg", ABSENT),
    Key("r_U_deg", "number", "Rotation class: largest rotation from the target.", "deg",
        ABSENT),
    Key("mu_U_deg", "number", "Rotation class: transition width, below r_U_deg.", "deg",
        10.0),
    Key("curve", "string", 'Trajectory class: "sinus", "circle" or "knots".',
        default=ABSENT),
    Key("amplitude_mm", "number", "Sinus curve: amplitude.", "mm", ABSENT),
    Key("length_mm", "number", "Sinus curve: length.", "mm", ABSENT),
    Key("periods", "number", "Sinus curve: number of periods over its length.", "-", 1.0),
    Key("radius_mm", "number", "Circle curve: radius.", "mm", ABSENT),
    Key("arc_deg", "number", "Circle curve: the arc covered.", "deg", 300.0),
    Key("plane", "string", 'Sinus and circle curves: the plane of the curve, "xy", "yz" or '
        '"zx".', default="zx"),
    Key("knots_mm", "list of [x, y, z]", "Knots curve: the points (at least 4) of the "
        "Catmull–Rom spline.", "mm", ABSENT),
    Key("segments", "integer", "Trajectory class: number of arc-length segments of the "
        "spline (0: 8 per knot interval).", "-", 0),
    Key("axis", "string", 'Checked to be "probe" or "heart"; the fixture is built without '
        "it.", default=ABSENT),
), "The virtual fixture; which keys a class needs is in the meanings.")

LAW = declare(_F, "law", (
    Key("c_U", "number or list of 6 numbers", "Compliance along the preferred directions "
        "(diagonal of C_U, or one value), in [0, 1].", "-", _LAW.c_U),
    Key("c_V", "number or list of 6 numbers", "Compliance across them (diagonal of C_V, or "
        "one value), in [0, 1].", "-", _LAW.c_V),
    Key("gain_force", "number", "Admittance gain λ_f of the force.", "m/(N s)", _LAW.gain_force),
    Key("gain_torque", "number", "Admittance gain λ_τ of the torque.", "rad/(N m s)",
        _LAW.gain_torque),
    Key("compensation", "string", 'Error compensation: "none", "manual", "autonomous" or '
        '"combined".', default=_LAW.compensation),
    Key("k_d", "number", "Manual compensation gain, in (0, 1).", "-", _LAW.k_d),
    Key("k_V", "number", "Autonomous compensation gain (≥ 0).", "1/s", _LAW.k_V),
    Key("threshold_p_mm", "number", "Combined compensation: position threshold.", "mm",
        _LAW.threshold_p * 1e3),
    Key("threshold_r_deg", "number", "Combined compensation: orientation threshold.", "deg",
        math.degrees(_LAW.threshold_r)),
), "The admittance law and its error compensation.")

INVERSION = declare(_F, "inversion", (
    Key("method", "string", '"exact" (J⁻¹ by LU), "dls" (damped least squares), "adjoint" '
        '(wrist factorisation) or "adjoint_general" (SVD fallback).', default=_INV.method),
    Key("w_t", "number", "Manipulability threshold of Nakamura's damping.", "-", _INV.w_t),
    Key("lambda0", "number", "Damping at the singularity λ₀.", "-", _INV.lambda0),
    Key("thd_max", "number", "Largest joint speed θ̇_max of the adjoint method.", "rad/s",
        _INV.thd_max),
    Key("v_max", "number", "Largest task speed v_max of the adjoint method.",
        "m/s, rad/s", _INV.v_max),
    Key("eps_s", "number", "Singularity threshold (|s5| for adjoint, |det J| for the "
        "fallback).", "-", _INV.eps_s),
    Key("tol_b", "number", "Type-B tolerance of the adjoint wrist inversion.", "-", _INV.tol_b),
), "The inverse differential kinematics.")

OPERATOR = declare(_F, "operator", (
    Key("push", "number", "Magnitude of the intended push (a moment for rotational "
        "fixtures).", "N or N m", _OP.push),
    Key("period_s", "number", "Period of the back-and-forth pattern; the push's sign follows "
        "tanh(sharpness · sin(2π t/period + phase)).", "s", _OP.period),
    Key("phase_deg", "number", "Phase of the pattern.", "deg",
        math.degrees(_OP.phase)),
    Key("sharpness", "number", "How square the pattern is.", "-", _OP.sharpness),
    Key("force_noise", "number", "Standard deviation of the filtered force disturbance.",
        "N", _OP.force_noise),
    Key("torque_noise", "number", "Standard deviation of the filtered torque disturbance.",
        "N m", _OP.torque_noise),
    Key("noise_tau_s", "number", "Time constant of the disturbance's low-pass filter.", "s",
        _OP.noise_tau),
    Key("seed", "integer", "Seed of the disturbances.", "-", _OP.seed),
    Key("hold_s", "number", "Time at the start without a push (the operator grips the "
        "handle).", "s", _OP.hold),
), "The scripted, seeded operator.")

PAPER = declare(_F, "paper", (
    Key("table", "string", 'The thesis\' table compared with: "5.1", "5.2", "5.3", "5.9.1", '
        '"6.1", "6.2", "6.5.2", "echo_spin" or "echo_cone".'),
    Key("columns", "list of strings", "The table's column titles.", default=[]),
    Key("rows", "table", "Row name → its values, one per column.", default={}),
    Key("note", "string", "A note on the comparison.", default=""),
), "The thesis' values the report compares with.")

CASE = declare(_F, "cases[]", (
    Key("name", "string", "The case's name (unique)."),
    Key("note", "string", "What the case shows.", default=""),
    Key("compensation", "string", "Overrides law.compensation.", default="the law's"),
    Key("inversion", "string", "Overrides inversion.method.", default="the inversion's"),
    Key("k_d", "number", "Overrides law.k_d, in (0, 1).", "-", "the law's"),
    Key("torque_noise", "number", "Overrides operator.torque_noise (≥ 0).", "N m",
        "the operator's"),
), "One run of the scenario.")
