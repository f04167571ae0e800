"""Lifts off the skin (``collision/paths.lifts``): along −z_p, or turned towards the vertical.

The turn is for configurations where the arm cannot pull the probe back along its axis.
"""

import json
from pathlib import Path

import numpy as np

from optdesign import load_robot
from optdesign.collision.paths import LIFT_TURNS, lift_directions, lifts
from optdesign.collision.settings import CheckSettings
from optdesign.kinematics.numeric import tip_poses

#: A buildable UR5 design of the default study's problem and its 21 target configurations
#: (a fixture: the committed results change with the search, this rule does not).
CLEARANCE_UR5 = Path(__file__).parent / "fixtures" / "ur5_buildable_design.json"


def test_lift_directions_turn_from_the_pull_back_to_the_vertical():
    """Rule: lift directions go from −z_p to +z_0, unit, monotone, in the plane of the two.

    Each entry is turned further from −z_p than the one before.
    """
    rng = np.random.default_rng(3)
    from scipy.spatial.transform import Rotation

    T = np.tile(np.eye(4), (5, 1, 1))
    T[:, :3, :3] = Rotation.random(5, random_state=rng).as_matrix()
    D = lift_directions(T)
    assert D.shape == (len(LIFT_TURNS), 5, 3)
    np.testing.assert_allclose(np.linalg.norm(D, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(D[0], -T[:, :3, 2], atol=1e-12)
    np.testing.assert_allclose(D[-1], np.tile([0.0, 0.0, 1.0], (5, 1)), atol=1e-12)
    angle = np.arccos(np.clip(np.einsum("jnk,nk->jn", D, -T[:, :3, 2]), -1, 1))
    assert (np.diff(angle, axis=0) > 0).all()
    normal = np.cross(-T[:, :3, 2], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(np.einsum("jnk,nk->jn", D, normal), 0.0, atol=1e-12)


def test_a_lift_the_arm_cannot_pull_back_along_its_axis_is_turned_towards_the_vertical():
    """Rule: an untrackable −z_p pull-back is turned towards the vertical, and says so.

    P4 of a buildable UR5 design (the fixture) sits at κ = κ̃ at the edge of the reach (not even
    10 mm of pull-back). C then ends ``lift`` away along the turned direction with the
    orientation unchanged; a lift that −z_p can follow (E1) stays along −z_p.
    """
    rec = json.loads(CLEARANCE_UR5.read_text())
    design = {k: v for k, v in rec["design"].items() if not k.endswith("_s")}
    robot = load_robot("ur5", design)
    by_name = {p["name"]: np.array(p["q"]) for p in rec["points"]}
    Q = np.stack([by_name["P4"], by_name["E1"]])
    settings = CheckSettings()
    out = lifts(robot, Q, 0.05, settings)
    p4, e1 = out
    assert p4.ok and p4.turn > 0.0 and "the −z_p lift stops at 0 of 50 mm" in p4.note
    assert e1.ok and e1.turn == 0.0 and e1.note == ""
    T = tip_poses(robot.geometry, np.stack([Q[0], p4.top, Q[1], e1.top]))
    np.testing.assert_allclose(T[1, :3, 3] - T[0, :3, 3], 0.05 * p4.direction, atol=2e-4)
    np.testing.assert_allclose(T[1, :3, :3], T[0, :3, :3], atol=2e-3)
    np.testing.assert_allclose(T[3, :3, 3] - T[2, :3, 3], -0.05 * T[2, :3, 2], atol=2e-4)
    for lift in out:  # densified: the check resolution holds on every lift
        assert np.abs(np.diff(lift.Q, axis=0)).max() <= settings.joint_step + 1e-12


#: A UR5 design with the probe held 80 mm from its face, where E4's −z_p pull-back cannot be
#: tracked, its vertical lift is in contact and a lift turned a third of the way is free.
HOLDER_UR5 = Path(__file__).parent / "fixtures" / "ur5_holder_lift.json"


def test_the_verification_lifts_an_end_as_the_exact_judge_does(tmp_path):
    """Rule: the verification's end and the exact judge's lift check take the same lift.

    At E4 of the fixture the lift followed furthest (vertical) touches the upper arm with the
    probe; a partial free lift (a third of the way to the vertical) serves before it, in the
    verification's ends as in :func:`usable_lift`, so a design the judge passes as liftable
    is not failed by ``optdesign collide``.
    """
    from optdesign import load_patient
    from optdesign.collision.checks import CollisionChecker
    from optdesign.collision.geometry import build_robot_geometry
    from optdesign.collision.scene import build_scene
    from optdesign.collision.verify import usable_lift, verify_design
    from optdesign.config import resolve_data_file

    rec = json.loads(HOLDER_UR5.read_text())
    arm = tmp_path / "ur5.toml"
    text = resolve_data_file("ur5", "robots").read_text()
    assert "contact_offset = 0.04" in text
    arm.write_text(text.replace("contact_offset = 0.04",
                                f"contact_offset = {rec['contact_offset']}"))
    design = {k: v for k, v in rec["design"].items() if not k.endswith("_s")}
    p_s = np.array([rec["design"][k] for k in ("x_s", "y_s", "z_s")])
    robot = load_robot(arm, design)
    patient = load_patient(rec["patient"])
    Q = np.array([p["q"] for p in rec["points"]])
    names = [p["name"] for p in rec["points"]]
    settings = CheckSettings()
    checker = CollisionChecker(build_robot_geometry(robot, settings), build_scene(patient, p_s))
    judged = usable_lift(checker, robot, Q[0], 0.05, settings)
    assert judged is not None and 0.0 < judged.turn < 1.0
    report = verify_design(robot, patient, p_s, Q, names, settings=settings, plan=False)
    e4 = report.ends[0]
    assert e4.name == "E4" and e4.usable, e4.reason
    assert "vertical lift is in contact" in e4.reason
