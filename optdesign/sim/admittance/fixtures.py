"""Virtual fixtures: preferred directions D, projectors P_U / P_V and the classes of §5.8.

Thesis (Castillo Cruces 2008) §5.2: the linear virtual units ``S^l = {l_1 … l_p}`` and the
angular ones ``S^a = {a_1 … a_k}`` (eq. 5.1) form the 6×(p+k) preferred-direction matrix

    D = [[S^l, 0], [0, S^a]]                                   (thesis eq. 5.2)
    P_U = D (Dᵀ D)⁻¹ Dᵀ                                          (thesis eq. 5.3)
    P_V = I − P_U                                                (thesis eq. 5.4)

The thesis defines the virtual units in the TCP frame because its force sensor measures
there; here every direction, force and velocity is expressed in the base frame Σ_0 (a unit
``R_TCPᵀ l`` of the thesis is our ``l``), so D needs no per-cycle rotation.

A :class:`Fixture` carries the target pose ``T_TAR``, the virtual units and the boundary
parameters of §5.5 (``r_U, μ_U`` along U, eq. 5.16; ``r_V, μ_V, n`` across, eq. 5.17). The
class constructors are :func:`reference_target` (§5.8.1), :func:`move_along_axis` (§5.8.2),
:func:`rotate_about_axis` (§5.8.3), :func:`move_along_plane` (§5.8.4),
:func:`rotate_about_two_axes` (§5.8.5), :func:`cylinder` (§5.8.6.1), :func:`cone`
(§5.8.6.2, eqs. 5.24–5.25), :func:`tilt_cone` (ours: the cone applied to the probe axis,
for tele-echography) and :func:`reference_trajectory` (§5.8.7, eqs. 5.26–5.30).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from optdesign.errors import InputError
from optdesign.sim.admittance.spline import CatmullRomSpline

#: Relative singular-value threshold below which a set of virtual units counts as dependent.
RANK_TOL = 1e-9

MODE_STATIC, MODE_CONE, MODE_SPLINE = 0, 1, 2


# ----------------------------------------------------------------------------- projectors
@nb.njit(cache=True)
def projector_u(D):  # pragma: no cover - compiled
    """``P_U = D (Dᵀ D)⁻¹ Dᵀ`` (thesis eq. 5.3) without checks; a zero-column D gives 0.

    Used inside the loop where D_e (eq. 5.19) may vanish (no force, no error): then the
    projector is 0, which is the limit the control law needs (no motion).
    """
    m = D.shape[1]
    P = np.zeros((6, 6))
    if m == 0:
        return P
    G = D.T @ D
    scale = 0.0
    for i in range(m):
        scale = max(scale, G[i, i])
    if scale <= 1e-300:
        return P
    # Gram matrix of dependent columns: drop to the range via the pseudoinverse (SVD)
    U, s, Vt = np.linalg.svd(D, full_matrices=False)
    for i in range(s.shape[0]):
        if s[i] > 1e-12 * s[0]:
            for a in range(6):
                for b in range(6):
                    P[a, b] += U[a, i] * U[b, i]
    return P


def _direction(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise InputError(f"{name} must be a finite 3-vector, got {np.asarray(v)!r}")
    if np.linalg.norm(a) < 1e-12:
        raise InputError(f"{name} is the zero vector: a virtual unit needs a direction")
    return a


def _check_independent(vectors: list[np.ndarray], name: str) -> None:
    if len(vectors) > 3:
        raise InputError(f"{name} has {len(vectors)} vectors; at most 3 can be independent "
                         "in R^3 (thesis eq. 5.1: p, k <= 3)")
    if len(vectors) < 2:
        return
    A = np.array([v / np.linalg.norm(v) for v in vectors]).T
    s = np.linalg.svd(A, compute_uv=False)
    rank = int(np.sum(s > RANK_TOL * s[0]))
    if rank < len(vectors):
        raise InputError(
            f"{name}: the {len(vectors)} directions are linearly dependent (rank {rank} < "
            f"{len(vectors)}; smallest singular value {s[-1]:.3g}); D (thesis eq. 5.2) "
            "would be rank-deficient and (DᵀD)⁻¹ of eq. 5.3 undefined")


def preferred_direction_matrix(S_l=(), S_a=()) -> np.ndarray:
    """The preferred-direction matrix D (thesis eq. 5.2).

    Args:
        S_l: Linear virtual units l_1 … l_p (each a non-zero 3-vector, base frame), p <= 3.
        S_a: Angular virtual units a_1 … a_k (each a non-zero 3-vector, base frame), k <= 3.

    Returns:
        D, shape (6, p + k): the l's in the top rows, the a's in the bottom rows.

    Raises:
        InputError: A zero / non-finite vector, or dependent directions (rank-deficient D).
    """
    L = [_direction(v, f"S_l[{i}]") for i, v in enumerate(S_l)]
    A = [_direction(v, f"S_a[{i}]") for i, v in enumerate(S_a)]
    _check_independent(L, "S_l")
    _check_independent(A, "S_a")
    D = np.zeros((6, len(L) + len(A)))
    for i, v in enumerate(L):
        D[:3, i] = v
    for j, v in enumerate(A):
        D[3:, len(L) + j] = v
    return D


def projectors(D) -> tuple[np.ndarray, np.ndarray]:
    """``(P_U, P_V)`` of a preferred-direction matrix (thesis eqs. 5.3, 5.4).

    ``P_U = D (Dᵀ D)⁻¹ Dᵀ`` is the orthogonal projector onto Ran(D), ``P_V = I − P_U`` onto
    its complement; a D with no columns gives ``P_U = 0``.

    Args:
        D: Shape (6, m), m <= 6, full column rank.

    Raises:
        InputError: Wrong shape, non-finite entries, or dependent columns.
    """
    D = np.asarray(D, dtype=float)
    if D.ndim != 2 or D.shape[0] != 6 or D.shape[1] > 6 or not np.isfinite(D).all():
        raise InputError(f"D must be a finite 6×m matrix with m <= 6, got shape {D.shape}")
    if D.shape[1] == 0:
        return np.zeros((6, 6)), np.eye(6)
    s = np.linalg.svd(D, compute_uv=False)
    if s[0] == 0 or s[-1] < RANK_TOL * s[0]:
        raise InputError(f"D has dependent columns (singular values {np.round(s, 12)}): "
                         "(DᵀD)⁻¹ of thesis eq. 5.3 does not exist")
    P_U = D @ np.linalg.solve(D.T @ D, D.T)
    P_U = 0.5 * (P_U + P_U.T)
    return P_U, np.eye(6) - P_U


def compliance(c, name: str = "c") -> np.ndarray:
    """A compliance coefficient as the diagonal of C (thesis eq. 5.7), shape (6,).

    Args:
        c: A scalar (eq. 5.6: the same for every Cartesian component) or 6 values
            ``(c_x, c_y, c_z, c_α, c_β, c_φ)`` (eq. 5.7), each in [0, 1].
        name: The coefficient's name in error messages.

    Raises:
        InputError: A value outside [0, 1], non-finite, or the wrong count.
    """
    a = np.asarray(c, dtype=float)
    a = np.full(6, float(a)) if a.ndim == 0 else a
    if a.shape != (6,) or not np.isfinite(a).all() or (a < 0).any() or (a > 1).any():
        raise InputError(f"{name} must be a scalar or 6 values in [0, 1], got {c!r}")
    return a


def check_boundary(r: float, mu: float, what: str) -> tuple[float, float]:
    """Validate a boundary ``r`` with its transition width ``μ``: ``0 < μ < r`` (eqs. 5.16–5.17).

    ``r = inf`` means no boundary (μ is then ignored).

    Args:
        r: Boundary magnitude (m or rad).
        mu: Width of the transition region (same unit).
        what: ``"U"`` or ``"V"`` (the subspace), for the message.

    Raises:
        InputError: ``μ >= r``, ``μ <= 0`` or ``r <= 0``.
    """
    r, mu = float(r), float(mu)
    if math.isinf(r) and r > 0:
        return r, mu if math.isfinite(mu) and mu > 0 else 1.0
    if not (math.isfinite(r) and r > 0):
        raise InputError(f"boundary r_{what} = {r!r} must be positive (or inf for none)")
    if not (math.isfinite(mu) and 0 < mu < r):
        raise InputError(f"boundary transition μ_{what} = {mu!r} must satisfy 0 < μ_{what} < "
                         f"r_{what} = {r!r} (thesis eqs. 5.16–5.17)")
    return r, mu


def _rotation(R) -> np.ndarray:
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.isfinite(R).all():
        raise InputError(f"R_TAR must be a finite 3×3 rotation, got shape {R.shape}")
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise InputError("R_TAR is not a rotation matrix (RᵀR != I or det < 0)")
    return R


def _point(p, name: str = "p_TAR") -> np.ndarray:
    p = np.asarray(p, dtype=float)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise InputError(f"{name} must be a finite 3-vector, got {p!r}")
    return p


# ----------------------------------------------------------------------------- fixtures
@dataclass(frozen=True, eq=False)
class Fixture:
    """A virtual fixture (thesis §5.8): target pose, virtual units and boundaries.

    Attributes:
        kind: The class (``target``, ``axis``, ``rotation``, ``plane``, ``two_axes``,
            ``cylinder``, ``cone``, ``tilt_cone``, ``trajectory``).
        p_tar: Target position p_TAR [m], shape (3,) (for a trajectory, its start).
        R_tar: Target orientation R_TAR, shape (3, 3).
        S_l: Linear virtual units (base frame).
        S_a: Angular virtual units (base frame).
        r_U, mu_U: Boundary along U and its transition (eq. 5.16) [m or rad]; inf = none.
        r_V, mu_V, n_V: Volumetric boundary across U on the position error and its
            transition and exponent (eq. 5.17) [m]; inf = no volume.
        mu_E: Transition near the target of the reference-target class (eq. 5.23) [m]; 0 =
            not used.
        cone_axis, cone_half_angle: Axis l_1 and half-angle φ of a cone (eq. 5.24) [rad].
        spline: The reference trajectory (eq. 5.26) of a ``trajectory`` fixture.
    """

    kind: str
    p_tar: np.ndarray
    R_tar: np.ndarray
    S_l: tuple = ()
    S_a: tuple = ()
    r_U: float = math.inf
    mu_U: float = 1.0
    r_V: float = math.inf
    mu_V: float = 1.0
    n_V: float = 1.0
    mu_E: float = 0.0
    cone_axis: np.ndarray = field(default_factory=lambda: np.zeros(3))
    cone_half_angle: float = 0.0
    spline: CatmullRomSpline | None = None

    @property
    def D(self) -> np.ndarray:
        """The preferred-direction matrix (thesis eq. 5.2), shape (6, p + k)."""
        return preferred_direction_matrix(self.S_l, self.S_a)

    def projectors(self) -> tuple[np.ndarray, np.ndarray]:
        """``(P_U, P_V)`` of the fixture's D (thesis eqs. 5.3–5.4)."""
        return projectors(self.D)

    @property
    def mode(self) -> int:
        """How the loop updates the fixture: static, cone (eq. 5.25) or spline (eq. 5.29)."""
        return {"cone": MODE_CONE, "trajectory": MODE_SPLINE}.get(self.kind, MODE_STATIC)

    def intent(self) -> tuple[np.ndarray, bool]:
        """The operator's intended direction: the first virtual unit, and whether a torque.

        A fixture with linear units is driven by a force along l_1 (a trajectory: along its
        tangent, updated in the loop), one with angular units only by a moment about a_1, a
        target or cone by a force along the axis towards/along the target.
        """
        if self.S_l:
            v = np.asarray(self.S_l[0], float)
            return v / np.linalg.norm(v), False
        if self.S_a:
            v = np.asarray(self.S_a[0], float)
            return v / np.linalg.norm(v), True
        if self.kind == "cone":
            return self.cone_axis / np.linalg.norm(self.cone_axis), False
        return np.array([1.0, 0.0, 0.0]), False


