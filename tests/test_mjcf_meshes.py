"""MJCF export of robots whose meshes MuJoCo cannot read as they are (Collada, ASCII STL)."""

import numpy as np
import pytest
import trimesh
from conftest import FIXTURE_RESULTS

from optdesign.cli import main
from optdesign.collision.meshes import MeshError
from optdesign.errors import InputError
from optdesign.export import export_record, mesh_formats
from optdesign.export.mjcf import scene_mjcf
from optdesign.patient import load_patient
from optdesign.reference_models import example_robot_data_dir
from optdesign.robots import load_robot

KINOVA = "kinova_description/robots/kinova.urdf"

ROBOT_TOML = """name = "jaco"
title = "Kinova Jaco 2, six joints, Collada collision meshes"
convention = "urdf"
[urdf]
file = "jaco.urdf"
base_link = "base"
flange_link = "j2s6s200_end_effector"
[design]
z_G = 0.1
[tool]
x = 0.0
y = 0.0
z = "z_G"
beta = 0.0
[index]
approach_joint = 5
length_scale = 0.5
kappa_max = 60.0
"""


@pytest.fixture
def collada_robot(tmp_path):
    """The Jaco 2 arm of example-robot-data, whose collision meshes are all ``.dae`` files.

    Its continuous joints are written as revolute ones with the file's own ±2π limits, so
    that the chain reads the same in any version of the URDF reader.
    """
    text = (example_robot_data_dir() / KINOVA).read_text()
    (tmp_path / "jaco.urdf").write_text(text.replace('type="continuous"', 'type="revolute"'))
    (tmp_path / "jaco.toml").write_text(ROBOT_TOML)
    return load_robot(tmp_path / "jaco.toml")


def test_collada_meshes_give_an_mjcf_scene_mujoco_loads(collada_robot, tmp_path):
    """Rule: a robot with Collada meshes exports to an MJCF scene MuJoCo loads.

    Each ``.dae`` mesh is handed to MuJoCo as a binary STL copy holding the triangles the
    collision check reads (trimesh), while the URDF keeps the Collada originals.
    """
    import mujoco

    from optdesign.collision.meshes import load_mesh
    from optdesign.collision.urdf_links import link_meshes

    out = tmp_path / "export"
    q = np.zeros(collada_robot.nq)
    xml = scene_mjcf(collada_robot, load_patient("average"), np.array([0.5, 0.0, 0.0]),
                     {"zero": q}, out / "meshes")
    (out / "scene.xml").write_text(xml)
    model = mujoco.MjModel.from_xml_path(str(out / "scene.xml"))
    meshes = link_meshes(collada_robot)
    assert meshes and all(lm.mesh.suffix == ".dae" for lm in meshes)
    assert model.nu == collada_robot.nq
    assert model.nmesh == len({lm.mesh.name for lm in meshes}) + 1  # + the chest
    for lm in meshes:
        copy = out / "meshes" / mesh_formats.mujoco_mesh_name(lm.mesh)
        assert mesh_formats.is_binary_stl(copy)
        assert (out / "meshes" / lm.mesh.name).is_file()  # the URDF's original
        np.testing.assert_allclose(trimesh.load(str(copy)).bounds, load_mesh(lm.mesh).bounds,
                                   atol=1e-6)
    assert ".dae" not in xml


def test_ascii_stl_is_converted_to_binary_stl(tmp_path):
    """Rule: an ASCII STL mesh is recognised as such and handed to MuJoCo as binary STL."""
    import mujoco

    ascii_stl = tmp_path / "box.stl"
    ascii_stl.write_bytes(trimesh.creation.box(extents=(0.1, 0.2, 0.3)).export(
        file_type="stl_ascii").encode())
    assert not mesh_formats.is_binary_stl(ascii_stl)
    folder = tmp_path / "meshes"
    folder.mkdir()
    name = mesh_formats.write_mujoco_mesh(ascii_stl, folder)
    assert name == "box_stl.stl" and mesh_formats.is_binary_stl(folder / name)
    xml = (f'<mujoco><asset><mesh name="m" file="{folder / name}"/></asset><worldbody>'
           '<geom type="mesh" mesh="m"/></worldbody></mujoco>')
    model = mujoco.MjModel.from_xml_string(xml)
    np.testing.assert_allclose(model.mesh_vertnum, [8])


def test_binary_stl_is_copied_as_it_is(tmp_path):
    """Rule: a binary STL mesh keeps its name and bytes (no conversion)."""
    src = tmp_path / "a" / "link.stl"
    src.parent.mkdir()
    trimesh.creation.icosphere().export(str(src))
    (tmp_path / "b").mkdir()
    assert mesh_formats.write_mujoco_mesh(src, tmp_path / "b") == "link.stl"
    assert (tmp_path / "b" / "link.stl").read_bytes() == src.read_bytes()


def test_failed_export_leaves_no_half_written_folder(tmp_path, monkeypatch):
    """Rule: an export that fails on a mesh writes nothing into the output folder.

    The URDF is written before the MJCF scene fails; neither it nor the meshes, nor the
    temporary folder, remain; the command ends with one line and exit status 2.
    """
    def unreadable(path, folder, link=None):
        raise MeshError(path, "cannot be read (no decoder)", link)

    monkeypatch.setattr("optdesign.export.mjcf.write_mujoco_mesh", unreadable)
    out = tmp_path / "out"
    with pytest.raises(InputError, match="cannot be read"):
        export_record(FIXTURE_RESULTS / "ur10_example", "ur10", out, ("urdf", "mjcf"))
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
    code = main(["export", str(FIXTURE_RESULTS / "ur10_example"), "--robot", "ur10",
                 "--out", str(out)])
    assert code == 2 and not out.exists()
