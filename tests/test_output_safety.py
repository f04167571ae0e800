"""Output folders: nothing the tool did not write is deleted or overwritten.

One writer per folder, names stay in their folder, and bad input is one line with exit
status 2 (never a traceback). No optimisation runs here: every refusal happens before the
work starts, and the writing run of the lock tests has its body replaced by one that
writes a small results folder.
"""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import FIXTURE_RESULTS

from optdesign.cli import main
from optdesign.config import REPO_ROOT, load_toml
from optdesign.errors import ConfigError, OutputError
from optdesign.optimize.checkpoint import CheckpointStore
from optdesign.optimize.executor import InProcessExecutor
from optdesign.reference_models import urdf_path
from optdesign.results_format import record_path
from optdesign.results_format.output import (
    check_output,
    claim_output,
    is_own,
    lock_path,
    output_lock,
)
from optdesign.robots import read_chain_spec
from optdesign.study import pipeline
from optdesign.study.config import load_study

sys.path.insert(0, str(Path(__file__).parent))
from test_study import DEFAULT, tiny_study  # noqa: E402
from test_urdf_robot import UR10_URDF, _robot_file  # noqa: E402

RESULTS = FIXTURE_RESULTS / "filippeschi2021"


def _user_folder(path: Path) -> dict:
    """A folder of a user's own files (no provenance.json); returns its files' bytes."""
    path.mkdir(parents=True)
    (path / "notes.txt").write_text("my notes\n")
    (path / "sub").mkdir()
    (path / "sub" / "data.csv").write_text("1,2\n")
    return _contents(path)


def _contents(path: Path) -> dict:
    return {str(p.relative_to(path)): p.read_bytes() for p in path.rglob("*") if p.is_file()}


def _one_line_exit_2(capsys, argv) -> str:
    """Run ``optdesign argv`` in this process; assert exit 2 and one line on stderr."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # the parser's own errors leave through SystemExit
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


# --- goal: never delete or overwrite what the tool did not write ---------------------------
def test_a_users_folder_survives_run_force(tmp_path, capsys):
    """Rule: `run --force` into a non-empty folder without provenance exits 2, files intact.

    Its ``.partial`` neighbour is not made and no lock file is left.
    """
    notes = tmp_path / "notes"
    before = _user_folder(notes)
    err = _one_line_exit_2(capsys, ["run", tiny_study(tmp_path), "--out", notes, "--force",
                                    "--workers", "1", "--no-progress"])
    assert "did not write" in err
    assert _contents(notes) == before
    assert not (tmp_path / "notes.partial").exists() and not lock_path(notes).exists()


def test_a_users_partial_folder_is_not_emptied(tmp_path, capsys):
    """Rule: a user's folder named like the scratch folder ``<out>.partial`` is kept too."""
    partial = tmp_path / "res.partial"
    before = _user_folder(partial)
    _one_line_exit_2(capsys, ["run", tiny_study(tmp_path), "--out", tmp_path / "res",
                              "--workers", "1", "--no-progress"])
    assert _contents(partial) == before and not (tmp_path / "res").exists()


def test_a_users_folder_survives_export_force(tmp_path, capsys):
    """Rule: `export --force` into a user's non-empty folder exits 2 and writes nothing."""
    notes = tmp_path / "notes"
    before = _user_folder(notes)
    _one_line_exit_2(capsys, ["export", RESULTS, "--robot", "ur5", "--out", notes, "--force"])
    assert _contents(notes) == before


@pytest.mark.parametrize("argv", [
    ["collide", RESULTS, "--out", "{out}", "--force", "--no-plot"],
    ["simulate", "line_redundant", "--out", "{out}", "--force", "--no-progress"],
    ["sweep", "smoke", "--out", "{out}", "--no-progress"],
    ["bench", "study", "--keep", "{out}", "--force"],
], ids=["collide", "simulate", "sweep", "bench-keep"])
def test_every_writing_command_refuses_a_users_folder(tmp_path, capsys, argv):
    """Rule: collide, simulate, sweep and `bench study --keep` refuse a user's folder, exit 2.

    Refused before any work starts; the folder's files are intact.
    """
    notes = tmp_path / "notes"
    before = _user_folder(notes)
    err = _one_line_exit_2(capsys, [str(notes) if a == "{out}" else a for a in argv])
    assert "did not write" in err and _contents(notes) == before


def test_export_replaces_its_own_files_only_with_force(tmp_path, capsys):
    """Rule: a second export into the same folder exits 2 unless --force; then it replaces.

    The export folder holds ``provenance.json`` (it is the tool's own).
    """
    out = tmp_path / "exp"
    argv = ["export", RESULTS, "--robot", "ur5", "--format", "urdf", "--out", out]
    assert main([str(a) for a in argv]) == 0
    assert is_own(out) and "export" in json.loads((out / "provenance.json").read_text())
    capsys.readouterr()
    first = _contents(out)
    err = _one_line_exit_2(capsys, argv)
    assert "--force" in err and _contents(out) == first
    assert main([str(a) for a in argv] + ["--force"]) == 0
    assert (out / "ur5.urdf").read_bytes() == first["ur5.urdf"]


