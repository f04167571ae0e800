"""The exact-judge design search (``optdesign.optimize.exact_judge``)."""

import numpy as np
import pytest

from optdesign.collision import CollisionChecker, build_robot_geometry, build_scene
from optdesign.collision.verify import body_clearances
from optdesign.errors import ConfigError
from optdesign.optimize.exact_judge import ARM_CATEGORIES, ExactJudge, exact_search
from optdesign.optimize.settings import ExactSettings
from optdesign.robots import Robot
from optdesign.study.config import load_study
from optdesign.study.problem import design_problem

#: A UR5+1 design of the collision-aware study at which the proxy's best candidate for P11
#: has the wrist 3 inside the bracket (a pair one place apart, which the proxy leaves to FCL).
UR5P1_DESIGN = np.array([0.4922, 0.1127, -0.1172, 0.0316, -0.15, 0.2624])


@pytest.fixture(scope="module")
def ur5p1():
    study = load_study("filippeschi2021")
    problem = design_problem(study, "ur5p1")
    c = study.clearance
    requirement = {"arm": c.min_clearance, "bracket": c.bracket_clearance}
    return problem, requirement, ExactJudge(problem, requirement, ExactSettings())


def test_every_passed_point_is_free_on_the_exact_meshes_and_reaches_its_target(ur5p1):
    """Rule: a passed point's configuration reaches its target and passes FCL.

    FCL finds it free of arm contact, with the arm ≥ min_clearance and the bracket ≥ its
    clearance from chest and table; M is Σ λ_i μ̃_i with the penalty where nothing passed.
    """
    problem, req, judge = ur5p1
    j = judge(UR5P1_DESIGN)
    e = j.evaluation
    assert e.feasible.sum() >= 18
    p_s, design = problem.split(UR5P1_DESIGN)
    robot = Robot(problem.spec, design)
    checker = CollisionChecker(build_robot_geometry(robot), build_scene(problem.patient, p_s))
    for i in np.flatnonzero(e.feasible):
        assert e.pose_err[i, 0] < 1e-9 and e.pose_err[i, 1] < 1e-9
        g = checker.check_groups([e.q[i][None]])[0]
        assert not any(g[c].in_contact for c in ARM_CATEGORIES), problem.points.names[i]
        arm, bracket = body_clearances(checker, e.q[i], {"obstacles": ("chest", "table")})
        assert arm >= req["arm"] and bracket >= req["bracket"]
        assert e.kappa[i] < problem.kappa_max
    fail = ~e.feasible
    assert np.all(e.mu[fail] == problem.penalty * (1 + j.deficit[fail] / problem.length_scale))
    assert e.M == pytest.approx(float(problem.points.lam @ e.mu), rel=1e-12)


def test_clearances_beyond_enough_are_skipped_but_never_below_it(ur5p1):
    """Rule: with ``enough``, a clearance below it is the exact one; above it, at least it.

    Pairs whose bounding spheres are ``enough`` away are not measured; the judge's
    shortfall only needs clearances below its requirement, so its verdicts are unchanged.
    """
    problem, _, judge = ur5p1
    e = judge(UR5P1_DESIGN).evaluation
    p_s, design = problem.split(UR5P1_DESIGN)
    robot = Robot(problem.spec, design)
    checker = CollisionChecker(build_robot_geometry(robot), build_scene(problem.patient, p_s))
    obstacles = {"obstacles": ("chest", "table")}
    for i in np.flatnonzero(e.feasible):
        full = body_clearances(checker, e.q[i], obstacles)
        for enough in (0.0, 0.03, 0.1):
            part = body_clearances(checker, e.q[i], obstacles, enough)
            for have, exact in zip(part, full):
                if exact < enough:
                    assert have == exact
                else:
                    assert have >= enough and have <= exact + 1e-12


def test_the_exact_check_overrules_the_proxy(ur5p1):
    """Rule: the proxy's best candidate is rejected when FCL finds contact in it.

    P11: the wrist 3 inside the bracket; the next candidate that passes is taken.
    """
    problem, _, judge = ur5p1
    j = judge(UR5P1_DESIGN)
    i = problem.points.names.index("P11")
    assert j.evaluation.feasible[i] and j.checked[i] >= 2
    first_only = ExactJudge(problem, judge.requirement, ExactSettings(checks=1))(UR5P1_DESIGN)
    assert not first_only.evaluation.feasible[i]
    assert "wrist_3_link/bracket" in first_only.reason[i]


