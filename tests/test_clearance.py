"""Collision-aware optimum: the clearance proxy, its option and both methods."""

import json
from dataclasses import replace
from pathlib import Path

import casadi as ca
import fcl
import numpy as np
import pytest
from conftest import FIXTURE_RESULTS

from optdesign.clearance.distance import chest_roots, chest_signed_distance
from optdesign.clearance.settings import ClearanceSettings
from optdesign.clearance.spheres import (
    ClearanceProxy,
    build_self_model,
    extended_frames,
    self_distances,
    sphere_centres,
)
from optdesign.clearance.symbolic import (
    SOFTMIN_LENGTH,
    SymbolicClearance,
    self_pair_distances_sx,
    self_softmin_sx,
)
from optdesign.collision import CollisionChecker, build_robot_geometry, build_scene
from optdesign.errors import ConfigError
from optdesign.kinematics.numeric import chain_frames
from optdesign.kinematics.symbolic import symbolic_frames
from optdesign.patient import load_patient
from optdesign.robots import Robot, read_chain_spec
from optdesign.study.config import load_study
from optdesign.study.evaluator import NestedEvaluator

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = (ROOT / "studies" / "filippeschi2021_paper.toml").read_text()
PATIENT = load_patient("average")
A, B = PATIENT.semi_axis_lateral, PATIENT.semi_axis_vertical
P_S = np.array([0.5, 0.3, -0.1])


def _stored(robot):
    rec = json.loads((FIXTURE_RESULTS / "filippeschi2021_paper" / f"{robot}.json").read_text())
    q = np.array([[np.nan if v is None else v for v in p["q"]] for p in rec["points"]])
    return rec, q


def _study(tmp_path, clearance: str, name="clr"):
    text = DEFAULT.replace('name = "filippeschi2021_paper"', f'name = "{name}"')
    p = tmp_path / f"{name}.toml"
    p.write_text(text + "\n[clearance]\n" + clearance)
    return p


# -- distance: known answers --------------------------------------------------------------
def test_chest_distance_known_answers():
    """Rule (eq. D2): signed distances with known answers on the chest axes.

    above the top / beside the side vertex the distance is the gap; inside below the top it
    is minus the depth (the vertex is the nearest point on the minor axis).
    """
    top = P_S + [0.0, 0.0, 0.0]                # S lies on the top line of the chest
    pts = np.array([top + [0, 0, 0.07], top + [0, -0.3, 0.2], P_S + [A + 0.05, 0, -B],
                    P_S + [-A - 0.12, 0.4, -B], top + [0, 0, -0.01]])
    d = chest_signed_distance(pts, P_S, A, B)
    np.testing.assert_allclose(d, [0.07, 0.2, 0.05, 0.12, -0.01], atol=1e-12)


def test_chest_distance_matches_dense_sampling():
    """Rule: (D1, D2) equal the distance to a densely sampled ellipse (outside points)."""
    rng = np.random.default_rng(1)
    th = np.linspace(0, 2 * np.pi, 200001)
    E = np.stack([A * np.cos(th), B * np.sin(th)], 1)
    uv = rng.uniform(-1, 1, (200, 2)) * [0.8, 0.6]
    uv = uv[(uv[:, 0] / A) ** 2 + (uv[:, 1] / B) ** 2 > 1.0]
    pts = np.stack([uv[:, 0], np.zeros(len(uv)), uv[:, 1] - B], 1) + P_S
    got = chest_signed_distance(pts, P_S, A, B)
    ref = np.min(np.hypot(E[None, :, 0] - uv[:, :1], E[None, :, 1] - uv[:, 1:]), axis=1)
    np.testing.assert_allclose(got, ref, atol=1e-8)


