"""Sweeps: sweep files, resume after SIGKILL, Dask = local pool, bad input."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from optdesign.config import REPO_ROOT
from optdesign.errors import ConfigError
from optdesign.sweep.spec import load_sweep

TINY = """
name = "tiny"
description = "test sweep"
base = "filippeschi2021_paper"

[fixed]
robots = ["ur5"]
methods = ["nested"]
"multistart.starts" = 2
"multistart.max_local_evaluations" = 15

[run]
figures = false
collisions = false

[[axes]]
key = "index.kappa_max.ur5"
values = {values}
"""


def _write(tmp_path, text, name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _table(folder: Path) -> list[dict]:
    """table.csv without its wall-clock column."""
    with open(folder / "table.csv") as fh:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]


def test_cells_are_the_product_of_the_axes_with_zips_and_ranges(tmp_path):
    """Cells are the product of the axes with zips and ranges.

    Rule: axes multiply (the last varies fastest), a zip varies its keys together, a range
    gives num evenly spaced values with both ends; fixed overrides go to every cell.
    """
    text = TINY.replace("values = {values}", "range = {start = 40.0, stop = 60.0, num = 3}")
    text += """
[[axes]]
zip = [{key = "index.axial_force", values = [10.0, 14.0]},
       {key = "index.lateral_force", values = [4.0, 6.0]}]
