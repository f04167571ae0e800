"""The files a URDF robot reads besides its robot file: the URDF, its meshes, an SRDF.

A ``[urdf]`` table names its files as ``example-robot-data:<path>`` (a file of the installed
example-robot-data package) or as a path relative to the robot file. Inside the URDF a mesh
is ``package://example-robot-data/robots/<path>`` or a path relative to the URDF
(``file://`` allowed). An SRDF, as MoveIt writes it, lists in ``<disable_collisions link1
link2 reason>`` the link pairs its self-collision check leaves out.

:func:`bundle_robot` copies a robot file and every file it reads that is not in
example-robot-data into a folder (a results folder's ``robots/``), so that the folder can be
moved or sent and still loads the robot; a file of example-robot-data is kept as its
reference, with its SHA-256 and the package's version recorded.
"""

from __future__ import annotations

import hashlib
import re
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from optdesign.errors import ConfigError, OptdesignError

#: Prefix of a file of the installed example-robot-data package in a ``[urdf]`` table.
EXAMPLE_ROBOT_DATA = "example-robot-data:"
#: Prefix of a mesh of example-robot-data inside a URDF.
PACKAGE_PREFIX = "package://example-robot-data/robots/"


def reference_file(value: str, robot_file: Path, key: str, what: str) -> Path:
    """A ``[urdf]`` file entry: ``example-robot-data:<path>`` or relative to the robot file.

    Raises:
        ConfigError: No such file (naming the robot file and ``key``).
    """
    if value.startswith(EXAMPLE_ROBOT_DATA):
        from optdesign.reference_models import urdf_path

        try:
            return urdf_path(value[len(EXAMPLE_ROBOT_DATA):])
        except OptdesignError as exc:  # the package's message, with our key
            raise ConfigError(robot_file, key, "a file of the installed example-robot-data",
                              f"{value!r} ({exc})") from None
    f = Path(value) if Path(value).is_absolute() else robot_file.parent / value
    if not f.is_file():
        raise ConfigError(robot_file, key, f"an existing {what} file (relative to the robot "
                          "file, or example-robot-data:<path>)", repr(value))
    return f


def mesh_file(urdf: Path, link: str, filename: str) -> Path:
    """The file of a URDF ``<mesh filename>`` of ``link``.

    Raises:
        ConfigError: Another ``package://`` than example-robot-data's, or a missing file —
            naming the URDF and the element.
    """
    key = f"link[{link}].collision.geometry.mesh.filename"
    if filename.startswith(PACKAGE_PREFIX):
        from optdesign.reference_models import example_robot_data_dir

        file = example_robot_data_dir() / filename[len(PACKAGE_PREFIX):]
    elif "://" not in filename or filename.startswith("file://"):
        rel = Path(filename.removeprefix("file://"))
        file = rel if rel.is_absolute() else (urdf.parent / rel).resolve()
    else:
        raise ConfigError(urdf, key, f"a mesh in {PACKAGE_PREFIX}… or a path relative to the "
                          "URDF", repr(filename))
    if not file.is_file():
        raise ConfigError(urdf, key, "an existing mesh file", f"{filename!r} (no {file})")
    return file


def collision_mesh_names(urdf: Path) -> dict[str, str]:
    """``link -> <mesh filename>`` of the first mesh collision of every link of a URDF."""
    out = {}
    for link in ET.parse(urdf).getroot().iter("link"):
        for col in link.findall("collision"):
            mesh = col.find("geometry/mesh")
            if mesh is not None:
                out[link.get("name")] = mesh.get("filename", "")
                break
    return out


def check_collision_meshes(urdf: Path, links) -> None:
    """Every collision mesh of the chain's ``links`` resolves to a file (:func:`mesh_file`)."""
    names = collision_mesh_names(urdf)
    for link in links:
        if link in names:
            mesh_file(urdf, link, names[link])


@dataclass(frozen=True)
class DisabledPair:
    """One ``<disable_collisions>`` of an SRDF: two links and MoveIt's reason."""

    link1: str
    link2: str
    reason: str


def read_srdf(path: Path, links: set[str]) -> tuple[DisabledPair, ...]:
    """The ``<disable_collisions>`` pairs of an SRDF whose links are both in ``links``.

    Pairs naming links outside the chain (a gripper's) are left out: they have no body.

    Raises:
        ConfigError: The file does not parse, or an element lacks ``link1``/``link2``.
    """
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ConfigError(path, "<robot>", "a readable SRDF (XML) file", str(exc)) from None
    out = []
    for k, el in enumerate(root.iter("disable_collisions")):
        a, b = el.get("link1"), el.get("link2")
        if not a or not b:
            raise ConfigError(path, f"disable_collisions[{k}]", "link1 and link2", el.attrib)
        if a in links and b in links:
            out.append(DisabledPair(a, b, el.get("reason", "")))
    return tuple(out)


