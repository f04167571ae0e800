"""The examination of a design by the torque family: force loop, link contacts, bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import FIXTURE_RESULTS

from optdesign.errors import ConfigError
from optdesign.patient import load_patient
from optdesign.results_format import read_design_record
from optdesign.robots import load_robot
from optdesign.sim.scenario import load_scenario
from optdesign.sim.torque.claims import pairs_during, press_metrics
from optdesign.sim.torque.controller import Controller, ForceLoop, Gains
from optdesign.sim.torque.model import ControllerModel
from optdesign.sim.torque.plant import Plant, export_design
from optdesign.sim.torque.references import self_rotation
from optdesign.sim.torque.simulate import run
from optdesign.sim.torque.skin import Chest

SCENARIO = "examination_ur5"
#: A buildable UR5 design and its target configurations (a fixture: the presses below are
#: rules of the simulator at one pose, which must not move with the committed results).
UR5_DESIGN = Path(__file__).parent / "fixtures" / "ur5_buildable_design.json"


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    """A buildable UR5 design with the examination scenario's settings, exported once."""
    sc = load_scenario(SCENARIO)
    rec = read_design_record(UR5_DESIGN)
    robot = load_robot(rec.robot, rec.design)
    patient = load_patient(rec.patient)
    configs = {n: q for n, q in zip(rec.names, rec.q, strict=True) if np.isfinite(q).all()}
    files = export_design(robot, patient, rec.p_s, configs, tmp_path_factory.mktemp("ur5"))
    return {"sc": sc, "rec": rec, "patient": patient, "configs": configs, "files": files,
            "model": ControllerModel(files.urdf)}


def _controller(sc, model):
    return Controller("redundant", Gains(sc.K_p, sc.K_d, sc.K_p_null, sc.K_d_null),
                      model.lower, model.upper, force=ForceLoop(**sc.force))


def _flat_press(ur5, skin=None):
    """A 2.5 s press of the UR5's probe at E4's pose on a flat skin; returns the push [N]."""
    sc, model = ur5["sc"], ur5["model"]
    q0 = ur5["configs"]["E4"]
    p0, R0 = model.pose(q0)
    flat = Chest(50.0, 50.0, (-1.0, 1.0), p0.copy())
    plant = Plant(ur5["files"].mjcf, model.joint_names, flat, skin or sc.skin)
    ref = self_rotation(p0, R0, 0.0, 2.5, 0.5, 3.0, q0, 12.0, 2.5, 1e-3)
    tr = run(plant, model, _controller(sc, model), ref, q0)
    return -tr.f_contact[:, 2], tr


def test_press_on_a_flat_skin_settles_within_the_sonographers_goal(ur5):
    """Press on a flat skin settles within the sonographer's goal.

    Rule: with the shipped examination gains (explicit force law) and skin, a 2.5 s press of
    the UR5's probe at E4's pose on a flat skin (an elliptic chest of 50 m semi-axes under
    C) reaches 12 ± 1 N within 1 s of the touch, stays in the band, RMS error ≤ 0.5 N, the
    push never exceeds 13 N, and it does not oscillate: over the last second the push
    changes by less than 0.01 N from one 1 ms step to the next on average.
    """
    sc = ur5["sc"]
    push, tr = _flat_press(ur5)
    r = sc.reference
    m = press_metrics(push, 1e-3, 12.0, sc.force["touch_force"], r["band"], r["settle_time"])
    assert m["touch_s"] is not None
    assert m["settling_time_s"] is not None and m["settling_time_s"] <= 1.0, m
    assert m["rms_error_N"] <= 0.5 and m["overshoot_N"] <= 1.0, m
    assert np.abs(np.diff(push[-1000:])).mean() < 0.01
    assert (tr.force_phase[-100:] == 2).all()  # it ended in force control


def _chest_press(ur5, window, force):
    """A 3 s press at ``window``'s target configuration on the patient's chest; the push [N]."""
    sc, model = ur5["sc"], ur5["model"]
    q0 = ur5["configs"][window]
    p0, R0 = model.pose(q0)
    plant = Plant(ur5["files"].mjcf, model.joint_names, Chest.of(ur5["patient"], ur5["rec"].p_s),
                  sc.skin)
    ctrl = Controller("redundant", Gains(sc.K_p, sc.K_d, sc.K_p_null, sc.K_d_null, sc.damping,
                                         sc.singular),
                      model.lower, model.upper, force=ForceLoop(**force))
    ref = self_rotation(p0, R0, 0.0, 3.0, 0.5, 3.0, q0, 12.0, 3.0, 1e-3)
    return -run(plant, model, ctrl, ref, q0).f_contact[:, 2]


