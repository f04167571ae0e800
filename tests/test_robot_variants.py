"""A study's ``[robot.<name>]`` table: a robot file with some entries changed."""

import pytest

from optdesign.config import REPO_ROOT
from optdesign.errors import ConfigError
from optdesign.robots import read_chain_spec
from optdesign.study.config import load_study

STUDY = '''base = "filippeschi2021_paper"
name = "holder"
robots = ["ur5", "ur5p1"]
'''


def _study(tmp_path, extra: str, name: str = "holder.toml"):
    p = tmp_path / name
    p.write_text(STUDY + extra)
    return p


def test_a_study_changes_an_entry_of_a_robot_file_and_only_that(tmp_path):
    """A study changes an entry of a robot file, and only that.

    Rule: with ``[robot.ur5.tool] contact_offset = 0.08`` the study's UR5 holds the probe
    80 mm from G and is otherwise the shipped chain; the other robot is the shipped file;
    the changed file is not shipped data (it travels with the results), and loading the
    study again reads the same file without writing it again.
    """
    study = load_study(_study(tmp_path, "[robot.ur5.tool]\ncontact_offset = 0.08\n"))
    shipped = read_chain_spec("ur5")
    ours = read_chain_spec(study.robot_file("ur5"))
    assert ours.tool.contact_offset == 0.08 and shipped.tool.contact_offset == 0.04
    assert ours.joints == shipped.joints and ours.name == "ur5"
    assert set(study.local_robots()) == {"ur5"}
    assert read_chain_spec(study.robot_file("ur5p1")).path == (REPO_ROOT / "robots" /
                                                              "ur5p1.toml")
    f = study.robot_file("ur5")
    stamp = f.stat().st_mtime_ns
    assert load_study(_study(tmp_path, "[robot.ur5.tool]\ncontact_offset = 0.08\n",
                             "again.toml")).robot_file("ur5") == f
    assert f.stat().st_mtime_ns == stamp


@pytest.mark.parametrize("extra, key", [
    ("[robot.panda.tool]\ncontact_offset = 0.08\n", "robot.panda"),
    ("[robot.ur5.tool]\ncontact_ofset = 0.08\n", "robot.ur5.tool.contact_ofset"),
    ("[robot.ur5.tool]\ncontact_offset = -0.01\n", "robot.ur5.tool.contact_offset"),
])
def test_a_robot_entry_the_file_lacks_or_refuses_names_the_key(tmp_path, extra, key):
    """A robot entry the file lacks or refuses names the key.

    Rule (bad input): a robot the study does not run, an entry the robot file does not
    have, and a value the robot loader refuses each raise ConfigError naming the study
    file and ``robot.<name>.<key>``.
    """
    with pytest.raises(ConfigError) as exc:
        load_study(_study(tmp_path, extra))
    assert key in str(exc.value) and "holder.toml" in str(exc.value)


def test_a_base_study_s_robot_table_for_a_robot_not_run_is_left_out(tmp_path):
    """A base study's robot table for a robot not run is left out.

    Rule: a study inheriting one whose ``[robot.ur5]`` table changes the UR5, but running
    only the PA10, loads with the PA10's shipped file and keeps no table for the UR5 (its
    results' study.toml names no robot it does not run); its own table for a robot it
    does not run is still an error.
    """
    _study(tmp_path, "[robot.ur5.tool]\ncontact_offset = 0.08\n", "holder.toml")
    p = tmp_path / "pa.toml"
    p.write_text('base = "holder"\nname = "pa"\nrobots = ["pa10"]\n')
    study = load_study(p)
    assert study.robot_files["pa10"] == REPO_ROOT / "robots" / "pa10.toml"
    assert "robot" not in study.raw
    p.write_text('base = "holder"\nname = "pa"\nrobots = ["pa10"]\n'
                 '[robot.ur5.tool]\ncontact_offset = 0.06\n')
    with pytest.raises(ConfigError) as exc:
        load_study(p)
    assert "robot.ur5" in str(exc.value)
