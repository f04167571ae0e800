"""A sweep cell's study files: the base study and its patient with the cell's overrides.

:func:`cell_files` writes ``study.toml`` (and ``patient.toml`` when a ``patient.`` key is
overridden) into the cell's folder; the study is then read by the study's own loader
(:func:`optdesign.study.config.load_study`), so every value is validated as in a study file.
Keys must name existing entries (:func:`check_keys`).
"""

from __future__ import annotations

import copy
from pathlib import Path

import tomli_w

from optdesign.config import REPO_ROOT, load_toml, resolve_data_file
from optdesign.errors import ConfigError


def _split(key: str) -> tuple[str, list[str]]:
    if key.startswith("patient."):
        return "patient", key.split(".")[1:]
    if key.startswith("robot."):
        return "robot", key.split(".")[1:]
    return "study", key.split(".")


def _get(data, parts):
    for p in parts:
        if isinstance(data, list) and p.isdigit() and int(p) < len(data):
            data = data[int(p)]
        elif isinstance(data, dict) and p in data:
            data = data[p]
        else:
            return None, False
    return data, True


def _set(data, parts, value) -> None:
    for p in parts[:-1]:
        data = data[int(p)] if isinstance(data, list) else data[p]
    last = parts[-1]
    if isinstance(data, list):
        data[int(last)] = value
    else:
        data[last] = value


def base_data(sweep) -> tuple[dict, dict, Path]:
    """``(study dict, patient dict, patient file)`` of the sweep's base study."""
    study = load_toml(sweep.base)
    name = study.get("patient", "average")
    if not isinstance(name, str):
        raise ConfigError(sweep.base, "patient", "a patient name or path", repr(name))
    patient_file = resolve_data_file(name, "patient")
    return study, load_toml(patient_file), patient_file


def check_keys(sweep) -> None:
    """Every key is one the study (or patient) file may hold, and every cell validates.

    Patient keys must name an existing entry of the patient file; study keys may add an
    entry the base study leaves to its default. Each cell's merged files are then read by
    the study's and the patient's own loaders, so a wrong key or value is found before any
    cell runs.

    Raises:
        ConfigError: Naming the sweep file, the key (with the cell), what was expected and
            what was found.
    """
    import tempfile

    from optdesign.patient import load_patient
    from optdesign.study.config import load_study

    _, patient, patient_file = base_data(sweep)
    keys = list(sweep.fixed) + [k for a in sweep.axes for k in a.keys]
    for key in keys:
        where, parts = _split(key)
        if where == "robot":
            raise ConfigError(sweep.path, key, "a study key or a patient.<key> (robot-file "
                              "overrides are not supported yet)", "a robot.<…> key")
        if where == "patient" and not _get(patient, parts)[1]:
            raise ConfigError(sweep.path, key, f"a key that exists in {Path(patient_file).name}",
                              "no such entry")
    with tempfile.TemporaryDirectory() as tmp:
        for cell in sweep.cells():
            try:
                path = cell_files(sweep, cell, Path(tmp) / cell.id)
                study = load_study(path)
                load_patient(study.patient)
            except ConfigError as exc:
                key = exc.key.replace("<root>", "")
                raise ConfigError(sweep.path, f"cell {cell.id} {cell.params}: {key}",
                                  exc.expected, exc.found) from None


def _path_text(p: Path) -> str:
    try:
        return str(Path(p).resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(Path(p).resolve())


def cell_files(sweep, cell, folder: Path) -> Path:
    """Write the cell's ``study.toml`` (and ``patient.toml``) into ``folder``; its path.

    The cell's study writes its results to ``folder/results`` and its patient is the
    overridden copy (or the base study's patient file, by path).
    """
    study, patient, patient_file = base_data(sweep)
    study, patient = copy.deepcopy(study), copy.deepcopy(patient)
    touched_patient = False
    for key, value in cell.overrides.items():
        where, parts = _split(key)
        if where == "patient":
            _set(patient, parts, value)
            touched_patient = True
        else:
            target = study
            for i, p in enumerate(parts[:-1]):  # optional tables may be created
                target = target.setdefault(p, {})
                if not isinstance(target, dict):
                    raise ConfigError(sweep.base, ".".join(parts[:i + 1]),
                                      f"a table (the sweep overrides {key})", repr(target))
            target[parts[-1]] = value
    folder.mkdir(parents=True, exist_ok=True)
    if touched_patient:
        (folder / "patient.toml").write_text(tomli_w.dumps(patient))
        study["patient"] = _path_text(folder / "patient.toml")
    else:
        study["patient"] = _path_text(patient_file)
    study["output"] = _path_text(folder / "results")
    study["name"] = f"{sweep.name}-{cell.id}"
    path = folder / "study.toml"
    path.write_text(tomli_w.dumps(study))
    return path
