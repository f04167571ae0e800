"""The relaxation of the design box (optdesign.optimize.relaxation, optdesign.study.relaxation).

The search's rules are checked on a judge whose buildable designs are known: every point
passes exactly when x_s ≤ 0.305 m (below the box's lower bound of 0.35 m), so the smallest
relaxation that admits one moves ``x_s ≥`` by two steps of 25 mm.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from optdesign.optimize.exact_judge import Judgement
from optdesign.optimize.executor import InProcessExecutor
from optdesign.optimize.relaxation import (
    Bound,
    bound_steps,
    bounds_to_try,
    find_relaxation,
    relaxed_box,
    steps_used,
)
from optdesign.optimize.settings import ExactSettings, RelaxationSettings
from optdesign.problem import Evaluation

NAMES = ("x_s", "y_s", "beta")
LOWER = np.array([0.35, 0.10, math.radians(-135.0)])
UPPER = np.array([0.90, 0.60, math.radians(135.0)])
X_BEST = np.array([0.36, 0.30, 0.0])  # 10 mm from x_s's lower bound, far from the others
SMALL = RelaxationSettings(evaluations=60, sigmas=(0.05,), optimise_evaluations=1)


def _judgement(x: np.ndarray, threshold: float) -> Judgement:
    """Two points: the second passes exactly when x_s ≤ threshold (graded beyond it)."""
    short = max(0.0, float(x[0]) - threshold)
    ok = np.array([True, short == 0.0])
    mu = np.where(ok, 1e-4, 1e8 * (1.0 + short))
    ev = Evaluation(x=np.asarray(x, float).copy(), M=float(mu.sum()), mu=mu,
                    q=np.zeros((2, 6)), kappa=np.ones(2), pose_err=np.zeros((2, 2)),
                    feasible=ok, n_solutions=np.ones(2, dtype=int))
    return Judgement(ev, np.array([0.0, short]), np.ones(2, dtype=int),
                     ("", "" if ok[1] else "self contact"))


def buildable_below(problem, requirement, settings):
    """Judge factory: buildable exactly when x_s ≤ ``requirement`` (a number here)."""
    return lambda item: _judgement(item[0], requirement)


def never_buildable(problem, requirement, settings):
    """Judge factory: no design is buildable (the shortfall shrinks towards low x_s)."""
    return lambda item: _judgement(item[0], -10.0)


def _find(threshold, factory, settings=SMALL):
    return find_relaxation((None, threshold, ExactSettings(population=8)), X_BEST, NAMES,
                           LOWER, UPPER, settings, 3, 0.05, InProcessExecutor(),
                           factory=factory)


def test_bound_steps_are_the_length_step_and_the_angle_step_in_radians():
    step = bound_steps(NAMES, RelaxationSettings(length_step=0.02, angle_step_deg=4.0))
    assert step == pytest.approx([0.02, 0.02, math.radians(4.0)])


def test_only_bounds_within_one_step_of_the_design_are_tried_nearest_first():
    step = bound_steps(NAMES, RelaxationSettings())
    x = np.array([0.36, 0.59, 0.0])  # 10 mm above x_s's lower, 10 mm below y_s's upper bound
    x[1] = 0.595  # 5 mm: nearer than x_s
    tried = bounds_to_try(x, LOWER, UPPER, step, NAMES, 5)
    assert [b.label for b in tried] == ["y_s ≤", "x_s ≥"], "nearest first, far ones left out"
    assert bounds_to_try(x, LOWER, UPPER, step, NAMES, 1) == [Bound(1, "y_s", True)], \
        "at most bounds_tried of them"


def test_relaxed_box_moves_each_named_bound_outwards_by_its_steps():
    step = bound_steps(NAMES, RelaxationSettings())
    lo, hi = relaxed_box(LOWER, UPPER, step, [(Bound(0, "x_s", False), 2),
                                              (Bound(2, "beta", True), 1)])
    assert lo == pytest.approx([0.30, 0.10, LOWER[2]])
    assert hi == pytest.approx([0.90, 0.60, math.radians(140.0)])


def test_steps_used_counts_whole_steps_beyond_the_bound():
    step = bound_steps(NAMES, RelaxationSettings())
    b = Bound(0, "x_s", False)
    assert steps_used(np.array([0.36, 0.3, 0.0]), LOWER, UPPER, step, b) == 0, "inside"
    assert steps_used(np.array([0.34, 0.3, 0.0]), LOWER, UPPER, step, b) == 1
    assert steps_used(np.array([0.30, 0.3, 0.0]), LOWER, UPPER, step, b) == 2, \
        "exactly two steps beyond is two steps, not three"
    assert steps_used(np.array([0.2999, 0.3, 0.0]), LOWER, UPPER, step, b) == 3


def test_the_smallest_relaxation_found_is_the_one_the_buildable_designs_need():
    out, chosen, _ = _find(0.305, buildable_below)
    assert out.tried == [Bound(0, "x_s", False)], "only x_s's lower bound is near the design"
    assert out.moves == ((Bound(0, "x_s", False), 2),), \
        "designs with x_s ≤ 0.305 m are buildable: two steps of 25 mm admit them, one does not"
    assert out.relaxed_lower == pytest.approx([0.30, 0.10, LOWER[2]])
    assert chosen is not None and chosen.buildable
    assert chosen.best.evaluation.x[0] <= 0.305 + 1e-12
    steps = [a.moves[0][1] for a in out.attempts]
    assert steps[0] == SMALL.max_steps, "the first search relaxes by the steps allowed"
    assert steps[-1] == 1 and not out.attempts[-1].buildable, \
        "fewer steps are tried until one admits no buildable design"
    assert out.open_box is not None and out.open_box.buildable, \
        "the open box is searched first: its design (x_s ≤ 0.305 m) is the first start"


def test_no_buildable_design_within_the_steps_allowed_is_reported_as_such():
    from optdesign.study.relaxation import verdict

    out, chosen, _ = _find(None, never_buildable)
    assert out.moves is None and chosen is None
    assert [a.moves for a in out.attempts] == [((Bound(0, "x_s", False), 4),)], \
        "one bound tried, at the steps allowed; no pairs from a single bound"
    assert "no relaxation found within 4 steps" in verdict("arm", out)
    box = out.open_box
    assert box is not None, "the open box is searched before the bound's box"
    assert {(b.label, k) for b, k in box.moves} == {
        (f"{n} {side}", 4) for n in NAMES for side in ("≥", "≤")}, \
        "the open box moves every bound by the steps allowed"
    assert out.evaluations == box.evaluations + sum(a.evaluations for a in out.attempts)


def test_max_steps_zero_turns_the_relaxation_off():
    out, chosen, _ = _find(0.305, buildable_below, RelaxationSettings(max_steps=0))
    assert out.attempts == [] and chosen is None and out.moves is None


@pytest.mark.parametrize("table, key", [
    ("[relaxation]\nmax_step = 3\n", "relaxation.max_step"),
    ("[relaxation]\nsigmas = []\n", "relaxation.sigmas"),
    ("[relaxation]\nlength_step = -0.01\n", "relaxation.length_step"),
    ("[relaxation]\nseeds = 0\n", "relaxation.seeds"),
])
def test_bad_relaxation_settings_get_the_one_line_error(tmp_path, table, key):
    f = tmp_path / "relaxed.toml"
    f.write_text('base = "filippeschi2021"\nname = "relaxed"\n' + table)
    r = subprocess.run([sys.executable, "-m", "optdesign", "run", str(f), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert str(f) in r.stderr and key.split(".")[-1] in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_relaxed_study_moves_the_bounds_in_the_units_of_the_study_file():
    from optdesign.study.config import load_study
    from optdesign.study.relaxation import relaxed_study

    study = load_study("filippeschi2021")
    lo, hi = study.bounds_of("ur5")
    lo2 = lo.copy()
    lo2[0] -= 0.05
    hi2 = hi.copy()
    hi2[-1] += math.radians(5.0)
    sub = relaxed_study(study, "ur5", lo2, hi2)
    assert sub.robots == ("ur5",) and sub.name == "filippeschi2021_relaxed_ur5"
    assert sub.bounds["x_s"] == pytest.approx((0.30, 0.90))
    assert sub.raw["bounds"]["beta_deg"] == pytest.approx([-135.0, 140.0]), "degrees in the file"
    assert sub.bounds_of("ur5")[1][-1] == pytest.approx(math.radians(140.0))
    assert study.bounds["x_s"] == pytest.approx((0.35, 0.90)), "the study itself is unchanged"


def _results_folder(tmp_path):
    """A results folder of the default study as the tool writes it (no records needed)."""
    from optdesign.results_format import write_json
    from optdesign.results_format.provenance import FILE, provenance
    from optdesign.study.config import load_study
    from optdesign.study.relaxation import study_file_text

    folder = tmp_path / "results"
    folder.mkdir()
    text = study_file_text(load_study("filippeschi2021"))
    (folder / "study.toml").write_text(text)
    write_json(folder / FILE, provenance(text, seed=2021, command="test"))
    return folder


def _relax_cli(*args):
    return subprocess.run([sys.executable, "-m", "optdesign", "relax", *map(str, args),
                           "--no-progress"], capture_output=True, text=True)


def test_relax_never_replaces_its_files_without_force(tmp_path):
    folder = _results_folder(tmp_path)
    (folder / "relaxation.json").write_text("{}")
    r = _relax_cli(folder)
    assert r.returncode == 2 and "relaxation.json" in r.stderr and "--force" in r.stderr, \
        r.stderr
    assert (folder / "relaxation.json").read_text() == "{}", "the file is left as it was"


def test_relax_never_replaces_a_relaxed_folder_it_did_not_write(tmp_path):
    folder = _results_folder(tmp_path)
    (folder / "relaxed").mkdir()
    (folder / "relaxed" / "notes.txt").write_text("mine")
    r = _relax_cli(folder, "--force")
    assert r.returncode == 2 and "did not write" in r.stderr, r.stderr
    assert (folder / "relaxed" / "notes.txt").read_text() == "mine"


def test_relax_names_a_robot_the_study_does_not_have(tmp_path):
    r = _relax_cli(_results_folder(tmp_path), "--robots", "kuka")
    assert r.returncode == 2 and "kuka" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_the_relaxation_file_is_not_taken_for_a_robot_record(tmp_path):
    """Rule: relaxation.json sits beside the records, and check/collide/export skip it."""
    from optdesign.results_format.files import record_candidates

    for name in ("ur5.json", "relaxation.json", "summary.json"):
        (tmp_path / name).write_text("{}\n")
    assert [p.name for p in record_candidates(tmp_path)] == ["ur5.json"]


def test_the_open_box_is_searched_from_the_best_design_then_from_the_other_starts():
    """Rule: the open box's searches start at x_best, then at ``open_starts`` in order."""
    seen = []

    def recording(problem, requirement, settings):
        judge = never_buildable(problem, requirement, settings)

        def call(item):
            seen.append(np.asarray(item[0]).copy())
            return judge(item)
        return call

    other = np.array([0.80, 0.50, 0.5])
    find_relaxation((None, None, ExactSettings(population=8)), X_BEST, NAMES, LOWER, UPPER,
                    RelaxationSettings(evaluations=8, sigmas=(0.05,), optimise_evaluations=1,
                                       max_steps=1),
                    3, 0.05, InProcessExecutor(), factory=recording, open_starts=[other])
    first = [seen[0], seen[8]]  # each search's first design is its start (population 8)
    assert np.allclose(first[0], X_BEST) and np.allclose(first[1], other), \
        "the second search of the open box starts at the first of the other starts"


