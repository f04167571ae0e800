"""docs/reference/keys.md: generated from the loaders' declared keys, and complete."""

import glob

import pytest

from optdesign.cli import main
from optdesign.cli import reference_admittance as admittance
from optdesign.cli import reference_scenarios as scenarios
from optdesign.cli.reference import DEFAULT_OUT, render
from optdesign.config import REPO_ROOT, Table, load_toml
from optdesign.keyschema import TABLES
from optdesign.patient import load_patient
from optdesign.robots import read_chain_spec
from optdesign.sim.torque import KINDS as SCENARIO_KINDS
from optdesign.study.config import load_study
from optdesign.sweep import keys as sweep_keys
from optdesign.sweep.spec import load_sweep

#: Files that exercise the tables no shipped file has.
EXTRA_ROBOT = """name = "axis_arm"
convention = "standard"
[design]
z_G = 0.1
[tool]
x = 0.0
y = 0.0
z = "z_G"
beta_deg = 0.0
[index]
length_scale = 0.5
kappa_max = 60.0
[dynamics]
carriage_mass = 10.0
carriage_size = [0.3, 0.3, 0.05]
axis_speed_limit = 1.0
armature = [0.1, 0.1]
[[joints]]
name = "axis"
type = "prismatic"
a = 0.0
alpha_deg = -90.0
d = 0.0
limits = [-0.5, 0.5]
effort = 500.0
[[joints]]
name = "j1"
type = "revolute"
a = 0.3
alpha_deg = 0.0
d = 0.0
theta_deg = 0.0
limits_deg = [-170, 170]
effort = 50.0
"""

EXTRA_SWEEP = """name = "zipped"
base = "ur10_example"
[fixed]
"multistart.starts" = 2
[[axes]]
zip = [{ key = "seed", values = [1, 2] },
       { key = "index.penalty", range = { start = 1e8, stop = 2e8, num = 2 } }]
[run]
figures = false
collisions = false
"""


def test_committed_reference_is_the_generated_one():
    """Rule: docs/reference/keys.md equals what `optdesign reference` writes now."""
    assert DEFAULT_OUT.read_text(encoding="utf-8") == render(), (
        "docs/reference/keys.md is stale: run `optdesign reference`")


def test_reference_command_writes_the_file(tmp_path):
    """Rule: `optdesign reference --out F` writes the rendered reference to F."""
    out = tmp_path / "keys.md"
    assert main(["reference", "--out", str(out)]) == 0
    assert out.read_text(encoding="utf-8") == render()


@pytest.fixture
def checked_sets(monkeypatch, tmp_path):
    """Every key set a loader checks a table against, while loading every data file."""
    seen = []
    original = Table.unknown_keys

    def recording(self, allowed):
        seen.append(frozenset(allowed))
        return original(self, allowed)

    monkeypatch.setattr(Table, "unknown_keys", recording)
    (tmp_path / "axis_arm.toml").write_text(EXTRA_ROBOT)
    (tmp_path / "zipped.toml").write_text(EXTRA_SWEEP)
    for f in [*glob.glob(str(REPO_ROOT / "robots" / "*.toml")), tmp_path / "axis_arm.toml"]:
        read_chain_spec(f)
    for f in glob.glob(str(REPO_ROOT / "patient" / "**" / "*.toml"), recursive=True):
        load_patient(f)
    (tmp_path / "budgeted.toml").write_text(
        (REPO_ROOT / "studies" / "ur10_example.toml").read_text()
        + '\n[budget]\npreset = "quick"\n\n[relaxation]\nmax_steps = 2\n')
    for f in [*glob.glob(str(REPO_ROOT / "studies" / "*.toml")), tmp_path / "budgeted.toml"]:
        load_study(f)
    for f in [*glob.glob(str(REPO_ROOT / "studies" / "sweeps" / "*.toml")),
              tmp_path / "zipped.toml"]:
        load_sweep(f)
    for f in glob.glob(str(REPO_ROOT.joinpath(*scenarios.FOLDER) / "*.toml")):
        if load_toml(f).get("kind") in SCENARIO_KINDS:  # the torque loader's files
            scenarios.LOADER(f)
    for f in glob.glob(str(REPO_ROOT.joinpath(*admittance.FOLDER) / "*.toml")):
        if load_toml(f).get("family") == admittance.FAMILY:
            admittance.LOADER(f)
    return set(seen)


def test_reference_lists_exactly_the_keys_the_loaders_accept(checked_sets):
    """Rule: each table a loader checks is a declared table; each declared table is checked.

    Loading every shipped robot, patient, study, sweep and scenario file (torque-control
    and admittance; and three files with the tables none of them has), every set of keys
    passed to ``unknown_keys`` is the key set of a declared table (so the reference has
    every key a loader accepts), and every declared table's key set is one of them (so it
    lists no key a loader rejects).
    """
    declared = {frozenset(t.names) for t in TABLES.values() if t is not sweep_keys.AXIS}
    declared.discard(frozenset())  # tables whose keys are all named by the file
    # an axis holds zip alone, or the keys of one zipped key: checked as two sets
    assert sweep_keys.AXIS.names == sweep_keys.ZIP_AXIS_NAMES | sweep_keys.ZIP.names
    declared.add(frozenset(sweep_keys.ZIP_AXIS_NAMES))
    assert checked_sets - declared == set(), "a loader checks keys no table declares"
    assert declared - checked_sets == set(), "a declared table no loader checks"


def test_every_key_has_a_type_and_a_meaning():
    """Rule: the reference states a type and a meaning of every key."""
    render()  # imports every loader
    for (file, table), t in TABLES.items():
        for k in t.keys:
            assert k.type and k.meaning, (file, table, k.name)
