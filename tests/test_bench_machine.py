"""``optdesign bench machine`` (issue 9, machine independence): verdicts and report.

The runs themselves take minutes (``optdesign bench machine --quick`` is the smoke run); here
the comparison of a variant with the reference and the report are checked on stored records.
"""

import json
from types import SimpleNamespace

from optdesign.bench.machine import M_RTOL, VARIANTS, _against, _write


def _robot(M, x):
    return {"M": M, "method": "hopping", "x": x, "variables": ["a", "b"], "range": [1.0, 2.0]}


def test_a_variant_reproduces_only_within_both_tolerances():
    """Rule: reproduces ⇔ |ΔM|/M ≤ 1e-6 and every variable within 1e-6 of its range."""
    ref = {"ur5": _robot(1.0e-4, [0.1, 0.2])}
    same = _against(ref, {"ur5": _robot(1.0e-4 * (1 + 0.5 * M_RTOL), [0.1, 0.2 + 1e-7])})
    assert same["ur5"]["reproduces"]
    other_m = _against(ref, {"ur5": _robot(1.0e-4 * (1 + 2 * M_RTOL), [0.1, 0.2])})
    assert not other_m["ur5"]["reproduces"]
    # the same M in another design (distinct designs of equal M) does not reproduce either
    other_x = _against(ref, {"ur5": _robot(1.0e-4, [0.3, 0.2])})
    assert not other_x["ur5"]["reproduces"] and abs(other_x["ur5"]["dx_scaled"] - 0.2) < 1e-12
    assert not _against(ref, {})["ur5"]["reproduces"]


def test_report_names_every_variant_and_exits_1_when_one_does_not_reproduce(tmp_path):
    """Rule: the table has one row per variant; the exit code is 1 iff a variant differs."""
    ref = {"variant": "reference", "what": "as given", "wall_time": 10.0,
           "robots": {"ur5": _robot(1e-4, [0.1, 0.2])}}
    good = {"variant": "one worker", "what": "`--workers 1`", "wall_time": 11.0,
            "robots": {"ur5": _robot(1e-4, [0.1, 0.2])}, "fields_compared": 10,
            "fields_differing": 0, "first_differences": [],
            "against": _against(ref["robots"], {"ur5": _robot(1e-4, [0.1, 0.2])})}
    bad = dict(good, variant="BLAS kernels", fields_differing=3,
               first_differences=["summary.json/rows[0]/M: 1 vs 2"],
               robots={"ur5": _robot(2e-4, [0.5, 0.2])},
               against=_against(ref["robots"], {"ur5": _robot(2e-4, [0.5, 0.2])}))
    args = SimpleNamespace(out=str(tmp_path), study="filippeschi2021", seed=None, robots=None,
                           quick=False)
    assert _write(args, [ref, good], "optdesign run filippeschi2021") == 0
    assert _write(args, [ref, good, bad], "optdesign run filippeschi2021") == 1
    md = (tmp_path / "machine.md").read_text()
    for name in ("reference", "one worker", "BLAS kernels"):
        assert f"| {name} |" in md
    assert "do not reproduce the reference: BLAS kernels" in md
    data = json.loads((tmp_path / "machine.json").read_text())
    assert [r["variant"] for r in data["runs"]] == ["reference", "one worker", "BLAS kernels"]


def test_every_variant_changes_something_of_the_run():
    """Rule: each variant other than the reference differs from it in workers or environment."""
    for name, _, env, workers in VARIANTS[1:]:
        assert env or workers is not None, name


def test_summary_md_shows_the_machine_variants_of_its_own_study_only(tmp_path, monkeypatch):
    """Rule: summary.md's machine table comes from results/bench/machine.json of the same
    study (not a quick or other-seed run), one row per variant with its verdict."""
    import optdesign.config
    from optdesign.study.config import load_study
    from optdesign.study.report import _machine_section

    ref = {"variant": "reference", "what": "as given", "robots": {"ur5": _robot(1e-4, [0.1])}}
    bad = {"variant": "BLAS kernels", "what": "`OPENBLAS_CORETYPE=Prescott`",
           "robots": {"ur5": _robot(2e-4, [0.1])},
           "against": _against(ref["robots"], {"ur5": _robot(2e-4, [0.1])})}
    data = {"study": "filippeschi2021", "seed": None, "quick": False, "robots": ["ur5"],
            "runs": [ref, bad], "M_rtol": 1e-6, "x_rtol": 1e-6}
    (tmp_path / "results" / "bench").mkdir(parents=True)
    path = tmp_path / "results" / "bench" / "machine.json"
    study = load_study("filippeschi2021")
    monkeypatch.setattr(optdesign.config, "REPO_ROOT", tmp_path)
    assert _machine_section(study) == []  # no benchmark run: no section
    path.write_text(json.dumps(data))
    md = "\n".join(_machine_section(study))
    assert "| reference | as given | 1.0000 | — |" in md
    assert "| BLAS kernels | `OPENBLAS_CORETYPE=Prescott` | 2.0000 | **no** |" in md
    path.write_text(json.dumps(dict(data, quick=True)))
    assert _machine_section(study) == []
    path.write_text(json.dumps(dict(data, study="other")))
    assert _machine_section(study) == []
