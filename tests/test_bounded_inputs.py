"""Bounded inputs and the command line's errors: ranges checked on load, notices, --debug.

Every loader (study, sweep, robot, patient, both kinds of scenario) checks the sizes it
reads against its range table (``LIMITS`` beside it) and refuses a value outside with the
package's one-line error; a run whose expected size is large is announced first; ``--debug``
shows the traceback behind an error, and an internal error asks for it.
"""

from __future__ import annotations

import contextlib
import io
import re

import pytest

from optdesign.cli import main
from optdesign.config import REPO_ROOT, data_dir
from optdesign.errors import ConfigError


def call(argv):
    """``(exit status, stdout, stderr)`` of ``optdesign ARGV`` in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def _edit(text: str, pattern: str, new: str) -> str:
    """``text`` with the first line matching ``pattern`` (a regex) replaced by ``new``."""
    out, n = re.subn(pattern, new, text, count=1, flags=re.M)
    assert n == 1, pattern
    return out


STUDY = (REPO_ROOT / "studies" / "filippeschi2021_paper.toml").read_text()
ROBOT = (REPO_ROOT / "robots" / "ur5.toml").read_text()
PATIENT = (REPO_ROOT / "patient" / "average.toml").read_text()
LINE = (REPO_ROOT / "studies" / "sim" / "line_redundant.toml").read_text()
COOP = (REPO_ROOT / "studies" / "sim" / "cooperative_translational.toml").read_text()
SWEEP = (REPO_ROOT / "studies" / "sweeps" / "smoke.toml").read_text()


def _loaders():
    from optdesign.patient import load_patient
    from optdesign.robots import read_chain_spec
    from optdesign.sim.scenario import load_scenario
    from optdesign.study.config import load_study
    from optdesign.sweep.spec import load_sweep

    return {"study": load_study, "robot": read_chain_spec, "patient": load_patient,
            "line": load_scenario, "cooperative": load_scenario, "sweep": load_sweep}


@pytest.mark.parametrize("kind, text, pattern, new, key", [
    ("study", STUDY, r"^starts = .*", "starts = 100000000", "multistart.starts"),
    ("study", STUDY, r"^seeds = .*", "seeds = 100000", "ik.seeds"),
    ("study", STUDY, r"^x_s = .*", "x_s = [0.35, 1e300]", "bounds.x_s"),
    ("study", STUDY, r"^beta_deg = .*", "beta_deg = [-135.0, nan]", "bounds.beta_deg"),
    ("study", STUDY, r"^seed = .*", "seed = 99999999999999", "seed"),
    ("robot", ROBOT, r"^contact_offset = .*", "contact_offset = 1e9", "tool.contact_offset"),
    ("robot", ROBOT, r"^kappa_max = .*", "kappa_max = 1e300", "index.kappa_max"),
    ("patient", PATIENT, r"^semi_axis_lateral = .*", "semi_axis_lateral = 1e12",
     "chest.semi_axis_lateral"),
    ("line", LINE, r"^duration_s = .*", "duration_s = 1e9", "duration_s"),
    ("line", LINE, r"^timestep = .*", "timestep = 1e-12", "plant.timestep"),
    ("cooperative", COOP, r"^duration_s = .*", "duration_s = 1e7", "duration_s"),
    ("cooperative", COOP, r"^rate_hz = .*", "rate_hz = 1e9", "rate_hz"),
    ("sweep", SWEEP, r"^values = .*", "range = {start = 40.0, stop = 60.0, num = 100000}",
     "num"),
])
def test_a_size_outside_its_range_is_refused_on_load(tmp_path, kind, text, pattern, new,
                                                     key):
    """A size outside its range is refused on load.

    Rule: a duration, time step, rate, start count, grid size, bound, seed or weight
    outside the loader's stated range is a ConfigError naming the file, the key and the
    range, before anything runs.
    """
    p = tmp_path / f"{kind}.toml"
    p.write_text(_edit(text, pattern, new))
    with pytest.raises(ConfigError) as exc:
        _loaders()[kind](p)
    assert exc.value.path == str(p) and key in exc.value.key
    assert "in [" in exc.value.expected or "at most" in exc.value.expected


def test_a_scenario_of_too_many_steps_is_refused(tmp_path):
    """Rule: duration / timestep beyond MAX_STEPS is refused, each alone within its range."""
    from optdesign.sim.scenario import load_scenario
    from optdesign.sim.torque.scenario import MAX_STEPS

    text = _edit(_edit(LINE, r"^duration_s = .*", "duration_s = 3000.0"), r"^timestep = .*",
                 "timestep = 1e-5")
    (tmp_path / "s.toml").write_text(text)
    assert 3000.0 / 1e-5 > MAX_STEPS
    with pytest.raises(ConfigError, match="steps"):
        load_scenario(tmp_path / "s.toml")


def test_a_sweep_of_too_many_cells_is_refused(tmp_path):
    """A sweep of too many cells is refused.

    Rule: the product of a sweep's axes beyond LIMITS["cells"] is refused before the cells
    are built.
    """
    from optdesign.sweep.spec import LIMITS, load_sweep

    axes = "".join(f'\n[[axes]]\nkey = "index.{k}"\nrange = {{start = 1.0, stop = 2.0, '
                   f'num = 1000}}\n' for k in ("axial_force", "lateral_force"))
    (tmp_path / "s.toml").write_text(SWEEP + axes)
    assert 2 * 1000 * 1000 > LIMITS["cells"][1]
    with pytest.raises(ConfigError, match="cells"):
        load_sweep(tmp_path / "s.toml")


def test_every_shipped_file_lies_within_the_ranges():
    """Rule: the ranges accept every shipped study, robot, patient, scenario and sweep."""
    loaders = _loaders()
    for p in sorted(data_dir("studies").glob("*.toml")):
        loaders["study"](p)
    for p in sorted(data_dir("robots").glob("*.toml")):
        loaders["robot"](p)
    for p in sorted(data_dir("patient").rglob("*.toml")):
        loaders["patient"](p)
    for p in sorted((data_dir("studies") / "sim").glob("*.toml")):
        loaders["line"](p)
    for p in sorted((data_dir("studies") / "sweeps").glob("*.toml")):
        loaders["sweep"](p)


def test_a_large_run_is_announced_in_one_line_before_it_starts(tmp_path, monkeypatch):
    """A large run is announced in one line before it starts.

    Rule: `run` of a study expected to need more than NOTICE_SOLVES solves prints one
    notice line first; the default study is not announced.
    """
    from optdesign.study import pipeline
    from optdesign.study.config import NOTICE_SOLVES, expected_solves, load_study

    started = []
    monkeypatch.setattr(pipeline, "run_study", lambda *a, **k: started.append(1))
    assert expected_solves(load_study("filippeschi2021")) <= NOTICE_SOLVES
    code, _, err = call(["run", "filippeschi2021", "--workers", "1"])
    assert code == 0 and started and "note:" not in err
    p = tmp_path / "big.toml"
    p.write_text(_edit(STUDY, r"^starts = .*", "starts = 10000"))
    assert expected_solves(load_study(p)) > NOTICE_SOLVES
    code, _, err = call(["run", str(p), "--workers", "1"])
    assert code == 0 and len(started) == 2
    assert len(err.splitlines()) == 1 and err.startswith("note: ") and "NLP solves" in err


def test_a_long_simulation_is_announced_and_dry_run_only_validates(tmp_path, monkeypatch):
    """A long simulation is announced, and a dry run only validates.

    Rule: `simulate --dry-run` validates and prints the size; a scenario of more than
    NOTICE_STEPS steps is announced in one line before it runs.
    """
    from optdesign.sim import runner

    ran = []
    monkeypatch.setattr(runner, "run_scenario", lambda *a, **k: ran.append(1) or
                        {"claims": []})
    p = tmp_path / "long.toml"
    p.write_text(_edit(LINE, r"^duration_s = .*", "duration_s = 3000.0"))
    code, out, err = call(["simulate", str(p), "--dry-run"])
    assert code == 0 and "9,000,000 simulated steps" in out and not ran and not err
    code, _, err = call(["simulate", str(p), "--out", str(tmp_path / "o")])
    assert code == 0 and ran and err.startswith("note: ") and len(err.splitlines()) == 1


def test_command_line_sizes_are_bounded():
    """Rule: command-line counts have ranges too (workers, samples, seeds, κ̃ values)."""
    for argv, says in ((["kappa", "ur5", "--samples", "100000000"], "--samples"),
                       (["run", "filippeschi2021", "--workers", "100000"], "--workers"),
                       (["run", "filippeschi2021", "--starts", "100000000"], "--starts"),
                       (["sensitivity", ".", "--kappa", "nan"], "--kappa"),
                       (["collide", ".", "--lift", "inf"], "--lift")):
        code, _, err = call(argv)
        assert code == 2 and says in err and len(err.splitlines()) == 1, (argv, err)


def test_debug_shows_the_traceback_behind_the_one_line_error(tmp_path):
    """Debug shows the traceback behind the one-line error.

    Rule: without --debug an input error is one line (exit 2); with it, the traceback
    precedes the same line.
    """
    code, _, err = call(["check", str(tmp_path / "none")])
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err
    code, _, debug = call(["--debug", "check", str(tmp_path / "none")])
    assert code == 2 and debug.startswith("Traceback") and debug.splitlines()[-1] == \
        err.strip()


def test_an_internal_error_is_one_line_asking_for_debug(monkeypatch):
    """An internal error is one line asking for --debug.

    Rule: an exception that is not the input's fault (a bug) exits non-zero, neither 0, 1
    nor 2, with one line that names it and asks to re-run with --debug.
    """
    import optdesign.robots

    monkeypatch.setattr(optdesign.robots, "read_chain_spec", lambda _n: 1 / 0)
    code, _, err = call(["robots", "ur5"])
    assert code not in (0, 1, 2) and len(err.splitlines()) == 1
    assert "internal error: ZeroDivisionError" in err and "--debug" in err
    code, _, err = call(["--debug", "robots", "ur5"])
    assert code not in (0, 1, 2) and "Traceback" in err and "ZeroDivisionError" in err


def test_a_file_that_cannot_be_read_is_an_input_error(tmp_path):
    """Rule: an unreadable file (not UTF-8, a folder given as a file) is exit 2, one line."""
    p = tmp_path / "robot.toml"
    p.write_bytes(b"\xff\xfe name = 1")
    code, _, err = call(["robots", str(p)])
    assert code == 2 and "UTF-8" in err and len(err.splitlines()) == 1


def test_a_large_sweep_is_announced_in_one_line_before_it_starts(tmp_path, monkeypatch):
    """A large sweep is announced in one line before it starts.

    Rule: `sweep` whose cells together are expected to need more than NOTICE_SOLVES solves
    prints one notice line (with the cell count) before the first cell; the smoke sweep is
    not announced.
    """
    from optdesign.sweep import runner

    ran = []
    monkeypatch.setattr(runner, "run_sweep", lambda *a, **k: ran.append(1) or [])
    code, _, err = call(["sweep", "smoke", "--out", str(tmp_path / "small")])
    assert code == 0 and ran and err == ""
    p = tmp_path / "big.toml"
    text = _edit(SWEEP, r'^"multistart.starts" = .*', '"multistart.starts" = 10000')
    p.write_text(_edit(text, r"^robots = .*", 'robots = ["ur5", "ur5p1"]'))  # 4·10⁴ solves
    code, _, err = call(["sweep", str(p), "--out", str(tmp_path / "big")])
    assert code == 0 and len(ran) == 2
    assert len(err.splitlines()) == 1 and err.startswith("note: sweep smoke")
    assert "2 cells" in err
