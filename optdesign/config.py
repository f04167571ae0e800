"""Reading and validating TOML data files (robots, patients, studies).

Every accessor names the file and the dotted key in its error, says what was expected
and what was found (see :class:`optdesign.errors.ConfigError`).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any, Mapping

from optdesign.errors import ConfigError

_MISSING = object()

#: The repository (or, installed from a wheel, the folder holding the package). Paths stored
#: in results records are relative to the shipped data folder, which in a source checkout is
#: this folder: ``patient/average.toml``, ``robots/ur5.toml``.
REPO_ROOT = Path(__file__).resolve().parents[1]

#: Kinds of data file a project folder and the shipped data both hold, one folder each.
DATA_KINDS = ("robots", "patient", "studies")

#: Folder inside the package where a wheel carries the shipped data (setup.py copies
#: ``robots/ patient/ studies/`` there at build time; a source checkout has none).
PACKAGED_DATA = Path(__file__).resolve().parent / "_data"


def shipped_data_root() -> Path:
    """Folder holding the shipped ``robots/ patient/ studies/``: read only, never written.

    The package's ``_data`` folder when installed from a wheel, else the repository.
    """
    return PACKAGED_DATA if PACKAGED_DATA.is_dir() else REPO_ROOT


def project_dir() -> Path:
    """The user's project folder: the current folder (its ``studies/ robots/ patient/``)."""
    return Path.cwd()


def data_dir(kind: str) -> Path:
    """Folder of the shipped data files of a kind (``robots``, ``patient``, ``studies``)."""
    return shipped_data_root() / kind


def search_dirs(kind: str, near: Path | None = None) -> list[Path]:
    """Folders a short name of a kind is looked up in, first match wins.

    ``<near>/<kind>/`` when given (a sweep cell's or a results folder's ``robots/`` beside
    its ``study.toml``: the file's own data comes first), then the current folder's
    ``<kind>/`` (the user's project folder), then the shipped data.
    """
    dirs = [Path(near) / kind] if near is not None else []
    dirs += [project_dir() / kind, data_dir(kind)]
    out: list[Path] = []
    for d in dirs:
        if d.resolve() not in [o.resolve() for o in out]:
            out.append(d)
    return out


def is_shipped(path: str | Path) -> bool:
    """Whether a file is one of the shipped data files (not a project's own)."""
    try:
        Path(path).resolve().relative_to(shipped_data_root().resolve())
    except ValueError:
        return False
    return True


def shipped_relative(path: str | Path) -> str:
    """A shipped data file as ``<kind>/<file>`` (the form results records store), else as is.

    Any other file is kept as its absolute path, so that a record read from another folder
    finds it.
    """
    p = Path(path).resolve()
    try:
        return str(p.relative_to(shipped_data_root().resolve()))
    except ValueError:
        return str(p)


def resolve_data_file(name_or_path: str | Path, kind: str, near: Path | None = None) -> Path:
    """Resolve a short name (``ur5``) or a path to a TOML file of the given kind.

    A short name is looked up in ``<near>/<kind>/`` when ``near`` is given (a sweep cell's
    ``robots/ur5.toml`` beside its ``study.toml``), then in the current folder's
    ``<kind>/``, then in the shipped data (:func:`search_dirs`). A relative path is
    taken against ``near`` (the folder of the file that names it) when it exists there, else
    against the current folder, else against the shipped data folder (records store shipped
    files as ``patient/average.toml``); a relative path without ``.toml`` that is no file
    there is a name in a sub-folder of ``<kind>/`` (``variants/chest_small``).

    Raises:
        ConfigError: If neither a file of that name nor the path exists; the message lists
            the valid names.
    """
    p = Path(name_or_path)
    is_path = p.suffix == ".toml" or len(p.parts) > 1
    if is_path and not p.is_absolute():
        for root in ([Path(near)] if near is not None else []) + [Path.cwd(),
                                                                   shipped_data_root()]:
            if (root / p).is_file():
                p = root / p
                break
    if p.is_file():
        return p
    if p.suffix == ".toml" or p.exists() or p.is_absolute():
        raise ConfigError(p, "<file>", "an existing TOML file", "no such file")
    # a name with a folder (``variants/chest_small``) is a name in a sub-folder of <kind>/
    for d in search_dirs(kind, near):
        if (d / f"{name_or_path}.toml").is_file():
            return d / f"{name_or_path}.toml"
    names = sorted({f.stem for d in search_dirs(kind, near) for f in d.glob("*.toml")})
    raise ConfigError(
        name_or_path, "<name>", f"a {kind} name in {names} or a path to a .toml file", "unknown"
    )


def resolve_named_file(name_or_path: str | Path, kind: str, sub: str, what: str) -> Path:
    """A bare name in ``<kind>/<sub>/`` (a scenario, a sweep) or a path to a TOML.

    The name is looked up in the current folder's ``<kind>/<sub>/`` first, then in the
    shipped data's.

    Raises:
        ConfigError: No such name (the message lists the valid ones) or no such file.
    """
    name = str(name_or_path)
    if name.endswith(".toml") or "/" in name:
        return resolve_data_file(name, kind)
    dirs = [d / sub for d in search_dirs(kind)]
    for d in dirs:
        if (d / f"{name}.toml").is_file():
            return d / f"{name}.toml"
    names = sorted({f.stem for d in dirs for f in d.glob("*.toml")})
    raise ConfigError(name, "<name>", f"a {what} name in {names} or a path to a .toml file",
                      "unknown")


def load_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; unreadable, non-UTF-8 or invalid TOML becomes :class:`ConfigError`."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(path, "<syntax>", "valid TOML", str(exc)) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(path, "<file>", "a UTF-8 text file", f"byte {exc.start}: "
                          f"{exc.reason}") from None
    except RecursionError:
        raise ConfigError(path, "<syntax>", "valid TOML", "nested too deeply") from None
    except OSError as exc:
        raise ConfigError(path, "<file>", "a readable file", exc.strerror) from None


