"""Unit quaternions of rotations, w-x-y-z with w ≥ 0: the one definition for every simulator.

* :func:`quaternion` — of one rotation matrix, compiled, so that compiled loops (the
  admittance law's orientation error) call it inside their own kernels;
* :func:`quaternions` — of a batch of rotation matrices (the poses of a trajectory);
* :func:`quaternion_matrices` — back from a batch of unit quaternions to rotation matrices.

The quaternion is Shepperd's: from ``1 + tr R`` while it is positive, else from the largest
diagonal pivot, so no division by a small number; the sign is chosen for w ≥ 0 (the short
way) and the result normalised.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True)
def quaternion(R):  # pragma: no cover - compiled
    """Unit quaternion (w, x, y, z) of a rotation matrix, w >= 0 (thesis eqs. A.8–A.9).

    Eq. A.9 divides by 4η; near η = 0 the largest diagonal pivot is used instead
    (Shepperd's method), which gives the same quaternion where both are defined.
    """
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    q = np.empty(4)
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        q = -q
    return q / math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)


@nb.njit(cache=True)
def _quaternions_kernel(R, out):  # pragma: no cover - compiled
    for i in range(R.shape[0]):
        out[i] = quaternion(R[i])


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z), w ≥ 0, of rotation matrices (N, 3, 3): (N, 4)."""
    R = np.ascontiguousarray(R, dtype=float)
    out = np.empty((R.shape[0], 4))
    _quaternions_kernel(R, out)
    return out


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) w-x-y-z.

    Column 2 of each is the rotated z axis (a probe's axis for a probe frame).
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1),
    ], axis=1)
