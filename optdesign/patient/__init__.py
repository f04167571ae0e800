"""Patient model and probe targets of paper 001 (§3.1, §3.5–3.6, eqs. 10–12).

``load_patient`` reads a patient file from ``patient/``; ``optimisation_targets`` gives the
21 points E1 … E5, P1 … P16 with their weights λ_i and target poses in the robot base frame,
``grid_targets`` the 48-point evaluation grid.
"""

from optdesign.patient.model import Patient, Window, load_patient
from optdesign.patient.targets import (
    TargetSet,
    grid_targets,
    lambda_weights,
    optimisation_targets,
    target_poses,
)

__all__ = [
    "Patient",
    "TargetSet",
    "Window",
    "grid_targets",
    "lambda_weights",
    "load_patient",
    "optimisation_targets",
    "target_poses",
]
