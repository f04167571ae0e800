"""The results of a control scenario: ``results/control/<scenario>/`` (issue 13).

* ``trajectory.npz`` of the main case (``cases/<case>/trajectory.npz`` for the others):
  ``t`` (N,) [s]; ``q``, ``dq``, ``tau`` (N, n) [rad, rad/s, N m; the axis in m, m/s, N];
  ``x``, ``x_des`` (N, 7): position [m] and unit quaternion w-x-y-z of the probe frame at C
  in Σ_0 (``x_des`` the reference before the force loop's offset along the probe axis);
  ``f_contact`` (N, 3): the skin's force on the probe in the probe frame [N] (z along the
  probe axis, so a push into the patient reads negative); ``tau_null`` (N, n): the
  null-space torque; ``depth`` (N,): the force loop's set-point offset [m]; ``k_jla``
  (N, 7) where joint-limit avoidance ran; ``joint_names``.
* ``metrics.json``: the numbers of every case and the list ``claims`` of
  ``{"claim", "paper", "ours", "verdict", "why"}``.
* figures (PNG) and ``report.md``.

Files are written to a temporary name and renamed, so a folder never holds half a file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from optdesign.errors import InputError
from optdesign.results_format.files import json_text, write_atomic

TRAJECTORY_KEYS = ("t", "q", "dq", "tau", "x", "x_des", "f_contact", "joint_names")


def write_trajectory(path: str | Path, tr, every: int = 1) -> Path:
    """Write a :class:`~.simulate.Trajectory` as ``trajectory.npz`` (module docstring).

    Args:
        path: The file.
        tr: The trajectory.
        every: Keep every ``every``-th control step (the metrics are computed on all of
            them before; the stored ``t`` says which steps were kept).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    s = slice(None, None, every)
    arrays = {"t": tr.t[s], "q": tr.q[s], "dq": tr.dq[s], "tau": tr.tau[s], "x": tr.x[s],
              "x_des": tr.x_des[s], "f_contact": tr.f_contact[s], "tau_null": tr.tau_null[s],
              "depth": tr.depth[s], "joint_names": np.array(tr.joint_names)}
    if tr.k_jla is not None:
        arrays["k_jla"] = tr.k_jla[s]
    for k, v in arrays.items():
        if v.dtype.kind == "f" and not np.isfinite(v).all():
            raise ValueError(f"trajectory array {k!r} holds non-finite values; not written")

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    write_atomic(path, write)
    return path


def read_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """Read a ``trajectory.npz``; checks that the format's arrays are there."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such trajectory file")
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    missing = [k for k in TRAJECTORY_KEYS if k not in data]
    if missing:
        raise InputError(f"{path}: missing arrays {missing}")
    return data


def write_json(path: str | Path, obj) -> Path:
    """Write JSON atomically (the results format's text: sorted keys, NaN/inf as null)."""
    path = Path(path)
    write_atomic(path, lambda tmp: tmp.write_text(json_text(obj)))
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write text atomically."""
    path = Path(path)
    write_atomic(path, lambda tmp: tmp.write_text(text))
    return path


def claim(text: str, paper, ours, ok: bool, why: str) -> dict:
    """One entry of ``metrics.json``'s ``claims``."""
    return {"claim": text, "paper": paper, "ours": ours,
            "verdict": "reproduced" if ok else "not reproduced", "why": why}
