"""Batched DLS IK: round trips, honest failures, bad input, closed-form certification."""

import numpy as np
import pytest
from conftest import ROBOTS

from optdesign.errors import InputError, JointLimitError
from optdesign.ik import default_seeds, solve_ik
from optdesign.ik.certify import certify, closed_form_solutions
from optdesign.ik.kernels import rigid_flags, wrap_flags
from optdesign.ik.result import STATUS_NOT_RUN
from optdesign.ik.solve import DEFAULT_RESTARTS
from optdesign.index import W_U_PROBE, mu_kappa_at, torque_weights
from optdesign.kinematics.numeric import fk_jacobian_batch, rotation_angle
from optdesign.robots import load_robot
from optdesign.robots.transforms import is_rigid


def reachable_targets(robot, rng, n):
    Q = robot.random_configurations(n, rng)
    T, _ = fk_jacobian_batch(robot.geometry, Q)
    return Q, T


@pytest.mark.parametrize("name", ROBOTS)
def test_round_trip_reachable_targets_are_solved_within_tolerance_and_limits(name, rng):
    """Rule: FK of random in-limit q is solved; every success meets 1e-9 and the limits."""
    robot = load_robot(name)
    _, T = reachable_targets(robot, rng, 300)
    res = solve_ik(robot, T, seeds=6)
    assert res.success_rate >= 0.95, f"{name}: only {res.success_rate:.3f} solved"
    q = res.q[res.success]
    assert ((q >= robot.lower) & (q <= robot.upper)).all()
    # independent check of every claimed success through Pinocchio FK
    Ts = T[np.nonzero(res.success)[0]]
    for qi, Ti in zip(q[::7], Ts[::7]):
        F = robot.fk(qi)
        assert np.linalg.norm(F[:3, 3] - Ti[:3, 3]) < 1e-9
        assert rotation_angle(Ti[:3, :3].T @ F[:3, :3]) < 1e-9
    assert (res.pos_err[res.success] < 1e-9).all() and (res.rot_err[res.success] < 1e-9).all()


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_unreachable_targets_are_failures_never_successes(name, rng):
    """Rule: targets 3 m from the base are failures with a reason, never successes."""
    robot = load_robot(name)
    _, T = reachable_targets(robot, rng, 50)
    far = T.copy()
    far[:, :3, 3] *= 3.0 / np.linalg.norm(far[:, :3, 3], axis=1, keepdims=True)
    res = solve_ik(robot, far, seeds=6)
    assert not res.success.any()
    assert all(res.failure_reason(i) in ("no convergence", "limit-bound", "singular")
               for i in range(len(far)))


@pytest.mark.parametrize("name", ["ur5", "ur5p1", "panda"])
def test_defaults_solve_999_per_mille_of_reachable_targets(name):
    """Rule: with its defaults solve_ik solves ≥ 99.9 % of reachable targets, 0 false successes.

    2000 targets (FK of uniform in-limit q): at most 2 unsolved; every claim re-checked by FK.
    """
    robot = load_robot(name)
    _, T = reachable_targets(robot, np.random.default_rng(99), 2000)
    res = solve_ik(robot, T, stop_at_first=True)
    assert (~res.success[:, 0]).sum() <= 2
    q = res.q[res.success[:, 0], 0]
    Tq, _ = fk_jacobian_batch(robot.geometry, q)
    Ts = T[res.success[:, 0]]
    assert np.linalg.norm(Tq[:, :3, 3] - Ts[:, :3, 3], axis=1).max() < 1e-9
    assert rotation_angle(np.swapaxes(Ts[:, :3, :3], 1, 2) @ Tq[:, :3, :3]).max() < 1e-9
    assert ((q >= robot.lower) & (q <= robot.upper)).all()


def test_restarts_run_only_for_the_targets_the_seeds_left_unsolved(rng):
    """Rule: restarts leave the seeds' runs bit-identical and add one run where they all failed.

    The restart column is "not run" where a seed succeeded; the restart seeds continue the
    seeds' Halton sequence; seeds_used counts the searches.
    """
    robot = load_robot("panda")
    _, T = reachable_targets(robot, rng, 400)
    base = solve_ik(robot, T, seeds=6, restarts=0)
    res = solve_ik(robot, T, seeds=6)
    assert base.success.shape == (400, 6) and res.success.shape == (400, 7)
    np.testing.assert_array_equal(res.q[:, :6], base.q)
    np.testing.assert_array_equal(res.status[:, :6], base.status)
    np.testing.assert_array_equal(res.jacobian[:, :6], base.jacobian)
    solved = base.any_success
    assert (~solved).sum() >= 3 and res.any_success.sum() > solved.sum()
    assert (res.status[solved, 6] == STATUS_NOT_RUN).all() and np.isnan(res.q[solved, 6]).all()
    assert (res.status[~solved, 6] != STATUS_NOT_RUN).all()
    assert (res.seeds_used[solved] == 6).all() and (res.seeds_used[~solved] > 6).all()
    np.testing.assert_array_equal(res.restart_seeds,
                                  default_seeds(robot, 6 + DEFAULT_RESTARTS)[6:])
    ok = res.success[:, 6]
    Tq, J = fk_jacobian_batch(robot.geometry, res.q[ok, 6])
    assert np.linalg.norm(Tq[:, :3, 3] - T[ok, :3, 3], axis=1).max() < 1e-9
    np.testing.assert_allclose(res.jacobian[ok, 6], J, atol=1e-12)
    assert all(res.failure_reason(i) != "not run" for i in range(len(T)))


