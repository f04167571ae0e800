"""optdesign: design optimisation of robot end-effectors and base placement for tele-echography.

Public API (see README):

* :func:`load_robot` — a chain from ``robots/`` with an end-effector design;
* :func:`load_patient`, :func:`optimisation_targets`, :func:`grid_targets` — patient model,
  target poses (paper 001, eq. 12) and weights λ (eqs. 10–11);
* :func:`force_index` — μ̃ at a configuration (eqs. 7–8);
* :func:`solve_ik` — batched weighted damped least-squares IK.
"""

import os as _os

#: The floating-point environment the package pins before NumPy loads (the same command
#: gives the same answer on every machine). NumPy's and SciPy's OpenBLAS pick their kernels
#: by CPU (Haswell/Zen, SkylakeX, …) and split work over as many threads as the machine has;
#: kernels and split change the round-off, and the search amplifies round-off into another
#: basin (``results/bench/machine.md``, variant ``BLAS kernels``: this CPU's own kernels
#: instead of the pinned ones move the UR5 to a neighbouring optimum, ΔM/M 1e-3).
#: ``Nehalem`` kernels run on every CPU NumPy's wheels support (their baseline is x86-64-v2)
#: and one BLAS thread removes the split; CasADi's own OpenBLAS (IPOPT's MUMPS) is built for
#: one CPU type anyway. A value already set in the environment is kept (``optdesign bench
#: machine`` sets others), and the pin has no effect when NumPy was imported before this
#: package; ``provenance.json`` records the kernels actually in use.
PINNED_ENVIRONMENT = {"OPENBLAS_CORETYPE": "Nehalem", "OPENBLAS_NUM_THREADS": "1"}
for _key, _value in PINNED_ENVIRONMENT.items():
    _os.environ.setdefault(_key, _value)

from optdesign.errors import ConfigError, InputError, OptdesignError  # noqa: E402
from optdesign.ik import solve_ik  # noqa: E402
from optdesign.index import force_index  # noqa: E402
from optdesign.patient import grid_targets, load_patient, optimisation_targets  # noqa: E402
from optdesign.robots import Robot, load_robot  # noqa: E402


def __getattr__(name: str):
    """``__version__``: the package version, from git where the source is a checkout.

    Computed when first read, as :func:`optdesign.results_format.source.package_version`
    runs git.
    """
    if name == "__version__":
        from optdesign.results_format.source import package_version

        return package_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
