"""Field-by-field comparison of two results folders, wall-clock fields left out.

The rule "a change that only restructures the code leaves the default study's results
bit-identical" is checked with it: every ``*.json`` file of either folder, every key, every
number compared exactly (NaN equal to NaN), except what measures time rather than the
study (the whole of ``timings.json`` and every key in :data:`WALL_CLOCK_KEYS`) and what names
the code that made it (:data:`CODE_KEYS`, ``provenance.json``): a restructured code has
another version and commit by definition.
"""

from __future__ import annotations

import math
from pathlib import Path

from optdesign.results_format.files import RecordError, read_json

#: Keys whose values are wall-clock measurements (they differ from run to run).
WALL_CLOCK_KEYS = ("wall_time", "cost_process_seconds", "elapsed", "check_time", "plan_time",
                   "elapsed_s", "check_time_s", "plan_time_s",  # these three: collisions.json
                   # the stage reports (records' ``stages``) and their details
                   "cost_s", "wall_s", "cost_with_nested_starts_s", "nested_cost",
                   "lifted_cost", "hopping_cost")

#: Keys naming the code that made a result (its version from git), not the result.
CODE_KEYS = ("version",)

#: Files that hold wall-clock measurements and the code's identity only.
WALL_CLOCK_FILES = ("timings.json", "provenance.json")


def _walk(a, b, path: str, out: list[str]) -> int:
    """Append the differences of two JSON values to ``out``; return the fields compared."""
    if isinstance(a, dict) and isinstance(b, dict):
        n = 0
        for k in sorted(set(a) | set(b)):
            if k in WALL_CLOCK_KEYS or k in CODE_KEYS:
                continue
            if k not in a or k not in b:
                out.append(f"{path}/{k}: only in {'the second' if k not in a else 'the first'}")
                continue
            n += _walk(a[k], b[k], f"{path}/{k}", out)
        return n
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: {len(a)} vs {len(b)} entries")
            return 1
        return sum(_walk(x, y, f"{path}[{i}]", out) for i, (x, y) in enumerate(zip(a, b)))
    same = a == b and type(a) is type(b) or (
        isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))
    if not same:
        out.append(f"{path}: {a!r} vs {b!r}")
    return 1


def compare_folders(first: str | Path, second: str | Path) -> tuple[list[str], int, int]:
    """Differences between two results folders (module docstring).

    Raises:
        RecordError: A JSON file of either folder that is not a readable JSON object.

    Returns:
        ``(differences, files, fields)``: one line per difference (empty when identical),
        the JSON files and the fields compared.
    """
    first, second = Path(first), Path(second)
    out: list[str] = []
    names = sorted({p.name for p in first.glob("*.json")} | {p.name for p in second.glob("*.json")})
    files = fields = 0
    for name in names:
        if name in WALL_CLOCK_FILES:
            continue
        fa, fb = first / name, second / name
        if not fa.exists() or not fb.exists():
            out.append(f"{name}: only in {first if fa.exists() else second}")
            continue
        files += 1
        a, b = read_json(fa), read_json(fb)
        try:
            fields += _walk(a, b, name, out)
        except RecursionError:
            raise RecordError(fa, "<file>", "nested too deeply to compare") from None
    return out, files, fields
