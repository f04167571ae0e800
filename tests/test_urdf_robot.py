"""A robot read from a URDF: kinematics, collision meshes, bad input."""

import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from optdesign.collision.urdf_links import link_meshes, offset_spread, urdf_chain
from optdesign.errors import ConfigError
from optdesign.kinematics.numeric import tip_poses
from optdesign.kinematics.symbolic import symbolic_kinematics
from optdesign.reference_models import urdf_path
from optdesign.robots import load_robot, read_chain_spec

UR10_URDF = "ur_description/urdf/ur10_robot.urdf"
DESIGN = {"x_G": 0.03, "y_G": -0.02, "z_G": 0.15, "beta": 0.7}


def test_the_chain_reproduces_the_urdf_between_base_and_flange():
    """Rule: our chain's flange pose equals Pinocchio's URDF model (base → tool0) to 1e-12.

    Limits and efforts are the URDF's.
    """
    robot = load_robot("ur10", DESIGN)
    model = pin.buildModelFromUrdf(str(urdf_path(UR10_URDF)))
    data = model.createData()
    rng = np.random.default_rng(4)
    for q in robot.random_configurations(50, rng):
        pin.framesForwardKinematics(model, data, q)
        base = data.oMf[model.getFrameId("base")].homogeneous
        tool0 = data.oMf[model.getFrameId("tool0")].homogeneous
        np.testing.assert_allclose(robot.flange_pose(q), np.linalg.inv(base) @ tool0,
                                   atol=1e-12)
    np.testing.assert_allclose(robot.effort, [330, 330, 150, 54, 54, 54])
    np.testing.assert_allclose(robot.upper, [2 * np.pi, 2 * np.pi, np.pi] + [2 * np.pi] * 3,
                               rtol=1e-10)


def test_symbolic_kinematics_of_a_urdf_chain_equal_the_numeric_ones():
    """Rule: the CasADi FK of C (lifted NLP) equals the numeric one for a URDF chain."""
    spec = read_chain_spec("ur10")
    robot = load_robot("ur10", DESIGN)
    kin = symbolic_kinematics(spec)
    p = np.array([DESIGN[n] for n in kin.design_names])
    for q in robot.random_configurations(10, np.random.default_rng(5)):
        np.testing.assert_allclose(np.array(kin.pose(q, p)),
                                   tip_poses(robot.geometry, q[None])[0], atol=1e-12)


def test_the_urdf_collision_meshes_ride_on_constant_offsets():
    """Rule: each of the URDF's collision meshes is carried by one of our frames, fixed."""
    robot = load_robot("ur10", DESIGN)
    meshes = link_meshes(robot)
    assert [m.link for m in meshes] == ["base_link", "shoulder_link", "upper_arm_link",
                                        "forearm_link", "wrist_1_link", "wrist_2_link",
                                        "wrist_3_link"]
    assert all(m.mesh.is_file() for m in meshes)
    dp, dr = offset_spread(robot, urdf_chain(robot),
                           robot.random_configurations(10, np.random.default_rng(6)))
    assert dp < 1e-9 and dr < 1e-9


def _robot_file(tmp_path, urdf_text: str, base="base", flange="tool0"):
    (tmp_path / "arm.urdf").write_text(urdf_text)
    toml = read_chain_spec("ur10").path.read_text()
    toml = toml.replace('file = "example-robot-data:ur_description/urdf/ur10_robot.urdf"',
                        'file = "arm.urdf"')
    toml = toml.replace('base_link = "base"', f'base_link = "{base}"')
    toml = toml.replace('flange_link = "tool0"', f'flange_link = "{flange}"')
    path = tmp_path / "arm.toml"
    path.write_text(toml)
    return path


@pytest.mark.parametrize(("edit", "base", "flange", "key", "found"), [
    (lambda t: t.replace("</robot>", ""), "base", "tool0", "<robot>", "no element found"),
    (lambda t: t.replace('name="elbow_joint" type="revolute"',
                         'name="elbow_joint" type="planar"'),
     "base", "tool0", "joint[elbow_joint].type", "planar"),
    (lambda t: t.replace('<limit effort="150.0" lower="-3.14159265359" upper="3.14159265359" '
                         'velocity="3.15"/>', ""), "base", "tool0", "joint[elbow_joint].limit",
     "no <limit>"),
    (lambda t: t, "tool0", "wrist_1_link", "joint[wrist_3_joint]", "revolute"),
    (lambda t: t, "base", "no_such_link", "link[no_such_link]", "tool0"),
])
def test_a_bad_urdf_names_the_file_and_the_element(tmp_path, edit, base, flange, key, found):
    """Rule: a bad URDF is a ConfigError naming the file and the element.

    Unparsable, another joint type, a missing limit, links that are not a serial chain from
    the base (a moving joint above it), or an unknown link.
    """
    text = urdf_path(UR10_URDF).read_text()
    path = _robot_file(tmp_path, edit(text), base, flange)
    with pytest.raises(ConfigError) as err:
        read_chain_spec(path)
    assert err.value.key == key and "arm.urdf" in str(err.value) and found in str(err.value)


def test_the_cli_exits_2_on_a_bad_urdf(tmp_path):
    """Rule: a bad URDF is the package's error on stderr and exit status 2, no traceback."""
    text = urdf_path(UR10_URDF).read_text().replace("</robot>", "")
    path = _robot_file(tmp_path, text)
    r = subprocess.run([sys.executable, "-m", "optdesign", "robots", str(path)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "arm.urdf" in r.stderr and "Traceback" not in r.stderr
