"""The patient's skin as a contact body for the probe: a Kelvin–Voigt layer on the chest.

The chest is paper 001's elliptic cylinder (semi-axes ``a`` lateral, ``b`` vertical, axis
along ``y_S``, top of the ellipse at ``z_S = 0``; ``patient/*.toml``). The probe face is a
spherical cap of radius ``R`` whose lowest point along ``z_p`` is the contact centroid C
(its centre is ``C − R z_p``), so the contact point moves smoothly when the probe tilts.
With ``δ`` the depth of the cap in the chest, measured along the outward surface normal
``n`` at the point of the ellipse nearest to the cap's centre, the skin pushes back with

    F_n = max(0, k δ + c δ̇) n,     F_t = −μ F_n v_t / sqrt(|v_t|² + v_ε²)

(a linear spring-damper normal force and gel-lubricated, velocity-regularised Coulomb
friction on the tangential velocity ``v_t`` of the contact point). The numbers and their
sources are in :class:`SkinModel` and in the scenario files (``studies/sim/*.toml``).
MuJoCo's own soft contact is not used for the skin because its stiffness is an acceleration
gain scaled by the constraint's effective mass, not a stiffness in N/m that a tissue value
can be stated in; the force is applied to the plant as the probe body's external wrench
(``xfrc_applied``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np


@dataclass(frozen=True)
class SkinModel:
    """Kelvin–Voigt skin (module docstring).

    Attributes:
        stiffness: k [N/m]. Default 1000 N/m: a rigid flat punch of radius a = 20 mm on an
            elastic half-space has k = 2 a E/(1 − ν²) (Sneddon, Int. J. Eng. Sci. 3, 1965);
            with E = 20 kPa — the order Krouskop et al. (Ultrasonic Imaging 20, 1998)
            report for fat tissue under small compression (18–24 kPa), the layer under the
            probe on the chest — and ν = 0.49 (nearly incompressible tissue) this is
            1.07 kN/m, i.e. ~12 mm of indentation at paper 001's 12 N.
        damping: c [N s/m]: a relaxation time c/k of 20 ms (an estimate, stated as such).
        friction: μ of gel-lubricated skin (an estimate: ultrasound gel makes it low).
        slip_velocity: v_ε of the friction's regularisation [m/s].
        face_radius: R of the probe's spherical face [m].
    """

    stiffness: float = 1000.0
    damping: float = 20.0
    friction: float = 0.1
    slip_velocity: float = 1e-3
    face_radius: float = 0.02


@dataclass(frozen=True)
class Chest:
    """The elliptic cylinder in Σ_0: Σ_S at ``p_s`` with parallel axes (paper 001 eq. 3).

    Along its axis the chest is taken as unbounded between the torso ends (the probe never
    approaches the end caps in the scenarios; a point beyond them is out of contact).
    """

    a: float
    b: float
    y_range: tuple[float, float]
    p_s: np.ndarray

    @classmethod
    def of(cls, patient, p_s) -> Chest:
        """The chest of ``patient`` with Σ_S at ``p_s`` (Σ_0) [m]."""
        lo, hi = sorted(patient.torso_y_range)
        return cls(patient.semi_axis_lateral, patient.semi_axis_vertical, (lo, hi),
                   np.asarray(p_s, dtype=float).copy())

    def packed(self) -> np.ndarray:
        """``(a, b, y_lo, y_hi, p_s)`` for :func:`skin_kernel`."""
        return np.array([self.a, self.b, *self.y_range, *self.p_s], dtype=float)


def skin_parameters(skin: SkinModel) -> np.ndarray:
    """``(k, c, μ, v_ε, R)`` for :func:`skin_kernel`."""
    return np.array([skin.stiffness, skin.damping, skin.friction, skin.slip_velocity,
                     skin.face_radius], dtype=float)


@nb.njit(cache=True)
def skin_kernel(par, chest, C, xmat, vel, com, out):  # pragma: no cover - compiled
    """The skin's force on the probe (module docstring) into ``out``; returns δ [m].

    Inputs as MuJoCo has them: ``C`` the site position, ``xmat`` its orientation (9,
    row-major; z_p is its third column), ``vel`` its velocity ``(ω, v_C)`` in Σ_0, ``com``
    the centre of mass of the body the force acts on. ``out[0:3]`` the force [N] in Σ_0,
    ``out[3:6]`` its point of application [m] (zero force and ``C`` when not touching),
    ``out[6]`` the push against the probe axis ``−z_pᵀ F`` [N], ``out[7:10]`` the force's
    moment about ``com`` [N m] (with ``out[0:3]``, MuJoCo's ``xfrc_applied`` of the body).
    """
    z_p = np.array([xmat[2], xmat[5], xmat[8]])
    w = vel[0:3]
    v_C = vel[3:6]
    out[6] = 0.0
    out[7] = 0.0
    out[8] = 0.0
    out[9] = 0.0
    k, c, mu, v_eps, R = par[0], par[1], par[2], par[3], par[4]
    a, b = chest[0], chest[1]
    cx = C[0] - R * z_p[0] - chest[4]
    cy = C[1] - R * z_p[1] - chest[5]
    cz = C[2] - R * z_p[2] - chest[6]
    for i in range(3):
        out[i] = 0.0
        out[3 + i] = C[i]
    if cy < chest[2] or cy > chest[3]:
        return 0.0
    x, zz = cx, cz + b  # ellipse centre at (0, −b) in the x-z plane
    if (x / (a + R)) ** 2 + (zz / (b + R)) ** 2 > 1.0:
        return 0.0  # farther than R from the ellipse: no contact
    t = math.atan2(zz * a, x * b)
    for _ in range(8):  # Newton on the parameter of the nearest point of the ellipse
        ct, st = math.cos(t), math.sin(t)
        ex, ez = a * ct - x, b * st - zz
        g = -a * st * ex + b * ct * ez
        h = a * a * st * st + b * b * ct * ct - a * ct * ex - b * st * ez
        if h > 1e-12:
            t -= g / h
    ct, st = math.cos(t), math.sin(t)
    nx, nz = b * ct, a * st
    norm = math.hypot(nx, nz)
    nx, nz = nx / norm, nz / norm
    dist = math.hypot(x - a * ct, zz - b * st)
    if (x / a) ** 2 + (zz / b) ** 2 < 1.0:
        dist = -dist
    depth = R - dist
    if depth <= 0.0:
        return 0.0
    # contact point: the cap's point deepest along −n
    px = C[0] - R * z_p[0] - R * nx
    py = C[1] - R * z_p[1]
    pz = C[2] - R * z_p[2] - R * nz
    rx, ry, rz = px - C[0], py - C[1], pz - C[2]
    vx = v_C[0] + w[1] * rz - w[2] * ry
    vy = v_C[1] + w[2] * rx - w[0] * rz
    vz = v_C[2] + w[0] * ry - w[1] * rx
    vn = nx * vx + nz * vz
    fn = k * depth - c * vn
    if fn < 0.0:
        fn = 0.0
    tx, ty, tz = vx - vn * nx, vy, vz - vn * nz
    scale = -mu * fn / math.sqrt(tx * tx + ty * ty + tz * tz + v_eps * v_eps)
    out[0] = fn * nx + scale * tx
    out[1] = scale * ty
    out[2] = fn * nz + scale * tz
    out[3], out[4], out[5] = px, py, pz
    out[6] = -(z_p[0] * out[0] + z_p[1] * out[1] + z_p[2] * out[2])
    ax, ay, az = px - com[0], py - com[1], pz - com[2]
    out[7] = ay * out[2] - az * out[1]
    out[8] = az * out[0] - ax * out[2]
    out[9] = ax * out[1] - ay * out[0]
    return depth


def contact_force(skin: SkinModel, chest: Chest, C: np.ndarray, z_p: np.ndarray,
                  v_C: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The skin's force on the probe (module docstring), in Σ_0.

    Args:
        skin: The skin's parameters.
        chest: The chest in Σ_0.
        C: Contact centroid [m].
        z_p: Probe axis (unit, Σ_0).
        v_C: Velocity of C [m/s].
        w: Angular velocity of the probe [rad/s].

    Returns:
        ``(force [N], point of application [m], depth δ [m])``; zero force when not touching.
    """
    out = np.empty(10)
    xmat = np.zeros(9)
    xmat[2::3] = z_p
    depth = skin_kernel(skin_parameters(skin), chest.packed(), np.asarray(C, float), xmat,
                        np.r_[np.asarray(w, float), np.asarray(v_C, float)],
                        np.asarray(C, float), out)
    return out[:3].copy(), out[3:].copy(), float(depth)
