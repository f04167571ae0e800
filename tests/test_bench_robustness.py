"""The robustness benchmark's budget overrides (optdesign bench robustness --set)."""

from pathlib import Path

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
    # M_before_polish and polish_cost: fields of stored runs that the tables ignore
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
    # the stored runs' M_before_polish and polish_cost are read without a table of their own
    assert "polish" not in md and "fine stage" not in md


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
                                           "patience=2"], tmp_path)
    base, s = load_study("filippeschi2021_paper"), load_study(path)
    assert s.hopping.chains == 1 and s.hopping.patience == 2
    assert s.descent.kick_passes == 1
    assert s.descent.elites == base.descent.elites and s.lifted == base.lifted
    with pytest.raises(RuntimeError, match="kick_passes"):
        _study_with("filippeschi2021_paper", ["descent.kick_passes=-1"], tmp_path)
    with pytest.raises(RuntimeError, match="hopping.polish_steps"):
        _study_with("filippeschi2021_paper", ["polish_steps=[]"], tmp_path)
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


NAMES = ["x_s", "y_s", "z_s", "x_G", "y_G", "z_G", "beta"]
BOUNDS = {"x_s": [0.35, 0.9], "y_s": [0.1, 0.6], "z_s": [-0.4, 0.1], "x_G": [-0.15, 0.15],
          "y_G": [-0.15, 0.15], "z_G": [0.05, 0.3], "beta": [-2.356, 2.356]}
#: Three funnels' centres in the scaled box, far apart (≥ 0.3 in some variable).
CENTRES = {"A": [0.2] * 7, "B": [0.6] * 7, "C": [0.2, 0.9, 0.5, 0.5, 0.1, 0.8, 0.3]}


def _design(u):
    return [lo + v * (hi - lo) for v, (lo, hi) in zip(u, (BOUNDS[n] for n in NAMES))]


def _near(centre, k, rng):
    """A design within 1 % of each range of a funnel's centre."""
    return _design(np.clip(np.asarray(CENTRES[centre]) + rng.uniform(-0.01, 0.01, 7), 0, 1))


def _funnel_run(seed, final, M, optima, rng):
    """A stored run whose record kept ``optima``: (centre, M) pairs, and two starts."""
    run = _stored_run(seed, [M * 1e4 / 0.99])
    rob = run["robots"]["ur5"]
    x = _near(final, 0, rng)
    rob.update({"M": M, "x": x, "design": dict(zip(NAMES, x)), "bounds": BOUNDS,
                "infeasible_from": 1e8,
                "visited": {"optima": [{"x": x, "M": M, "stage": "final"}] + [
                    {"x": _near(c, j, rng), "M": m, "stage": "hopping"}
                    for j, (c, m) in enumerate(optima)],
                    "starts": [_design([0.05] * 7), _design([0.95] * 7)]}})
    return run


import numpy as np  # noqa: E402


def test_funnels_are_counted_on_synthetic_records_with_known_clusters():
    """Rule: optima within the funnel distance of a funnel's best are one funnel; far ones not.

    Optima scattered by ≤ 1 % of each range around three centres ≥ 30 % apart give three
    funnels, numbered by their best M; the coverage counts the grid cells touched.
    """
    from optdesign.bench.funnels import coverage, funnels, scaled

    rng = np.random.default_rng(3)
    lo, hi = [BOUNDS[n][0] for n in NAMES], [BOUNDS[n][1] for n in NAMES]
    X, M, truth = [], [], []
    for c, m0 in (("B", 1.4), ("A", 1.3), ("C", 1.5)):
        for k in range(6):
            X.append(_near(c, k, rng))
            M.append(m0 + 0.01 * k)
            truth.append(c)
    labels = funnels(scaled(X, lo, hi), M, distance=0.05)
    assert labels.max() + 1 == 3
    by = {c: {int(lab) for lab, t in zip(labels, truth) if t == c} for c in CENTRES}
    assert by == {"A": {0}, "B": {1}, "C": {2}}  # one funnel each, the best (A) first
    assert funnels(scaled(X, lo, hi), M, distance=0.001).max() + 1 == len(X)
    # one design per corner cell of the 3-per-variable grid: 2 of 3**7 cells
    assert coverage(np.array([[0.0] * 7, [1.0] * 7, [0.01] * 7]), cells=3) == 2 / 3**7


