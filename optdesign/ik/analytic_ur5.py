"""Closed-form inverse kinematics of the UR5 (all eight branches), vectorised with NumPy.

Kinematic model: the *standard* Denavit–Hartenberg table of paper 001 Table 1,
``A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`` with zero joint offsets::

    i   a_i   α_i    d_i
    1   0     +π/2   d1  (0.0895)
    2   a2    0      0   (a2 = -0.4250)
    3   a3    0      0   (a3 = -0.3922)
    4   0     +π/2   d4  (0.1091)
    5   0     -π/2   d5  (0.0946)
    6   0     0      d6  (0.0823 on the UR5; a design variable in [0.05, 0.30] elsewhere)

``T06 = A_1 A_2 ... A_6`` is the pose of DH frame 6 in DH frame 0. All the lengths are
arguments, so the same code serves the stock arm and variants with another ``d6``.

Source of the closed form: K. P. Hawkins, "Analytic Inverse Kinematics for the Universal
Robots UR-5/UR-10 Arms", Georgia Institute of Technology technical report, 2013; same
derivation in R. S. Andersen, "Kinematics of a UR5", Aalborg University, 2018. With
``x6, y6, z6, p`` the columns of ``T06`` and ``z1 = (sin θ1, -cos θ1, 0)`` the (common) axis
of joints 2, 3 and 4:

* θ1 — the wrist centre ``p05 = p - d6 z6`` satisfies ``z1 · p05 = d4``, so with
  ``ψ = atan2(p05_y, p05_x)`` and ``r = |p05_xy|``: ``θ1 = ψ + π/2 ± acos(d4 / r)``.
* θ5 — ``z1 · z6 = cos θ5`` and ``(z1 · x6, z1 · y6) = (sin θ5 cos θ6, -sin θ5 sin θ6)``.
  Hawkins/Andersen take ``cos θ5 = (z1 · p - d4) / d6``, which is the same number for a
  consistent pose; here θ5 = atan2(±|sin θ5|, z1 · z6) with
  ``|sin θ5| = hypot(z1 · x6, z1 · y6)``, which stays accurate near ``θ5 = 0, π`` where an
  ``acos`` would lose half the digits.
* θ6 — ``θ6 = atan2(-(z1 · y6) / sin θ5, (z1 · x6) / sin θ5)``.
* θ2, θ3, θ4 — the planar 2R problem of joints 2, 3 for the origin of frame 4
  (``p04 = p05 - d5 z4``, ``z4 = -(sin θ6 x6 + cos θ6 y6)``) written in frame 1, then
  ``θ4 = θ234 - θ2 - θ3`` with θ234 read from ``x4 = cos θ5 (cos θ6 x6 - sin θ6 y6)
  - sin θ5 z6``.

Branch order (index ``b = 4 i_shoulder + 2 i_wrist + i_elbow``, see :data:`BRANCH_SIGNS`):

* ``i_shoulder = 0``: ``θ1 = ψ + π/2 + acos(d4 / r)``; ``1``: ``ψ + π/2 - acos(d4 / r)``
  (Hawkins' shoulder "left"/"right": the offset ``d4`` lies on either side of the vertical
  plane through the base axis and the wrist centre).
* ``i_wrist = 0``: ``sin θ5 ≥ 0`` (θ5 in [0, π]); ``1``: ``sin θ5 ≤ 0`` (wrist "up"/"down"
  flip; θ6 differs by π between the two).
* ``i_elbow = 0``: ``θ3 ≥ 0``; ``1``: ``θ3 ≤ 0`` (elbow "up"/"down"; which one is
  geometrically "up" depends on the shoulder branch).

Conventions at the boundaries of the workspace and at singularities:

* A branch is *invalid* (``valid = False``, its angles NaN) when its shoulder or elbow
  equation has no real solution: ``r < |d4|`` (wrist centre inside the cylinder of radius
  ``d4`` about the base axis) or ``|cos θ3| > 1`` (frame-4 origin out of reach of links 2, 3).
  A violation up to ``reach_tol`` is treated as the boundary case (argument clipped to ±1).
* Shoulder (``r = |d4|``) and elbow (``sin θ3 = 0``) boundary cases are *valid*; their two
  sub-branches coincide and are returned twice.
* Wrist singularity (``|sin θ5| < wrist_tol``, i.e. joint 6 parallel to joints 2–4): only
  ``θ6 + ε θ234`` is determined. The convention is ``θ6 = 0``; joints 2–4 then absorb the
  rest. The branch stays valid whenever that choice leaves the frame-4 origin reachable
  (checked like any other branch), and it reproduces the target through FK.
* All returned angles are wrapped to (−π, π].

Joint limits: the UR5 allows ±2π on every joint, so every branch angle has two (three when it
is exactly 0) representatives ``θ + 2πk`` within the limits. :func:`wrap_to_limits` and
:func:`expand_equivalents` enumerate them. They matter for joint-space paths (continuity,
distance between configurations), *not* for pose-dependent quantities such as a
manipulability/conditioning index, which depend on ``q`` only modulo 2π: for those the eight
wrapped branches are enough.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BRANCH_SIGNS",
    "UR5_PAPER_DH",
    "expand_equivalents",
    "ur5_fk",
    "ur5_ik",
    "wrap_angle",
    "wrap_to_limits",
]

TWO_PI = 2.0 * np.pi

#: DH lengths of paper 001 Table 1 (m), as keyword arguments of :func:`ur5_ik` / :func:`ur5_fk`.
UR5_PAPER_DH = {
    "d1": 0.0895,
    "a2": -0.4250,
    "a3": -0.3922,
    "d4": 0.1091,
    "d5": 0.0946,
    "d6": 0.0823,
}

#: Signs ``(shoulder, wrist, elbow)`` of the eight branches, in the order of :func:`ur5_ik`:
#: row ``b`` = ``(±acos term of θ1, sign of sin θ5, sign of θ3)``.
BRANCH_SIGNS = np.array(
    [(s, w, e) for s in (1, -1) for w in (1, -1) for e in (1, -1)], dtype=np.int8
)
BRANCH_SIGNS.setflags(write=False)

# (cos α_i, sin α_i) of the six rows, exact (α ∈ {0, ±π/2}).
_ALPHA_CS = ((0.0, 1.0), (1.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (1.0, 0.0))


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Wrap angles to (−π, π].

    Args:
        theta: Angles (rad), any shape.

    Returns:
        Array of the same shape with values in (−π, π]; NaN stays NaN.
    """
    theta = np.asarray(theta, dtype=float)
    return np.pi - np.mod(np.pi - theta, TWO_PI)


