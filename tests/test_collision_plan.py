"""Collision verification: exact check vs proxy, planned transitions, bad input."""

import json
import math

import numpy as np
import pytest

from optdesign import load_patient, load_robot
from optdesign.cli import main
from optdesign.collision import (
    CheckSettings,
    CollisionChecker,
    build_robot_geometry,
    build_scene,
    verify_design,
)
from optdesign.collision import geometry as geo
from optdesign.collision import meshes as ms
from optdesign.collision.checks import CATEGORIES
from optdesign.collision.paths import densify, joint_path
from optdesign.collision.plan import plan_many, plan_motion
from optdesign.errors import InputError

DESIGN = {"x_G": 0.0, "y_G": 0.0, "z_G": 0.1, "beta": 0.0}
FOLDED = np.array([0.0, -np.pi / 2, 2.8, 0.0, 0.0, 0.0])  # wrist folded into the upper arm
#: Two free UR5 configurations whose straight joint path sweeps the wrist through the upper
#: arm (joint 4 from -2 to +2 rad about the folded posture).
QA = FOLDED + np.array([0.0, 0.0, 0.0, -2.0, 0.0, 0.0])
QB = FOLDED + np.array([0.0, 0.0, 0.0, 2.0, 0.0, 0.0])
FAR = np.array([5.0, 5.0, 0.0])  # the patient out of reach: only self-collisions remain
ONE = dict(structural_samples=16, workers=1)


@pytest.fixture(scope="module")
def patient():
    return load_patient("average")


@pytest.fixture(scope="module")
def far_checker(patient):
    robot = load_robot("ur5", DESIGN)
    return CollisionChecker(build_robot_geometry(robot, CheckSettings(**ONE)),
                            build_scene(patient, FAR))


def test_overlapping_non_adjacent_links_are_rejected_although_the_obstacle_proxy_passes(
        patient):
    """Rule: two non-adjacent links overlapping make the target not free in the exact check.

    The folded UR5 (wrist inside the upper arm) with the patient out of reach: the exact
    FCL check reports a self contact between two non-adjacent bodies and the verdict is
    "not collision-free", while the sphere proxy's chest and table terms
    (``optdesign.clearance.spheres``) clear it by far more than the 30 mm requirement —
    they cannot see a self-collision, so the exact check must judge.
    """
    from optdesign.clearance.settings import ClearanceSettings
    from optdesign.clearance.spheres import ClearanceProxy

    robot = load_robot("ur5", DESIGN)
    rep = verify_design(robot, patient, FAR, FOLDED[None], ["A"], settings=CheckSettings(**ONE))
    r = rep.configurations[0]
    assert r.categories["self"].in_contact and not rep.configurations_free
    c = r.categories["self"].first_contact
    names = [b[0] for b in rep.bodies]
    assert abs(names.index(c.body_a) - names.index(c.body_b)) > 1  # not adjacent
    assert not rep.collision_free
    proxy = ClearanceProxy("ur5", patient, ClearanceSettings(0.03))
    cl = proxy.evaluate(robot.design, FAR, FOLDED[None])
    assert cl.chest[0] > 0.03 and cl.table[0] > 0.03


def test_link_near_the_chest_passes_the_exact_check_but_not_the_proxy(patient):
    """Rule: the proxy is conservative the other way: it can reject what the meshes clear.

    A UR5 posture placed ~15 mm above the chest (FCL on the convex covers of the meshes,
    links and bracket): no contact in the exact check. The proxy's spheres contain that
    model, so their chest clearance is smaller; with a requirement between the two (same
    for arm and bracket) the proxy rejects the posture (margin < 0) although the exact
    clearance meets it.
    """
    from optdesign.clearance.settings import ClearanceSettings
    from optdesign.clearance.spheres import ClearanceProxy

    robot = load_robot("ur5", DESIGN)
    q = np.array([0.3, -1.2, 1.4, -1.5, -1.4, 0.2])
    settings = CheckSettings(**ONE)
    geometry = build_robot_geometry(robot, settings)
    y_mid = 0.5 * sum(patient.torso_y_range)
    p_s = robot.fk(q)[:3, 3] + np.array([0.0, -y_mid, -0.3])
    for _ in range(4):  # move the chest up until the robot is 15 mm above it
        cats = CollisionChecker(geometry, build_scene(patient, p_s)).check_groups([q[None]])[0]
        p_s = p_s + np.array([0.0, 0.0, cats["patient"].clearance - 0.015])
    cats = CollisionChecker(geometry, build_scene(patient, p_s)).check_groups([q[None]])[0]
    exact = cats["patient"].clearance
    assert 0.005 < exact < 0.025
    assert not any(cats[k].in_contact for k in ("patient", "table", "self"))
    import dataclasses

    # the chest/table terms only (a self-collision term, where the proxy has one, is off)
    off = ({"self_clearance": None} if "self_clearance" in
           {f.name for f in dataclasses.fields(ClearanceSettings)} else {})
    sphere = ClearanceProxy("ur5", patient, ClearanceSettings(0.0, **off)).evaluate(
        robot.design, p_s, q[None]).chest[0]
    assert sphere < exact - 1e-3
    req = 0.5 * (sphere + exact)
    proxy = ClearanceProxy("ur5", patient, ClearanceSettings(req, bracket_clearance=req, **off))
    assert proxy.evaluate(robot.design, p_s, q[None]).margin[0] < 0 < exact - req