def test_sphere_clearance_against_fcl_chest_and_table():
    """Rule: the analytic chest encloses the FCL polyhedron; table distance is exact.

    the analytic chest lies around the FCL polyhedron (inscribed, 128 sections): 0 ≤ FCL −
    proxy ≤ sagitta for spheres outside in the torso range; a sphere above the top vertex
    and one above the table have the same clearance in both (known answers).
    """
    scene = build_scene(PATIENT, P_S)
    chest = fcl.CollisionObject(scene.chest.fcl_geometry())
    table = fcl.CollisionObject(scene.table.fcl_geometry(),
                                fcl.Transform(np.eye(3), scene.table_centre))
    rng = np.random.default_rng(2)
    r = 0.03
    sagitta = A * (1 - np.cos(np.pi / 128))

    def fcl_dist(obj, c):
        s = fcl.CollisionObject(fcl.Sphere(r), fcl.Transform(np.eye(3), c))
        return fcl.distance(s, obj, fcl.DistanceRequest(enable_signed_distance=True),
                            fcl.DistanceResult())

    known = P_S + [0.0, -0.2, 0.08]
    assert fcl_dist(chest, known) == pytest.approx(0.05, abs=1e-6)
    assert chest_signed_distance(known, P_S, A, B) - r == pytest.approx(0.05, abs=1e-12)
    for _ in range(40):
        ang = rng.uniform(0.1, np.pi - 0.1)
        gap = rng.uniform(0.01, 0.2)
        c = P_S + [(A + r + gap) * np.cos(ang), rng.uniform(-0.45, -0.05),
                   -B + (B + r + gap) * np.sin(ang)]
        proxy = float(chest_signed_distance(c, P_S, A, B)) - r
        d = fcl_dist(chest, c)
        assert -1e-6 <= d - proxy <= sagitta + 1e-6
    c = P_S + [0.0, -0.8, PATIENT.table.top_z + 0.1]  # beyond the torso, over the table
    proxy_table = c[2] - P_S[2] - PATIENT.table.top_z - r
    assert fcl_dist(table, c) == pytest.approx(proxy_table, abs=1e-6)


# -- proxy vs FCL on whole robots ---------------------------------------------------------
@pytest.mark.parametrize("robot", ["ur5", "ur5p1", "panda"])
def test_proxy_is_a_lower_bound_of_the_fcl_robot_patient_clearance(robot):
    """Rule: proxy chest clearance is a lower bound of FCL robot–patient clearance.

    the spheres contain the FCL link covers, bracket and added joint, and the analytic chest
    contains the polyhedron, so with the whole bracket in the proxy (bracket_free_length 0)
    a configuration clear by proxy is clear in FCL by at least as much (FCL tolerance 1e-4
    m).
    """
    rec, q = _stored(robot)
    spec = read_chain_spec(robot)
    design = {k: rec["design"][k] for k in spec.design_names}
    p_s = np.array([rec["design"][k] for k in ("x_s", "y_s", "z_s")])
    rng = np.random.default_rng(3)
    lo, hi = np.array([j.lower for j in spec.joints]), np.array([j.upper for j in spec.joints])
    valid = q[np.isfinite(q).all(axis=1)]
    Q = np.vstack([valid, np.clip(valid[:10] + rng.normal(0, 0.4, (10, spec.nq)), lo, hi)])
    px = ClearanceProxy(robot, PATIENT, ClearanceSettings(0.0, bracket_free_length=0.0,
                                                          obstacles=("chest",)))
    c = px.evaluate(design, p_s, Q)
    ch = CollisionChecker(build_robot_geometry(Robot(spec, design)), build_scene(PATIENT, p_s))
    fcl_d = np.array([g["patient"].clearance for g in ch.check_groups([x[None] for x in Q])])
    clear = c.chest > 0
    assert np.all(fcl_d[clear] >= c.chest[clear] - 1e-4)
    assert np.all(fcl_d[fcl_d <= 0] <= 1e-4) and np.all(c.chest[fcl_d <= 0] <= 1e-4)


