"""The study pipeline: config validation, determinism, no lost results, bad input."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import FIXTURE_RESULTS

from optdesign.errors import ConfigError
from optdesign.optimize.multistart import LocalRun, merge_minima, start_points
from optdesign.study.config import load_study
from optdesign.study.evaluator import NestedEvaluator

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = (ROOT / "studies" / "filippeschi2021_paper.toml").read_text()


def tiny_study(tmp_path, name="tiny", robots='["ur5p1"]', methods='["nested"]', extra=""):
    """The default study cut down to a few cheap starts (same model, same bounds)."""
    text = DEFAULT.replace('name = "filippeschi2021_paper"', f'name = "{name}"')
    text = text.replace('robots = ["ur5", "ur5p1", "panda"]', f"robots = {robots}")
    text = text.replace('methods = ["nested", "lifted", "hopping"]', f"methods = {methods}")
    text = text.replace('output = "results/filippeschi2021_paper"',
                        f'output = "{tmp_path / "out"}"')
    text = text.replace("starts = 64", "starts = 3")
    text = text.replace("max_local_evaluations = 400", "max_local_evaluations = 40")
    text = text.replace("starts = 6\n", "starts = 1\n").replace("starts = 3\n", "starts = 1\n")
    # basin hopping: one chain, one generation of two perturbations of one elite; the
    # descent from one optimum, a short CMA-ES, a coarse sweep
    for k, v in [("elite", 1), ("per_elite", 2), ("coordinate_moves", 1), ("generations", 1),
                 ("chains", 1),
                 ("elites", 1), ("cma_evaluations", 200), ("grid_points", 91),
                 ("swap_solves", 20), ("kick_passes", 1), ("settle_solves", 1)]:
        text = re.sub(rf"^{k} = \d+", f"{k} = {v}", text, flags=re.M)
    p = tmp_path / f"{name}.toml"
    p.write_text(text + extra)
    return p


def with_sub_table(text: str, robot: str, body: str) -> str:
    """``text`` with its ``[hopping.<robot>]`` sub-table (if any) replaced by one of ``body``."""
    text = re.sub(rf"^\[hopping\.{robot}\]\n(?:(?!\[).*\n)*", "", text, flags=re.M)
    return text + f"\n[hopping.{robot}]\n{body}"


def run_cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "optdesign", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)


def test_default_study_is_the_papers_setting():
    """Rule (paper 001 §3.1, §4): bounds, W_u, 6 seeds, MATLAB tolerances as in paper 001."""
    s = load_study("filippeschi2021_paper")
    assert s.bounds["y_s"] == (0.10, 0.60) and s.bounds["z_s"] == (-0.40, 0.10)
    assert s.bounds["beta"] == pytest.approx((-3 * np.pi / 4, 3 * np.pi / 4))
    np.testing.assert_array_equal(s.w_u, [5, 5, 12, 0.5, 0.5, 0.02])
    assert s.ik.seeds == 6 and s.multistart.function_tolerance == 1e-7
    assert s.multistart.x_tolerance == 1e-4 and s.multistart.starts >= 64
    assert s.variables("ur5") == ("x_s", "y_s", "z_s", "x_G", "y_G", "z_G", "beta")
    assert s.variables("panda") == ("x_s", "y_s", "z_s", "x_G", "y_G", "z_G")


@pytest.mark.parametrize("edit, key", [
    (lambda t: t.replace("x_s = [0.35, 0.90]", "x_s = [0.90, 0.35]"), "bounds.x_s"),
    (lambda t: t.replace("z_G = [0.05, 0.30]\n", ""), "bounds.z_G"),
    (lambda t: t.replace('methods = ["nested", "lifted", "hopping"]', 'methods = ["annealing"]'),
     "methods"),
    (lambda t: t.replace('methods = ["nested", "lifted", "hopping"]',
                         'methods = ["nested", "hopping"]'), "methods"),
    (lambda t: t.replace("coordinate_moves = 3", "coordinate_moves = 7"),
     "hopping.coordinate_moves"),
    (lambda t: t.replace("steps = [0.02, 0.05, 0.1]", "steps = [0.02, 2.0]"), "hopping.steps"),
    (lambda t: t.replace("rtol = 1e-6\n", "rtol = 1e-6\npolish_steps = [0.01]\n", 1),
     "hopping.polish_steps"),
    (lambda t: t.replace("rtol = 1e-6\n", "rtol = 1e-6\npolish_patience = 5\n", 1),
     "hopping.polish_patience"),
    (lambda t: with_sub_table(t, "ur5", "polish_steps = []\n"), "hopping.ur5.polish_steps"),
    (lambda t: t.replace("chains = 3", "chains = 5"), "hopping.chains"),
    (lambda t: t.replace("starts = 64", 'starts = "many"'), "multistart.starts"),
    (lambda t: t + "\n[hopping.ur5q]\nchains = 1\n", "hopping.ur5q"),
    (lambda t: with_sub_table(t, "ur5", "chains = 0\n"), "hopping.ur5.chains"),
    (lambda t: with_sub_table(t, "ur5", "chains = 5\n"), "hopping.ur5.chains"),
    (lambda t: with_sub_table(t, "ur5", "generationz = 5\n"), "hopping.ur5.generationz"),
    (lambda t: t.replace('robots = ["ur5", "ur5p1", "panda"]', 'robots = ["ur6"]'), "robots"),
])
def test_invalid_study_names_file_and_key(tmp_path, edit, key):
    """Rule: an invalid study raises ConfigError naming the file and the key."""
    p = tmp_path / "bad.toml"
    p.write_text(edit(DEFAULT))
    with pytest.raises(ConfigError) as err:
        load_study(p)
    assert err.value.key == key and str(p) in str(err.value)


def test_a_hopping_sub_table_sets_the_budget_of_its_robot_only(tmp_path):
    """Rule: ``[hopping.<robot>]`` keys replace ``[hopping]``'s for that robot alone.

    Every key the sub-table lacks comes from ``[hopping]``; the other robots keep
    ``[hopping]``; a study cut down to other robots still loads with the sub-table.
    """
    p = tmp_path / "per_robot.toml"
    p.write_text(with_sub_table(DEFAULT, "ur5", "chains = 1\npatience = 2\n"))
    study, default = load_study(p), load_study("filippeschi2021_paper")
    ur5, base = study.hopping_for("ur5"), default.hopping
    assert (ur5.chains, ur5.patience) == (1, 2)
    assert ur5.generations == base.generations and ur5.steps == base.steps
    assert study.hopping == base
    assert all(study.hopping_for(r) == default.hopping_for(r)
               for r in study.robots if r != "ur5")
    p.write_text(p.read_text().replace('robots = ["ur5", "ur5p1", "panda"]',
                                       'robots = ["panda"]'))
    assert load_study(p).hopping_for("ur5").chains == 1


def test_invalid_study_on_the_cli_is_one_line_exit_2(tmp_path):
    """Rule: the CLI prints one line and exits 2 for an invalid study, no traceback."""
    p = tmp_path / "bad.toml"
    p.write_text(DEFAULT.replace("x_s = [0.35, 0.90]", "x_s = [0.90, 0.35]"))
    r = run_cli("run", p)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "bounds.x_s" in r.stderr


def test_merge_minima_uses_matlab_tolerances():
    """Rule: minima within FunctionTolerance and XTolerance merge; others stay distinct."""
    def run(i, x, f):
        return LocalRun(i, np.zeros(2), np.array(x, float), f, 1, "", 0.0)

    runs = [run(0, [0, 0], 1.0), run(1, [0, 5e-5], 1.0 + 5e-8), run(2, [0, 1e-3], 1.0),
            run(3, [0, 0], 1.0 + 1e-6)]
    minima = merge_minima(runs, 1e-7, 1e-4)
    assert [m.runs for m in minima] == [(0, 1), (2,), (3,)]


def test_start_points_are_seeded_and_inside_the_bounds():
    """Rule: same seed → same starts, other seed → other starts; all within the bounds."""
    lo, hi = np.zeros(3), np.array([1.0, 2.0, 3.0])
    a, b, c = start_points(lo, hi, 50, 1), start_points(lo, hi, 50, 1), start_points(lo, hi, 50, 2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c) and ((a >= lo) & (a <= hi)).all()


def test_nested_evaluator_follows_algorithm_1():
    """Rule: μ̃_i is the best κ-feasible μ̃ over the seeds, else the penalty; M = Σ λ μ̃."""
    s = load_study("filippeschi2021_paper")
    ev = NestedEvaluator(s, "ur5p1")
    x = np.array([0.6, 0.3, -0.05, 0.0, 0.0, 0.15])
    e = ev.evaluate(x)
    assert e.M == pytest.approx(float(np.dot(ev.points.lam, e.mu)), rel=1e-12)
    assert ((e.kappa < ev.kappa_max) | ~e.feasible).all()
    # far away the robot reaches nothing: every point is penalised
    far = ev.evaluate(np.array([0.9, 0.6, -0.4, 0.15, 0.15, 0.3]) * [4, 1, 1, 1, 1, 1])
    assert not far.feasible.any() and (far.mu >= s.penalty).all()



def test_one_infeasible_low_weight_point_is_infeasible_although_m_is_below_the_penalty():
    """Rule: a design is infeasible iff M ≥ penalty × min λ (one point of λ < 1 adds < 1e8)."""
    from dataclasses import replace

    s = replace(load_study("filippeschi2021_paper"), penalty_mode="flat")   # graded only adds more
    ev = NestedEvaluator(s, "ur5")
    rec = json.loads((FIXTURE_RESULTS / "filippeschi2021_paper" / "ur5.json").read_text())
    x = ev.vector(rec["design"])
    lam = ev.points.lam
    i_far, i_ok = int(np.argmin(lam)), int(np.argmax(lam))
    assert lam[i_far] < 1.0
    pair = ev.points.take([i_ok, i_far])
    pair.poses_at_origin[1, :3, 3] += [3.0, 0.0, 0.0]   # 3 m further: out of the UR5's reach
    ev.points = pair
    e = ev.evaluate(x)
    assert e.feasible.tolist() == [True, False]
    assert e.M < s.penalty                    # the old test "M < penalty" would call it feasible
    assert ev.infeasible_from == pytest.approx(s.penalty * lam[i_far])
    assert e.M >= ev.infeasible_from
    ev.points = pair.take([0])
    assert ev.evaluate(x).M < ev.infeasible_from


def _summary(out):
    return json.loads((Path(out) / "summary.json").read_text())


def test_same_seed_same_summary_other_seed_differs_and_workers_agree(tmp_path):
    """Rule: same seed → identical summary.json; --workers 1 and 2 agree; another seed not."""
    study = tiny_study(tmp_path)
    outs = {}
    for label, extra in [("a", ["--workers", "1"]), ("b", ["--workers", "2"]),
                         ("c", ["--workers", "1", "--seed", "7"])]:
        out = tmp_path / label
        r = run_cli("run", study, "--out", out, "--no-figures", "--no-collisions",
                    "--no-progress", *extra)
        assert r.returncode == 0, r.stderr
        outs[label] = _summary(out)
    assert outs["a"] == outs["b"]
    assert outs["a"]["rows"] != outs["c"]["rows"]


def test_basin_hopping_result_does_not_depend_on_the_worker_count(tmp_path):
    """Rule: lifted NLP and basin hopping give the same records on 1 or 2 workers.

    The perturbations come from the seed, each solve is deterministic, and results are
    gathered in proposal order.
    """
    study = tiny_study(tmp_path, robots='["ur5"]', methods='["nested", "lifted", "hopping"]')
    recs = {}
    for label, w in [("one", "1"), ("two", "2")]:
        out = tmp_path / label
        r = run_cli("run", study, "--out", out, "--no-figures", "--no-collisions",
                    "--no-progress", "--workers", w)
        assert r.returncode == 0, r.stderr
        recs[label] = json.loads((out / "ur5.json").read_text())
    a, b = recs["one"], recs["two"]
    assert a["hopping"]["solves"] and a["hopping"]["generations_run"] == 1
    assert a["M"] == b["M"] and a["design"] == b["design"]
    strip = [{k: v for k, v in s.items() if k != "wall_time"} for s in a["hopping"]["solves"]]
    assert strip == [{k: v for k, v in s.items() if k != "wall_time"}
                     for s in b["hopping"]["solves"]]


def test_results_are_not_overwritten_without_force(tmp_path):
    """Rule: a second run into a folder with results refuses (exit 2) unless --force."""
    study = tiny_study(tmp_path)
    out = tmp_path / "res"
    args = ["run", study, "--out", out, "--workers", "1", "--no-figures", "--no-collisions",
            "--no-progress"]
    assert run_cli(*args).returncode == 0
    before = (out / "summary.json").read_bytes()
    r = run_cli(*args, "--seed", "9")
    assert r.returncode == 2 and "--force" in r.stderr
    assert (out / "summary.json").read_bytes() == before
    assert run_cli(*args, "--seed", "9", "--force").returncode == 0


def test_every_start_infeasible_is_a_recorded_outcome(tmp_path):
    """Rule: a study whose every start is infeasible finishes and records it as such."""
    text = tiny_study(tmp_path).read_text().replace("x_s = [0.35, 0.90]", "x_s = [3.0, 4.0]")
    study = tmp_path / "far.toml"
    study.write_text(text)
    out = tmp_path / "far"
    r = run_cli("run", study, "--out", out, "--workers", "1", "--no-figures",
                "--no-collisions", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "every start ended infeasible" in r.stdout
    rec = json.loads((out / "ur5p1.json").read_text())
    assert rec["all_feasible"] is False and rec["nested"]["feasible_minima"] == 0


def test_a_lifted_start_that_raises_is_a_recorded_failure():
    """Rule: a start the NLP refuses (here outside the bounds) is recorded, not raised.

    Basin hopping runs many lifted solves; one bad start must not end the study and lose its
    results (a design 1e-16 beyond a bound once ended a whole study).
    """
    from optdesign.study.run import LiftedSolver

    solver = LiftedSolver(load_study("filippeschi2021_paper"), "ur5")
    ev = solver.evaluator
    rec = solver((ev.upper + 0.1, None))
    assert not rec["result"].success and rec["result"].status.startswith("error:")
    assert "M_reverified" not in rec
    on_bound = ev.upper + 1e-12 * (ev.upper - ev.lower)  # round-off beyond a bound: accepted
    assert solver.problem.initial_guess(on_bound, np.zeros((21, 6))).shape[0] > 0


def test_a_robot_run_alone_gets_the_seed_it_has_in_the_full_study():
    """Rule: `optdesign run --robots R` gives R the seeds (hence starts) of the full study.

    The seed of a robot is derived from its place in the study file's robot list, not from
    its place among the robots selected for this run.
    """
    from optdesign.study.run import robot_index

    study = load_study("filippeschi2021_paper")
    for name in study.robots:
        alone = study.with_overrides(robots=(name,))
        assert robot_index(alone, name) == robot_index(study, name) == study.robots.index(name)


def test_pooled_chains_each_lift_their_own_nested_starts(tmp_path):
    """Rule (``[hopping] chains``): each chain lifts its own nested starts.

    Chain c lifts the minima of its own nested starts and hops independently; the record
    lists every chain, its solves carry their chain, and the final M is at most every
    chain's best (the pool's best, then the descent's).
    """
    study = tiny_study(tmp_path, robots='["ur5"]', methods='["nested", "lifted", "hopping"]')
    text = re.sub(r"^starts = \d+", "starts = 4", study.read_text(), count=1, flags=re.M)
    text = re.sub(r"^from_starts = \d+", "from_starts = 2", text, flags=re.M)
    # two chains for the UR5 through its own sub-table (the budget of one robot)
    study.write_text(with_sub_table(re.sub(r"^chains = \d+", "chains = 1", text, flags=re.M),
                                    "ur5", "chains = 2\n"))
    assert load_study(study).hopping_for("ur5").chains == 2
    out = tmp_path / "chains"
    r = run_cli("run", study, "--out", out, "--no-figures", "--no-collisions", "--no-progress",
                "--workers", "1")
    assert r.returncode == 0, r.stderr
    rec = json.loads((out / "ur5.json").read_text())
    h = rec["hopping"]
    assert len(h["chains"]) == 2 and h["settings"]["chains"] == 2
    starts_1 = [s for s in h["solves"] if s["chain"] == 1 and s["origin"][0] == "start"]
    # its starts are nested minima reached from nested starts 2 and 3 only
    own = [m["x"] for m in rec["nested"]["minima"] if set(m["runs"]) <= {2, 3}]
    assert starts_1 and all(s["start_x"] in own for s in starts_1)
    finite = [c["best_M"] for c in h["chains"] if c["best_M"] is not None]
    assert finite and rec["M"] <= min(finite) * (1 + 1e-12)
    # the closed-form descent (one elite here) ran on the pool, and
    # then one pass of design kicks (kick_passes = 1) from the best: one per variable and
    # sign, less those a bound leaves in place
    d = h["descent"]
    descents = [s for s in d["starts"] if s["kick_pass"] == 0]
    kicks = [s for s in d["starts"] if s["kick_pass"] >= 1]
    assert d["settings"]["elites"] == 1 and len(descents) == 1
    assert descents[0]["kick"] is None
    assert descents[0]["cma_evaluations"] > 0  # the UR5: a CMA-ES on the closed form
    n_x = len(rec["variables"])
    assert {s["kick_pass"] for s in kicks} == {1} and 0 < len(kicks) <= 2 * n_x
    assert len({tuple(s["kick"]) for s in kicks}) == len(kicks)
    # last, one settling solve (settle_solves = 1) from the best, after the kicks
    assert [s["origin"][0] for s in h["solves"]][-2:] == ["descent", "settle"]
    # the stage reports: the hopping's steps in order, each from the M the last one left
    assert [s["name"] for s in rec["stages"]] == ["nested", "lifted", "hopping"]
    hop = rec["stages"][-1]
    steps = {s["name"]: s for s in hop["details"]["steps"]}
    names = list(steps)
    assert names[0] == "coarse" and names[-1] == "settle" and {"descent", "kicks"} <= set(names)
    assert steps["settle"]["solves"] == 1
    assert all(steps[b]["M_before"] == steps[a]["M_after"] for a, b in zip(names, names[1:]))
    # (optima within the hopping's rtol = 1e-6 of each other are a tie: the first found wins)
    assert rec["M"] <= steps["settle"]["M_before"] * (1 + 1e-6)
    assert steps["settle"]["M_before"] <= steps["descent"]["M_before"] * (1 + 1e-12)
    assert hop["M_before"] == rec["stages"][1]["M_after"] and rec["M"] == hop["M_after"]
