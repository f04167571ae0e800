"""The keys of a sweep file (``studies/sweeps/<name>.toml``), as :mod:`.spec` reads them."""

from __future__ import annotations

from optdesign.keyschema import ABSENT, Key, declare

TOP = declare("sweep", "", (
    Key("name", "string", "The sweep's name (results/sweeps/<name>)."),
    Key("description", "string", "What the sweep varies and why.", default=""),
    Key("base", "string", "The study every cell starts from (name or path)."),
    Key("fixed", "table", "Overrides of every cell: dotted key → value (see [fixed]).",
        default={}),
    Key("axes", "array of tables", "The swept parameters; the cells are their product (see "
        "axes[]).", default=ABSENT),
    Key("run", "table", "How each cell is run (see [run]).", default={}),
), "The top level of a sweep file.")

FIXED = declare("sweep", "fixed", (
    Key("<key>", "number, string, boolean or list", 'A dotted key of the study ("multistart.'
        'starts"), of its patient ("patient.chest.semi_axis_lateral") or of a robot file '
        '("robot.ur5.tool.contact_offset"), which must exist there, and its value.',
        "the key's"),
), "Overrides applied to every cell.")

AXIS = declare("sweep", "axes[]", (
    Key("key", "string", "The dotted key swept (as in [fixed])."),
    Key("values", "list", "Its values (exactly one of values and range).", "the key's",
        ABSENT),
    Key("range", "table", "Evenly spaced values (see axes[].range).", default=ABSENT),
    Key("zip", "list of {key, values or range} tables", "Several keys varied together, equal "
        "lengths (instead of key).", default=ABSENT),
), "One swept dimension.")

ZIP = declare("sweep", "axes[].zip[]", (
    Key("key", "string", "A dotted key varied with the others of the zip."),
    Key("values", "list", "Its values.", "the key's", ABSENT),
    Key("range", "table", "Evenly spaced values (see axes[].range).", default=ABSENT),
), "One key of a zipped axis (the keys of axes[] without zip).")

RANGE = declare("sweep", "axes[].range", (
    Key("start", "number", "First value.", "the key's"),
    Key("stop", "number", "Last value (included).", "the key's"),
    Key("num", "integer", "Number of values (≥ 2 unless start = stop)."),
), "Evenly spaced values of an axis.")

RUN = declare("sweep", "run", (
    Key("figures", "boolean", "Draw each cell's figures.", default=False),
    Key("collisions", "boolean", "Run each cell's collision verification.", default=True),
), "How each cell is run.")

#: The keys an axis with ``zip`` accepts (the zip alone).
ZIP_AXIS_NAMES = {"zip"}
