"""Admittance scenario files: validation and the results format of a run."""

import json
from pathlib import Path

import pytest

from optdesign.config import REPO_ROOT, load_toml
from optdesign.errors import ConfigError
from optdesign.sim.runner import run_scenario
from optdesign.sim.scenario import load_scenario

SHIPPED = sorted(p for p in (REPO_ROOT / "studies" / "sim").glob("*.toml")
                 if load_toml(p).get("family") == "admittance")


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenarios_load(path):
    """Rule: every shipped admittance scenario validates, by path and by bare name."""
    sc = load_scenario(path.stem)
    assert sc.path == path and sc.kind in ("admittance", "singularity") and sc.cases
    assert load_scenario(path).family == sc.family == "admittance"


def _write(tmp_path, text):
    src = (REPO_ROOT / "studies/sim/cooperative_translational.toml").read_text()
    p = tmp_path / "cooperative_bad.toml"
    p.write_text(text(src))
    return p


@pytest.mark.parametrize("edit, key", [
    (lambda s: s.replace('kind = "admittance"', 'kind = "impedance"'), "kind"),
    (lambda s: s.replace("mu_U = 0.02", "mu_U = 0.2"), "fixture.mu_U"),
    (lambda s: s.replace("[57.0, 57.0", "[0.0, 57.0"), "robot.velocity_limits_deg_s"),
    (lambda s: s.replace("k_d = 0.9", "k_d = 1.5"), "law.k_d"),
    (lambda s: s.replace("seed = 1", "seed = 1\nsed = 2"), "operator.sed"),
    (lambda s: s.replace('class = "axis"', 'class = "sphere"'), "fixture.class"),
])
def test_invalid_scenario_names_file_and_key(tmp_path, edit, key):
    """Bad input: an invalid scenario file gives ConfigError naming the file and the key."""
    p = _write(tmp_path, edit)
    with pytest.raises(ConfigError) as err:
        load_scenario(p)
    assert err.value.key == key and str(p) in str(err.value)


def test_run_writes_the_results_format(tmp_path):
    """Rule (results format): trajectory.npz arrays and metrics.json claims of a short run."""
    import numpy as np

    src = (REPO_ROOT / "studies/sim/cooperative_sing_near.toml").read_text()
    p = tmp_path / "cooperative_short.toml"
    p.write_text(src.replace("duration_s = 40.0", "duration_s = 2.0"))
    m = run_scenario(p, tmp_path / "out")
    with np.load(tmp_path / "out" / "trajectory.npz") as z:
        assert z["x"].shape == (100, 7) and z["f_op"].shape == (100, 6)
        assert z["q"].shape == z["dq"].shape == (100, 6) and len(z["joint_names"]) == 6
    assert {"claim", "paper", "ours", "verdict", "why"} <= set(m["claims"][0])
    assert json.loads(Path(tmp_path / "out" / "metrics.json").read_text())["claims"]
    assert (tmp_path / "out" / "report.md").is_file()
