"""Signed distance to the chest's elliptic cylinder and to the table plane (SI units).

Chest (patient file, paper 001 §3.1): in Σ_S the cylinder ``(x/a)² + ((z + b)/b)² ≤ 1``
along y_S, a = ``semi_axis_lateral``, b = ``semi_axis_vertical`` (a ≥ b). The proxy takes
it **infinite along y_S** (the FCL model stops at the torso ends, y ∈ [−0.55, 0.05] m):
conservative, and a real patient continues into the neck, head and legs there.

Distance to an ellipse (D. Eberly, "Distance from a point to an ellipse, an ellipsoid, or a
hyperellipsoid", 2013): with ``u = x``, ``v = z + b`` relative to the axis, the nearest point
is ``(a² u/(t + a²), b² v/(t + b²))`` where t is the root of

    F(t) = (a u/(t + a²))² + (b v/(t + b²))² − 1                                  (D1)

on ``t > −b²``. F is convex and decreasing there, so Newton from
``t₀ = max(a|u| − a², b|v| − b²)`` (where F ≥ 0) rises monotonically to the root. Then

    d = t · √(u²/(t + a²)² + v²/(t + b²)²)                                       (D2)

is the signed distance (t > 0 outside, < 0 inside; smooth across the surface, since
``p − p₀ = t (u/(t + a²), v/(t + b²))``). Exact to rounding outside the chest; inside,
far from the surface, (D2) is the distance to the stationary point of largest t (Eberly),
which is the nearest one — the proxy needs only its sign and size there.

Table: the half-space above its top, ``d = z − top_z`` (the box's finite x, y extents are
ignored: conservative).

A cheap lower bound used to skip spheres (never changes a minimum): outside the chest the
gauge ``f = ‖(u/a, v/b)‖`` is Lipschitz with constant 1/b, so ``d ≥ (f − 1)·b``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

#: LLVM fast-math flags without ``nnan``/``ninf`` (the kernels use ±inf as sentinels).
_FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}

#: Newton iterations of (D1): at most this many, stopping when t no longer moves.
MAX_NEWTON = 60


@nb.njit(cache=True, inline="always", fastmath=_FAST)
def _ellipse_root(u: float, v: float, a: float, b: float) -> float:
    """Root t of (D1) on t > −b² by monotone Newton from t₀ (module docstring)."""
    a2, b2 = a * a, b * b
    au, bv = a * abs(u), b * abs(v)
    t = max(au - a2, bv - b2)
    lo = -b2 * (1.0 - 1e-15)
    if t < lo:
        t = lo
    for _ in range(MAX_NEWTON):
        ea = 1.0 / (t + a2)
        eb = 1.0 / (t + b2)
        ra, rb = au * ea, bv * eb
        F = ra * ra + rb * rb - 1.0
        dF = -2.0 * (ra * ra * ea + rb * rb * eb)
        if dF > -1e-300:
            break
        t_new = max(t - F / dF, lo)
        if abs(t_new - t) <= 1e-15 * (abs(t) + b2):
            return t_new
        t = t_new
    return t


@nb.njit(cache=True, inline="always", fastmath=_FAST)
def _ellipse_sd(u: float, v: float, a: float, b: float) -> float:
    """Signed distance (D2) of (u, v) to the ellipse (u/a)² + (v/b)² = 1."""
    t = _ellipse_root(u, v, a, b)
    ea = 1.0 / (t + a * a)
    eb = 1.0 / (t + b * b)
    return t * math.sqrt(u * u * ea * ea + v * v * eb * eb)


@nb.njit(cache=True, fastmath=_FAST)
def _ellipse_root_many(u, v, a, b):
    out = np.empty(u.shape[0])
    for k in range(u.shape[0]):
        out[k] = _ellipse_root(u[k], v[k], a, b)
    return out


def chest_roots(points: np.ndarray, p_s: np.ndarray, a: float, b: float) -> np.ndarray:
    """Roots t of (D1) for points (..., 3) in Σ_0 [m²] (start values of the lifted NLP)."""
    P = np.asarray(points, dtype=float)
    u = np.ascontiguousarray((P[..., 0] - p_s[0]).ravel())
    v = np.ascontiguousarray((P[..., 2] - p_s[2] + b).ravel())
    return _ellipse_root_many(u, v, float(a), float(b)).reshape(P.shape[:-1])


@nb.njit(cache=True, fastmath=_FAST)
def _ellipse_sd_many(u, v, a, b):
    out = np.empty(u.shape[0])
    for k in range(u.shape[0]):
        out[k] = _ellipse_sd(u[k], v[k], a, b)
    return out


def chest_signed_distance(points: np.ndarray, p_s: np.ndarray, a: float, b: float) -> np.ndarray:
    """Signed distance of points to the chest cylinder (D1, D2), infinite along y_S.

    Args:
        points: (..., 3) points in Σ_0 [m].
        p_s: Origin of Σ_S in Σ_0, shape (3,) [m] (paper 001, eq. 3).
        a: Lateral semi-axis [m].
        b: Vertical semi-axis [m], ``b ≤ a``.

    Returns:
        (...) signed distances [m] (negative inside).
    """
    P = np.asarray(points, dtype=float)
    u = (P[..., 0] - p_s[0]).ravel()
    v = (P[..., 2] - p_s[2] + b).ravel()
    return _ellipse_sd_many(np.ascontiguousarray(u), np.ascontiguousarray(v), float(a),
                            float(b)).reshape(P.shape[:-1])


def table_signed_distance(points: np.ndarray, p_s: np.ndarray, top_z: float) -> np.ndarray:
    """Signed height of points above the table top plane ``z_S = top_z`` [m]."""
    P = np.asarray(points, dtype=float)
    return P[..., 2] - p_s[2] - top_z


@nb.njit(cache=True, fastmath=_FAST)
def _centre(F, frame, local, seg_a, seg_b, seg_s, seg_rho, seg_h, seg_cut, radius, i, j,
            n_fixed, c):
    """Centre (into c) and radius of sphere j of configuration i (see :mod:`.spheres`)."""
    if j < n_fixed:
        k = frame[j]
        for r in range(3):
            c[r] = (F[i, k, r, 0] * local[j, 0] + F[i, k, r, 1] * local[j, 1]
                    + F[i, k, r, 2] * local[j, 2] + F[i, k, r, 3])
        return radius[j]
    m = j - n_fixed
    L2 = 0.0
    for r in range(3):
        L2 += (F[i, seg_b[m], r, 3] - F[i, seg_a[m], r, 3]) ** 2
    L = math.sqrt(L2)
    kept = max(L - seg_cut[m], 0.0)
    s = seg_s[m] * kept / L if L > 0.0 else 0.0
    for r in range(3):
        pa, pb = F[i, seg_a[m], r, 3], F[i, seg_b[m], r, 3]
        c[r] = (1.0 - s) * pa + s * pb
    return math.sqrt(seg_rho[m] ** 2 + 0.25 * seg_h[m] ** 2 * kept * kept)


@nb.njit(cache=True, fastmath=_FAST)
def min_margins(F, frame, local, radius, seg_a, seg_b, seg_s, seg_rho, seg_h, seg_cut, req,
                table_on, chest_on, a, b, x_axis, z_axis, z_table, out_min, out_chest,
                out_table):
    """Per configuration, the smallest ``clearance − requirement`` over its spheres.

    Args:
        F: (B, n+3, 4, 4) extended frames (:func:`.spheres.extended_frames`).
        frame: Fixed spheres' frames (:class:`.spheres.SphereModel`).
        local: Their centres in those frames [m].
        radius: Their radii [m].
        seg_a: Interpolated spheres' first frames.
        seg_b: Their second frames.
        seg_s: Their positions along the segment [-].
        seg_rho: Their cylinder radii [m].
        seg_h: Their spacing as a fraction of the covered length [-].
        seg_cut: Length left out at the second end [m].
        req: (S,) required clearance of every sphere, fixed ones first [m].
        table_on: Whether the table counts.
        chest_on: Whether the chest counts.
        a: Chest lateral semi-axis [m].
        b: Chest vertical semi-axis [m].
        x_axis: Chest axis x in Σ_0 [m].
        z_axis: Chest axis z in Σ_0 [m].
        z_table: Table top z in Σ_0 [m].
        out_min: (B,) smallest margin [m] (≥ 0: the configuration meets the requirement).
        out_chest: (B,) smallest sphere clearance to the chest [m].
        out_table: (B,) smallest sphere clearance to the table [m].

    The chest distance (D2) is computed only for spheres whose lower bound ``(f − 1)·b``
    could beat the smallest upper bound ``‖p‖(1 − 1/f)`` (distance to the radial projection
    onto the ellipse) of the configuration, so the minima are exact.
    """
    B = F.shape[0]
    n_fixed = frame.shape[0]
    S = n_fixed + seg_s.shape[0]
    c = np.empty(3)
    lbm = np.empty(S)
    lbc = np.empty(S)
    us = np.empty(S)
    vs = np.empty(S)
    rs = np.empty(S)
    for i in range(B):
        m_best = np.inf
        t_best = np.inf
        ub_m = np.inf
        ub_c = np.inf
        for j in range(S):
            r = _centre(F, frame, local, seg_a, seg_b, seg_s, seg_rho, seg_h, seg_cut, radius,
                        i, j, n_fixed, c)
            rs[j] = r
            if table_on:
                dt = c[2] - z_table - r
                t_best = min(t_best, dt)
                m_best = min(m_best, dt - req[j])
            if chest_on:
                u = c[0] - x_axis
                v = c[2] - z_axis
                us[j], vs[j] = u, v
                f = math.sqrt((u / a) ** 2 + (v / b) ** 2)
                if f > 1.0:
                    lb = (f - 1.0) * b - r
                    ub = math.sqrt(u * u + v * v) * (1.0 - 1.0 / f) - r
                else:
                    lb, ub = -np.inf, 0.0 - r
                lbc[j], lbm[j] = lb, lb - req[j]
                ub_c = min(ub_c, ub)
                ub_m = min(ub_m, ub - req[j])
        c_best = np.inf
        if chest_on:
            for j in range(S):
                if lbc[j] <= ub_c or lbm[j] <= ub_m:
                    dc = _ellipse_sd(us[j], vs[j], a, b) - rs[j]
                    c_best = min(c_best, dc)
                    m_best = min(m_best, dc - req[j])
        out_min[i] = m_best
        out_chest[i] = c_best
        out_table[i] = t_best


@nb.njit(cache=True, fastmath=_FAST)
def self_min(F, frame, local, radius, seg_a, seg_b, seg_s, seg_rho, seg_h, seg_cut, body,
             bp_a, bp_b, bp_start, pj, out):
    """Per configuration, the smallest sphere–sphere distance over the checked pairs.

    Args:
        F: (B, n+3, 4, 4) extended frames (:func:`.spheres.extended_frames`).
        frame: Fixed spheres' frames (:class:`.spheres.SelfModel`).
        local: Their centres in those frames [m].
        radius: Their radii [m].
        seg_a: Segment spheres' first frames.
        seg_b: Their second frames.
        seg_s: Their positions along the segment [-].
        seg_rho: Their cylinder radii [m].
        seg_h: Their piece length as a fraction of the covered length [-].
        seg_cut: Length left out at the second end [m].
        body: (S,) body of every sphere (fixed ones first).
        bp_a: (K,) first body of every checked body pair.
        bp_b: (K,) second body.
        bp_start: (K + 1,) the sphere pairs of body pair k are rows
            ``bp_start[k]:bp_start[k+1]`` of ``pj`` (body-pair major).
        pj: (P, 2) sphere index pairs.
        out: (B,) ``min ‖c_i − c_j‖ − r_i − r_j`` [m] (inf without pairs).

    Exact minimum: each body gets a bounding sphere of its spheres (centroid, farthest
    reach); body pairs are visited in the order of their bounding-sphere distance, and the
    visit stops when that lower bound reaches the best distance found.
    """
    n_fixed = frame.shape[0]
    S = n_fixed + seg_s.shape[0]
    nb_ = 0
    for j in range(S):
        nb_ = max(nb_, body[j] + 1)
    K = bp_a.shape[0]
    C = np.empty((S, 3))
    R = np.empty(S)
    c = np.empty(3)
    BC = np.empty((nb_, 3))
    BR = np.empty(nb_)
    cnt = np.empty(nb_)
    lb = np.empty(K)
    for i in range(F.shape[0]):
        BC[:, :] = 0.0
        BR[:] = 0.0
        cnt[:] = 0.0
        for j in range(S):
            R[j] = _centre(F, frame, local, seg_a, seg_b, seg_s, seg_rho, seg_h, seg_cut,
                           radius, i, j, n_fixed, c)
            C[j, 0], C[j, 1], C[j, 2] = c[0], c[1], c[2]
            k = body[j]
            BC[k, 0] += c[0]
            BC[k, 1] += c[1]
            BC[k, 2] += c[2]
            cnt[k] += 1.0
        for k in range(nb_):
            if cnt[k] > 0:
                BC[k, :] /= cnt[k]
        for j in range(S):
            k = body[j]
            e = math.sqrt((C[j, 0] - BC[k, 0]) ** 2 + (C[j, 1] - BC[k, 1]) ** 2
                          + (C[j, 2] - BC[k, 2]) ** 2) + R[j]
            BR[k] = max(BR[k], e)
        for k in range(K):
            a, b = bp_a[k], bp_b[k]
            lb[k] = (math.sqrt((BC[a, 0] - BC[b, 0]) ** 2 + (BC[a, 1] - BC[b, 1]) ** 2
                               + (BC[a, 2] - BC[b, 2]) ** 2) - BR[a] - BR[b])
        best = np.inf
        for k in np.argsort(lb):
            if lb[k] >= best:
                break
            for m in range(bp_start[k], bp_start[k + 1]):
                a, b = pj[m, 0], pj[m, 1]
                rr = R[a] + R[b]
                dx = C[a, 0] - C[b, 0]
                dy = C[a, 1] - C[b, 1]
                dz = C[a, 2] - C[b, 2]
                d2 = dx * dx + dy * dy + dz * dz
                lim = best + rr   # the square root only where the pair can beat best
                if best == np.inf or (lim > 0.0 and d2 < lim * lim):
                    best = min(best, math.sqrt(d2) - rr)
        out[i] = best
