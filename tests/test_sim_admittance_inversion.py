"""Rules of the singularity-robust inversions (thesis ch. 6)."""

import numpy as np

from optdesign.kinematics.numeric import fk_jacobian
from optdesign.robots import load_robot
from optdesign.sim.admittance import inversion as inv


def _state(q):
    robot = load_robot("pa10")
    g = robot.geometry
    T, J = np.eye(4), np.zeros((6, 6))
    org = np.zeros((6, 3))
    fk_jacobian(g.placements, np.ascontiguousarray(g.flange), g.prismatic, q, T, J, np.eye(4),
                np.zeros((6, 3)), org)
    return T, J, T[:3, 3] - org[5]


def test_dls_forms_agree_and_reduce_to_pseudoinverse(rng):
    """Rule (eqs. 6.27–6.32): Jᵀ(JJᵀ+λI)⁻¹ equals the SVD form; λ = 0 gives J⁺."""
    J = rng.normal(size=(6, 6))
    x = rng.normal(size=6)
    np.testing.assert_allclose(inv.dls(J, x, 0.3), inv.dls_svd(J, x, 0.3), atol=1e-12)
    np.testing.assert_allclose(inv.dls(J, x, 0.0), np.linalg.pinv(J) @ x, atol=1e-9)
    assert inv.nakamura_damping(0.0, 0.02, 0.005) == 0.005
    assert inv.nakamura_damping(0.03, 0.02, 0.005) == 0.0


def test_adjugate_and_null_vector(rng):
    """Rule (eqs. 6.37–6.48): adj J = det J · J⁻¹, and the null vector of [J −u]."""
    J = rng.normal(size=(6, 6))
    u = rng.normal(size=6)
    u /= np.linalg.norm(u)
    adj, det = inv.adjugate(J)
    np.testing.assert_allclose(adj, np.linalg.det(J) * np.linalg.inv(J), atol=1e-10)
    n = inv.null_vector_augmented(J, u)
    np.testing.assert_allclose(n[:6], adj @ u, atol=1e-10)          # (−1)^6 = 1
    np.testing.assert_allclose(n[6], det, atol=1e-10)
    np.testing.assert_allclose(np.hstack([J, -u[:, None]]) @ n, 0, atol=1e-10)


def test_wrist_factorisation_matches_thesis():
    """Rule (eqs. 6.3, 6.60–6.62, 6.24): J's wrist columns are R_3 M, det J = det A · (−s5)."""
    q = np.radians([20.0, 30.0, 70.0, 40.0, -35.0, 10.0])
    _, J, r = _state(q)
    M, adj, det_m = inv.wrist_adjugate(q[3], q[4])
    np.testing.assert_allclose(J[3:, 3:], inv.pa10_R3(q) @ M, atol=1e-12)
    np.testing.assert_allclose(adj, det_m * np.linalg.inv(M), atol=1e-12)
    xd = np.array([0.01, -0.02, 0.03, 0.1, -0.05, 0.02])
    th, _, rel, det = inv.adjoint_wrist(J, q, r, xd, 1.0, 100.0, 1.0, 1e-9, 0.02)
    assert rel == inv.REL_REGULAR
    np.testing.assert_allclose(det, np.linalg.det(J), rtol=1e-10)
    np.testing.assert_allclose(J @ th, xd, atol=1e-12)               # = J⁻¹ ẋ (eq. 6.53)


def test_adjoint_finite_at_s5_zero_and_tracks_direction_where_dls_deviates():
    """Rule (eqs. 6.40, 6.52, 6.58, 6.66): finite adjoint rates at s5 = 0, on-course; DLS not.

    At and near s5 = 0, J θ̇ of the adjoint method stays along the command while DLS's
    end-effector motion leaves that direction.
    """
    thd_max, v_max = 1.0, 0.05
    for th5 in (0.0, 1e-4, 1e-2):
        q = np.radians([0.0, 10.0, 80.0, 0.0, 0.0, 0.0])
        q[4] = th5
        _, J, r = _state(q)
        U, s, Vt = np.linalg.svd(J)
        xd = 0.03 * (0.6 * U[:, -1] + 0.8 * U[:, 0])      # partly along the singular direction
        th, _, rel, _ = inv.adjoint_wrist(J, q, r, xd, 1.0, thd_max, v_max, 1e-9, 0.02)
        assert np.isfinite(th).all()
        assert np.linalg.norm(th) <= thd_max * np.linalg.norm(xd) / v_max * (1 + 1e-9)
        y = J @ th
        if np.linalg.norm(y) > 1e-12:                      # away from pure self-motion
            assert y @ xd / (np.linalg.norm(y) * np.linalg.norm(xd)) > 1 - 1e-9
        else:
            assert rel == inv.REL_TYPE_A and np.linalg.norm(th) > 0
        lam = inv.nakamura_damping(inv.manipulability(J), 0.02, 0.005)
        yd = J @ inv.dls(J, xd, lam)
        assert yd @ xd / (np.linalg.norm(yd) * np.linalg.norm(xd)) < 0.99
    # type B exactly at the singularity: a command orthogonal to the singular direction
    q = np.radians([0.0, 10.0, 80.0, 0.0, 0.0, 0.0])
    _, J, r = _state(q)
    xd = np.array([0.0, 0.02, 0.0, 0.0, 0.0, 0.0])
    th, _, rel, _ = inv.adjoint_wrist(J, q, r, xd, 1.0, thd_max, v_max, 1e-9, 0.02)
    assert rel == inv.REL_TYPE_B
    np.testing.assert_allclose(J @ th, xd, atol=1e-12)


def test_general_fallback_type_b_solves_the_command():
    """Rule (stated fallback): without a factorised det, type B uses the truncated SVD."""
    q = np.radians([0.0, 10.0, 80.0, 0.0, 0.0, 0.0])
    _, J, _ = _state(q)
    xd = np.array([0.0, 0.02, 0.0, 0.0, 0.0, 0.0])
    th, _, rel, _ = inv.adjoint_general(J, xd, 1.0, 1.0, 0.05, 1e-9, 1e-9)
    assert rel == inv.REL_TYPE_B
    np.testing.assert_allclose(J @ th, xd, atol=1e-10)