def sha256(path: Path) -> str:
    """SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _example_robot_data_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("example-robot-data")
    except PackageNotFoundError:
        return "absent"


def _inside(rel: str) -> bool:
    """Whether a relative path stays below its folder (no ``..``, not absolute)."""
    p = Path(rel)
    return not p.is_absolute() and ".." not in p.parts


def _set_key(text: str, key: str, old: str, new: str) -> str:
    """The robot file's text with ``key = "old"`` of its ``[urdf]`` table made ``"new"``."""
    pattern = re.compile(rf"^(\s*{key}\s*=\s*)([\"']){re.escape(old)}\2", re.M)
    out, n = pattern.subn(lambda m: f"{m.group(1)}\"{new}\"", text, count=1)
    if n != 1:
        raise OptdesignError(f"cannot rewrite [urdf] {key} = {old!r} in a robot file's copy")
    return out


def _bundle_urdf(urdf: Path, value: str, dest: Path, target: str) -> tuple[str, list[dict]]:
    """Copy a URDF to ``dest/target`` with the meshes it names relative to it.

    Meshes of example-robot-data stay references; a relative mesh below the URDF's folder is
    copied to the same place beside the copy; any other (``..``, absolute) is copied into
    ``<target>.meshes/`` and the copy's ``filename`` rewritten. Returns the copy's text
    target and the mesh records.
    """
    text = urdf.read_text(encoding="utf-8")
    meshes, names = [], {}
    for link in ET.parse(urdf).getroot().iter("link"):
        for el in link.iter("mesh"):
            names.setdefault(el.get("filename", ""), link.get("name"))
    out = dest / target
    out.parent.mkdir(parents=True, exist_ok=True)
    for k, (name, link) in enumerate(sorted(names.items())):
        if name.startswith(PACKAGE_PREFIX):
            meshes.append({"filename": name, "source": "example-robot-data"})
            continue
        try:
            src = mesh_file(urdf, link, name)
        except ConfigError:  # a visual mesh only (the chain's collision meshes were checked)
            meshes.append({"filename": name, "source": "missing"})
            continue
        rel = name.removeprefix("file://")
        if not _inside(rel):
            rel = f"{Path(target).name}.meshes/{k}_{src.name}"
            text = text.replace(f'filename="{name}"', f'filename="{rel}"')
        (out.parent / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, out.parent / rel)
        meshes.append({"filename": name, "source": str(src), "file": rel,
                       "sha256": sha256(src)})
    out.write_text(text, encoding="utf-8")
    return target, meshes


def bundle_robot(robot_file: Path, dest: Path, name: str) -> dict:
    """Copy a robot file and what it reads into ``dest`` (module docstring).

    The robot file goes to ``dest/<name>.toml``; a URDF or SRDF named relative to it goes to
    the same relative place when that stays below ``dest``, else to ``<name>.files/`` (the
    copy's key then names it there).

    Returns:
        The record of the copy: ``file``, ``config`` (the copy's text), ``source`` (the
        original) and, for a URDF robot, per file its reference or copy and SHA-256, the
        meshes, and the version of example-robot-data.
    """
    import tomllib

    robot_file = Path(robot_file)
    dest.mkdir(parents=True, exist_ok=True)
    text = robot_file.read_text(encoding="utf-8")
    record: dict = {"file": f"{name}.toml", "source": str(robot_file.resolve())}
    urdf = tomllib.loads(text).get("urdf")
    if isinstance(urdf, dict):
        record["example_robot_data_version"] = _example_robot_data_version()
        for key, what in (("file", "URDF"), ("srdf", "SRDF")):
            value = urdf.get(key)
            if not isinstance(value, str):
                continue
            src = reference_file(value, robot_file, f"urdf.{key}", what)
            entry: dict = {"value": value, "sha256": sha256(src)}
            if value.startswith(EXAMPLE_ROBOT_DATA):
                entry["source"] = "example-robot-data"
            else:
                target = value if _inside(value) else f"{name}.files/{src.name}"
                if target != value:
                    text = _set_key(text, key, value, target)
                if key == "file":
                    _, entry["meshes"] = _bundle_urdf(src, value, dest, target)
                else:
                    (dest / target).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy(src, dest / target)
                entry.update({"source": str(src.resolve()), "copy": target})
            record["urdf" if key == "file" else key] = entry
    (dest / f"{name}.toml").write_text(text, encoding="utf-8")
    record["config"] = text
    return record
