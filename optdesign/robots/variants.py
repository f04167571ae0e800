"""A robot file with some of its entries changed: a study's ``[robot.<name>]`` table.

A study may hold the probe farther from its face than the robot file does, or change any
other entry of a robot file, without a copy of that file in the repository: its
``[robot.<name>]`` table lays the values over the file's, as a sweep cell's
``robot.<name>.<key>`` keys do. The changed file is written once, by :func:`robot_variant`,
into a folder named by the hash of the original's text and the values (under
:func:`variants_root`), so the same study always reads the same file and no file there is
ever rewritten with other contents; the run then carries it into its results folder like a
project's own robot file, and every reader of the results reads it there.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping

import tomli_w

from optdesign.config import load_toml

#: Environment variable naming the folder of the written robot files (else the user's
#: cache folder, ``$XDG_CACHE_HOME/optdesign`` or ``~/.cache/optdesign``).
ROOT_VARIABLE = "OPTDESIGN_CACHE"


def variants_root() -> Path:
    """The folder under which :func:`robot_variant` writes (``<cache>/robots``)."""
    base = os.environ.get(ROOT_VARIABLE)
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        base = str(Path(xdg) / "optdesign")
    return Path(base) / "robots"


def flatten(table: Mapping[str, Any], prefix: tuple[str, ...] = ()) -> dict[tuple, Any]:
    """``{key parts: value}`` of a nested table: ``{"tool": {"x": 1}}`` → ``{("tool", "x"): 1}``."""
    out: dict[tuple, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(flatten(v, (*prefix, k)))
        else:
            out[(*prefix, k)] = v
    return out


def has_entry(data: Any, parts: tuple[str, ...]) -> bool:
    """Whether ``data`` holds an entry at ``parts`` (a list index may be a digit string)."""
    for p in parts:
        if isinstance(data, list) and p.isdigit() and int(p) < len(data):
            data = data[int(p)]
        elif isinstance(data, dict) and p in data:
            data = data[p]
        else:
            return False
    return True


def set_entry(data: Any, parts: tuple[str, ...], value: Any) -> None:
    """Set the entry of ``data`` at ``parts`` (an existing path; a list index as a digit string)."""
    for p in parts[:-1]:
        data = data[int(p)] if isinstance(data, list) else data[p]
    if isinstance(data, list):
        data[int(parts[-1])] = value
    else:
        data[parts[-1]] = value


def write_variant(source: Path, values: Mapping[tuple, Any], folder: Path, name: str) -> Path:
    """``folder/<name>.toml``: the robot file ``source`` with ``values`` laid over it.

    A relative ``[urdf] file`` (relative to the robot file) is rewritten relative to the
    new file, so that it still names the same URDF.
    """
    from optdesign.robots.spec import EXAMPLE_ROBOT_DATA

    data = copy.deepcopy(load_toml(source))
    for parts, value in values.items():
        set_entry(data, tuple(parts), value)
    folder.mkdir(parents=True, exist_ok=True)
    urdf = data.get("urdf")
    if isinstance(urdf, dict):
        for key in ("file", "srdf"):
            f = urdf.get(key)
            if isinstance(f, str) and not f.startswith(EXAMPLE_ROBOT_DATA) \
                    and not Path(f).is_absolute():
                urdf[key] = os.path.relpath((Path(source).parent / f).resolve(),
                                            folder.resolve())
    out = folder / f"{name}.toml"
    out.write_text(tomli_w.dumps(data), encoding="utf-8")
    return out


def robot_variant(source: Path, values: Mapping[tuple, Any], name: str) -> Path:
    """The robot file ``source`` with ``values`` laid over it, written once (module docstring).

    Returns:
        ``<variants_root>/<hash>/<name>.toml``; the hash is of the original's text, its
        folder and the values, so a file of that name always holds the same text.
    """
    source = Path(source).resolve()
    key = json.dumps({"source": source.read_text(encoding="utf-8"), "folder": str(source.parent),
                      "values": sorted([list(k), v] for k, v in values.items())},
                     sort_keys=True, default=str)
    folder = variants_root() / hashlib.sha256(key.encode()).hexdigest()[:16]
    out = folder / f"{name}.toml"
    if out.is_file():
        return out
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".variant-", dir=folder.parent))
    write_variant(source, values, tmp, name)
    try:
        tmp.rename(folder)  # atomic: a reader sees the whole file or none
    except OSError:  # written meanwhile by another process: the same text
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
    return out
