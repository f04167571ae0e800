"""What ``optdesign collide`` (and the clearance proxy) read from a ``<robot>.json``.

Lenient on purpose, so that a hand-written record can be verified too; a study's own
records are read with :mod:`.study_record`. What is read (everything else is ignored):

* ``robot`` — robot name or path of a robot TOML file (required);
* ``robot_file`` — the robot TOML the study read (optional; relative to the record's
  folder), loaded instead of ``robot`` (:func:`~optdesign.results_format.files.record_robot`);
* ``design`` — named design values in m and rad (required, may be empty); ``x_s, y_s,
  z_s`` there are taken as p_s, the other names go to :func:`optdesign.load_robot`;
* ``points`` — list of ``{"name": …, "q": [...]}`` (required, non-empty). A point without a
  configuration — ``q`` missing, null or with a null/non-finite entry, or
  ``"feasible": false`` — is reported but not checked;
* the patient: ``patient_file`` (the copy of a patient file that is not shipped, relative
  to the record's folder), else ``patient`` as a string (name or path), or a mapping with
  ``file`` (preferred) or ``name``; a relative path is tried against the record's folder
  first (:func:`~optdesign.results_format.files.record_patient`). A command-line override
  replaces it;
* ``p_s`` [m]: top-level ``p_s``, ``patient.p_s`` or ``design.{x_s, y_s, z_s}``; all those
  present must agree to 1e-9 m.

Files considered by :func:`find_records`: the folder's record candidates (every ``*.json``
except :data:`~optdesign.results_format.files.NON_RECORD_STEMS`); among them, those
without ``robot`` and ``points`` are skipped (and named on the progress output).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optdesign.results_format.files import (
    RecordError,
    read_json,
    record_candidates,
    record_patient,
    record_robot,
)


@dataclass(frozen=True, eq=False)
class DesignRecord:
    """What ``optdesign collide`` uses from one ``<robot>.json``.

    Attributes:
        path: The record file.
        robot: Robot name or path.
        design: Design values for :func:`optdesign.load_robot` [m], [rad].
        p_s: Origin of Σ_S in the base frame, shape (3,) [m].
        patient: Patient name or path.
        names: Point names.
        q: (N, nq) configurations; rows of NaN where a point has none.
        chain: What to load the robot from: the record's ``robot_file`` or ``robot``.
    """

    path: Path
    robot: str
    design: dict
    p_s: np.ndarray
    patient: str
    names: list[str]
    q: np.ndarray
    chain: str = ""

    def __post_init__(self):
        if not self.chain:
            object.__setattr__(self, "chain", self.robot)


def _vector(path, key, v, n=None) -> np.ndarray:
    try:
        a = np.array([np.nan if x is None else float(x) for x in v], dtype=float)
    except (TypeError, ValueError):
        raise RecordError(path, key, f"expected a list of numbers, found {v!r}") from None
    if n is not None and a.shape != (n,):
        raise RecordError(path, key, f"expected {n} numbers, found {len(a)}")
    return a


def _p_s(path, rec) -> np.ndarray:
    found = []
    if "p_s" in rec:
        found.append(("p_s", _vector(path, "p_s", rec["p_s"], 3)))
    pat = rec.get("patient")
    if isinstance(pat, dict) and "p_s" in pat:
        found.append(("patient.p_s", _vector(path, "patient.p_s", pat["p_s"], 3)))
    design = rec.get("design", {})
    if all(k in design for k in ("x_s", "y_s", "z_s")):
        found.append(("design.x_s/y_s/z_s",
                      _vector(path, "design", [design[k] for k in ("x_s", "y_s", "z_s")], 3)))
    if not found:
        raise RecordError(path, "p_s", "no p_s (top level, patient.p_s or design.x_s/y_s/z_s)")
    key, ref = found[0]
    for other, v in found[1:]:
        if not np.allclose(v, ref, atol=1e-9, rtol=0):
            raise RecordError(path, other, f"{v.tolist()} disagrees with {key} {ref.tolist()}")
    if not np.isfinite(ref).all():
        raise RecordError(path, key, f"expected 3 finite numbers, found {ref.tolist()}")
    return ref


def _patient(path: Path, rec, override: str | None) -> str:
    if override is not None:
        return override
    try:
        return record_patient(path, rec)
    except RecordError as exc:
        if exc.key != "patient":
            raise
        raise RecordError(path, "patient", "expected a patient name or file (or --patient)"
                          ) from None


def read_design_record(path: str | Path, nq: int | None = None, *,
                patient: str | None = None) -> DesignRecord:
    """Read one ``<robot>.json`` (see module docstring).

    Args:
        path: The record.
        nq: Expected joint count (checked when given).
        patient: Patient name or path replacing the record's.

    Raises:
        RecordError: A key is missing or malformed (names file and key).
    """
    path = Path(path)
    rec = read_json(path)
    for key in ("robot", "design", "points"):
        if key not in rec:
            raise RecordError(path, key, "missing")
    if not isinstance(rec["robot"], str):
        raise RecordError(path, "robot", f"expected a name, found {rec['robot']!r}")
    design = rec["design"]
    if not isinstance(design, dict):
        raise RecordError(path, "design", f"expected a mapping, found {design!r}")
    robot_design = {}
    for k, v in design.items():
        if k in ("x_s", "y_s", "z_s"):
            continue
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            raise RecordError(path, f"design.{k}", f"expected a finite number, found {v!r}")
        robot_design[k] = float(v)
    pts = rec["points"]
    if not isinstance(pts, list) or not pts:
        raise RecordError(path, "points", "expected a non-empty list")
    names, rows = [], []
    for i, p in enumerate(pts):
        if not isinstance(p, dict) or "name" not in p:
            raise RecordError(path, f"points[{i}]", "expected an object with 'name'")
        names.append(str(p["name"]))
        q = p.get("q")
        if q is None or p.get("feasible", True) is False:
            rows.append(None)
            continue
        row = _vector(path, f"points[{i}].q", q, nq)
        rows.append(row if np.isfinite(row).all() else None)
    n = nq if nq is not None else max((len(r) for r in rows if r is not None), default=0)
    for i, r in enumerate(rows):
        if r is not None and len(r) != n:
            raise RecordError(path, f"points[{i}].q", f"expected {n} numbers, found {len(r)}")
    Q = np.array([r if r is not None else np.full(n, np.nan) for r in rows])
    return DesignRecord(path, rec["robot"], robot_design, _p_s(path, rec),
                        _patient(path, rec, patient), names, Q, record_robot(path, rec))


def find_records(results_dir: str | Path) -> tuple[list[Path], list[Path]]:
    """Candidate records of a folder: ``(records, skipped)``.

    The candidates are :func:`~optdesign.results_format.files.record_candidates` (every
    ``*.json`` except the non-record files); those that are not JSON objects with
    ``robot`` and ``points`` are skipped.

    Raises:
        InputError: The folder does not exist.
    """
    records, skipped = [], []
    for p in record_candidates(results_dir):
        try:
            rec = json.loads(p.read_text())
        except (OSError, ValueError, RecursionError):  # not UTF-8, not JSON, nested too deep
            skipped.append(p)
            continue
        ok = isinstance(rec, dict) and "robot" in rec and "points" in rec
        (records if ok else skipped).append(p)
    return records, skipped
