"""The search budget in one word (optdesign.study.budget) and one --workers default."""

import argparse
import importlib
import json
import shutil

import pytest
from conftest import FIXTURE_RESULTS

from optdesign.bench import BENCHMARKS
from optdesign.cli import main
from optdesign.cli.app import build_parser
from optdesign.cli.arguments import DEFAULT_WORKERS
from optdesign.config import REPO_ROOT
from optdesign.errors import ConfigError, InputError
from optdesign.study.budget import QUICK_CAPS, THOROUGH_DOUBLED, apply_budget
from optdesign.study.config import load_study
from optdesign.study.pipeline import with_overrides

STUDIES = sorted(p.stem for p in (REPO_ROOT / "studies").glob("*.toml"))
TABLES = ("ik", "multistart", "lifted", "hopping", "hopping_robots", "exact", "descent")


def _settings(study):
    return {t: getattr(study, t) for t in TABLES}


@pytest.mark.parametrize("name", STUDIES)
def test_default_preset_is_the_study_itself(name):
    """Rule: `default` changes no setting of any shipped study; the file's own is `default`."""
    study = load_study(name)
    assert study.budget == "default"
    assert _settings(load_study(name, budget="default")) == _settings(study)


@pytest.mark.parametrize("name", STUDIES)
def test_quick_caps_every_count_and_keeps_the_settings_consistent(name):
    """Rule: `quick` caps each count (a smaller study keeps its own), one hopping chain.

    The lifted starts come from nested starts that exist, and a single chain needs no more
    than the nested starts.
    """
    own, quick = load_study(name), load_study(name, budget="quick")
    assert quick.budget == "quick"
    for table, caps in QUICK_CAPS.items():
        for key, cap in caps.items():
            assert getattr(getattr(quick, table), key) == min(getattr(getattr(own, table), key),
                                                              cap), (table, key)
    for r, h in quick.hopping_robots.items():
        assert h.chains == 1 and h.generations <= QUICK_CAPS["hopping"]["generations"]
        assert h.coordinate_moves <= h.per_elite
    assert quick.multistart.max_local_evaluations == own.multistart.max_local_evaluations


@pytest.mark.parametrize("name", STUDIES)
def test_thorough_doubles_the_counts_together(name):
    """Rule: `thorough` doubles starts and the nested starts they come from together.

    So every hopping chain still has its own ``from_starts`` nested starts.
    """
    own, big = load_study(name), load_study(name, budget="thorough")
    for table, keys in THOROUGH_DOUBLED.items():
        for key in keys:
            assert getattr(getattr(big, table), key) == 2 * getattr(getattr(own, table), key)
    for h in (big.hopping, *big.hopping_robots.values()):
        if h.chains > 1 and "hopping" in big.methods:
            assert h.chains * big.lifted.from_starts <= big.multistart.starts


def _study_file(tmp_path, extra: str):
    text = (REPO_ROOT / "studies" / "ur10_example.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(text + "\n" + extra)
    return path


def test_study_key_and_command_line_choose_the_preset(tmp_path):
    """Rule: `[budget] preset` sets the preset; `--budget` (with_overrides) wins over it."""
    path = _study_file(tmp_path, '[budget]\npreset = "quick"\n')
    study = load_study(path)
    assert study.budget == "quick" and study.multistart.starts == 12
    back = with_overrides(study, budget="default")
    assert back.budget == "default" and back.multistart.starts == 64
    both = with_overrides(study, budget="thorough", starts=5)
    assert both.budget == "thorough" and both.multistart.starts == 5  # --starts after it
    assert both.lifted.from_starts == 32


def test_unknown_preset_is_a_config_error(tmp_path):
    """Rule: a preset outside quick/default/thorough names the file and the key."""
    with pytest.raises(ConfigError, match="budget.preset"):
        load_study(_study_file(tmp_path, '[budget]\npreset = "fast"\n'))
    with pytest.raises(ConfigError, match="budget.size"):
        load_study(_study_file(tmp_path, '[budget]\nsize = 2\n'))
    with pytest.raises(InputError):
        apply_budget(load_study("ur10_example"), "fast")


def test_summary_names_the_budget_of_the_run(tmp_path):
    """Rule: summary.md names the preset the run's provenance.json records."""
    folder = tmp_path / "ur10_example"
    shutil.copytree(FIXTURE_RESULTS / "ur10_example", folder,
                    ignore=shutil.ignore_patterns("*.png"))
    (folder / "provenance.json").write_text(json.dumps(
        {"command": "optdesign run ur10_example --budget quick", "budget": {"preset": "quick"}}))
    assert main(["report", str(folder)]) == 0
    assert "search budget `quick`" in (folder / "summary.md").read_text()


def _workers_default(parser):
    return next((a.default for a in parser._actions if "--workers" in a.option_strings), None)


def test_one_workers_default_for_every_command():
    """Rule: every command and benchmark with --workers has the same default."""
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    found = {n: _workers_default(p) for n, p in sub.choices.items()}
    for name in BENCHMARKS:
        mod = importlib.import_module(f"optdesign.bench.{name}")
        if hasattr(mod, "add_arguments"):
            p = argparse.ArgumentParser()
            mod.add_arguments(p)
            found[f"bench {name}"] = _workers_default(p)
    found = {k: v for k, v in found.items() if v is not None}
    assert {"run", "collide", "sweep", "bench study"} <= found.keys()
    assert set(found.values()) == {DEFAULT_WORKERS}, found