def test_planned_path_is_collision_free_at_the_check_resolution(far_checker):
    """Rule: a planned path joins its ends and is contact-free at every checked sample.

    The straight joint path between the two ends is in contact (premise); the planned
    waypoints, densified at joint_step (≤ 1° per joint), are checked again by the full
    clearance walk in every category.
    """
    step = far_checker.geometry.settings.joint_step
    assert not far_checker.segment_free(joint_path(QA, QB, step))
    r = plan_motion(far_checker, QA, QB, CheckSettings(**ONE), seed=3)
    assert r.solved and r.status == "exact" and r.checks > 0
    np.testing.assert_array_equal(r.waypoints[[0, -1]], np.stack([QA, QB]))
    P, _ = densify(r.waypoints, step)
    assert np.abs(np.diff(P, axis=0)).max() <= step + 1e-12
    res = far_checker.check_groups([P])[0]
    assert not any(res[c].in_contact for c in CATEGORIES)
    assert res["self"].clearance > 0


def test_planner_result_repeats_with_its_seed(far_checker):
    """Rule: the same query with the same seed gives the same path, in any process.

    Planned twice in this process and once in a forked worker (plan_many, 2 workers):
    identical waypoints.
    """
    s = CheckSettings(**ONE)
    a = plan_motion(far_checker, QA, QB, s, seed=3)
    b = plan_motion(far_checker, QA, QB, s, seed=3)
    assert a.solved and np.array_equal(a.waypoints, b.waypoints)
    c, _ = plan_many(far_checker, [(QA, QB, 3), (QB, QA, 4)],
                     CheckSettings(**{**ONE, "workers": 2}))
    assert np.array_equal(a.waypoints, c.waypoints)


def test_planner_time_out_gives_a_recorded_verdict(patient, far_checker):
    """Rule: a planner time-out is a recorded status, never an exception.

    With a budget of one motion check the query stops with ``timeout``; in verify_design
    the transition whose straight move is in contact is recorded as ``timeout`` with the
    query listed, and the report still serialises. With the planning budget spent before
    any query, the transition is ``timeout`` too, saying so.
    """
    tight = CheckSettings(**{**ONE, "plan_checks": 1})
    r = plan_motion(far_checker, QA, QB, tight, seed=3)
    assert r.status == "timeout" and not r.solved and len(r.waypoints) == 0
    robot = load_robot("ur5", DESIGN)
    qb = FOLDED + np.array([0.0, 0.0, 0.0, 2.0, 0.5, 0.0])  # its 1 cm lift is free
    rep = verify_design(robot, patient, FAR, np.stack([QA, qb]), ["A", "B"], lift=0.01,
                        settings=tight)
    (t,) = rep.transitions
    assert rep.ends[0].usable and rep.ends[1].usable
    assert t.status == "timeout" and t.kind == "planned" and not rep.collision_free
    assert rep.queries and rep.queries[0][3].status == "timeout"
    assert "timeout" in json.dumps(rep.to_dict())
    spent = CheckSettings(**{**ONE, "plan_budget": 1e-9})  # no query may start
    rep = verify_design(robot, patient, FAR, np.stack([QA, qb]), ["A", "B"], lift=0.01,
                        settings=spent)
    (t,) = rep.transitions
    assert t.status == "timeout" and "planning budget spent" in t.note and not rep.queries


def test_invalid_end_is_a_recorded_verdict_not_a_planning_query(patient):
    """Rule: a target in contact fails its transitions with the reason, unplanned."""
    robot = load_robot("ur5", DESIGN)
    rep = verify_design(robot, patient, FAR, np.stack([QA, FOLDED]), ["A", "F"],
                        settings=CheckSettings(**ONE))
    (t,) = rep.transitions
    assert t.status == "failed" and "contact at the target" in t.note and not rep.queries


