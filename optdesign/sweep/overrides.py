"""A sweep cell's study files: the base study, its patient and robots with the cell's overrides.

:func:`cell_files` writes ``study.toml`` into the cell's folder, ``patient.toml`` when a
``patient.`` key is overridden, and ``robots/<name>.toml`` when a ``robot.<name>.`` key is
(``robot.ur5.tool.contact_offset``). The study loader resolves a robot name in the
``robots/`` folder beside the study file first (:func:`optdesign.config.resolve_data_file`),
so the cell's records keep the name ``<name>``; a relative ``[urdf] file`` of the copied
robot file is rewritten to point at the original URDF. The files are then read by the
study's, the patient's and the robot's own loaders, so every value is validated as in a
data file. Keys must name existing entries (:func:`check_keys`).
"""

from __future__ import annotations

import copy
import shutil
from pathlib import Path

import tomli_w

from optdesign.config import REPO_ROOT, load_toml, resolve_data_file
from optdesign.errors import ConfigError
from optdesign.robots.variants import has_entry, set_entry
from optdesign.study.inherit import study_data


def _split(key: str) -> tuple[str, list[str]]:
    if key.startswith("patient."):
        return "patient", key.split(".")[1:]
    if key.startswith("robot."):
        return "robot", key.split(".")[1:]
    return "study", key.split(".")


def base_data(sweep) -> tuple[dict, dict, Path]:
    """``(study dict, patient dict, patient file)`` of the sweep's base study."""
    study, _ = study_data(sweep.base)
    name = study.get("patient", "average")
    if not isinstance(name, str):
        raise ConfigError(sweep.base, "patient", "a patient name or path", repr(name))
    patient_file = resolve_data_file(name, "patient")
    return study, load_toml(patient_file), patient_file


def _robot_key(sweep, key: str, parts: list[str]) -> tuple[str, list[str]]:
    """``(robot name, key parts in its file)`` of a ``robot.<name>.<key>`` override."""
    if len(parts) < 2 or not all(parts):
        raise ConfigError(sweep.path, key, "robot.<name>.<key in the robot file> (e.g. "
                          "robot.ur5.tool.contact_offset)", "no key after the robot name")
    return parts[0], parts[1:]


def robot_base(sweep, name: str) -> tuple[Path, dict]:
    """The robot file a base study's robot ``name`` is read from, and its data."""
    path = resolve_data_file(name, "robots", near=Path(sweep.base).parent)
    return path, load_toml(path)


def _robot_overrides(sweep, cell) -> dict[str, dict]:
    """``{robot name: {key parts (tuple): value}}`` of the cell's ``robot.`` keys."""
    out: dict[str, dict] = {}
    for key, value in cell.overrides.items():
        where, parts = _split(key)
        if where == "robot":
            name, sub = _robot_key(sweep, key, parts)
            out.setdefault(name, {})[tuple(sub)] = value
    return out


def check_keys(sweep) -> None:
    """Every key is one the study (patient, robot) file may hold, and every cell validates.

    Patient keys must name an existing entry of the patient file and ``robot.<name>.<key>``
    an existing entry of the file the base study reads robot ``<name>`` from; study keys may
    add an entry the base study leaves to its default. Each cell's merged files are then
    read by the robot's, the study's and the patient's own loaders, so a wrong key or value
    is found before any cell runs; an overridden robot must be one the cell's study runs.

    Raises:
        ConfigError: Naming the sweep file, the key (with the cell), what was expected and
            what was found.
    """
    import tempfile

    from optdesign.patient import load_patient
    from optdesign.robots import read_chain_spec
    from optdesign.study.config import load_study

    _, patient, patient_file = base_data(sweep)
    keys = list(sweep.fixed) + [k for a in sweep.axes for k in a.keys]
    for key in keys:
        where, parts = _split(key)
        if where == "robot":
            name, sub = _robot_key(sweep, key, parts)
            try:
                robot_file, robot = robot_base(sweep, name)
            except ConfigError as exc:
                raise ConfigError(sweep.path, key, f"robot.<name>.<key> with a robot name: "
                                  f"{exc.expected}", repr(name)) from None
            if not has_entry(robot, tuple(sub)):
                raise ConfigError(sweep.path, key, f"a key that exists in {robot_file.name}",
                                  "no such entry")
        if where == "patient" and not has_entry(patient, tuple(parts)):
            raise ConfigError(sweep.path, key, f"a key that exists in {Path(patient_file).name}",
                              "no such entry")
    with tempfile.TemporaryDirectory() as tmp:
        for cell in sweep.cells():
            where = f"cell {cell.id} {cell.params}"
            try:
                path = cell_files(sweep, cell, Path(tmp) / cell.id)
            except ConfigError as exc:
                raise ConfigError(sweep.path, f"{where}: {exc.key}", exc.expected,
                                  exc.found) from None
            for name in _robot_overrides(sweep, cell):  # the merged robot file, by its loader
                try:
                    read_chain_spec(path.parent / "robots" / f"{name}.toml")
                except ConfigError as exc:
                    raise ConfigError(sweep.path, f"{where}: robot.{name}."
                                      f"{exc.key.replace('<root>', '')}", exc.expected,
                                      exc.found) from None
            try:
                study = load_study(path)
                load_patient(study.patient)
            except ConfigError as exc:
                key = exc.key.replace("<root>", "")
                raise ConfigError(sweep.path, f"{where}: {key}", exc.expected,
                                  exc.found) from None
            unused = sorted(set(_robot_overrides(sweep, cell)) - set(study.robots))
            if unused:
                raise ConfigError(sweep.path, f"{where}: robot.{unused[0]}",
                                  f"a robot of the cell's study {list(study.robots)}",
                                  repr(unused[0]))