def test_table_gives_funnels_reach_of_the_best_and_coverage(tmp_path, monkeypatch):
    """Rule: the funnels table counts distinct final funnels, seeds in the best, and visits.

    Seeds end in A, B, A; their records visited {A, B, penalised far optimum}, {B, C},
    {A}; the committed record lies in A with the lowest M. So: best funnel 1.29e-4 from the
    committed record, 2/3 seeds end in it, 2 distinct final funnels, 3 funnels visited
    (2, 2, 1 per run; the penalised optimum is none), and the design distances are the
    largest |Δ| from the committed design.
    """
    import json
    from argparse import Namespace

    from optdesign.bench import robustness

    rng = np.random.default_rng(0)
    committed_x = _near("A", 0, rng)
    monkeypatch.setattr(robustness, "committed_record",
                        lambda study, robot: {"M": 1.29e-4, "x": committed_x, "file": "c"})
    runs = [_funnel_run(11, "A", 1.30e-4, [("A", 1.31e-4), ("B", 1.40e-4), ("C", 5e8)], rng),
            _funnel_run(12, "B", 1.40e-4, [("B", 1.41e-4), ("C", 1.50e-4)], rng),
            _funnel_run(13, "A", 1.30e-4, [("A", 1.32e-4)], rng)]
    src = tmp_path / "stored.json"
    src.write_text(json.dumps({"study": "filippeschi2021_paper", "seeds": [11, 12, 13],
                               "seeds_drawn": True, "overrides": [], "runs": runs,
                               "load_average_end": [1.0, 1.0, 1.0]}))
    args = Namespace(seeds=None, from_json=[str(src)], out=str(tmp_path), name="rb",
                     quick=False, robots=None, set=[], study="filippeschi2021_paper",
                     best_known=[("ur5p1", 1e-5)])
    assert robustness.run(args) == 0
    md = (tmp_path / "rb.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| ur5 | 1.2900 (comm"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2:5] == ["2/3", "2", "3 (2, 2, 1)"]
    assert cells[5].endswith("%)")
    data = json.loads((tmp_path / "rb.json").read_text())
    t = data["table"]["ur5"]
    assert t["best_known"] == 1.29e-4 and t["best_known_source"] == "committed record"
    assert t["funnels"]["final_funnels"] == [0, 1, 0]
    far = max(abs(r["robots"]["ur5"]["x"][0] - committed_x[0]) for r in runs) * 1e3
    assert t["design_distance"]["x_s"] == pytest.approx(far)
    assert data["seeds_drawn"] and data["repeat"] == "--seeds 11 12 13"
    assert "drawn afresh from the OS entropy when the runs" in md and "`--seeds 11 12 13`" in md


