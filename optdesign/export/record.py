"""Export of one stored optimum: ``<robot>.urdf``, its meshes, ``configurations.json``.

The default export of a results folder, ``RESULTS_DIR/export_<robot>/``, references the meshes
in ``RESULTS_DIR/meshes/``, one copy shared by the exports of every robot of the study (the UR5
and the UR5+1 have the same links); an export into a folder of one's own (``out_dir``) copies
them into ``OUT/meshes/``, so that the folder stands alone.

The files are written into a hidden temporary folder beside the output folder and moved into
it only once all of them are written: a failed export (an unreadable mesh, a model MuJoCo
refuses) leaves the output folder as it was.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

from optdesign.errors import InputError
from optdesign.export.urdf import robot_urdf
from optdesign.results_format import read_design_record, record_path, write_json
from optdesign.results_format.output import claim_output
from optdesign.robots import load_robot

#: Folder of the mesh files, in the results folder (default export) or in the out folder.
MESHES = "meshes"


def export_record(results_dir: str | Path, robot_name: str, out_dir: str | Path | None = None,
                  formats: tuple[str, ...] = ("urdf",), *, force: bool = False,
                  command: str = "optdesign export") -> list[Path]:
    """Write the URDF and/or MJCF scene, meshes, configurations of ``RESULTS_DIR/<robot>.json``.

    The output folder is claimed first (:func:`~optdesign.results_format.output.claim_output`):
    a non-empty folder optdesign did not write is refused, and files of an earlier export
    are replaced only with ``force``. A new export folder gets a ``provenance.json``.

    Args:
        results_dir: A study's results folder.
        robot_name: The record's name (``ur5``, …).
        out_dir: Where to write (default ``RESULTS_DIR/export_<robot>``, with the meshes in
            ``RESULTS_DIR/meshes``; else the meshes in ``OUT/meshes``).
        formats: ``"urdf"`` and/or ``"mjcf"`` (:mod:`.urdf`, :mod:`.mjcf`).
        force: Replace the files of an earlier export in ``out_dir``.
        command: The command line, recorded in ``provenance.json``.

    Returns:
        The files written (models, then configurations).

    Raises:
        InputError: No such record, or a malformed one (naming file and key).
        ConfigError: ``robot_name`` is not a plain name.
        OutputError: ``out_dir`` may not be written (:mod:`optdesign.results_format.output`).
    """
    results_dir = Path(results_dir)
    path = record_path(results_dir, robot_name)
    if not path.exists():
        raise InputError(f"{path}: no record of robot {robot_name!r} in {results_dir}")
    bad = [f for f in formats if f not in ("urdf", "mjcf")]
    if bad or not formats:
        raise InputError(f"export formats must be drawn from ['urdf', 'mjcf'], got {formats!r}")
    rec = read_design_record(path)
    robot = load_robot(rec.chain, rec.design)
    rec = read_design_record(path, robot.nq)
    out = Path(out_dir) if out_dir is not None else results_dir / f"export_{robot_name}"
    outputs = [n for f, n in (("urdf", f"{robot_name}.urdf"), ("mjcf", f"{robot_name}_scene.xml"))
               if f in formats] + ["configurations.json", "meshes"]
    with claim_output(out, force=force, whole=False, outputs=outputs):
        # a study's default exports share one copy of the meshes, RESULTS_DIR/meshes
        shared = results_dir / MESHES if out_dir is None else None
        written = _write_atomically(out, robot, rec, robot_name, formats, shared)
        _write_provenance(out, results_dir, path, formats, command)
        return written


def _write_provenance(out: Path, results_dir: Path, path: Path, formats, command: str) -> None:
    """``out/provenance.json`` of the export, unless the folder holds another command's."""
    from optdesign.results_format import read_json
    from optdesign.results_format.provenance import FILE, config_hash, provenance

    if (out / FILE).exists() and "export" not in read_json(out / FILE):
        return  # exported into a study's results folder: its provenance stays
    study = results_dir / "study.toml"
    write_json(out / FILE, provenance(study.read_text() if study.is_file() else "", seed=None,
                                      command=command, extra={"export": {
                                          "record": str(path), "formats": list(formats),
                                          "record_sha256": config_hash(path.read_text())}}))


def _write_atomically(out: Path, robot, rec, robot_name: str, formats,
                      shared: Path | None) -> list[Path]:
    """Write into a temporary folder beside ``out``, then move the files into ``out``.

    ``shared``: the study's shared mesh folder, else the meshes go to ``out/meshes``.
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        meshes = shared if shared is not None else work / MESHES
        written = _write_export(work, robot, rec, robot_name, formats, meshes)
        out.mkdir(exist_ok=True)
        for f in written:
            _replace(f, out / f.name)
        if (work / MESHES).is_dir():
            _replace(work / MESHES, out / MESHES)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return [out / f.name for f in written]


def _replace(source: Path, target: Path) -> None:
    """Move ``source`` to ``target``, replacing a file or folder there."""
    if target.is_dir() and not target.is_symlink():
        shutil.rmtree(target)
    elif target.exists() or target.is_symlink():
        target.unlink()
    shutil.move(str(source), str(target))


def _write_export(out: Path, robot, rec, robot_name: str, formats, meshes: Path
                  ) -> list[Path]:
    """The model files and ``configurations.json`` (:func:`export_record`), meshes in ``meshes``."""
    mesh_ref = os.path.relpath(meshes, out).replace(os.sep, "/")
    targets = {n: [float(v) for v in q] for n, q in zip(rec.names, rec.q, strict=True)
               if all(math.isfinite(v) for v in q)}
    written = []
    if "urdf" in formats:
        urdf = out / f"{robot_name}.urdf"
        urdf.write_text(robot_urdf(robot, mesh_dir=meshes, mesh_prefix=f"{mesh_ref}/"))
        written.append(urdf)
    if "mjcf" in formats:
        from optdesign.export.mjcf import scene_mjcf
        from optdesign.patient import load_patient

        mjcf = out / f"{robot_name}_scene.xml"
        mjcf.write_text(scene_mjcf(robot, load_patient(rec.patient), rec.p_s, targets,
                                   meshes, mesh_ref=mesh_ref))
        written.append(mjcf)
    configs = out / "configurations.json"
    configs.write_text(json.dumps({
        "robot": rec.robot, "design": rec.design, "base_in_patient_frame": {
            "note": "Σ_S (patient frame) origin in the robot base frame Σ_0, axes parallel [m]",
            "p_s": [float(v) for v in rec.p_s]},
        "joint_names": [j.name for j in robot.spec.joints],
        "tcp_frame": "probe_tip", "targets": targets}, indent=1) + "\n")
    return written + [configs]
