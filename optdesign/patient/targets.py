"""Weights λ_i and target poses of the probe (paper 001 §3.5–3.6, eqs. 10–12).

The target points are expressed in the patient frame Σ_S; Σ_S is parallel to the robot
base frame Σ_0 and placed at ``p_s`` (paper 001 eq. 3), so a pose in the base frame has the
rotation built in Σ_S and the translation ``P + p_s``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from optdesign.errors import InputError
from optdesign.patient.model import SUBCOSTAL_ID, Patient, Window

NU_DEFAULT = 3.0
NU_SUBCOSTAL = 1.5
_D_ZERO = 1e-12  # [m] below this a distance counts as 0: λ = ν exactly (1 - e^{-5e10})


def _points(points: np.ndarray, name: str = "points") -> np.ndarray:
    """Validate an (N, 3) array of finite points."""
    P = np.asarray(points, dtype=float)
    if P.ndim == 1 and P.shape == (3,):
        P = P[None, :]
    if P.ndim != 2 or P.shape[1] != 3:
        raise InputError(f"{name} must have shape (N, 3), got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise InputError(f"{name} must be finite")
    return P


def _vector3(v: np.ndarray, name: str) -> np.ndarray:
    """Validate a finite 3-vector."""
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be a finite vector of shape (3,), got {a.shape}")
    return a


def lambda_weights(
    points: np.ndarray,
    windows: Sequence[Window],
    *,
    nu: float = NU_DEFAULT,
    nu_subcostal: float = NU_SUBCOSTAL,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights λ_i of the sample points (paper 001, eqs. 10–11).

    ``d_i = min_j ||P_i − E_j||`` (eq. 10) and ``λ_i = ν_i (1 − exp(−1/(20 d_i)))`` (eq. 11),
    with ``ν_i = 1.5`` when the nearest window is E5 (subcostal) and 3 otherwise. At
    ``d_i = 0`` (a point on a window) ``λ_i = ν_i`` exactly, without division warnings.
    Ties between windows go to the first in ``windows``.

    Args:
        points: Points P_i in Σ_S, shape (N, 3) [m].
        windows: The windows E_j (their ``position`` in Σ_S [m] and ``id``).
        nu: ν of points whose nearest window is not E5 [-].
        nu_subcostal: ν of points whose nearest window is E5 [-].

    Returns:
        ``(lam, d, nearest_index)``: λ_i, shape (N,) [-]; d_i, shape (N,) [m]; index into
        ``windows`` of the nearest window, shape (N,) int.

    Raises:
        InputError: If the shapes are wrong or ``windows`` is empty.
    """
    P = _points(points)
    if len(windows) == 0:
        raise InputError("lambda_weights needs at least one window")
    E = np.array([w.position for w in windows], dtype=float)
    dist = np.linalg.norm(P[:, None, :] - E[None, :, :], axis=2)  # (N, M)
    nearest = np.argmin(dist, axis=1)
    d = dist[np.arange(len(P)), nearest]
    is_sub = np.array([w.id == SUBCOSTAL_ID for w in windows])[nearest]
    nu_i = np.where(is_sub, nu_subcostal, nu)
    inv = np.divide(1.0, 20.0 * d, out=np.full_like(d, np.inf), where=d > _D_ZERO)
    lam = nu_i * -np.expm1(-inv)  # 1 − e^{−1/(20 d)}; e^{−∞} = 0 gives λ = ν at d = 0
    return lam, d, nearest