@pytest.mark.parametrize("where", ["..", ".", "ancestor"])
def test_the_current_folder_and_its_ancestors_are_refused(tmp_path, monkeypatch, capsys,
                                                          where):
    """Rule: `run --out ..` (or `.`, or any ancestor of the cwd) with --force exits 2.

    Nothing in the parent folder is touched.
    """
    cwd = tmp_path / "a" / "b"
    cwd.mkdir(parents=True)
    (tmp_path / "a" / "keep.txt").write_text("x")
    study = tiny_study(tmp_path)
    monkeypatch.chdir(cwd)
    out = {"..": "..", ".": ".", "ancestor": str(tmp_path)}[where]
    before = _contents(tmp_path)
    err = _one_line_exit_2(capsys, ["run", study, "--out", out, "--force", "--workers", "1",
                                    "--no-progress"])
    assert "current folder or one of its ancestors" in err
    assert _contents(tmp_path) == before and sorted(p.name for p in tmp_path.iterdir()) == [
        "a", "tiny.toml"]


def test_home_and_repository_folders_are_refused(tmp_path):
    """Rule: the home, repository and package folders are never an output folder."""
    for folder in (Path.home(), REPO_ROOT, REPO_ROOT / "optdesign", Path("/")):
        with pytest.raises(OutputError, match="never an output folder"):
            check_output(folder, force=True)


def test_an_existing_file_as_out_is_one_line(tmp_path, capsys):
    """Rule: `--out` naming an existing file exits 2 with one line; the file is kept."""
    f = tmp_path / "file.txt"
    f.write_text("mine")
    err = _one_line_exit_2(capsys, ["run", tiny_study(tmp_path), "--out", f, "--workers", "1",
                                    "--no-progress"])
    assert "an existing file" in err and f.read_text() == "mine"


def test_a_results_folder_is_replaced_with_force_and_kept_without(tmp_path):
    """Rule: a folder holding provenance.json is kept without force, replaced with it.

    Results folders without one are recognised by the files their command always writes:
    a study's results (the UR10 example's, kept without one) and a control scenario's.
    """
    own = tmp_path / "own"
    own.mkdir()
    (own / "provenance.json").write_text("{}")
    with pytest.raises(OutputError, match="pass --force"):
        check_output(own)
    assert check_output(own, force=True) == own
    scenario = tmp_path / "scenario"
    scenario.mkdir()
    for name in ("metrics.json", "report.md", "trajectory.npz"):
        (scenario / name).write_text("")
    for legacy in (FIXTURE_RESULTS / "ur10_example", scenario):
        assert is_own(legacy), legacy
    assert not is_own(REPO_ROOT / "studies") and not is_own(FIXTURE_RESULTS)


# --- goal: one writer per output folder ----------------------------------------------------
def _quick_body(study, out, tmp, **kw):
    """A stand-in for the study body: a small results folder, then the rename at the end."""
    from optdesign.results_format.output import replace_folder

    pipeline._clear_partial(tmp, keep_checkpoints=True)
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "provenance.json").write_text(json.dumps({"seed": study.seed}) + "\n")
    shutil.copy(record_path(RESULTS, "ur5"), tmp / "ur5.json")
    kw.get("during", lambda: None)()
    return replace_folder(tmp, out)


def test_a_second_run_into_the_same_folder_is_refused_while_the_first_writes(
        tmp_path, monkeypatch):
    """Rule: while a run holds its folder's lock, a second run into it exits 2 at once.

    The second is another process, with --force; its one line names the first's PID. The
    first's results are whole and the second wrote nothing.
    """
    import os

    study_file = tiny_study(tmp_path)
    out = tmp_path / "out"
    seen = {}

    def during():
        assert lock_path(out).read_text().strip() == str(os.getpid())
        seen["second"] = subprocess.run(
            [sys.executable, "-m", "optdesign", "run", str(study_file), "--out", str(out),
             "--force", "--workers", "1", "--no-progress"],
            capture_output=True, text=True, cwd=REPO_ROOT, timeout=300)
        seen["partial"] = _contents(tmp_path / "out.partial")

    monkeypatch.setattr(pipeline, "_write_study",
                        lambda study, out, tmp, **kw: _quick_body(study, out, tmp,
                                                                  during=during))
    pipeline.run_study(load_study(study_file), out, executor=InProcessExecutor(),
                       log=lambda _m: None)
    second = seen["second"]
    assert second.returncode == 2, second.stderr
    assert len(second.stderr.strip().splitlines()) == 1
    assert f"being written by another optdesign process (PID {os.getpid()}" in second.stderr
    assert set(seen["partial"]) == {"provenance.json", "ur5.json"}  # untouched by the second
    assert sorted(p.name for p in out.iterdir()) == ["provenance.json", "ur5.json"]
    assert (out / "ur5.json").read_bytes() == record_path(RESULTS, "ur5").read_bytes()
    assert not (tmp_path / "out.partial").exists() and not lock_path(out).exists()


