"""Catmull–Rom reference trajectory, arc-length parametrised, with closest-point search.

Thesis §5.8.7 and appendices B–C. Segment i between knots p_i and p_{i+1} is

    Q(t) = ½ [t³ t² t 1] M [p_{i-1} p_i p_{i+1} p_{i+2}]ᵀ,
    M = [[-1, 3, -3, 1], [2, -5, 4, -1], [-1, 0, 1, 0], [0, 2, 0, 0]]   (thesis eq. B.6)

(tension α = ½, eq. B.3; the ½ is the factor the printed matrix leaves out). The auxiliary
end knots, which the thesis does not specify, are the reflections ``p_{-1} = 2p_0 − p_1`` and
``p_n = 2p_{n-1} − p_{n-2}``, so the curve starts and ends at the first and last knot with the
chord's tangent. The arc length ``s = A(t)`` (eq. B.8) is integrated by 5-point
Gauss–Legendre on 32 sub-intervals per segment; then m + 1 knots equally spaced in arc length
``0, l̃, …, m l̃`` (l̃ = L/m) get their parameters ``t̃_j`` and t is linear in s between them
(appendix B.2: an approximately arc-length parametrised curve of m segments), giving
``p_TAR(s), 0 <= s <= L`` (eq. 5.26). The closest point ``ŝ = argmin ξ(s)`` (eqs. 5.27–5.28,
C.1) is found by a coarse search over the m + 1 knots followed by the quadratic minimisation
of eqs. C.2–C.3.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from optdesign.errors import InputError

_GL_X = np.array([-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831,
                  0.9061798459386640])
_GL_W = np.array([0.2369268850561891, 0.4786286704993665, 0.5688888888888889,
                  0.4786286704993665, 0.2369268850561891])


@nb.njit(cache=True)
def curve_eval(ctrl, t):  # pragma: no cover - compiled
    """``Q(t)`` and ``dQ/dt`` of the knot-parametrised curve (thesis eqs. B.4–B.6).

    ``ctrl`` holds ``p_{-1}, p_0 … p_{n-1}, p_n`` (n + 2 rows); ``t`` in [0, n − 1].
    """
    nseg = ctrl.shape[0] - 3
    i = int(math.floor(t))
    if i < 0:
        i = 0
    if i > nseg - 1:
        i = nseg - 1
    u = t - i
    u2 = u * u
    u3 = u2 * u
    b0 = 0.5 * (-u3 + 2.0 * u2 - u)
    b1 = 0.5 * (3.0 * u3 - 5.0 * u2 + 2.0)
    b2 = 0.5 * (-3.0 * u3 + 4.0 * u2 + u)
    b3 = 0.5 * (u3 - u2)
    d0 = 0.5 * (-3.0 * u2 + 4.0 * u - 1.0)
    d1 = 0.5 * (9.0 * u2 - 10.0 * u)
    d2 = 0.5 * (-9.0 * u2 + 8.0 * u + 1.0)
    d3 = 0.5 * (3.0 * u2 - 2.0 * u)
    p = np.empty(3)
    dp = np.empty(3)
    for k in range(3):
        p[k] = b0 * ctrl[i, k] + b1 * ctrl[i + 1, k] + b2 * ctrl[i + 2, k] + b3 * ctrl[i + 3, k]
        dp[k] = d0 * ctrl[i, k] + d1 * ctrl[i + 1, k] + d2 * ctrl[i + 2, k] + d3 * ctrl[i + 3, k]
    return p, dp


@nb.njit(cache=True)
def s_to_t(s, t_knots, L):  # pragma: no cover - compiled
    """Curve parameter t of arc length s (appendix B.2, linear between the m + 1 knots)."""
    m = t_knots.shape[0] - 1
    x = s / L * m
    if x <= 0.0:
        return t_knots[0]
    if x >= m:
        return t_knots[m]
    j = int(math.floor(x))
    f = x - j
    return t_knots[j] + f * (t_knots[j + 1] - t_knots[j])


@nb.njit(cache=True)
def point_tangent(ctrl, t_knots, L, s):  # pragma: no cover - compiled
    """``p_TAR(s)`` (eq. 5.26) and the unit tangent ``l_tan`` (eq. 5.29) at arc length s."""
    t = s_to_t(s, t_knots, L)
    p, dp = curve_eval(ctrl, t)
    n = math.sqrt(dp[0] ** 2 + dp[1] ** 2 + dp[2] ** 2)
    if n > 0:
        dp /= n
    return p, dp


@nb.njit(cache=True)
def _xi(ctrl, t_knots, L, s, x):  # pragma: no cover - compiled
    p, _ = curve_eval(ctrl, s_to_t(s, t_knots, L))
    return (p[0] - x[0]) ** 2 + (p[1] - x[1]) ** 2 + (p[2] - x[2]) ** 2


@nb.njit(cache=True)
def closest_s(ctrl, t_knots, L, x, tol, s_prev=-1.0, window=0.0):  # pragma: no cover
    """ŝ minimising ξ(s) = ‖p_TAR(s) − x‖² on [0, L] (eqs. 5.27–5.28, C.1–C.3).

    Coarse search over the m + 1 arc-length knots (only those within ``window`` of
    ``s_prev`` when both are given: the loop's warm start), then the quadratic minimisation of
    eq. C.3 on three estimates around the best knot; the estimate with the largest ξ is
    dropped at every iteration (appendix C) until the step is below ``tol`` [m].
    """
    m = t_knots.shape[0] - 1
    h = L / m
    best_j = 0
    best = 1e300
    j0, j1 = 0, m
    if s_prev >= 0.0 and window > 0.0:
        j0 = max(0, int((s_prev - window) / h))
        j1 = min(m, int((s_prev + window) / h) + 1)
    for j in range(j0, j1 + 1):
        v = _xi(ctrl, t_knots, L, j * h, x)
        if v < best:
            best = v
            best_j = j
    s1 = max(0.0, (best_j - 1) * h)
    s2 = best_j * h
    s3 = min(L, (best_j + 1) * h)
    if best_j == 0:
        s1, s2, s3 = 0.0, 0.5 * h, h
    elif best_j == m:
        s1, s2, s3 = L - h, L - 0.5 * h, L
    f1 = _xi(ctrl, t_knots, L, s1, x)
    f2 = _xi(ctrl, t_knots, L, s2, x)
    f3 = _xi(ctrl, t_knots, L, s3, x)
    lo = max(0.0, (best_j - 1) * h)
    hi = min(L, (best_j + 1) * h)
    s_best = s2 if f2 <= min(f1, f3) else (s1 if f1 <= f3 else s3)
    f_best = min(f1, min(f2, f3))
    for _ in range(40):
        den = (s2 - s3) * f1 + (s3 - s1) * f2 + (s1 - s2) * f3
        if abs(den) < 1e-300:
            break
        sk = 0.5 * ((s2 * s2 - s3 * s3) * f1 + (s3 * s3 - s1 * s1) * f2
                    + (s1 * s1 - s2 * s2) * f3) / den          # eq. C.3
        sk = min(hi, max(lo, sk))
        fk = _xi(ctrl, t_knots, L, sk, x)
        step = abs(sk - s_best)
        if fk < f_best:
            s_best, f_best = sk, fk
        # drop the estimate with the largest ξ (appendix C)
        if f1 >= f2 and f1 >= f3:
            s1, f1 = sk, fk
        elif f2 >= f1 and f2 >= f3:
            s2, f2 = sk, fk
        else:
            s3, f3 = sk, fk
        if step < tol:
            break
        if s1 == s2 or s2 == s3 or s1 == s3:
            break
    return s_best


class CatmullRomSpline:
    """An arc-length parametrised Catmull–Rom curve through knots (module docstring).

    Attributes:
        knots: The knots p_0 … p_{n-1}, shape (n, 3) [m].
        ctrl: Knots with the reflected auxiliary ends, shape (n + 2, 3).
        t_knots: Parameters t̃_0 … t̃_m of the equal-arc-length knots (appendix B.2).
        length: Total arc length L [m].
    """

    def __init__(self, points, segments: int = 0):
        """Build the curve.

        Args:
            points: Knots, shape (n, 3), n >= 4, consecutive knots distinct [m].
            segments: Number m of equal-arc-length segments; 0 = 8 per knot interval.

        Raises:
            InputError: Fewer than four knots, repeated consecutive knots, bad shape.
        """
        P = np.asarray(points, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3 or not np.isfinite(P).all():
            raise InputError(f"spline knots must be a finite (n, 3) array, got {P.shape}")
        if len(P) < 4:
            raise InputError(f"a Catmull–Rom spline needs at least 4 knots (eq. B.6 uses "
                             f"p_(i-1) … p_(i+2)), got {len(P)}")
        gaps = np.linalg.norm(np.diff(P, axis=0), axis=1)
        if (gaps < 1e-9).any():
            raise InputError(f"spline knots {int(np.argmin(gaps))} and "
                             f"{int(np.argmin(gaps)) + 1} coincide")
        if segments < 0:
            raise InputError(f"segments must be >= 0, got {segments}")
        self.knots = P
        self.ctrl = np.vstack([2 * P[0] - P[1], P, 2 * P[-1] - P[-2]])
        nseg = len(P) - 1
        m = segments or 8 * nseg
        sub = 32
        t_fine = np.linspace(0.0, nseg, nseg * sub + 1)
        ds = np.zeros(len(t_fine) - 1)
        for k in range(len(ds)):
            a, b = t_fine[k], t_fine[k + 1]
            tm, hw = 0.5 * (a + b), 0.5 * (b - a)
            acc = 0.0
            for x, w in zip(_GL_X, _GL_W):
                _, dp = curve_eval(self.ctrl, tm + hw * x)
                acc += w * np.linalg.norm(dp)
            ds[k] = hw * acc                                     # eq. B.8
        s_fine = np.concatenate([[0.0], np.cumsum(ds)])
        self.length = float(s_fine[-1])
        self.t_knots = np.interp(np.linspace(0.0, self.length, m + 1), s_fine, t_fine)

    def point(self, s: float) -> np.ndarray:
        """``p_TAR(s)`` [m] (thesis eq. 5.26); s is clamped to [0, L].

        Args:
            s: Arc length [m].
        """
        return point_tangent(self.ctrl, self.t_knots, self.length, float(s))[0]

    def tangent(self, s: float) -> np.ndarray:
        """Unit tangent ``l_tan`` at arc length s (thesis eq. 5.29).

        Args:
            s: Arc length [m].
        """
        return point_tangent(self.ctrl, self.t_knots, self.length, float(s))[1]

    def closest(self, x, tol: float = 1e-10) -> float:
        """ŝ of the point of the curve closest to x (thesis eqs. 5.27–5.28, C.3).

        Args:
            x: A point [m], shape (3,).
            tol: Stop when the quadratic step is below this [m].
        """
        x = np.asarray(x, dtype=float)
        if x.shape != (3,) or not np.isfinite(x).all():
            raise InputError(f"x must be a finite 3-vector, got {x!r}")
        return float(closest_s(self.ctrl, self.t_knots, self.length, x, tol))