def test_the_ramps_speed_feedforward_lets_a_tilted_probe_travel_to_its_push(ur5):
    """The ramp's speed feed-forward lets a tilted probe travel to its push.

    Rule: at E3 (probe tilted ~50° from the skin's normal, so the 12 N ask for centimetres
    of travel along z_p) the shipped examination gains settle within the sonographer's 1 s
    of the touch; the same gains without the feed-forward (``feedforward_stiffness = 0``)
    leave the push below the band for longer.
    """
    sc, r = ur5["sc"], ur5["sc"].reference
    assert sc.force["feedforward_stiffness"] > 0
    out = {}
    for k_ff in (sc.force["feedforward_stiffness"], 0.0):
        push = _chest_press(ur5, "E3", {**sc.force, "feedforward_stiffness": k_ff})
        out[k_ff] = press_metrics(push, 1e-3, 12.0, sc.force["touch_force"], r["band"],
                                  r["settle_time"])
    with_ff, without = out[sc.force["feedforward_stiffness"]], out[0.0]
    assert with_ff["settling_time_s"] is not None and with_ff["settling_time_s"] <= 1.0, with_ff
    assert without["settling_time_s"] is None or (without["settling_time_s"]
                                                  > with_ff["settling_time_s"] + 0.1), without


def test_a_skin_friction_too_steep_for_the_step_makes_the_push_chatter(ur5):
    """A skin friction too steep for the step makes the push chatter.

    Rule: the same press with the skin's friction regularised over 1 mm/s (a slope
    μ f_n / v_ε the explicit 1 kHz step does not integrate) chatters: the push changes by
    more than 0.1 N from one step to the next on average over the last second, and the
    sonographer's criterion (RMS error ≤ 0.5 N after settling) fails.
    """
    import dataclasses

    sc = ur5["sc"]
    push, _ = _flat_press(ur5, dataclasses.replace(sc.skin, slip_velocity=0.001))
    r = sc.reference
    m = press_metrics(push, 1e-3, 12.0, sc.force["touch_force"], r["band"], r["settle_time"])
    assert np.abs(np.diff(push[-1000:])).mean() > 0.1
    assert m["rms_error_N"] is None or m["rms_error_N"] > 0.5, m


def test_a_link_posed_inside_the_chest_is_reported_and_the_targets_have_none(ur5):
    """A link posed inside the chest is reported, and the targets have none.

    Rule: with link contacts on, MuJoCo's contacts between the links and the chest are
    recorded (body and geom named, depth > 0); at the 21 stored target configurations of
    the buildable design there is none (the probe–chest contact is the skin model's and
    the self-contacts of the hulls are excluded).
    """
    import mujoco

    sc, model = ur5["sc"], ur5["model"]
    plant = Plant(ur5["files"].mjcf, model.joint_names, None, sc.skin, link_contacts=True)
    m, d = plant.model, plant.data
    for name, q in ur5["configs"].items():
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        assert d.ncon == 0, (name, d.ncon)
    chest = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "chest")

    def in_chest(q):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        return any(chest in (c.geom1, c.geom2) for c in d.contact[:d.ncon])

    q = None
    for joint, sign in ((1, 1), (1, -1), (2, 1), (2, -1)):  # shoulder or elbow towards it
        trial = ur5["configs"]["E4"].copy()
        for _ in range(150):
            trial[joint] += sign * 0.01
            if in_chest(trial):
                q = trial
                break
        if q is not None:
            break
    assert q is not None, "no pose with a link in the chest found"
    plant.reset(q)
    plant.step(np.zeros(model.nq))
    assert plant.contacts
    pair, e = next(iter(plant.contacts.items()))
    assert "world/chest" in pair and "G/" not in pair and "probe_tip/" not in pair
    assert e["steps"] == 1 and e["deepest_m"] > 0
    t0 = plant.time
    for _ in range(3):  # held there: one run of steps in contact, then a new one
        plant.step(np.zeros(model.nq))
    spans = plant.contacts[pair]["spans_s"]
    assert len(spans) == 1 and spans[0][1] > spans[0][0], spans
    assert pairs_during(plant.contacts, t0 + 10.0, t0 + 20.0) == {}
    assert pair in pairs_during(plant.contacts, 0.0, t0 + 1.0)