# -- NumPy/Numba vs CasADi ----------------------------------------------------------------
@pytest.mark.parametrize("robot", ["ur5p1", "panda"])
def test_numba_and_casadi_proxies_agree(robot):
    """Rule: the CasADi constraints reproduce the Numba proxy.

    at (q, design, p_s) and t = the Newton roots, the CasADi constraints (D1) vanish and the
    CasADi clearances (D2, table) equal the Numba minima and per-sphere values.
    """
    spec = read_chain_spec(robot)
    lo = np.array([j.lower for j in spec.joints])
    hi = np.array([j.upper for j in spec.joints])
    design = spec.check_design({k: 0.05 + 0.01 * i for i, k in enumerate(spec.design_names)})
    p = np.array([design[k] for k in spec.design_names])
    px = ClearanceProxy(robot, PATIENT, ClearanceSettings(0.03))
    sym = SymbolicClearance(px)
    qs, ps, xs = ca.SX.sym("q", spec.nq), ca.SX.sym("p", len(p)), ca.SX.sym("s", 3)
    ts = ca.SX.sym("t", px.model.size)
    eq, ineq, lower = sym.point(qs, ps, xs, ts)
    f = ca.Function("f", [qs, ps, xs, ts], [eq, ineq])
    rng = np.random.default_rng(4)
    Q = rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3), (5, spec.nq))
    c = px.evaluate(design, P_S, Q)
    C, r = sphere_centres(px.model, extended_frames(spec, design, Q))
    t = chest_roots(C, P_S, px.a, px.b)
    for i in range(len(Q)):
        e, g = (np.asarray(v).ravel() for v in f(Q[i], p, P_S, t[i]))
        assert np.abs(e).max() < 1e-9
        S = px.model.size
        chest, table = g[0:2 * S:2], g[1:2 * S:2]
        ref = chest_signed_distance(C[i], P_S, px.a, px.b) - r[i]
        np.testing.assert_allclose(chest, ref, atol=1e-10)
        assert chest.min() == pytest.approx(c.chest[i], abs=1e-10)
        assert table.min() == pytest.approx(c.table[i], abs=1e-12)
        np.testing.assert_allclose(lower[:2 * S], px.required.repeat(2) + sym.margin)


# -- self-collision term -------------------------------------------------------
def _random_case(robot, seed, n):
    """A random design within the study bounds and n random configurations within limits."""
    study = load_study("filippeschi2021")
    spec = read_chain_spec(robot)
    lo, hi = study.bounds_of(robot)
    rng = np.random.default_rng(seed)
    design = spec.check_design(dict(zip(spec.design_names, rng.uniform(lo[3:], hi[3:]),
                                        strict=True)))
    jl = np.maximum([j.lower for j in spec.joints], -np.pi)
    ju = np.minimum([j.upper for j in spec.joints], np.pi)
    return study, spec, design, rng.uniform(jl, ju, (n, spec.nq)), (lo[3:], hi[3:])


def _fcl_self(spec, design, Q, model):
    """(B, K) FCL distance of every checked body pair of the proxy (NaN: FCL skips it)."""
    robot = Robot(spec, design)
    ch = CollisionChecker(build_robot_geometry(robot), build_scene(PATIENT, P_S))
    g = ch.geometry
    assert [b.name for b in g.bodies] == list(model.bodies)
    body = np.array([(g.parts[i].body, g.parts[j].body) for i, j in ch.pairs["self"]])
    F = chain_frames(robot.geometry, Q)
    out = np.full((len(Q), len(model.body_pairs)), np.nan)
    for k, (a, b) in enumerate(model.body_pairs):
        ks = np.flatnonzero((body[:, 0] == a) & (body[:, 1] == b))
        if ks.size:
            out[:, k] = [min(ch.distance("self", kk, F[s]) for kk in ks)
                         for s in range(len(Q))]
    return out


def test_self_pairs_follow_the_body_adjacency():
    """Rule: the self term checks every body pair ≥ 3 apart in the chain.

    bracket and probe included; adjacent pairs and pairs with one body between them are
    excluded, each with a reason.
    """
    for robot in ("ur5", "ur5p1", "panda"):
        m = build_self_model(robot, ClearanceSettings(0.03))
        nb = len(m.bodies)
        assert m.bodies[-2:] == ("bracket", "probe")
        checked = {tuple(p) for p in m.body_pairs}
        assert checked == {(a, b) for a in range(nb) for b in range(a + 3, nb)}
        assert len(m.excluded) == (nb - 1) + (nb - 2)
        assert all(reason for _, _, reason in m.excluded)
        # every sphere pair joins the two bodies of its body pair
        np.testing.assert_array_equal(m.body[m.pairs], m.body_pairs[m.pair_body])