def _fixture(kind, p, R, S_l=(), S_a=(), r_U=math.inf, mu_U=1.0, r_V=math.inf, mu_V=1.0,
             n_V=1.0, **kw) -> Fixture:
    p, R = _point(p), _rotation(R)
    r_U, mu_U = check_boundary(r_U, mu_U, "U")
    r_V, mu_V = check_boundary(r_V, mu_V, "V")
    if not (math.isfinite(n_V) and n_V > 0):
        raise InputError(f"exponent n of eq. 5.17 must be positive, got {n_V!r}")
    S_l = tuple(_direction(v, f"S_l[{i}]") for i, v in enumerate(S_l))
    S_a = tuple(_direction(v, f"S_a[{i}]") for i, v in enumerate(S_a))
    preferred_direction_matrix(S_l, S_a)  # checks independence
    return Fixture(kind, p, R, S_l, S_a, r_U, mu_U, r_V, mu_V, float(n_V), **kw)


def reference_target(p_tar, R_tar, mu_E: float = 0.0) -> Fixture:
    """Reach and hold a target pose: ``S^l = S^a = {0}`` (thesis §5.8.1, eq. 5.23).

    Args:
        p_tar: Target position [m].
        R_tar: Target orientation.
        mu_E: Transition radius of eq. 5.23 around the target [m] (0: no transition).
    """
    if not (math.isfinite(mu_E) and mu_E >= 0):
        raise InputError(f"μ_E must be >= 0, got {mu_E!r}")
    return _fixture("target", p_tar, R_tar, mu_E=float(mu_E))


