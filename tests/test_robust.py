"""Robust design over patient variants: objective, search guarantee, config errors."""

import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from optdesign.cli import main
from optdesign.errors import ConfigError, InputError
from optdesign.optimize.robust import RobustObjective, aggregate
from optdesign.patient import load_patient
from optdesign.study.config import RobustSettings, load_study
from optdesign.study.evaluator import NestedEvaluator
from optdesign.study.robust import make_robust_objective, patient_study, run_robust
from optdesign.study.robust_report import markdown, robust_record

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "robust_ur5.toml"
TWO = ("average", "variants/heart_caudal")
#: A UR5 design inside the bounds at which every point of both patients is feasible.
X = np.array([0.5, 0.3, -0.1, 0.02, -0.02, 0.16, -1.0])


def _study(patients=TWO, **multistart):
    s = load_study(STUDY)
    return s.with_overrides(robust=replace(s.robust, patients=tuple(patients)),
                            multistart=replace(s.multistart, **multistart))


def _write(tmp_path, edit) -> Path:
    data = tomllib.loads(STUDY.read_text())
    edit(data)
    path = tmp_path / "study.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def test_aggregates_are_the_mean_and_the_max_of_the_per_patient_M():
    """Rule: f_mean(x) = mean_k M_k(x) and f_worst(x) = max_k M_k(x).

    At the same x; M_k is the study's M (eq. 9) with patient k.
    """
    study = _study()
    per = np.array([NestedEvaluator(patient_study(study, p), "ur5")(X) for p in TWO])
    assert per[0] != per[1]  # the heart position changes M
    for obj, ref in (("mean", per.mean()), ("worst", per.max())):
        f = make_robust_objective(study, "ur5", obj)
        assert np.allclose(f.values(X), per, rtol=0, atol=0)
        assert f(X) == pytest.approx(ref, rel=1e-15)
        assert aggregate(per, obj) == pytest.approx(ref, rel=1e-15)


def test_a_single_patient_gives_the_studys_M():
    """Rule: with one patient (the study's), both robust objectives equal the study's M."""
    study = _study(patients=("average",))
    m = NestedEvaluator(study, "ur5")(X)
    for obj in ("mean", "worst"):
        assert make_robust_objective(study, "ur5", obj)(X) == m


def test_aggregate_refuses_an_unknown_objective_or_no_patient():
    """Rule: the aggregate is "mean" or "worst" over at least one value (InputError)."""
    with pytest.raises(InputError, match="mean"):
        aggregate([1.0], "median")
    with pytest.raises(InputError, match="at least one"):
        aggregate([], "mean")
    with pytest.raises(InputError, match="at least one"):
        RobustObjective([], "mean")


def test_robust_designs_are_no_worse_than_the_average_design_on_their_objective():
    """Rule: every design is no worse on its own objective than any other compared design.

    By construction (module docstring of optdesign.study.robust): each robust search starts
    also from every earlier design and keeps the best, and the exchange restarts a search
    from any design better on its objective until none is; so f_mean(x_mean) ≤ f_mean(x_avg),
    f_worst(x_worst) ≤ f_worst(x_avg), M_avg(x_avg) ≤ M_avg(x_mean), … for every pair. The
    report's losses are ≥ 1 with 1 on every patient, and the cross table is M_k(x).
    """
    study = _study(starts=1, max_local_evaluations=3, max_local_iterations=1)
    study = study.with_overrides(robust=replace(study.robust, polish_iterations=1))
    out = run_robust(study, "ur5", progress_enabled=False, log=lambda s: None)
    x = {s.name: s.x for s in out.searches}
    assert list(x) == ["average", "mean", "worst"]
    M = {d: np.array([out.cross[d][p].M for p in TWO]) for d in x}
    own = {"average": lambda m: m[0], "mean": np.mean, "worst": np.max}
    assert out.exchange["converged"]
    for s in x:
        for d in x:
            assert own[s](M[s]) <= own[s](M[d]) * (1 + 1e-9), (s, d)  # exchange's rtol
    assert out.searches[1].f == pytest.approx(M["mean"].mean(), rel=1e-12)
    assert out.searches[2].f == pytest.approx(M["worst"].max(), rel=1e-12)
    assert len(out.searches[2].runs) == 1 + 2  # the uniform start, x_avg and x_mean
    rec = robust_record(study, out)
    loss = np.array([[rec["loss_vs_best"][d][p] for d in x] for p in TWO])
    assert (loss >= 1.0).all() and np.allclose(loss.min(axis=1), 1.0)
    assert all(v == 1.0 for v in rec["ratio_to_average_design"]["average"].values())
    text = markdown(study, {"ur5": rec}, "optdesign run test")
    assert "## ur5" in text and f"{1e4 * M['worst'].max():.4g}" in text


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["robust"].update(patients=[]), "robust.patients"),
    (lambda d: d["robust"].update(patients=["average", "no_such_patient"]), "robust.patients"),
    (lambda d: d["robust"].update(patients=["variants/heart_deep"]), "robust.patients"),
    (lambda d: d["robust"].update(patients=["average", "average"]), "robust.patients"),
    (lambda d: d["robust"].update(objectives=["median"]), "robust.objectives"),
    (lambda d: d["robust"].update(objectives=[]), "robust.objectives"),
    (lambda d: d["robust"].update(budget=3), "robust.budget"),
    (lambda d: d.update(methods=["nested", "lifted"]), "methods"),
], ids=["empty", "unknown-patient", "study-patient-missing", "duplicate", "unknown-objective",
        "no-objective", "unknown-key", "lifted-method"])
def test_bad_robust_table_is_a_config_error_naming_file_and_key(tmp_path, edit, key):
    """Rule (house): a bad [robust] table raises ConfigError(path, key, expected, found)."""
    path = _write(tmp_path, edit)
    with pytest.raises(ConfigError) as info:
        load_study(path)
    assert info.value.key == key
    assert info.value.path == str(path)


def test_cli_bad_robust_table_exits_2_with_one_line(tmp_path, capsys):
    """Rule: `optdesign run` on a bad [robust] table exits 2 with a one-line error."""
    path = _write(tmp_path, lambda d: d["robust"].update(patients=["average", "nobody"]))
    assert main(["run", str(path), "--workers", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robust.patients" in err[0] and "nobody" in err[0]


def test_shipped_study_and_patient_variants_load():
    """Rule: robust_ur5.toml validates and every listed variant loads.

    Each differs from the average patient in the chest semi-axes or the heart; a heart
    variant lies within the anatomical ranges of patient/average.toml.
    """
    study = load_study(STUDY)
    assert isinstance(study.robust, RobustSettings) and study.robust.patients[0] == "average"
    avg = load_patient("average")
    for name in study.robust.patients[1:]:
        p = load_patient(name)
        chest = (p.semi_axis_lateral, p.semi_axis_vertical) != (avg.semi_axis_lateral,
                                                                avg.semi_axis_vertical)
        heart = not np.allclose(p.heart, avg.heart)
        assert chest or heart, name
        if not chest:  # heart variants: at an end of one anatomical range, within all
            assert -0.17 - 1e-12 <= p.heart[1] <= -0.10 + 1e-12
            assert 0.04 - 1e-12 <= p.heart[0] <= 0.06 + 1e-12
            assert 0.06 - 1e-12 <= p.heart_depth <= 0.08 + 1e-12
            assert np.allclose([w.position for w in p.windows],
                               [w.position for w in avg.windows])
