"""The study pipeline behind ``optdesign run``: optimise every robot, then verify and report.

:func:`run_study` runs the study's methods for every robot (:func:`~optdesign.study.run.
run_robot`) on the :class:`~optdesign.optimize.executor.Executor` it is given, writes each
``<robot>.json`` as soon as it is done, then the summary (``summary.{json,csv,md}``), the
collision verification, the clearance report (studies with ``[clearance]``), the figures
and the κ̃ sensitivity table. Everything is written into ``<out>.partial`` and moved to
``<out>`` at the end, so a crashed run leaves the previous results in place.

Resume: every finished start of every stage of every robot (nested local solve, lifted
start, hopping solve, exact judgement) is stored the moment it finishes in
``<out>.partial/.checkpoints/<robot>/<stage>/<key>.json``, and every finished robot record
in ``<out>.partial/.checkpoints/<robot>/record/`` (the robot's start checkpoints are then
removed); :mod:`optdesign.optimize.checkpoint` says how the keys are made. The same command
run again after an interruption (Ctrl-C, SIGKILL, a lost worker) takes them instead of
computing them again and writes the same results; a checkpoint of another study setting, of
another version of the code or of the data is never used. ``fresh=True`` (``--fresh``)
discards them first; ``resume=False`` (``--no-checkpoints``) neither reads nor writes them.
The checkpoints go when the results folder is complete; ``<out>`` never holds any.

The run claims ``<out>`` first (:func:`~optdesign.results_format.output.claim_output`): a
folder optdesign did not write is never replaced, one it wrote only with ``force``, and a
second run into the same folder fails at once while the first holds its lock.

A robot whose file is not shipped data (a project's ``robots/``, a sweep cell's
``robot.<name>.`` override, a path; :attr:`~optdesign.study.config.Study.robot_files`) is
copied into ``<out>/robots/<name>.toml`` with the URDF, SRDF and meshes it reads
(:func:`optdesign.robots.urdf_files.bundle_robot`; example-robot-data's files stay
references); its record names that copy in ``robot_file`` (the readers load it,
:func:`optdesign.results_format.record_robot`) and ``provenance.json`` holds its text and
where each file came from under ``robot_files``. A patient file that is not one of the
shipped patients (a project's ``patient/``, a sweep cell's, a path) is copied likewise into
``<out>/patient/<file name>`` (:func:`optdesign.patient.model.bundle_patient`); every
record names that copy in ``patient_file`` (:func:`optdesign.results_format.record_patient`)
and ``provenance.json`` holds its source and SHA-256 under ``patient_file``; a shipped
patient stays a reference. The copied ``study.toml`` beside it names its robots by name and
its patient by the copy's path relative to it, so it resolves them the same way: the
folder can be moved.
"""

from __future__ import annotations

import math
import shutil
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable, Sequence

from optdesign.errors import InputError
from optdesign.optimize.checkpoint import CheckpointStore
from optdesign.optimize.executor import Executor
from optdesign.results_format.output import CHECKPOINTS, claim_output, replace_folder
from optdesign.study.config import Study
from optdesign.study.inherit import results_study_text
from optdesign.study.run import run_robot
from optdesign.study.sensitivity import DEFAULT_KAPPAS, write_sensitivity


def with_overrides(study: Study, *, seed: int | None = None, starts: int | None = None,
                   robots: Sequence[str] | None = None, budget: str | None = None) -> Study:
    """The study with a command line's overrides: budget, seed, starts per robot, robots.

    The budget preset (:mod:`optdesign.study.budget`) is applied to the file's own settings
    first, so that ``--starts`` overrides the preset's number of starts.

    Raises:
        InputError: ``seed`` < 0, ``starts`` outside the study files' range, a robot that
            is not in the study, an unknown preset.
    """
    if budget is not None and budget != study.budget:
        from optdesign.study.config import load_study

        study = load_study(study.path, budget=budget)
    if seed is not None:
        if seed < 0:  # the study file's seed is >= 0 too: NumPy seeds are non-negative
            raise InputError(f"--seed must be >= 0, got {seed}")
        study = study.with_overrides(seed=seed)
    if starts is not None:
        from optdesign.study.config import LIMITS

        lo, hi = LIMITS["multistart.starts"]
        if not lo <= starts <= hi:
            raise InputError(f"--starts must be in [{lo}, {hi}], got {starts}")
        study = study.with_overrides(multistart=replace(study.multistart, starts=starts))
    if robots:
        unknown = [r for r in robots if study.robot_name(r) is None]
        if unknown:
            raise InputError(f"--robots {unknown} not in the study's {list(study.robots)}")
        study = study.with_overrides(robots=tuple(study.robot_name(r) for r in robots))
    return study


