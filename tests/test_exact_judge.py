"""The exact-judge design search (``optdesign.optimize.exact_judge``)."""

import numpy as np
import pytest
from conftest import COLLISION_FREE_40MM, FIXTURE_RESULTS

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
    study = load_study(COLLISION_FREE_40MM)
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
    """Rule: a candidate FCL finds in contact is rejected, whatever its μ̃ or proxy margin.

    P11: the lowest-μ̃ κ-feasible candidate folds the wrist 3 into the forearm; the point's
    configuration is a later candidate, of higher μ̃.
    """
    from optdesign.ik.certify import closed_form_solutions
    from optdesign.index import mu_kappa_at
    from optdesign.robots.geometry import chain_geometry

    problem, _, judge = ur5p1
    j = judge(UR5P1_DESIGN)
    i = problem.points.names.index("P11")
    assert j.evaluation.feasible[i] and j.checked[i] >= 2
    p_s, design = problem.split(UR5P1_DESIGN)
    robot = Robot(problem.spec, design)
    q_all, valid = closed_form_solutions(robot, problem.target_poses(p_s)[i:i + 1],
                                         judge.grid)
    Q = q_all[0][valid[0]]
    mu, kappa = mu_kappa_at(chain_geometry(problem.spec, design), Q, problem.w_t,
                            problem.w_u, problem.length_scale)
    ok = np.flatnonzero(kappa < problem.kappa_max)
    lowest = ok[np.argmin(mu[ok])]
    checker = CollisionChecker(build_robot_geometry(robot), build_scene(problem.patient, p_s))
    d, why = judge._shortfall(checker, robot, Q[lowest])
    assert d > 0.0 and "self contact" in why
    assert j.evaluation.mu[i] > mu[lowest]


def test_candidates_are_checked_by_mu_first_then_by_the_proxy():
    """Rule: the judge checks the ``checks`` κ-feasible candidates of lowest μ̃ first.

    Whatever the proxy says of them; then at most FALLBACK_CHECKS more, those the proxy
    passes by μ̃ before the others by margin; κ-infeasible candidates never.
    """
    from optdesign.optimize.exact_judge import FALLBACK_CHECKS, check_order

    mu = np.array([5.0, 1.0, 3.0, 2.0, 4.0, 0.5, 6.0, 7.0, 8.0])
    margin = np.array([0.01, -0.02, 0.0, 0.03, -0.01, 0.02, -0.05, 0.04, -0.001])
    ok = np.array([True, True, True, True, True, False, True, True, True])
    order = check_order(mu, margin, ok, checks=3)
    assert list(order[:3]) == [1, 3, 2]               # lowest μ̃ (index 5 is κ-infeasible)
    later = list(order[3:])
    assert later == [0, 7, 8, 4][:FALLBACK_CHECKS]  # proxy-passing by μ̃, then by margin
    assert 5 not in order and len(order) == 3 + min(FALLBACK_CHECKS, 5)


def test_the_judged_M_is_the_M_of_the_lowest_passing_candidates(ur5p1):
    """Rule: with every candidate checkable, the judge's M is that of the final choice.

    At a passed design the final choice on the search's own grid (no bisection) changes no
    point: the search minimises the M the design is built with.
    """
    from optdesign.optimize.exact_judge import EVERY_CANDIDATE, finest_choice

    problem, req, _ = ur5p1
    every = ExactJudge(problem, req, ExactSettings(checks=EVERY_CANDIDATE))
    j = every(UR5P1_DESIGN)
    f = finest_choice(every, j, None, ExactSettings().grid_points, 0)
    assert f.judgement.evaluation.M == pytest.approx(j.evaluation.M, rel=1e-9)
    passed = [problem.points.names[i] for i in np.flatnonzero(j.evaluation.feasible)]
    assert not set(f.changed) & set(passed)


def test_the_search_repeats_with_its_seed(ur5p1):
    """Rule: the same seed gives the same best design and M (CMA-ES is seeded)."""
    problem, req, _ = ur5p1
    s = ExactSettings(evaluations=9, population=4, sigma=0.1, final_grid_points=31,
                      final_bisections=0)  # a coarse final choice: the rule is the seeding
    runs = [exact_search((problem, req, s), [("study", UR5P1_DESIGN)], problem.lower,
                         problem.upper, s, seed=5) for _ in range(2)]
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


