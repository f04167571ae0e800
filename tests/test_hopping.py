"""Basin hopping (optdesign.optimize.hopping): the global phase of the seed-robust search."""

import numpy as np
import pytest
from scipy.optimize import minimize

from optdesign.errors import InputError
from optdesign.optimize.hopping import (
    HoppingSettings,
    Optimum,
    basin_hopping,
    distinct,
    pooled_basin_hopping,
    redraw_one,
)

LOWER, UPPER = np.array([-5.0, -5.0]), np.array([5.0, 5.0])


def rastrigin(x):
    """Many local minima on a grid; the global one is f(0, 0) = 0."""
    x = np.asarray(x)
    return float(10 * len(x) + np.sum(x ** 2 - 10 * np.cos(2 * np.pi * x)))


def local_batch(xs, abandon_above):
    """A deterministic local solver for every start.

    L-BFGS-B inside the unit cell around the nearest integer point (the basin of
    Rastrigin's local minimum there).
    """
    out = []
    for x0 in xs:
        c = np.round(x0)
        box = list(zip(np.maximum(c - 0.5, LOWER), np.minimum(c + 0.5, UPPER)))
        r = minimize(rastrigin, np.clip(x0, *np.array(box).T), method="L-BFGS-B", bounds=box)
        out.append((r.x, float(r.fun), {"start": x0}))
    return out


def starts_from(points):
    res = local_batch(points, np.inf)
    return [Optimum(x, M, ("start", k), np.asarray(p), pl)
            for k, (p, (x, M, pl)) in enumerate(zip(points, res))]


def test_hopping_escapes_the_local_minimum_it_starts_in():
    """Rule: from a local minimum far from the global one, hopping reaches the global basin.

    Rastrigin, 2-D: the start at (4, 4) has f ≈ 32; the global minimum is 0.
    """
    s = HoppingSettings(elite=2, per_elite=6, generations=40, patience=40,
                        steps=(0.05, 0.1, 0.2), coordinate_moves=2)
    res = basin_hopping(local_batch, starts_from([np.array([4.0, 4.0])]), LOWER, UPPER, s, 3)
    assert res.best_history[0] > 30
    assert res.best(LOWER, UPPER).M < 1e-8


def test_best_never_rises_over_generations():
    """Rule: hopping is monotonic: the best M after each generation is at most the previous."""
    s = HoppingSettings(generations=6, patience=6)
    res = basin_hopping(local_batch, starts_from([np.array([3.0, -2.0])]), LOWER, UPPER, s, 0)
    h = res.best_history
    assert all(b <= a for a, b in zip(h, h[1:]))
    assert len(h) == res.generations + 1


def test_same_seed_same_archive_and_other_seed_other_proposals():
    """Rule: the perturbations come from the seed alone.

    The same seed gives the same archive, another seed other proposals.
    """
    s = HoppingSettings(generations=3, patience=3, coordinate_moves=1)
    st = starts_from([np.array([2.0, 2.0])])
    a = basin_hopping(local_batch, st, LOWER, UPPER, s, 11)
    b = basin_hopping(local_batch, st, LOWER, UPPER, s, 11)
    c = basin_hopping(local_batch, st, LOWER, UPPER, s, 12)
    assert [o.M for o in a.archive] == [o.M for o in b.archive]
    assert all(np.array_equal(o.start_x, p.start_x) for o, p in zip(a.archive, b.archive))
    assert not all(np.array_equal(o.start_x, p.start_x)
                   for o, p in zip(a.archive[1:], c.archive[1:]))


def test_patience_stops_the_search():
    """Rule: after `patience` generations without improvement the search stops."""
    s = HoppingSettings(generations=50, patience=2)
    res = basin_hopping(local_batch, starts_from([np.zeros(2)]), LOWER, UPPER, s, 0)
    assert res.stopped == "patience" and res.generations == 2


def test_distinct_merges_near_designs_and_keeps_archive_order_among_equal_M():
    """Rule: optima closer than the tolerance are one design; ties keep the archive order.

    Among M equal to rtol the one found first ranks first, so round-off cannot swap them.
    """
    a = Optimum(np.array([0.0, 0.0]), 1.0 + 1e-9, ("start", 0), np.zeros(2))
    b = Optimum(np.array([3.0, 3.0]), 1.0, ("hop", 0, 0), np.zeros(2))
    c = Optimum(np.array([0.0001, 0.0]), 0.5, ("hop", 0, 1), np.zeros(2))
    d = Optimum(np.array([0.0, 0.0002]), 0.7, ("hop", 0, 2), np.zeros(2))
    out = distinct([a, b, c, d], LOWER, UPPER, x_tolerance=1e-3, rtol=1e-6)
    assert out[0] is c                      # best
    assert d not in out and a not in out    # within 1e-3 (scaled) of c
    assert out[1] is b
    ties = distinct([a, b], LOWER, UPPER, 1e-3, 1e-6)
    assert ties[0] is a                     # equal to 1e-6: archive order, not the 1e-9


