"""Study inheritance: ``base = "<study>"`` in a study file, and only what differs.

A study file may name another study as its base and state only the keys that differ from
it. The merged study is the base's tables with the file's keys laid over them, table by
table: a sub-table (``[bounds]``, ``[hopping.ur5]``) is merged key by key, any other value
(a number, a string, a list) replaces the base's. A base may itself have a base; a cycle is
an error.

Three keys are the file's own and never inherited, because they name *this* study and
where its results go: ``name`` (required), ``description`` and ``output`` (default
``results/<name>``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from optdesign.config import load_toml, resolve_data_file
from optdesign.errors import ConfigError

OWN_KEYS = ("name", "description", "output")
"""Keys of a study file that its base never supplies."""


def merge_tables(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` laid on it: sub-tables merged recursively, other values replaced."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge_tables(out[k], v)
        else:
            out[k] = v
    return out


def resolve_base(name: object, path: Path) -> Path:
    """The study file named by ``base`` in ``path``: beside it first, then a shipped study.

    Raises:
        ConfigError: ``base`` is not a string or names no study.
    """
    if not isinstance(name, str) or not name:
        raise ConfigError(path, "base", "the name of another study (a string)", repr(name))
    sibling = path.parent / f"{name}.toml"
    if "/" not in name and "\\" not in name and sibling.is_file():
        return sibling
    try:
        return resolve_data_file(name, "studies", near=path.parent)
    except ConfigError as exc:
        raise ConfigError(path, "base", f"the name of an existing study ({exc})",
                          repr(name)) from None


def study_data(path: str | Path) -> tuple[dict[str, Any], tuple[Path, ...]]:
    """The merged contents of a study file and the chain of files it was merged from.

    Returns:
        ``(data, files)``: the study's keys with every ``base`` resolved (no ``base`` key
        left), and the files read, the study's own first, then its base, its base's base….

    Raises:
        ConfigError: An unknown base, or a cycle of bases (naming the file and ``base``).
    """
    path = Path(path)
    chain = [path]
    own = load_toml(path)
    layers = [own]
    data = own
    while "base" in data:
        base = resolve_base(data["base"], chain[-1])
        if any(base.resolve() == p.resolve() for p in chain):
            cycle = " → ".join(p.stem for p in (*chain, base))
            raise ConfigError(chain[-1], "base", "a chain of bases without a cycle",
                              f"the cycle {cycle}")
        chain.append(base)
        data = load_toml(base)
        layers.append(data)
    merged: dict[str, Any] = {}
    for i, layer in enumerate(reversed(layers)):
        inherited = i < len(layers) - 1
        layer = {k: v for k, v in layer.items()
                 if k != "base" and not (inherited and k in OWN_KEYS)}
        merged = merge_tables(merged, layer)
    return merged, tuple(chain)


def study_text(path: str | Path, data: dict[str, Any], bases: tuple[Path, ...]) -> str:
    """The text a results folder keeps as its ``study.toml``.

    A study written out in full is kept as it is, comments included; a study with a base is
    kept merged (every inherited key written out), so that the results folder reads the
    same settings even where the base study changes or is absent.
    """
    if not bases:
        return Path(path).read_text(encoding="utf-8")
    import tomli_w

    names = " → ".join(p.stem for p in (Path(path), *bases))
    return (f"# The study {Path(path).stem} merged with its bases ({names}): every key\n"
            f"# written out, so that these results read the same settings without them.\n"
            + tomli_w.dumps(data))


def results_study_text(study, patient_copy: str | None = None) -> str:
    """The ``study.toml`` a results folder keeps of a :class:`~optdesign.study.config.Study`.

    :func:`study_text`, except that a robot given by path is named by its name (its file is
    copied into the folder's ``robots/``, where the name finds it wherever the folder goes)
    and the patient by ``patient_copy`` when given (the path of its copy relative to the
    folder, ``patient/<file>.toml``: a relative path is looked up beside the study file
    first), else a patient given by path by its absolute path; the study is then written
    merged.
    """
    data = dict(study.raw)
    names = list(study.listed_robots)
    if names and data.get("robots") != names:
        data["robots"] = names
    if patient_copy is not None:
        data["patient"] = patient_copy
    elif data.get("patient", study.patient) != study.patient:
        data["patient"] = study.patient
    if data == dict(study.raw):
        return study_text(study.path, study.raw, study.bases)
    import tomli_w

    names = ("its robots named by their names (their files are in robots/" if patient_copy
             is None else "its robots named by their names and its patient by its copy "
             "(their files are in robots/ and patient/")
    return (f"# The study {Path(study.path).stem} with {names}\n# beside this file)"
            + (" and merged with its bases" if study.bases else "")
            + ": every key written out.\n" + tomli_w.dumps(data))
