"""Sweep cells and checkpoints are keyed by every input: a change recomputes what it touches.

The cells here run a stand-in for the study pipeline (``run_study`` and ``cell_row``
replaced): its row is a function of the cell's merged study, its robot file and its patient
file, and every call is counted. So the tests see which cells a change recomputes and that
the table after a change equals the table of a fresh run, in seconds.
"""

from __future__ import annotations

import csv
import json
import shutil
from dataclasses import replace
from pathlib import Path

import numba
import pytest

from optdesign.config import REPO_ROOT
from optdesign.optimize.checkpoint import fingerprint
from optdesign.optimize.executor import InProcessExecutor
from optdesign.sweep import runner
from optdesign.sweep.spec import load_sweep

#: Cells that the stand-in pipeline computed, by name (``<sweep>-<cell id>``).
RAN: list[str] = []

SWEEP = """
name = "keys"
description = "which cells a change recomputes"
base = "{base}"

[fixed]
methods = ["nested"]
"multistart.starts" = 2

[run]
figures = false
collisions = false

[[axes]]
key = "robots"
values = [["ur5"], ["ur5b"]]

[[axes]]
key = "patient"
values = ["{pa}", "{pb}"]

[[axes]]
key = "index.axial_force"
values = [10.0, 12.0]
"""


def _fake_run_study(study, out, **_kw):
    """Stand-in for the pipeline: one number per input kind, written where cell_row reads."""
    from optdesign.patient import load_patient
    from optdesign.robots import read_chain_spec

    RAN.append(study.name)
    robot = study.robots[0]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    value = {"robot": robot, "starts": study.multistart.starts, "w0": float(study.w_u[0]),
             "gc": read_chain_spec(study.robot_file(robot)).tool.contact_offset,
             "chest": load_patient(study.patient).semi_axis_lateral}
    (out / "fake.json").write_text(json.dumps(value))


def _fake_cell_row(cell, results):
    v = json.loads((Path(results) / "fake.json").read_text())
    m = v["starts"] * 1e3 + v["w0"] + v["gc"] * 1e2 + v["chest"] * 1e4
    return {"cell": cell.id, "index": cell.index, "params": cell.params, "error": None,
            "robots": {v["robot"]: {"method": "nested", "design": {}, "M": m, "epsilon": None,
                                    "kappa_max": None, "feasible": True, "collision_free": None,
                                    "targets_free": None, "transitions_free": None}}}


@pytest.fixture
def stand_in(monkeypatch):
    """The stand-in pipeline, and the numba threads restored (the cell runner pins them)."""
    from optdesign.study import pipeline

    monkeypatch.setattr(pipeline, "run_study", _fake_run_study)
    monkeypatch.setattr(runner, "cell_row", _fake_cell_row)
    threads = numba.get_num_threads()
    RAN.clear()
    yield
    numba.set_num_threads(threads)


@pytest.fixture
def inputs(tmp_path) -> dict:
    """A base study with its own robots ``ur5``, ``ur5b`` and two patient files, and a sweep."""
    base = tmp_path / "base"
    (base / "robots").mkdir(parents=True)
    for name in ("ur5", "ur5b"):
        shutil.copy(REPO_ROOT / "robots" / "ur5.toml", base / "robots" / f"{name}.toml")
    study = (REPO_ROOT / "studies" / "filippeschi2021_paper.toml").read_text()
    (base / "study.toml").write_text(study.split("[published]")[0])
    for p in ("pa", "pb"):
        shutil.copy(REPO_ROOT / "patient" / "average.toml", tmp_path / f"{p}.toml")
    sweep = tmp_path / "sweep.toml"
    text = SWEEP.format(base=base / "study.toml", pa=tmp_path / "pa.toml",
                        pb=tmp_path / "pb.toml")
    sweep.write_text(text)
    return {"sweep": sweep, "text": text, "robot": base / "robots" / "ur5b.toml",
            "patient": tmp_path / "pb.toml", "tmp": tmp_path}


def _run(sweep_file: Path, out: Path) -> list[str]:
    """Run the sweep; the ids of the cells computed (not taken from their stored rows)."""
    RAN.clear()
    with InProcessExecutor() as ex:
        runner.run_sweep(load_sweep(sweep_file), out, ex, progress=False)
    return sorted(name.removeprefix("keys-") for name in RAN)


def _ids(sweep_file: Path, **params) -> list[str]:
    """The ids of the cells whose parameters include ``params``."""
    return sorted(c.id for c in load_sweep(sweep_file).cells()
                  if all(c.params[k] == v for k, v in params.items()))


