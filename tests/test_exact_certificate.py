"""The certificate of buildable configurations (``optdesign.optimize.exact_certificate``)."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import COLLISION_FREE_40MM, FIXTURE_RESULTS

from optdesign.collision import CollisionChecker, build_robot_geometry, build_scene
from optdesign.errors import InputError
from optdesign.ik.certify import kappa_feasible_candidates
from optdesign.optimize.exact_certificate import certify_buildable, requirement_of
from optdesign.optimize.exact_judge import ExactJudge
from optdesign.optimize.settings import ExactSettings
from optdesign.robots import Robot
from optdesign.study.config import load_study
from optdesign.study.problem import design_problem

#: A UR5 design of the collision-free study (the exact judge's choice on the default
#: settings) at which E1 and E2 have several κ-feasible branches that pass the meshes.
DESIGN = {"x_s": 0.4503075613120807, "y_s": 0.10000000000032427, "z_s": -0.39999999999893243,
          "x_G": 0.03089163036520035, "y_G": -0.040599998880016225, "z_G": 0.08818462301885766,
          "beta": 0.27129679682017177}


@pytest.fixture(scope="module")
def case():
    """The UR5 problem on the points E1 and E2, and each point's passing candidates by μ̃."""
    study = load_study(COLLISION_FREE_40MM)
    full = design_problem(study, "ur5")
    problem = replace(full, points=full.points.take([0, 1]))
    x = problem.vector(DESIGN)
    p_s, design = problem.split(x)
    robot = Robot(problem.spec, design)
    cands = kappa_feasible_candidates(robot, problem.target_poses(p_s), w_u=problem.w_u,
                                      kappa_max=problem.kappa_max)
    judge = ExactJudge(problem, requirement_of(study.clearance), ExactSettings())
    checker = CollisionChecker(build_robot_geometry(robot), build_scene(problem.patient, p_s))
    passing = []
    for mu, Q in cands:
        ok = [j for j in np.argsort(mu, kind="stable")
              if judge._shortfall(checker, robot, Q[j])[0] == 0.0]
        passing.append([(float(mu[j]), Q[j]) for j in ok])
    return study, problem, passing


def _record(problem, chosen):
    """A record storing, at each point, the configuration ``chosen[i]`` = (μ̃, q)."""
    return {"design": DESIGN,
            "points": [{"name": n, "feasible": True, "mu": mu, "q": list(map(float, q))}
                       for n, (mu, q) in zip(problem.points.names, chosen)]}


def test_the_best_passing_configurations_are_certified(case):
    """Rule: stored configurations that are the best passing candidates pass the certificate."""
    study, problem, passing = case
    assert all(len(p) >= 2 for p in passing)  # the case has a rival to each point's second
    cert = certify_buildable(problem, _record(problem, [p[0] for p in passing]),
                             study.clearance)
    assert cert.certified and not cert.failing
    assert all(p.stored_passes and p.best_rival_mu is None for p in cert.points)
    assert cert.as_record()["points_certified"] == 2


def test_a_stored_configuration_that_is_not_the_best_passing_one_fails_naming_the_point(case):
    """Rule: a lower candidate that passes the meshes fails the certificate at its point.

    E2 stores its second-best passing candidate: the certificate fails at E2 alone, and its
    best rival is E2's best passing candidate (the lowest buildable μ̃ there).
    """
    study, problem, passing = case
    chosen = [passing[0][0], passing[1][1]]
    cert = certify_buildable(problem, _record(problem, chosen), study.clearance)
    assert not cert.certified
    assert [p.name for p in cert.failing] == ["E2"]
    bad = cert.failing[0]
    assert bad.stored_passes and bad.rivals >= 1 and bad.checked >= 1
    assert bad.best_rival_mu == pytest.approx(passing[1][0][0], rel=1e-12)
    assert bad.best_rival_mu < chosen[1][0]
    lam = problem.points.lam
    assert cert.M_stored == pytest.approx(lam[0] * chosen[0][0] + lam[1] * chosen[1][0])
    assert cert.M_best_rivals == pytest.approx(lam[0] * chosen[0][0]
                                               + lam[1] * bad.best_rival_mu)


def test_the_record_must_hold_the_problems_points(case):
    """Rule: a record of other points than the problem's is refused, not misread."""
    study, problem, passing = case
    rec = _record(problem, [p[0] for p in passing])
    rec["points"] = rec["points"][::-1]
    with pytest.raises(InputError, match="points"):
        certify_buildable(problem, rec, study.clearance)


