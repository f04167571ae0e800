"""The torque family (paper 000): plant vs model, the laws' rules, the closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import FIXTURE_RESULTS

from optdesign.errors import ConfigError
from optdesign.kinematics.rotations import quaternion_matrices, quaternions
from optdesign.patient import load_patient
from optdesign.results_format import read_design_record
from optdesign.robots import load_robot
from optdesign.sim.scenario import load_scenario
from optdesign.sim.torque import kernels, laws
from optdesign.sim.torque.controller import Controller, Gains
from optdesign.sim.torque.model import ControllerModel
from optdesign.sim.torque.plant import Plant, export_design
from optdesign.sim.torque.references import line, self_rotation
from optdesign.sim.torque.simulate import SimulationDiverged, run
from optdesign.sim.torque.skin import Chest, SkinModel, contact_force

RECORD = FIXTURE_RESULTS / "filippeschi2021" / "panda.json"
K_P = np.array([500, 200, 500, 40, 40, 40.0])
K_P_NULL = np.array([100, 7, 4, 4, 5, 4, 3, 4.0])
K_D_NULL = np.r_[26 * 10.0, 0.9 * np.sqrt(K_P_NULL[1:])]
SINGULAR = np.array([kernels.SINGULAR_SIGMA, kernels.SINGULAR_DAMPING])


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    """The chosen Panda design on the axis, exported (URDF + MJCF) once for the module."""
    rec = read_design_record(RECORD)
    robot = load_robot("panda_axis", rec.design)
    patient = load_patient(rec.patient)
    configs = {n: np.r_[0.0, q] for n, q in zip(rec.names, rec.q, strict=True)
               if np.isfinite(q).all()}
    files = export_design(robot, patient, rec.p_s, configs, tmp_path_factory.mktemp("plant"))
    armature = robot.spec.extra["dynamics"]["armature"]
    model = ControllerModel(files.urdf, armature)
    return {"rec": rec, "robot": robot, "patient": patient, "configs": configs,
            "files": files, "model": model, "armature": armature}


def _plant(design, skin=True, **kw):
    chest = Chest.of(design["patient"], design["rec"].p_s) if skin else None
    return Plant(design["files"].mjcf, design["model"].joint_names, chest, SkinModel(), **kw)


def _gains():
    return Gains(K_P, 2.2 * np.sqrt(K_P), K_P_NULL, K_D_NULL)


def test_plant_and_controller_model_are_the_same_robot(design, rng):
    """Plant and controller model are the same robot.

    Rule: with contacts off and torques applied, MuJoCo's q̈ equals Pinocchio's ABA
    (armature included) to 1e-6 relative at random states (the controller model).
    """
    import mujoco

    model = design["model"]
    plant = _plant(design, skin=False)
    for _ in range(20):
        q = rng.uniform(model.lower, model.upper)
        dq = rng.normal(size=model.nq)
        tau = rng.uniform(-0.3, 0.3, model.nq) * model.effort
        plant.data.qpos[:], plant.data.qvel[:], plant.data.ctrl[:] = q, dq, tau
        mujoco.mj_forward(plant.model, plant.data)
        a = model.forward_dynamics(q, dq, tau)
        assert np.abs(plant.data.qacc - a).max() <= 1e-6 * np.abs(a).max()


def test_armature_is_in_both_models(design):
    """Rule: the reflected motor inertias of robots/panda_axis.toml reach plant and model."""
    plant = _plant(design, skin=False)
    assert np.allclose(plant.model.dof_armature, design["armature"])
    assert np.allclose(design["model"].model.armature, design["armature"])


def test_null_space_torque_makes_no_task_force(design, rng):
    """Null space torque makes no task force.

    Rule (paper 000 eq. 5): ‖J⁺ᵀ ℵ τ‖ is at numerical zero, for the projector and the
    compiled kernel alike, and the kernel equals ℵ τ.
    """
    model = design["model"]
    for _ in range(10):
        q = rng.uniform(model.lower, model.upper)
        J = model.jacobian(q)
        tau = rng.normal(size=model.nq) * 10
        N = laws.null_projector(J)
        Jp = laws.pseudo_inverse(J)
        zero = 1e-12 * np.linalg.norm(Jp) ** 2 * np.linalg.norm(tau)  # rounding scale
        assert np.abs(Jp.T @ (N @ tau)).max() < zero
        assert np.allclose(kernels.projected(np.ascontiguousarray(J), tau, SINGULAR), N @ tau,
                           atol=1e-10)
        Ja = np.ascontiguousarray(J[:, 1:])
        Jpa = laws.pseudo_inverse(Ja)
        zero = 1e-12 * np.linalg.norm(Jpa) ** 2 * np.linalg.norm(tau)
        assert np.abs(Jpa.T @ kernels.projected(Ja, tau[1:], SINGULAR)).max() < zero


def test_projector_at_a_singularity_is_finite_and_passes_the_lost_direction(rng):
    """Projector at a singularity is finite and passes the lost direction.

    Rule (singularity-robust projector): at a rank-deficient J (two equal rows) the compiled
    ℵ τ is finite and passes τ's part along the joint motion J has lost unchanged, where
    eq. 5's (J Jᵀ)⁻¹ does not exist.
    """
    J = rng.normal(size=(6, 6))
    J[5] = J[4]
    tau = rng.normal(size=6)
    out = kernels.projected(J, tau, SINGULAR)
    lost = np.linalg.svd(J)[2][-1]  # J lost = 0
    assert np.isfinite(out).all()
    assert abs(lost @ out - lost @ tau) < 1e-9


def test_mujoco_instability_warning_is_a_divergence(design):
    """MuJoCo instability warning is a divergence.

    Rule (divergence in every path): a non-finite control, which MuJoCo zeroes with a
    warning instead of failing, stops the run with SimulationDiverged naming MuJoCo's
    warning (the compiled fully redundant loop).
    """
    model = design["model"]
    q0 = design["configs"]["E4"]
    p0, R0 = model.pose(q0)
    ref = line(p0, R0, [0, 1, 0], 0.1, 0.1, 0.5, 1.0, q0, 1e-3)
    ref.p[500:] = np.nan  # a non-finite set-point from 0.5 s on
    ctl = Controller("redundant", Gains(K_P, 2.2 * np.sqrt(K_P), K_P_NULL, K_D_NULL),
                     model.lower, model.upper)
    with pytest.raises(SimulationDiverged) as exc:
        run(_plant(design), model, ctl, ref, q0)
    assert "MuJoCo: non-finite control" in str(exc.value)
    assert 0.5 <= exc.value.t < 0.52


def test_adaptive_jla_gain_is_zero_inside_and_linear_to_the_limit():
    """Adaptive jla gain is zero inside and linear to the limit.

    Rule (paper 000 §4.2, Table 3): K_JLA = 0 between the thresholds, rising linearly to
    the weighting limit at the mechanical limit, on both sides.
    """
    q_min, q_max = np.radians([-166.0]), np.radians([166.0])
    lo, hi, k = q_min + np.radians(30), q_max - np.radians(30), np.array([20.0])
    inside = np.radians(np.linspace(-135.9, 135.9, 50))
    assert all(laws.adaptive_jla_gain(np.array([v]), q_min, q_max, lo, hi, k)[0] == 0
               for v in inside)
    for frac in (0.0, 0.25, 0.5, 1.0):
        up = hi + frac * (q_max - hi)
        down = lo - frac * (lo - q_min)
        assert laws.adaptive_jla_gain(up, q_min, q_max, lo, hi, k)[0] == pytest.approx(20 * frac)
        assert laws.adaptive_jla_gain(down, q_min, q_max, lo, hi, k)[0] == pytest.approx(
            20 * frac)


def test_jla_torque_pushes_towards_the_middle_and_its_gradient_is_eq7():
    """Jla torque pushes towards the middle and its gradient is eq7.

    Rule (paper 000 eqs. 6–7): τ_JLA = K² ∂w/∂q pushes each joint towards the middle of
    its range; the gradient equals a finite difference of w_JLA.
    """
    q_min, q_max = np.array([-1.0, 0.0, -3.0]), np.array([1.0, 2.0, 1.0])
    q = np.array([0.6, 0.2, -2.5])

    def w(q):
        return -np.sum(((q - (q_min + q_max) / 2) / (q_max - q_min)) ** 2) / (2 * len(q))

    g = laws.jla_gradient(q, q_min, q_max)
    fd = np.array([(w(q + h) - w(q - h)) / 2e-6 for h in np.eye(3) * 1e-6])
    assert np.allclose(g, fd, atol=1e-9)
    tau = laws.jla_torque(np.full(3, 6.0), np.zeros(3), q, np.zeros(3), q_min, q_max)
    assert np.all(np.sign(tau) == -np.sign(q - (q_min + q_max) / 2))
    assert np.allclose(tau, 36.0 * g)


def test_switching_follows_x_lim():
    """Switching follows x lim.

    Rule (paper 000 §4.1): inside ±X_lim the axis holds and the arm follows; beyond, the
    axis takes the excess and the arm holds its Y at the limit relative to the axis.
    """
    assert laws.switching_targets(0.3, 0.0, 0.45) == (pytest.approx(0.3), 0.0)
    y_arm, s_des = laws.switching_targets(0.7, 0.1, 0.45)
    assert s_des == pytest.approx(0.25) and y_arm == pytest.approx(0.55)
    y_arm, s_des = laws.switching_targets(-0.6, 0.0, 0.45)
    assert s_des == pytest.approx(-0.15) and y_arm == pytest.approx(-0.45)


def test_rotation_error_kernel_and_quaternions(rng):
    """Rotation error kernel and quaternions.

    Rule: the compiled rotation error equals the readable one; quaternions are unit, w ≥ 0
    and rebuild the matrix (Pinocchio's and ours, quaternion_matrices).
    """
    import pinocchio as pin

    for _ in range(20):
        R, Rd = pin.exp3(rng.normal(size=3)), pin.exp3(rng.normal(size=3))
        e = laws.rotation_error(Rd, R)
        assert np.allclose(kernels.rotation_error(Rd, R), e, atol=1e-12)
        assert np.allclose(pin.exp3(e) @ R, Rd, atol=1e-9)
    Rs = np.array([pin.exp3(rng.normal(size=3) * 2) for _ in range(50)])
    Q = quaternions(Rs)
    assert np.allclose(np.linalg.norm(Q, axis=1), 1) and (Q[:, 0] >= 0).all()
    assert np.allclose(quaternion_matrices(Q), Rs, atol=1e-12)
    for q, R in zip(Q, Rs, strict=True):
        assert np.allclose(pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix(), R)


def test_skin_pushes_back_along_the_normal_only_when_touching(design):
    """Skin pushes back along the normal only when touching.

    Rule (skin model): no force off the skin; touching at the top of the chest, the push is
    k δ along +z (up) at rest.
    """
    rec, patient = design["rec"], design["patient"]
    chest, skin = Chest.of(patient, rec.p_s), SkinModel()
    top = rec.p_s + np.array([0.0, -0.2, 0.0])  # on the ellipse's top line
    down = np.array([0.0, 0.0, -1.0])
    F, _, d = contact_force(skin, chest, top + [0, 0, 0.01], down, np.zeros(3), np.zeros(3))
    assert d == 0 and not F.any()
    F, _, d = contact_force(skin, chest, top - [0, 0, 0.005], down, np.zeros(3), np.zeros(3))
    assert d == pytest.approx(0.005, abs=1e-9)
    assert np.allclose(F, [0, 0, skin.stiffness * 0.005], atol=1e-9)


def _line_run(design, mode, x_lim=None):
    from optdesign.ik import solve_ik
    from optdesign.sim.torque.controller import AxisServo

    model = design["model"]
    arm = load_robot("panda", design["rec"].design)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.45, 0.0, 0.35]
    qa = solve_ik(arm, T[None], seeds=np.array([[0, -0.3, 0, -2.2, 0, 2.0, 0.785]])).q[0, 0]
    q0 = np.r_[0.0, qa]
    p0, R0 = model.pose(q0)
    ref = line(p0, R0, [0, 1, 0], 0.8, 0.5, 12.0, 14.0, q0, 1e-3)
    axis = AxisServo(x_lim=x_lim) if x_lim else AxisServo()
    ctl = Controller(mode, _gains(), model.lower, model.upper, axis=axis)
    return run(_plant(design), model, ctl, ref, q0)


def test_line_needs_the_axis(design):
    """Line needs the axis.

    Rule (paper 000 §3.3): the 0.8 m line along Y is not trackable by the arm alone (axis
    locked) and is with the axis (fully redundant mode).
    """
    with_axis = _line_run(design, "redundant")
    alone = _line_run(design, "decoupled", x_lim=10.0)
    err = [np.abs(t.x[-1, :3] - t.x_des[-1, :3]).max() for t in (with_axis, alone)]
    assert err[0] < 1e-3, err
    assert err[1] > 0.05, err
    assert abs(alone.q[:, 0]).max() < 1e-3  # the axis really stayed


def test_contact_settles_at_12_newton(design):
    """Contact settles at 12 newton.

    Rule (paper 001 §3.1): a contact held for 2 s settles at 12 N ± 1 N along
    the probe axis (integral force loop on the impedance set-point).
    """
    model = design["model"]
    q0 = design["configs"]["E4"]
    p0, R0 = model.pose(q0)
    ref = self_rotation(p0, R0, 0.0, 3.0, 1.0, 4.0, q0, 12.0, 3.0, 1e-3)
    from optdesign.sim.torque.controller import ForceLoop

    ctl = Controller("redundant", _gains(), model.lower, model.upper,
                     force=ForceLoop(k_f=0.02, max_depth=0.25))
    tr = run(_plant(design), model, ctl, ref, q0)
    push = -tr.f_contact[:, 2]
    held = push[tr.t >= 2.0]
    assert abs(held - 12.0).max() <= 1.0, (held.min(), held.max())


#: Bound on the relative energy drift of an unactuated, contact-free run (1 kHz, implicitfast,
#: 0.5 s from rest at a mid-range configuration, gravity on, no joint at a limit).
ENERGY_DRIFT = 5e-3


def test_energy_of_an_unactuated_run_is_conserved(design):
    """Energy of an unactuated run is conserved.

    Rule: without torques, contact or friction, MuJoCo's energy (potential + kinetic)
    drifts by less than ENERGY_DRIFT of the kinetic energy gained over 0.5 s.
    """
    import mujoco

    model = design["model"]
    plant = _plant(design, skin=False, energy=True)
    q0 = design["configs"]["E1"].copy()
    q0[1:] = (model.lower[1:] + model.upper[1:]) / 2
    plant.reset(q0)
    energies, kinetic = [], []
    for _ in range(500):
        plant.step(np.zeros(model.nq))
        energies.append(plant.energy())
        kinetic.append(plant.data.energy[1])
    q = plant.data.qpos
    rng_ = plant.model.jnt_range
    assert ((q > rng_[:, 0] + 1e-3) & (q < rng_[:, 1] - 1e-3)).all()
    drift = abs(energies[-1] - energies[0]) / max(kinetic)
    assert drift < ENERGY_DRIFT, drift
    assert max(kinetic) > 1.0  # it did fall: the bound is not vacuous
    del mujoco


def test_diverging_simulation_stops_with_time_and_state(design):
    """Diverging simulation stops with time and state.

    Rule (bad input): unstable gains (negative damping, which the scenario loader
    rejects but the API allows) stop the run with SimulationDiverged naming the time and the
    state, and no trajectory is returned.
    """
    model = design["model"]
    q0 = design["configs"]["E4"]
    p0, R0 = model.pose(q0)
    ref = line(p0, R0, [0, 1, 0], 0.1, 0.1, 0.5, 1.0, q0, 1e-3)
    g = Gains(K_P, 2.2 * np.sqrt(K_P), K_P_NULL, -K_D_NULL * 20)
    ctl = Controller("redundant", g, model.lower, model.upper)
    with pytest.raises(SimulationDiverged) as exc:
        run(_plant(design), model, ctl, ref, q0)
    assert "diverged at t =" in str(exc.value) and "q = " in str(exc.value)
    assert exc.value.t < 1.0


def test_scenario_files_load_and_bad_ones_name_the_key(tmp_path):
    """Scenario files load and bad ones name the key.

    Rule (data as data): every shipped scenario validates; a wrong key, a bad value and a
    missing design record each raise ConfigError naming the file and the key.
    """
    for name in ("line_redundant", "line_decoupled", "self_rotation", "examination",
                 "examination_ur5", "examination_ur5p1"):
        sc = load_scenario(name)
        assert sc.cases and sc.duration > 0
    src = load_scenario("line_redundant").path.read_text()
    for bad, key in ((src.replace("K_d_factor = 2.2", "K_d_factr = 2.2"), "K_d_factr"),
                     (src.replace("length = 0.8", "length = -0.8"), "line.length"),
                     (src.replace("panda.json", "nope.json"), "record"),
                     (src.replace('mode = "redundant"', 'mode = "fast"'), "controller.mode")):
        p = tmp_path / "bad.toml"
        p.write_text(bad)
        with pytest.raises(ConfigError) as exc:
            load_scenario(p)
        assert key in str(exc.value) and "bad.toml" in str(exc.value)
    with pytest.raises(ConfigError):
        load_scenario("no_such_scenario")


def test_simulate_cli_reports_bad_input_without_traceback(tmp_path, capsys):
    """Rule: `optdesign simulate` with an invalid scenario exits with status 2 and one line."""
    from optdesign.cli import main

    p = tmp_path / "bad.toml"
    p.write_text('family = "torque"\nkind = "line"\n')
    assert main(["simulate", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "error:" in err and "Traceback" not in err
    assert not (tmp_path / "o" / "trajectory.npz").exists()


def test_unreachable_line_is_a_clear_error(tmp_path):
    """Unreachable line is a clear error.

    Rule (bad input): a line whose end is outside the platform's reachable space
    is refused before simulating, naming the file and the point.
    """
    from optdesign.errors import InputError
    from optdesign.sim.torque.runner import Setup

    src = load_scenario("line_redundant").path.read_text().replace("length = 0.8",
                                                                    "length = 2.5")
    p = tmp_path / "far.toml"
    p.write_text(src)
    with pytest.raises(InputError, match="outside the reachable space"):
        Setup(load_scenario(p), tmp_path / "out")


def test_compiled_redundant_loop_equals_the_general_loop(design):
    """Compiled redundant loop equals the general loop.

    Rule: the fully redundant mode's fast loop (compiled step) records what the general loop
    records (the general one runs when a joint-limit reflex is set; a margin of 1e-9 rad
    never triggers here), contact included — to rounding: the fast loop moves MuJoCo's body
    velocity to the probe site itself instead of calling mj_objectVelocity.
    """
    model = design["model"]
    q0 = design["configs"]["E4"]
    p0, R0 = model.pose(q0)
    ref = self_rotation(p0, R0, 0.3, 1.0, 0.5, 1.6, q0, 12.0, 1.0, 1e-3)
    runs = []
    for margin in (None, 1e-9):
        ctl = Controller("redundant", _gains(), model.lower, model.upper)
        runs.append(run(_plant(design), model, ctl, ref, q0, reflex_margin=margin))
    a, b = runs
    assert (np.abs(a.f_contact).sum(axis=1) > 0).any()
    for k in ("q", "dq", "tau", "x", "f_contact", "tau_null", "depth"):
        u, v = getattr(a, k), getattr(b, k)
        assert np.abs(u - v).max() <= 1e-9 * max(1.0, np.abs(v).max()), k


def test_plants_beside_each_other_keep_each_mesh_once(design, tmp_path):
    """Plants beside each other keep each mesh once.

    Rule: two plants exported with one mesh store hold each mesh file once, named by its
    content, both load in MuJoCo, and a stored file is never overwritten.
    """
    import mujoco

    d = design
    store = tmp_path / "meshes"
    a = export_design(d["robot"], d["patient"], d["rec"].p_s, d["configs"], tmp_path / "a" /
                      "plant", mesh_store=store)
    names = sorted(p.name for p in store.iterdir())
    stamp = {p.name: p.stat().st_mtime_ns for p in store.iterdir()}
    b = export_design(d["robot"], d["patient"], d["rec"].p_s, d["configs"], tmp_path / "b" /
                      "plant", mesh_store=store)
    assert sorted(p.name for p in store.iterdir()) == names  # the second adds none
    assert {p.name: p.stat().st_mtime_ns for p in store.iterdir()} == stamp  # nor rewrites
    assert not (tmp_path / "a" / "plant" / "meshes").exists()
    assert not (tmp_path / "b" / "plant" / "meshes").exists()
    for files in (a, b):
        m = mujoco.MjModel.from_xml_path(str(files.mjcf))
        assert m.nmesh >= len(names) // 2
        assert "../../meshes/" in files.urdf.read_text()
        ControllerModel(files.urdf, d["armature"])
