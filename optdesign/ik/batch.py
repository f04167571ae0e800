"""Batched forward kinematics and Jacobians of C through the compiled kernel."""

from __future__ import annotations

import numpy as np

from optdesign.ik.kernels import batch_fk_jacobian
from optdesign.robots.geometry import ChainGeometry


def fk_jacobian_batch(geometry: ChainGeometry, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses (…, 4, 4) of the probe frame at C and Jacobians (…, 6, n) for configurations Q.

    Args:
        geometry: The chain's placements (``robot.geometry``).
        Q: (…, n) joint configurations [rad] / [m].
    """
    Q = np.asarray(Q, dtype=float)
    lead, n = Q.shape[:-1], Q.shape[-1]
    flat = np.ascontiguousarray(Q.reshape(-1, n))
    T = np.empty((flat.shape[0], 4, 4))
    J = np.empty((flat.shape[0], 6, n))
    batch_fk_jacobian(np.ascontiguousarray(geometry.placements), np.ascontiguousarray(geometry.tip),
                      np.ascontiguousarray(geometry.prismatic), flat, T, J)
    T[:, 3, :] = (0.0, 0.0, 0.0, 1.0)
    return T.reshape(*lead, 4, 4), J.reshape(*lead, 6, n)
