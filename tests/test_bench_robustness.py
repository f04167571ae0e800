"""The robustness benchmark's budget overrides (optdesign bench robustness --set)."""

import pytest

from optdesign.bench.robustness import _design_spread, _study_with
from optdesign.study.config import load_study


def test_set_overrides_only_the_hopping_table(tmp_path):
    """Rule: --set KEY=VALUE changes that [hopping] key and nothing else of the study."""
    path = _study_with("filippeschi2021_paper", ["generations=20", "patience=6"], tmp_path)
    base, s = load_study("filippeschi2021_paper"), load_study(path)
    assert (s.hopping.generations, s.hopping.patience) == (20, 6)
    assert s.hopping.per_elite == base.hopping.per_elite
    assert s.multistart == base.multistart and s.lifted == base.lifted
    assert s.bounds == base.bounds


def test_set_without_equals_is_refused(tmp_path):
    """Rule: a malformed override is an error, not silently ignored."""
    with pytest.raises(RuntimeError, match="KEY=VALUE"):
        _study_with("filippeschi2021_paper", ["generations"], tmp_path)


def test_design_spread_reports_mm_and_degrees():
    """Rule: the design spread is the per-variable range over seeds, mm for lengths, ° for β."""
    text = _design_spread([[0.1, 0.0], [0.103, 0.01745329]], ["x_s", "beta"])
    assert text == "x_s 3 mm, beta 1.0°"


def _stored_run(seed, chains):
    x = [0.6, 0.1, -0.39, 0.01, 0.12, 0.06, 2.0]
    names = ["x_s", "y_s", "z_s", "x_G", "y_G", "z_G", "beta"]
    rob = {"M": min(chains) * 0.99e-4, "method": "hopping", "design": dict(zip(names, x)),
           "x": x, "variables": names, "bounds": {}, "M_nested": 4e-4,
           "M_before_hopping": 2e-4, "M_after_hopping": min(chains) * 0.99e-4,
           "M_before_polish": min(chains) * 1e-4, "polish_cost": 10.0,
           "M_chains": [m * 1e-4 for m in chains], "wall_time": {"nested": 1.0, "hopping": 2.0},
           "near_best": []}
    return {"seed": seed, "wall_time": 3.0, "command": "optdesign run", "robots": {"ur5": rob}}


def test_chain_table_gives_the_spread_of_the_best_of_the_first_k_chains(tmp_path):
    """Rule: the chains table's column k is the spread over seeds of min(first k chains).

    Seeds' chains (1.5, 1.3, 1.4), (1.3, 1.6, 1.3), (1.31, 1.3, 1.5): the first chains alone
    spread 1.5 / 1.3 − 1 = 15.4 %, the best of two or three 1.3 everywhere: 0.0 %.
    """
    import json
    from argparse import Namespace

    from optdesign.bench.robustness import run

    stored = {"study": "filippeschi2021_paper", "seeds": [1, 2, 3], "overrides": ["chains=3"],
              "runs": [_stored_run(1, [1.5, 1.3, 1.4]), _stored_run(2, [1.3, 1.6, 1.3]),
                       _stored_run(3, [1.31, 1.3, 1.5])], "load_average_end": [1.0, 1.0, 1.0]}
    src = tmp_path / "stored.json"
    src.write_text(json.dumps(stored))
    args = Namespace(seeds=[1], from_json=[str(src)], out=str(tmp_path), name="rb", quick=False,
                     robots=None, set=[], study="filippeschi2021_paper")
    assert run(args) == 0
    md = (tmp_path / "rb.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| ur5 | 15.4%"))
    assert row.split(" | ")[1:4] == ["15.4%", "0.0%", "0.0%"]