def test_missing_mesh_gives_a_clear_input_error(monkeypatch, tmp_path, capsys):
    """Rule: a missing collision mesh is an InputError naming the link and the file.

    Through the CLI it is one line on stderr and exit status 2.
    """
    missing = tmp_path / "no_such_wrist.stl"
    with pytest.raises(InputError, match="wrist_1_link is missing"):
        ms.load_mesh(missing, "wrist_1_link")
    real = geo.link_meshes

    def broken(robot):
        out = real(robot)
        return [m if m.link != "wrist_1_link" else type(m)(m.link, missing, m.frame, m.offset)
                for m in out]

    monkeypatch.setattr(geo, "link_meshes", broken)
    with pytest.raises(InputError, match=str(missing)):
        build_robot_geometry(load_robot("ur5", DESIGN))
    rec = {"robot": "ur5", "design": {}, "p_s": [0.5, 0.2, 0.0], "patient": "average",
           "points": [{"name": "E1", "q": list(QA)}]}
    (tmp_path / "ur5.json").write_text(json.dumps(rec))
    assert main(["collide", str(tmp_path), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "collision mesh of link wrist_1_link is missing" in err[0]


def test_settings_reject_a_bad_planner_budget():
    """Rule: planner settings are validated with the field named."""
    with pytest.raises(InputError, match="plan_checks"):
        CheckSettings(plan_checks=0)
    with pytest.raises(InputError, match="plan_time"):
        CheckSettings(plan_time=-1.0)
    assert math.isclose(CheckSettings().contact_length, 0.0)


def test_full_turn_joints_are_wrapped_to_the_same_pose_before_the_moves(patient):
    """Rule: transitions join the targets with full-turn joints wrapped into [−π, π).

    q and q + 2π on a ±2π joint are the same pose (same probe pose, same target verdict);
    the move between the wrapped configurations does not unwind the turn, the move between
    the stored values does (its joint-space length is longer by the turn).
    """
    from optdesign.collision.verify import wrap_full_turns

    robot = load_robot("ur5", DESIGN)
    home = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
    qb = home + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 2 * np.pi - 0.3])
    W = wrap_full_turns(robot, np.stack([home, qb]))
    assert np.all((W >= -np.pi) & (W < np.pi))
    np.testing.assert_allclose(robot.fk(W[1]), robot.fk(qb), atol=1e-12)
    p_s = robot.fk(home)[:3, 3] + np.array([0.0, 0.2, 0.0])
    reps = [verify_design(robot, patient, p_s, np.stack([home, qb]), ["A", "B"],
                          settings=CheckSettings(**ONE, wrap_full_turns=w)) for w in (True, False)]
    for k in range(2):
        assert (reps[0].configurations[k].categories["self"].clearance
                == pytest.approx(reps[1].configurations[k].categories["self"].clearance))
    np.testing.assert_array_equal(reps[0].configurations[1].q, qb)  # reported as stored
    wrapped, stored = (r.transitions[0] for r in reps)
    assert wrapped.free and wrapped.kind == "straight"
    expected = math.hypot(0.2, 2 * np.pi - 0.3) - math.hypot(0.2, 0.3)  # moves only
    assert stored.length - wrapped.length == pytest.approx(expected, abs=0.01)


def test_study_requirement_is_read_and_reported_per_target(tmp_path, patient):
    """Rule: a results folder's [clearance] requirement is checked on the FCL clearances.

    Links and bracket are measured separately (the probe exempt); a target meets it when
    both clear their requirement; no [clearance] table: not reported.
    """
    from optdesign.collision.results import study_requirement

    (tmp_path / "study.toml").write_text("[clearance]\nmin_clearance = 0.03\n"
                                         "bracket_clearance = 0.0\n")
    req = study_requirement(tmp_path)
    assert req["arm"] == 0.03 and req["bracket"] == 0.0 and req["obstacles"] == ["chest",
                                                                               "table"]
    assert study_requirement(tmp_path / "nothing") is None
    robot = load_robot("ur5", DESIGN)
    home = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
    p_s = robot.fk(home)[:3, 3] + np.array([0.0, 0.2, 0.0])  # probe face on the skin
    for arm, met in ((0.03, True), (5.0, False)):
        rep = verify_design(robot, patient, p_s, home[None], ["A"], settings=CheckSettings(
            **ONE), requirement={**req, "arm": arm})
        r = rep.configurations[0]
        assert r.arm_clearance > 0.03 and r.bracket_clearance > 0
        assert r.meets(rep.requirement) is met and rep.meeting_requirement() == int(met)
    assert verify_design(robot, patient, p_s, home[None], ["A"], settings=CheckSettings(
        **ONE)).configurations[0].meets(None) is None
