"""``optdesign sweep SWEEP``: every cell as a full study, resumable, on any executor.

Each cell runs the study pipeline (:func:`optdesign.study.pipeline.run_study`) in one worker
(its own solves in that process, Numba on one thread), into ``OUT/cells/<cell id>/results``,
and stores its table row in ``OUT/cells/<cell id>/row.json`` the moment it finishes (written
to a temporary name, then renamed), with the cell's key (:func:`cell_key`: the whole merged
study, the contents of its robot, URDF and patient files, the sweep's ``[run]`` settings and
the code fingerprint). A sweep started again skips the cells whose row holds the key the
cell has now, and computes again every cell whose inputs changed (a ``[fixed]`` setting, an
axis value, a robot or patient file, the code), so an interrupted sweep (Ctrl-C, SIGKILL,
a lost Dask worker) resumes where it stopped and gives the same table (a cell interrupted
mid-way resumes from its study's checkpointed starts, :mod:`optdesign.study.pipeline`); a
cell whose study fails is recorded with its error and the others go on. A finished cell
keeps only its records and summary (:func:`prune_cell`): the study's figures, collision
reports, checkpoints and the copies of its inputs are dropped, as the sweep's table and the
records carry what a cell found. The cells are items of an
:class:`~optdesign.optimize.executor.Executor` — the local process pool or Dask — so the
table does not depend on where they ran.
"""

from __future__ import annotations

import time
from pathlib import Path

from optdesign.config import REPO_ROOT
from optdesign.results_format import read_json
from optdesign.results_format.files import RecordError, json_text, write_atomic
from optdesign.results_format.output import claim_output
from optdesign.results_format.provenance import FILE as PROVENANCE
from optdesign.results_format.provenance import provenance
from optdesign.sweep.spec import Cell, Sweep, load_sweep


def _atomic_json(path: Path, data) -> None:
    write_atomic(path, lambda tmp: tmp.write_text(json_text(data)))


#: Files of a finished cell's results folder that are kept besides its records.
KEPT_RESULTS = ("summary.md", "summary.json", "summary.csv", PROVENANCE)


def kept_files(folder: Path, robots: list[str]) -> set[Path]:
    """The files a finished cell keeps (:func:`prune_cell`).

    Its ``row.json``; in ``results/`` the records ``<robot>.json``, the summary and the
    provenance; and the files the records name (a robot file of a ``robot.<name>.<key>``
    override, the copy of a patient file that is not shipped, e.g. a ``patient.*``
    override's), so that ``optdesign check`` still recomputes every stored optimum.
    """
    from optdesign.results_format.files import record_patient, record_robot

    results = folder / "results"
    keep = {folder / "row.json", *(results / f for f in KEPT_RESULTS)}
    for name in robots:
        path = results / f"{name}.json"
        if not path.is_file():  # a robot without a record (its study failed): nothing to keep
            continue
        rec = read_json(path)
        keep.add(path)
        if "robot_file" in rec:
            keep.add(Path(record_robot(path, rec)))
        if "patient_file" in rec:  # the copy in results/patient/
            keep.add(Path(record_patient(path, rec)))
            continue
        patient = rec.get("patient", {}).get("file")
        if patient:  # stored relative to the repository when it lies inside it
            keep.add(Path(patient) if Path(patient).is_absolute() else REPO_ROOT / patient)
    return {p.resolve() for p in keep}


def prune_cell(folder: Path, robots: list[str]) -> None:
    """Delete every file of a finished cell but :func:`kept_files`, then its empty folders."""
    keep = kept_files(folder, robots)
    for path in sorted(folder.rglob("*"), reverse=True):  # files before their folders
        if path.is_file() and path.resolve() not in keep:
            path.unlink()
        elif path.is_dir() and not any(path.iterdir()):
            path.rmdir()
#: Keys of a cell's merged ``study.toml`` that name where the cell is, not what it computes
#: (the patient file enters by its contents, :func:`~optdesign.study.config.input_files_key`).
_LOCATION_KEYS = ("name", "output", "patient")


def cell_key(sweep: Sweep, study) -> str:
    """The key of a cell whose merged study is ``study`` (loaded from the cell's files).

    A SHA-256 over the code fingerprint, the study's settings with the contents of the files
    it reads (its checkpoint key), the merged study file's other entries and the sweep's
    ``[run]`` settings; equal wherever the cell's files are written.
    """
    from optdesign.optimize.checkpoint import CheckpointStore

    raw = {k: v for k, v in study.raw.items() if k not in _LOCATION_KEYS}
    return CheckpointStore.key("sweep-cell", study, raw, sweep.figures, sweep.collisions)


def cell_keys(sweep: Sweep) -> list[str]:
    """The key of every cell (:func:`cell_key`), from its files written to a scratch folder."""
    import tempfile

    from optdesign.study.config import load_study
    from optdesign.sweep.overrides import cell_files

    with tempfile.TemporaryDirectory() as tmp:
        return [cell_key(sweep, load_study(cell_files(sweep, c, Path(tmp) / c.id)))
                for c in sweep.cells()]


def expected_solves(sweep: Sweep) -> int:
    """The NLP solves the sweep's cells are expected to need in all (each cell's study's)."""
    import tempfile

    from optdesign.study.config import expected_solves as study_solves
    from optdesign.study.config import load_study
    from optdesign.sweep.overrides import cell_files

    with tempfile.TemporaryDirectory() as tmp:
        return sum(study_solves(load_study(cell_files(sweep, c, Path(tmp) / c.id)))
                   for c in sweep.cells())


