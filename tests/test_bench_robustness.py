"""The robustness benchmark's budget overrides (optdesign bench robustness --set)."""

import pytest

from optdesign.bench.robustness import _design_spread, _study_with
from optdesign.study.config import load_study


def test_set_overrides_only_the_hopping_table(tmp_path):
    """Rule: --set KEY=VALUE changes that [hopping] key and nothing else of the study."""
    path = _study_with("filippeschi2021", ["generations=20", "patience=6"], tmp_path)
    base, s = load_study("filippeschi2021"), load_study(path)
    assert (s.hopping.generations, s.hopping.patience) == (20, 6)
    assert s.hopping.per_elite == base.hopping.per_elite
    assert s.multistart == base.multistart and s.lifted == base.lifted
    assert s.bounds == base.bounds


def test_set_without_equals_is_refused(tmp_path):
    """Rule: a malformed override is an error, not silently ignored."""
    with pytest.raises(RuntimeError, match="KEY=VALUE"):
        _study_with("filippeschi2021", ["generations"], tmp_path)


def test_design_spread_reports_mm_and_degrees():
    """Rule: the design spread is the per-variable range over seeds, mm for lengths, ° for β."""
    text = _design_spread([[0.1, 0.0], [0.103, 0.01745329]], ["x_s", "beta"])
    assert text == "x_s 3 mm, beta 1.0°"
