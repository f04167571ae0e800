"""Collision verification: geometry, FCL distances, checks, paths, inputs, CLI."""

import json
import math

import fcl
import numpy as np
import pytest
import trimesh

from optdesign import load_patient, load_robot
from optdesign.cli import main
from optdesign.collision import (
    CheckSettings,
    CollisionChecker,
    build_robot_geometry,
    build_scene,
    verify_design,
)
from optdesign.collision import meshes as ms
from optdesign.collision.paths import PHASES, joint_path, lifted_paths
from optdesign.collision.report import robot_markdown
from optdesign.collision.urdf_links import (
    URDF_CHAINS,
    _collision_meshes,
    link_meshes,
    offset_spread,
    reference_link_poses,
)
from optdesign.errors import InputError
from optdesign.kinematics.numeric import chain_frames
from optdesign.results_format import read_design_record as read_record

HOME = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])  # UR5, z_p down
FOLDED = np.array([0.0, -np.pi / 2, 2.8, 0.0, 0.0, 0.0])  # UR5 wrist folded into upper arm
FAR = np.array([5.0, 5.0, 0.0])  # a p_s that puts the patient out of reach
ONE = dict(structural_samples=16, workers=1)


@pytest.fixture(scope="module")
def patient():
    return load_patient("average")


def _fcl_distance(a, Ta, b, Tb):
    oa = fcl.CollisionObject(a, fcl.Transform(Ta[:3, :3], Ta[:3, 3]))
    ob = fcl.CollisionObject(b, fcl.Transform(Tb[:3, :3], Tb[:3, 3]))
    return fcl.distance(oa, ob, fcl.DistanceRequest(), fcl.DistanceResult())


