"""The shared simulator package: scenario loading, the family registry, unchanged numbers."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from optdesign.config import REPO_ROOT, load_toml
from optdesign.errors import ConfigError
from optdesign.sim.families import Family, families, register
from optdesign.sim.scenario import load_scenario

STUDIES = REPO_ROOT / "studies" / "sim"
RESULTS = REPO_ROOT / "results" / "sim"

#: One shipped scenario of each family.
ONE_OF_EACH = {"torque": "line_redundant", "admittance": "cooperative_sing_near"}


def _edited(tmp_path, name, edit):
    p = tmp_path / f"{name}_edited.toml"
    p.write_text(edit((STUDIES / f"{name}.toml").read_text()))
    return p


@pytest.mark.parametrize("family", sorted(ONE_OF_EACH))
def test_shared_loader_rejects_an_unknown_key_of_either_family(tmp_path, family, capsys):
    """An unknown key is refused for either family, with exit code 2.

    Rule (bad input): an unknown top-level key is a ConfigError naming the file and the key,
    for a scenario of either family; ``optdesign simulate`` turns it into exit code 2 without
    a traceback and writes nothing.
    """
    from optdesign.cli import main

    p = _edited(tmp_path, ONE_OF_EACH[family],
                lambda s: s.replace(f'family = "{family}"', f'family = "{family}"\nspeed = 2.0'))
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.key == "speed" and str(p) in str(exc.value)
    assert main(["simulate", str(p), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "speed" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("edit, key", [
    (lambda s: s.replace('family = "torque"\n', ""), "family"),
    (lambda s: s.replace('family = "torque"', 'family = "hybrid"'), "family"),
    (lambda s: s.replace('kind = "line"', 'kind = "circle"'), "kind"),
    (lambda s: s.replace("[plant]", "[plant]\nrate_hz = 200.0"), "plant.rate_hz"),
])
def test_family_and_kind_are_declared_and_checked(tmp_path, edit, key):
    """Family and kind are declared and checked.

    Rule (bad input): a scenario must declare a registered family and one of its kinds; the
    family's own tables still reject keys they do not know.
    """
    with pytest.raises(ConfigError) as exc:
        load_scenario(_edited(tmp_path, "line_redundant", edit))
    assert exc.value.key == key


def test_each_family_is_registered_once_and_every_scenario_names_one():
    """Each family is registered once and every scenario names one.

    Rule (registry): the torque and the admittance families are registered, each once (a
    second registration of a name is refused); every shipped scenario declares one of them
    and loads as that family's scenario.
    """
    registry = families()
    assert sorted(registry) == ["admittance", "torque"]
    assert families() == registry                      # importing again registers nothing
    for name, fam in registry.items():
        assert fam.name == name and fam.kinds and not set(fam.kinds) & {"family"}
        with pytest.raises(ValueError, match="registered twice"):
            register(Family(name, "", ("x",), frozenset(), fam.read, fam.run))
    assert families() == registry
    shipped = sorted(STUDIES.glob("*.toml"))
    assert shipped
    for p in shipped:
        declared = load_toml(p)["family"]
        sc = load_scenario(p.stem)
        assert sc.family == declared and sc.kind in registry[declared].kinds, p.name


def _assert_close(ours, committed, path=""):
    """Every number within 1e-9 (relative above 1), every string and key the same."""
    if isinstance(committed, dict):
        assert set(ours) == set(committed), path
        for k in committed:
            _assert_close(ours[k], committed[k], f"{path}/{k}")
    elif isinstance(committed, list):
        assert len(ours) == len(committed), path
        for i, (a, b) in enumerate(zip(ours, committed, strict=True)):
            _assert_close(a, b, f"{path}[{i}]")
    elif isinstance(committed, float) and not isinstance(ours, bool):
        assert abs(ours - committed) <= 1e-9 * max(1.0, abs(committed)), (path, ours, committed)
    else:
        assert ours == committed, (path, ours, committed)


def test_torque_family_gives_the_committed_numbers(tmp_path):
    """The torque family gives the committed numbers.

    Rule (unchanged results): the torque family, run from ``optdesign.sim``, gives the
    committed trajectory and metrics of line_redundant's main case to 1e-9 (the other,
    costlier cases are left out).
    """
    from optdesign.sim.results import repo_relative
    from optdesign.sim.torque import claims
    from optdesign.sim.torque.runner import Setup
    from optdesign.sim.torque.simulate import run

    sc = load_scenario("line_redundant")
    sc = dataclasses.replace(sc, cases=sc.cases[:1])
    case = sc.cases[0]
    setup = Setup(sc, tmp_path)
    tr = run(setup.plant, setup.model, setup.controller(case), setup.reference, setup.q0)
    with np.load(RESULTS / "line_redundant" / "trajectory.npz") as z:
        for k in ("t", "q", "dq", "tau", "x", "x_des", "f_contact", "tau_null", "depth"):
            stored = getattr(tr, k)[::sc.record_every]
            assert stored.shape == z[k].shape and np.abs(stored - z[k]).max() <= 1e-9, k
    committed = json.loads((RESULTS / "line_redundant" / "metrics.json").read_text())
    ours = claims.evaluate(setup, {case.name: (case, tr, 0.0)})
    _assert_close(ours["cases"][case.name], committed["cases"][case.name])
    assert committed["scenario"]["file"] == repo_relative(sc.path)


def test_admittance_family_gives_the_committed_numbers(tmp_path):
    """The admittance family gives the committed numbers.

    Rule (unchanged results): ``cooperative_sing_near`` run through the shared runner writes
    the committed metrics.json (every number to 1e-9 but the wall times, every text the
    same) and the committed trajectories to 1e-9.
    """
    from optdesign.sim.runner import run_scenario

    name = "cooperative_sing_near"
    run_scenario(name, tmp_path)
    ours = json.loads((tmp_path / "metrics.json").read_text())
    committed = json.loads((RESULTS / name / "metrics.json").read_text())
    for m in (ours, committed):
        m.pop("jit_or_cache_load_s")
        for case in m["cases"].values():
            case.pop("wall_time_s")
    _assert_close(ours, committed)
    files = sorted(p.relative_to(RESULTS / name) for p in (RESULTS / name).rglob("*.npz"))
    assert files == sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.npz"))
    for f in files:
        with np.load(RESULTS / name / f) as a, np.load(tmp_path / f) as b:
            assert sorted(a.files) == sorted(b.files)
            for k in a.files:
                if a[k].dtype.kind == "f":
                    assert np.abs(a[k].astype(float) - b[k].astype(float)).max() <= 1e-9, k
                else:
                    assert np.array_equal(a[k], b[k]), k
