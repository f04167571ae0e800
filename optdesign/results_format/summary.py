"""The summary of a results folder: ``summary.json``, ``summary.csv`` and ``timings.json``.

One row per robot in the layout of Table 2 of paper 001 (design, M, ε), ours beside the
paper's (the study file's ``[published]`` table); the fields are :data:`SUMMARY_FIELDS`.
``summary.md`` (the prose around the same numbers) is written by
:mod:`optdesign.study.report`; nothing reads it back.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path

from optdesign.results_format.files import RecordError, read_json, write_json

#: Columns of ``summary.csv`` and keys of every row of ``summary.json``.
SUMMARY_FIELDS = ("robot", "method", "x_s", "y_s", "z_s", "x_G", "y_G", "z_G", "beta_deg",
                  "M", "epsilon", "epsilon_21", "M_nested", "M_lifted", "M_paper_table2",
                  "epsilon_paper_table2")


def summary_rows(records: Mapping[str, dict], published: Mapping[str, Mapping]) -> list[dict]:
    """One row per robot record in Table 2 layout, ours beside the paper's.

    Args:
        records: ``<robot>.json`` records keyed by robot name.
        published: The study's Table 2 values per robot (``M``, ``epsilon``, …).
    """
    rows = []
    for name, r in records.items():
        d = r["design"]
        lifted_ok = [s["M_reverified"] for s in r["lifted"]["starts"]
                     if s["M_reverified"] is not None]
        pub = published.get(name, {})
        rows.append({
            "robot": name, "method": r["method"],
            **{k: d.get(k) for k in ("x_s", "y_s", "z_s", "x_G", "y_G", "z_G")},
            "beta_deg": math.degrees(d["beta"]) if "beta" in d else None,
            "M": r["M"], "epsilon": r["epsilon"], "epsilon_21": r["epsilon_21"],
            "M_nested": r["nested"]["best_M"],
            "M_lifted": min(lifted_ok) if lifted_ok else None,
            "M_paper_table2": pub.get("M"), "epsilon_paper_table2": pub.get("epsilon"),
        })
    return rows


def write_summary_files(out_dir: Path, study_name: str, seed: int, rows: list[dict],
                        timings: dict) -> None:
    """Write ``summary.json``, ``summary.csv`` (the rows) and ``timings.json``."""
    out_dir = Path(out_dir)
    write_json(out_dir / "summary.json", {"study": study_name, "seed": seed, "rows": rows})
    with (out_dir / "summary.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=SUMMARY_FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r[k] is None else r[k]) for k in SUMMARY_FIELDS})
    write_json(out_dir / "timings.json", timings)


def read_summary(results_dir: str | Path) -> dict:
    """Read ``summary.json``: ``{"study", "seed", "rows"}``, each row with :data:`SUMMARY_FIELDS`.

    Raises:
        RecordError: The file is missing or malformed (names the file and the key).
    """
    path = Path(results_dir) / "summary.json"
    data = read_json(path)
    for key in ("study", "seed", "rows"):
        if key not in data:
            raise RecordError(path, key, "missing")
    if not isinstance(data["rows"], list):
        raise RecordError(path, "rows", f"expected a list, found {data['rows']!r}"[:200])
    for i, row in enumerate(data["rows"]):
        missing = [k for k in SUMMARY_FIELDS if not isinstance(row, dict) or k not in row]
        if missing:
            raise RecordError(path, f"rows[{i}].{missing[0]}", "missing")
    return data