def test_self_term_rejects_overlapping_links():
    """Rule: the self term rejects two overlapping non-adjacent links (FCL confirms).

    A configuration where two checked links overlap (FCL distance < 0) gets a negative
    self distance on those pairs and a negative margin, so the nested filter drops it. The
    UR5 elbow folded back (q3 = −3.1 rad) puts wrist 2 into the upper arm (FCL: −76 mm).
    """
    study = load_study("filippeschi2021")
    spec = read_chain_spec("ur5")
    design = spec.check_design({})
    q = np.array([[0.0, -1.2, -3.1, 2.0, 1.2, 0.0]])
    px = ClearanceProxy("ur5", PATIENT, study.clearance)
    m = px.self_model
    fcl_d = _fcl_self(spec, design, q, m)[0]
    overlap = np.flatnonzero(fcl_d < 0)
    assert overlap.size, "premise: FCL finds two checked links overlapping"
    names = {m.pair_names(k) for k in overlap}
    assert ("upper_arm_link", "wrist_2_link") in names
    D = px.self_distances(design, q)[0]
    assert np.all(D[overlap] < 0)
    c = px.evaluate(design, np.array([0.5, 0.3, -0.6]), q)   # patient far away
    assert c.self_distance[0] == pytest.approx(D.min(), abs=1e-12)
    assert c.margin[0] < 0 and c.chest[0] > 0.03 and c.table[0] > 0.03
    # the same configuration without the self term meets the requirement
    px_off = ClearanceProxy("ur5", PATIENT, replace(study.clearance, self_clearance=None))
    assert px_off.evaluate(design, np.array([0.5, 0.3, -0.6]), q).margin[0] >= 0


@pytest.mark.parametrize("robot", ["ur5", "ur5p1", "panda"])
def test_symbolic_self_distance_matches_numpy(robot):
    """Rule: the symbolic (CasADi) self distance matches the NumPy/Numba one.

    Every sphere-pair distance agrees to 1e-12 m, and each body pair's soft minimum (S)
    lies in [min − τ·log(pairs), min] (a lower bound: the NLP is never laxer).
    """
    study, spec, design, Q, bounds = _random_case(robot, 7, 6)
    px = ClearanceProxy(robot, PATIENT, study.clearance, bounds)
    m = px.self_model
    p = np.array([design[k] for k in spec.design_names])
    qs, ps = ca.SX.sym("q", spec.nq), ca.SX.sym("p", len(p))
    frames = symbolic_frames(spec)(qs, ps)
    dsx = self_pair_distances_sx(m, frames)
    f = ca.Function("f", [qs, ps], [dsx, self_softmin_sx(m, dsx)])
    F = extended_frames(spec, design, Q)
    C, r = sphere_centres(m, F)
    i, j = m.pairs.T
    ref = np.linalg.norm(C[:, i] - C[:, j], axis=-1) - r[:, i] - r[:, j]
    D = self_distances(m, F)
    numba = px.evaluate(design, P_S, Q).self_distance
    n_pairs = np.bincount(m.pair_body)
    for s in range(len(Q)):
        d, soft = (np.asarray(v).ravel() for v in f(Q[s], p))
        np.testing.assert_allclose(d, ref[s], atol=1e-12)
        assert numba[s] == pytest.approx(D[s].min(), abs=1e-12)
        assert np.all(soft <= D[s] + 1e-12)
        assert np.all(soft >= D[s] - SOFTMIN_LENGTH * np.log(n_pairs) - 1e-12)


