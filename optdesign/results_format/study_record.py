"""Reading a study's ``<robot>.json`` record, checked against the layout the study writes.

The record is written by :func:`optdesign.study.records.robot_record`; the keys that the
readers of a results folder use (``optdesign check``, ``sensitivity``, ``clearance``) are
checked here, once, with an error naming the file and the key:

* ``robot`` (string), ``method`` (string), ``design`` (mapping of names to numbers, m and
  rad), ``M``, ``kappa_max``, ``length_scale``, ``penalty`` (numbers), ``all_feasible``
  (boolean), ``epsilon`` and ``epsilon_21`` (number or null: infinite), ``w_u`` (6
  numbers);
* ``patient.file`` (string) and ``patient.p_s`` (3 numbers, m);
* ``points`` (the 21 optimisation points) and ``grid48`` (the 48-point grid): non-empty
  lists of ``{"name": string, "feasible": boolean, "mu": number, "q": list or null}``;
  the points also carry ``lambda`` (number). In ``q`` a null entry is a missing value.

``stages`` (optional: records written before the search had stage reports lack it) is a
non-empty list of ``{"name": string, "M_before": number or null, "M_after": number or null,
"solves": number, "cost_s": number or null}``, one per search stage in the order they ran.

``robot_file`` (optional: the robot TOML the study read from its own ``robots/`` folder,
relative to the record's folder) must name an existing file, and so must ``patient_file``
(optional: the copy of a patient file that is not shipped, relative to the record's
folder).

The other keys are written for the reader of the file and are passed through unchecked.
"""

from __future__ import annotations

import math
from pathlib import Path

from optdesign.results_format.files import RecordError, read_json, record_patient, record_robot

_NUMBER = "a finite number"


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check(path: Path, key: str, v, kind: str, length: int | None = None) -> None:
    """Raise :class:`RecordError` unless ``v`` (the value of ``key``) is of ``kind``."""
    if kind == "number":
        ok, want = _is_number(v), _NUMBER
    elif kind == "number or null":
        ok, want = v is None or _is_number(v), "a finite number or null"
    elif kind == "string":
        ok, want = isinstance(v, str) and bool(v), "a non-empty string"
    elif kind == "boolean":
        ok, want = isinstance(v, bool), "true or false"
    elif kind == "numbers":
        want = f"a list of {length} numbers" if length else "a list of numbers"
        ok = (isinstance(v, list) and (length is None or len(v) == length)
              and all(_is_number(x) for x in v))
    elif kind == "numbers or nulls, or null":
        want = "null or a list of numbers (null entries allowed)"
        ok = v is None or (isinstance(v, list) and all(x is None or _is_number(x) for x in v))
    elif kind == "mapping":
        ok, want = isinstance(v, dict), "a mapping"
    elif kind == "list":
        ok, want = isinstance(v, list) and bool(v), "a non-empty list"
    else:  # pragma: no cover - a programming error
        raise ValueError(kind)
    if not ok:
        raise RecordError(path, key, f"expected {want}, found {v!r}"[:200])


def _get(path: Path, table: dict, key: str, prefix: str = ""):
    dotted = f"{prefix}{key}"
    if key not in table:
        raise RecordError(path, dotted, "missing")
    return table[key]


#: Top-level keys of a study record and their kinds (see the module docstring).
TOP_LEVEL = {"robot": "string", "method": "string", "design": "mapping", "M": "number",
             "all_feasible": "boolean", "kappa_max": "number", "length_scale": "number",
             "penalty": "number", "epsilon": "number or null", "epsilon_21": "number or null",
             "patient": "mapping", "points": "list", "grid48": "list"}
#: Keys of each entry of ``stages`` (the search stages' reports).
STAGE_KEYS = {"name": "string", "M_before": "number or null", "M_after": "number or null",
              "solves": "number", "cost_s": "number or null"}
#: Keys of each entry of ``points`` and of ``grid48``.
POINT_KEYS = {"name": "string", "feasible": "boolean", "mu": "number",
              "q": "numbers or nulls, or null"}


def validate_study_record(path: str | Path, rec: dict) -> dict:
    """Check the keys of a study record (module docstring); return ``rec`` unchanged.

    Raises:
        RecordError: A key is missing or of the wrong kind (names the file and the key).
    """
    path = Path(path)
    for key, kind in TOP_LEVEL.items():
        _check(path, key, _get(path, rec, key), kind)
    _check(path, "w_u", _get(path, rec, "w_u"), "numbers", 6)
    if "robot_file" in rec:
        record_robot(path, rec)
    if "patient_file" in rec:
        record_patient(path, rec)
    for k, v in rec["design"].items():
        _check(path, f"design.{k}", v, "number")
    pat = rec["patient"]
    _check(path, "patient.file", _get(path, pat, "file", "patient."), "string")
    _check(path, "patient.p_s", _get(path, pat, "p_s", "patient."), "numbers", 3)
    for list_key in ("points", "grid48"):
        for i, p in enumerate(rec[list_key]):
            prefix = f"{list_key}[{i}]."
            _check(path, prefix[:-1], p, "mapping")
            for key, kind in POINT_KEYS.items():
                _check(path, prefix + key, _get(path, p, key, prefix), kind)
            if list_key == "points":
                _check(path, prefix + "lambda", _get(path, p, "lambda", prefix), "number")
    if "stages" in rec:
        _check(path, "stages", rec["stages"], "list")
        for i, st in enumerate(rec["stages"]):
            prefix = f"stages[{i}]."
            _check(path, prefix[:-1], st, "mapping")
            for key, kind in STAGE_KEYS.items():
                _check(path, prefix + key, _get(path, st, key, prefix), kind)
    return rec


def read_study_record(path: str | Path) -> dict:
    """Read and check one ``<robot>.json`` written by a study (module docstring).

    Raises:
        RecordError: The file is not JSON, or a key is missing or malformed (names both).
    """
    return validate_study_record(path, read_json(path))
