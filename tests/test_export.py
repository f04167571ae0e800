"""URDF export of a stored optimum (``optdesign export``, URDF part)."""

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from conftest import FIXTURE_RESULTS

from optdesign.cli import main
from optdesign.errors import InputError
from optdesign.export import export_record
from optdesign.export.urdf import BRACKET_LINEAR_DENSITY, PROBE_MASS
from optdesign.robots import read_chain_spec

CASES = [("filippeschi2021_paper", "ur5"), ("filippeschi2021_paper", "ur5p1"),
         ("filippeschi2021_paper", "panda"),
         ("filippeschi2021", "ur5p1"), ("ur10_example", "ur10")]


@pytest.mark.parametrize("study,robot", CASES)
def test_exported_urdf_puts_probe_tip_at_every_stored_target(tmp_path, study, robot):
    """Rule: Pinocchio on the exported URDF puts `probe_tip` at every stored target pose.

    To 1e-9, at the stored configurations written to configurations.json, in the joints
    named as in robots/<robot>.toml (the study's own kinematics, not the reference URDF's).
    """
    folder = FIXTURE_RESULTS / study
    urdf, configs = export_record(folder, robot, tmp_path)
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    cfg = json.loads(configs.read_text())
    spec = read_chain_spec(robot)
    assert cfg["joint_names"] == [j.name for j in spec.joints]
    assert [model.names[i] for i in range(1, model.njoints)] == cfg["joint_names"]
    rec = json.loads((folder / f"{robot}.json").read_text())
    fid = model.getFrameId("probe_tip")
    checked = 0
    for p in rec["points"]:
        if p["name"] not in cfg["targets"]:
            assert not all(v is not None and math.isfinite(v) for v in p["q"])
            continue
        pin.framesForwardKinematics(model, data, np.array(cfg["targets"][p["name"]]))
        np.testing.assert_allclose(data.oMf[fid].homogeneous, p["target_pose_base"],
                                   atol=1e-9, err_msg=p["name"])
        checked += 1
    assert checked >= 13


def test_exported_limits_meshes_and_masses(tmp_path):
    """Rule: limits and efforts are the chain file's; meshes load; masses are stated.

    The UR5+1 added joint keeps θ7 ∈ ±3π/4 and 28 Nm (paper 001 §3.5); Pinocchio builds
    the collision geometry from the copied meshes; the probe and the bracket carry the
    stated mass estimates, and the model's mass is the sum of the links' masses.
    """
    urdf, _ = export_record(FIXTURE_RESULTS / "filippeschi2021", "ur5p1",
                            tmp_path)
    root = ET.parse(urdf).getroot()
    spec = read_chain_spec("ur5p1")
    for j in spec.joints:
        lim = root.find(f"joint[@name='{j.name}']/limit")
        assert float(lim.get("lower")) == j.lower and float(lim.get("upper")) == j.upper
        assert float(lim.get("effort")) == pytest.approx(j.effort)
    added = root.find("joint[@name='added_joint']/limit")
    assert float(added.get("upper")) == pytest.approx(3 * math.pi / 4)
    assert float(added.get("effort")) == pytest.approx(28.0)
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(model, str(urdf), pin.COLLISION, [str(tmp_path)])
    assert geom.ngeoms == 7 + 2  # seven UR5 link meshes, bracket and probe cylinders
    link_mass = {link.get("name"): float(link.find("inertial/mass").get("value"))
                 for link in root.iter("link") if link.find("inertial") is not None}
    assert link_mass["G"] == pytest.approx(PROBE_MASS)
    (length,) = [float(c.get("length")) for c in
                 root.findall("link[@name='flange']/visual/geometry/cylinder")]
    assert link_mass["flange"] == pytest.approx(BRACKET_LINEAR_DENSITY * length, rel=1e-5)
    assert sum(i.mass for i in model.inertias) == pytest.approx(sum(link_mass.values()))


def test_export_of_a_missing_record_is_a_clear_error(tmp_path):
    """Rule: no such record → InputError naming the file; the CLI prints it, exit 2."""
    with pytest.raises(InputError, match=r"nosuch\.json"):
        export_record(FIXTURE_RESULTS / "filippeschi2021_paper", "nosuch", tmp_path)
    assert main(["export", str(FIXTURE_RESULTS / "filippeschi2021_paper"), "--robot",
                 "nosuch", "--out", str(tmp_path)]) == 2


@pytest.mark.parametrize("study,robot", [("filippeschi2021", "ur5p1"),
                                         ("filippeschi2021_paper", "panda"),
                                         ("ur10_example", "ur10")])
