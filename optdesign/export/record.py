"""Export of one stored optimum: ``<robot>.urdf``, ``meshes/``, ``configurations.json``.

The files are written into a hidden temporary folder beside the output folder and moved into
it only once all of them are written: a failed export (an unreadable mesh, a model MuJoCo
refuses) leaves the output folder as it was.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from pathlib import Path

from optdesign.errors import InputError
from optdesign.export.urdf import robot_urdf
from optdesign.results_format import read_design_record, record_path
from optdesign.robots import load_robot


def export_record(results_dir: str | Path, robot_name: str, out_dir: str | Path | None = None,
                  formats: tuple[str, ...] = ("urdf",)) -> list[Path]:
    """Write the URDF and/or MJCF scene, meshes, configurations of ``RESULTS_DIR/<robot>.json``.

    Args:
        results_dir: A study's results folder.
        robot_name: The record's name (``ur5``, …).
        out_dir: Where to write (default ``RESULTS_DIR/export_<robot>``).
        formats: ``"urdf"`` and/or ``"mjcf"`` (:mod:`.urdf`, :mod:`.mjcf`).

    Returns:
        The files written (models, then configurations).

    Raises:
        InputError: No such record, or a malformed one (naming file and key).
    """
    results_dir = Path(results_dir)
    path = record_path(results_dir, robot_name)
    if not path.exists():
        raise InputError(f"{path}: no record of robot {robot_name!r} in {results_dir}")
    rec = read_design_record(path)
    robot = load_robot(rec.chain, rec.design)
    rec = read_design_record(path, robot.nq)
    out = Path(out_dir) if out_dir is not None else results_dir / f"export_{robot_name}"
    bad = [f for f in formats if f not in ("urdf", "mjcf")]
    if bad or not formats:
        raise InputError(f"export formats must be drawn from ['urdf', 'mjcf'], got {formats!r}")
    out.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        names = _write(work, robot, robot_name, rec, formats)
        out.mkdir(exist_ok=True)
        for name in names:
            _replace(work / name, out / name)
        if (work / "meshes").is_dir():
            _replace(work / "meshes", out / "meshes")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return [out / name for name in names]


def _replace(source: Path, target: Path) -> None:
    """Move ``source`` to ``target``, replacing a file or folder there."""
    if target.is_dir() and not target.is_symlink():
        shutil.rmtree(target)
    elif target.exists() or target.is_symlink():
        target.unlink()
    shutil.move(str(source), str(target))


def _write(out: Path, robot, robot_name: str, rec, formats: tuple[str, ...]) -> list[str]:
    """Write the export's files into ``out``; return their names (models, configurations)."""
    targets = {n: [float(v) for v in q] for n, q in zip(rec.names, rec.q, strict=True)
               if all(math.isfinite(v) for v in q)}
    written = []
    if "urdf" in formats:
        urdf = out / f"{robot_name}.urdf"
        urdf.write_text(robot_urdf(robot, mesh_dir=out / "meshes"))
        written.append(urdf.name)
    if "mjcf" in formats:
        from optdesign.export.mjcf import scene_mjcf
        from optdesign.patient import load_patient

        mjcf = out / f"{robot_name}_scene.xml"
        mjcf.write_text(scene_mjcf(robot, load_patient(rec.patient), rec.p_s, targets,
                                   out / "meshes"))
        written.append(mjcf.name)
    configs = out / "configurations.json"
    configs.write_text(json.dumps({
        "robot": rec.robot, "design": rec.design, "base_in_patient_frame": {
            "note": "Σ_S (patient frame) origin in the robot base frame Σ_0, axes parallel [m]",
            "p_s": [float(v) for v in rec.p_s]},
        "joint_names": [j.name for j in robot.spec.joints],
        "tcp_frame": "probe_tip", "targets": targets}, indent=1) + "\n")
    return written + [configs.name]