def test_explicit_seed_array_runs_exactly_those_seeds_unless_restarts_are_asked(rng):
    """Rule: an explicit seed array (as the study passes) gets no restarts by default.

    With ``restarts`` given, it gets the same restarts as the same seeds given as a count;
    a negative or non-integer ``restarts`` is an InputError.
    """
    robot = load_robot("ur5")
    _, T = reachable_targets(robot, rng, 300)
    seeds = default_seeds(robot, 6)
    plain = solve_ik(robot, T, seeds=seeds)
    assert plain.success.shape == (300, 6) and len(plain.restart_seeds) == 0
    asked = solve_ik(robot, T, seeds=seeds, restarts=DEFAULT_RESTARTS, stop_at_first=True)
    count = solve_ik(robot, T, seeds=6, stop_at_first=True)
    np.testing.assert_array_equal(asked.q, count.q)
    np.testing.assert_array_equal(asked.seeds_used, count.seeds_used)
    for bad in (-1, 2.5, True):
        with pytest.raises(InputError, match="restarts"):
            solve_ik(robot, T, restarts=bad)


@pytest.mark.parametrize("order", ["nearest", "given"])
def test_stop_at_first_agrees_with_all_seeds(order, rng):
    """Rule: stop_at_first solves a target iff some seed of the full run solves it.

    Whatever the order the seeds are tried in: each seed's run does not depend on the others.
    """
    robot = load_robot("ur5p1")
    _, T = reachable_targets(robot, rng, 200)
    full = solve_ik(robot, T, seeds=6)
    first = solve_ik(robot, T, seeds=6, stop_at_first=True, seed_order=order)
    np.testing.assert_array_equal(full.any_success, first.any_success)


def test_nearest_seed_order_tries_the_nearest_seed_first():
    """Rule: a target at a seed's own pose is solved by that seed first, in 0 iterations."""
    robot = load_robot("panda")
    seeds = default_seeds(robot, 6)
    T, _ = fk_jacobian_batch(robot.geometry, seeds[[4, 2]])
    res = solve_ik(robot, T, seeds=seeds, stop_at_first=True, seed_order="nearest")
    assert res.success.all()
    np.testing.assert_array_equal(res.iterations[:, 0], 0)
    np.testing.assert_allclose(res.q[:, 0], seeds[[4, 2]])
    given = solve_ik(robot, T, seeds=seeds, stop_at_first=True, seed_order="given")
    assert (given.iterations[:, 0] > 0).all()


def test_full_turn_joints_wrap_instead_of_sticking_at_a_limit():
    """Rule: a UR5 joint (range ±2π) pushed past +2π wraps instead of stalling at the limit.

    It continues at its equivalent angle − 2π; the solution stays inside the limits.
    """
    robot = load_robot("ur5")
    q_seed = np.array([2 * np.pi - 0.05, -1.2, 1.4, -1.0, 1.3, 0.4])
    q_goal = q_seed.copy()
    q_goal[0] += 0.4  # beyond +2π: reachable only as q_goal[0] − 2π
    T, _ = fk_jacobian_batch(robot.geometry, q_goal[None])
    res = solve_ik(robot, T, seeds=q_seed[None])
    assert res.success[0, 0], res.failure_reason(0)
    q = res.q[0, 0]
    assert robot.lower[0] <= q[0] <= robot.upper[0]
    assert abs(q[0] - (q_goal[0] - 2 * np.pi)) < 1e-6
    panda = load_robot("panda")
    assert not wrap_flags(panda.lower, panda.upper, panda.geometry.prismatic).any()
    assert wrap_flags(robot.lower, robot.upper, robot.geometry.prismatic).all()


def test_compiled_rigidity_check_agrees_with_the_reference(rng):
    """Rule: the kernel's rigid-transform test gives is_rigid's verdict on every pose.

    Good poses and bad ones: scaled, reflected, sheared, wrong last row, NaN.
    """
    robot = load_robot("ur5")
    _, T = reachable_targets(robot, rng, 60)
    T = T.copy()
    T[1, :3, :3] *= 1.001
    T[2, :3, 0] *= -1.0  # reflection, det −1
    T[3, 0, 1] += 1e-3
    T[4, 3, 2] = 1e-3
    T[5, 1, 3] = np.nan
    T[6, :3, :3] *= 1 + 1e-8  # within tolerance
    ok = np.empty(len(T), dtype=bool)
    rigid_flags(T, 1e-6, ok)
    np.testing.assert_array_equal(ok, is_rigid(T, 1e-6))
    assert not ok[1:6].any() and ok[6] and ok[0]