def test_of_several_runs_the_smallest_relaxation_is_kept_and_every_run_is_listed():
    """Of several runs the smallest relaxation is kept, and every run is listed.

    Rule: runs are ranked found before none, then by the steps moved in all, then by M;
    relaxation.md lists each run's seed and outcome when there is more than one.
    """
    from types import SimpleNamespace as NS

    from optdesign.study.relaxation import markdown, relaxation_rank

    xs = Bound(0, "x_s", False)
    ys = Bound(1, "y_s", True)

    def run(moves, M=None):
        best = None if M is None else NS(evaluation=NS(M=M))
        return NS(moves=moves, best=best)

    none, two, one_high, one_low = (run(None), run(((xs, 2),), 9e-4),
                                    run(((ys, 1),), 12e-4), run(((xs, 1),), 11e-4))
    ranked = sorted([none, two, one_high, one_low], key=relaxation_rank)
    assert ranked == [one_low, one_high, two, none]
    rec = {"verdict": "arm: with x_s ≥ …", "tried": ["x_s ≥"], "evaluations": 30,
           "attempts": [], "open_box": None, "relaxed_bounds": None,
           "runs": [{"seed": 7, "moves": None, "M": None, "evaluations": 10},
                    {"seed": 8, "moves": [{"bound": "x_s ≥", "steps": 1}], "M": 11e-4,
                     "evaluations": 20}]}
    text = markdown({"arm": rec}, "optdesign relax DIR --seeds 2")
    assert "| 7 | none | – | 10 |" in text and "| 8 | x_s ≥ by 1 | 11.0000e-4 | 20 |" in text
    rec["runs"] = rec["runs"][:1]
    assert "| seed |" not in markdown({"arm": rec}, "optdesign relax DIR")
