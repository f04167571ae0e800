"""Joint position limits in the admittance simulator: mechanical stops."""

import math

import numpy as np
import pytest

from optdesign.config import REPO_ROOT
from optdesign.robots import load_robot
from optdesign.sim.admittance import fixtures as fx
from optdesign.sim.admittance.simulate import Inversion, Law, Operator, limit_hits, simulate
from optdesign.sim.runner import run_scenario

VLIM = np.radians([57.0, 57.0, 114.0, 360.0, 360.0, 360.0])


def _spin_into_w3_stop(sign):
    """Rotate about the flange axis (pure W3 motion) from 10° before W3's stop, towards it."""
    robot = load_robot("pa10")
    w3 = robot.upper[5] if sign > 0 else robot.lower[5]
    q0 = np.array([0.0, math.radians(15), math.radians(100), 0.0, math.radians(-25),
                   w3 - sign * math.radians(10)])
    T0 = robot.flange_pose(q0)
    f = fx.rotate_about_axis(T0[:3, 3], T0[:3, :3], sign * T0[:3, 2])
    op = Operator(push=2.0, period=1000.0, phase=math.pi / 2, force_noise=0.0,
                  torque_noise=0.0, hold=0.0)
    tr = simulate(robot, robot.geometry.flange, q0, f, Law(compensation="autonomous"),
                  Inversion(method="adjoint"), op, 4.0, VLIM)
    return robot, tr


@pytest.mark.parametrize("sign", [1, -1], ids=["upper", "lower"])
def test_a_joint_driven_into_its_limit_stops_there(sign):
    """Rule (mechanical stops): q stays in [lower, upper] at every step.

    The joint that the command drives into its limit stops exactly there with zero velocity,
    and the run reports the hit (joint, side, first time).
    """
    robot, tr = _spin_into_w3_stop(sign)
    assert np.all(tr.q >= robot.lower) and np.all(tr.q <= robot.upper)
    stop = robot.upper[5] if sign > 0 else robot.lower[5]
    at = ((tr.at_limit >> 10) & 3) != 0
    assert at.any() and not at[0]                     # it starts free and reaches the stop
    k = int(np.flatnonzero(at)[0])
    assert np.all(tr.q[at, 5] == stop)               # clamped to the limit, not beyond
    assert np.all(tr.dq[k + 1:, 5] == 0.0)           # the command keeps pushing: it stays
    hits = limit_hits(tr)
    assert [h["joint"] for h in hits] == ["W3"]
    assert hits[0]["side"] == ("upper" if sign > 0 else "lower")
    assert hits[0]["first_time_s"] == pytest.approx(tr.t[k])
    assert 0.5 < tr.t[k] < 2.0                       # 10° at ≈ 11.5°/s


def test_claims_resting_on_a_stopped_run_are_not_reproduced(tmp_path):
    """Rule (claims): a claim whose run stopped at a joint limit is "not reproduced".

    Its "why" names the joint (the former rotational setup: W3 starts near 180° and stops).
    """
    src = (REPO_ROOT / "studies/sim/cooperative_rotational.toml").read_text()
    start = src.index("rotation = [[-0.04")
    end = src.index("axes = ", start)
    src = src[:start] + "rpy_deg = [0.0, 135.0, 0.0]\n" + src[end:]
    src = src.replace("position_mm = [-486.4, 3.2, 260.3]", "position_mm = [550.0, 0.0, 300.0]")
    src = src.replace("q0_deg = [-0.4, -4.7, -111.2, -0.5, -108.4, -1.3]",
                      "q0_deg = [0.0, 30.0, 90.0, 0.0, 45.0, 0.0]")
    src = src.replace("duration_s = 60.0", "duration_s = 15.0")
    p = tmp_path / "cooperative_stopped.toml"
    p.write_text(src)
    m = run_scenario(p, tmp_path / "out")
    assert all(c["joint_limit_hits"] for c in m["cases"].values())
    assert all(c["joint_limit_violation_deg"] == 0.0 for c in m["cases"].values())
    table = [c for c in m["claims"] if "Table 5.2" in c["claim"]]
    assert table and all(c["verdict"] == "not reproduced" and "joint limit" in c["why"]
                         and "W3" in c["why"] for c in table)
