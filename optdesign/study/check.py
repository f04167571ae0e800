"""Independent re-computation of stored optima (``optdesign check RESULTS_DIR``).

From each ``<robot>.json`` only the design, the patient file (its copy in the results folder
when the record names one in ``patient_file``), ``p_s`` and the stored joint
configurations are taken. Everything else is recomputed without the optimiser, the IK or
the compiled kernels: target poses from the patient file (eq. 12), FK and Jacobians with
Pinocchio, μ̃ with NumPy's eigensolver (eq. 8), κ, M (eq. 9) and ε (eq. 16); each is
compared with the stored value.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from optdesign.errors import OptdesignError
from optdesign.index import (
    condition_number,
    mu_tilde,
    probe_frame_jacobian,
    torque_weights,
    uniformity,
)
from optdesign.kinematics.numeric import rotation_angle
from optdesign.patient import grid_targets, load_patient, optimisation_targets
from optdesign.results_format import (
    read_study_record,
    record_candidates,
    record_patient,
    record_robot,
)
from optdesign.robots import load_robot
from optdesign.study.config import PLACEMENT

#: Tolerances of the check.
POSE_TOL = 1e-7  # m and rad: looser than the IK's 1e-9, tight against any real mismatch
REL_TOL = 1e-6  # relative, on μ̃, M and ε


@dataclass
class CheckReport:
    """Outcome of checking one robot record."""

    robot: str
    problems: list[str] = field(default_factory=list)
    M_recomputed: float = float("nan")
    M_stored: float = float("nan")
    epsilon_recomputed: float = float("nan")

    @property
    def ok(self) -> bool:
        """No mismatch beyond the tolerances."""
        return not self.problems


def _close(a: float, b: float, rtol: float = REL_TOL) -> bool:
    return abs(a - b) <= rtol * max(abs(a), abs(b), 1e-300)


def check_record(path: Path) -> CheckReport:
    """Re-compute one ``<robot>.json`` (see module docstring).

    Raises:
        RecordError: The file is not a study record (names the file and the key).
    """
    rec = read_study_record(path)
    robot = load_robot(record_robot(path, rec), {k: v for k, v in rec["design"].items()
                                                 if k not in PLACEMENT})
    p_s = np.array(rec["patient"]["p_s"], dtype=float)
    patient = load_patient(record_patient(path, rec))
    kappa_max, L = float(rec["kappa_max"]), float(rec["length_scale"])
    w_u = np.array(rec["w_u"], dtype=float)
    penalty = float(rec["penalty"])
    rep = CheckReport(rec["robot"], M_stored=float(rec["M"]))
    w_t = torque_weights(robot.effort)

    def mu_of(q, T_target, label):
        q = np.asarray(q, dtype=float)
        if ((q < robot.lower - 1e-12) | (q > robot.upper + 1e-12)).any():
            rep.problems.append(f"{label}: q outside the joint limits")
        T = robot.fk(q)
        dp = np.linalg.norm(T[:3, 3] - T_target[:3, 3])
        dr = float(rotation_angle(T_target[:3, :3].T @ T[:3, :3]))
        if dp > POSE_TOL or dr > POSE_TOL:
            rep.problems.append(f"{label}: pose error {dp:.2e} m, {dr:.2e} rad > {POSE_TOL:g}")
        J = robot.jacobian(q)
        k = float(condition_number(J, L))
        if k >= kappa_max:
            rep.problems.append(f"{label}: κ = {k:.4g} ≥ κ̃ = {kappa_max:g}")
        return float(mu_tilde(probe_frame_jacobian(J, T_target[:3, :3]), w_t, w_u)), k

    targets = optimisation_targets(patient, p_s)
    names = [p["name"] for p in rec["points"]]
    if names != list(targets.names):
        rep.problems.append(f"point names differ from the patient file: {names[:3]}…")
        return rep
    mus = []
    for i, p in enumerate(rec["points"]):
        if not p["feasible"]:
            # the penalty (flat) or the penalty × (1 + shortfall) (graded): not recomputable
            # without the IK runs, so only checked to be at least the penalty
            if float(p["mu"]) < penalty:
                rep.problems.append(f"{p['name']}: infeasible point with μ̃ {p['mu']:.6g} "
                                    f"below the penalty {penalty:g}")
            mus.append(max(penalty, float(p["mu"])))
            continue
        mu, _ = mu_of(p["q"], targets.poses[i], p["name"])
        if not _close(mu, p["mu"]):
            rep.problems.append(f"{p['name']}: μ̃ recomputed {mu:.10g} ≠ stored {p['mu']:.10g}")
        if not _close(float(targets.lam[i]), p["lambda"]):
            rep.problems.append(f"{p['name']}: λ recomputed {targets.lam[i]:.6g} ≠ stored")
        mus.append(mu)
    rep.M_recomputed = float(np.dot(targets.lam, mus))
    if not _close(rep.M_recomputed, rep.M_stored):
        rep.problems.append(f"M recomputed {rep.M_recomputed:.10g} ≠ stored {rep.M_stored:.10g}")
    grid = grid_targets(patient, p_s)
    gmu = []
    for i, g in enumerate(rec["grid48"]):
        if g["feasible"]:
            mu, _ = mu_of(g["q"], grid.poses[i], g["name"])
            if not _close(mu, g["mu"]):
                rep.problems.append(f"{g['name']}: μ̃ recomputed {mu:.10g} ≠ stored {g['mu']:.10g}")
            gmu.append(mu)
    if len(gmu) == len(rec["grid48"]) and rec.get("epsilon") is not None:
        rep.epsilon_recomputed = uniformity(gmu)
        if not _close(rep.epsilon_recomputed, rec["epsilon"]):
            rep.problems.append(f"ε recomputed {rep.epsilon_recomputed:.8g} ≠ stored "
                                f"{rec['epsilon']:.8g}")
    return rep


def check_results(results_dir: Path) -> list[CheckReport]:
    """Check every ``<robot>.json`` of a results folder.

    Every JSON file other than the non-record files
    (:data:`~optdesign.results_format.NON_RECORD_STEMS`) must be a study record.
    """
    files = record_candidates(results_dir)
    if not files:
        raise OptdesignError(f"{results_dir}: no <robot>.json records to check")
    return [check_record(p) for p in files]