def test_contacts_are_attributed_to_the_presses_they_overlap():
    """Contacts are attributed to the presses they overlap.

    Rule: a pair's seconds in a press are the overlap of its spans with the press; a pair
    whose spans miss the press is not listed.
    """
    contacts = {"a – chest": {"spans_s": [[1.0, 2.0], [5.0, 5.5]]},
                "b – chest": {"spans_s": [[8.0, 9.0]]}}
    assert pairs_during(contacts, 1.5, 5.2) == {"a – chest": 0.7}
    assert pairs_during(contacts, 2.5, 4.0) == {}
    assert pairs_during(contacts, 0.0, 10.0) == {"a – chest": 1.5, "b – chest": 1.0}


def _scenario_copy(tmp_path, **replace):
    src = load_scenario(SCENARIO).path.read_text()
    for a, b in replace.items():
        assert a in src, a
        src = src.replace(a, b)
    p = tmp_path / "exam.toml"
    p.write_text(src)
    return p


def test_a_record_without_a_buildable_verdict_is_refused_before_anything_is_written(tmp_path):
    """A record without a buildable verdict is refused before anything is written.

    Rule (bad input): an examination of a record with no ``collisions.json`` verdict beside
    it exits with status 2 and a one-line error naming the key ``record``; no file is
    written into the output folder.
    """
    from optdesign.cli import main

    lone = tmp_path / "study" / "ur5.json"
    lone.parent.mkdir()
    shutil.copy(FIXTURE_RESULTS / "filippeschi2021" / "ur5.json", lone)
    p = _scenario_copy(tmp_path, **{'record = "results/filippeschi2021/ur5.json"':
                                    f'record = "{lone}"'})
    out = tmp_path / "out"
    assert main(["simulate", str(p), "--out", str(out), "--no-progress"]) == 2
    assert not out.exists() or not any(out.rglob("*"))


def test_a_window_the_study_lacks_names_the_key(tmp_path):
    """A window the study lacks names the key.

    Rule (bad input): ``examination.windows`` naming a target the record has not raises
    ConfigError naming the file and the key, before the plant is exported.
    """
    from optdesign.sim.torque.runner import Setup

    p = _scenario_copy(tmp_path, **{'windows = ["E1", "E2"': 'windows = ["E1", "E9"'})
    with pytest.raises(ConfigError) as exc:
        Setup(load_scenario(p), tmp_path / "out")
    assert "examination.windows" in str(exc.value) and "E9" in str(exc.value)
    assert not (tmp_path / "out" / "plant").exists()


