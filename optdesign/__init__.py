"""optdesign: design optimisation of robot end-effectors and base placement for tele-echography.

Public API (see README):

* :func:`load_robot` — a chain from ``robots/`` with an end-effector design;
* :func:`load_patient`, :func:`optimisation_targets`, :func:`grid_targets` — patient model,
  target poses (paper 001, eq. 12) and weights λ (eqs. 10–11);
* :func:`force_index` — μ̃ at a configuration (eqs. 7–8);
* :func:`solve_ik` — batched weighted damped least-squares IK.
"""

from optdesign.errors import ConfigError, InputError, OptdesignError
from optdesign.ik import solve_ik
from optdesign.index import force_index
from optdesign.patient import grid_targets, load_patient, optimisation_targets
from optdesign.robots import Robot, load_robot

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "InputError",
    "OptdesignError",
    "Robot",
    "force_index",
    "grid_targets",
    "load_patient",
    "load_robot",
    "optimisation_targets",
    "solve_ik",
]