def test_every_start_is_searched_then_narrower_searches_from_the_best():
    """Rule: one search from each start, then ``restarts`` from the best with a narrower step.

    The failing points of a final design that is not buildable have every κ-feasible
    candidate checked on the meshes.
    """
    study = load_study(COLLISION_FREE_40MM)
    problem = design_problem(study, "panda")
    c = study.clearance
    req = {"arm": c.min_clearance, "bracket": c.bracket_clearance}
    s = ExactSettings(evaluations=4, population=4, sigma=0.03, restarts=1,
                      restart_evaluations=4, restart_shrink=3.0, final_grid_points=31,
                      final_bisections=0)
    other = PANDA_DESIGN + np.array([0.002, -0.04, -0.07, 0.045, 0.01, 0.0])
    r = exact_search((problem, req, s), [("study", PANDA_DESIGN), ("unconstrained", other)],
                     problem.lower, problem.upper, s, seed=1)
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


def test_a_search_without_a_start_is_refused(ur5p1):
    """Rule: the exact search needs a start design (InputError, not an empty result)."""
    from optdesign.errors import InputError

    problem, req, _ = ur5p1
    s = ExactSettings(evaluations=4, population=4)
    with pytest.raises(InputError, match="start design"):
        exact_search((problem, req, s), [], problem.lower, problem.upper, s, seed=1)


def test_each_failing_point_of_a_design_that_cannot_be_built_is_drawn(tmp_path):
    """Rule: each point a final (non-buildable) exact design fails is drawn.

    At its nearest candidate, which does not pass (a contact, a shortfall, or no lift
    off the skin that the transitions could start from).
    """
    import json
    import shutil

    from optdesign.study.failing_figures import failing_point_figures

    folder = FIXTURE_RESULTS / "filippeschi2021"
    rec = json.loads((folder / "panda.json").read_text())
    assert rec["method"] == "exact" and not rec["exact"]["all_free"]
    failing = {p["name"] for p in rec["exact"]["best"]["points"] if not p["passed"]}
    for f in ("study.toml", "panda.json"):
        shutil.copy(folder / f, tmp_path / f)
    study = load_study(tmp_path / "study.toml", recorded=True)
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


def test_the_search_starts_from_the_nested_minima_the_judge_ranks_best():
    """Rule: after the study's best design, the starts are nested minima in the judge's order.

    Each distinct minimum (merged by the nested tolerances) is judged once; minima within
    SAME_START of a start already chosen are not starts; at most ``starts`` in all.
    """
    from types import SimpleNamespace

    from optdesign.optimize.executor import InProcessExecutor
    from optdesign.optimize.multistart import LocalRun
    from optdesign.study.stages.exact import SAME_START, start_designs

    study = load_study(COLLISION_FREE_40MM)
    problem = design_problem(study, "ur5")
    c = study.clearance
    req = {"arm": c.min_clearance, "bracket": c.bracket_clearance}
    built = np.array([0.4987, 0.1, -0.192, 0.15, -0.15, 0.05, 1.2213])
    other = np.array([0.3869, 0.1005, -0.1353, -0.1018, -0.0909, 0.0805, 0.6483])
    far = np.array([0.8, 0.5, 0.0, 0.0, 0.1, 0.25, -2.0])
    twin = built + SAME_START / 2 * (problem.upper - problem.lower)

    def run(k, x, f):
        return LocalRun(k, x, x, f, 1, "", 0.0)

    runs = [run(0, built, 3.0), run(1, twin, 1.0), run(2, far, 2.0), run(3, other, 4.0)]
    context = SimpleNamespace(lower=problem.lower, upper=problem.upper, problem=problem,
                              requirement=req, executor=InProcessExecutor(),
                              compare_with=None, robot="ur5", log=print)
    archive = SimpleNamespace(best=SimpleNamespace(x=built), runs=runs)
    starts, judged = start_designs(context, archive, ExactSettings(starts=3),
                                   study.multistart)
    assert judged == 2  # the twin of the study's design and that design itself are not judged
    assert [o for o, _ in starts] == ["study", "nested minimum", "nested minimum"]
    judge = ExactJudge(problem, req, ExactSettings())
    Ms = [judge(x).evaluation.M for _, x in starts[1:]]
    assert Ms == sorted(Ms)
    one, _ = start_designs(context, archive, ExactSettings(starts=1), study.multistart)
    assert len(one) == 1 and one[0][0] == "study"
