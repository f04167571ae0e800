"""Homogeneous transforms (NumPy) that build chains: ``Rx, Rz, T``, rigid inverse and test."""

from __future__ import annotations

import numpy as np


def rot_x(t: float) -> np.ndarray:
    """4×4 rotation about x by ``t`` [rad]."""
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(t: float) -> np.ndarray:
    """4×4 rotation about y by ``t`` [rad]."""
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]], dtype=float)


def rot_z(t: float) -> np.ndarray:
    """4×4 rotation about z by ``t`` [rad]."""
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def rot_z_batch(t: np.ndarray) -> np.ndarray:
    """``(..., 4, 4)`` rotations about z by the angles ``t`` (any shape) [rad]."""
    t = np.asarray(t, dtype=float)
    c, s = np.cos(t), np.sin(t)
    R = np.zeros(t.shape + (4, 4))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1] = c, -s, s, c
    R[..., 2, 2] = R[..., 3, 3] = 1.0
    return R


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """4×4 translation by ``(x, y, z)`` [m]."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def rigid_inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transform(s) ``(..., 4, 4)``."""
    R = T[..., :3, :3]
    Ti = np.zeros_like(T)
    Ti[..., :3, :3] = np.swapaxes(R, -1, -2)
    Ti[..., :3, 3] = -np.einsum("...ji,...j->...i", R, T[..., :3, 3])
    Ti[..., 3, 3] = 1.0
    return Ti


def is_rigid(T: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Whether each ``(..., 4, 4)`` matrix is a proper rigid transform within ``tol``."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    ortho = np.abs(np.einsum("...ki,...kj->...ij", R, R) - np.eye(3)).max(axis=(-1, -2)) < tol
    det = np.abs(np.linalg.det(R) - 1.0) < tol
    last = np.abs(T[..., 3, :] - np.array([0, 0, 0, 1.0])).max(axis=-1) < tol
    finite = np.isfinite(T).all(axis=(-1, -2))
    return ortho & det & last & finite