@pytest.mark.parametrize("damping", ["chan_lawrence", "nakamura", "wampler"])
def test_every_damping_schedule_converges_on_reachable_targets(damping, rng):
    """Rule: the three damping schedules all solve most reachable UR5 targets."""
    robot = load_robot("ur5")
    _, T = reachable_targets(robot, rng, 100)
    res = solve_ik(robot, T, seeds=6, damping=damping, max_iter=300)
    assert res.success_rate >= 0.9


def test_seeds_are_deterministic_within_limits_and_differ_by_seed():
    """Rule: same seed → same seeds; another seed → others; all inside the limits."""
    robot = load_robot("panda")
    a, b, c = default_seeds(robot, 6, 1), default_seeds(robot, 6, 1), default_seeds(robot, 6, 2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert ((a >= robot.lower) & (a <= robot.upper)).all() and a.shape == (6, 7)


def test_distinct_solutions_are_deduplicated_modulo_2pi(rng):
    """Rule: distinct() never returns two solutions equal modulo 2π."""
    robot = load_robot("ur5")
    _, T = reachable_targets(robot, rng, 20)
    res = solve_ik(robot, T, seeds=24)
    for i in range(len(T)):
        d = res.distinct(i)
        assert len(d) <= res.success[i].sum()
        for a in range(len(d)):
            for b in range(a):
                diff = (d[a] - d[b] + np.pi) % (2 * np.pi) - np.pi
                assert np.abs(diff).max() >= 1e-6


def test_bad_input_raises_package_errors(rng):
    """Rule: non-rigid targets, wrong seed length, seeds outside limits are InputErrors."""
    robot = load_robot("panda")
    _, T = reachable_targets(robot, rng, 2)
    bad = T.copy()
    bad[0, :3, :3] *= 1.1
    with pytest.raises(InputError, match="target 0 is not a rigid"):
        solve_ik(robot, bad)
    with pytest.raises(InputError, match="shape"):
        solve_ik(robot, T[:, :3, :])
    with pytest.raises(InputError, match=r"\(S, 7\)"):
        solve_ik(robot, T, seeds=np.zeros((3, 6)))
    seeds = default_seeds(robot, 2)
    seeds[1, 3] = 0.5  # joint 4 of the Panda must be negative
    with pytest.raises(JointLimitError, match=r"seeds\[1\]\[3\]"):
        solve_ik(robot, T, seeds=seeds)


@pytest.mark.parametrize("name", ["ur5", "ur5p1"])
def test_closed_form_branches_reproduce_the_target(name, rng):
    """Rule: every valid closed-form branch (UR5: 8; UR5+1: 8 per θ7) maps back to the target."""
    design = {"x_G": 0.02, "y_G": -0.03, "z_G": 0.15}
    if name == "ur5":
        design["beta"] = -1.1
    robot = load_robot(name, design)
    _, T = reachable_targets(robot, rng, 40)
    q, valid = closed_form_solutions(robot, T, theta7=np.linspace(-2, 2, 9))
    Tq, _ = fk_jacobian_batch(robot.geometry, np.where(valid[..., None], q, 0.0))
    err = np.abs(Tq - T[:, None]).max(axis=(-1, -2))
    assert valid.any(axis=1).all() and (err[valid] < 1e-9).all()
    if name == "ur5":
        assert (valid.sum(axis=1) == 8).mean() > 0.5


def test_certification_flags_a_multistart_that_missed_the_best_branch(rng):
    """Rule: found_best is True for the closed-form optimum itself, False for a worse μ̃."""
    robot = load_robot("ur5", {"x_G": 0.02, "y_G": -0.02, "z_G": 0.16, "beta": -1.15})
    _, T = reachable_targets(robot, rng, 30)
    kappa_max = robot.kappa_max
    q, valid = closed_form_solutions(robot, T)
    mu, kappa = mu_kappa_at(robot.geometry, np.where(valid[..., None], q, 0),
                            torque_weights(robot.effort), W_U_PROBE, robot.length_scale)
    mu = np.where(valid & (kappa < kappa_max), mu, np.inf)
    cert_best = certify(robot, T, mu.min(axis=1), kappa_max=kappa_max, w_u=W_U_PROBE)
    ok = np.isfinite(cert_best.mu_closed_form)
    assert cert_best.found_best[ok].all()
    cert_worse = certify(robot, T, mu.min(axis=1) * 1.01, kappa_max=kappa_max, w_u=W_U_PROBE)
    assert not cert_worse.found_best[ok].any()