def _table(out: Path) -> list[dict]:
    with open(out / "table.csv") as fh:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_a_change_of_each_input_recomputes_exactly_the_cells_it_touches(inputs, stand_in):
    """Rule: a sweep run again recomputes exactly the cells whose inputs changed.

    Unchanged: none. An axis value: the cells with the new value. The file of one robot:
    the cells of that robot. One patient file: the cells of that patient. A ``[fixed]``
    setting: every cell.
    """
    sweep, out = inputs["sweep"], inputs["tmp"] / "out"
    assert len(_run(sweep, out)) == 8
    assert _run(sweep, out) == []
    _edit(sweep, "values = [10.0, 12.0]", "values = [10.0, 13.0]")
    assert _run(sweep, out) == _ids(sweep, **{"index.axial_force": 13.0})
    _edit(inputs["robot"], "contact_offset = 0.04", "contact_offset = 0.05")
    assert _run(sweep, out) == _ids(sweep, robots=["ur5b"])
    _edit(inputs["patient"], "semi_axis_lateral = 0.26 ", "semi_axis_lateral = 0.27 ")
    assert _run(sweep, out) == _ids(sweep, patient=str(inputs["patient"]))
    _edit(sweep, '"multistart.starts" = 2', '"multistart.starts" = 3')
    assert len(_run(sweep, out)) == 8


def test_a_sweep_run_again_after_a_fixed_change_equals_a_fresh_run(inputs, stand_in):
    """Rule: after a ``[fixed]`` change the re-run table is the fresh run's, not the old one."""
    sweep, tmp = inputs["sweep"], inputs["tmp"]
    _run(sweep, tmp / "again")
    before = _table(tmp / "again")
    _edit(sweep, '"multistart.starts" = 2', '"multistart.starts" = 3')
    _run(sweep, tmp / "again")
    _run(sweep, tmp / "fresh")
    assert _table(tmp / "again") == _table(tmp / "fresh") != before
    prov = json.loads((tmp / "again" / "provenance.json").read_text())
    assert '"multistart.starts" = 3' in prov["config"]


def test_a_patient_axis_reaches_the_cells_study(inputs):
    """Rule: a sweep axis over the study's ``patient`` gives each cell that patient file."""
    from optdesign.study.config import load_study
    from optdesign.sweep.overrides import cell_files

    sweep = load_sweep(inputs["sweep"])
    for cell in sweep.cells()[:2]:
        study = load_study(cell_files(sweep, cell, inputs["tmp"] / "cells" / cell.id))
        assert Path(study.patient).resolve() == Path(cell.params["patient"]).resolve()


def test_the_checkpoint_key_holds_the_contents_of_the_robot_and_patient_files(tmp_path):
    """Rule: a study's checkpoint key changes with its patient's or robot's file contents.

    The same path holding other values gives another key; the same contents elsewhere
    the same key.
    """
    from optdesign.study.config import load_study

    (tmp_path / "robots").mkdir()
    shutil.copy(REPO_ROOT / "robots" / "ur5.toml", tmp_path / "robots" / "ur5.toml")
    shutil.copy(REPO_ROOT / "patient" / "average.toml", tmp_path / "p.toml")
    text = (REPO_ROOT / "studies" / "filippeschi2021_paper.toml").read_text()
    text = text.split("[published]")[0]
    text = text.replace('robots = ["ur5", "ur5p1", "panda"]', 'robots = ["ur5"]')
    text = text.replace('patient = "average"', f'patient = "{tmp_path / "p.toml"}"')
    assert f'patient = "{tmp_path / "p.toml"}"' in text
    (tmp_path / "study.toml").write_text(text)
    first = fingerprint(load_study(tmp_path / "study.toml"))
    _edit(tmp_path / "p.toml", "semi_axis_lateral = 0.26 ", "semi_axis_lateral = 0.27 ")
    patient_changed = fingerprint(load_study(tmp_path / "study.toml"))
    _edit(tmp_path / "robots" / "ur5.toml", "contact_offset = 0.04", "contact_offset = 0.05")
    robot_changed = fingerprint(load_study(tmp_path / "study.toml"))
    assert len({first, patient_changed, robot_changed}) == 3
    s = load_study(tmp_path / "study.toml")
    shutil.copy(tmp_path / "p.toml", tmp_path / "q.toml")
    assert fingerprint(replace(s, patient=str(tmp_path / "q.toml"))) == robot_changed


def test_a_cell_runs_only_its_robots_tables_of_the_base(tmp_path):
    """Rule: a cell of fewer robots than its base keeps only their ``[robot.<name>]`` tables.

    The default study changes the UR5's, the UR5+1's and the Panda's tool; a sweep on it that
    runs the UR5 alone gives each cell a study that loads, with the UR5's change and no table
    for the robots it does not run.
    """
    from optdesign.study.config import load_study
    from optdesign.study.problem import design_problem
    from optdesign.sweep.overrides import cell_files

    sweep_file = tmp_path / "sweep.toml"
    sweep_file.write_text('name = "one_robot"\nbase = "filippeschi2021"\n'
                          '[fixed]\nrobots = ["ur5"]\nmethods = ["nested"]\n'
                          '[[axes]]\nkey = "index.kappa_max.ur5"\nvalues = [40.0, 60.0]\n')
    sweep = load_sweep(sweep_file)
    for cell in sweep.cells():
        study = load_study(cell_files(sweep, cell, tmp_path / "cells" / cell.id))
        assert list(study.robots) == ["ur5"]
        assert design_problem(study, "ur5").spec.tool.contact_offset == 0.08