def test_redraw_one_changes_exactly_one_variable_within_bounds():
    """Rule: a coordinate move re-draws one variable inside its bounds and keeps the rest."""
    rng = np.random.default_rng(0)
    x = np.array([1.0, -1.0, 0.5])
    lo, hi = np.full(3, -2.0), np.full(3, 2.0)
    for _ in range(50):
        y = redraw_one(x, lo, hi, rng)
        assert np.sum(y != x) <= 1 and np.all((y >= lo) & (y <= hi))


@pytest.mark.parametrize("kw", [{"elite": 0}, {"steps": ()}, {"steps": (1.5,)},
                                {"coordinate_moves": 9}, {"abandon": 1.0},
                                {"patience": 0}, {"chains": 0}])
def test_bad_settings_raise_input_error(kw):
    """Rule: settings outside their domain raise InputError naming the setting."""
    with pytest.raises(InputError):
        HoppingSettings(**kw)


def test_the_descent_follows_the_generations_directly():
    """Rule: after the generations, only the descent's steps join the archive.

    Every optimum is a start or a hop of a generation (the history holds the starts' best
    and one entry per generation).
    """
    res = basin_hopping(local_batch, starts_from([np.array([3.0, -2.0])]), LOWER, UPPER,
                        HoppingSettings(generations=2, patience=2), 0)
    assert {o.origin[0] for o in res.archive} <= {"start", "hop"}
    assert len(res.best_history) == 1 + res.generations


def test_one_chain_is_the_single_search():
    """Rule: pooled hopping with one chain gives exactly basin_hopping's archive."""
    s = HoppingSettings(generations=3, patience=3)
    st = starts_from([np.array([2.0, 2.0])])
    a = basin_hopping(local_batch, st, LOWER, UPPER, s, 4)
    b = pooled_basin_hopping(local_batch, [st], LOWER, UPPER, s, [4])
    assert [(o.M, o.origin) for o in a.archive] == [(o.M, o.origin) for o in b.archive]
    assert a.best_history == b.best_history and b.chains == []


def test_chains_are_independent_searches_pooled():
    """Rule: chains are independent searches, pooled; without a descent the pool is all.

    Each chain is the search from its own starts and seed; the pool holds them all, tagged
    by chain, and its best is the best of the chains.
    """
    s = HoppingSettings(generations=3, patience=3, coordinate_moves=1)
    starts = [starts_from([np.array([4.0, 4.0])]), starts_from([np.array([-3.0, 2.0])])]
    res = pooled_basin_hopping(local_batch, starts, LOWER, UPPER, s, [1, 2])
    alone = [basin_hopping(local_batch, st, LOWER, UPPER, s, sd)
             for st, sd in zip(starts, [1, 2])]
    n = [len(a.archive) for a in alone]
    assert [o.M for o in res.archive] == [o.M for a in alone for o in a.archive]
    assert [o.chain for o in res.archive] == [0] * n[0] + [1] * n[1]
    pooled = min(a.best(LOWER, UPPER).M for a in alone)
    assert res.best_history == alone[0].best_history + [pooled]
    assert res.best(LOWER, UPPER).M == pooled
    assert [c.best(LOWER, UPPER).M for c in res.chains] == [a.best(LOWER, UPPER).M
                                                            for a in alone]


def test_pooled_hopping_wants_one_seed_per_chain():
    """Rule: a seed list that does not match the chains raises InputError."""
    with pytest.raises(InputError):
        pooled_basin_hopping(local_batch, [starts_from([np.zeros(2)])] * 2, LOWER, UPPER,
                             HoppingSettings(), [1])


def test_descent_stage_descends_from_the_best_distinct_optima_once():
    """Rule (step 6, ``descend``): the ``descend_elites`` best distinct optima, once each.

    The outcomes join the archive as ``("descent", 0, k)`` with their start design, in the
    order of the elites; without ``descend`` or with 0 elites there is no such entry.
    """
    s = HoppingSettings(elite=2, per_elite=4, coordinate_moves=1, generations=2, patience=2)
    starts = starts_from([[3.2, -2.1], [1.1, 4.0], [-2.9, 2.2], [4.1, 1.0]])
    seen = []

    def descend(optima):
        seen.append([o.x.copy() for o in optima])
        return [(o.x * 0.5, o.M / 2, {"from": o.M}) for o in optima]

    r = basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3, descend=descend,
                      descend_elites=2, descend_distance=0.05)
    plain = basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3)
    elites = distinct(plain.archive, LOWER, UPPER, 0.05, s.rtol)[:2]
    assert len(seen) == 1 and len(seen[0]) == 2
    for x, e in zip(seen[0], elites):
        np.testing.assert_array_equal(x, e.x)
    added = [o for o in r.archive if o.origin[0] == "descent"]
    assert [o.origin for o in added] == [("descent", 0, 0), ("descent", 0, 1)]
    assert [o.M for o in added] == [e.M / 2 for e in elites]
    assert r.best(LOWER, UPPER).M == elites[0].M / 2 == r.best_history[-1]
    assert len(r.archive) == len(plain.archive) + 2
    none = basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3, descend=descend,
                         descend_elites=0)
    assert not any(o.origin[0] == "descent" for o in none.archive) and len(seen) == 1