def move_along_axis(p_tar, R_tar, l1, r_U: float = math.inf, mu_U: float = 1.0) -> Fixture:
    """Move along the line through p_TAR with direction l_1 (thesis §5.8.2).

    Args:
        p_tar: A point of the line, the fixture's origin [m].
        R_tar: Orientation to hold.
        l1: Direction of the line (base frame).
        r_U: Half-length of the allowed segment ``‖δ_U‖ <= r_U`` [m] (eq. 5.16).
        mu_U: Transition width before the segment's ends [m].
    """
    return _fixture("axis", p_tar, R_tar, S_l=(l1,), r_U=r_U, mu_U=mu_U)


def rotate_about_axis(p_tar, R_tar, a1, r_U: float = math.inf, mu_U: float = 1.0) -> Fixture:
    """Rotate about the axis a_1 through p_TAR, holding the position (thesis §5.8.3).

    Args:
        p_tar: The pivot [m].
        R_tar: Reference orientation (rotation angle 0).
        a1: Axis of rotation (base frame).
        r_U: Largest rotation from R_TAR [rad] (eq. 5.16).
        mu_U: Transition width [rad].
    """
    return _fixture("rotation", p_tar, R_tar, S_a=(a1,), r_U=r_U, mu_U=mu_U)


def move_along_plane(p_tar, R_tar, l1, l2, r_U: float = math.inf,
                     mu_U: float = 1.0) -> Fixture:
    """Move in the plane through p_TAR spanned by l_1, l_2 (thesis §5.8.4).

    Args:
        p_tar: Origin of the plane [m].
        R_tar: Orientation to hold.
        l1: First direction in the plane (base frame).
        l2: Second direction, independent of l1.
        r_U: Radius of the allowed disc [m] (eq. 5.16).
        mu_U: Transition width [m].
    """
    return _fixture("plane", p_tar, R_tar, S_l=(l1, l2), r_U=r_U, mu_U=mu_U)


