"""``[ik] seeds = "adaptive"``: the IK seed count chosen per robot (optdesign.study.seed_count)."""

import dataclasses

import numpy as np
import pytest

from optdesign.errors import ConfigError
from optdesign.ik.seeds import default_seeds, seed_box
from optdesign.robots import load_robot
from optdesign.study.config import load_study
from optdesign.study.evaluator import NestedEvaluator
from optdesign.study.seed_count import MIN_GAIN, choose_count


def test_count_doubles_while_the_success_rate_rises():
    """Rule: 6 → 12 → 24 while a doubling adds ≥ MIN_GAIN of the pairs; then it stops."""
    usable = np.zeros((4, 25, 48), dtype=bool)
    usable[:, :10, 0] = True          # 6 seeds: 10 of 25 points
    usable[:, 10:15, 8] = True        # 12 seeds: 15
    usable[:, 15:20, 20] = True       # 24 seeds: 20
    a = choose_count(usable)
    assert list(a.rates) == [6, 12, 24, 48]  # 48 tried, no pair more: 24 kept
    assert a.rates[6] == pytest.approx(0.4) and a.rates[24] == pytest.approx(0.8)
    assert a.count == 24
    usable[:, 20:21, 40] = True       # 48 seeds: 4 pairs of 100 more (≥ MIN_GAIN)
    assert choose_count(usable).count == 48 and 0.04 >= MIN_GAIN
    flat = np.zeros((4, 25, 48), dtype=bool)
    flat[:, :, 0] = True
    assert choose_count(flat).count == 6 and list(choose_count(flat).rates) == [6]


def test_first_seeds_of_a_longer_sequence_are_the_shorter_one():
    """Rule: the first k of n seeds are the k-seed set, so more seeds only add runs."""
    r = load_robot("panda")
    np.testing.assert_array_equal(default_seeds(r, 48, 0)[:6], default_seeds(r, 6, 0))


def test_full_range_box_keeps_ranges_the_cut_at_pi_would_halve():
    """Rule: a range narrower than 2π is kept whole; a wider one holding ±π gives [−π, π].

    The UR5 (±2π) keeps the paper's box; the Panda's joint 6 ([−0.02, 3.75] rad) keeps
    its part beyond π.
    """
    ur5 = load_robot("ur5")
    for a, b in zip(seed_box(ur5), seed_box(ur5, full_range=True), strict=True):
        np.testing.assert_array_equal(a, b)
    panda = load_robot("panda")
    lo, hi = seed_box(panda, full_range=True)
    np.testing.assert_array_equal(lo, panda.lower)
    np.testing.assert_array_equal(hi, panda.upper)
    assert seed_box(panda)[1][5] == pytest.approx(np.pi)


def test_adaptive_seeds_on_the_ur5_keep_the_papers_six(tmp_path):
    """Rule: where six seeds already reach every reachable pair, the UR5 keeps its six.

    The count is 6 and the seeds are those of ``seeds = 6``; the record states the rates.
    """
    study = load_study("filippeschi2021_paper")
    adaptive = study.with_overrides(ik=dataclasses.replace(study.ik, seeds="adaptive"))
    ev = NestedEvaluator(adaptive, "ur5")
    assert ev.seed_adaptation.count == 6
    np.testing.assert_array_equal(ev.seeds, NestedEvaluator(study, "ur5").seeds)
    rec = ev.seed_adaptation.record()
    assert rec["count"] == 6 and set(rec["success_rate"]) >= {"6", "12"}


def test_seeds_key_accepts_a_count_or_adaptive(tmp_path):
    """Rule: `[ik] seeds` is an integer ≥ 1 or "adaptive"; anything else names the key."""
    from optdesign.config import REPO_ROOT

    text = (REPO_ROOT / "studies" / "ur10_example.toml").read_text()
    for value, ok in (('"adaptive"', True), ("12", True), ('"many"', False), ("0", False)):
        path = tmp_path / "s.toml"
        path.write_text(text.replace("seeds = 6 ", f"seeds = {value} ", 1))
        if ok:
            assert load_study(path).ik.seeds == (12 if value == "12" else "adaptive")
        else:
            with pytest.raises(ConfigError, match="ik.seeds"):
                load_study(path)