def target_poses(
    points: np.ndarray,
    heart: np.ndarray,
    x_tilde_of_nearest: np.ndarray,
    p_s: np.ndarray,
) -> np.ndarray:
    """Target poses of the probe contact frame in the robot base frame (paper 001, eq. 12).

    ``C = P + p_s``; ``z_p`` is the unit vector from P to the heart H; ``x_p`` is x̃
    projected onto the plane normal to ``z_p`` and normalised; ``y_p = z_p × x_p``. Since
    Σ_S is parallel to the base frame, the rotation is ``[x_p y_p z_p]`` as built in Σ_S.

    Args:
        points: Target points P_i in Σ_S, shape (N, 3) [m].
        heart: Heart point H in Σ_S, shape (3,) [m].
        x_tilde_of_nearest: Direction x̃ of each point's nearest window in Σ_S, shape
            (N, 3) or (3,) for all points (need not be unit) [-].
        p_s: Patient frame origin in the robot base frame [m], shape (3,).

    Returns:
        Homogeneous transforms base ← probe, shape (N, 4, 4).

    Raises:
        InputError: If a point coincides with H, or x̃ is (nearly) parallel to z_p, or
            shapes are wrong.
    """
    P = _points(points)
    H = _vector3(heart, "heart")
    p_s = _vector3(p_s, "p_s")
    X = np.asarray(x_tilde_of_nearest, dtype=float)
    X = np.broadcast_to(X, P.shape) if X.shape == (3,) else X
    if X.shape != P.shape or not np.all(np.isfinite(X)):
        raise InputError(f"x_tilde_of_nearest must have shape (3,) or {P.shape}, got {X.shape}")

    v = H[None, :] - P
    dist = np.linalg.norm(v, axis=1)
    if np.any(dist < 1e-9):
        i = int(np.argmin(dist))
        raise InputError(f"point {i} coincides with the heart: z_p is undefined")
    z = v / dist[:, None]
    x = X - np.sum(X * z, axis=1, keepdims=True) * z
    nx, nX = np.linalg.norm(x, axis=1), np.linalg.norm(X, axis=1)
    bad = nx <= 1e-9 * np.maximum(nX, 1.0)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"x_tilde of point {i} is parallel to z_p (or zero): x_p is undefined")
    x = x / nx[:, None]
    y = np.cross(z, x)

    T = np.zeros((len(P), 4, 4))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2] = x, y, z
    T[:, :3, 3] = P + p_s[None, :]
    T[:, 3, 3] = 1.0
    return T


@dataclass(frozen=True, eq=False)
class TargetSet:
    """Target points with their weights and poses (paper 001 §3.5–3.6).

    Attributes:
        names: Point names (``E1`` … ``E5``, ``P1`` … ``P16`` or ``G1`` … ``G48``).
        positions_patient: Points in Σ_S, shape (N, 3) [m].
        nearest_window: Id of the nearest window of each point (eq. 10).
        lam: Weights λ_i, shape (N,) [-] (eq. 11).
        d: Distances to the nearest window, shape (N,) [m] (eq. 10).
        poses: Probe target poses in the robot base frame, shape (N, 4, 4) (eq. 12).
        p_s: Patient frame origin in the robot base frame, shape (3,) [m].
    """

    names: list[str]
    positions_patient: np.ndarray
    nearest_window: list[str]
    lam: np.ndarray
    d: np.ndarray
    poses: np.ndarray
    p_s: np.ndarray

    def __len__(self) -> int:
        """Return the number of target points."""
        return len(self.names)


def _target_set(patient: Patient, names: list[str], points: np.ndarray, p_s) -> TargetSet:
    """Build a :class:`TargetSet` for points in Σ_S (eqs. 10–12)."""
    lam, d, nearest = lambda_weights(points, patient.windows)
    X = np.array([patient.windows[j].x_tilde for j in nearest])
    poses = target_poses(points, patient.heart, X, p_s)
    arrays = [np.array(a, dtype=float) for a in (points, lam, d, poses, p_s)]
    for a in arrays:
        a.setflags(write=False)
    P, lam, d, poses, p_s = arrays
    return TargetSet(
        names=names,
        positions_patient=P,
        nearest_window=[patient.windows[j].id for j in nearest],
        lam=lam,
        d=d,
        poses=poses,
        p_s=p_s,
    )


def optimisation_targets(patient: Patient, p_s: np.ndarray) -> TargetSet:
    """Build the 21 optimisation targets E1 … E5, P1 … P16 (paper 001 §3.1, eqs. 9–12).

    Args:
        patient: The patient model.
        p_s: Patient frame origin in the robot base frame [m], shape (3,).

    Returns:
        The target set, in the order E1 … E5, P1 … P16.
    """
    p_s = _vector3(p_s, "p_s")
    names = [w.id for w in patient.windows] + [f"P{i + 1}" for i in range(len(patient.p_points))]
    points = np.vstack([patient.window_positions, patient.p_points])
    return _target_set(patient, names, points, p_s)


def grid_targets(patient: Patient, p_s: np.ndarray) -> TargetSet:
    """Build the 48 grid targets G1 … G48 (paper 001 §5: used for ε, eq. 16, and Figure 5).

    Args:
        patient: The patient model.
        p_s: Patient frame origin in the robot base frame [m], shape (3,).

    Returns:
        The target set, in the order G1 … G48 (head to feet, patient's right to left).
    """
    p_s = _vector3(p_s, "p_s")
    names = [f"G{i + 1}" for i in range(len(patient.grid48))]
    return _target_set(patient, names, patient.grid48, p_s)
