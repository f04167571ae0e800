"""``optdesign bench machine`` (machine independence): verdicts and report.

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
    """Rule: one row per variant; exit 1 iff a variant in the pinned environment differs."""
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
    args = SimpleNamespace(out=str(tmp_path), study="filippeschi2021_paper", seed=None, robots=None,
                           quick=False)
    assert _write(args, [ref, good], "optdesign run filippeschi2021_paper") == 0
    # a variant that overrides the pin may differ; one in the pinned environment may not
    worse = dict(bad, variant="one thread")
    assert _write(args, [ref, good, worse], "optdesign run filippeschi2021_paper") == 1
    assert "pinned environment that do not reproduce the reference: one thread" in (
        tmp_path / "machine.md").read_text()
    assert _write(args, [ref, good, bad], "optdesign run filippeschi2021_paper") == 0
    md = (tmp_path / "machine.md").read_text()
    for name in ("reference", "one worker", "BLAS kernels"):
        assert f"| {name} |" in md
    assert "override the pin (expected to differ) and differ: BLAS kernels" in md
    data = json.loads((tmp_path / "machine.json").read_text())
    assert [r["variant"] for r in data["runs"]] == ["reference", "one worker", "BLAS kernels"]


def test_every_variant_changes_something_of_the_run():
    """Rule: each variant other than the reference differs from it in workers or environment."""
    for name, _, env, workers in VARIANTS[1:]:
        assert env or workers is not None, name


def test_summary_md_shows_the_machine_variants_of_its_own_study_only(tmp_path, monkeypatch):
    """Rule: summary.md's machine table is the same study's bench machine run.

    From results/bench/machine.json of the same study (not a quick or other-seed run), one
    row per variant with its verdict.
    """
    import optdesign.config
    from optdesign.study.config import load_study
    from optdesign.study.report import _machine_section

    ref = {"variant": "reference", "what": "as given", "robots": {"ur5": _robot(1e-4, [0.1])}}
    bad = {"variant": "BLAS kernels", "what": "`OPENBLAS_CORETYPE=Prescott`",
           "robots": {"ur5": _robot(2e-4, [0.1])},
           "against": _against(ref["robots"], {"ur5": _robot(2e-4, [0.1])})}
    data = {"study": "filippeschi2021_paper", "seed": None, "quick": False, "robots": ["ur5"],
            "runs": [ref, bad], "M_rtol": 1e-6, "x_rtol": 1e-6}
    (tmp_path / "results" / "bench").mkdir(parents=True)
    path = tmp_path / "results" / "bench" / "machine.json"
    study = load_study("filippeschi2021_paper")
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


def _python_output(code: str, env_extra: dict) -> str:
    """Standard output of ``python -c code`` with no OPENBLAS_* variable but ``env_extra``."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if not k.startswith("OPENBLAS_")}
    env.update(env_extra)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def _blas_in_subprocess(env_extra: dict) -> dict:
    return json.loads(_python_output(
        "import json, optdesign; from optdesign.results_format.provenance import "
        "blas_in_use; print(json.dumps(blas_in_use()))", env_extra))


def test_importing_the_package_pins_openblas_kernels_and_threads_unless_set():
    """Rule: importing optdesign before NumPy pins OpenBLAS's kernels and threads.

    OpenBLAS then runs with optdesign.PINNED_ENVIRONMENT's kernels and one thread; a value
    the user set is kept.
    """
    import pytest

    from optdesign import PINNED_ENVIRONMENT

    pinned = _blas_in_subprocess({})
    if pinned["core"] is None:
        pytest.skip("NumPy is not linked to scipy-openblas here: no OpenBLAS kernels to pin")
    assert pinned["core"] == PINNED_ENVIRONMENT["OPENBLAS_CORETYPE"]
    assert pinned["OPENBLAS_NUM_THREADS"] == PINNED_ENVIRONMENT["OPENBLAS_NUM_THREADS"]
    own = _blas_in_subprocess({"OPENBLAS_CORETYPE": "Sandybridge"})
    assert own["core"] == "Sandybridge" and own["OPENBLAS_CORETYPE"] == "Sandybridge"


def test_checkpoints_of_other_blas_kernels_are_not_reused():
    """Rule: the checkpoint key covers the BLAS kernels in use.

    A run resumed under other kernels (another round-off) computes its starts again instead
    of mixing the two.
    """
    code = ("import optdesign; from optdesign.optimize.checkpoint import source_fingerprint; "
            "print(source_fingerprint())")

    def key(extra):
        return _python_output(code, extra)

    assert key({}) == key({})
    assert key({}) != key({"OPENBLAS_CORETYPE": "Sandybridge"})