def test_the_lock_is_exclusive_within_one_process_too(tmp_path):
    """Rule: a second claim of a held folder fails at once, also from the same process."""
    with output_lock(tmp_path / "x"):
        with pytest.raises(OutputError, match="being written"):
            with claim_output(tmp_path / "x"):
                pass
    with claim_output(tmp_path / "x"):  # released: claimed again
        pass


def test_a_stale_lock_of_a_dead_process_is_taken_over(tmp_path, monkeypatch):
    """Rule: a lock file left by a process that ended does not block the next run.

    The run takes it over, says so, and removes the lock file when it ends.
    """
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "out"
    lock_path(out).write_text(f"{dead.pid}\n")
    monkeypatch.setattr(pipeline, "_write_study", _quick_body)
    logs: list = []
    pipeline.run_study(load_study(tiny_study(tmp_path)), out, executor=InProcessExecutor(),
                       log=logs.append)
    assert (out / "ur5.json").is_file() and not lock_path(out).exists()
    assert f"took over the lock left by process {dead.pid}, which ended" in logs[0]


# --- goal: names are names -----------------------------------------------------------------
@pytest.mark.parametrize(("old", "new", "key"), [
    ('robots = ["ur5p1"]', 'robots = ["../../x/ur5"]', "robots"),
    ('name = "tiny"', 'name = "../x"', "name"),
    ('name = "tiny"', 'name = "a/b"', "name"),
    (None, 'output = "../../x"', "output"),
    ('patient = "average"', 'patient = "../../x/average"', "patient"),
])
def test_traversal_names_in_a_study_are_refused(tmp_path, capsys, old, new, key):
    """Rule: a robot or study name with a path part, an output or patient with '..' is refused.

    A ConfigError naming the key; on the CLI one line, exit 2; nothing written outside.
    """
    p = tiny_study(tmp_path)
    text = p.read_text()
    text = (re.sub(r"^output = .*$", new, text, flags=re.M) if old is None
            else text.replace(old, new))
    p.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_study(p)
    assert err.value.key == key
    _one_line_exit_2(capsys, ["run", p, "--workers", "1", "--no-progress"])
    assert not (tmp_path.parent / "x").exists() and not (REPO_ROOT.parent / "x").exists()


def test_a_traversal_robot_name_on_export_is_refused(tmp_path, capsys):
    """Rule: `export --robot ../../x/ur5` exits 2; nothing is written outside the folder."""
    _one_line_exit_2(capsys, ["export", RESULTS, "--robot", "../../x/ur5", "--out",
                              tmp_path / "exp"])
    assert not (tmp_path / "exp").exists() and not (RESULTS.parent.parent / "x").exists()


def test_record_and_checkpoint_names_must_be_plain(tmp_path):
    """Rule: a record or checkpoint scope named with '/' or '..' is refused (ConfigError)."""
    for bad in ("../ur5", "a/b", "..", ""):
        with pytest.raises(ConfigError):
            record_path(tmp_path, bad)
        with pytest.raises(ConfigError):
            CheckpointStore(tmp_path).scope(bad)
    assert record_path(tmp_path, "ur5") == tmp_path / "ur5.json"


# --- bad input that was a traceback --------------------------------------------------------
def test_a_study_file_that_is_not_utf8_is_one_line(tmp_path, capsys):
    """Rule: a study (or any TOML data file) that is not UTF-8 is a ConfigError, exit 2."""
    p = tmp_path / "latin1.toml"
    p.write_bytes(DEFAULT.encode() + "# written in Latin-1: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ConfigError, match="UTF-8"):
        load_toml(p)
    assert "UTF-8" in _one_line_exit_2(capsys, ["run", p, "--workers", "1"])


def test_a_negative_seed_is_one_line(tmp_path, capsys):
    """Rule: `run --seed -1` exits 2 with one line (seeds are non-negative)."""
    err = _one_line_exit_2(capsys, ["run", tiny_study(tmp_path), "--seed", "-1",
                                    "--workers", "1", "--no-progress"])
    assert "--seed" in err and not (tmp_path / "out").exists()


def _urdf_edits():
    text = urdf_path(UR10_URDF).read_text()
    no_parent = re.sub(r'(<joint name="elbow_joint".*?)<parent link="[^"]*"/>', r"\1", text,
                       count=1, flags=re.S)
    two_parents = text.replace("</robot>", '<joint name="extra" type="fixed"><parent '
                               'link="base_link"/><child link="forearm_link"/></joint></robot>')
    return [(no_parent, "joint[elbow_joint].parent"), (two_parents, "link[forearm_link]")]


@pytest.mark.parametrize(("text", "key"), _urdf_edits(), ids=["no-parent", "two-parents"])
def test_a_urdf_that_is_not_a_tree_names_file_and_element(tmp_path, capsys, text, key):
    """Rule: a joint without <parent> or a link with two parent joints names file and element.

    A ConfigError (not a traceback, not a shorter chain); on the CLI one line, exit 2.
    """
    path = _robot_file(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        read_chain_spec(path)
    assert err.value.key == key and "arm.urdf" in str(err.value)
    assert key in _one_line_exit_2(capsys, ["robots", path])
