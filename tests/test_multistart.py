"""MultiStart bookkeeping: the basin-coverage estimates reported beside the nested minima."""
def test_basin_coverage_follows_boender_rinnooy_kan():
    """Rule: E[#minima] = w(n−1)/(n−w−2), covered = (n−w−1)(n+w)/(n(n−1)) (≥ 0).

    Checked on hand-computed values; one minimum from many starts means nearly the whole
    space is covered, every start its own minimum means nothing is known.
    """
    import math

    import pytest

    from optdesign.errors import InputError
    from optdesign.optimize.multistart import basin_coverage

    e, c = basin_coverage(84, 68)
    assert math.isclose(e, 68 * 83 / 14) and math.isclose(c, 15 * 152 / (84 * 83))
    e, c = basin_coverage(100, 1)
    assert math.isclose(e, 99 / 97) and c > 0.98
    e, c = basin_coverage(64, 64)
    assert e == math.inf and c == 0.0
    e, c = basin_coverage(64, 62)
    assert e == math.inf and math.isclose(c, 126 / (64 * 63))
    for bad in ((1, 1), (10, 0), (10, 11)):
        with pytest.raises(InputError):
            basin_coverage(*bad)