def test_mjcf_scene_puts_probe_tip_at_every_keyframe_target(tmp_path, study, robot):
    """Rule: MuJoCo's mj_kinematics of the MJCF scene puts `probe_tip` at every target.

    To 1e-9, at each keyframe; one motor per joint limited to ± its torque limit; chest
    and table are geoms of the world.
    """
    import mujoco

    folder = FIXTURE_RESULTS / study
    files = export_record(folder, robot, tmp_path, ("mjcf",))
    model = mujoco.MjModel.from_xml_path(str(files[0]))
    data = mujoco.MjData(model)
    spec = read_chain_spec(robot)
    assert model.nu == len(spec.joints)
    np.testing.assert_allclose(model.actuator_ctrlrange[:, 1], [j.effort for j in spec.joints])
    for name in ("chest", "table"):
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert gid >= 0 and model.geom_bodyid[gid] == 0
    rec = json.loads((folder / f"{robot}.json").read_text())
    poses = {p["name"]: np.array(p["target_pose_base"]) for p in rec["points"]}
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "probe_tip")
    assert model.nkey >= 13
    for k in range(model.nkey):
        mujoco.mj_resetDataKeyframe(model, data, k)
        mujoco.mj_kinematics(model, data)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = data.site_xmat[sid].reshape(3, 3), data.site_xpos[sid]
        key = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_KEY, k)
        np.testing.assert_allclose(T, poses[key], atol=1e-9, err_msg=key)


@pytest.mark.parametrize("study,robot", [("filippeschi2021_paper", "panda"),
                                         ("filippeschi2021", "ur5p1"),
                                         ("ur10_example", "ur10")])
def test_mjcf_dynamics_equal_pinocchio_on_the_exported_urdf(tmp_path, study, robot):
    """Rule: the MJCF plant and a Pinocchio model of the exported URDF are the same robot.

    With contacts off and torques within the limits applied through the motors, MuJoCo's
    joint accelerations equal Pinocchio's ABA to 1e-10 relative at random states (the
    inertial numbers are written to 17 digits; MuJoCo's own writer rounds them to ~6,
    which costs ~1e-6 relative in the mass matrix).
    """
    import mujoco

    folder = FIXTURE_RESULTS / study
    urdf, mjcf, _ = export_record(folder, robot, tmp_path, ("urdf", "mjcf"))
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    plant = mujoco.MjModel.from_xml_path(str(mjcf))
    plant.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    state = mujoco.MjData(plant)
    effort = np.array([j.effort for j in read_chain_spec(robot).joints])
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        v, tau = rng.normal(size=model.nv), rng.uniform(-1, 1, model.nv) * effort
        state.qpos[:], state.qvel[:], state.ctrl[:] = q, v, tau
        mujoco.mj_forward(plant, state)
        assert state.nefc == 0  # no contact or limit constraint acts
        a = pin.aba(model, data, q, v, tau)
        assert np.linalg.norm(state.qacc - a) <= 1e-10 * np.linalg.norm(a)


def test_default_exports_of_a_study_share_one_copy_of_the_meshes(tmp_path):
    """Rule: the default exports of a results folder reference one shared ``meshes/``.

    Exporting the UR5 and the UR5+1 (the same link meshes) into their default folders writes
    each mesh once, in ``RESULTS_DIR/meshes``, and both URDFs and MJCF scenes name it
    ``../meshes``; Pinocchio and MuJoCo load them from there. An export into a folder of its
    own copies the meshes into it, so that the folder stands alone.
    """
    import shutil

    import mujoco

    folder = tmp_path / "results"
    folder.mkdir()
    for f in ("ur5.json", "ur5p1.json"):
        shutil.copy(FIXTURE_RESULTS / "filippeschi2021" / f, folder / f)
    for robot in ("ur5", "ur5p1"):
        urdf, mjcf, _ = export_record(folder, robot, formats=("urdf", "mjcf"))
        assert urdf.parent == folder / f"export_{robot}"
        assert not (urdf.parent / "meshes").exists()
        files = [m.get("filename") for m in ET.parse(urdf).getroot().iter("mesh")]
        assert files and all(f.startswith("../meshes/") for f in files)
        model = pin.buildModelFromUrdf(str(urdf))
        geom = pin.buildGeomFromUrdf(model, str(urdf), pin.COLLISION, [str(urdf.parent)])
        assert geom.ngeoms == len(set(files)) + 2  # link meshes, bracket and probe cylinders
        assert mujoco.MjModel.from_xml_path(str(mjcf)).nmesh >= len(set(files))
    assert sorted(p.name for p in (folder / "meshes").iterdir()) == sorted(
        {f.rsplit("/", 1)[1] for f in files})
    own = tmp_path / "own"
    urdf, _ = export_record(folder, "ur5", own)
    assert all(m.get("filename").startswith("meshes/")
               for m in ET.parse(urdf).getroot().iter("mesh"))
    assert (own / "meshes").is_dir()