def test_unstable_force_gains_stop_with_the_time_and_state_and_exit_2(tmp_path, capsys):
    """Unstable force gains stop with the time and state, and exit 2.

    Rule (bad input): an examination whose force loop is unstable (a proportional force
    gain of 5000 on the 1 kN/m skin at 1 kHz) stops with SimulationDiverged naming the time
    and the state; the CLI exits with status 2 and writes no trajectory and no plant.
    """
    from optdesign.cli import main

    windows = ('windows = ["E1", "E2", "E3", "E4", "E5", "P1", "P2", "P3", "P4", "P5", "P6", '
               '"P7", "P8",\n           "P9", "P10", "P11", "P12", "P13", "P14", "P15", "P16"]')
    p = _scenario_copy(tmp_path, **{"\nk_p = 3.0 ": "\nk_p = 5000.0 ",
                                    windows: 'windows = ["E4", "E2"]'})
    out = tmp_path / "out"
    assert main(["simulate", str(p), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "diverged at t =" in err and "q = " in err and "Traceback" not in err
    assert not (out / "trajectory.npz").exists() and not (out / "plant").exists()


def test_examination_scenarios_load_with_their_robots_gains():
    """Examination scenarios load with their robots' gains.

    Rule (data as data): the four examination scenarios validate; each has one null-space
    gain per joint of its robot (6 for the UR5, 7 for the UR5+1 and the Panda on its fixed
    base, 8 for the Panda on its axis) and the explicit force law.
    """
    for name, n in (("examination", 8), ("examination_panda", 7), ("examination_ur5", 6),
                    ("examination_ur5p1", 7)):
        sc = load_scenario(name)
        assert len(sc.K_p_null) == n, name
        assert sc.force["law"] == "explicit" and sc.link_contacts


def test_the_record_s_own_robot_file_is_the_chain_simulated(tmp_path):
    """The record's own robot file is the chain simulated.

    Rule: a record whose robot file is not the shipped one of its name (a project's robot,
    a results folder's copy) is simulated with that file's chain, not the shipped file's:
    here a copy holding the probe 60 mm from G instead of 40 mm.
    """
    import json

    from optdesign.config import REPO_ROOT
    from optdesign.sim.torque.runner import Setup

    folder = tmp_path / "study"
    (folder / "robots").mkdir(parents=True)
    text = (REPO_ROOT / "robots" / "ur5.toml").read_text()
    assert "contact_offset = 0.04" in text
    (folder / "robots" / "ur5.toml").write_text(
        text.replace("contact_offset = 0.04", "contact_offset = 0.06"))
    rec = json.loads((FIXTURE_RESULTS / "filippeschi2021" / "ur5.json").read_text())
    rec["robot_file"] = "robots/ur5.toml"
    (folder / "ur5.json").write_text(json.dumps(rec))
    p = _scenario_copy(tmp_path, **{'record = "results/filippeschi2021/ur5.json"':
                                    f'record = "{folder / "ur5.json"}"',
                                    "require_buildable = true": "require_buildable = false"})
    setup = Setup(load_scenario(p), tmp_path / "out")
    assert setup.robot.spec.tool.contact_offset == 0.06
    assert setup.arm is setup.robot


def test_a_panda_record_runs_on_its_fixed_base_or_on_the_axis_as_the_scenario_names(tmp_path):
    """A Panda record runs on its fixed base or on the axis, as the scenario names.

    Rule: a Panda record is mounted on the linear axis only with ``robot = "panda_axis"``;
    with ``robot = "panda"`` it is its own seven-joint chain (no axis column); on the axis
    the chain holds the probe as the record's robot file does; any other chain name is
    refused naming the key ``robot``.
    """
    from optdesign.config import REPO_ROOT
    from optdesign.sim.torque.runner import Setup

    src = (REPO_ROOT / "studies" / "sim" / "examination.toml").read_text()
    record = FIXTURE_RESULTS / "filippeschi2021" / "panda.json"
    shipped = 'record = "results/filippeschi2021/relaxed/panda.json"'
    assert shipped in src
    # the fixture's Panda record (a design failing P9) examined without the buildable verdict
    src = (src.replace(shipped, f'record = "{record}"')
           .replace("require_buildable = true", "require_buildable = false"))
    fixed = (src.replace('robot = "panda_axis"', 'robot = "panda"')
             .replace("K_p_null = [100.0, 7.0,", "K_p_null = [7.0,")
             .replace("K_d_null_factor = [26.0, 0.9,", "K_d_null_factor = [0.9,"))
    cases = {"axis": (src, True, 8), "fixed": (fixed, False, 7)}
    for name, (text, on_axis, nq) in cases.items():
        p = tmp_path / f"{name}.toml"
        p.write_text(text)
        setup = Setup(load_scenario(p), tmp_path / name / "out")
        assert setup.on_axis is on_axis and setup.robot.nq == nq, name
        assert all(len(q) == nq for q in setup.configurations.values()), name
    # the record's end-effector rides the axis: a Panda record holding the probe 60 mm from
    # G is simulated on the axis chain with that tool, not the axis file's 40 mm
    import json

    from optdesign.config import REPO_ROOT as root

    own = tmp_path / "own"
    (own / "robots").mkdir(parents=True)
    text = (root / "robots" / "panda.toml").read_text()
    (own / "robots" / "panda.toml").write_text(
        text.replace("contact_offset = 0.04", "contact_offset = 0.06"))
    rec = json.loads(record.read_text())
    rec["robot_file"] = "robots/panda.toml"
    (own / "panda.json").write_text(json.dumps(rec))
    p = tmp_path / "own.toml"
    p.write_text(src.replace(f'record = "{record}"', f'record = "{own / "panda.json"}"'))
    setup = Setup(load_scenario(p), tmp_path / "own" / "out")
    assert setup.on_axis and setup.robot.spec.tool.contact_offset == 0.06
    assert setup.robot.spec.tool == setup.arm.spec.tool
    p = tmp_path / "other.toml"
    p.write_text(src.replace('robot = "panda_axis"', 'robot = "ur5"'))
    with pytest.raises(ConfigError) as exc:
        Setup(load_scenario(p), tmp_path / "other" / "out")
    assert "'robot'" in str(exc.value)