def stored_row(row_file: Path, key: str) -> dict | None:
    """The row stored in ``row_file`` when it was computed from inputs of key ``key``."""
    if not row_file.is_file():
        return None
    try:
        row = read_json(row_file)
    except RecordError:  # a torn or foreign file: the cell is computed again
        return None
    return row if isinstance(row, dict) and row.get("key") == key else None


def cell_row(cell: Cell, results: Path) -> dict:
    """The table row of a finished cell: per robot design, M, ε, κ, feasibility, collisions."""
    summary = read_json(results / "summary.json")
    rows = summary["rows"] if isinstance(summary, dict) and "rows" in summary else summary
    coll = {}
    if (results / "collisions.json").exists():
        for e in read_json(results / "collisions.json").get("robots", []):
            coll[e["robot"]] = e
    robots = {}
    for name in [r["robot"] for r in rows]:
        rec = read_json(results / f"{name}.json")
        kappa = [p["kappa"] for p in rec["points"] if p.get("kappa") is not None]
        c = coll.get(name)
        robots[name] = {
            "method": rec["method"], "design": rec["design"], "M": rec["M"],
            "epsilon": rec.get("epsilon"), "kappa_max": max(kappa) if kappa else None,
            "feasible": bool(rec["all_feasible"]),
            "collision_free": None if c is None else bool(c["collision_free"]),
            "targets_free": None if c is None else sum(bool(x["free"])
                                                       for x in c["configurations"]),
            "transitions_free": None if c is None else int(
                c["transition_counts"]["straight"] + c["transition_counts"]["planned"]),
        }
    return {"cell": cell.id, "index": cell.index, "params": cell.params, "robots": robots,
            "error": None}


class CellRunner:
    """Worker object of the sweep (built once per worker process; picklable arguments).

    Args:
        sweep_path: The sweep file.
        out_dir: The sweep's results folder.
        command: The command line, recorded in each cell's provenance.
    """

    def __init__(self, sweep_path: str, out_dir: str, command: str):
        import numba

        numba.set_num_threads(1)  # one cell per core, whatever the executor
        self.sweep = load_sweep(sweep_path)
        self.cells = self.sweep.cells()
        self.out = Path(out_dir)
        self.command = command

    def __call__(self, index: int) -> dict:
        """Run cell ``index`` (or return its stored row)."""
        from optdesign.optimize.executor import InProcessExecutor
        from optdesign.study.config import load_study
        from optdesign.study.pipeline import run_study
        from optdesign.sweep.overrides import cell_files

        cell = self.cells[index]
        folder = self.out / "cells" / cell.id
        row_file = folder / "row.json"
        t0 = time.perf_counter()
        key = None
        try:
            path = cell_files(self.sweep, cell, folder)
            study = load_study(path)
            key = cell_key(self.sweep, study)
            row = stored_row(row_file, key)
            if row is not None:
                return row
            run_study(study, folder / "results", executor=InProcessExecutor(), force=True,
                      figures=self.sweep.figures, collisions=self.sweep.collisions,
                      progress=False, command_line=f"{self.command} (cell {cell.id})",
                      log=lambda _msg: None)
            row = cell_row(cell, folder / "results")
        except Exception as exc:  # noqa: BLE001 - a failing cell is recorded, the sweep goes on
            row = {"cell": cell.id, "index": cell.index, "params": cell.params, "robots": {},
                   "error": f"{type(exc).__name__}: {exc}"}
        row["wall_s"] = time.perf_counter() - t0
        row["key"] = key
        _atomic_json(row_file, row)
        if row["error"] is None:
            prune_cell(folder, list(row["robots"]))
        return row


def run_sweep(sweep: Sweep, out: Path, executor, *, progress: bool = True,
              command: str = "optdesign sweep") -> list[dict]:
    """Run (or resume) every cell of ``sweep`` into ``out``; write the table and plots.

    ``out`` is claimed first (:func:`~optdesign.results_format.output.claim_output`): a
    non-empty folder optdesign did not write is refused, and a second sweep into the same
    folder fails while the first runs.

    Returns:
        The rows, in cell order.
    """
    out = Path(out)
    with claim_output(out, whole=False):  # its own folder resumes; another is refused
        return _run_sweep(sweep, out, executor, progress=progress, command=command)


def _run_sweep(sweep: Sweep, out: Path, executor, *, progress: bool, command: str
               ) -> list[dict]:
    """The body of :func:`run_sweep`, its output folder claimed."""
    from optdesign.sweep.table import write_table

    out.mkdir(parents=True, exist_ok=True)
    cells = sweep.cells()
    text = sweep.path.read_text()
    _atomic_json(out / PROVENANCE, provenance(text, seed=None, command=command, extra={
        "base_study": str(sweep.base), "cells": len(cells),
        "executor": type(executor).__name__, "workers": executor.workers}))
    (out / "sweep.toml").write_text(text)
    keys = cell_keys(sweep)
    rows = {}
    for c, key in zip(cells, keys, strict=True):
        row = stored_row(out / "cells" / c.id / "row.json", key)
        if row is not None:
            rows[c.index] = row
    todo = [c.index for c in cells if c.index not in rows]
    bar = _bar(progress, sweep.name, len(cells), len(rows))
    if todo:
        got = executor.map(CellRunner, (str(sweep.path), str(out), command), todo,
                           progress=(lambda _r: bar.update(1)) if bar else None)
        rows.update(dict(zip(todo, got, strict=True)))
    if bar:
        bar.close()
    ordered = [rows[c.index] for c in cells]
    write_table(sweep, ordered, out)
    return ordered


def _bar(enabled: bool, desc: str, total: int, initial: int):
    import sys

    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="cell")

