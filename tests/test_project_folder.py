"""Your own robot in your own project folder: init, name resolution, moved results, bad input."""

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from optdesign.errors import ConfigError
from optdesign.reference_models import example_robot_data_dir, urdf_path

ROOT = Path(__file__).resolve().parents[1]
UR10_URDF = "ur_description/urdf/ur10_robot.urdf"
#: Bounds around the UR10 example's optimum (results/ur10_example): a few cheap starts find
#: feasible designs there, so that the lifted NLP and the hopping have optima to work on.
NEAR_UR10_OPTIMUM = """
[bounds]
x_s = [0.35, 0.37]
y_s = [0.18, 0.21]
z_s = [0.08, 0.10]
x_G = [0.13, 0.15]
y_G = [0.08, 0.10]
z_G = [0.05, 0.07]
beta_deg = [100.0, 105.0]
"""
QUICK = ["--no-figures", "--no-progress", "--workers", "1"]


def cli(*args, cwd):
    """``optdesign ARGS`` run from ``cwd`` with this worktree's package."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "optdesign", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, env=env)


def package_files() -> set[Path]:
    """Every file of the package and of the shipped data and results (no byte-code)."""
    out = set()
    for top in ("optdesign", "robots", "patient", "studies", "results"):
        out |= {p for p in (ROOT / top).rglob("*")
                if p.is_file() and "__pycache__" not in p.parts}
    return out


def _ur10_robot(folder: Path, name: str, urdf: str = "example-robot-data:" + UR10_URDF,
                extra: str = "") -> Path:
    """A copy of the shipped UR10 robot file named ``name``, reading ``urdf``."""
    text = (ROOT / "robots" / "ur10.toml").read_text()
    text = text.replace('name = "ur10"', f'name = "{name}"')
    text = text.replace(f'file = "example-robot-data:{UR10_URDF}"', f'file = "{urdf}"')
    text = text.replace('flange_link = "tool0"', f'flange_link = "tool0"\n{extra}')
    path = folder / "robots" / f"{name}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _continuous_urdf(folder: Path, edit=lambda t: t) -> Path:
    """The UR10 URDF with its full-turn joints continuous and its collision meshes local.

    Shoulder pan and the three wrist joints become ``continuous`` (their ``lower``/``upper``
    dropped); the collision meshes are copied to ``urdf/meshes/`` and named relative to the
    URDF; an SRDF beside it disables the adjacent link pairs.
    """
    text = urdf_path(UR10_URDF).read_text()
    for j in ("shoulder_pan_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"):
        text = re.sub(rf'(<joint name="{j}") type="revolute"(.*?)lower="\S+" upper="\S+" ',
                      r'\1 type="continuous"\2', text, count=1, flags=re.S)
    meshes = folder / "robots" / "urdf" / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    src = example_robot_data_dir() / "ur_description" / "meshes" / "ur10" / "collision"
    for f in src.glob("*.stl"):
        shutil.copy(f, meshes / f.name)
    text = text.replace("package://example-robot-data/robots/ur_description/meshes/ur10/"
                        "collision/", "meshes/")
    path = folder / "robots" / "urdf" / "carm.urdf"
    path.write_text(edit(text))
    links = ["base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link",
             "wrist_2_link", "wrist_3_link"]
    pairs = "\n".join(f'  <disable_collisions link1="{a}" link2="{b}" reason="Adjacent"/>'
                      for a, b in zip(links, links[1:]))
    (path.parent / "carm.srdf").write_text(f'<robot name="carm">\n{pairs}\n</robot>\n')
    return path


def _view(folder: Path, robot: str) -> None:
    """Open the viewer of a results folder's robot and put it at a stored target."""
    viser = pytest.importorskip("viser")
    from optdesign.viewer import DesignViewer
    from optdesign.viewer.screenshot import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        rec = json.loads((folder / f"{robot}.json").read_text())
        viewer = DesignViewer(folder, robot, server)
        name = next(p["name"] for p in rec["points"] if all(v is not None for v in p["q"]))
        viewer.select(name)
        assert name in viewer.readout.content
    finally:
        server.stop()


