"""The results folder of a scenario, ``results/sim/<scenario>/``, and its text files.

* ``trajectory.npz`` (and ``cases/<case>/trajectory.npz``): :mod:`.trajectory`;
* ``metrics.json``: the numbers of every case and the list ``claims`` (:mod:`.claims`);
* ``provenance.json``: the scenario's text, the versions, the machine and the command;
* figures (PNG) and ``report.md``, written by the family.

Files are written to a temporary name and renamed, so a folder never holds half a file.
"""

from __future__ import annotations

from pathlib import Path

from optdesign.config import REPO_ROOT
from optdesign.results_format.files import json_text, write_atomic


def results_dir(name: str) -> Path:
    """The default results folder of the scenario ``name``: under the current folder."""
    from optdesign.config import project_dir

    return project_dir() / "results" / "sim" / name


def repo_relative(path: str | Path) -> str:
    """``path`` relative to the repository when it is inside it, else as given."""
    try:
        return str(Path(path).resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def write_json(path: str | Path, obj) -> Path:
    """Write JSON atomically (the results format's text: sorted keys, NaN/inf as null)."""
    path = Path(path)
    write_atomic(path, lambda tmp: tmp.write_text(json_text(obj)))
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write text atomically."""
    path = Path(path)
    write_atomic(path, lambda tmp: tmp.write_text(text))
    return path
