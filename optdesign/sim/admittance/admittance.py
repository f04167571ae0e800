"""The admittance law with virtual fixtures, errors, boundaries and error compensation.

Thesis (Castillo Cruces 2008) ch. 5, all in the base frame Σ_0:

* pose errors: ``e_p = p_TAR − p_TCP`` (eq. 5.10); ``R_ERR = R_TARᵀ R_TCP`` (eq. 5.11), as a
  quaternion ``φ_ERR = φ̄_TAR φ_TCP`` (eq. 5.12), and ``e_r = φ ε'`` (eq. 5.13). The thesis
  writes ``φ = [cos φ, ε' sin φ]``, which makes φ the *half* angle, but says ``‖e_r‖`` is the
  rotation angle; we use the full angle θ = 2 atan2(‖ε‖, η) (η >= 0, the short way) and the
  sign that makes e_r, like e_p, point *towards* the target: ``e_r = −θ R_TAR ε'`` in Σ_0, so
  that ω = k e_r reduces the error;
* ``e_V = P_V [e_p; e_r]`` (eq. 5.14) and ``δ_U = P_U [e_p; e_r]`` (eq. 5.15);
* boundary along U (eq. 5.16), read as the text describes it: full compliance when the force
  points back towards the target (γ·δ_U > 0) or while ``r_U − ‖δ_U‖ >= μ_U``; a linear fall
  ``(r_U − ‖δ_U‖)/μ_U`` in the transition region; 0 beyond r_U. (The printed second case,
  ``‖δ_U‖/μ_U``, does not vanish at the boundary and is taken as a typo.);
* volumetric boundary across U (eq. 5.17): ``c̃_V = c_V`` outside r_V; ``c_V − [(r_V −
  ‖e_Vp‖)/μ_V]ⁿ (c_V − 1)`` in the transition region while pushing outwards; 1 inside. The
  printed condition ``γ·e_Vp > 0`` is taken to mean "outwards": since e_Vp points inwards we
  test ``γ_p·e_Vp < 0``. Only the position entries of C̃_V are conditioned (the matrix form of
  eq. 5.7), the orientation entries keep c_V;
* the law ``ẋ = Λ C̃_U (P_U + C̃_V P_V) γ`` (eqs. 5.6, 5.18) with diagonal compliances (eq. 5.7).
  The thesis' c ∈ [0, 1] carries an implied unit gain; we make it explicit as
  ``Λ = diag(λ_f I₃, λ_τ I₃)`` [m/(N s), rad/(N m s)];
* manual compensation (eqs. 5.19–5.21): ``D_e = (1 − k_d) P_U γ + k_d ‖γ‖ e_V``,
  ``γ_e = P_U γ`` if ``e_V·γ < 0`` else γ, ``ẋ = Λ C̃_U (P_Ue + C̃_V P_Ve) γ_e``. Like D
  (eq. 5.2), D_e is kept block-diagonal: one column from the force and the position error,
  one from the moment and the orientation error (each with its own ‖γ‖ and its own test of
  eq. 5.21). This is the decoupling of translation and rotation the thesis describes in
  §5.9.2 and §5.10 (an orientation error is compensated only by a moment of the operator);
  a single 6-D column would let a pure push correct the orientation through the mixed-unit
  term ``‖γ‖ e_Vr``;
* autonomous compensation (eq. 5.22): ``ẋ = Λ C̃_U (P_U + C̃_V P_V) γ + k_V e_V``;
* their combination by an error threshold (§5.10): autonomous while ``‖e_Vp‖ <= ε_p`` and
  ``‖e_Vr‖ <= ε_r`` (separate thresholds because the units differ), manual above;
* the reference target's transition (eq. 5.23): ``c̃_U = ‖e_V‖/μ_E`` within μ_E of the target.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from optdesign.errors import InputError
from optdesign.kinematics.rotations import quaternion
from optdesign.sim.admittance.fixtures import projector_u

COMPENSATIONS = ("none", "manual", "autonomous", "combined")
COMP_NONE, COMP_MANUAL, COMP_AUTONOMOUS, COMP_COMBINED = range(4)


@nb.njit(cache=True)
def orientation_error(R_tar, R):  # pragma: no cover - compiled
    """e_r in Σ_0, pointing towards R_TAR (thesis eqs. 5.11–5.13; module docstring)."""
    qe = quaternion(R_tar.T @ R)                               # eqs. 5.11–5.12
    s = math.sqrt(qe[1] ** 2 + qe[2] ** 2 + qe[3] ** 2)
    out = np.zeros(3)
    if s < 1e-15:
        return out
    theta = 2.0 * math.atan2(s, qe[0])                         # eq. 5.13, full angle
    k = np.array([qe[1], qe[2], qe[3]]) / s                    # ε' in the target frame
    return -theta * (R_tar @ k)


@nb.njit(cache=True)
def pose_error(p_tar, R_tar, p, R):  # pragma: no cover - compiled
    """``[e_p; e_r]`` (thesis eqs. 5.10, 5.13), shape (6,)."""
    e = np.empty(6)
    for i in range(3):
        e[i] = p_tar[i] - p[i]
    e[3:] = orientation_error(R_tar, R)
    return e


@nb.njit(cache=True)
def boundary_factor_u(room, toward):  # pragma: no cover - compiled
    """c̃_U / c_U of eq. 5.16 from ``room = r_U − ‖δ_U‖`` (already divided by μ_U).

    Args:
        room: ``(r_U − ‖δ_U‖)/μ_U``.
        toward: Whether the force points back towards the target (γ·δ_U > 0).
    """
    if toward or room >= 1.0:
        return 1.0
    if room <= 0.0:
        return 0.0
    return room


@nb.njit(cache=True)
def volume_factor_v(c_V, dist, r_V, mu_V, n_V, outward):  # pragma: no cover - compiled
    """c̃_V of eq. 5.17 for one component.

    Args:
        c_V: Compliance outside the volume.
        dist: ``‖e_Vp‖`` [m].
        r_V: Boundary [m].
        mu_V: Transition width [m].
        n_V: Exponent n.
        outward: Whether the force pushes away from the fixture (γ_p·e_Vp < 0).
    """
    if dist > r_V:
        return c_V
    if r_V - dist < mu_V and outward:
        return c_V - ((r_V - dist) / mu_V) ** n_V * (c_V - 1.0)
    return 1.0


@nb.njit(cache=True)
def law(gamma, P_U, cU, cV, gain, e_V):  # pragma: no cover - compiled
    """``ẋ = Λ C̃_U (P_U + C̃_V P_V) γ`` (thesis eqs. 5.6, 5.7, 5.18); e_V unused here."""
    g_u = P_U @ gamma
    out = np.empty(6)
    for i in range(6):
        out[i] = gain[i] * cU[i] * (g_u[i] + cV[i] * (gamma[i] - g_u[i]))
    return out


@nb.njit(cache=True)
def compensated_velocity(gamma, P_U, e_V, cU, cV, gain, comp, k_d, k_V, thr_p,
                         thr_r):  # pragma: no cover - compiled
    """Commanded twist ẋ [m/s, rad/s] of one admittance cycle (module docstring).

    Args:
        gamma: Operator force/torque γ = (f, τ) [N, N m] in Σ_0.
        P_U: Projector onto U (eq. 5.3).
        e_V: Error across U (eq. 5.14) [m, rad].
        cU: Diagonal of C̃_U after the boundaries (eqs. 5.16, 5.23).
        cV: Diagonal of C̃_V after the volume condition (eq. 5.17).
        gain: Diagonal of Λ [m/(N s), rad/(N m s)].
        comp: 0 none, 1 manual (eqs. 5.19–5.21), 2 autonomous (eq. 5.22), 3 combined
            (§5.10).
        k_d: Manual gain k_d of eq. 5.19, in (0, 1).
        k_V: Autonomous gain k_V of eq. 5.22 [1/s].
        thr_p: Combined mode: autonomous while ‖e_Vp‖ <= thr_p [m] …
        thr_r: … and ‖e_Vr‖ <= thr_r [rad].

    Returns:
        ``(ẋ, mode)`` with mode the compensation actually applied (0, 1 or 2).
    """
    mode = comp
    if comp == 3:
        ep = math.sqrt(e_V[0] ** 2 + e_V[1] ** 2 + e_V[2] ** 2)
        er = math.sqrt(e_V[3] ** 2 + e_V[4] ** 2 + e_V[5] ** 2)
        mode = 2 if (ep <= thr_p and er <= thr_r) else 1
    if mode == 1:
        g_u = P_U @ gamma
        D_e = np.zeros((6, 2))
        gamma_e = gamma.copy()
        for blk in range(2):                       # position block, orientation block
            o = 3 * blk
            g_norm = math.sqrt(gamma[o] ** 2 + gamma[o + 1] ** 2 + gamma[o + 2] ** 2)
            dot = 0.0
            for i in range(o, o + 3):
                D_e[i, blk] = (1.0 - k_d) * g_u[i] + k_d * g_norm * e_V[i]   # eq. 5.19
                dot += e_V[i] * gamma[i]
            if dot < 0.0:                                                  # eq. 5.21
                for i in range(o, o + 3):
                    gamma_e[i] = g_u[i]
        P_Ue = projector_u(D_e)
        return law(gamma_e, P_Ue, cU, cV, gain, e_V), mode                 # eq. 5.20
    xd = law(gamma, P_U, cU, cV, gain, e_V)
    if mode == 2:
        xd = xd + k_V * e_V                                                # eq. 5.22
    return xd, mode


def check_gains(comp: str, k_d: float, k_V: float, thr_p: float, thr_r: float) -> int:
    """Validate the compensation settings; returns its code.

    Args:
        comp: One of :data:`COMPENSATIONS`.
        k_d: Manual gain, 0 < k_d < 1 (eq. 5.19) when manual compensation may run.
        k_V: Autonomous gain >= 0 [1/s] (eq. 5.22).
        thr_p: Position threshold of the combination [m], > 0 for ``combined``.
        thr_r: Orientation threshold [rad], > 0 for ``combined``.

    Raises:
        InputError: An unknown mode or a gain out of range.
    """
    if comp not in COMPENSATIONS:
        raise InputError(f"compensation {comp!r} is not one of {list(COMPENSATIONS)}")
    code = COMPENSATIONS.index(comp)
    if code in (COMP_MANUAL, COMP_COMBINED) and not (0.0 < k_d < 1.0):
        raise InputError(f"k_d = {k_d!r} must satisfy 0 < k_d < 1 (thesis eq. 5.19)")
    if not (math.isfinite(k_V) and k_V >= 0):
        raise InputError(f"k_V = {k_V!r} must be >= 0 (thesis eq. 5.22)")
    if code == COMP_COMBINED and not (thr_p > 0 and thr_r > 0):
        raise InputError("the combined compensation needs thresholds ε_p > 0 and ε_r > 0")
    return code