def run_study(study: Study, out: Path | None = None, *, executor: Executor,
              force: bool = False, figures: bool = True, collisions: bool = True,
              progress: bool = True, command_line: str = "optdesign run",
              log: Callable[[str], None] = print, resume: bool = True,
              fresh: bool = False) -> Path:
    """Run a study and write its results folder (module docstring).

    Args:
        study: The study (with any overrides applied, :func:`with_overrides`).
        out: Results folder (default: the study's ``output``).
        executor: Where the local solves run. The results do not depend on it.
        force: Replace a results folder optdesign wrote (never another folder:
            :mod:`optdesign.results_format.output`).
        figures: Draw the figures.
        collisions: Run the collision verification (and certify the buildable
            configurations, :mod:`optdesign.study.buildable_certificate`).
        progress: Show progress bars on stderr.
        command_line: Quoted in the reports.
        log: Where to report each robot's outcome and the end.
        resume: Store every finished start and robot record in ``<out>.partial`` and take
            those of an interrupted run of the same study (module docstring).
        fresh: Discard the checkpoints of an interrupted run first.

    Returns:
        The results folder.
    """
    if study.robust is not None:
        return run_robust_study(study, out, executor=executor, force=force, figures=figures,
                                progress=progress, command_line=command_line, log=log)
    out = Path(out) if out is not None else study.output
    with claim_output(out, force=force, scratch=True) as claim:
        if claim.taken_over is not None:
            log(f"{out}: took over the lock left by process {claim.taken_over}, which ended")
        return _write_study(study, out, claim.scratch, executor=executor, figures=figures,
                            collisions=collisions, progress=progress,
                            command_line=command_line, log=log, resume=resume, fresh=fresh)


def _write_study(study: Study, out: Path, tmp: Path, *, executor: Executor, figures: bool,
                 collisions: bool, progress: bool, command_line: str,
                 log: Callable[[str], None], resume: bool, fresh: bool) -> Path:
    """The body of :func:`run_study`, its output folder claimed."""
    from optdesign.results_format import PATIENT_FOLDER, ROBOTS_FOLDER
    from optdesign.results_format.provenance import FILE, config_hash, provenance
    from optdesign.study.records import robot_record, write_json, write_summary
    from optdesign.study.report import write_summary_md

    _clear_partial(tmp, keep_checkpoints=not fresh)
    tmp.mkdir(parents=True, exist_ok=True)
    store = CheckpointStore(tmp / CHECKPOINTS) if resume else None
    from optdesign.patient.model import bundle_patient
    from optdesign.robots.urdf_files import bundle_robot
    from optdesign.study.budget import budget_settings

    local = study.local_robots()  # robot files that are not shipped travel with the results
    robots = {}
    for name, f in local.items():
        rec = bundle_robot(Path(f), tmp / ROBOTS_FOLDER, name)
        robots[name] = {**rec, "file": f"{ROBOTS_FOLDER}/{rec['file']}",
                        "config_sha256": config_hash(rec["config"])}
    patient = study.local_patient()  # so does a patient file that is not shipped
    patient_copy = None
    extra = {"budget": {"preset": study.budget, "settings": budget_settings(study)}}
    if patient is not None:
        copied = bundle_patient(patient, tmp / PATIENT_FOLDER)
        patient_copy = f"{PATIENT_FOLDER}/{copied['file']}"
        extra["patient_file"] = {**copied, "file": patient_copy}
    study_toml = results_study_text(study, patient_copy)
    if robots:
        extra["robot_files"] = robots
    # provenance first: a partial folder holding it is the tool's own (output.is_own)
    write_json(tmp / FILE, provenance(study_toml, seed=study.seed, command=command_line,
                                      extra=extra))
    (tmp / "study.toml").write_text(study_toml, encoding="utf-8")
    records, timings = {}, {}
    t0 = time.perf_counter()
    for name in study.robots:
        t = time.perf_counter()
        scope = store.scope(name) if store is not None else None
        key = _try_record_key(study, name) if scope is not None else None
        found, kept = scope.load("record", key) if key is not None else (False, None)
        if found:
            rec, timings[name] = kept["record"], kept["wall_time"]
            log(f"[{name}] record taken from checkpoints")
        else:
            outcome = run_robot(study, name, executor=executor, progress_enabled=progress,
                                log=log, checkpoints=scope)
            timings[name] = {**outcome.wall_time, "total": time.perf_counter() - t}
            rec = robot_record(study, outcome)
            if key is not None and scope.save("record", key,
                                                {"record": rec, "wall_time": timings[name]}):
                scope.clear(keep=("record",))  # the record stands for its starts now
        if name in local:
            rec["robot_file"] = f"{ROBOTS_FOLDER}/{name}.toml"
        if patient_copy is not None:
            rec["patient_file"] = patient_copy
        write_json(tmp / f"{name}.json", rec)  # written at once: nothing lost on a crash
        records[name] = rec
        log(f"[{name}] M = {rec['M']:.6g} ({rec['method']}), ε = {rec['epsilon']}, "
            f"design {format_design(rec['design'])}")
    timings["all"] = time.perf_counter() - t0
    from optdesign.study import relaxation

    if collisions and relaxation.applies(study):
        t = time.perf_counter()
        relaxation.relax_results(tmp, study, records, executor=executor,
                                 command_line=f"optdesign run {study.name} (relaxation step)",
                                 progress=progress, log=log)
        timings["relaxation"] = time.perf_counter() - t
    rows = write_summary(study, records, tmp, timings)
    write_summary_md(study, rows, records, tmp, timings, command_line,
                     certificate=collisions)
    if collisions:
        from optdesign.collision.results import verify_results

        verify_results(tmp, command_line=f"optdesign run {study.name} (collision step)")
    if study.clearance is not None:
        from optdesign.study.clearance_report import write_clearance_report

        write_clearance_report(tmp, command_line)
    if figures:
        from optdesign.study.figures import write_figures

        write_figures(study, records, tmp)
    write_sensitivity(tmp, DEFAULT_KAPPAS, f"optdesign run {study.name} (sensitivity step)")
    shutil.rmtree(tmp / CHECKPOINTS, ignore_errors=True)
    replace_folder(tmp, out)
    log(f"wrote {out}: optimisation {timings['all']:.1f} s, with verification and figures "
        f"{time.perf_counter() - t0:.1f} s")
    return out