"""
    sweep = load_sweep(_write(tmp_path, text))
    cells = sweep.cells()
    assert len(cells) == 6
    assert [c.params["index.kappa_max.ur5"] for c in cells] == [40, 40, 50, 50, 60, 60]
    assert [(c.params["index.axial_force"], c.params["index.lateral_force"])
            for c in cells[:2]] == [(10.0, 4.0), (14.0, 6.0)]
    assert all(c.overrides["multistart.starts"] == 2 for c in cells)
    assert len({c.id for c in cells}) == 6


@pytest.mark.parametrize("change, key", [
    (("index.kappa_max.ur5", "index.kapa_max.ur5"), "kapa_max"),
    (("values = {values}", "values = []"), "values"),
    (("values = {values}", "range = {start = 1.0, stop = 2.0, num = 0}"), "num"),
    (('"multistart.starts" = 2', '"multistart.starts" = -3'), "starts"),
    (('base = "filippeschi2021_paper"', 'base = "no_such_study"'), "<name>"),
])
def test_bad_sweep_files_name_the_key(tmp_path, change, key):
    """Bad sweep files name the key.

    Rule (bad input): an override of an unknown key, an empty list or range, a
    bad value or base: ConfigError naming the file and the key, before any cell runs.
    """
    text = TINY.replace(*change).replace("{values}", "[40.0, 60.0]")
    with pytest.raises(ConfigError) as exc:
        load_sweep(_write(tmp_path, text))
    assert key in str(exc.value)


def test_unequal_zip_is_refused(tmp_path):
    """Unequal zip is refused.

    Rule: the keys of a zip need lists of equal length.
    """
    text = TINY.replace('key = "index.kappa_max.ur5"\nvalues = {values}',
                        'zip = [{key = "index.axial_force", values = [10.0, 14.0]}, '
                        '{key = "index.lateral_force", values = [4.0]}]')
    with pytest.raises(ConfigError, match="equal length"):
        load_sweep(_write(tmp_path, text))


def _run(args, **kw):
    return subprocess.run([sys.executable, "-m", "optdesign", *args], capture_output=True,
                          text=True, cwd=REPO_ROOT, **kw)


def test_sweep_killed_midway_resumes_to_the_same_table(tmp_path):
    """Sweep killed midway resumes to the same table.

    Rule (resume): a sweep SIGKILLed after its first cell finished, started again,
    gives the same table as an uninterrupted run and keeps the finished cell (not re-run).
    """
    sweep = _write(tmp_path, TINY.replace("{values}", "[40.0, 50.0, 60.0]"))
    full = _run(["sweep", str(sweep), "--out", str(tmp_path / "full"), "--no-progress"])
    assert full.returncode == 0, full.stderr
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "optdesign", "sweep", str(sweep), "--out",
                             str(out), "--no-progress"], cwd=REPO_ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and not list(out.glob("cells/*/row.json")):
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = list(out.glob("cells/*/row.json"))
    assert finished and not (out / "table.csv").exists()
    stamps = {p: p.stat().st_mtime_ns for p in finished}
    again = _run(["sweep", str(sweep), "--out", str(out), "--no-progress"])
    assert again.returncode == 0, again.stderr
    assert _table(out) == _table(tmp_path / "full")
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())  # not re-run


def test_dask_local_cluster_gives_the_same_table_as_the_local_pool(tmp_path):
    """Dask LocalCluster gives the same table as the local pool.

    Rule (execution): the table does not depend on the executor or the workers.
    """
    sweep = _write(tmp_path, TINY.replace("{values}", "[40.0, 60.0]"))
    local = _run(["sweep", str(sweep), "--out", str(tmp_path / "local"), "--workers", "2",
                  "--no-progress"])
    assert local.returncode == 0, local.stderr
    dask = _run(["sweep", str(sweep), "--out", str(tmp_path / "dask"), "--workers", "2",
                 "--scheduler", "local", "--no-progress"])
    assert dask.returncode == 0, dask.stderr
    assert _table(tmp_path / "dask") == _table(tmp_path / "local")
    assert (tmp_path / "dask" / "provenance.json").exists()


def test_a_failing_cell_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    """A failing cell is recorded and the sweep goes on.

    Rule (bad input): a cell whose study fails is recorded with its error; the
    other cells still run and the table has both.
    """
    from optdesign.optimize.executor import InProcessExecutor
    from optdesign.sweep import runner

    sweep = load_sweep(_write(tmp_path, TINY.replace("{values}", "[40.0, 60.0]")))
    real = runner.cell_row

    def flaky(cell, results):
        if cell.index == 0:
            raise RuntimeError("boom in cell 0")
        return real(cell, results)

    import numba

    monkeypatch.setattr(runner, "cell_row", flaky)
    threads = numba.get_num_threads()
    try:
        with InProcessExecutor() as ex:
            rows = runner.run_sweep(sweep, tmp_path / "out", ex, progress=False)
    finally:
        numba.set_num_threads(threads)  # the cell runner pins this process to one thread
    assert "boom in cell 0" in rows[0]["error"] and rows[1]["error"] is None
    table = (tmp_path / "out" / "table.md").read_text()
    assert "boom in cell 0" in table and "ur5" in table


def test_a_study_on_dask_equals_the_study_on_the_local_pool(tmp_path):
    """A study on Dask equals the study on the local pool.

    Rule (one executor interface): the multistart starts of `optdesign run` on a
    Dask LocalCluster give the same records as on the local process pool.
    """
    import json

    text = (REPO_ROOT / "studies" / "filippeschi2021_paper.toml").read_text()
    text = text.replace('methods = ["nested", "lifted", "hopping"]', 'methods = ["nested"]')
    study = _write(tmp_path, text, "study.toml")
    outs = []
    for extra, name in (([], "local"), (["--scheduler", "local"], "dask")):
        out = tmp_path / name
        r = _run(["run", str(study), "--robots", "ur5", "--starts", "4", "--workers", "2",
                  "--out", str(out), "--no-figures", "--no-collisions", "--no-progress",
                  *extra])
        assert r.returncode == 0, r.stderr
        outs.append(json.loads((out / "ur5.json").read_text()))
    assert outs[0]["M"] == outs[1]["M"] and outs[0]["design"] == outs[1]["design"]


ROBOT_KEY = TINY.replace('key = "index.kappa_max.ur5"', 'key = "robot.ur5.tool.contact_offset"')


def test_a_robot_key_override_reaches_the_cells_robot_and_leaves_the_repository_file(tmp_path):
    """A robot-key override reaches the cell's robot and leaves the repository's file.

    Rule: ``robot.<name>.<key>`` writes the overridden robot file into the cell's
    ``robots/<name>.toml``; the cell's study resolves the robot there first, keeps its name
    ``<name>``, and its design problem has the new value (‖GC‖); ``robots/ur5.toml`` of the
    repository is not touched.
    """
    from optdesign.robots import read_chain_spec
    from optdesign.study.config import load_study
    from optdesign.study.problem import design_problem
    from optdesign.sweep.overrides import cell_files

    repo_file = REPO_ROOT / "robots" / "ur5.toml"
    before = repo_file.read_bytes()
    sweep = load_sweep(_write(tmp_path, ROBOT_KEY.replace("{values}", "[0.02, 0.06]")))
    for cell, gc in zip(sweep.cells(), (0.02, 0.06), strict=True):
        study = load_study(cell_files(sweep, cell, tmp_path / cell.id))
        assert study.robots == ("ur5",)
        assert study.robot_files["ur5"] == tmp_path / cell.id / "robots" / "ur5.toml"
        assert set(study.local_robots()) == {"ur5"}
        assert design_problem(study, "ur5").spec.tool.contact_offset == gc
        assert design_problem(study, "ur5").spec.name == "ur5"
    assert repo_file.read_bytes() == before
    assert read_chain_spec("ur5").tool.contact_offset == 0.04
    plain = load_study("filippeschi2021_paper")  # no robots/ beside it: the repository's files
    assert plain.local_robots() == {} and plain.robot_files["ur5"] == repo_file


@pytest.mark.parametrize("change, key", [
    (("robot.ur5.tool.contact_offset", "robot.ur5.tool.contact_ofset"),
     "robot.ur5.tool.contact_ofset"),
    (("robot.ur5.tool.contact_offset", "robot.ur6.tool.contact_offset"),
     "robot.ur6.tool.contact_offset"),
    (("robot.ur5.tool.contact_offset", "robot.ur5"), "robot.ur5"),
    (("robot.ur5.tool.contact_offset", "robot.panda.tool.contact_offset"), "robot.panda"),
    (("[0.02, 0.06]", '[0.02, "far"]'), "robot.ur5.tool.contact_offset"),
    (("[0.02, 0.06]", "[0.02, -0.01]"), "robot.ur5.tool.contact_offset"),
    (("[0.02, 0.06]", "[0.02, [0.1, 0.2]]"), "robot.ur5.tool.contact_offset"),
])
def test_bad_robot_overrides_name_the_sweep_file_and_key(tmp_path, change, key):
    """Bad robot overrides name the sweep file and the key.

    Rule: a ``robot.<name>.<key>`` naming no entry of the robot file, an unknown robot, a
    robot the cell's study does not run, or a value the robot loader refuses (not a number,
    a negative ‖GC‖): ConfigError naming the sweep file and the key, before any cell runs.
    """
    text = ROBOT_KEY.replace("{values}", "[0.02, 0.06]").replace(*change)
    sweep_file = _write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_sweep(sweep_file)
    assert exc.value.path == str(sweep_file)
    assert key in exc.value.key


def test_a_robot_override_cell_records_load_the_cells_robot(tmp_path):
    """A robot-override cell's records load the cell's robot.

    Rule: the cell's results hold the overridden robot file (``robots/ur5.toml``), the
    record keeps the name ``ur5`` and names that file in ``robot_file``, the provenance
    holds its text, and the readers of the record (``collide``, ``check``) load it: the
    stored optimum re-checks with the cell's ‖GC‖, not the repository's. The finished cell
    keeps only its row, records, summary and provenance and the robot file its record names.
    """
    import json

    import numba

    from optdesign.optimize.executor import InProcessExecutor
    from optdesign.results_format import read_design_record
    from optdesign.robots import load_robot
    from optdesign.study.check import check_record
    from optdesign.sweep import runner

    sweep = load_sweep(_write(tmp_path, ROBOT_KEY.replace("{values}", "[0.07]")))
    threads = numba.get_num_threads()
    try:
        with InProcessExecutor() as ex:
            rows = runner.run_sweep(sweep, tmp_path / "out", ex, progress=False)
    finally:
        numba.set_num_threads(threads)  # the cell runner pins this process to one thread
    assert rows[0]["error"] is None and set(rows[0]["robots"]) == {"ur5"}
    results = tmp_path / "out" / "cells" / rows[0]["cell"] / "results"
    rec = json.loads((results / "ur5.json").read_text())
    assert rec["robot"] == "ur5" and rec["robot_file"] == "robots/ur5.toml"
    prov = json.loads((results / "provenance.json").read_text())
    assert "contact_offset = 0.07" in prov["robot_files"]["ur5"]["config"]
    chain = read_design_record(results / "ur5.json").chain
    assert load_robot(chain).spec.tool.contact_offset == 0.07
    assert check_record(results / "ur5.json").ok
    # a finished cell keeps its row, records, summary and provenance, and the robot file its
    # record names; the study's figures, reports and the copies of its inputs are gone
    kept = sorted(p.relative_to(results.parent).as_posix()
                  for p in results.parent.rglob("*") if p.is_file())
    assert kept == ["results/provenance.json", "results/robots/ur5.toml", "results/summary.csv",
                    "results/summary.json", "results/summary.md", "results/ur5.json",
                    "row.json"]
    rec.pop("robot_file")  # the repository's ‖GC‖ = 0.04 does not reach the stored poses
    (results / "ur5.json").write_text(json.dumps(rec))
    assert not check_record(results / "ur5.json").ok


def test_a_copied_robot_file_still_names_its_urdf(tmp_path):
    """A copied robot file still names its URDF.

    Rule: a cell's copy of a robot file whose ``[urdf] file`` is relative to the robot file
    gets that path rewritten relative to the copy, so the copy reads the same URDF; the
    override reaches the copy and the base robot file is not touched. A robot the base
    study reads from its own ``robots/`` folder, not overridden, is copied unchanged (the
    cell does not fall back to the repository's file of that name).
    """
    import shutil

    from optdesign.reference_models import urdf_path
    from optdesign.robots import read_chain_spec
    from optdesign.study.config import load_study
    from optdesign.sweep.overrides import cell_files

    base_dir = tmp_path / "base"
    (base_dir / "robots" / "urdf").mkdir(parents=True)
    shutil.copy(urdf_path("ur_description/urdf/ur10_robot.urdf"),
                base_dir / "robots" / "urdf" / "ur10_robot.urdf")
    robot = (REPO_ROOT / "robots" / "ur10.toml").read_text().replace(
        'file = "example-robot-data:ur_description/urdf/ur10_robot.urdf"',
        'file = "urdf/ur10_robot.urdf"')
    (base_dir / "robots" / "ur10.toml").write_text(robot)
    shutil.copy(REPO_ROOT / "robots" / "ur5.toml", base_dir / "robots" / "ur5b.toml")
    study = (REPO_ROOT / "studies" / "filippeschi2021_paper.toml").read_text().replace(
        'robots = ["ur5", "ur5p1", "panda"]', 'robots = ["ur10"]')
    (base_dir / "study.toml").write_text(study.split("[published]")[0])
    text = ROBOT_KEY.replace('base = "filippeschi2021_paper"',
                             f'base = "{base_dir / "study.toml"}"')
    text = text.replace('robots = ["ur5"]', 'robots = ["ur10", "ur5b"]')
    text = text.replace("ur5.tool", "ur10.tool")
    sweep = load_sweep(_write(tmp_path, text.replace("{values}", "[0.05]")))
    cell = sweep.cells()[0]
    study = load_study(cell_files(sweep, cell, tmp_path / "cell"))
    spec = read_chain_spec(study.robot_file("ur10"))
    assert study.robot_file("ur10") == tmp_path / "cell" / "robots" / "ur10.toml"
    assert spec.tool.contact_offset == 0.05
    assert spec.urdf.path.resolve() == (base_dir / "robots" / "urdf" / "ur10_robot.urdf").resolve()
    assert (base_dir / "robots" / "ur10.toml").read_text() == robot
    assert study.robot_file("ur5b") == tmp_path / "cell" / "robots" / "ur5b.toml"
    assert read_chain_spec(study.robot_file("ur5b")).tool == read_chain_spec("ur5").tool


def test_table_lists_each_cells_robots_in_the_studys_order_however_the_row_was_stored(tmp_path):
    """Rule: a row read back from row.json (robots in key order) gives the same table lines.

    The base study lists its robots ur5, ur5p1, panda; a row whose robots dict is in key
    order (panda first, as ``row.json`` stores it) is tabulated in the study's order.
    """
    from optdesign.sweep.table import robot_order, table_lines

    sweep = load_sweep(_write(tmp_path, TINY.replace('robots = ["ur5"]\n', "")
                              .replace("{values}", "[40.0]")))
    assert robot_order(sweep) == ["ur5", "ur5p1", "panda"]
    rec = {"method": "nested", "design": {}, "M": 1.0, "epsilon": 1.0, "kappa_max": 1.0,
           "feasible": True, "collision_free": None, "targets_free": None,
           "transitions_free": None}
    cell = sweep.cells()[0]
    row = {"cell": cell.id, "index": 0, "params": cell.params, "error": None,
           "robots": {n: rec for n in sorted(["ur5", "ur5p1", "panda"])}}
    _, lines = table_lines(sweep, [row])
    assert [line["robot"] for line in lines] == ["ur5", "ur5p1", "panda"]
