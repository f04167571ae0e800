"""The declared keys of the data files: one table per TOML table, read by loader and docs.

Each loader declares the keys of each table it reads as a :class:`KeyTable` (key → type,
unit, default, meaning) and checks the file against the same table
(``Table.unknown_keys(KEYS.names)``); ``optdesign reference`` writes
``docs/reference/keys.md`` from the registry :data:`TABLES`. The reference therefore lists
exactly the keys the loaders accept.

Keys of settings held in a dataclass (a study's ``[ik]``, ``[hopping]``, …) are read from
the dataclass: its fields, their defaults and the ``Attributes:`` section of its docstring
(:func:`dataclass_keys`); a unit is the last ``[...]`` of the meaning.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

#: The default of a key that must be given.
REQUIRED = "required"

#: The default of an optional key without one (absent: the feature is off).
ABSENT = "absent"


@dataclass(frozen=True)
class Key:
    """One key of a table.

    Attributes:
        name: The key; ``<…>`` for a key named by the file (a design variable, a robot).
        type: ``number``, ``integer``, ``string``, ``boolean``, ``list``, ``table``, … in
            words.
        meaning: What it sets, in a sentence.
        unit: SI unit of the value (``-`` for a pure number, ``deg`` where the key says so).
        default: The value used when the key is absent, :data:`REQUIRED` or :data:`ABSENT`.
    """

    name: str
    type: str
    meaning: str
    unit: str = "-"
    default: object = REQUIRED


@dataclass(frozen=True)
class KeyTable:
    """The keys of one TOML table of one kind of file.

    Attributes:
        file: Kind of file (``robot``, ``patient``, ``study``, ``sweep``, ``scenario``…).
        table: Dotted table name (``""`` for the top level, ``joints[]`` for each row of an
            array of tables, ``hopping.<robot>`` for a table named by the file).
        keys: The keys, in the reference's order.
        meaning: What the table is.
    """

    file: str
    table: str
    keys: tuple[Key, ...]
    meaning: str = ""

    @property
    def names(self) -> set[str]:
        """The fixed key names (those a loader checks with ``unknown_keys``)."""
        return {k.name for k in self.keys if not k.name.startswith("<")}


#: Every declared table, by ``(file, table)``, in declaration order.
TABLES: dict[tuple[str, str], KeyTable] = {}


def declare(file: str, table: str, keys, meaning: str = "") -> KeyTable:
    """Declare (register) the keys of a table and return them."""
    t = KeyTable(file, table, tuple(keys), meaning)
    TABLES[(file, table)] = t
    return t


_TYPES = {"int": "integer", "float": "number", "str": "string", "bool": "boolean"}


def _type_name(annotation) -> str:
    text = str(annotation).replace("typing.", "")
    if text.startswith(("tuple", "list")):
        inner = text[text.find("[") + 1:].split(",")[0].strip(" ]")
        return f"list of {_TYPES.get(inner, inner)}s"
    return " or ".join(_TYPES.get(p.strip(), p.strip()) for p in text.split("|")
                       if p.strip() != "None")


def _attribute_docs(cls) -> dict[str, str]:
    """``field -> meaning`` from the ``Attributes:`` section of ``cls``'s docstring."""
    doc = cls.__doc__ or ""
    if "Attributes:" not in doc:
        return {}
    out, name = {}, None
    for line in doc.split("Attributes:", 1)[1].splitlines()[1:]:
        m = re.match(r"^ {8}(\w+): (.*)$", line)
        if m:
            name, out[m.group(1)] = m.group(1), m.group(2).strip()
        elif name and line.startswith(" " * 12):
            out[name] += " " + line.strip()
        elif line.strip() and not line.startswith(" " * 8):
            break
    return out


def _plain(text: str) -> str:
    """Docstring markup as Markdown: ``:role:`x``` and double backquotes become `x`."""
    text = re.sub(r":\w+:`~?([^`]+)`", r"`\1`", text)
    return text.replace("``", "`")


def _unit(meaning: str) -> str:
    """The first ``[unit]`` of a meaning (``-`` if none)."""
    found = re.search(r"\[([^\[\]]{1,16})\]", meaning)
    return found.group(1) if found else "-"


def dataclass_keys(cls, skip=(), types: dict[str, str] | None = None,
                   meanings: dict[str, str] | None = None) -> tuple[Key, ...]:
    """The keys of a settings dataclass: fields, defaults, meanings from its docstring.

    Args:
        cls: The dataclass.
        skip: Fields that are not keys of the file.
        types: Type words that replace the annotation's (e.g. ``integer or "adaptive"``).
        meanings: Meanings of fields the docstring does not describe (or describes for
            the code rather than for the file).
    """
    docs = {**_attribute_docs(cls), **(meanings or {})}
    out = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = REQUIRED
        if isinstance(default, tuple):
            default = list(default)
        elif default is None:
            default = ABSENT
        meaning = _plain(docs.get(f.name, ""))
        out.append(Key(f.name, (types or {}).get(f.name, _type_name(f.type)), meaning,
                       _unit(meaning), default))
    return tuple(out)