class Table:
    """A TOML table bound to its file and key prefix, with typed accessors."""

    def __init__(self, data: dict[str, Any], path: str | Path, prefix: str = ""):
        if not isinstance(data, dict):
            raise ConfigError(path, prefix or "<root>", "a table", type(data).__name__)
        self.data, self.path, self.prefix = data, Path(path), prefix

    def key(self, name: str) -> str:
        """Dotted name of a key of this table."""
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, expected: str, found: Any) -> ConfigError:
        """Build the error for key ``name``."""
        return ConfigError(self.path, self.key(name), expected, found)

    def has(self, name: str) -> bool:
        """Whether the key is present."""
        return name in self.data

    def raw(self, name: str, default: Any = _MISSING) -> Any:
        """Value of a key, or ``default``; missing without default raises."""
        if name not in self.data:
            if default is _MISSING:
                raise self.error(name, "a value", "missing")
            return default
        return self.data[name]

    def number(self, name: str, default: Any = _MISSING, *, positive: bool = False) -> float:
        """A finite real number (ints accepted)."""
        v = self.raw(name, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.error(name, "a finite number", repr(v))
        if positive and v <= 0:
            raise self.error(name, "a positive number", repr(v))
        return float(v)

    def integer(self, name: str, default: Any = _MISSING, *, minimum: int | None = None) -> int:
        """An integer, optionally bounded below."""
        v = self.raw(name, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(name, "an integer", repr(v))
        if minimum is not None and v < minimum:
            raise self.error(name, f"an integer >= {minimum}", repr(v))
        return v

    def string(self, name: str, default: Any = _MISSING, *, choices: tuple | None = None) -> str:
        """A string, optionally one of ``choices``."""
        v = self.raw(name, default)
        if not isinstance(v, str):
            raise self.error(name, "a string", repr(v))
        if choices is not None and v not in choices:
            raise self.error(name, f"one of {list(choices)}", repr(v))
        return v

    def boolean(self, name: str, default: Any = _MISSING) -> bool:
        """A boolean."""
        v = self.raw(name, default)
        if not isinstance(v, bool):
            raise self.error(name, "true or false", repr(v))
        return v

    def vector(self, name: str, length: int | None = None, default: Any = _MISSING) -> list[float]:
        """A list of finite numbers, optionally of a fixed length."""
        v = self.raw(name, default)
        want = f"a list of {length} numbers" if length else "a list of numbers"
        if not isinstance(v, list) or (length is not None and len(v) != length):
            raise self.error(name, want, repr(v))
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise self.error(name, want, repr(v))
        return [float(x) for x in v]

    def table(self, name: str, default: Any = _MISSING) -> Table:
        """A sub-table."""
        v = self.raw(name, default)
        if not isinstance(v, dict):
            raise self.error(name, "a table", repr(v) if not isinstance(v, list) else "a list")
        return Table(v, self.path, self.key(name))

    def tables(self, name: str) -> list[Table]:
        """An array of tables (``[[name]]``)."""
        v = self.raw(name)
        if not isinstance(v, list) or not v or not all(isinstance(x, dict) for x in v):
            raise self.error(name, "a non-empty array of tables", repr(v)[:60])
        return [Table(x, self.path, f"{self.key(name)}[{i}]") for i, x in enumerate(v)]

    def unknown_keys(self, allowed: set[str]) -> None:
        """Reject keys not in ``allowed`` (catches typos in data files)."""
        extra = sorted(set(self.data) - allowed)
        if extra:
            raise self.error(extra[0], f"one of the keys {sorted(allowed)}", "an unknown key")


#: A closed range ``(lowest, highest)`` of a number in a data file.
Range = tuple[float, float]


def _limit_targets(data: Any, parts: list[str], prefix: str):
    """``(dotted key, value)`` of every entry a limit key names (a part may be a pattern)."""
    from fnmatch import fnmatchcase

    if not parts:
        yield prefix, data
        return
    head, rest = parts[0], parts[1:]
    if isinstance(data, list):
        for i, x in enumerate(data):  # an array of tables: each entry
            yield from _limit_targets(x, parts, f"{prefix}[{i}]")
        return
    if not isinstance(data, dict):
        return
    for k, v in data.items():
        if fnmatchcase(str(k), head) and (not rest or isinstance(v, (dict, list))):
            yield from _limit_targets(v, rest, f"{prefix}.{k}" if prefix else k)


def check_limits(path: str | Path, data: Mapping[str, Any], limits: Mapping[str, Range]) -> None:
    """Every number a limit key names lies in its range (a data file's sizes, :class:`Range`).

    ``limits`` maps dotted keys to their closed ranges. A part of a key may be a pattern
    (``hopping.*.generations``: every robot's sub-table; ``bounds.*_deg``); an entry takes the
    range of the first key that names it, in the table's order. An array of tables is
    entered entry by entry, and a list value has each of its numbers checked. Entries that
    are absent or not numbers are left to the typed accessors of the loader.

    Raises:
        ConfigError: A number outside its range (names the file, the key and the range).
    """
    seen: set[str] = set()
    for key, (lo, hi) in limits.items():
        for dotted, v in _limit_targets(data, key.split("."), ""):
            if dotted in seen:
                continue
            seen.add(dotted)
            for x in (v if isinstance(v, list) else [v]):
                if isinstance(x, bool) or not isinstance(x, (int, float)):
                    continue
                if not (lo <= x <= hi):  # NaN fails too
                    raise ConfigError(path, dotted, f"a number in [{lo:g}, {hi:g}]", repr(v)[:80])
