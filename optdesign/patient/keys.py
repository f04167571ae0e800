"""The keys of a patient file (``patient/<name>.toml``), as :mod:`.model` reads them.

Coordinates are in the patient frame Σ_S: origin S at the suprasternal notch on the chest
surface, y_S towards the head, z_S up (anterior), x_S to the patient's left.
"""

from __future__ import annotations

from optdesign.keyschema import Key, declare

TOP = declare("patient", "", (
    Key("name", "string", "The patient's name (`patient = ...` of a study)."),
    Key("description", "string", "What the model stands for.", default=""),
    Key("chest", "table", "The chest, an elliptic cylinder along y_S (see [chest])."),
    Key("table", "table", "The examination table under the patient (see [table])."),
    Key("heart", "table", "The heart target H (see [heart])."),
    Key("windows", "array of tables", "The five acoustic windows E1…E5 in order (see "
        "windows[])."),
    Key("sample_grid", "table", "The 16 sample points P1…P16 of the objective (see "
        "[sample_grid])."),
    Key("evaluation_grid", "table", "The 48 points of ε (see [evaluation_grid])."),
), "The top level of a patient file.")

CHEST = declare("patient", "chest", (
    Key("semi_axis_lateral", "number", "Semi-axis a of the chest ellipse along x_S.", "m"),
    Key("semi_axis_vertical", "number", "Semi-axis b along z_S (the top line passes through "
        "S).", "m"),
    Key("y_top", "number", "y_S of the torso's head end.", "m"),
    Key("length", "number", "Length of the modelled torso along −y_S.", "m"),
), "The chest surface z(x) = −b + b·sqrt(1 − (x/a)²).")

TABLE = declare("patient", "table", (
    Key("top_z", "number", "z_S of the table top (at or below the chest's lowest line −2b).",
        "m"),
    Key("thickness", "number", "Thickness of the table-top slab.", "m"),
    Key("width", "number", "Width along x_S, centred on x = 0.", "m"),
    Key("y_head_end", "number", "y_S of the head end.", "m"),
    Key("length", "number", "Length along −y_S (must span the torso).", "m"),
), "The examination table, a box in Σ_S (collision checks).")

HEART = declare("patient", "heart", (
    Key("x", "number", "x_S of H.", "m"),
    Key("y", "number", "y_S of H.", "m"),
    Key("depth", "number", "Depth of H below the chest surface along −z_S.", "m"),
), "The heart target H (centre of the left ventricle).")

WINDOW = declare("patient", "windows[]", (
    Key("id", "string", 'Window id, "E1" … "E5" in order.'),
    Key("name", "string", 'Window name (E5 must be "subcostal": ν = 1.5 in eq. 11).'),
    Key("x", "number", "x_S of the window (z is projected onto the chest).", "m"),
    Key("y", "number", "y_S of the window.", "m"),
    Key("clock", "number", "Direction of the probe's lateral axis on the chest, in clock "
        "hours (12 = head, 3 = patient's left), in [0, 12).", "h"),
), "One acoustic window per row.")

_GRID = (
    Key("x_range", "[x0, x1]", "Lateral extent of the grid (within the chest).", "m"),
    Key("y_range", "[y0, y1]", "Longitudinal extent of the grid (within the torso).", "m"),
    Key("n_lateral", "integer", "Points across (n_lateral · n_longitudinal = the count)."),
    Key("n_longitudinal", "integer", "Points along."),
)

SAMPLE_GRID = declare("patient", "sample_grid", _GRID,
                      "The 16 sample points P1…P16 (row-major, head to feet).")
EVALUATION_GRID = declare("patient", "evaluation_grid", _GRID,
                          "The 48 points of the uniformity ε.")

#: The keys of both grids (one loader reads either).
GRID_NAMES = SAMPLE_GRID.names