def test_settle_stage_re_solves_the_best_until_a_solve_no_longer_lowers_it():
    """Rule (step 8, ``settle``): re-solve the best while that lowers M, at most N times.

    A fake settling solve lowers M by 1 % for its first two calls and then returns the
    same M: three solves run (the third finds nothing better, so it stops though six are
    allowed), each from the best of the archive at that time, tagged ``("settle", s, 0)``;
    the last kick's best is the first settled; ``settle_solves`` caps the solves and 0 (or
    no callable) adds nothing. Runs after the kicks, on the pooled archive too.
    """
    s = HoppingSettings(elite=2, per_elite=4, coordinate_moves=1, generations=2, patience=2)
    starts = starts_from([[3.2, -2.1], [1.1, 4.0], [-2.9, 2.2], [4.1, 1.0]])
    seen = []

    def settle(best):
        seen.append(best)
        return best.x + 1e-3, best.M * (0.99 if len(seen) <= 2 else 1.0), None

    def kick(best):
        return [(best.x + 0.1, best.M * 0.5, None)]

    kicked = basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3, kick=kick,
                           kick_passes=1)
    r = basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3, kick=kick, kick_passes=1,
                      settle=settle, settle_solves=6)
    M0 = kicked.best(LOWER, UPPER).M
    assert len(seen) == 3 and seen[0].origin == ("descent", 1, 0)
    assert [o.M for o in seen] == pytest.approx([M0, 0.99 * M0, 0.99 ** 2 * M0])
    added = r.archive[len(kicked.archive):]
    assert [o.origin for o in added] == [("settle", k, 0) for k in (1, 2, 3)]
    np.testing.assert_array_equal(added[1].start_x, seen[1].x)
    assert r.best(LOWER, UPPER).M == pytest.approx(0.99 ** 2 * M0) == r.best_history[-1]
    seen.clear()
    capped = basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3, kick=kick,
                           kick_passes=1, settle=settle, settle_solves=1)
    assert len(seen) == 1 and len(capped.archive) == len(kicked.archive) + 1
    seen.clear()
    for off in (dict(settle=settle, settle_solves=0), dict(settle=None, settle_solves=3)):
        assert len(basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3, kick=kick,
                                 kick_passes=1, **off).archive) == len(kicked.archive)
    assert not seen
    pooled = pooled_basin_hopping(local_batch, [starts, starts_from([[0.5, 0.5]])], LOWER,
                                  UPPER, s, [3, 4], settle=settle, settle_solves=2)
    assert [o.origin[0] for o in pooled.archive[-2:]] == ["settle", "settle"]


def test_kick_stage_kicks_the_best_again_while_a_pass_improves_it():
    """Rule (step 7, ``kick``): each pass kicks the archive's best; stop on no improvement.

    A fake kick halves M for its first two calls and then returns only worse optima: the
    stage runs three passes (the third finds nothing better), each from the best of the
    archive at that time, tagged ``("descent", p, k)`` with the kicked design as start;
    ``kick_passes`` caps the passes and 0 passes (or no callable) adds nothing.
    """
    s = HoppingSettings(elite=2, per_elite=4, coordinate_moves=1, generations=2, patience=2)
    starts = starts_from([[3.2, -2.1], [1.1, 4.0], [-2.9, 2.2], [4.1, 1.0]])
    seen = []

    def kick(best):
        seen.append(best)
        factor = 0.5 if len(seen) <= 2 else 2.0
        return [(best.x + d, best.M * factor * (1 + 0.1 * k), None)
                for k, d in enumerate(([0.1, 0.0], [0.0, 0.1]))]

    plain = basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3)
    r = basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3, kick=kick, kick_passes=5)
    M0 = plain.best(LOWER, UPPER).M
    assert len(seen) == 3
    assert [o.M for o in seen] == pytest.approx([M0, M0 / 2, M0 / 4])
    added = r.archive[len(plain.archive):]
    assert [o.origin for o in added] == [("descent", p, k) for p in (1, 2, 3) for k in (0, 1)]
    np.testing.assert_array_equal(added[2].start_x, seen[1].x)
    assert r.best(LOWER, UPPER).M == pytest.approx(M0 / 4) == r.best_history[-1]
    seen.clear()
    capped = basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3, kick=kick,
                           kick_passes=1)
    assert len(seen) == 1 and len(capped.archive) == len(plain.archive) + 2
    seen.clear()
    for off in (dict(kick=kick, kick_passes=0), dict(kick=None, kick_passes=3)):
        assert len(basin_hopping(local_batch, starts, LOWER, UPPER, s, seed=3,
                                 **off).archive) == len(plain.archive)
    assert not seen