@pytest.mark.parametrize("robot", ["ur5", "ur5p1", "panda"])
def test_self_proxy_is_conservative(robot):
    """Rule: the self proxy is conservative (accepted ⇒ FCL distance ≥ 0).

    On a random design and random configurations, a body pair the proxy accepts (sphere
    distance ≥ 0) has FCL distance ≥ 0, and no sphere distance is above the FCL distance
    (the spheres contain the FCL parts).
    """
    study, spec, design, Q, bounds = _random_case(robot, 11, 40)
    m = build_self_model(robot, study.clearance, bounds)
    D = self_distances(m, extended_frames(spec, design, Q))
    Fd = _fcl_self(spec, design, Q, m)
    judged = np.isfinite(Fd)
    assert judged.sum() > 0.9 * judged.size      # FCL skips only its structural pairs
    accepted = judged & (D >= 0)
    assert accepted.any() and (judged & (Fd < 0)).any()   # both cases occur
    assert np.all(Fd[accepted] >= -1e-9)
    assert np.all(D[judged] <= Fd[judged] + 1e-6)


# -- configuration ------------------------------------------------------------------------
@pytest.mark.parametrize("body, key, expected", [
    ("bracket_clearance = 0.0\n", "clearance.min_clearance", "a length in [0, 1] m"),
    ("min_clearance = -0.01\n", "clearance.min_clearance", "a length in [0, 1] m"),
    ("min_clearance = 0.03\nobstacles = ['chair']\n", "clearance.obstacles",
     "a non-empty list of distinct names from ['chest', 'table']"),
    ("min_clearance = 0.03\nslab_thickness = 0.0\n", "clearance.slab_thickness",
     "a length in (0, 1] m"),
    ("min_clearance = 0.03\ncompare_with = 3\n", "clearance.compare_with",
     "a results folder path (string)"),
    ("min_clearance = 0.03\nmargin = 0.1\n", "clearance.margin", None),
    ("min_clearance = 0.03\nnlp_max_wall_time = -1\n", "clearance.nlp_max_wall_time",
     "a number in [0.001, 3600]"),
    ("min_clearance = 0.03\nself_collision = 1\n", "clearance.self_collision",
     "true or false"),
    ("min_clearance = 0.03\nself_clearance = -0.01\n", "clearance.self_clearance",
     "a length in [0, 1] m"),
])
def test_clearance_table_is_validated(tmp_path, body, key, expected):
    """Rule: a bad [clearance] table raises ConfigError naming file, key, expected, found."""
    path = _study(tmp_path, body)
    with pytest.raises(ConfigError) as err:
        load_study(path)
    assert err.value.path == str(path) and err.value.key == key
    if expected is not None:
        assert err.value.expected == expected


def test_clearance_table_is_read(tmp_path):
    """Rule: the values of the table arrive in SI units; the default study has none."""
    s = load_study(_study(tmp_path, "min_clearance = 0.025\nobstacles = ['chest']\n"
                                    "compare_with = 'tests/fixtures/results/"
                                    "filippeschi2021_paper'\n"))
    assert s.clearance.min_clearance == 0.025 and s.clearance.obstacles == ("chest",)
    assert s.clearance.compare_with == FIXTURE_RESULTS / "filippeschi2021_paper"
    assert load_study("filippeschi2021_paper").clearance is None
    assert load_study("filippeschi2021").clearance.min_clearance == 0.03
    assert s.clearance.self_clearance == 0.005 and s.clearance.bracket_free_length == 0.0
    off = load_study(_study(tmp_path, "min_clearance = 0.03\nself_collision = false\n", "c2"))
    assert off.clearance.self_clearance is None


