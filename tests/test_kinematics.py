"""Kinematics: the four back ends agree, the log map round-trips, chains match reference URDFs."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROBOTS

from optdesign.kinematics import numeric
from optdesign.kinematics.numeric import rotation_angle
from optdesign.kinematics.symbolic import symbolic_frames, symbolic_kinematics
from optdesign.reference_models import urdf_path
from optdesign.robots import load_robot
from optdesign.robots.geometry import probe_transform


def random_design(robot, rng):
    """A design drawn inside the paper's bounds (paper 001 §4, eqs. 13–15)."""
    d = {}
    for k in robot.design:
        if k in ("x_G", "y_G"):
            d[k] = rng.uniform(-0.15, 0.15)
        elif k == "z_G":
            d[k] = rng.uniform(0.05, 0.30)
        elif k == "beta":
            d[k] = rng.uniform(-3 * np.pi / 4, 3 * np.pi / 4)
    return d


def pinocchio_reference(robot, q):
    """Pinocchio back end (``robots/chain.py``'s model): joint frames, pose and J of C."""
    return robot.joint_poses(q), robot.fk(q), robot.jacobian(q)


def numba_single(robot, q):
    """The compiled single-configuration kernel :func:`numeric.fk_jacobian` (the IK's)."""
    g, n = robot.geometry, robot.nq
    T, J = np.empty((4, 4)), np.empty((6, n))
    numeric.fk_jacobian(g.placements, g.tip, g.prismatic, q, T, J, np.empty((4, 4)),
                        np.empty((n, 3)), np.empty((n, 3)))
    return T, J


@pytest.mark.parametrize("name", ROBOTS)
def test_numba_numpy_casadi_and_pinocchio_agree_to_1e12(name, rng):
    """Rule: the four back ends give the same frames, pose and Jacobian of C to 1e-12.

    At random designs and configurations: the compiled kernel (one configuration), the
    batched array API, CasADi (pose, Jacobian and every frame of ``symbolic_frames``) and
    Pinocchio (``Robot.joint_poses``, ``Robot.fk``, ``Robot.jacobian``).
    """
    for _ in range(5):
        robot = load_robot(name)
        robot = robot.with_design(**random_design(robot, rng))
        g = robot.geometry
        sym = symbolic_kinematics(robot.spec)
        sym_frames = symbolic_frames(robot.spec)
        p = [robot.design[k] for k in sym.design_names]
        Q = robot.random_configurations(10, rng)
        T_batch, J_batch = numeric.fk_jacobian_batch(g, Q)
        F_batch = numeric.chain_frames(g, Q, (g.flange, probe_transform(robot.spec, robot.design)))
        C_batch = numeric.tip_poses(g, Q)
        for k, q in enumerate(Q):
            F_pin, T_pin, J_pin = pinocchio_reference(robot, q)
            T_nb, J_nb = numba_single(robot, q)
            F_sym = np.array([np.array(F) for F in sym_frames(q, p)])
            for T in (T_nb, T_batch[k], C_batch[k], np.array(sym.pose(q, p))):
                np.testing.assert_allclose(T, T_pin, atol=1e-12, rtol=0)
            for J in (J_nb, J_batch[k], np.array(sym.jacobian(q, p))):
                np.testing.assert_allclose(J, J_pin, atol=1e-12, rtol=0)
            np.testing.assert_allclose(F_batch[k, :robot.nq + 1], F_pin, atol=1e-12, rtol=0)
            np.testing.assert_allclose(F_batch[k], F_sym, atol=1e-12, rtol=0)
            np.testing.assert_allclose(F_batch[k, -2], robot.flange_pose(q), atol=1e-12, rtol=0)


def test_batched_api_keeps_leading_axes(rng):
    """Rule: a (…, n) batch gives (…, ·, ·) arrays equal to the flat batch row by row."""
    robot = load_robot("panda_axis")
    Q = robot.random_configurations(6, rng).reshape(2, 3, robot.nq)
    T, J = numeric.fk_jacobian_batch(robot.geometry, Q)
    F = numeric.chain_frames(robot.geometry, Q)
    assert T.shape == (2, 3, 4, 4) and J.shape == (2, 3, 6, robot.nq)
    assert F.shape == (2, 3, robot.nq + 1, 4, 4)
    T_flat, J_flat = numeric.fk_jacobian_batch(robot.geometry, Q.reshape(6, -1))
    np.testing.assert_array_equal(T.reshape(6, 4, 4), T_flat)
    np.testing.assert_array_equal(J.reshape(6, 6, -1), J_flat)


def random_axes(rng, n):
    """``n`` unit vectors drawn uniformly on the sphere."""
    a = rng.normal(size=(n, 3))
    return a / np.linalg.norm(a, axis=1, keepdims=True)


