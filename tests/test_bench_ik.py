"""Smoke tests of ``optdesign bench ik`` (tiny sizes) and of its success verification.

The rtb reference is a benchmark-only dependency: ``test_bench_ik_smoke_with_rtb`` is
SKIPPED when roboticstoolbox-python is not importable here. That skip is for this smoke test
only; the benchmark itself refuses to run without its reference (see
``test_missing_reference_is_an_error``).
"""

import importlib.util
import json

import numpy as np
import pytest

from optdesign.bench import ik as bench_ik
from optdesign.bench.rtb_reference import locate_python
from optdesign.cli import main
from optdesign.errors import OptdesignError
from optdesign.robots import load_robot
from optdesign.robots.transforms import rot_x

HAVE_RTB = importlib.util.find_spec("roboticstoolbox") is not None


def test_rotation_angle_is_accurate_near_zero():
    """The log-map angle keeps its digits at 1e-10 rad, where an arccos would give 0."""
    for a in (1e-12, 1e-10, 1e-3, 3.0):
        assert bench_ik.rotation_angle(rot_x(a)[:3, :3]) == pytest.approx(a, rel=1e-6)


def test_verify_counts_only_claims_that_fk_confirms(rng):
    """A success counts only if claimed, reproduced by FK to 1e-9 and within the limits."""
    robot = load_robot("panda")
    q = robot.random_configurations(4, rng)
    T = np.array([robot.fk(x) for x in q])
    q_ret = q.copy()
    q_ret[1, 0] += 1e-6  # pose off by ~1e-7
    q_ret[2, 3] = robot.upper[3] + 1e-3  # out of limits
    v = bench_ik.verify(robot, T, q_ret, claimed=np.array([True, True, True, False]))
    assert v["success"].tolist() == [True, False, False, False]
    assert v["pos_err"][0] < 1e-12 and v["rot_err"][0] < 1e-12
    assert not v["in_limits"][2]


def _run(tmp_path, *extra):
    rc = main(["bench", "ik", "--quick", "--out", str(tmp_path), "--robots", "ur5",
               "--targets", "12", "--repeats", "1", *extra])
    assert rc == 0
    return json.loads((tmp_path / "ik.json").read_text()), (tmp_path / "ik.md").read_text()


def test_bench_ik_smoke_ours_only(tmp_path):
    """The harness runs our engine, writes ik.md / ik.json, and our claims survive FK."""
    data, md = _run(tmp_path, "--skip-rtb")
    assert "reference was not run" in md and "quick mode" in md
    rows = data["robots"][0]["rows"]
    assert rows[0]["key"] == "ours" and not any("mode" in r for r in rows)
    run = rows[0]["runs"][0]
    assert run["false_successes"] == 0
    assert run["success_verified"] == run["success_reported"] > 0.5
    assert run["seconds"] > 0


@pytest.mark.skipif(not HAVE_RTB, reason="SMOKE-TEST-ONLY SKIP: roboticstoolbox-python not "
                    "installed (benchmark extra); `bench ik` itself requires it")
def test_bench_ik_smoke_with_rtb(tmp_path):
    """With rtb: same kinematics (FK to 1e-9) and every rtb variant measured and verified."""
    data, md = _run(tmp_path, "--rtb-workers", "1")
    rec = data["robots"][0]
    assert rec["fk_check_max_abs_diff"] < 1e-9
    keys = [r["key"] for r in rec["rows"]]
    assert "rtb_restarts" in keys and "rtb_seeds" in keys
    assert all(r["runs"][0]["false_successes"] == 0 for r in rec["rows"] if "mode" in r)
    assert "ratio" in md


def test_missing_reference_is_an_error(tmp_path):
    """No rtb interpreter: the package's own error naming how to install it, no fallback."""
    with pytest.raises(OptdesignError, match="not an executable"):
        locate_python(str(tmp_path / "no-python"))
    if not HAVE_RTB:
        with pytest.raises(OptdesignError, match="pip install roboticstoolbox-python"):
            locate_python(None)
    rc = main(["bench", "ik", "--out", str(tmp_path), "--rtb-python", str(tmp_path / "x")])
    assert rc == 2 and not (tmp_path / "ik.md").exists()