# -- nested method ------------------------------------------------------------------------
def test_option_absent_or_inactive_leaves_every_number_unchanged(tmp_path):
    """Rule: with the option absent or inactive every number is bit-identical.

    without [clearance] no proxy is built; with a requirement every stored configuration
    meets (table only, 0 m; the Panda optimum is ≥ 0.13 m above it) the evaluation is bit-
    identical: M, μ̃, q, κ.
    """
    rec, q = _stored("panda")
    base = NestedEvaluator(load_study("filippeschi2021_paper"), "panda")
    assert base.clearance is None
    inactive = NestedEvaluator(load_study(_study(tmp_path, "min_clearance = 0.0\n"
                                                           "obstacles = ['table']\n"
                                                           "self_collision = false\n")),
                               "panda")
    x = base.vector(rec["design"])
    seeds = q[np.isfinite(q).all(axis=1)]
    for extra in (None, seeds):
        e0, e1 = base.evaluate(x, extra), inactive.evaluate(x, extra)
        assert e0.M == e1.M
        for a, b in ((e0.mu, e1.mu), (e0.q, e1.q), (e0.kappa, e1.kappa)):
            np.testing.assert_array_equal(a, b)
        assert e0.clearance is None and np.all(e1.clearance[e1.feasible] >= 0)


def test_nested_penalty_triggers_on_a_clearance_violation(tmp_path):
    """Rule (Algorithm 1 + requirement): a clearance violation gets the penalty.

    at the unconstrained UR5 optimum, whose arm passes through the chest, the points whose
    IK solutions all miss the requirement get the penalty; the graded penalty grows with the
    requirement; feasible points keep their μ̃.
    """
    rec, q = _stored("ur5")
    study = load_study(_study(tmp_path, "min_clearance = 0.03\n"))
    ev = NestedEvaluator(study, "ur5")
    x = ev.vector(rec["design"])
    seeds = q[np.isfinite(q).all(axis=1)]
    e = ev.evaluate(x, seeds)
    base = NestedEvaluator(load_study("filippeschi2021_paper"), "ur5").evaluate(x, seeds)
    assert base.all_feasible and not e.all_feasible and e.M >= study.penalty
    assert np.all(e.mu[~e.feasible] > study.penalty)   # graded: 1e8 · (1 + shortfall)
    assert np.all(e.clearance[e.feasible] >= 0)
    strict = NestedEvaluator(load_study(_study(tmp_path, "min_clearance = 0.1\n", "c2")), "ur5")
    e2 = strict.evaluate(x, seeds)
    assert e2.M > e.M
    flat = load_study(_study(tmp_path, "min_clearance = 0.03\n", "c3"))
    flat = flat.with_overrides(penalty_mode="flat")
    e3 = NestedEvaluator(flat, "ur5").evaluate(x, seeds)
    np.testing.assert_array_equal(e3.mu[~e3.feasible], study.penalty)


# -- lifted method ------------------------------------------------------------------------
def test_lifted_solve_respects_the_clearance(tmp_path):
    """Rule: a converged lifted solve meets the clearance constraint.

    a converged lifted solve meets clearance ≥ requirement (+ margin) at every point's q_i,
    measured by the Numba proxy (small case: 3 points of the Panda).
    """
    from optdesign.optimize.lifted import LiftedProblem

    rec, q = _stored("panda")
    keep = np.array([1, 3, 10])            # E2, E4, P7

    def evaluator(requirement):
        study = load_study(_study(tmp_path, f"min_clearance = {requirement!r}\n"))
        ev = NestedEvaluator(study, "panda")
        ev.points = ev.points.take(keep)
        return study, ev

    # the arm requirement: raised from 40 mm until the stored design violates it (the
    # stored optimum changes whenever the study is re-run)
    requirement = 0.04
    for _ in range(6):
        study, ev = evaluator(requirement)
        x = ev.vector(rec["design"])
        p_s, design = ev.split(x)
        before = ev.clearance.evaluate(design, p_s, q[keep]).margin
        if before.min() < 0:
            break
        requirement = round(requirement + float(before.min()) + 0.01, 4)
    assert before.min() < 0            # the start violates the requirement
    prob = LiftedProblem(ev, replace(study.lifted, max_iter=200))
    res = prob.solve(x, q[keep])
    assert res.success, res.status
    p_s, design = ev.split(res.x)
    after = ev.clearance.evaluate(design, p_s, res.q).margin
    assert after.min() >= study.clearance.nlp_margin * 0.5
    assert res.kappa.max() < ev.kappa_max


# -- report -------------------------------------------------------------------------------