# distance of θ to π, and the round-trip tolerance there (see numeric.log_rotation)
NEAR_PI = [(0.0, 1e-12), (1e-12, 1e-11), (1e-9, 1e-11), (1e-7, 1e-8), (3e-7, 1e-8),
           (1e-6, 1e-9), (1e-4, 1e-11), (1e-2, 1e-12)]


@pytest.mark.parametrize("gap,tol", NEAR_PI)
def test_log_map_round_trips_near_pi(gap, tol, rng):
    """Rule: exp(log R) = R and ‖log R‖ = θ for θ = π − gap, gap from 0 to 1e-2.

    The tolerance is ε/sin θ in the band where the axis is taken from the skew part (see
    ``numeric.log_rotation``), 1e-12 where it is not.
    """
    w = random_axes(rng, 500) * (np.pi - gap)
    R = np.array([pin.exp3(x) for x in w])
    log = numeric.rotation_log(R)
    np.testing.assert_allclose(numeric.rotation_exp(log), R, atol=tol, rtol=0)
    np.testing.assert_allclose(numeric.rotation_angle(R), np.pi - gap, atol=1e-12, rtol=0)
    if gap > 0.0:  # below π the log is unique: it is the rotation vector itself
        np.testing.assert_allclose(log, w, atol=4 * tol, rtol=0)


@pytest.mark.parametrize("theta", [0.0, 1e-14, 1e-12, 1e-9, 1e-6, 1e-3, 0.5, 2.0])
def test_log_map_round_trips_from_zero(theta, rng):
    """Rule: log(exp(w)) = w and exp(log R) = R to 1e-12 for θ = ‖w‖ from 0 to 2 rad.

    θ = 0: the identity has log 0.
    """
    w = random_axes(rng, 200) * theta
    R = np.array([pin.exp3(x) for x in w])
    log = numeric.rotation_log(R)
    np.testing.assert_allclose(log, w, atol=1e-12, rtol=0)
    np.testing.assert_allclose(numeric.rotation_exp(log), R, atol=1e-12, rtol=0)


def test_log_map_agrees_with_pinocchio_log3(rng):
    """Rule: rotation_log = the rotation vector (1e-13) = Pinocchio's log3 (1e-11), θ ≤ π − 0.01.

    log3 is the less accurate of the two near π (~1e-12 at θ = π − 0.01).
    """
    w = random_axes(rng, 500) * rng.uniform(0, np.pi - 0.01, size=(500, 1))
    R = np.array([pin.exp3(x) for x in w])
    log = numeric.rotation_log(R)
    np.testing.assert_allclose(log, w, atol=1e-13, rtol=0)
    np.testing.assert_allclose(log, [pin.log3(x) for x in R], atol=1e-11, rtol=0)