def test_seeds_are_drawn_afresh_at_each_invocation_and_recorded(tmp_path, monkeypatch):
    """Rule: without --seeds each run draws new seeds from the OS entropy and records them.

    The study runs are stubbed (each seed's record is synthetic): two invocations draw
    different seeds, each JSON holds its seeds and the --seeds that repeats it; --seeds
    given is run as given and recorded as not drawn.
    """
    import json
    from argparse import Namespace

    from optdesign.bench import robustness

    ran = []

    def fake_run_seed(args, study, seed, out_dir):
        ran.append(seed)
        return _funnel_run(seed, "A", 1.3e-4, [], np.random.default_rng(seed))

    monkeypatch.setattr(robustness, "_run_seed", fake_run_seed)
    monkeypatch.setattr(robustness, "committed_record", lambda study, robot: None)

    def invoke(name, seeds=None):
        args = Namespace(seeds=seeds, n_seeds=5, from_json=None, out=str(tmp_path), name=name,
                         quick=False, robots=None, set=[], study="filippeschi2021_paper",
                         workers=1, best_known=[])
        assert robustness.run(args) == 0
        return json.loads((tmp_path / f"{name}.json").read_text())

    a, b = invoke("a"), invoke("b")
    assert len(a["seeds"]) == 5 == len(set(a["seeds"])) and a["seeds_drawn"]
    assert a["seeds"] != b["seeds"]
    assert ran == a["seeds"] + b["seeds"]
    assert [r["seed"] for r in a["runs"]] == a["seeds"]
    assert a["repeat"] == "--seeds " + " ".join(map(str, a["seeds"]))
    c = invoke("c", seeds=a["seeds"][:2])
    assert c["seeds"] == a["seeds"][:2] and not c["seeds_drawn"]
    assert all(0 <= s < robustness.SEED_BOUND for s in a["seeds"] + b["seeds"])


def _record(kind):
    """A minimal study record of either kind: basin hopping, or the exact judge."""
    x = _design(CENTRES["A"])
    d = dict(zip(NAMES, x))
    rec = {"M": 1.3e-4, "method": kind, "design": d, "variables": NAMES, "bounds": BOUNDS,
           "infeasible_from": 1e8,
           "nested": {"best_M": 2e-4, "minima": [{"x": _design(CENTRES["B"]), "M": 2e-4},
                                                  {"x": _design(CENTRES["C"]), "M": 3e8}]},
           "lifted": {"starts": [{"start_x": _design([0.9] * 7), "x": _design(CENTRES["B"]),
                                  "M_reverified": 1.9e-4},
                                 {"start_x": _design([0.1] * 7), "x": None,
                                  "M_reverified": None}]},
           "hopping": None, "exact": None}
    if kind == "hopping":
        rec["hopping"] = {"best_M": 1.3e-4, "solves": [
            {"start_x": _design([0.3] * 7), "x": x, "M_reverified": 1.3e-4,
             "origin": ["hop", 0, 0], "wall_time": 1.0}],
            "descent": {"starts": [{"start_x": x, "x": x, "M_reverified": 1.3e-4,
                                    "wall_time": 2.0, "kick_pass": 0}]},
            "near_best": {"designs": [{"M": 1.3e-4, "design": d}]}}
    else:
        rec["exact"] = {"start": {"M": 1.5e-4, "design": dict(zip(NAMES, _design([0.4] * 7)))},
                        "best": {"M": 1.3e-4, "design": d}}
    return rec


@pytest.mark.parametrize("kind", ["hopping", "exact"])
def test_a_seed_run_keeps_the_optima_of_either_kind_of_record(tmp_path, monkeypatch, kind):
    """Rule: a seed's run keeps every optimum and start its record stores, hopping or exact.

    The study run is stubbed (its record written by hand): the run holds the final design,
    the nested minima, the lifted ends, and the hopping's solves and descent or the exact
    judge's start and best, with the starts of each local phase.
    """
    import json
    from argparse import Namespace

    from optdesign.bench import robustness

    def fake(cmd, out_dir, label=""):
        out_dir.mkdir(parents=True)
        (out_dir / "ur5.json").write_text(json.dumps(_record(kind)))
        return 5.0, {"ur5": {"nested": 1.0, kind: 2.0}}, {"rows": [{"robot": "ur5"}]}

    monkeypatch.setattr(robustness, "timed_study_run", fake)
    args = Namespace(workers=1, robots=None, quick=False)
    r = robustness._run_seed(args, "filippeschi2021", 7, tmp_path / "seed-7")["robots"]["ur5"]
    stages = sorted({o["stage"] for o in r["visited"]["optima"]})
    assert stages == sorted({"final", "nested", "lifted"} | (
        {"hopping", "descent"} if kind == "hopping" else {"exact"}))
    assert len(r["visited"]["starts"]) == (4 if kind == "hopping" else 2)
    assert r["M_exact_start"] == (1.5e-4 if kind == "exact" else None)
    assert r["M_after_hopping"] == (1.3e-4 if kind == "hopping" else None)