def rotate_about_two_axes(p_tar, R_tar, a1, a2, r_U: float = math.inf,
                          mu_U: float = 1.0) -> Fixture:
    """Rotate about two independent axes through p_TAR (thesis §5.8.5).

    Args:
        p_tar: The pivot [m].
        R_tar: Reference orientation.
        a1: First axis (base frame).
        a2: Second axis, independent of a1.
        r_U: Largest rotation ``‖δ_Ur‖`` [rad] (eq. 5.16).
        mu_U: Transition width [rad].
    """
    return _fixture("two_axes", p_tar, R_tar, S_a=(a1, a2), r_U=r_U, mu_U=mu_U)


def cylinder(p_tar, R_tar, l1, r_U: float, mu_U: float, r_V: float, mu_V: float,
             n_V: float = 1.0) -> Fixture:
    """A virtual cylinder of radius r_V and half-length r_U about a line (thesis §5.8.6.1).

    Inside, the TCP moves freely (c̃_V = 1, eq. 5.17); towards the periphery the compliance
    across the axis falls to c_V over μ_V, towards the bases to 0 over μ_U (eq. 5.16).

    Args:
        p_tar: Centre of the cylinder [m].
        R_tar: Orientation to hold.
        l1: Axis direction (base frame).
        r_U: Half-length [m].
        mu_U: Transition before the bases [m].
        r_V: Radius [m].
        mu_V: Transition before the periphery [m].
        n_V: Exponent n of eq. 5.17.
    """
    return _fixture("cylinder", p_tar, R_tar, S_l=(l1,), r_U=r_U, mu_U=mu_U, r_V=r_V,
                    mu_V=mu_V, n_V=n_V)


