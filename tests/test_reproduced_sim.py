"""The reproduced simulations: the committed ``results/sim/`` re-made and checked.

The simulator's families run again give the committed trajectories and metrics, and every
committed scenario folder holds the format, the claims and the physical validity its
readers rely on. They check the committed results, not the code alone, so a scenario
re-run must still pass them; run them alone with ``pytest -m reproduced``.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from optdesign.config import REPO_ROOT, load_toml
from optdesign.sim.admittance.runner import setup
from optdesign.sim.scenario import load_scenario

pytestmark = pytest.mark.reproduced

RESULTS = REPO_ROOT / "results" / "sim"
#: Every shipped scenario of the admittance family.
SHIPPED = sorted(p for p in (REPO_ROOT / "studies" / "sim").glob("*.toml")
                 if load_toml(p).get("family") == "admittance")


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
    setup = Setup(sc, tmp_path / sc.name)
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


@pytest.mark.parametrize("scenario", ["line_redundant", "line_decoupled", "self_rotation",
                                      "examination", "examination_ur5", "examination_ur5p1"])
def test_committed_torque_results_follow_the_format(scenario):
    """Committed torque results follow the format.

    Rule (results format): every committed results/sim/<scenario>/ of the torque family has a
    trajectory.npz with t (N,), q, dq, tau (N, n), x, x_des (N, 7) with unit quaternions,
    f_contact (N, 3), joint_names, all finite; and metrics.json whose claims carry claim,
    paper, ours, verdict ∈ {reproduced, not reproduced} and why.
    """
    import json

    from optdesign.config import REPO_ROOT
    from optdesign.sim.trajectory import read_trajectory

    folder = REPO_ROOT / "results" / "sim" / scenario
    tr = read_trajectory(folder / "trajectory.npz")
    N, n = tr["q"].shape
    assert tr["t"].shape == (N,) and np.all(np.diff(tr["t"]) > 0)
    for k in ("dq", "tau"):
        assert tr[k].shape == (N, n)
    for k in ("x", "x_des"):
        assert tr[k].shape == (N, 7)
        assert np.allclose(np.linalg.norm(tr[k][:, 3:], axis=1), 1.0)
    assert tr["f_contact"].shape == (N, 3) and len(tr["joint_names"]) == n
    for k, v in tr.items():
        if v.dtype.kind == "f":
            assert np.isfinite(v).all(), k
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["claims"]
    for c in metrics["claims"]:
        assert set(c) == {"claim", "paper", "ours", "verdict", "why"}
        assert c["verdict"] in ("reproduced", "not reproduced")
    assert (folder / "report.md").exists()


def test_shipped_results_state_the_thesis_findings():
    """Rule: the shipped results hold the Table 5.1 and 6.1/6.2 claims with verdicts."""
    for name in ("cooperative_translational", "cooperative_sing_through", "cooperative_sing_near"):
        m = json.loads((REPO_ROOT / "results/sim" / name / "metrics.json").read_text())
        assert m["claims"] and all(c["verdict"] in ("reproduced", "not reproduced")
                                   for c in m["claims"])


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_results_stay_inside_the_joint_limits(path):
    """Rule (physical validity): shipped cooperative results stay inside the joint limits.

    Every case's committed metrics.json reports no joint-limit violation and its stored q
    lies inside the limits; a case that hit a stop has its claims void (none of the shipped
    ones does).
    """
    folder = REPO_ROOT / "results" / "sim" / path.stem
    m = json.loads((folder / "metrics.json").read_text())
    robot = setup(load_scenario(path.stem))[0]
    for name, case in m["cases"].items():
        assert case["joint_limit_violation_deg"] == 0.0, name
        assert "joint_limit_hits" in case, f"{name}: results older than the joint stops"
        for h in case["joint_limit_hits"]:
            assert any(name in c["why"] and h["joint"] in c["why"]
                       and c["verdict"] == "not reproduced" for c in m["claims"]), name
    for f in [folder / "trajectory.npz", *sorted(folder.glob("cases/*/trajectory.npz"))]:
        with np.load(f) as z:
            q = z["q"].astype(float)
        tol = 1e-6                                      # float32 storage
        assert np.all(q >= robot.lower - tol) and np.all(q <= robot.upper + tol), f


def test_the_committed_plants_keep_each_mesh_once():
    """The committed plants keep each mesh once.

    Rule: the torque scenarios' plants read their meshes from one store beside them
    (``results/sim/meshes``), each file once and named by its content, and every mesh a
    plant names is there.
    """
    import hashlib
    import re

    store = RESULTS / "meshes"
    digests = [hashlib.sha256(p.read_bytes()).hexdigest() for p in store.iterdir()]
    assert len(set(digests)) == len(digests)
    for p, dig in zip(store.iterdir(), digests, strict=True):
        assert p.stem.endswith(dig[:12]), p.name
    for scene in RESULTS.glob("*/plant/*_scene.xml"):
        assert not (scene.parent / "meshes").exists(), scene.parent
        text = scene.read_text()
        assert 'meshdir="../../meshes"' in text, scene
        for name in re.findall(r'file="([^"]+)"', text):
            assert (store / name).is_file(), (scene, name)
