"""Robot data files: every malformed file raises ConfigError naming file, key, expected, found."""

import re

import pytest
from conftest import ROBOTS

from optdesign.config import data_dir
from optdesign.errors import ConfigError, InputError
from optdesign.robots import load_robot, read_chain_spec

UR5 = (data_dir("robots") / "ur5.toml").read_text()


def write(tmp_path, text):
    p = tmp_path / "robot.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "edit, key, expected, found",
    [
        (lambda s: s.replace('convention = "standard"', 'convention = "sideways"'),
         "convention", "one of ['standard', 'modified', 'urdf']", "'sideways'"),
        (lambda s: s.replace("limits_deg = [-360.0, 360.0]", "limits_deg = [360.0, -360.0]", 1),
         "joints[0].limits_deg", "lower < upper", "[360.0, -360.0]"),
        (lambda s: s.replace("d = 0.0895", 'd = "zero"', 1),
         "joints[0].d", "a number or a design variable", "'zero'"),
        (lambda s: s.replace("effort = 150.0", "effort = true", 1),
         "joints[0].effort", "a finite number", "True"),
        (lambda s: s.replace("kappa_max = 60.0", ""),
         "index.kappa_max", "a value", "missing"),
        (lambda s: s.replace('type = "revolute"', 'type = "helical"', 1),
         "joints[0].type", "one of ['revolute', 'prismatic']", "'helical'"),
        (lambda s: s.replace("[tool]", "[tool]\nwidth = 3", 1),
         "tool.width", "one of the keys", "an unknown key"),
    ],
)
def test_malformed_robot_file_names_file_key_expected_found(tmp_path, edit, key, expected, found):
    """Rule: the error message holds the file path, the key, what was expected and found."""
    path = write(tmp_path, edit(UR5))
    with pytest.raises(ConfigError) as err:
        read_chain_spec(path)
    e = err.value
    assert e.path == str(path) and e.key == key
    assert expected in e.expected and found in str(e.found)
    assert str(path) in str(e) and key in str(e)


def test_bad_toml_syntax_is_a_config_error(tmp_path):
    """Rule: a TOML syntax error is reported as ConfigError, not a parser traceback."""
    with pytest.raises(ConfigError, match=re.escape(str(tmp_path))):
        read_chain_spec(write(tmp_path, "name = \n"))


def test_unknown_robot_name_lists_the_valid_names():
    """Rule: an unknown name lists the files of robots/."""
    with pytest.raises(ConfigError, match="ur5p1"):
        load_robot("ur6")


def test_unknown_design_variable_is_rejected():
    """Rule: a design variable the chain does not have is an InputError listing valid ones."""
    with pytest.raises(InputError, match="beta"):
        load_robot("panda", {"beta": 0.3})


@pytest.mark.parametrize("name", ROBOTS)
def test_every_bundled_robot_loads_with_its_declared_dof(name):
    """Rule: the five bundled chains load; DoF as in paper 001 Table 1 and paper 000 §2.2."""
    nq = {"ur5": 6, "ur5p1": 7, "panda": 7, "panda_axis": 8, "pa10": 6}[name]
    r = load_robot(name)
    assert r.nq == nq and (r.lower < r.upper).all() and (r.effort > 0).all()
