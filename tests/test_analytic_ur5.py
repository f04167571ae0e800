"""Tests of the closed-form UR5 inverse kinematics (optdesign.ik.analytic_ur5).

Every random draw is seeded; each test's docstring states the rule it checks.
"""

from __future__ import annotations

import numpy as np
import pytest

from optdesign.ik.analytic_ur5 import (
    BRANCH_SIGNS,
    UR5_PAPER_DH,
    expand_equivalents,
    ur5_fk,
    ur5_ik,
    wrap_angle,
    wrap_to_limits,
)

P = UR5_PAPER_DH
TOL = 1e-9
LIM = 2.0 * np.pi


def _dh_params(d6=P["d6"]):
    return dict(P, d6=d6)


def _chain_reference(q, d1, a2, a3, d4, d5, d6):
    """Independent FK: explicit product Rz(θ) Tz(d) Tx(a) Rx(α), one target at a time."""

    def rz(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def rx(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def tz(d):
        T = np.eye(4)
        T[2, 3] = d
        return T

    def tx(a):
        T = np.eye(4)
        T[0, 3] = a
        return T

    table = [
        (0.0, np.pi / 2, d1),
        (a2, 0.0, 0.0),
        (a3, 0.0, 0.0),
        (0.0, np.pi / 2, d4),
        (0.0, -np.pi / 2, d5),
        (0.0, 0.0, d6),
    ]
    T = np.eye(4)
    for theta, (a, alpha, d) in zip(q, table):
        T = T @ rz(theta) @ tz(d) @ tx(a) @ rx(alpha)
    return T


def _pose_errors(T_a, T_b):
    """Position error (m, Euclidean) and rotation error (Frobenius) between pose arrays."""
    dp = np.linalg.norm(T_a[..., :3, 3] - T_b[..., :3, 3], axis=-1)
    dr = np.linalg.norm(T_a[..., :3, :3] - T_b[..., :3, :3], axis=(-2, -1))
    return dp, dr


def _random_rotation(rng, n):
    qq = rng.normal(size=(n, 4))
    qq /= np.linalg.norm(qq, axis=1, keepdims=True)
    w, x, y, z = qq.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def _check_roundtrip(q, params):
    """Shared rule: all valid branches reproduce FK(q); one branch equals q modulo 2π."""
    T = ur5_fk(q, **params)
    Q, V = ur5_ik(T, **params)
    n = q.shape[0]
    assert Q.shape == (n, 8, 6) and V.shape == (n, 8)
    # Every valid branch reproduces the target.
    T_back = ur5_fk(np.where(V[..., None], Q, 0.0), **params)
    dp, dr = _pose_errors(T_back, T[:, None])
    assert np.all(dp[V] < TOL), dp[V].max()
    assert np.all(dr[V] < TOL), dr[V].max()
    # Invalid branches are NaN, valid ones are wrapped to (−π, π].
    assert np.all(np.isnan(Q[~V]))
    assert np.all((Q[V] > -np.pi) & (Q[V] <= np.pi))
    # The original configuration is one of the branches (mod 2π), away from the wrist
    # singularity where θ6 is a convention.
    nonsing = np.abs(np.sin(q[:, 4])) > 1e-3
    diff = np.abs(wrap_angle(Q - q[:, None, :])).max(axis=-1)
    best = np.nanmin(np.where(V, diff, np.inf), axis=1)
    assert np.all(best[nonsing] < 1e-7), best[nonsing].max()
    return Q, V


def test_fk_matches_independent_chain_product():
    """Rule: ur5_fk equals the explicit DH chain product to 1e-12 (50 seeded q, two d6)."""
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, size=(50, 6))
    for d6 in (P["d6"], 0.2):
        params = _dh_params(d6)
        T = ur5_fk(q, **params)
        ref = np.stack([_chain_reference(qi, **params) for qi in q])
        np.testing.assert_allclose(T, ref, atol=1e-12)
        # Leading batch dims are preserved.
        assert ur5_fk(q.reshape(5, 10, 6), **params).shape == (5, 10, 4, 4)


def test_fk_zero_configuration():
    """Rule: at q = 0 the UR5 tool sits at (a2 + a3, -(d4 + d6), d1 - d5), z6 = -y0."""
    T = ur5_fk(np.zeros(6), **P)
    np.testing.assert_allclose(
        T[:3, 3], [P["a2"] + P["a3"], -(P["d4"] + P["d6"]), P["d1"] - P["d5"]], atol=1e-15
    )
    np.testing.assert_allclose(T[:3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)


def test_roundtrip_500_random_configurations():
    """Rule: 500 seeded q in [−π, π]^6 round-trip through FK→IK.

    IK gives 8 branches, each valid one hits the target to 1e-9 (m, Frobenius), and one
    equals q mod 2π (non-singular q).
    """
    rng = np.random.default_rng(2024)
    q = rng.uniform(-np.pi, np.pi, size=(500, 6))
    _, V = _check_roundtrip(q, P)
    assert np.all(V.sum(axis=1) >= 1)


@pytest.mark.parametrize("d6", [0.2, 0.05, 0.30])
def test_roundtrip_other_d6(d6):
    """Rule: with d6 ≠ 0.0823 (0.2 and the design bounds 0.05, 0.30), FK→IK round-trips."""
    rng = np.random.default_rng(int(d6 * 1000))
    q = rng.uniform(-np.pi, np.pi, size=(300, 6))
    _check_roundtrip(q, _dh_params(d6))


def test_ik_uses_d6():
    """Rule: solving with the wrong d6 does not reproduce the target (d6 is really used)."""
    rng = np.random.default_rng(3)
    q = rng.uniform(-np.pi, np.pi, size=(50, 6))
    T = ur5_fk(q, **_dh_params(0.2))
    Q, V = ur5_ik(T, **P)
    T_back = ur5_fk(np.where(V[..., None], Q, 0.0), **_dh_params(0.2))
    dp, _ = _pose_errors(T_back, T[:, None])
    assert np.all(dp[V] > 1e-3)


def test_unreachable_targets_have_no_branch():
    """Rule: ‖p‖ > 1.2 m exceeds d1+|a2|+|a3|+d4+d5+d6 = 1.1927 m, so no branch is valid."""
    rng = np.random.default_rng(4)
    n = 400
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = _random_rotation(rng, n)
    T[:, :3, 3] = direction * rng.uniform(1.2001, 3.0, size=(n, 1))
    Q, V = ur5_ik(T, **P)
    assert not V.any()
    assert np.all(np.isnan(Q))


def test_wrist_centre_inside_shoulder_cylinder_is_unreachable():
    """Rule: a wrist centre closer than d4 to the base axis makes every branch invalid."""
    T = np.eye(4)
    T[:3, 3] = [0.02, 0.03, 0.4 + P["d6"]]  # z6 = z0, so p05 = (0.02, 0.03, 0.4)
    Q, V = ur5_ik(T, **P)
    assert Q.shape == (8, 6) and V.shape == (8,)
    assert not V.any()


def test_batch_and_single_calls_agree():
    """Rule: ur5_ik on an (N, 4, 4) batch equals N single (4, 4) calls (NaNs included)."""
    rng = np.random.default_rng(5)
    q = rng.uniform(-np.pi, np.pi, size=(40, 6))
    T = ur5_fk(q, **P)
    T[::7, :3, 3] *= 4.0  # some unreachable targets in the batch
    Qb, Vb = ur5_ik(T, **P)
    for i in range(len(T)):
        Qi, Vi = ur5_ik(T[i], **P)
        assert Qi.shape == (8, 6) and Vi.shape == (8,)
        np.testing.assert_array_equal(Vi, Vb[i])
        np.testing.assert_allclose(Qi, Qb[i], atol=1e-12, equal_nan=True)
    # Arbitrary leading dimensions.
    Q3, V3 = ur5_ik(T.reshape(4, 10, 4, 4), **P)
    np.testing.assert_allclose(Q3.reshape(40, 8, 6), Qb, atol=0, equal_nan=True)
    np.testing.assert_array_equal(V3.reshape(40, 8), Vb)


def test_branch_order_signs():
    """Rule: branch b of the closed form has the signs of row b of BRANCH_SIGNS.

    Branch b has sign(sin θ5) = BRANCH_SIGNS[b, 1] and sign(θ3) = BRANCH_SIGNS[b, 2]; the
    two shoulder halves differ in θ1 (generic targets).
    """
    rng = np.random.default_rng(6)
    q = rng.uniform(-np.pi, np.pi, size=(200, 6))
    Q, V = ur5_ik(ur5_fk(q, **P), **P)
    for b in range(8):
        vb = V[:, b]
        assert np.all(np.sign(np.sin(Q[vb, b, 4])) * BRANCH_SIGNS[b, 1] >= 0)
        assert np.all(Q[vb, b, 2] * BRANCH_SIGNS[b, 2] >= 0)
    both = V[:, 0] & V[:, 4]
    assert np.all(np.abs(wrap_angle(Q[both, 0, 0] - Q[both, 4, 0])) > 1e-6)
    # θ1 is shared within a shoulder half, (θ5, θ6) within a (shoulder, wrist) quarter.
    for b in range(8):
        vb = V[:, b] & V[:, 4 * (b // 4)]
        np.testing.assert_allclose(Q[vb, b, 0], Q[vb, 4 * (b // 4), 0], atol=0)
        vb = V[:, b] & V[:, 2 * (b // 2)]
        np.testing.assert_allclose(Q[vb, b, 4:], Q[vb, 2 * (b // 2), 4:], atol=0)


@pytest.mark.parametrize("q5", [0.0, np.pi])
def test_wrist_singularity_convention(q5):
    """Rule: at s5 = 0 the singular branches are valid, have θ6 = 0 and hit the target.

    When the original q6 = 0, the original q is one of them.
    """
    rng = np.random.default_rng(7)
    n = 100
    q = rng.uniform(-np.pi, np.pi, size=(n, 6))
    q[:, 2] = rng.choice([-1.0, 1.0], size=n) * np.pi / 2  # elbow well inside its reach
    q[:, 4] = q5
    T = ur5_fk(q, **P)
    Q, V = ur5_ik(T, **P)
    T_back = ur5_fk(np.where(V[..., None], Q, 0.0), **P)
    dp, dr = _pose_errors(T_back, T[:, None])
    assert np.all(dp[V] < TOL) and np.all(dr[V] < TOL)
    # Find, per target, the shoulder half whose θ1 matches the original (singular half).
    d1 = np.abs(wrap_angle(Q[:, :, 0] - q[:, None, 0]))
    sing = V & (d1 < 1e-9) & (np.abs(np.sin(Q[:, :, 4])) < 1e-9)
    assert np.all(sing.sum(axis=1) >= 2)  # both wrist signs coincide, at least one elbow
    assert np.all(Q[sing][:, 5] == 0.0)
    # With q6 = 0 the original configuration is recovered exactly (mod 2π).
    q[:, 5] = 0.0
    Q, V = ur5_ik(ur5_fk(q, **P), **P)
    diff = np.abs(wrap_angle(Q - q[:, None, :])).max(axis=-1)
    assert np.all(np.nanmin(np.where(V, diff, np.inf), axis=1) < 1e-7)


def test_elbow_stretched_boundary_is_valid():
    """Rule: a fully stretched elbow (θ3 = 0, |cos θ3| = 1 up to rounding) is a valid branch."""
    rng = np.random.default_rng(8)
    q = rng.uniform(-np.pi, np.pi, size=(50, 6))
    q[:, 2] = 0.0
    q[:, 4] = np.where(np.abs(np.sin(q[:, 4])) < 0.1, 1.0, q[:, 4])
    _check_roundtrip(q, P)


def test_wrap_to_limits_examples():
    """Rule: with ±2π limits, θ ≠ 0 has two copies θ + 2πk, θ = 0 has three.

    With [−π, π] limits, π has the two copies ±π.
    """
    reps, ok = wrap_to_limits(np.array([0.5, -0.5, 0.0, np.pi]), -LIM, LIM)
    assert reps.shape == (4, 3)
    np.testing.assert_allclose(reps[0, ok[0]], [0.5 - LIM, 0.5])
    np.testing.assert_allclose(reps[1, ok[1]], [-0.5, LIM - 0.5])
    np.testing.assert_allclose(reps[2, ok[2]], [-LIM, 0.0, LIM])
    np.testing.assert_allclose(reps[3, ok[3]], [-np.pi, np.pi])
    assert np.all(np.isnan(reps[~ok]))
    reps, ok = wrap_to_limits(np.pi, -np.pi, np.pi)
    np.testing.assert_allclose(reps[ok], [-np.pi, np.pi])
    # Narrow limits: angle without a copy in range.
    reps, ok = wrap_to_limits(np.array([2.0, 0.5]), -1.0, 1.0)
    assert not ok[0].any() and ok[1].sum() == 1


def test_wrap_to_limits_random():
    """Rule: every copy is ≡ θ (mod 2π) and inside the limits; none is missed.

    Their number is the number of integers k with lower ≤ θ + 2πk ≤ upper (seeded,
    per-joint limits).
    """
    rng = np.random.default_rng(9)
    theta = rng.uniform(-10, 10, size=(300, 6))
    lower = -np.array([1.0, 2.0, 3.0, 4.0, 2 * np.pi, 7.0])
    upper = np.array([1.5, 2.0, 3.0, 5.0, 2 * np.pi, 6.0])
    reps, ok = wrap_to_limits(theta, lower, upper)
    t = np.broadcast_to(theta[..., None], reps.shape)
    assert np.all(np.abs(wrap_angle(reps[ok] - t[ok])) < 1e-12)
    lo = np.broadcast_to(lower[:, None], reps.shape)
    hi = np.broadcast_to(upper[:, None], reps.shape)
    assert np.all((reps[ok] >= lo[ok]) & (reps[ok] <= hi[ok]))
    k = np.arange(-5, 6)
    brute = (
        (theta[..., None] + 2 * np.pi * k >= lower[:, None])
        & (theta[..., None] + 2 * np.pi * k <= upper[:, None])
    ).sum(-1)
    np.testing.assert_array_equal(ok.sum(-1), brute)


def test_expand_equivalents():
    """Rule: under ±2π limits each valid generic branch expands to 2^6 = 64 copies.

    All copies are in the limits, ≡ the branch mod 2π, pairwise distinct and give the same
    FK pose.
    """
    rng = np.random.default_rng(10)
    q = rng.uniform(-np.pi, np.pi, size=(20, 6))
    T = ur5_fk(q, **P)
    Q, V = ur5_ik(T, **P)
    qs, vs = expand_equivalents(Q, V, -LIM, LIM)
    assert qs.shape == (20, 8 * 64, 6) and vs.shape == (20, 8 * 64)
    np.testing.assert_array_equal(vs.reshape(20, 8, 64).sum(-1), 64 * V)
    assert np.all(np.isnan(qs[~vs]))
    assert np.all(np.abs(qs[vs]) <= LIM)
    src = np.repeat(Q, 64, axis=1)
    assert np.all(np.abs(wrap_angle(qs[vs] - src[vs])) < 1e-12)
    T_back = ur5_fk(np.where(vs[..., None], qs, 0.0), **P)
    dp, dr = _pose_errors(T_back, T[:, None])
    assert np.all(dp[vs] < TOL) and np.all(dr[vs] < TOL)
    for i in range(3):
        rows = qs[i][vs[i]]
        assert len(np.unique(np.round(rows, 9), axis=0)) == len(rows)
    # An angle exactly at 0 has three copies, so that joint contributes a factor 3.
    Q0 = Q[:1].copy()
    V0 = V[:1].copy()
    Q0[0, V0[0], 1] = 0.0
    qs0, vs0 = expand_equivalents(Q0, V0, -LIM, LIM)
    assert qs0.shape == (1, 8 * 3 * 32, 6)
    assert vs0.sum() == V0.sum() * 3 * 32