def _clear_partial(tmp: Path, keep_checkpoints: bool) -> None:
    """Empty ``<out>.partial``, keeping its checkpoints unless told otherwise."""
    if not keep_checkpoints or not tmp.is_dir():
        shutil.rmtree(tmp, ignore_errors=True)
        return
    for p in tmp.iterdir():
        if p.name != CHECKPOINTS:
            shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()


def record_key(study: Study, robot_name: str) -> str:
    """The checkpoint key of a robot's record.

    The whole study (its file's text included, which holds the published values and the
    robot list that seeds the robot) and the robot. Raises TypeError if the study has no
    canonical form (then the record is not stored).
    """
    from optdesign.study.run import robot_index

    return CheckpointStore.key("record", robot_name, robot_index(study, robot_name), study,
                               study.name, study.description, study.published, study.raw)


def _try_record_key(study: Study, robot_name: str) -> str | None:
    try:
        return record_key(study, robot_name)
    except TypeError:
        return None


def run_robust_study(study: Study, out: Path | None = None, *, executor: Executor,
                     force: bool = False, figures: bool = True, progress: bool = True,
                     command_line: str = "optdesign run",
                     log: Callable[[str], None] = print) -> Path:
    """A study with ``[robust]``: ``robust.json``, ``robust.md`` and the figures.

    For every robot: the average-patient and robust designs and their cross table
    (:func:`~optdesign.study.robust.run_robust`, :mod:`~optdesign.study.robust_report`).
    No collision verification or κ̃ sensitivity (those read ``<robot>.json`` records of
    the ordinary study). Written into ``<out>.partial`` and moved to ``<out>`` at the end.

    Returns:
        The results folder.
    """
    from optdesign.results_format import write_json
    from optdesign.results_format.provenance import FILE, provenance

    out = Path(out) if out is not None else study.output
    with claim_output(out, force=force, scratch=True) as claim:
        tmp = claim.scratch
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        study_toml = results_study_text(study)
        write_json(tmp / FILE, provenance(study_toml, seed=study.seed, command=command_line))
        (tmp / "study.toml").write_text(study_toml, encoding="utf-8")
        return _write_robust(study, out, tmp, executor=executor, figures=figures,
                             progress=progress, command_line=command_line, log=log)


def _write_robust(study: Study, out: Path, tmp: Path, *, executor: Executor, figures: bool,
                  progress: bool, command_line: str, log: Callable[[str], None]) -> Path:
    """The body of :func:`run_robust_study`, its output folder claimed."""
    from optdesign.results_format import write_json
    from optdesign.study.robust import run_robust
    from optdesign.study.robust_report import markdown, robust_record, write_figure

    t0 = time.perf_counter()
    records = {}
    for name in study.robots:
        outcome = run_robust(study, name, executor=executor, progress_enabled=progress, log=log)
        records[name] = robust_record(study, outcome)
        write_json(tmp / "robust.json", {"study": study.name, "robots": records})
    (tmp / "robust.md").write_text(markdown(study, records, command_line))
    if figures:
        write_figure(records, tmp)
    replace_folder(tmp, out)
    log(f"wrote {out}: {time.perf_counter() - t0:.1f} s")
    return out


def format_design(d: dict) -> str:
    """``x_s=0.550, …, beta=-65.9°``: a design for one log line (β in degrees)."""
    return ", ".join(f"{k}={math.degrees(v):.1f}°" if k == "beta" else f"{k}={v:.3f}"
                     for k, v in d.items())