def _path_text(p: Path) -> str:
    try:
        return str(Path(p).resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(Path(p).resolve())


def cell_files(sweep, cell, folder: Path) -> Path:
    """Write the cell's ``study.toml`` (``patient.toml``, ``robots/*.toml``) into ``folder``.

    The cell's study writes its results to ``folder/results``; its patient is the
    overridden copy (or the base study's patient file, by path) and each robot with a
    ``robot.<name>.`` override is read from ``folder/robots/<name>.toml``, as is each robot
    the base study reads from a ``robots/`` folder of its own (copied unchanged); the others
    come from the repository's ``robots/``. Returns the path of ``study.toml``.
    """
    study, patient, patient_file = base_data(sweep)
    study = copy.deepcopy(study)
    if "patient" in cell.overrides:  # the cell's own patient file, not the base study's
        name = cell.overrides["patient"]
        if not isinstance(name, str):
            raise ConfigError(sweep.path, "patient", "a patient name or path", repr(name))
        patient_file = resolve_data_file(name, "patient")
        patient = load_toml(patient_file)
    patient = copy.deepcopy(patient)
    touched_patient = False
    for key, value in cell.overrides.items():
        where, parts = _split(key)
        if where == "robot":
            continue  # written below, one file per robot
        if where == "patient":
            set_entry(patient, tuple(parts), value)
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
    shutil.rmtree(folder / "robots", ignore_errors=True)  # no robot of an earlier cell file
    overrides = _robot_overrides(sweep, cell)
    robots = study.get("robots")
    if isinstance(study.get("robot"), dict) and isinstance(robots, list):
        # the base's [robot.<name>] tables of robots the cell does not run are left out, as
        # a study leaves out those of its base (optdesign.study.config)
        run = {r if r in study["robot"] else _robot_name(sweep, r) for r in robots}
        kept = {n: t for n, t in study["robot"].items() if n in run}
        if kept:
            study["robot"] = kept
        else:
            study.pop("robot")
    beside_base = [r for r in robots if _beside_base(sweep, r)] if isinstance(robots, list) else []
    for name in sorted(set(overrides) | set(beside_base)):
        _write_robot(sweep, name, overrides.get(name, {}), folder / "robots")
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


def _robot_name(sweep, entry: str) -> str:
    """The name a ``robots`` entry is known by: itself, or the ``name`` in its robot file."""
    from optdesign.robots import read_chain_spec

    try:
        return read_chain_spec(resolve_data_file(entry, "robots",
                                                 near=Path(sweep.base).parent)).name
    except ConfigError:
        return entry  # the study's loader names the bad entry


def _beside_base(sweep, name) -> bool:
    """Whether the base study reads robot ``name`` from a ``robots/`` folder of its own."""
    if not isinstance(name, str):
        return False
    try:
        own = resolve_data_file(name, "robots", near=Path(sweep.base).parent).resolve()
    except ConfigError:
        return False  # the study's loader reports it
    try:
        return own != resolve_data_file(name, "robots").resolve()
    except ConfigError:
        return True


def _write_robot(sweep, name: str, values: dict, robots_dir: Path) -> Path:
    """``robots_dir/<name>.toml``: the base robot file with the cell's values.

    A relative ``[urdf] file`` (relative to the robot file) is rewritten relative to the
    copy, so that it still names the same URDF (:func:`optdesign.robots.variants.
    write_variant`).
    """
    from optdesign.robots.variants import write_variant

    source, _ = robot_base(sweep, name)
    return write_variant(source, values, robots_dir, name)