def test_the_search_repeats_with_its_seed(ur5p1):
    """Rule: the same seed gives the same best design and M (CMA-ES is seeded)."""
    problem, req, _ = ur5p1
    s = ExactSettings(evaluations=9, population=4, sigma=0.1)
    runs = [exact_search((problem, req, s), UR5P1_DESIGN, problem.lower, problem.upper, s,
                         seed=5) for _ in range(2)]
    assert runs[0].evaluations == runs[1].evaluations == 9
    np.testing.assert_array_equal(runs[0].best.evaluation.x, runs[1].best.evaluation.x)
    assert runs[0].best.evaluation.M == runs[1].best.evaluation.M
    assert runs[0].best.evaluation.M <= runs[0].start.evaluation.M


def test_bad_exact_settings_name_the_key(tmp_path):
    """Rule: a bad [exact] value, or 'exact' without [clearance], names the file and key."""
    bad = tmp_path / "bad.toml"
    text = load_study("filippeschi2021").path.read_text()
    assert "sigma = 0.25" in text
    bad.write_text(text.replace("sigma = 0.25", "sigma = 2.0"))
    with pytest.raises(ConfigError) as err:
        load_study(bad)
    assert err.value.key == "exact.sigma" and str(bad) in str(err.value)
    plain = load_study("filippeschi2021_paper").path.read_text()
    bad.write_text(plain.replace('methods = ["nested", "lifted", "hopping"]',
                                 'methods = ["nested", "exact"]'))
    with pytest.raises(ConfigError) as err:
        load_study(bad)
    assert err.value.key == "methods" and str(bad) in str(err.value)


def test_with_a_lift_height_every_passed_point_can_be_lifted_off_the_skin(ur5p1):
    """Rule: with a lift height, a passed point's configuration can be lifted off the skin.

    Its lift is followed and free (the start of every transition); M does not decrease.
    """
    from optdesign.collision.settings import CheckSettings
    from optdesign.collision.verify import usable_lift

    problem, _, judge = ur5p1
    plain, lifted = judge(UR5P1_DESIGN), judge((UR5P1_DESIGN, 0.05))
    assert lifted.evaluation.M >= plain.evaluation.M
    p_s, design = problem.split(UR5P1_DESIGN)
    robot = Robot(problem.spec, design)
    checker = CollisionChecker(build_robot_geometry(robot), build_scene(problem.patient, p_s))
    for i in np.flatnonzero(lifted.evaluation.feasible):
        assert usable_lift(checker, robot, lifted.evaluation.q[i], 0.05, CheckSettings())


#: A Panda design of the collision-aware study at which P9 has no passing configuration:
#: every κ-feasible closed-form candidate folds the forearm into the base.
PANDA_DESIGN = np.array([0.35002, 0.1447, 0.09204, -0.01667, 0.0037, 0.11168])


def test_restarts_follow_while_a_point_fails_and_the_failure_is_checked_exhaustively():
    """Rule: while the best design fails a point, the search restarts.

    First from the unconstrained optimum, then from the best so far with a narrower step;
    the final failing points have every κ-feasible candidate checked on the meshes.
    """
    study = load_study("filippeschi2021")
    problem = design_problem(study, "panda")
    c = study.clearance
    req = {"arm": c.min_clearance, "bracket": c.bracket_clearance}
    s = ExactSettings(evaluations=4, population=4, sigma=0.03, restarts=2,
                      restart_evaluations=4, restart_shrink=3.0, final_grid_points=31,
                      final_bisections=0)
    other = PANDA_DESIGN + np.array([0.002, -0.04, -0.07, 0.045, 0.01, 0.0])
    r = exact_search((problem, req, s), PANDA_DESIGN, problem.lower, problem.upper, s, seed=1,
                     unconstrained=other)
    assert not r.best.all_free
    assert [x["origin"] for x in r.searches] == ["study", "unconstrained", "best so far"]
    np.testing.assert_allclose([x["sigma"] for x in r.searches], [0.03, 0.03, 0.01])
    assert r.evaluations == sum(x["evaluations"] for x in r.searches) == 12
    assert r.finest.M_before == min(x["best_M"] for x in r.searches)
    assert r.best is r.finest.judgement and r.best.evaluation.M <= r.finest.M_before
    full = r.exhaustive
    assert full is not None and not full.all_free
    failing = np.flatnonzero(~full.evaluation.feasible)
    assert len(failing) and all(full.checked[i] == full.evaluation.n_solutions[i]
                                for i in failing if full.evaluation.n_solutions[i])


