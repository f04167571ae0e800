"""The results-folder format (optdesign.results_format): bytes, file lists, errors."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import FIXTURE_RESULTS

from optdesign.cli import main
from optdesign.results_format import (
    NON_RECORD_STEMS,
    RecordError,
    find_records,
    read_design_record,
    read_study_record,
    record_candidates,
    write_json,
)
from optdesign.study.check import check_results

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = [FIXTURE_RESULTS / "filippeschi2021_paper", FIXTURE_RESULTS / "filippeschi2021"]


def test_writer_layout_is_sorted_keys_indent_one_shortest_floats(tmp_path):
    """Rule: keys sorted, one-space indent, repr floats, NumPy values as plain JSON, final newline.

    This is the layout the committed results were written in; a change here would change
    the bytes of every summary.json.
    """
    out = tmp_path / "x.json"
    write_json(out, {"b": np.float64(0.1), "a": [np.int64(2), None, np.array([0.5, 1e-17])],
                     "c": Path("patient/average.toml")})
    assert out.read_text() == ('{\n "a": [\n  2,\n  null,\n  [\n   0.5,\n   1e-17\n  ]\n ],\n'
                               ' "b": 0.1,\n "c": "patient/average.toml"\n}\n')


def _results_folder(tmp_path: Path) -> Path:
    """A folder with the committed UR5+1 record and one file of every non-record stem."""
    src = FOLDERS[0]
    shutil.copy(src / "ur5p1.json", tmp_path / "ur5p1.json")
    for stem in NON_RECORD_STEMS:
        (tmp_path / f"{stem}.json").write_text(json.dumps({"rows": [], "robots": []}))
    return tmp_path


def test_check_and_collide_skip_the_same_non_record_files(tmp_path):
    """Rule: check and collide read the same files: every *.json except NON_RECORD_STEMS.

    Neither command sees the non-record files; a further JSON file that is not a record is
    a candidate for both: collide names it as skipped, check refuses it naming the file.
    """
    folder = _results_folder(tmp_path)
    assert record_candidates(folder) == [folder / "ur5p1.json"]
    assert find_records(folder) == ([folder / "ur5p1.json"], [])
    (rep,) = check_results(folder)
    assert rep.robot == "ur5p1" and rep.ok, rep.problems
    (folder / "notes.json").write_text(json.dumps({"comment": "not a record"}))
    assert find_records(folder) == ([folder / "ur5p1.json"], [folder / "notes.json"])
    with pytest.raises(RecordError, match=r"notes\.json: key 'robot': missing"):
        check_results(folder)


@pytest.mark.parametrize("key, change", [
    ("kappa_max", lambda r: r.pop("kappa_max")),
    ("patient.p_s", lambda r: r["patient"].update(p_s=[0.5, 0.2])),
    ("points[3].mu", lambda r: r["points"][3].update(mu="small")),
    ("grid48[0].feasible", lambda r: r["grid48"][0].pop("feasible")),
    ("design.beta", lambda r: r["design"].update(beta=None)),
])
def test_a_malformed_record_is_an_error_naming_the_file_and_the_key(tmp_path, key, change):
    """Rule: a missing or ill-typed key of a record raises RecordError naming file and key.

    The same error reaches the user of ``optdesign check``: one line, exit status 2.
    """
    rec = json.loads((FOLDERS[0] / "ur5.json").read_text())
    change(rec)
    path = tmp_path / "ur5.json"
    path.write_text(json.dumps(rec))
    with pytest.raises(RecordError) as exc:
        read_study_record(path)
    assert exc.value.path == path and exc.value.key == key
    assert str(path) in str(exc.value) and f"key '{key}'" in str(exc.value)
    with pytest.raises(RecordError, match=f"key '{key}'".replace("[", r"\[")):
        check_results(tmp_path)


def test_cli_check_reports_a_malformed_record_in_one_line(tmp_path, capsys):
    """Rule: ``optdesign check`` on a malformed record prints one line with file and key, exit 2."""
    rec = json.loads((FOLDERS[0] / "ur5.json").read_text())
    del rec["penalty"]
    (tmp_path / "ur5.json").write_text(json.dumps(rec))
    assert main(["check", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ur5.json" in err[0] and "key 'penalty'" in err[0]


def test_design_record_reader_names_the_file_and_the_key(tmp_path):
    """Rule: collide's reader names file and key for a bad q, and reads the committed records."""
    for path in record_candidates(FOLDERS[0]):
        rec = read_design_record(path)
        assert rec.q.shape[0] == len(rec.names) == 21 and rec.p_s.shape == (3,)
    rec = json.loads((FOLDERS[0] / "ur5.json").read_text())
    rec["points"][2]["q"] = [0.0, "x"]
    path = tmp_path / "ur5.json"
    path.write_text(json.dumps(rec))
    with pytest.raises(RecordError, match=r"ur5\.json: key 'points\[2\]\.q'"):
        read_design_record(path, 6)


def test_compare_finds_a_changed_number_and_ignores_wall_clock_fields(tmp_path):
    """Rule: `optdesign compare` exits 1 on a changed result, 0 when only wall clocks differ."""
    src = FIXTURE_RESULTS / "filippeschi2021_paper"
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        d.mkdir()
        for f in src.glob("*.json"):
            shutil.copy(f, d / f.name)
    rec = json.loads((b / "ur5.json").read_text())
    rec["nested"]["wall_time"] = 1.0 + (rec["nested"]["wall_time"] or 0.0)
    (b / "ur5.json").write_text(json.dumps(rec))
    assert main(["compare", str(a), str(b)]) == 0
    rec["M"] = rec["M"] * (1 + 1e-15)
    (b / "ur5.json").write_text(json.dumps(rec))
    assert main(["compare", str(a), str(b)]) == 1


def test_check_detects_a_tampered_record(tmp_path):
    """Rule: a changed μ̃ or M in a record makes the check fail (it can fail)."""
    rec = json.loads((FOLDERS[0] / "ur5p1.json").read_text())
    rec["M"] *= 1.001
    (tmp_path / "ur5p1.json").write_text(json.dumps(rec))
    (rep,) = check_results(tmp_path)
    assert not rep.ok and any("M recomputed" in p for p in rep.problems)
