"""The failing points the reports name are the record's own (optdesign.study.records)."""

from optdesign.study.records import failing_points
from optdesign.study.report import _exact_section


def _judged(passed: dict[str, bool], M: float) -> dict:
    """An exact-judge judgement of a record (``exact.start``, ``exact.best``, ``exhaustive``)."""
    return {"M": M, "points_passed": sum(passed.values()),
            "points": [{"name": n, "passed": ok, "candidates_checked": 12,
                        "kappa_feasible_candidates": 12, "deficit": 0.0 if ok else 0.004,
                        "reason": "" if ok else f"{n}: link 3 meets the chest"}
                       for n, ok in passed.items()]}


def _record() -> dict:
    """A record whose final choice of configurations passes P1, which the exhaustive fails.

    The exhaustive judgement (on the search's grid) fails P1 and P2; the final choice
    (``finest``) re-chooses P1's configuration on the fine candidate set, so the record's
    final points fail P2 only.
    """
    final = {"P1": True, "P2": False, "P3": True}
    return {"method": "exact", "M": 2.0,
            "points": [{"name": n, "feasible": ok} for n, ok in final.items()],
            "exact": {"start": _judged({"P1": False, "P2": False, "P3": True}, 3.0),
                      "best": _judged(final, 2.0), "all_free": False, "evaluations": 40,
                      "wall_time": 12.0, "searches": [],
                      "exhaustive": _judged({"P1": False, "P2": False, "P3": True}, 2.5),
                      "finest": {"M_before": 2.5, "M_after": 2.0, "changed": ["P1"],
                                 "candidates_checked": 30, "grid_points": 31,
                                 "bisections": 8, "wall_time": 0.5}}}


def test_failing_points_are_the_records_own_points_that_are_not_feasible():
    """Rule: a record's failing points are its ``points`` without ``feasible``, in order."""
    assert failing_points(_record()) == ["P2"]
    assert failing_points({"points": []}) == []


def test_summary_names_no_point_the_final_record_passes_as_failing():
    """Rule: the exhaustive list of summary.md names only the points the record fails.

    P1 fails the exhaustive judgement but passes the final choice of configurations, so
    it is not listed; P2 fails both and keeps the exhaustive judgement's counts and
    nearest candidate's reason.
    """
    text = "\n".join(_exact_section({"panda": _record()}))
    bullets = [line for line in text.splitlines() if line.startswith("- ")]
    assert bullets == ["- P2: 12 of 12 κ-feasible candidates checked, none passes (nearest: "
                       "P2: link 3 meets the chest)"]
    assert "P1:" not in text and "P1 (" not in text


def test_summary_has_no_exhaustive_list_when_the_final_record_passes_its_points():
    """Rule: an exhaustive judgement whose failing points the record all passes lists none."""
    rec = _record()
    rec["points"] = [{"name": n, "feasible": True} for n in ("P1", "P2", "P3")]
    text = "\n".join(_exact_section({"panda": rec}))
    assert "every κ-feasible closed-form candidate checked" not in text
    assert not any(line.startswith("- ") for line in text.splitlines())
