"""Force index μ̃ (paper 001 eqs. 7–8): Rayleigh-quotient minimum and its scaling."""

import numpy as np
import pytest
from conftest import ROBOTS

from optdesign.index import (
    W_U_PROBE,
    best_of_ties,
    condition_number,
    force_index,
    mu_tilde,
    order_with_ties,
    probe_frame_jacobian,
    rayleigh_quotient,
    torque_weights,
    uniformity,
    wrench_weights,
)
from optdesign.index_fast import mu_kappa
from optdesign.kinematics.numeric import fk_jacobian_batch
from optdesign.robots import load_robot


def probe_jacobians(name, rng, n=20):
    robot = load_robot(name)
    out = []
    for q in robot.random_configurations(n, rng):
        T = robot.fk(q)
        out.append(probe_frame_jacobian(robot.jacobian(q), T[:3, :3]))
    return robot, np.array(out)


@pytest.mark.parametrize("name", ROBOTS)
def test_mu_tilde_is_the_minimum_of_the_rayleigh_quotient(name, rng):
    """Rule: μ̃ ≤ μ(w) for every wrench w, with equality at the returned eigen-wrench."""
    robot, Jp = probe_jacobians(name, rng)
    w_t = torque_weights(robot.effort)
    mu, w_star = mu_tilde(Jp, w_t, W_U_PROBE, return_wrench=True)
    W = rng.normal(size=(Jp.shape[0], 5000, 6))
    quotients = rayleigh_quotient(Jp[:, None], w_t, W_U_PROBE, W)
    # eigh is accurate to ~1e-16 of the largest eigenvalue: allow that much below μ̃.
    scale = np.linalg.norm(Jp, axis=(1, 2)) ** 2 * w_t.max()
    tol = 1e-13 * scale
    assert (quotients >= mu[:, None] - tol[:, None]).all(), "a wrench beat the minimum"
    np.testing.assert_allclose(
        rayleigh_quotient(Jp, w_t, W_U_PROBE, w_star) - mu, 0.0, atol=tol.max()
    )
    np.testing.assert_allclose(np.einsum("ni,i,ni->n", w_star, W_U_PROBE, w_star), 1.0)


def test_scaling_wu_by_c_scales_mu_by_one_over_c(rng):
    """Rule: μ̃(c W_u) = μ̃(W_u) / c (the quotient's denominator is linear in W_u)."""
    robot, Jp = probe_jacobians("ur5", rng)
    w_t = torque_weights(robot.effort)
    for c in (0.1, 3.0, 250.0):
        # Well-conditioned samples only: near a singularity μ̃ is at eigh's round-off level.
        ok = mu_tilde(Jp, w_t, W_U_PROBE) > 1e-6
        np.testing.assert_allclose(
            mu_tilde(Jp, w_t, c * W_U_PROBE)[ok], mu_tilde(Jp, w_t, W_U_PROBE)[ok] / c, rtol=1e-9
        )


def test_wu_weights_follow_the_probe_frame_order():
    """Rule (paper 001 §3.1): axial force 12 N on z_p, lateral 5 N, moments 0.5 and 0.02 Nm."""
    np.testing.assert_array_equal(wrench_weights(), [5, 5, 12, 0.5, 0.5, 0.02])
    np.testing.assert_array_equal(W_U_PROBE, wrench_weights())


def test_index_is_invariant_to_the_base_frame_but_not_to_the_probe_frame(rng):
    """Rule: μ̃ uses the probe-frame wrench: a base-frame rotation leaves it, a probe one not."""
    robot, _ = probe_jacobians("ur5", rng, 1)
    q = robot.random_configurations(1, rng)[0]
    J, R = robot.jacobian(q), robot.fk(q)[:3, :3]
    w_t = torque_weights(robot.effort)
    Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    Q *= np.sign(np.linalg.det(Q))
    J_rot = np.vstack([Q @ J[:3], Q @ J[3:]])
    mu_a = mu_tilde(probe_frame_jacobian(J, R), w_t)
    mu_b = mu_tilde(probe_frame_jacobian(J_rot, Q @ R), w_t)
    assert mu_a == pytest.approx(mu_b, rel=1e-12)
    mu_c = mu_tilde(probe_frame_jacobian(J, R @ Q), w_t)
    assert abs(mu_c - mu_a) / mu_a > 1e-6