def _study(folder: Path, name: str, robots: str, base: str = "filippeschi2021_paper",
           methods: str = '["nested"]', extra: str = "") -> Path:
    """A study with a base, one cheap start, near the UR10 example's optimum."""
    path = folder / "studies" / f"{name}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f'base = "{base}"\nname = "{name}"\nrobots = {robots}\n'
                    f'methods = {methods}\n[multistart]\nstarts = 1\n'
                    f'max_local_evaluations = 10\n[ik]\nseeds = 2\n{extra}\n'
                    + NEAR_UR10_OPTIMUM)
    return path


def test_init_then_a_run_from_the_folder_writes_there_and_nothing_in_the_package(tmp_path):
    """Rule: a study of ``init``'s project, run from its folder, writes only there.

    ``init`` writes a starter project; its study finds its robot by name and writes
    ``results/<study>`` in the project folder, nothing inside the package. The run is the
    starter study cut down (a study with it as base: nested only, one start of two
    evaluations) without the collision step.
    """
    proj = tmp_path / "proj"
    r = cli("init", proj, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    study = (proj / "studies" / "my_study.toml").read_text()
    assert 'base = "filippeschi2021"' in study and 'robots = ["xarm7"]' in study
    assert "example-robot-data:" in (proj / "robots" / "xarm7.toml").read_text()
    assert (proj / "README.md").is_file()
    again = cli("init", proj, cwd=tmp_path)
    assert again.returncode == 2 and "exists already" in again.stderr  # overwrites nothing
    (proj / "studies" / "quick.toml").write_text(
        'base = "my_study"\nname = "quick"\nmethods = ["nested"]\n[multistart]\nstarts = 1\n'
        "max_local_evaluations = 2\nmax_local_iterations = 1\n[ik]\nseeds = 1\n")
    before = package_files()
    r = cli("run", "quick", *QUICK, "--no-collisions", cwd=proj)
    assert r.returncode == 0, r.stderr
    out = proj / "results" / "quick"
    rec = json.loads((out / "xarm7.json").read_text())
    assert rec["robot"] == "xarm7" and rec["robot_file"] == "robots/xarm7.toml"
    assert (out / "robots" / "xarm7.toml").is_file()
    prov = json.loads((out / "provenance.json").read_text())["robot_files"]["xarm7"]
    assert prov["urdf"]["source"] == "example-robot-data"
    assert prov["srdf"]["value"].startswith("example-robot-data:")
    # the shipped patient stays a reference: not copied, not named in the record
    assert not (out / "patient").exists() and "patient_file" not in rec
    assert "patient_file" not in json.loads((out / "provenance.json").read_text())
    assert package_files() == before


def test_a_robot_given_by_path_runs_nested_lifted_and_hopping(tmp_path):
    """Rule: a robot given by path runs in the nested, lifted and hopping stages.

    Named by its file's path (relative to the study file), it is known by its name in every
    stage: the nested MultiStart, the lifted NLP and the basin hopping each
    load it in their workers, and the record is ``<name>.json`` with the robot file copied.
    """
    _ur10_robot(tmp_path, "arm")
    hopping = ("[lifted]\nstarts = 1\nrounds = 1\nfrom_starts = 1\nmax_iter = 60\n"
               "[hopping]\nelite = 1\nper_elite = 1\ncoordinate_moves = 0\ngenerations = 1\n"
               "patience = 1\nchains = 1\n[descent]\nelites = 1\ncma_evaluations = 20\n"
               "kick_passes = 0\nsettle_solves = 0\nswap_solves = 1\n")
    _study(tmp_path, "nlh", '["../robots/arm.toml"]',
           methods='["nested", "lifted", "hopping"]', extra=hopping)
    r = cli("run", "nlh", *QUICK, "--no-collisions", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rec = json.loads((tmp_path / "results" / "nlh" / "arm.json").read_text())
    assert rec["robot"] == "arm" and rec["lifted"]["starts"]
    assert rec["hopping"]["solves"], "the hopping solved no perturbed design"
    study = tomllib.loads((tmp_path / "results" / "nlh" / "study.toml").read_text())
    assert study["robots"] == ["arm"]  # by name: the copy in robots/ beside it


def test_a_robot_given_by_path_runs_the_exact_judge(tmp_path):
    """Rule: the exact judge and ``evaluate`` run on a robot given by path.

    The path is relative to the current folder; the robot a copy of the shipped Panda under
    another name, judged over two designs.
    """
    text = (ROOT / "robots" / "panda.toml").read_text().replace('name = "panda"',
                                                                 'name = "mypanda"')
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "mypanda.toml").write_text(text)
    path = tmp_path / "studies" / "ex.toml"
    path.parent.mkdir()
    path.write_text('base = "filippeschi2021"\nname = "ex"\nrobots = ["robots/mypanda.toml"]\n'
                    'methods = ["nested", "exact"]\n[multistart]\nstarts = 1\n'
                    "max_local_evaluations = 10\n[ik]\nseeds = 2\n[exact]\nevaluations = 2\n"
                    "population = 2\nrestarts = 0\ngrid_points = 7\nchecks = 1\n")
    r = cli("run", "ex", *QUICK, "--no-collisions", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rec = json.loads((tmp_path / "results" / "ex" / "mypanda.json").read_text())
    assert rec["exact"]["evaluations"] >= 2
    r = cli("evaluate", "ex", "--robot", "robots/mypanda.toml", "--design", "x_s=0.5",
            "y_s=0.3", "z_s=0.0", "x_G=0", "y_G=0", "z_G=0.1", cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.startswith("mypanda: M = "), r.stdout + r.stderr


def test_a_moved_results_folder_of_a_continuous_urdf_robot_still_checks(tmp_path):
    """Rule: a moved results folder of a URDF robot still checks, exports and collides.

    A URDF with continuous joints, named relative to its robot file, with local meshes and
    an SRDF: its results folder keeps copies of all of them, so that moved
    elsewhere ``check``, ``export`` (URDF and MJCF), ``collide`` and ``view`` still work on
    it, and
    the self-collision check leaves out exactly the SRDF's pairs.
    """
    proj = tmp_path / "proj"
    _continuous_urdf(proj)
    _ur10_robot(proj, "carm", urdf="urdf/carm.urdf", extra='srdf = "urdf/carm.srdf"')
    spec = cli("robots", "robots/carm.toml", cwd=proj)
    assert spec.returncode == 0, spec.stderr
    assert "| shoulder_pan_joint | revolute | [-360, 360] deg | 330 Nm |" in spec.stdout
    _study(proj, "cont", '["carm"]')
    r = cli("run", "cont", *QUICK, "--no-collisions", cwd=proj)
    assert r.returncode == 0, r.stderr
    moved = tmp_path / "elsewhere" / "cont"
    moved.parent.mkdir()
    shutil.move(proj / "results" / "cont", moved)
    shutil.rmtree(proj)  # the project is gone: only the moved folder remains
    for f in ("carm.toml", "urdf/carm.urdf", "urdf/carm.srdf", "urdf/meshes/wrist3.stl"):
        assert (moved / "robots" / f).is_file(), f
    r = cli("check", moved, cwd=tmp_path)
    assert r.returncode == 0 and "carm: ok" in r.stdout, r.stdout + r.stderr
    r = cli("export", moved, "--robot", "carm", "--format", "urdf", "mjcf", "--out",
            tmp_path / "exp", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "exp" / "carm.urdf").is_file()
    assert (tmp_path / "exp" / "carm_scene.xml").is_file()
    r = cli("collide", moved, "--no-plan", "--no-plot", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    _view(moved, "carm")
    col = json.loads((moved / "collisions.json").read_text())
    rob = next(x for x in col["robots"] if x["robot"] == "carm")
    excluded = {(p["a"], p["b"]): p["reason"] for p in rob["excluded_pairs"]}
    link_pairs = {k: v for k, v in excluded.items() if "bracket" not in k and "probe" not in k}
    assert len(link_pairs) == 6 and all(v.startswith("SRDF") for v in link_pairs.values())


def test_a_moved_results_folder_keeps_the_projects_own_patient(tmp_path):
    """Rule: a project's own patient file travels with its results, so a moved folder checks.

    A patient file of the project's ``patient/`` (the shipped average patient with a chest
    0.01 m wider) is copied byte for byte into ``<out>/patient/``; the record names the copy
    in ``patient_file``, ``provenance.json`` its source and SHA-256, and ``study.toml`` its
    path relative to the folder. Moved elsewhere, the project gone, the folder's study
    loads the copy's patient and ``check`` recomputes the stored optimum on it; a missing or
    malformed copy is one line naming the file and the key.
    """
    import hashlib

    from optdesign.patient import load_patient
    from optdesign.results_format import read_design_record
    from optdesign.study.config import load_study

    proj = tmp_path / "proj"
    text = (ROOT / "patient" / "average.toml").read_text()
    wide = text.replace('name = "average"', 'name = "wide"').replace(
        "semi_axis_lateral = 0.26 ", "semi_axis_lateral = 0.27 ")
    assert wide.count("0.27 ") == 1
    source = proj / "patient" / "wide.toml"
    source.parent.mkdir(parents=True)
    source.write_text(wide)
    study = _study(proj, "own", '["ur10"]')
    study.write_text('patient = "wide"\n' + study.read_text())
    r = cli("run", "own", *QUICK, "--no-collisions", cwd=proj)
    assert r.returncode == 0, r.stderr
    out = proj / "results" / "own"
    assert (out / "patient" / "wide.toml").read_bytes() == source.read_bytes()
    rec = json.loads((out / "ur10.json").read_text())
    assert rec["patient_file"] == "patient/wide.toml"
    assert rec["patient"]["semi_axis_lateral"] == 0.27  # the run read the project's patient
    prov = json.loads((out / "provenance.json").read_text())["patient_file"]
    assert prov == {"file": "patient/wide.toml", "source": str(source.resolve()),
                    "sha256": hashlib.sha256(source.read_bytes()).hexdigest()}
    assert tomllib.loads((out / "study.toml").read_text())["patient"] == "patient/wide.toml"
    moved = tmp_path / "elsewhere" / "own"
    moved.parent.mkdir()
    shutil.move(out, moved)
    shutil.rmtree(proj)  # the project and its patient file are gone
    again = load_study(moved / "study.toml")
    assert Path(again.patient) == moved / "patient" / "wide.toml"
    assert load_patient(again.patient).semi_axis_lateral == 0.27
    # the reader of collide, export and view takes the copy too
    assert Path(read_design_record(moved / "ur10.json").patient) == moved / "patient" / "wide.toml"
    r = cli("check", moved, cwd=tmp_path)
    assert r.returncode == 0 and "ur10: ok" in r.stdout, r.stdout + r.stderr
    copy = moved / "patient" / "wide.toml"
    copy.write_text(wide.replace("semi_axis_lateral = 0.27 ", "semi_axis_lateral = -0.27 "))
    r = cli("check", moved, cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert str(copy) in r.stderr and "key 'chest.semi_axis_lateral'" in r.stderr, r.stderr
    copy.unlink()
    r = cli("check", moved, cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "ur10.json" in r.stderr and "key 'patient_file'" in r.stderr, r.stderr
    with pytest.raises(ConfigError) as exc:
        load_study(moved / "study.toml")
    assert exc.value.path == str(moved / "study.toml") and exc.value.key == "patient"


@pytest.mark.parametrize(("edit", "flange", "element"), [
    (lambda t: t, "no_such_link", "link[no_such_link]"),
    (lambda t: t.replace('<limit effort="54.0" velocity="3.2"/>', "", 1), "tool0",
     "joint[wrist_1_joint].limit"),
    (lambda t: t.replace('"meshes/forearm.stl"', '"meshes/missing.stl"'), "tool0",
     "link[forearm_link]"),
])
def test_a_bad_urdf_robot_stops_the_run_before_anything_is_written(tmp_path, edit, flange,
                                                                   element):
    """Rule: a bad URDF robot stops the run with one line and exit 2, writing nothing.

    Links that are no serial chain, a continuous joint without its ``<limit>``, a missing
    mesh: one line naming the URDF and the element, exit 2, and no output folder
    (nor its ``.partial``).
    """
    _continuous_urdf(tmp_path, edit)
    robot = _ur10_robot(tmp_path, "carm", urdf="urdf/carm.urdf")
    robot.write_text(robot.read_text().replace('flange_link = "tool0"',
                                               f'flange_link = "{flange}"'))
    _study(tmp_path, "bad", '["carm"]')
    r = cli("run", "bad", *QUICK, cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert "carm.urdf" in r.stderr and element in r.stderr, r.stderr
    assert not (tmp_path / "results").exists()


def test_a_built_package_carries_the_shipped_data_and_not_the_results(tmp_path):
    """Rule: the built package holds ``robots/ patient/ studies/`` as ``optdesign/_data``.

    Built with the wheel's own build step (``setup.py build_py``), imported from the build
    folder (not the repository) in another folder: the shipped names resolve there, a
    study's output is under the current folder, and ``results/`` is not package data.
    """
    lib = tmp_path / "lib"
    r = subprocess.run([sys.executable, "setup.py", "-q", "build_py", "--build-lib", str(lib)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    data = lib / "optdesign" / "_data"
    for kind in ("robots", "patient", "studies"):
        shipped = sorted(p.relative_to(ROOT / kind) for p in (ROOT / kind).rglob("*.toml"))
        assert sorted(p.relative_to(data / kind) for p in (data / kind).rglob("*.toml")) \
            == shipped
    assert not (data / "results").exists() and not (lib / "optdesign" / "results").exists()
    work = tmp_path / "work"
    work.mkdir()
    code = ("from optdesign.config import shipped_data_root\n"
            "from optdesign.study.config import load_study\n"
            "from optdesign.robots import read_chain_spec\n"
            "s = load_study('filippeschi2021')\n"
            "print(shipped_data_root(), s.path, s.output, read_chain_spec('ur10').path)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=work,
                       env={**os.environ, "PYTHONPATH": str(lib)})
    assert r.returncode == 0, r.stderr
    root, study, output, robot = r.stdout.split()
    assert Path(root) == data and Path(study).is_relative_to(data)
    assert Path(robot).is_relative_to(data)
    assert Path(output) == work / "results" / "filippeschi2021"


def test_continuous_joints_carry_the_collision_meshes_on_constant_offsets(tmp_path):
    """Rule: a continuous joint is a revolute joint of range ±2π, moved as the URDF moves it.

    Pinocchio stores a continuous joint as (cos q, sin q); each collision mesh still rides on
    one of our frames through a constant transform (to 1e-9), and the chain's flange equals
    the shipped UR10's, whose joints are the same but revolute.
    """
    import numpy as np

    from optdesign.collision.urdf_links import offset_spread, urdf_chain
    from optdesign.robots import load_robot

    _continuous_urdf(tmp_path)
    robot = load_robot(_ur10_robot(tmp_path, "carm", urdf="urdf/carm.urdf"))
    ur10 = load_robot("ur10")
    np.testing.assert_allclose(robot.upper, ur10.upper, rtol=1e-10)
    Q = robot.random_configurations(10, np.random.default_rng(3))
    dp, dr = offset_spread(robot, urdf_chain(robot), Q)
    assert dp < 1e-9 and dr < 1e-9
    for q in Q:
        np.testing.assert_allclose(robot.flange_pose(q), ur10.flange_pose(q), atol=1e-12)