def test_two_boxes_at_a_known_distance_give_the_analytic_fcl_distance():
    """Rule: FCL distance of boxes equals the analytic gap, as primitives and as Convex."""
    a, b = ms.box((0.2, 0.4, 0.1)), ms.box((0.3, 0.1, 0.1))
    Ta, Tb = np.eye(4), np.eye(4)
    Tb[:3, 3] = (0.1 + 0.15 + 0.07, 0.0, 0.0)  # faces 0.07 m apart along x
    for shape_a, shape_b in ((a, b), (ms.convex(a.vertices), ms.convex(b.vertices))):
        d = _fcl_distance(shape_a.fcl_geometry(), Ta, shape_b.fcl_geometry(), Tb)
        assert abs(d - 0.07) < 1e-9
    # Box b turned 45° about z and moved so that its nearest edge is 0.05 m from a's face.
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    Tb[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    half_diag = math.hypot(0.15, 0.05) * math.cos(math.pi / 4 - math.atan2(0.05, 0.15))
    Tb[:3, 3] = (0.1 + half_diag + 0.05, 0.0, 0.0)
    d = _fcl_distance(a.fcl_geometry(), Ta, b.fcl_geometry(), Tb)
    assert abs(d - 0.05) < 1e-9


def test_bounding_spheres_contain_their_shapes():
    """Rule: every part's bounding sphere contains all its vertices (prefilter is sound)."""
    for name in ("ur5", "ur5p1", "panda", "panda_axis", "pa10"):
        g = build_robot_geometry(load_robot(name))
        for p in g.parts:
            d = np.linalg.norm(p.shape.vertices - p.shape.centre, axis=1)
            assert d.max() <= p.shape.radius + 1e-12, p.name


def test_convex_cover_contains_the_mesh_surface():
    """Rule: the union of the slab hulls contains the link mesh (conservative clearances).

    Checked on every vertex and on 3000 points sampled on the triangles (which cross the
    cutting planes).
    """
    for lm in link_meshes(load_robot("ur5")):
        mesh = ms.load_mesh(lm.mesh)
        pieces = ms.convex_pieces(mesh, CheckSettings().max_aspect)
        pts = np.vstack([mesh.vertices, trimesh.sample.sample_surface(mesh, 3000, seed=1)[0]])
        inside = np.zeros(len(pts), dtype=bool)
        for p in pieces:
            h = trimesh.Trimesh(p.vertices, p.faces)
            # inside or on a convex hull: behind every face plane
            n, o = h.face_normals, h.triangles[:, 0]
            inside |= (((pts[:, None] - o[None]) * n[None]).sum(-1) <= 1e-9).all(1)
        assert inside.all(), lm.link


def test_excluded_structural_pairs_touch_in_every_configuration(patient, rng):
    """Rule: besides adjacent bodies, only pairs touching in every configuration are excluded.

    PA10: the segments meeting at its zero-length elbow and wrist links.
    """
    robot = load_robot("pa10")
    checker = CollisionChecker(build_robot_geometry(robot, CheckSettings(**ONE)),
                               build_scene(patient, FAR))
    structural = [(a, b) for a, b, r in checker.excluded if r != "adjacent"]
    assert structural == [("S2", "W1"), ("W1", "W3")]
    probe = CollisionChecker(build_robot_geometry(robot, CheckSettings(structural_samples=0)),
                             build_scene(patient, FAR))
    for q in robot.random_configurations(20, rng):
        F = chain_frames(robot.geometry, q)
        for pair in structural:
            ks = [k for k in range(len(probe.pairs["self"]))
                  if probe.pair_bodies("self", k) == pair]
            assert min(probe.distance("self", k, F) for k in ks) <= 0


@pytest.mark.parametrize("name, tol", [("ur5", 1e-3), ("ur5p1", 1e-3), ("panda", 1e-9),
                                       ("panda_axis", 1e-9)])
def test_urdf_link_frame_to_dh_frame_transform_is_constant(name, tol, rng):
    """Rule: X_k = (T_0k^DH)⁻¹ T_0,link^URDF does not depend on q.

    UR5 within 1 mm (the paper's rounded DH lengths, paper 001 Table 1), Panda to 1e-9; orientation
    to 1e-9 rad for both.
    """
    robot = load_robot(name)
    dp, dr = offset_spread(robot, URDF_CHAINS[name], robot.random_configurations(30, rng))
    assert dp < tol and dr < 1e-9, (dp, dr)


@pytest.mark.parametrize("name, tol", [("ur5", 1e-3), ("panda", 1e-9), ("panda_axis", 1e-9)])
def test_link_mesh_vertices_follow_forward_kinematics(name, tol, rng):
    """Rule: a mesh vertex placed on our DH frame lands where the URDF puts it, at every q."""
    robot = load_robot(name)
    chain = URDF_CHAINS[name]
    g = build_robot_geometry(robot, CheckSettings(link_shapes="mesh"))
    meshes = _collision_meshes(chain.urdf)
    by_link = {p.name: p for p in g.parts}
    for q in robot.random_configurations(10, rng):
        F = chain_frames(robot.geometry, q)
        ref = reference_link_poses(chain, q)
        for link, T_link in zip(chain.links, ref, strict=True):
            part = by_link[link]
            v = part.shape.vertices[:: max(1, len(part.shape.vertices) // 7)]
            P = F[part.frame] @ part.offset
            ours = v @ P[:3, :3].T + P[:3, 3]
            T = T_link @ meshes[link][1]
            theirs = v @ T[:3, :3].T + T[:3, 3]
            assert np.abs(ours - theirs).max() < tol, link


def _one(robot, patient, p_s, q, **kw):
    rep = verify_design(robot, patient, p_s, np.asarray(q)[None], ["A"],
                        settings=CheckSettings(**{**ONE, **kw}))
    return rep.configurations[0].categories


def test_configuration_placed_to_intersect_the_patient_is_detected(patient):
    """Rule: a link crossing the chest is a robot–patient contact naming that link."""
    robot = load_robot("ur5")
    q = np.array([0.3, -1.2, 1.4, -1.5, -1.4, 0.2])
    F = chain_frames(robot.geometry, q)
    mid = 0.5 * (F[3, :3, 3] + F[4, :3, 3])  # middle of the forearm (frames 3 → 4)
    b = patient.semi_axis_vertical
    y_mid = 0.5 * sum(patient.torso_y_range)
    p_s = mid + np.array([0.0, -y_mid, b])  # chest axis through the forearm
    cats = _one(robot, patient, p_s, q)
    assert cats["patient"].in_contact and cats["patient"].clearance < 0
    checker = CollisionChecker(build_robot_geometry(robot, CheckSettings(**ONE)),
                               build_scene(patient, p_s))
    touching = {checker.pair_bodies("patient", k)[0] for k in range(len(checker.pairs["patient"]))
                if checker.distance("patient", k, F) <= 0}
    assert "forearm_link" in touching
    assert not _one(robot, patient, FAR, q)["patient"].in_contact


def test_folded_configuration_is_detected_as_self_collision(patient):
    """Rule: the UR5 wrist folded into its upper arm is a self-contact of wrist or bracket.

    An independent FCL check on the raw URDF meshes placed by Pinocchio agrees.
    """
    robot = load_robot("ur5")
    cats = _one(robot, patient, FAR, FOLDED)
    assert cats["self"].in_contact
    hit = {cats["self"].first_contact.body_a, cats["self"].first_contact.body_b}
    assert hit & {"wrist_2_link", "wrist_3_link", "bracket"}
    chain = URDF_CHAINS["ur5"]
    meshes = _collision_meshes(chain.urdf)
    ref = reference_link_poses(chain, FOLDED)
    objs = {}
    for link, T in zip(chain.links, ref, strict=True):
        m = trimesh.load(str(meshes[link][0]), force="mesh")
        T = T @ meshes[link][1]
        objs[link] = fcl.CollisionObject(ms.mesh_shape(m).fcl_geometry(),
                                         fcl.Transform(T[:3, :3], T[:3, 3]))
    res = fcl.CollisionResult()
    assert fcl.collide(objs["upper_arm_link"], objs["wrist_2_link"], fcl.CollisionRequest(), res)
    assert not _one(robot, patient, FAR, HOME)["self"].in_contact


def test_probe_depth_is_reported_at_targets_but_not_judged(patient):
    """Rule: the probe meets the skin by the task: its depth is reported, not required.

    Face on the skin along the inward normal: depth ≈ 0 (the chest polyhedron lies inside
    the ellipse by < 0.1 mm). Pushed 2 cm in: depth ≈ 2 cm, and the target is still free
    (the bracket and the links clear the chest), with the probe named in the category.
    """
    robot = load_robot("ur5", {"x_G": 0.0, "y_G": 0.0, "z_G": 0.1, "beta": 0.0})
    T = robot.fk(HOME)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)
    p_s = T[:3, 3] + np.array([0.0, 0.2, 0.0])  # C on the top line of the chest, y_S = -0.2
    settings = CheckSettings(**ONE)
    for push, depth in ((0.0, 0.0), (0.02, 0.02)):
        rep = verify_design(robot, patient, p_s + np.array([0.0, 0.0, push]), HOME[None],
                            ["A"], settings=settings)
        r = rep.configurations[0]
        assert abs(r.probe_depth - depth) < 2e-4
        assert rep.configurations_free and rep.collision_free
        assert not any(r.categories[c].in_contact for c in ("patient", "table", "self"))
        if push:
            assert r.categories["probe"].first_contact.body_a == "probe"
    md = robot_markdown(rep)
    assert "probe depth" in md and "Reported only" in md


def _largest_step(checker, cat, F, surface=False):
    """Largest motion bound of one sample step over a category's pairs [m]."""
    return max((checker._motion(int(i), int(j), F, {}, surface).max()
                for i, j in checker.pairs[cat]), default=0.0)


def test_branch_and_bound_equals_brute_force_minimum(patient, rng):
    """Rule: a path's clearance per category is the brute-force minimum.

    Over every (sample, pair) FCL distance, to within the stated tolerance (plus one sample
    step's motion); the first contact is the first sample with a pair in contact.
    """
    from optdesign.collision.checks import CATEGORIES, clearance_tolerance

    robot = load_robot("panda", {"x_G": 0.02, "y_G": 0.07, "z_G": 0.15})
    scene = build_scene(patient, np.array([0.45, 0.0, -0.35]))
    checker = CollisionChecker(build_robot_geometry(robot, CheckSettings(**ONE)), scene)
    qa, qb = robot.random_configurations(2, rng)
    path = joint_path(qa, qb, math.radians(3.0))[:60]
    res = checker.check_groups([path])[0]
    F = chain_frames(robot.geometry, path)
    for cat in CATEGORIES:
        if not len(checker.pairs[cat]):
            continue
        d = np.array([[checker.distance(cat, k, f) for k in range(len(checker.pairs[cat]))]
                      for f in F])
        contact = (d <= 0).any()
        assert res[cat].in_contact == contact, cat
        if contact:
            first = int(np.flatnonzero((d <= 0).any(axis=1))[0])
            assert res[cat].first_contact.sample == first
        else:
            true, r = d.min(), res[cat].clearance
            step = _largest_step(checker, cat, F)
            assert true - 1e-12 <= r <= true + clearance_tolerance(r) + step, cat


def test_ur5_cover_walk_agrees_with_brute_force_on_the_meshes(patient):
    """Rule: with convex covers, contacts are exactly the meshes' contacts.

    Same first sample; and no mesh clearance lies below the reported one minus its
    tolerance (the covers make the reported clearance conservative).
    """
    from optdesign.collision.checks import CATEGORIES, clearance_tolerance

    robot = load_robot("ur5", {"x_G": 0.0, "y_G": 0.0, "z_G": 0.1, "beta": 0.0})
    scene = build_scene(patient, robot.fk(HOME)[:3, 3] + np.array([0.0, 0.2, 0.0]))
    fast = CollisionChecker(build_robot_geometry(robot, CheckSettings(**ONE)), scene)
    exact = CollisionChecker(build_robot_geometry(
        robot, CheckSettings(**ONE, link_shapes="mesh")), scene)
    paths = [joint_path(HOME, FOLDED, math.radians(2.0)),
             joint_path(HOME, HOME + np.array([0.6, -0.3, 0.4, 0.5, 0.3, 1.0]),
                        math.radians(2.0))]
    for path, res in zip(paths, fast.check_groups(paths), strict=True):
        F = chain_frames(robot.geometry, path)
        for cat in CATEGORIES:
            d = np.array([[exact.distance(cat, k, f) for k in range(len(exact.pairs[cat]))]
                          for f in F])
            contact = (d <= 0).any(axis=1)
            assert res[cat].in_contact == contact.any(), cat
            if contact.any():
                assert res[cat].first_contact.sample == int(np.flatnonzero(contact)[0]), cat
            else:
                r = res[cat].clearance
                step = _largest_step(fast, cat, F, surface=True)
                assert d.min() >= r - clearance_tolerance(r) - step - 1e-9, cat


def test_paths_keep_the_joint_step_and_join_the_configurations(patient, rng):
    """Rule: path samples move ≤ joint_step per joint.

    A lifted path starts at q_a, lifts C by h along −z_p, and ends at q_b.
    """
    robot = load_robot("ur5", {"x_G": 0.0, "y_G": 0.0, "z_G": 0.1, "beta": 0.0})
    step = math.radians(1.0)
    qa = HOME
    qb = HOME + np.array([0.3, 0.1, -0.1, 0.05, 0.2, 0.4])
    P = joint_path(qa, qb, step)
    assert np.abs(np.diff(P, axis=0)).max() <= step + 1e-12
    np.testing.assert_allclose(P[[0, -1]], [qa, qb])
    p_s = robot.fk(qa)[:3, 3] + np.array([0.0, 0.2, 0.0])
    h = 0.05
    (lp,) = lifted_paths(robot, patient, p_s, np.stack([qa, qb]), [(0, 1)], h,
                         CheckSettings(**ONE))
    assert lp.tracked and np.abs(np.diff(lp.Q, axis=0)).max() <= step + 1e-12
    np.testing.assert_allclose(lp.Q[0], qa, atol=1e-12)
    np.testing.assert_allclose(lp.Q[-1], qb, atol=1e-12)
    end_of_lift = np.flatnonzero(lp.phase == PHASES.index("lift"))[-1]
    T0, T1 = robot.fk(qa), robot.fk(lp.Q[end_of_lift])
    np.testing.assert_allclose(T1[:3, 3], T0[:3, 3] - h * T0[:3, 2], atol=2e-4)


def test_verify_design_reports_every_configuration_and_transition(patient):
    """Rule: N configurations give N(N−1)/2 transitions, each with a recorded verdict.

    A point without configuration fails its transitions with the reason; free ones are
    straight (lift, straight move, lower) with joint steps ≤ 1°; the adjacent pairs are
    listed as excluded; the summary is JSON-serialisable.
    """
    robot = load_robot("ur5", {"x_G": 0.0, "y_G": 0.0, "z_G": 0.1, "beta": 0.0})
    Q = np.stack([HOME, HOME + [0.2, 0, 0, 0, 0, 0], HOME + [0, 0.1, -0.1, 0, 0, 0.3],
                  np.full(6, np.nan)])
    p_s = robot.fk(HOME)[:3, 3] + np.array([0.0, 0.2, 0.0])
    rep = verify_design(robot, patient, p_s, Q, ["A", "B", "C", "D"],
                        settings=CheckSettings(**ONE))
    assert len(rep.transitions) == 6
    assert rep.configurations[3].categories is None
    by = {(t.a, t.b): t for t in rep.transitions}
    assert all(by[(x, "D")].status == "failed" and "no configuration" in by[(x, "D")].note
               for x in "ABC")
    for key in (("A", "B"), ("A", "C"), ("B", "C")):
        assert by[key].free and by[key].kind == "straight" and by[key].length > 0
    names = [b[0] for b in rep.bodies]
    adjacent = {(a, b) for a, b, r in rep.excluded if r == "adjacent"}
    assert adjacent == set(zip(names[:-1], names[1:], strict=True))
    assert not rep.collision_free and rep.counts()["failed"] == 3
    json.dumps(rep.to_dict())
    rep2 = verify_design(robot, patient, p_s, Q, ["A", "B", "C", "D"], sequence=["A", "C"],
                         settings=CheckSettings(**ONE))
    assert [(t.a, t.b, t.kind) for t in rep2.transitions] == [("A", "C", "straight")]


def test_record_reader_accepts_the_documented_layouts(tmp_path):
    """Rule: p_s comes from p_s, patient.p_s or design x_s/y_s/z_s, and they must agree."""
    rec = {"robot": "ur5", "design": {"x_G": 0.0, "x_s": 0.5, "y_s": 0.2, "z_s": -0.1},
           "points": [{"name": "E1", "q": list(HOME)}, {"name": "E2", "q": None},
                      {"name": "E3", "q": list(HOME), "feasible": False}],
           "patient": {"file": "average", "p_s": [0.5, 0.2, -0.1]}}
    path = tmp_path / "ur5.json"
    path.write_text(json.dumps(rec))
    r = read_record(path, 6)
    np.testing.assert_allclose(r.p_s, [0.5, 0.2, -0.1])
    assert r.patient == "average" and r.design == {"x_G": 0.0}
    assert np.isfinite(r.q[0]).all() and np.isnan(r.q[1:]).all()
    rec["p_s"] = [0.5, 0.2, 0.0]
    path.write_text(json.dumps(rec))
    with pytest.raises(InputError, match="disagrees"):
        read_record(path, 6)


def test_collide_command_exits_2_with_one_line_on_bad_input(tmp_path, capsys):
    """Rule: bad input is one line on stderr and exit status 2."""
    assert main(["collide", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such results folder" in err[0]
    (tmp_path / "ur5.json").write_text(json.dumps({"robot": "ur5", "design": {},
                                                   "points": [{"name": "E1", "q": [0, 1]}],
                                                   "p_s": [0.5, 0.2, 0.0],
                                                   "patient": "average"}))
    assert main(["collide", str(tmp_path), "--no-plot"]) == 2
    assert "expected 6 numbers" in capsys.readouterr().err