def test_best_known_values_and_seed_counts_are_validated():
    """Rule: --best-known takes ROBOT=M with M > 0; --n-seeds below 1 is refused."""
    import argparse

    from optdesign.bench.robustness import _best_known_value, draw_seeds, run

    assert _best_known_value("ur5=1.268e-4") == ("ur5", 1.268e-4)
    for bad in ("ur5", "ur5=abc", "=1e-4", "ur5=-1"):
        with pytest.raises(argparse.ArgumentTypeError, match="ROBOT=M"):
            _best_known_value(bad)
    assert len(set(draw_seeds(20))) == 20
    args = argparse.Namespace(seeds=None, n_seeds=0, from_json=None)
    assert run(args) == 2


def test_finished_run_folders_are_tabulated_and_a_stopped_benchmark_keeps_them(
        tmp_path, monkeypatch):
    """Rule: --from-runs tabulates finished results folders with their own seeds and M.

    A benchmark stopped (Ctrl-C) after some seeds keeps those seeds' folders and exits
    130 naming them; the folders tabulated with --from-runs give the same seeds and M.
    A folder that is not a finished run is refused (exit 2).
    """
    import json
    from argparse import Namespace

    from optdesign.bench import robustness

    def fake_run_seed(args, study, seed, out_dir):
        if seed == 3:
            raise KeyboardInterrupt
        out_dir.mkdir(parents=True)
        rec = {**_record("exact"), "robot": "ur5", "seed": seed, "M": 1.3e-4 + seed * 1e-7}
        (out_dir / "ur5.json").write_text(json.dumps(rec))
        (out_dir / "summary.json").write_text(json.dumps(
            {"study": study, "seed": seed, "rows": [{"robot": "ur5", "M": rec["M"]}]}))
        (out_dir / "timings.json").write_text(json.dumps({"all": 10.0 + seed}))
        (out_dir / "provenance.json").write_text(json.dumps(
            {"command": f"optdesign run filippeschi2021_paper --seed {seed}"}))
        return robustness.collect_run(out_dir)

    monkeypatch.setattr(robustness, "_run_seed", fake_run_seed)
    monkeypatch.setattr(robustness, "committed_record", lambda study, robot: None)
    args = dict(n_seeds=5, from_json=None, out=str(tmp_path), quick=False, robots=None,
                set=[], study="filippeschi2021_paper", workers=1, best_known=[])
    assert robustness.run(Namespace(seeds=[1, 2, 3, 4], from_runs=None, name="a",
                                    **args)) == 130
    assert not (tmp_path / "a.json").exists()
    kept = sorted(Path(robustness.tempfile.gettempdir()).glob("optdesign-robustness-*/seed-*"),
                  key=lambda p: p.stat().st_mtime)[-2:]
    assert [p.name for p in kept] == ["seed-1", "seed-2"]
    assert robustness.run(Namespace(seeds=None, from_runs=[str(p) for p in kept], name="b",
                                    **args)) == 0
    b = json.loads((tmp_path / "b.json").read_text())
    assert b["seeds"] == [1, 2]
    assert [r["robots"]["ur5"]["M"] for r in b["runs"]] == [1.3e-4 + 1e-7, 1.3e-4 + 2e-7]
    assert "--from-runs seed-1 seed-2" in (tmp_path / "b.md").read_text()
    assert robustness.run(Namespace(seeds=None, from_runs=[str(tmp_path)], name="c",
                                    **args)) == 2
    import shutil

    shutil.rmtree(kept[0].parent, ignore_errors=True)