def cone(p_tar, R_tar, l1, half_angle: float, mu_V: float, n_V: float = 1.0,
         r_U: float = math.inf, mu_U: float = 1.0) -> Fixture:
    """A virtual cone with apex p_TAR opening along +l_1 (thesis §5.8.6.2, eqs. 5.24–5.25).

    The radius ``r_V = ‖δ_Up‖ tan φ`` grows with the distance along the axis (eq. 5.24; 0 on
    the wrong side of the apex) and c̃_V of eq. 5.17 keeps the TCP inside; the driving
    projectors use ``S^l = {e_p}`` (towards the apex, eq. 5.25).

    Args:
        p_tar: The apex [m].
        R_tar: Orientation to hold.
        l1: Cone axis (base frame); the cone is on the side ``(p − p_TAR)·l_1 >= 0``.
        half_angle: Opening half-angle φ [rad], in (0, π/2).
        mu_V: Transition width before the mantle [m].
        n_V: Exponent n of eq. 5.17.
        r_U: Largest distance from the apex along the axis [m] (eq. 5.16).
        mu_U: Its transition [m].
    """
    if not (0 < half_angle < math.pi / 2):
        raise InputError(f"cone half-angle φ = {half_angle!r} rad must be in (0, π/2)")
    if not (math.isfinite(mu_V) and mu_V > 0):
        raise InputError(f"cone transition μ_V = {mu_V!r} must be positive")
    a = _direction(l1, "cone axis l1")
    r_U, mu_U = check_boundary(r_U, mu_U, "U")
    return Fixture("cone", _point(p_tar), _rotation(R_tar), (a,), (), r_U, mu_U, math.inf,
                   float(mu_V), float(n_V), cone_axis=a / np.linalg.norm(a),
                   cone_half_angle=float(half_angle))


def tilt_cone(p_tar, R_tar, axis, half_angle: float, mu: float) -> Fixture:
    """A cone of allowed probe tilt about ``axis``, pivoting at p_TAR (ours, for §5.8.6.2).

    The probe axis may tilt away from ``axis`` by at most φ, about any direction normal to
    it: a two-axes rotation fixture (§5.8.5) with ``S^a = {a_1, a_2} ⊥ axis``, the position
    held at the pivot, and the boundary of eq. 5.16 on ``‖δ_Ur‖`` (the tilt angle) with
    ``r_U = φ``. The thesis' cone (eq. 5.24) bounds a position; this is the same boundary on
    the orientation, which is what a probe at an acoustic window needs.

    Args:
        p_tar: The pivot (the contact point at the window) [m].
        R_tar: Reference orientation; its z axis need not be ``axis``.
        axis: Direction the probe may tilt about (base frame).
        half_angle: φ [rad], in (0, π/2).
        mu: Transition width before the boundary [rad], 0 < μ < φ.
    """
    a = _direction(axis, "tilt-cone axis")
    a = a / np.linalg.norm(a)
    if not (0 < half_angle < math.pi / 2):
        raise InputError(f"tilt-cone half-angle φ = {half_angle!r} rad must be in (0, π/2)")
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a1 = np.cross(a, helper)
    a1 /= np.linalg.norm(a1)
    a2 = np.cross(a, a1)
    f = _fixture("tilt_cone", p_tar, R_tar, S_a=(a1, a2), r_U=half_angle, mu_U=mu,
                 cone_axis=a, cone_half_angle=float(half_angle))
    return f


def reference_trajectory(points, R_tar, mu_U: float = 0.005, segments: int = 0) -> Fixture:
    """Follow a Catmull–Rom spline through ``points`` (thesis §5.8.7, eqs. 5.26–5.30).

    The target is the closest point ``p_TAR(ŝ)`` of the curve (eq. 5.27), the preferred
    direction its tangent (eq. 5.29), the orientation is held at R_TAR. The ends of the
    curve are boundaries (eq. 5.16 along the arc, transition μ_U).

    Args:
        points: Knots, shape (n, 3), n >= 4 [m].
        R_tar: Orientation to hold.
        mu_U: Transition before the ends of the curve [m].
        segments: Number m of arc-length segments (appendix B.2); 0 = 8 per knot interval.
    """
    spl = CatmullRomSpline(points, segments=segments)
    if not (math.isfinite(mu_U) and 0 < mu_U < spl.length / 2):
        raise InputError(f"μ_U = {mu_U!r} must satisfy 0 < μ_U < L/2 = {spl.length / 2:.4g}")
    p0 = spl.point(0.0)
    t0 = spl.tangent(0.0)
    return Fixture("trajectory", p0, _rotation(R_tar), (t0,), (), spl.length, float(mu_U),
                   spline=spl)
