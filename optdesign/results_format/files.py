"""The files of a results folder, and the JSON form every one of them is written in.

A results folder (``optdesign run`` writes one per study) holds one record
``<robot>.json`` per robot and these other JSON files, which are not records:

* ``summary.json`` — one row per robot in Table 2 layout (:mod:`.summary`);
* ``timings.json`` — wall times per robot and method [s];
* ``collisions.json`` — ``optdesign collide``'s verification;
* ``clearance.json`` — ``optdesign clearance``'s report;
* ``relaxation.json`` — ``optdesign relax``'s diagnosis (:mod:`optdesign.study.relaxation`);
* ``config.json`` — not written any more; skipped so that older folders still read.

Every JSON file is written by :func:`write_json`: sorted keys, one-space indentation,
``repr`` floats (Python's shortest round-trip form) and a final newline, so identical
results give identical bytes. Records store non-finite numbers as ``null``
(:func:`json_float`, :func:`json_list`).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from optdesign.errors import InputError

#: Stems of the JSON files of a results folder that are not ``<robot>.json`` records.
NON_RECORD_STEMS = ("summary", "timings", "collisions", "clearance", "config", "provenance",
                    "infeasibility", "robust", "certificate", "relaxation")


class RecordError(InputError):
    """A results file is malformed.

    Attributes:
        path: The file.
        key: The offending (dotted) key, or ``<file>`` for the whole file.
    """

    def __init__(self, path: str | Path, key: str, problem: str):
        self.path, self.key = Path(path), key
        super().__init__(f"{path}: key '{key}': {problem}")


def record_path(folder: str | Path, robot: str) -> Path:
    """The record file of ``robot`` in a results folder: ``folder/<robot>.json``.

    Raises:
        ConfigError: ``robot`` is not a plain name (:func:`~.output.plain_name`): the record
            would lie outside ``folder``.
    """
    from optdesign.results_format.output import plain_name

    return Path(folder) / f"{plain_name(robot, folder, '<robot>', 'robot name')}.json"


#: Folder of a results folder holding the robot files its study read from its own
#: ``robots/`` folder (a sweep cell's overridden robots); a record names its file in
#: ``robot_file``, relative to the record's folder.
ROBOTS_FOLDER = "robots"


def record_robot(path: str | Path, rec: dict) -> str:
    """The robot of a record to load: its ``robot_file`` if it has one, else ``robot``.

    ``robot_file`` (written when the study read the robot from its own ``robots/`` folder,
    e.g. a sweep cell's ``robot.<name>.<key>`` override) is relative to the record's folder.

    Raises:
        RecordError: ``robot_file`` is not a string or names no file.
    """
    if "robot_file" not in rec:
        return rec["robot"]
    f = rec["robot_file"]
    if not isinstance(f, str) or not f:
        raise RecordError(path, "robot_file", f"expected a path to a robot TOML, found {f!r}")
    full = Path(f) if Path(f).is_absolute() else Path(path).parent / f
    if not full.is_file():
        raise RecordError(path, "robot_file", f"expected an existing file, found {f!r} "
                          f"(no {full})")
    return str(full)


#: Folder of a results folder holding the study's patient file when it is not one of the
#: shipped patients (a project's own, a sweep cell's); a record names it in
#: ``patient_file``, relative to the record's folder.
PATIENT_FOLDER = "patient"


def record_patient(path: str | Path, rec: dict) -> str:
    """The patient of a record to load: its ``patient_file`` if it has one, else ``patient``.

    ``patient_file`` (written when the study's patient file is not shipped data and was
    copied into the results folder's :data:`PATIENT_FOLDER`) is relative to the record's
    folder. Otherwise ``patient`` is a name or a path, or a mapping with ``file``
    (preferred) or ``name``; a relative path ending in ``.toml`` is tried against the
    record's folder first, else it is left to the patient loader (a shipped patient is
    stored as ``patient/<file>.toml`` of the shipped data).

    Raises:
        RecordError: ``patient_file`` is not a string or names no file, or the record has
            no patient.
    """
    if "patient_file" in rec:
        f = rec["patient_file"]
        if not isinstance(f, str) or not f:
            raise RecordError(path, "patient_file",
                              f"expected a path to a patient TOML, found {f!r}")
        full = Path(f) if Path(f).is_absolute() else Path(path).parent / f
        if not full.is_file():
            raise RecordError(path, "patient_file", f"expected an existing file, found {f!r} "
                              f"(no {full})")
        return str(full)
    pat = rec.get("patient")
    if isinstance(pat, dict):
        pat = pat.get("file", pat.get("name"))
    if not isinstance(pat, str) or not pat:
        raise RecordError(path, "patient", f"expected a patient name or file, found {pat!r}")
    local = Path(path).parent / pat
    return str(local) if pat.endswith(".toml") and local.is_file() else pat


def record_candidates(results_dir: str | Path) -> list[Path]:
    """Every ``*.json`` of a folder except the non-record files, sorted by name.

    Raises:
        InputError: The folder does not exist.
    """
    d = Path(results_dir)
    if not d.is_dir():
        raise InputError(f"{d}: no such results folder")
    return sorted(p for p in d.glob("*.json") if p.stem not in NON_RECORD_STEMS)


# ----------------------------------------------------------------------------- values
def json_float(v) -> float | None:
    """A float for JSON: ``inf`` and NaN become None (``null``)."""
    v = float(v)
    return v if math.isfinite(v) else None


def json_list(a) -> list[float | None]:
    """The flattened array ``a`` as a list of JSON floats (non-finite entries as None)."""
    return [None if not math.isfinite(float(v)) else float(v) for v in np.ravel(a)]


def json_matrix(a) -> list:
    """A 1-D or 2-D array as (nested) lists of JSON floats."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return json_list(a)
    return [json_matrix(r) for r in a]


def _default(o):
    if isinstance(o, np.ndarray):
        return json_matrix(o)
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o))


# ----------------------------------------------------------------------------- files
def json_text(data) -> str:
    """The text :func:`write_json` writes (sorted keys, indent 1, final newline)."""
    return json.dumps(data, indent=1, sort_keys=True, default=_default) + "\n"


def write_atomic(path: str | Path, write) -> Path:
    """``write(tmp)`` to a temporary name beside ``path``, then rename it to ``path``.

    A folder never holds half a file, whatever interrupts the writer.
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)
    return path


def write_json(path: str | Path, data) -> None:
    """Write JSON with sorted keys (byte-identical for identical results)."""
    Path(path).write_text(json_text(data))


def read_json(path: str | Path) -> dict:
    """Read a JSON object from a results file.

    Raises:
        RecordError: The file is unreadable, not JSON or not an object (key ``<file>``).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise RecordError(path, "<file>", f"not readable JSON ({type(exc).__name__}: "
                          f"{exc})"[:300]) from None
    if not isinstance(data, dict):
        raise RecordError(path, "<file>", f"expected a JSON object, found {type(data).__name__}")
    return data
