"""Rules of the virtual fixtures and the admittance law (thesis ch. 5)."""

import numpy as np
import pytest

from optdesign.errors import InputError
from optdesign.robots import load_robot
from optdesign.sim.admittance import fixtures as fx
from optdesign.sim.admittance.admittance import compensated_velocity, orientation_error
from optdesign.sim.admittance.simulate import Inversion, Law, Operator, simulate
from optdesign.sim.admittance.spline import CatmullRomSpline

VLIM = np.radians([57.0, 57.0, 114.0, 360.0, 360.0, 360.0])


def test_projectors_symmetric_idempotent_scale_invariant_complete(rng):
    """Rule (eqs. 5.3–5.4): P_U symmetric, idempotent, invariant to scaling D; P_U + P_V = I."""
    for _ in range(20):
        D = fx.preferred_direction_matrix(rng.normal(size=(2, 3)), rng.normal(size=(1, 3)))
        P_U, P_V = fx.projectors(D)
        np.testing.assert_allclose(P_U, P_U.T, atol=1e-12)
        np.testing.assert_allclose(P_U @ P_U, P_U, atol=1e-12)
        np.testing.assert_allclose(fx.projectors(-3.7 * D)[0], P_U, atol=1e-12)
        np.testing.assert_allclose(P_U + P_V, np.eye(6), atol=1e-12)
        np.testing.assert_allclose(P_U @ D, D, atol=1e-12)
        assert np.linalg.matrix_rank(P_U) == 3


def test_degenerate_directions_raise():
    """Bad input (eq. 5.2): dependent or zero virtual units give InputError naming them."""
    with pytest.raises(InputError, match="dependent"):
        fx.preferred_direction_matrix([[1, 0, 0], [2, 0, 0]])
    with pytest.raises(InputError, match="zero"):
        fx.preferred_direction_matrix([], [[0, 0, 0]])
    with pytest.raises(InputError, match="dependent"):
        fx.projectors(np.array([[1.0, 2.0], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]]))
    with pytest.raises(InputError, match="dependent"):
        fx.move_along_plane(np.zeros(3), np.eye(3), [0, 1, 0], [0, -2, 0])


def test_boundary_mu_not_below_r_raises():
    """Bad input (eqs. 5.16–5.17): μ >= r gives InputError."""
    with pytest.raises(InputError, match="μ_U"):
        fx.move_along_axis(np.zeros(3), np.eye(3), [1, 0, 0], r_U=0.05, mu_U=0.05)
    with pytest.raises(InputError, match="μ_V"):
        fx.cylinder(np.zeros(3), np.eye(3), [1, 0, 0], 0.1, 0.01, 0.02, 0.03)


def test_force_along_preferred_direction_moves_only_along_u(rng):
    """Rule (eq. 5.6): with c_V = 0 a force along U (plus noise across) moves the tool along U."""
    D = fx.preferred_direction_matrix([[0.3, -1.0, 0.2]])
    P_U, _ = fx.projectors(D)
    u = D[:, 0] / np.linalg.norm(D[:, 0])
    for _ in range(10):
        gamma = 7.0 * u + rng.normal(size=6)
        xd, _ = compensated_velocity(gamma, P_U, np.zeros(6), np.ones(6), np.zeros(6),
                                     np.full(6, 0.01), 0, 0.9, 5.0, 1.0, 1.0)
        assert np.linalg.norm(xd - (xd @ u) * u) < 1e-12
        assert xd @ u > 0


def test_boundary_stops_motion_at_r_U():
    """Rule (eq. 5.16): pushing along an axis fixture, the tool stops at r_U from the target."""
    robot = load_robot("pa10")
    q0 = np.radians([0.0, 15.0, 100.0, 0.0, -25.0, 0.0])
    T0 = robot.flange_pose(q0)
    f = fx.move_along_axis(T0[:3, 3], T0[:3, :3], [1, 0, 0], r_U=0.05, mu_U=0.01)
    op = Operator(push=20.0, period=1e6, phase=np.pi / 2, force_noise=0, torque_noise=0,
                  hold=0.0)
    tr = simulate(robot, robot.geometry.flange, q0, f, Law(), Inversion(), op, 8.0, VLIM)
    travel = tr.x[:, 0] - T0[0, 3]
    assert travel.max() <= 0.05 + 1e-4
    assert travel[-1] > 0.045          # it did get there
    assert abs(travel[-1] - travel[-200]) < 1e-4   # and stands still