def largest_joint_change(a: np.ndarray, b: np.ndarray) -> float:
    """Largest joint difference between two configurations, angles wrapped to (−π, π]."""
    return float(np.max(np.abs(wrap_angle(np.asarray(a, float) - np.asarray(b, float)))))


def _dh(theta: np.ndarray, d: float, a: float, ca: float, sa: float) -> np.ndarray:
    """Standard-DH link transforms ``Rz(θ) Tz(d) Tx(a) Rx(α)``, shape ``theta.shape + (4, 4)``."""
    ct, st = np.cos(theta), np.sin(theta)
    A = np.zeros(theta.shape + (4, 4))
    A[..., 0, 0] = ct
    A[..., 0, 1] = -st * ca
    A[..., 0, 2] = st * sa
    A[..., 0, 3] = a * ct
    A[..., 1, 0] = st
    A[..., 1, 1] = ct * ca
    A[..., 1, 2] = -ct * sa
    A[..., 1, 3] = a * st
    A[..., 2, 1] = sa
    A[..., 2, 2] = ca
    A[..., 2, 3] = d
    A[..., 3, 3] = 1.0
    return A


def ur5_fk(
    q: np.ndarray, d1: float, a2: float, a3: float, d4: float, d5: float, d6: float
) -> np.ndarray:
    """Standard-DH forward kinematics of the UR5 (pose of DH frame 6 in DH frame 0).

    Args:
        q: Joint angles (rad), shape ``(..., 6)``; NaN rows give NaN poses.
        d1: Row-1 offset ``d1`` (m).
        a2: Row-2 length ``a2`` (m, negative on the UR5).
        a3: Row-3 length ``a3`` (m, negative on the UR5).
        d4: Row-4 offset ``d4`` (m).
        d5: Row-5 offset ``d5`` (m).
        d6: Row-6 offset ``d6`` (m).

    Returns:
        ``T06`` of shape ``(..., 4, 4)``.

    Raises:
        ValueError: If the last axis of ``q`` is not 6.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim < 1 or q.shape[-1] != 6:
        raise ValueError(f"q must have shape (..., 6), got {q.shape}")
    ds = (d1, 0.0, 0.0, d4, d5, d6)
    as_ = (0.0, a2, a3, 0.0, 0.0, 0.0)
    T = _dh(q[..., 0], ds[0], as_[0], *_ALPHA_CS[0])
    for i in range(1, 6):
        T = T @ _dh(q[..., i], ds[i], as_[i], *_ALPHA_CS[i])
    return T


def flatten_poses(T06) -> tuple[np.ndarray, tuple]:
    """``(T (n, 4, 4), lead shape)`` of a pose or a batch of poses ``(..., 4, 4)``.

    Raises:
        ValueError: If ``T06`` does not have shape ``(..., 4, 4)``.
    """
    T = np.asarray(T06, dtype=float)
    if T.ndim < 2 or T.shape[-2:] != (4, 4):
        raise ValueError(f"T06 must have shape (4, 4) or (..., 4, 4), got {T.shape}")
    return T.reshape(-1, 4, 4), T.shape[:-2]


def ur5_ik(
    T06: np.ndarray,
    d1: float,
    a2: float,
    a3: float,
    d4: float,
    d5: float,
    d6: float,
    *,
    wrist_tol: float = 1e-10,
    reach_tol: float = 1e-10,
) -> tuple[np.ndarray, np.ndarray]:
    """All eight closed-form inverse-kinematics branches of the UR5 (Hawkins 2013).

    The computation is elementwise over the targets (no Python loop over them); see the
    module docstring for the formulas, the branch order and the singular-case conventions.

    Args:
        T06: Target pose(s) of DH frame 6 in DH frame 0, shape ``(4, 4)`` or ``(..., 4, 4)``
            (typically ``(N, 4, 4)``). Only the rotation block and the position are read; the
            rotation is assumed orthonormal.
        d1: Row-1 offset ``d1`` (m).
        a2: Row-2 length ``a2`` (m, negative on the UR5).
        a3: Row-3 length ``a3`` (m, negative on the UR5).
        d4: Row-4 offset ``d4`` (m).
        d5: Row-5 offset ``d5`` (m).
        d6: Row-6 offset ``d6`` (m).
        wrist_tol: ``|sin θ5|`` below which a branch is wrist-singular and gets ``θ6 = 0``.
        reach_tol: Tolerance on ``|d4 / r| ≤ 1`` and ``|cos θ3| ≤ 1`` (boundary cases are
            clipped to ±1 and stay valid).

    Returns:
        ``(q, valid)``: ``q`` of shape ``(..., 8, 6)`` (``(8, 6)`` for one target), angles in
        (−π, π], branch ``b = 4 i_shoulder + 2 i_wrist + i_elbow`` (:data:`BRANCH_SIGNS`);
        ``valid`` boolean of shape ``(..., 8)``. Invalid branches hold NaN.

    Raises:
        ValueError: If ``T06`` does not have shape ``(..., 4, 4)``.
    """
    T, lead = flatten_poses(T06)
    n = T.shape[0]

    # Components as (n, 1, 1, 1) so that they broadcast against the branch axes
    # (shoulder, wrist, elbow) = axes 1, 2, 3.
    def comp(i: int, j: int) -> np.ndarray:
        return T[:, i, j].reshape(n, 1, 1, 1)

    xx, xy, xz = comp(0, 0), comp(1, 0), comp(2, 0)
    yx, yy, yz = comp(0, 1), comp(1, 1), comp(2, 1)
    zx, zy, zz = comp(0, 2), comp(1, 2), comp(2, 2)
    px, py, pz = comp(0, 3), comp(1, 3), comp(2, 3)

    sgn_s = np.array([1.0, -1.0]).reshape(1, 2, 1, 1)
    sgn_w = np.array([1.0, -1.0]).reshape(1, 1, 2, 1)
    sgn_e = np.array([1.0, -1.0]).reshape(1, 1, 1, 2)

    with np.errstate(divide="ignore", invalid="ignore"):
        # --- θ1: wrist centre p05 = p - d6 z6, z1 · p05 = d4.
        wx, wy, wz = px - d6 * zx, py - d6 * zy, pz - d6 * zz
        r = np.hypot(wx, wy)
        ratio = d4 / r
        ok_shoulder = np.abs(ratio) <= 1.0 + reach_tol
        th1 = np.arctan2(wy, wx) + 0.5 * np.pi + sgn_s * np.arccos(np.clip(ratio, -1.0, 1.0))
        s1, c1 = np.sin(th1), np.cos(th1)

        # --- θ5, θ6 from z1 · (x6, y6, z6), z1 = (s1, -c1, 0).
        u = xx * s1 - xy * c1  # sin θ5 cos θ6
        v = yx * s1 - yy * c1  # -sin θ5 sin θ6
        c5 = zx * s1 - zy * c1
        s5abs = np.hypot(u, v)
        s5 = sgn_w * s5abs
        th5 = np.arctan2(s5, c5)
        singular = s5abs < wrist_tol
        th6 = np.where(singular, 0.0, np.arctan2(-sgn_w * v, sgn_w * u))
        # Use the cosine implied by the chosen angle (exact sin²+cos² = 1).
        c5, s5 = np.cos(th5), np.sin(th5)
        s6, c6 = np.sin(th6), np.cos(th6)

        # --- frame 4: z4 = -(s6 x6 + c6 y6), x4 = c5 (c6 x6 - s6 y6) - s5 z6.
        z4x, z4y, z4z = -(s6 * xx + c6 * yx), -(s6 * xy + c6 * yy), -(s6 * xz + c6 * yz)
        x4x = c5 * (c6 * xx - s6 * yx) - s5 * zx
        x4y = c5 * (c6 * xy - s6 * yy) - s5 * zy
        x4z = c5 * (c6 * xz - s6 * yz) - s5 * zz
        ox, oy, oz = wx - d5 * z4x, wy - d5 * z4y, wz - d5 * z4z

        # In frame 1: x1 = (c1, s1, 0), y1 = (0, 0, 1), origin (0, 0, d1).
        X = c1 * ox + s1 * oy
        Y = oz - d1
        th234 = np.arctan2(x4z, c1 * x4x + s1 * x4y)

        # --- planar 2R: (X, Y) = R(θ2) (a2 + a3 c3, a3 s3).
        c3 = (X * X + Y * Y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
        ok_elbow = np.abs(c3) <= 1.0 + reach_tol
        th3 = sgn_e * np.arccos(np.clip(c3, -1.0, 1.0))
        th2 = np.arctan2(Y, X) - np.arctan2(a3 * np.sin(th3), a2 + a3 * np.cos(th3))
        th4 = th234 - th2 - th3

    shape = (n, 2, 2, 2)
    qs = np.stack([np.broadcast_to(t, shape) for t in (th1, th2, th3, th4, th5, th6)], axis=-1)
    qs = wrap_angle(qs.reshape(n, 8, 6))
    valid = np.broadcast_to(ok_shoulder & ok_elbow, shape).reshape(n, 8)
    valid = valid & np.isfinite(qs).all(axis=-1)
    qs[~valid] = np.nan
    return qs.reshape(lead + (8, 6)), valid.reshape(lead + (8,))


def wrap_to_limits(
    theta: np.ndarray, lower: np.ndarray | float, upper: np.ndarray | float, *, tol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray]:
    """All 2π-equivalent copies ``θ + 2πk`` of angles that lie within joint limits.

    Args:
        theta: Angles (rad), any shape.
        lower: Lower limit(s), broadcastable to ``theta``.
        upper: Upper limit(s), broadcastable to ``theta``.
        tol: Copies outside ``[lower, upper]`` by at most ``tol`` are accepted and clipped
            onto the limit.

    Returns:
        ``(reps, ok)`` of shape ``theta.shape + (K,)`` with
        ``K = floor(max(upper - lower) / 2π) + 1`` (3 for the UR5's ±2π): ``reps[..., k]``
        are the copies in increasing order, ``ok`` marks the existing ones; missing slots
        (and NaN inputs) hold NaN. With ±2π limits an angle in (−π, π] has two copies, three
        when it is exactly 0 (−2π, 0, 2π).
    """
    theta = np.asarray(theta, dtype=float)
    lo = np.broadcast_to(np.asarray(lower, dtype=float), theta.shape)
    hi = np.broadcast_to(np.asarray(upper, dtype=float), theta.shape)
    width = float(np.max(hi - lo)) if theta.size else 0.0
    K = max(int(np.floor((width + 2.0 * tol) / TWO_PI)) + 1, 1)
    # Smallest k with θ + 2πk ≥ lower - tol.
    k0 = np.ceil((lo - tol - theta) / TWO_PI)
    first = theta + TWO_PI * k0
    reps = first[..., None] + TWO_PI * np.arange(K)
    ok = reps <= hi[..., None] + tol
    reps = np.clip(reps, lo[..., None], hi[..., None])
    reps[~ok] = np.nan
    return reps, ok


def expand_equivalents(
    q: np.ndarray,
    valid: np.ndarray,
    lower: np.ndarray | float,
    upper: np.ndarray | float,
    *,
    tol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray]:
    """Enumerate the 2π-equivalent copies of IK branches within the joint limits.

    Every joint of every valid branch is replaced by each of its copies from
    :func:`wrap_to_limits`, and all combinations over the six joints are formed. Needed for
    joint-space paths (the UR5's ±2π limits make each configuration appear up to 2⁶ times);
    pose-dependent indices, which only depend on ``q`` mod 2π, do not need it.

    Args:
        q: Branch angles, shape ``(..., B, 6)`` (e.g. ``(N, 8, 6)`` from :func:`ur5_ik`).
        valid: Branch validity, shape ``(..., B)``.
        lower: Lower joint limits, scalar or shape ``(6,)``.
        upper: Upper joint limits, scalar or shape ``(6,)``.
        tol: Tolerance of :func:`wrap_to_limits`.

    Returns:
        ``(qs, valid_out)`` of shapes ``(..., B * M, 6)`` and ``(..., B * M)``, where
        ``M = K_1 ⋯ K_6`` and ``K_j`` is the largest number of copies any input angle of
        joint ``j`` actually has (2 for generic angles under ±2π limits, so ``M = 64``; 3 if
        some angle is exactly at 0). Entry ``b * M + m`` is copy ``m`` (C order over the
        joints, joint 1 slowest) of branch ``b``; ``valid_out`` is True where the branch is
        valid and every joint copy exists. Invalid entries hold NaN.

    Raises:
        ValueError: If the shapes of ``q`` and ``valid`` do not match.
    """
    q = np.asarray(q, dtype=float)
    valid = np.asarray(valid, dtype=bool)
    if q.ndim < 2 or q.shape[-1] != 6 or valid.shape != q.shape[:-1]:
        raise ValueError(f"q must be (..., B, 6) and valid (..., B); got {q.shape}, {valid.shape}")
    lo = np.broadcast_to(np.asarray(lower, dtype=float), (6,))
    hi = np.broadcast_to(np.asarray(upper, dtype=float), (6,))
    qv = np.where(valid[..., None], q, np.nan)

    per_joint = []
    for j in range(6):
        reps, ok = wrap_to_limits(qv[..., j], lo[j], hi[j], tol=tol)
        count = ok.sum(axis=-1)
        kj = max(int(count.max()) if count.size else 1, 1)
        per_joint.append((reps[..., :kj], ok[..., :kj]))

    ks = [r.shape[-1] for r, _ in per_joint]
    m = int(np.prod(ks))
    base = q.shape[:-1]  # (..., B)
    out = np.empty(base + tuple(ks) + (6,))
    ok_all = np.broadcast_to(valid.reshape(base + (1,) * 6), base + tuple(ks)).copy()
    for j, (reps, ok) in enumerate(per_joint):
        shp = base + tuple(ks[i] if i == j else 1 for i in range(6))
        out[..., j] = reps.reshape(shp)
        ok_all &= ok.reshape(shp)
    out = out.reshape(base[:-1] + (base[-1] * m, 6))
    ok_all = ok_all.reshape(base[:-1] + (base[-1] * m,))
    out[~ok_all] = np.nan
    return out, ok_all