def test_force_index_matches_manual_generalised_eigenvalue(rng):
    """Rule: force_index(robot, q) = min eig of W_u⁻¹ J W_t Jᵀ (paper 001 eq. 8)."""
    robot = load_robot("panda")
    q = robot.random_configurations(1, rng)[0]
    T = robot.fk(q)
    Jp = probe_frame_jacobian(robot.jacobian(q), T[:3, :3])
    A = np.linalg.inv(np.diag(W_U_PROBE)) @ Jp @ np.diag(1 / robot.effort) @ Jp.T
    assert force_index(robot, q) == pytest.approx(np.linalg.eigvals(A).real.min(), rel=1e-10)


def test_condition_number_is_frame_independent_and_infinite_at_singularity(rng):
    """Rule: κ(diag(I/L, I) J) ignores rotations of the frame; UR5 wrist q5 = 0 is singular."""
    robot = load_robot("ur5")
    q = robot.random_configurations(1, rng)[0]
    J = robot.jacobian(q)
    Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    k = condition_number(J, 0.5)
    assert condition_number(np.vstack([Q @ J[:3], Q @ J[3:]]), 0.5) == pytest.approx(k)
    q[4] = 0.0
    assert condition_number(robot.jacobian(q), 0.5) > 1e12


def test_uniformity_is_max_over_min():
    """Rule (eq. 16): ε = max μ̃ / min μ̃."""
    assert uniformity([2.0, 8.0, 4.0]) == 4.0


@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_mu_kappa_matches_the_reference_definitions(name, rng):
    """Rule: index_fast gives index.mu_tilde (to eigh's accuracy) and index.condition_number.

    With κ_max, μ̃ is inf exactly where κ ≥ κ_max and unchanged elsewhere.
    """
    robot = load_robot(name)
    Q = robot.random_configurations(40, rng)
    T, J = fk_jacobian_batch(robot.geometry, Q)
    R = T[:, :3, :3]
    w_t = torque_weights(robot.effort)
    mu_ref = mu_tilde(probe_frame_jacobian(J, R), w_t, W_U_PROBE)
    kappa_ref = condition_number(J, 0.5)
    mu, kappa = mu_kappa(J, R, w_t, W_U_PROBE, 0.5)
    # eigh is accurate to ~1e-16 of the largest eigenvalue (the Jacobi sweeps are better)
    scale = np.linalg.norm(probe_frame_jacobian(J, R), axis=(1, 2)) ** 2 * w_t.max()
    np.testing.assert_allclose(mu, mu_ref, rtol=1e-9, atol=1e-13 * scale.max())
    np.testing.assert_allclose(kappa, kappa_ref, rtol=1e-9)
    k_max = float(np.median(kappa))
    mu_c, kappa_c = mu_kappa(J, R, w_t, W_U_PROBE, 0.5, kappa_max=k_max)
    np.testing.assert_array_equal(kappa_c, kappa)
    drop = kappa >= k_max
    assert np.isinf(mu_c[drop]).all() and drop.any()
    np.testing.assert_array_equal(mu_c[~drop], mu[~drop])


def test_ties_between_equal_mu_go_to_the_first_candidate():
    """Rule: μ̃ equal up to round-off are a tie, decided by candidate order.

    The order is the seed or branch index, so the chosen configuration does not follow the
    last bits of μ̃.
    """
    mu = np.array([[1.0 + 3e-15, 1.0, 2.0],         # tie by round-off: the first
                   [1.0 + 1e-6, 1.0, 1.0 - 1e-15],  # a real difference, then a tie: index 1
                   [np.inf, np.inf, np.inf],        # nothing feasible: 0
                   [np.inf, 2.0, 2.0 * (1 + 1e-12)]])
    assert best_of_ties(mu).tolist() == [0, 1, 0, 1]
    rng = np.random.default_rng(0)
    base = rng.uniform(1e-5, 1e-3, size=(50, 6))
    jitter = base * (1 + rng.uniform(-1e-13, 1e-13, size=base.shape))
    tied = np.concatenate([base, base], axis=1)  # each value twice: index j and j + 6
    assert np.array_equal(best_of_ties(tied),
                          best_of_ties(np.concatenate([jitter, base], axis=1)))
    assert (best_of_ties(tied) < 6).all()


def test_ranking_keeps_tied_candidates_in_their_order():
    """Rule: a ranking by μ̃ orders ties (within 1e-9) by index, not by round-off."""
    mu = np.array([3.0, 1.0 + 2e-15, 2.0, 1.0, 5.0, 2.0 - 1e-14])
    assert order_with_ties(mu).tolist() == [1, 3, 2, 5, 0, 4]
    assert order_with_ties(np.array([])).tolist() == []