def test_spline_closest_point_matches_dense_sampling(rng):
    """Rule (eqs. 5.27–5.28, C.3): the quadratic search finds the true closest point."""
    s = np.linspace(0, 2 * np.pi, 9)
    spl = CatmullRomSpline(np.stack([0.1 * s, 0.05 * np.sin(s), 0.02 * np.cos(s)], axis=1))
    grid = np.linspace(0, spl.length, 20001)
    pts = np.array([spl.point(v) for v in grid])
    for _ in range(25):
        x = spl.point(rng.uniform(0, spl.length)) + rng.normal(scale=0.01, size=3)
        d_dense = np.linalg.norm(pts - x, axis=1).min()
        d_ours = np.linalg.norm(spl.point(spl.closest(x)) - x)
        assert d_ours <= d_dense + 1e-7


def test_spline_arc_length_parametrisation():
    """Rule (eq. 5.26, B.2): p(s) is (approximately) arc-length parametrised, ends at knots."""
    K = np.array([[0, 0, 0], [0.1, 0.05, 0], [0.2, 0, 0], [0.3, -0.05, 0.01]])
    spl = CatmullRomSpline(K, segments=200)
    np.testing.assert_allclose(spl.point(0.0), K[0], atol=1e-12)
    np.testing.assert_allclose(spl.point(spl.length), K[-1], atol=1e-12)
    s = np.linspace(0, spl.length, 401)
    step = np.linalg.norm(np.diff([spl.point(v) for v in s], axis=0), axis=1)
    np.testing.assert_allclose(step, spl.length / 400, rtol=0.02)


def test_spline_needs_four_points():
    """Bad input (eq. B.6): a spline with fewer than four knots gives InputError."""
    with pytest.raises(InputError, match="at least 4"):
        CatmullRomSpline(np.zeros((3, 3)) + np.arange(3)[:, None])


def test_zero_velocity_limit_raises():
    """Bad input: a joint velocity limit of zero gives InputError naming the joint."""
    robot = load_robot("pa10")
    q0 = np.radians([0.0, 15.0, 100.0, 0.0, -25.0, 0.0])
    T0 = robot.flange_pose(q0)
    f = fx.move_along_axis(T0[:3, 3], T0[:3, :3], [1, 0, 0])
    vl = VLIM.copy()
    vl[2] = 0.0
    with pytest.raises(InputError, match="E1"):
        simulate(robot, robot.geometry.flange, q0, f, Law(), Inversion(), Operator(), 1.0, vl)


def test_orientation_error_points_to_target():
    """Rule (eqs. 5.11–5.13): e_r is the full rotation angle, towards R_TAR (ω = e_r fixes it)."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("xyz", [0.3, -0.2, 0.5]).as_matrix()
    w = np.array([0.05, -0.1, 0.08])
    R_tar = Rotation.from_rotvec(w).as_matrix() @ R
    np.testing.assert_allclose(orientation_error(R_tar, R), w, atol=1e-12)


def test_cone_radius_grows_along_axis():
    """Rule (eq. 5.24): a cone keeps the TCP within ‖δ_Up‖ tan φ of its axis."""
    robot = load_robot("pa10")
    q0 = np.radians([0.0, 15.0, 100.0, 0.0, -25.0, 0.0])
    T0 = robot.flange_pose(q0)
    axis = np.array([0.0, 0.0, -1.0])
    f = fx.cone(T0[:3, 3], T0[:3, :3], axis, np.radians(15), mu_V=0.005)
    op = Operator(push=10.0, period=1e6, phase=np.pi / 2, force_noise=3.0, torque_noise=0.0,
                  hold=0.0, seed=3)
    tr = simulate(robot, robot.geometry.flange, q0, f, Law(c_V=0.0), Inversion(), op, 6.0,
                  VLIM)
    d = tr.x[:, :3] - T0[:3, 3]
    ax = d @ axis
    lateral = np.linalg.norm(d - np.outer(ax, axis), axis=1)
    assert ax[-1] > 0.05
    assert np.all(lateral <= np.maximum(ax, 0) * np.tan(np.radians(15)) + 5e-4)
