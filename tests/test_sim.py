"""The shared simulator package: scenario loading and the family registry.

That both families still give the committed numbers is checked in test_reproduced_sim.py.
"""

from __future__ import annotations

import pytest

from optdesign.config import REPO_ROOT, load_toml
from optdesign.errors import ConfigError
from optdesign.sim.families import Family, families, register
from optdesign.sim.scenario import load_scenario

STUDIES = REPO_ROOT / "studies" / "sim"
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
