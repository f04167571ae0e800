"""A recorded run and its file ``trajectory.npz``, shared by every control family.

Every trajectory holds, per recorded step: ``t`` (N,) [s]; ``q``, ``dq`` (N, n) [rad, rad/s;
a prismatic joint in m, m/s]; ``x``, ``x_des`` (N, 7): position [m] and unit quaternion
w-x-y-z (:mod:`optdesign.kinematics.rotations`) of the controlled frame and of its reference,
in the robot base frame; and ``joint_names``. A family adds its own arrays
(:meth:`Trajectory.extra_arrays`): the torques and the skin's force of the torque family, the
operator's force and the fixture's error of the admittance family.

The main case's run is ``trajectory.npz`` of the results folder, the others'
``cases/<case>/trajectory.npz``. Files are written to a temporary name and renamed, so a
folder never holds half a file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optdesign.errors import InputError
from optdesign.results_format.files import write_atomic

#: The arrays every ``trajectory.npz`` holds.
TRAJECTORY_KEYS = ("t", "q", "dq", "x", "x_des", "joint_names")


@dataclass(kw_only=True)
class Trajectory:
    """The arrays every family records (module docstring)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    x: np.ndarray
    x_des: np.ndarray
    joint_names: list

    def extra_arrays(self) -> dict[str, np.ndarray]:
        """The family's own per-step arrays of the file (none here)."""
        return {}


def case_file(out: Path, case: str, main: bool) -> Path:
    """Where the run of ``case`` is stored in the results folder ``out``."""
    return out / "trajectory.npz" if main else out / "cases" / case / "trajectory.npz"


def write_trajectory(path: str | Path, tr: Trajectory, every: int = 1,
                     single_precision: bool = False) -> Path:
    """Write ``tr`` as a compressed ``trajectory.npz`` (module docstring).

    Args:
        path: The file.
        tr: The run.
        every: Keep every ``every``-th step (the metrics are computed on all of them
            before; the stored ``t`` says which steps were kept).
        single_precision: Store the floating-point arrays but ``t`` as float32 (a long
            record whose metrics are already computed at full precision).

    Raises:
        InputError: An array holds non-finite values (nothing is written).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    s = slice(None, None, max(1, int(every)))
    arrays = {"t": tr.t[s], "q": tr.q[s], "dq": tr.dq[s], "x": tr.x[s], "x_des": tr.x_des[s]}
    arrays.update({k: v[s] for k, v in tr.extra_arrays().items()})
    arrays["joint_names"] = np.array(tr.joint_names)
    for k, v in arrays.items():
        if v.dtype.kind == "f" and not np.isfinite(v).all():
            raise InputError(f"trajectory array {k!r} holds non-finite values; not written")
    if single_precision:
        arrays = {k: v.astype(np.float32) if v.dtype.kind == "f" and k != "t" else v
                  for k, v in arrays.items()}

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    write_atomic(path, write)
    return path


def read_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """Read a ``trajectory.npz``; checks that the shared arrays are there.

    Raises:
        InputError: No such file, or an array of :data:`TRAJECTORY_KEYS` is missing.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such trajectory file")
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    missing = [k for k in TRAJECTORY_KEYS if k not in data]
    if missing:
        raise InputError(f"{path}: missing arrays {missing}")
    return data
