"""Reference trajectories, sampled at the control rate before a run.

A :class:`Reference` holds per control step the desired pose of the probe frame at C
(``p_d``, ``R_d``), its twist ``v_d`` (v, ω in Σ_0), the null-space reference ``q_ref``
and the wanted push along the probe axis ``f_d`` (NaN: no force control). Timing laws are
minimum-jerk (quintic) blends, ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Reference:
    """Per-step samples of a reference (module docstring); N steps of ``dt``."""

    dt: float
    p: np.ndarray      # (N, 3)
    R: np.ndarray      # (N, 3, 3)
    v: np.ndarray      # (N, 6)
    q_ref: np.ndarray  # (N, n)
    f_d: np.ndarray    # (N,)

    @property
    def steps(self) -> int:
        """Number of control steps N."""
        return self.p.shape[0]

    @property
    def t(self) -> np.ndarray:
        """(N,) times of the steps [s]."""
        return np.arange(self.steps) * self.dt


def min_jerk(t: np.ndarray, t0: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """``(s, ṡ)`` of the minimum-jerk blend from 0 at ``t0`` to 1 at ``t0 + T``."""
    tau = np.clip((t - t0) / T, 0.0, 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2 / T
    return s, ds


def rot_z(phi: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations about z by ``phi``."""
    c, s = np.cos(phi), np.sin(phi)
    R = np.zeros((len(phi), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1] = c, -s, s, c
    R[:, 2, 2] = 1.0
    return R


def line(p0: np.ndarray, R0: np.ndarray, direction: np.ndarray, length: float, t_start: float,
         move_time: float, duration: float, q_init: np.ndarray, dt: float) -> Reference:
    """A straight line of ``length`` along ``direction`` at constant orientation."""
    t = np.arange(int(round(duration / dt))) * dt
    s, ds = min_jerk(t, t_start, move_time)
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    p = p0 + length * s[:, None] * u
    v = np.zeros((len(t), 6))
    v[:, :3] = length * ds[:, None] * u
    R = np.broadcast_to(R0, (len(t), 3, 3)).copy()
    q_ref = np.broadcast_to(q_init, (len(t), len(q_init))).copy()
    return Reference(dt, p, R, v, q_ref, np.full(len(t), np.nan))


def self_rotation(p0: np.ndarray, R0: np.ndarray, angle: float, t_start: float,
                  move_time: float, duration: float, q_init: np.ndarray, force: float,
                  press_time: float, dt: float) -> Reference:
    """Rotation of the probe about its own axis ``z_p`` by ``angle`` at fixed C, in contact.

    The push ``force`` is wanted from t = 0 (the probe settles on the skin during the first
    ``press_time``, before ``t_start``).
    """
    if t_start < press_time:
        raise ValueError("the rotation must start after the press: t_start >= press_time")
    t = np.arange(int(round(duration / dt))) * dt
    s, ds = min_jerk(t, t_start, move_time)
    R = R0 @ rot_z(angle * s)
    v = np.zeros((len(t), 6))
    v[:, 3:] = (angle * ds)[:, None] * R0[:, 2]
    p = np.broadcast_to(p0, (len(t), 3)).copy()
    q_ref = np.broadcast_to(q_init, (len(t), len(q_init))).copy()
    return Reference(dt, p, R, v, q_ref, np.full(len(t), float(force)))


def joint_path_reference(model, segments: list[tuple[str, np.ndarray, float, float]],
                         dt: float, corner_time: float = 0.0) -> Reference:
    """A sequence of moves along joint paths and presses at their ends.

    Args:
        model: The controller model (forward kinematics of the joint paths).
        segments: ``(kind, Q, duration, force)``: ``kind = "move"`` follows the joint
            samples ``Q`` (m, n) with a minimum-jerk timing over ``duration`` (arc length in
            joint space), ``kind = "press"`` holds ``Q[-1]``'s pose and wants ``force``.
        dt: Control period [s].
        corner_time: Width [s] of a moving average of each move's sampled joint path
            (:func:`round_corners`); 0: none.
    """
    p, R, q_ref, f_d = [], [], [], []
    for kind, Q, duration, force in segments:
        k = int(round(duration / dt))
        if kind == "move":
            seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))]
            s, _ = min_jerk(np.arange(k) * dt, 0.0, duration)
            u = s * seg[-1]
            Qs = np.stack([np.interp(u, seg, Q[:, j]) for j in range(Q.shape[1])], axis=1)
            Qs = round_corners(Qs, int(round(corner_time / dt)))
            f = np.full(k, np.nan)
        elif kind == "press":
            Qs = np.broadcast_to(Q[-1], (k, Q.shape[1]))
            f = np.full(k, float(force))
        else:
            raise ValueError(f"segment kind must be 'move' or 'press', got {kind!r}")
        for q in Qs:
            pi, Ri = model.pose(q)
            p.append(pi)
            R.append(Ri)
        q_ref.append(np.array(Qs))
        f_d.append(f)
    p, R = np.array(p), np.array(R)
    v = np.zeros((len(p), 6))
    v[1:-1, :3] = (p[2:] - p[:-2]) / (2 * dt)
    v[1:-1, 3:] = angular_velocity(R, dt)
    return Reference(dt, p, R, v, np.vstack(q_ref), np.concatenate(f_d))


def round_corners(Qs: np.ndarray, width: int) -> np.ndarray:
    """``Qs`` (k, n) averaged over ``width`` samples, the ends held (padded with them).

    A verified path is piecewise linear between its samples: at a corner the velocity of
    the reference jumps, which a compliance with damping on the velocity error turns into a
    torque step of ``K_d Δẋ_d``. The average replaces each corner by a blend of ``width``
    steps (the path moves inward by at most ``|Δq̇| width dt / 8`` there); the ends, at rest
    at a window, are kept. ``width ≤ 1``: ``Qs`` as is.
    """
    if width <= 1 or len(Qs) < 2:
        return Qs
    h = width // 2
    pad = np.vstack([np.repeat(Qs[:1], h + 1, axis=0), Qs,
                     np.repeat(Qs[-1:], width - h, axis=0)])
    c = np.cumsum(pad, axis=0)
    return (c[width:width + len(Qs)] - c[:len(Qs)]) / width


def angular_velocity(R: np.ndarray, dt: float) -> np.ndarray:
    """(N − 2, 3) central-difference angular velocity ω of the rotations ``R`` in Σ_0 [rad/s].

    ``ω_k = rotvec(R_{k+1} R_{k−1}ᵀ) / (2 dt)``: the desired twist's rotation part, which the
    damping on the velocity error, ``K_d (ẋ_d − ẋ)``, needs along a move (with eq. 3's
    ``−K_d ẋ`` it is not used).
    """
    from scipy.spatial.transform import Rotation

    if len(R) < 3:
        return np.zeros((0, 3))
    E = np.einsum("nij,nkj->nik", R[2:], R[:-2])
    return Rotation.from_matrix(E).as_rotvec() / (2 * dt)
