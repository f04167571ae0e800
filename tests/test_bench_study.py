"""``optdesign bench study --budget``: one cold run per robot, judged against its target."""

import json
from types import SimpleNamespace

import pytest

from optdesign.bench import study as bench_study
from optdesign.errors import InputError


def _args(tmp_path, **kw):
    base = dict(study="filippeschi2021", budget="quick", robots=["ur5", "ur5p1"], workers=2,
                quick=False, keep=None, force=False, cold_only=False, out=str(tmp_path))
    return SimpleNamespace(**{**base, **kw})


def test_a_preset_runs_each_robot_alone_cold_and_judges_it_against_two_minutes(
        tmp_path, monkeypatch):
    """A preset's runs are one robot each, cold, judged against two minutes.

    Rule: `--budget quick` runs `optdesign run STUDY --robots R --budget quick` once per
    robot, each with its own empty Numba cache, and judges each wall time against 120 s.
    """
    calls = []

    def fake(cmd, out_dir, cache):
        calls.append((cmd, cache))
        assert not any(cache.iterdir()), "the cache of each run starts empty"
        robot = cmd[cmd.index("--robots") + 1]
        wall = {"ur5": 90.0, "ur5p1": 150.0}[robot]
        return wall, {robot: {"nested": 10.0, "exact": 60.0, "total": wall}}, {robot: 1e-3}

    monkeypatch.setattr(bench_study, "_timed_run", fake)
    assert bench_study.run(_args(tmp_path)) == 0
    assert [c[c.index("--robots") + 1] for c, _ in calls] == ["ur5", "ur5p1"]
    assert all(c[c.index("--budget") + 1] == "quick" for c, _ in calls)
    assert len({cache for _, cache in calls}) == 2
    data = json.loads((tmp_path / "study_quick.json").read_text())
    assert data["target_s_per_robot"] == bench_study.QUICK_TARGET_S
    md = (tmp_path / "study_quick.md").read_text()
    assert "met for 1/2" in md
    assert "| ur5 | 90.0 |" in md and "| 0.75 | met |" in md
    assert "| ur5p1 | 150.0 |" in md and "| 1.25 | NOT met |" in md
    assert not (tmp_path / "study.md").exists(), "the default study's table is left alone"


def test_a_preset_refuses_keep(tmp_path):
    """Rule: --keep keeps one results folder, so it is refused with a preset's runs."""
    with pytest.raises(InputError, match="--keep"):
        bench_study.run(_args(tmp_path, keep=str(tmp_path / "k")))
