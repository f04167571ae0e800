"""Study inheritance: ``base = "<study>"`` and only what differs (optdesign.study.inherit)."""

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from optdesign.config import load_toml
from optdesign.errors import ConfigError
from optdesign.study.config import load_study
from optdesign.study.inherit import merge_tables, study_data, study_text

ROOT = Path(__file__).resolve().parents[1]


def _fields(study):
    """A study's settings as comparable values (arrays as lists), without its identity."""
    skip = {"path", "name", "description", "output", "raw", "bases", "robot_files"}
    out = {}
    for f in dataclasses.fields(study):
        if f.name not in skip:
            v = getattr(study, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
    return out


def test_merge_replaces_values_and_merges_sub_tables():
    """Rule: sub-tables merge key by key, every other value (lists included) is replaced."""
    base = {"a": 1, "t": {"x": 1, "y": [1, 2], "s": {"k": 1, "j": 2}}}
    over = {"t": {"y": [3], "s": {"k": 5}}, "b": 2}
    assert merge_tables(base, over) == {"a": 1, "b": 2,
                                        "t": {"x": 1, "y": [3], "s": {"k": 5, "j": 2}}}
    assert base == {"a": 1, "t": {"x": 1, "y": [1, 2], "s": {"k": 1, "j": 2}}}


def test_a_study_with_a_base_equals_the_base_plus_its_differences(tmp_path):
    """Rule: a derived study has every setting of its base except the keys it states."""
    (tmp_path / "child.toml").write_text(
        'base = "filippeschi2021_paper"\nname = "child"\nseed = 7\n'
        '[multistart]\nstarts = 48\n[bounds]\nx_s = [0.40, 0.80]\n')
    child, base = load_study(tmp_path / "child.toml"), load_study("filippeschi2021_paper")
    assert child.name == "child" and child.seed == 7 and child.multistart.starts == 48
    assert child.bounds["x_s"] == (0.40, 0.80)
    assert child.output.name == "child"  # output is the study's own, never inherited
    assert child.description == ""  # so is the description
    expect = _fields(dataclasses.replace(
        base, seed=7, multistart=dataclasses.replace(base.multistart, starts=48),
        bounds={**base.bounds, "x_s": (0.40, 0.80)}))
    assert _fields(child) == expect
    assert child.bases == (base.path,)


def test_the_default_study_is_the_paper_problem_plus_the_collision_free_requirement():
    """Rule: the default study inherits the paper's problem and differs in its search only."""
    default, paper = load_study("filippeschi2021"), load_study("filippeschi2021_paper")
    assert default.bases == (paper.path,)
    assert paper.clearance is None and default.clearance.min_clearance == 0.03
    assert "exact" in default.methods
    for f in ("bounds", "penalty", "penalty_mode", "ik", "multistart", "published", "seed",
              "robots", "patient"):
        assert getattr(default, f) == getattr(paper, f), f
    assert np.array_equal(default.w_u, paper.w_u)


def test_the_merged_study_text_reloads_to_the_same_study(tmp_path):
    """Rule: a results folder's study.toml (the merged study) reads back the same settings."""
    study = load_study("filippeschi2021")
    (tmp_path / "study.toml").write_text(study_text(study.path, study.raw, study.bases))
    again = load_study(tmp_path / "study.toml")
    assert again.bases == () and again.name == study.name
    a, b = _fields(again), _fields(study)
    a["clearance"], b["clearance"] = None, None
    assert a == b
    assert again.clearance == study.clearance


def test_a_study_without_a_base_is_kept_verbatim():
    """Rule: a study written out in full is copied into its results with its comments."""
    study = load_study("filippeschi2021_paper")
    assert study_text(study.path, study.raw, study.bases) == study.path.read_text()


def test_a_cycle_of_bases_is_an_error_naming_file_and_key(tmp_path):
    """Rule: a study whose bases lead back to itself is refused (file, key `base`)."""
    (tmp_path / "a.toml").write_text('base = "b"\nname = "a"\n')
    (tmp_path / "b.toml").write_text('base = "a"\nname = "b"\n')
    with pytest.raises(ConfigError, match=r"b\.toml: key 'base'.*cycle a → b → a"):
        study_data(tmp_path / "a.toml")


@pytest.mark.parametrize("base", ['"nosuch_study"', "3", '""'])
def test_an_unknown_base_is_an_error_naming_file_and_key(tmp_path, base):
    """Rule: a base that names no study (or is not a name) is refused at key `base`."""
    (tmp_path / "a.toml").write_text(f'base = {base}\nname = "a"\n')
    with pytest.raises(ConfigError, match=r"a\.toml: key 'base'"):
        load_study(tmp_path / "a.toml")


def test_a_derived_study_must_name_itself(tmp_path):
    """Rule: `name` is never inherited (two studies would write into one folder)."""
    (tmp_path / "a.toml").write_text('base = "filippeschi2021_paper"\nseed = 1\n')
    with pytest.raises(ConfigError, match=r"a\.toml: key 'name'"):
        load_study(tmp_path / "a.toml")


def test_an_unknown_key_in_a_derived_study_is_named_with_its_file(tmp_path):
    """Rule: a derived study's unknown key gets the package's one-line error, exit 2."""
    path = tmp_path / "a.toml"
    path.write_text('base = "filippeschi2021_paper"\nname = "a"\n[multistart]\nstartz = 4\n')
    r = subprocess.run([sys.executable, "-m", "optdesign", "run", str(path), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "a.toml" in lines[0] and "startz" in lines[0], r.stderr
    assert not (tmp_path / "out").exists()


def test_the_shipped_derived_studies_name_no_base_key_after_merging():
    """Rule: the merged data has no `base` key left (it is not a setting)."""
    data, files = study_data(ROOT / "studies" / "filippeschi2021.toml")
    assert "base" not in data and len(files) == 2
    assert "base" in load_toml(files[0]) and "base" not in load_toml(files[1])