def test_no_restart_once_every_point_passes(ur5p1):
    """Rule: a search whose best passes every point does not restart.

    A start that passes every point makes such a search: any design failing a point has a
    larger, penalised M.
    """
    problem, req, judge = ur5p1
    assert judge(UR5P1_DESIGN).all_free
    s = ExactSettings(evaluations=4, population=4, sigma=0.05, restarts=2,
                      restart_evaluations=4)
    r = exact_search((problem, req, s), UR5P1_DESIGN, problem.lower, problem.upper, s, seed=1,
                     unconstrained=UR5P1_DESIGN)
    assert r.best.all_free
    assert len(r.searches) == 1 and r.exhaustive is None and r.evaluations == 4


def test_each_failing_point_of_a_design_that_cannot_be_built_is_drawn(tmp_path):
    """Rule: each point a final (non-buildable) exact design fails is drawn.

    At its nearest candidate, which does not pass (a contact, a shortfall, or no lift
    off the skin that the transitions could start from).
    """
    import json
    import shutil

    from optdesign.config import REPO_ROOT
    from optdesign.study.failing_figures import failing_point_figures

    folder = REPO_ROOT / "results" / "filippeschi2021"
    rec = json.loads((folder / "panda.json").read_text())
    assert rec["method"] == "exact" and not rec["exact"]["all_free"]
    failing = {p["name"] for p in rec["exact"]["best"]["points"] if not p["passed"]}
    for f in ("study.toml", "panda.json"):
        shutil.copy(folder / f, tmp_path / f)
    study = load_study(tmp_path / "study.toml")
    figures = failing_point_figures(study, tmp_path)
    assert {f["point"] for f in figures} == failing
    for f in figures:
        assert (tmp_path / f["file"]).stat().st_size > 10_000
        assert f["reason"] and (f["clearance"] <= 0.0 or "<" in f["reason"]
                                or "no usable lift" in f["reason"])


def test_the_finest_choice_takes_the_lowest_buildable_candidate_and_is_certified(ur5p1):
    """Rule: after the final choice no candidate with a lower μ̃ passes at any point.

    The final choice re-chooses each point's configuration on the fine candidate set in
    order of μ̃; M never rises, every re-chosen configuration passes the meshes, and the
    certificate on the same candidate set finds no better buildable rival.
    """
    from optdesign.optimize.exact_certificate import certify_buildable
    from optdesign.optimize.exact_judge import finest_choice

    problem, req, judge = ur5p1
    j = judge(UR5P1_DESIGN)
    f = finest_choice(judge, j, None, grid_points=91, bisections=8)
    e = f.judgement.evaluation
    assert f.M_before == j.evaluation.M and e.M <= j.evaluation.M
    assert e.feasible.sum() >= j.evaluation.feasible.sum()
    assert e.M == pytest.approx(float(problem.points.lam @ e.mu), rel=1e-12)
    p_s, design = problem.split(UR5P1_DESIGN)
    robot = Robot(problem.spec, design)
    checker = CollisionChecker(build_robot_geometry(robot), build_scene(problem.patient, p_s))
    for name in f.changed:
        i = problem.points.names.index(name)
        assert judge.passes(checker, robot, e.q[i], None), name
        assert not j.evaluation.feasible[i] or e.mu[i] < j.evaluation.mu[i]
    record = {"design": dict(zip(problem.variables, map(float, UR5P1_DESIGN))),
              "points": [{"name": n, "mu": float(e.mu[i]), "feasible": bool(e.feasible[i]),
                          "q": list(map(float, e.q[i]))}
                         for i, n in enumerate(problem.points.names)]}

    class Clearance:
        min_clearance, bracket_clearance = req["arm"], req["bracket"]
        obstacles = ("chest", "table")

    cert = certify_buildable(problem, record, Clearance, grid_points=91, bisections=8)
    assert all(p.best_rival_mu is None for p in cert.points), [p.name for p in cert.failing]
