"""The budget trade-off table (optdesign bench tradeoff) made from stored robustness runs."""

import json
from argparse import Namespace

import pytest

from optdesign.bench.tradeoff import run


def _stored(Ms_per_robot: dict[str, list[float]], wall: float, overrides: list[str]) -> dict:
    """A stored robustness benchmark: best M per robot and seed (in 1e-4), wall per run."""
    seeds = list(range(1, len(next(iter(Ms_per_robot.values()))) + 1))
    runs = []
    for k, s in enumerate(seeds):
        robots = {n: {"M": Ms[k] * 1e-4, "wall_time": {"total": wall / len(Ms_per_robot)}}
                  for n, Ms in Ms_per_robot.items()}
        runs.append({"seed": s, "wall_time": wall, "command": "optdesign run", "robots": robots})
    return {"study": "filippeschi2021_paper", "seeds": seeds, "overrides": overrides, "runs": runs}


def _write(tmp_path, name, data):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return str(path)


def test_cheapest_point_meeting_the_spread_and_the_known_best_is_named(tmp_path):
    """Rule: the chosen budget is the cheapest point whose every robot meets both goals.

    Points (median wall): cheap 100 s — ur5 spreads 5 % (not met); middle 300 s — spread
    0.5 % but its worst M is 1.02 × the best known, which the full point found (not met);
    few 350 s — within both, but 3 seeds (< 5: not met); full 800 s — met. So "full" is
    named although "middle" has the smaller spread of its own. The ur5p1 of "full" lives in
    a second file merged per seed; the ur5p1 of "cheap" meets the goal, so per robot the
    cheapest points are full (ur5) and cheap (ur5p1).
    """
    cheap = _write(tmp_path, "cheap.json", _stored({"ur5": [1.30, 1.365, 1.30, 1.3, 1.3],
                                                    "ur5p1": [0.2857] * 5}, 100.0,
                                                   ["chains=1"]))
    middle = _write(tmp_path, "middle.json", _stored({"ur5": [1.29, 1.2964, 1.29, 1.29, 1.29]},
                                                     300.0, ["chains=2"]))
    few = _write(tmp_path, "few.json", _stored({"ur5": [1.2650] * 3}, 350.0, ["chains=4"]))
    full_a = _write(tmp_path, "full_a.json", _stored({"ur5": [1.2650, 1.2651, 1.2650, 1.2650,
                                                              1.2650]}, 500.0, []))
    full_b = _write(tmp_path, "full_b.json", _stored({"ur5p1": [0.2857] * 5}, 300.0, []))
    args = Namespace(point=[[cheap], [middle], [few], [f"full={full_a}", full_b]],
                     out=str(tmp_path), name="to", quick=False, reject=[])
    assert run(args) == 0
    data = json.loads((tmp_path / "to.json").read_text())
    rows = {r["label"]: r for r in data["points"]}
    assert list(rows) == ["chains=1", "chains=2", "chains=4", "full"]  # by wall time
    assert rows["full"]["wall_median"] == pytest.approx(800.0)
    assert rows["chains=2"]["robots"]["ur5"]["spread"] == pytest.approx(0.0064 / 1.29)
    assert rows["chains=2"]["robots"]["ur5"]["worst_vs_best_known"] == pytest.approx(
        1.2964 / 1.2650)
    assert rows["chains=4"]["robots"]["ur5"]["verdict"] == "within, but < 5 seeds"
    assert [r["met"] for r in rows.values()] == [False, False, False, True]
    assert data["cheapest_met"] == "full"
    assert data["cheapest_met_per_robot"] == {"ur5": "full", "ur5p1": "chains=1"}
    md = (tmp_path / "to.md").read_text()
    assert "Smallest budget meeting the goal on every robot: **full**, 800 s of study" in md
    assert (tmp_path / "to.png").stat().st_size > 0
    # a point rejected for a reason the spread does not show is never chosen
    args.reject = ["chains=1=optimum not converged"]
    assert run(args) == 0
    data = json.loads((tmp_path / "to.json").read_text())
    assert data["cheapest_met_per_robot"] == {"ur5": "full", "ur5p1": "full"}
    assert "**rejected**: optimum not converged" in (tmp_path / "to.md").read_text()
    args.reject = ["no such point=x"]
    assert run(args) == 2


def test_a_file_that_is_not_a_robustness_benchmark_is_refused_by_name(tmp_path, capsys):
    """Rule: a missing file or one of another benchmark stops the table, naming the file."""
    other = _write(tmp_path, "study.json", {"cold": [1.0]})
    args = Namespace(point=[[other]], out=str(tmp_path), name="to", quick=False, reject=[])
    assert run(args) == 2
    assert "study.json: not a robustness benchmark" in capsys.readouterr().err
    args.point = [[str(tmp_path / "missing.json")]]
    assert run(args) == 2
    assert "missing.json: no such robustness benchmark file" in capsys.readouterr().err


def test_from_json_remakes_the_table_from_the_stored_points_alone(tmp_path, capsys):
    """Rule: ``--from-json`` re-makes tradeoff.md and .json from tradeoff.json alone.

    The robustness files the table was first made from are deleted before; the re-made
    JSON equals the first byte for byte, the table too but for its first line, which names
    the command that re-made it (the one that runs now; the first is quoted after it).
    Neither or both of --point and --from-json is refused.
    """
    a = _write(tmp_path, "a.json", _stored({"ur5": [1.2650] * 5}, 500.0, []))
    b = _write(tmp_path, "b.json", _stored({"ur5": [1.30, 1.365, 1.3, 1.3, 1.3]}, 100.0,
                                           ["chains=1"]))
    first, again = tmp_path / "first", tmp_path / "again"
    args = Namespace(point=[[f"full={a}"], [b]], from_json=None, out=str(first), name="to",
                     quick=False, reject=["chains=1=not converged"])
    assert run(args) == 0
    (tmp_path / "a.json").unlink()
    (tmp_path / "b.json").unlink()
    args = Namespace(point=None, from_json=str(first / "to.json"), out=str(again), name="to",
                     quick=False, reject=[])
    assert run(args) == 0
    assert (again / "to.json").read_text() == (first / "to.json").read_text()
    md_first, md_again = ((d / "to.md").read_text().split("\n") for d in (first, again))
    assert md_again[1:] != [] and _without_command(md_again) == _without_command(md_first)
    assert f"Re-made by `optdesign bench tradeoff --from-json {first / 'to.json'}`" in \
        md_again[2], "the table names the command that re-makes it"
    assert "**rejected**: not converged" in (again / "to.md").read_text()
    args.point = [[str(first / "to.json")]]
    assert run(args) == 2
    args.point, args.from_json = None, None
    assert run(args) == 2
    assert "either --point" in capsys.readouterr().err


def _without_command(lines: list[str]) -> list[str]:
    """The table's lines with the sentence naming its command cut from the third line."""
    return lines[:2] + [lines[2].split(" from the stored runs")[-1]] + lines[3:]