def test_pose_error_is_position_difference_and_log_of_relative_rotation(rng):
    """Rule: pose_errors(T_t, T) = (p_t − p, log(R_t Rᵀ)) in the base frame."""
    robot = load_robot("ur5")
    Q = robot.random_configurations(20, rng)
    T = numeric.tip_poses(robot.geometry, Q)
    Tt = T[::-1]
    e = numeric.pose_errors(Tt, T)
    np.testing.assert_allclose(e[:, :3], Tt[:, :3, 3] - T[:, :3, 3], atol=1e-15)
    R_rel = Tt[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2)
    np.testing.assert_allclose(e[:, 3:], [pin.log3(x) for x in R_rel], atol=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_matches_finite_differences_of_fk(name, rng):
    """Rule: each column of J is the derivative of (p_C, rotation) along that joint."""
    robot = load_robot(name)
    robot = robot.with_design(**random_design(robot, rng))
    h = 1e-6
    for q in robot.random_configurations(5, rng):
        J = robot.jacobian(q)
        for i in range(robot.nq):
            dq = np.zeros(robot.nq)
            dq[i] = h
            Tp, Tm = robot.fk(q + dq), robot.fk(q - dq)
            v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            dR = Tp[:3, :3] @ Tm[:3, :3].T          # ≈ exp([ω] 2h)
            w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (4 * h)
            np.testing.assert_allclose(J[:3, i], v, atol=1e-7)
            np.testing.assert_allclose(J[3:, i], w, atol=1e-7)


def test_ur5_matches_example_robot_data_urdf_within_1mm(rng):
    """Rule (paper 001 Table 1): standard DH ≈ ur5_robot.urdf `base`→`tool0` within 1 mm."""
    model = pin.buildModelFromUrdf(str(urdf_path("ur_description/urdf/ur5_robot.urdf")))
    data = model.createData()
    robot = load_robot("ur5")
    worst_p = worst_r = 0.0
    for q in robot.random_configurations(200, rng):
        pin.framesForwardKinematics(model, data, q)
        T_base = data.oMf[model.getFrameId("base")].homogeneous
        T_tool0 = data.oMf[model.getFrameId("tool0")].homogeneous
        T = np.linalg.inv(T_base) @ T_tool0
        F = robot.flange_pose(q)
        worst_p = max(worst_p, np.linalg.norm(T[:3, 3] - F[:3, 3]))
        worst_r = max(worst_r, float(rotation_angle(T[:3, :3].T @ F[:3, :3])))
    assert worst_p < 1e-3, f"position differs by {worst_p * 1e3:.3f} mm"
    assert worst_r < 1e-9, f"orientation differs by {worst_r:.2e} rad"


def test_panda_matches_example_robot_data_urdf_to_1e9(rng):
    """Rule (paper 001 Table 1): modified DH = panda.urdf `panda_link8` to 1e-9."""
    model = pin.buildModelFromUrdf(str(urdf_path("panda_description/urdf/panda.urdf")))
    data = model.createData()
    robot = load_robot("panda")
    for q in robot.random_configurations(200, rng):
        qq = np.zeros(model.nq)
        qq[:7] = q
        pin.framesForwardKinematics(model, data, qq)
        T = data.oMf[model.getFrameId("panda_link8")].homogeneous
        np.testing.assert_allclose(robot.flange_pose(q), T, atol=1e-9, rtol=0)


def test_panda_axis_is_panda_translated_along_world_y(rng):
    """Rule (paper 000 §2.2): the linear axis moves the Panda base along world Y, nothing else."""
    panda, axis = load_robot("panda"), load_robot("panda_axis")
    for q in panda.random_configurations(20, rng):
        s = rng.uniform(-0.45, 0.45)
        T_axis = axis.fk(np.concatenate([[s], q]))
        T = panda.fk(q)
        T[1, 3] += s
        np.testing.assert_allclose(T_axis, T, atol=1e-12)


def pa10_featherstone_fk(th, l1=0.317, l2=0.450, l3=0.480, l6=0.070):
    """PA10-6C end-effector pose from paper 002, eqs. 6.1–6.10 (written independently)."""
    def rz(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    def rmx(t):  # R(-X, t)
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])

    t1, t2, t3, t4, t5, t6 = th
    R = rz(t1) @ rmx(t2 + t3) @ rz(t4) @ rmx(t5) @ rz(t6)
    dv = np.cos(t2) * l2 + np.cos(t2 + t3) * l3
    dh = np.sin(t2) * l2 + np.sin(t2 + t3) * l3
    p = np.array([-np.sin(t1) * dh, np.cos(t1) * dh, l1 + dv]) + R @ [0, 0, l6]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T, dh


def test_pa10_dh_table_reproduces_featherstone_kinematics(rng):
    """Rule (paper 002 eqs. 6.1–6.10, 6.24): same pose, and |det J| = |d^h l2 l3 s3 s5|."""
    robot = load_robot("pa10")
    for q in robot.random_configurations(100, rng):
        T, dh = pa10_featherstone_fk(q)
        np.testing.assert_allclose(robot.flange_pose(q), T, atol=1e-12)
        # det J is independent of the reference point; take J at the flange (tool = 0).
        J = load_robot("pa10", {"x_G": 0, "y_G": 0, "z_G": -0.04}).jacobian(q)
        expected = dh * 0.450 * 0.480 * np.sin(q[2]) * np.sin(q[4])
        assert abs(abs(np.linalg.det(J)) - abs(expected)) < 1e-12


def test_ur5p1_reduces_to_ur5_geometry_when_theta7_is_zero(rng):
    """Rule (paper 001 Table 1): row 6** is row 6 with α=-π/2 and d6 = z_G.

    With θ7 = 0 and T_p = Rx(π/2), UR5+1 equals a UR5 with d6 = z_G and the tool offset
    (x_G, y_G, 0) seen through Rx(-π/2).
    """
    ur5p1 = load_robot("ur5p1", {"x_G": 0.03, "y_G": -0.02, "z_G": 0.2})
    # Rx(-π/2) (row 6**) · Rx(π/2) (β) = I, so probe frame = UR5 flange frame with d6 = z_G
    # and the offset (x_G, y_G, 0) seen through Rx(-π/2): (x_G, 0, -y_G).
    ur5 = load_robot("ur5", {"x_G": 0.03, "y_G": 0.0, "z_G": 0.02, "beta": 0.0})
    spec = ur5.spec
    from dataclasses import replace

    rows = list(spec.joints)
    rows[5] = replace(rows[5], d=0.2)
    ur5 = type(ur5)(replace(spec, joints=tuple(rows)), ur5.design)
    for q in ur5.random_configurations(20, rng):
        np.testing.assert_allclose(ur5p1.fk(np.concatenate([q, [0.0]])), ur5.fk(q), atol=1e-12)