def test_stored_runs_of_other_robots_merge_per_seed_and_others_are_refused():
    """Rule: runs of one study and seeds but other robots merge seed by seed.

    Each merged run holds the robots of both, its wall time is their sum; files of other
    seeds, or sharing a robot, are refused with the file named.
    """
    from optdesign.bench.robustness import merge_stored

    def stored(robot, seeds, wall):
        runs = []
        for s in seeds:
            r = _stored_run(s, [1.3])
            r["robots"] = {robot: r["robots"]["ur5"]}
            r["wall_time"] = wall
            runs.append(r)
        return {"study": "filippeschi2021_paper", "seeds": seeds, "overrides": [], "runs": runs,
                "load_average_end": [wall, 1.0, 1.0]}

    a, b = stored("ur5", [1, 2], 3.0), stored("ur5p1", [1, 2], 5.0)
    m = merge_stored([("a.json", a), ("b.json", b)])
    assert [r["seed"] for r in m["runs"]] == [1, 2]
    assert all(list(r["robots"]) == ["ur5", "ur5p1"] and r["wall_time"] == 8.0
               for r in m["runs"])
    assert m["merged_from"] == ["a.json", "b.json"] and m["load_average_end"][0] == 5.0
    with pytest.raises(ValueError, match="c.json: seeds"):
        merge_stored([("a.json", a), ("c.json", stored("panda", [1, 3], 1.0))])
    with pytest.raises(ValueError, match="robot ur5 is also in a.json"):
        merge_stored([("a.json", a), ("d.json", stored("ur5", [1, 2], 1.0))])


def test_set_with_a_table_prefix_overrides_that_table_and_bad_values_are_refused(tmp_path):
    """Rule: --set TABLE.KEY=VALUE changes that key of [TABLE]; bare keys stay [hopping].

    The overridden study is validated at once: a value its table refuses, or a table the
    study lacks, is an error naming the key or the table.
    """
    path = _study_with("filippeschi2021_paper", ["chains=1", "descent.kick_passes=1",
                                           "polish_steps=[]"], tmp_path)
    base, s = load_study("filippeschi2021_paper"), load_study(path)
    assert s.hopping.chains == 1 and s.hopping.polish_steps == ()
    assert s.descent.kick_passes == 1
    assert s.descent.elites == base.descent.elites and s.lifted == base.lifted
    with pytest.raises(RuntimeError, match="kick_passes"):
        _study_with("filippeschi2021_paper", ["descent.kick_passes=-1"], tmp_path)
    with pytest.raises(RuntimeError, match=r"no \[nosuch\] table"):
        _study_with("filippeschi2021_paper", ["nosuch.key=1"], tmp_path)


def test_a_robot_selection_and_per_robot_budgets_merge_into_one_benchmark(tmp_path):
    """Rule: FILE:ROBOT keeps only that robot; files of other overrides merge per robot.

    The merged overrides name each file's robots ("ur5p1: chains=1"), so a budget per robot
    stays visible; a robot the file lacks is refused, naming the file and its robots.
    """
    import json

    from optdesign.bench.robustness import merge_stored, read_stored

    def stored(robots, overrides):
        runs = []
        for s in (1, 2):
            r = _stored_run(s, [1.3])
            r["robots"] = {name: {**r["robots"]["ur5"], "wall_time": {"total": 2.0}}
                           for name in robots}
            r["wall_time"] = 2.0 * len(robots) + 1.0  # the robots' study times and start-up
            runs.append(r)
        return {"study": "filippeschi2021_paper", "seeds": [1, 2], "overrides": overrides,
                "runs": runs}

    full, cheap = tmp_path / "full.json", tmp_path / "cheap.json"
    full.write_text(json.dumps(stored(["ur5", "ur5p1"], [])))
    cheap.write_text(json.dumps(stored(["ur5p1", "panda"], ["chains=1"])))
    m = merge_stored([read_stored(f"{full}:ur5"), read_stored(f"{cheap}:ur5p1,panda")])
    assert [list(r["robots"]) for r in m["runs"]] == [["ur5", "ur5p1", "panda"]] * 2
    # a selection counts its robots' study times only (2 s each), not the whole run's 5 s
    assert [r["wall_time"] for r in m["runs"]] == [2.0 + 4.0] * 2
    assert m["overrides"] == ["ur5p1,panda: chains=1"]
    with pytest.raises(ValueError, match="no robot ur10 \\(it has ur5, ur5p1\\)"):
        read_stored(f"{full}:ur10")
    with pytest.raises(ValueError, match="robot ur5p1 is also in"):
        merge_stored([read_stored(str(full)), read_stored(str(cheap))])