def _cert(points_certified=1, rival=8.7e-6):
    pts = [{"name": "E1", "certified": rival is None, "stored_passes": True,
            "mu_stored": 7.194e-5, "candidates": 8, "rivals": 6, "checked": 1,
            "best_rival_mu": rival, "best_rival_q": None},
           {"name": "E2", "certified": True, "stored_passes": True, "mu_stored": 4.6e-5,
            "candidates": 8, "rivals": 0, "checked": 0, "best_rival_mu": None,
            "best_rival_q": None}]
    return {"certified": rival is None, "points_certified": points_certified, "points": pts,
            "candidates_checked": 1, "grid_points": None, "bisections": None, "lift": 0.05,
            "wall_time": 3.0, "cpu_time": 2.0, "M_stored": 3e-4,
            "M_best_rivals": 3e-4 if rival is None else 2e-4}


def test_the_summary_table_names_each_failing_point_with_its_best_rival():
    """Rule: one row per robot: points certified / all, candidates checked, best rivals."""
    from optdesign.study.buildable_certificate import markdown, verdict

    L = markdown({"ur5": _cert(), "ur5p1": _cert(2, None), "panda": None})
    rows = {line.split(" | ")[0][2:]: [c.strip() for c in line.strip("|").split("|")]
            for line in L if line.startswith("| ") and not line.startswith("| robot")}
    assert rows["ur5"][1:6] == ["1/2", "1", "**E1** 8.7e-06 (7.194e-05)",
                                "3.0000 → 2.0000", "3 (2)"]
    assert rows["ur5p1"][1:5] == ["2/2", "1", "none lower", "3.0000 → 3.0000"]
    assert rows["panda"][1] == "no closed form"
    assert "E1 a buildable μ̃ 8.7e-06 below the stored 7.194e-05" in verdict("ur5", _cert())
    assert markdown({"ur5": None}) == []


def test_a_folder_keeps_its_certificates_until_a_record_changes(tmp_path, monkeypatch):
    """Rule: certificate.json is reused for an unchanged record and recomputed for a new one."""
    from optdesign.study import buildable_certificate as bc

    calls = []
    monkeypatch.setattr(bc, "robot_certificate",
                        lambda study, name, rec: calls.append(name) or _cert())
    study = load_study(COLLISION_FREE_40MM)
    records = {"ur5": {"M": 1e-3, "design": DESIGN}, "ur5p1": {"M": 2e-4, "design": DESIGN}}
    first = bc.folder_certificates(study, records, tmp_path)
    assert calls == ["ur5", "ur5p1"] and (tmp_path / bc.FILE).exists()
    assert bc.folder_certificates(study, records, tmp_path) == first and len(calls) == 2
    records["ur5p1"] = {"M": 1.9e-4, "design": DESIGN}
    bc.folder_certificates(study, records, tmp_path)
    assert calls == ["ur5", "ur5p1", "ur5p1"]
    assert bc.folder_certificates(load_study("filippeschi2021_paper"), records, tmp_path) == {}


def test_check_certificate_on_a_study_without_the_mesh_requirement_says_so():
    """Rule: `optdesign check --certificate` on the paper's problem keeps its exit code.

    That study has no collision-free requirement, so there is no mesh certificate to make;
    the check says so and its exit code is the recomputation's alone.
    """
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "-m", "optdesign", "check",
                        str(FIXTURE_RESULTS / "filippeschi2021_paper"), "--certificate"],
                       capture_output=True, text=True, cwd=root)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "certificate: the study has no collision-free requirement" in r.stdout


def test_the_certificates_candidates_hold_the_descents_best_of_each_point():
    """Rule: the refined candidates contain the closed-form descent's best of every point.

    On the UR5+1 (a 7-joint chain: grid and κ̃ bisections), the least μ̃ over each point's
    candidates is :func:`boundary_refined_best`'s, so the certificate sees every
    configuration the descent can choose.
    """
    from optdesign.ik.certify import boundary_refined_best

    study = load_study("filippeschi2021_paper")
    problem = design_problem(study, "ur5p1")
    x = np.array([0.66, 0.1, -0.39, 0.014, 0.119, 0.057])
    p_s, design = problem.split(x)
    robot = Robot(problem.spec, design)
    T = problem.target_poses(p_s)
    kw = dict(w_u=problem.w_u, kappa_max=problem.kappa_max, grid_points=181, bisections=20)
    best, _ = boundary_refined_best(robot, T, **kw)
    cands = kappa_feasible_candidates(robot, T, **kw)
    least = np.array([mu.min() if len(mu) else np.inf for mu, _ in cands])
    assert np.isfinite(best).sum() >= 15
    np.testing.assert_array_equal(least, best)
    assert all(len(mu) == len(Q) for mu, Q in cands)
