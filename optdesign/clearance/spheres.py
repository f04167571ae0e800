"""Sphere cover of a robot and the clearances of batches of configurations (issue 5).

The proxy of a robot's collision model (:mod:`optdesign.collision.geometry`) is a set of
spheres that **contain** it, so that a sphere's clearance is a lower bound of the part's:

* every convex link piece (the FCL cover, which contains the link mesh) is cut into slices
  of thickness ≤ ``slab_thickness`` along the principal axis that gives the smallest
  spheres; each slice (its vertices plus the piece's edge crossings of the two planes, whose
  hull is the slice, :func:`optdesign.collision.meshes.slab_points`) is enclosed in one
  sphere (Bădoiu–Clarkson centre, radius = farthest point); fixed primitives likewise;
* cylinders of radius ρ (bracket flange → G, the UR5+1 added-joint rod and housing) get
  k spheres on their axis, spacing h ≤ ``segment_spacing``, radius ``√(ρ² + (h/2)²)``, which
  cover the cylinder between their centres. The bracket and the rod depend on the design:
  their spheres interpolate between two frames of the chain (flange and G; joint 6 and
  the added joint), k fixed by the longest segment within the design bounds. The
  bracket's last ``bracket_free_length`` before G (where it meets the probe) is left out,
  like the probe: at the task's probe tilts (up to ~60° from the skin normal, paper 001
  aims z_p at the heart) G is only ``‖GC‖ cos φ`` ≈ 20 mm above the skin, so a sphere
  there would make those points infeasible for every design;
* the probe (G → C) is **not** in the proxy: it touches the skin at C by design and its
  orientation is fixed by the task (paper 001, eq. 12), so no design changes its clearance;
  the FCL verification still reports it (``probe body–patient``).

Frames: index ``k ≤ n`` is ``Robot.joint_poses`` (0 = base, k = after joint k − 1);
``n + 1`` is the flange Σ_n, ``n + 2`` is G (``Σ_n · T_p``, paper 001 eq. 2).

Clearance of a sphere = signed distance of its centre (:mod:`.distance`) minus its radius.
Conservative for the table plane and, outside the chest, for the cylinder (infinite along
y_S); self-collisions are not part of the proxy (the FCL verification reports them).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import lru_cache

import numba as nb
import numpy as np

from optdesign.clearance.distance import chest_roots, min_margins
from optdesign.clearance.settings import ClearanceSettings
from optdesign.collision import meshes as ms
from optdesign.collision.geometry import build_robot_geometry
from optdesign.collision.settings import CheckSettings
from optdesign.errors import OptdesignError
from optdesign.robots import Robot, read_chain_spec
from optdesign.robots.geometry import chain_geometry, probe_transform

#: Parts whose pose depends on the design: name → (frame a, frame b) of their axis ends
#: (``"n"`` = last joint frame, ``"n+1"`` flange, ``"n+2"`` G).
DESIGN_SEGMENTS = {"bracket": ("n+1", "n+2"), "added_joint_rod": ("n-1", "n")}


def _frame_index(code: str, n: int) -> int:
    return {"n-1": n - 1, "n": n, "n+1": n + 1, "n+2": n + 2}[code]


@dataclass(frozen=True)
class SphereModel:
    """Spheres covering a robot's links and bracket (module docstring).

    Attributes:
        robot: Robot name; ``n`` joints.
        frame: (S_f,) frame of each fixed sphere; ``local``: (S_f, 3) centre in it [m];
            ``radius``: (S_f,) [m]; ``required``: (S_f,) required clearance [m].
        seg_frames: (S_s, 2) frames of the ends of each interpolated sphere's segment;
            ``seg_s``: (S_s,) position along it in [0, 1]; ``seg_rho``: (S_s,) cylinder
            radius ρ [m]; ``seg_h``: (S_s,) spacing as a fraction of the segment length;
            ``seg_required``: (S_s,) required clearance [m]; ``seg_cut``: (S_s,) length
            left out at the segment's second end [m] (the spheres cover the rest).
        labels: Body of every sphere (fixed ones first).
    """

    robot: str
    n: int
    frame: np.ndarray
    local: np.ndarray
    radius: np.ndarray
    required: np.ndarray
    seg_frames: np.ndarray
    seg_s: np.ndarray
    seg_rho: np.ndarray
    seg_h: np.ndarray
    seg_required: np.ndarray
    seg_cut: np.ndarray
    labels: tuple[str, ...]

    @property
    def size(self) -> int:
        """Number of spheres."""
        return len(self.frame) + len(self.seg_s)

    @property
    def required_all(self) -> np.ndarray:
        """(S,) required clearance of every sphere, fixed ones first [m]."""
        return np.concatenate([self.required, self.seg_required])


def enclosing_sphere(points: np.ndarray, iterations: int = 200) -> tuple[np.ndarray, float]:
    """A sphere containing points: Bădoiu–Clarkson centre, radius to the farthest point."""
    P = np.asarray(points, dtype=float)
    c = 0.5 * (P.min(axis=0) + P.max(axis=0))
    for k in range(iterations):
        far = P[np.argmax(np.linalg.norm(P - c, axis=1))]
        c = c + (far - c) / (k + 2)
    return c, float(np.linalg.norm(P - c, axis=1).max())


def slice_spheres(shape: ms.Shape, thickness: float) -> list[tuple[np.ndarray, float]]:
    """Spheres enclosing the slices (≤ ``thickness``) of a convex shape, in its frame."""
    V = np.asarray(shape.vertices, dtype=float)
    hull = ms.convex(V)
    V, edges = hull.vertices, _edges(hull.faces)
    _, _, vt = np.linalg.svd(V - V.mean(axis=0), full_matrices=False)
    best = None
    for axis in vt:
        t = V @ axis
        k = max(1, int(math.ceil((t.max() - t.min()) / thickness)))
        cuts = np.linspace(t.min() - 1e-12, t.max() + 1e-12, k + 1)
        spheres = [enclosing_sphere(p) for p in ms.slab_points(V, edges, axis, cuts) if len(p)]
        worst = max(r for _, r in spheres)
        if best is None or worst < best[0]:
            best = (worst, spheres)
    return best[1]


def _edges(faces: np.ndarray) -> np.ndarray:
    e = np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def _cylinder_spheres(rho: float, length: float, spacing: float) -> tuple[np.ndarray, float]:
    """Axis positions (centred, along z) and radius of spheres covering a cylinder."""
    k = max(2, int(math.ceil(length / spacing)) + 1)
    h = length / (k - 1)
    return np.linspace(-length / 2, length / 2, k), float(math.hypot(rho, h / 2))


def _segment_count(spec, codes, bounds, spacing: float) -> int:
    """Spheres on a design-dependent segment: enough for its longest length in the bounds."""
    names = spec.design_names
    lo, hi = bounds
    longest = 0.0
    for corner in itertools.product(*zip(lo, hi, strict=True)):
        design = spec.check_design(dict(zip(names, corner, strict=True)))
        F = extended_frames(spec, design, np.zeros((1, spec.nq)))[0]
        a, b = (_frame_index(c, spec.nq) for c in codes)
        longest = max(longest, float(np.linalg.norm(F[b, :3, 3] - F[a, :3, 3])))
    return max(2, int(math.ceil(longest / spacing)) + 1)


def build_sphere_model(robot_name: str, settings: ClearanceSettings,
                       design_bounds: tuple[np.ndarray, np.ndarray] | None = None) -> SphereModel:
    """The sphere cover of a robot (module docstring).

    Args:
        robot_name: Robot name or file.
        settings: Clearance settings (requirements, slice thickness, sphere spacing).
        design_bounds: Lower and upper bounds of the end-effector design (``design_names``
            order), to size the design-dependent segments (default: the robot's default
            design only).

    Raises:
        OptdesignError: A part other than :data:`DESIGN_SEGMENTS` moves with the design.
    """
    key = (robot_name, settings.min_clearance, settings.bracket_clearance,
           settings.bracket_free_length, settings.slab_thickness, settings.segment_spacing,
           None if design_bounds is None else tuple(map(tuple, design_bounds)))
    return _build(*key)


@lru_cache(maxsize=16)
def _build(robot_name, min_clearance, bracket_clearance, free_length, thickness, spacing,
           bounds):
    spec = read_chain_spec(robot_name)
    check = CheckSettings()
    d0 = spec.check_design({})
    g0 = build_robot_geometry(Robot(spec, d0), check)
    if bounds is None:
        bounds = (np.array([d0[k] for k in spec.design_names]),) * 2
    lo, hi = (np.asarray(b, float) for b in bounds)
    d1 = spec.check_design(dict(zip(spec.design_names, 0.5 * (lo + hi) + 0.37 * (hi - lo)
                                    + 0.01, strict=True)))
    g1 = build_robot_geometry(Robot(spec, d1), check)
    n = spec.nq
    frame, local, radius, required, labels = [], [], [], [], []
    seg = []  # (frame a, frame b, s, rho, h, required, cut, label)
    for p0, p1 in zip(g0.parts, g1.parts, strict=True):
        kind = g0.bodies[p0.body].kind
        if kind == "probe":
            continue
        req = bracket_clearance if kind == "bracket" else min_clearance
        if p0.name in DESIGN_SEGMENTS:
            codes = DESIGN_SEGMENTS[p0.name]
            rho = check.bracket_radius if p0.name == "bracket" else p0.shape.dims[0]
            k = _segment_count(spec, codes, (lo, hi), spacing)
            a, b = (_frame_index(c, n) for c in codes)
            cut = free_length if p0.name == "bracket" else 0.0
            for s in np.linspace(0.0, 1.0, k):
                seg.append((a, b, s, rho, 1.0 / (k - 1), req, cut, p0.name))
            continue
        if p0.frame != p1.frame or not np.allclose(p0.offset, p1.offset, atol=1e-12):
            raise OptdesignError(f"{robot_name}: part {p0.name} moves with the design; the "
                                 "clearance proxy knows only " + ", ".join(DESIGN_SEGMENTS))
        if p0.shape.kind == "cylinder":
            rho, length = p0.shape.dims
            zs, r = _cylinder_spheres(rho, length, spacing)
            pieces = [(np.array([0.0, 0.0, z]), r) for z in zs]
        elif p0.shape.kind == "sphere":
            pieces = [(np.zeros(3), p0.shape.dims[0])]
        else:
            pieces = slice_spheres(p0.shape, thickness)
        for c, r in pieces:
            frame.append(p0.frame)
            local.append(p0.offset[:3, :3] @ c + p0.offset[:3, 3])
            radius.append(r)
            required.append(req)
            labels.append(g0.bodies[p0.body].name)
    sg = np.array([s[:2] for s in seg], dtype=np.int64).reshape(-1, 2)

    def col(i):
        return np.array([s[i] for s in seg], dtype=float)

    return SphereModel(spec.name, n, np.array(frame, dtype=np.int64), np.array(local),
                       np.array(radius), np.array(required), sg, col(2), col(3), col(4),
                       col(5), col(6), tuple(labels) + tuple(s[7] for s in seg))


def extended_frames(spec, design, Q: np.ndarray, geometry=None) -> np.ndarray:
    """(B, n+3, 4, 4) frames of configurations: base, every joint, flange, G (Σ_0)."""
    g = geometry if geometry is not None else chain_geometry(spec, design)
    Q = np.ascontiguousarray(np.atleast_2d(np.asarray(Q, dtype=float)))
    out = np.empty((Q.shape[0], spec.nq + 3, 4, 4))
    _frames_kernel(Q, np.ascontiguousarray(g.placements), g.prismatic.astype(np.bool_),
                   np.ascontiguousarray(g.flange),
                   np.ascontiguousarray(probe_transform(spec, design)), out)
    return out


@nb.njit(cache=True)
def _mul(A, B, out):
    for r in range(4):
        for c in range(4):
            out[r, c] = (A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]
                         + A[r, 3] * B[3, c])


@nb.njit(cache=True)
def _frames_kernel(Q, P, prismatic, flange, Tp, out):
    n = Q.shape[1]
    T = np.empty((4, 4))
    J = np.eye(4)
    for b in range(Q.shape[0]):
        out[b, 0] = np.eye(4)
        for i in range(n):
            _mul(out[b, i], P[i], T)
            J[:, :] = np.eye(4)
            if prismatic[i]:
                J[2, 3] = Q[b, i]
            else:
                c, s = math.cos(Q[b, i]), math.sin(Q[b, i])
                J[0, 0], J[0, 1], J[1, 0], J[1, 1] = c, -s, s, c
            _mul(T, J, out[b, i + 1])
        _mul(out[b, n], flange, out[b, n + 1])
        _mul(out[b, n + 1], Tp, out[b, n + 2])


def sphere_centres(model: SphereModel, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (B, S, 3) [m] and radii (B, S) [m] of every sphere from extended frames."""
    Ff = F[:, model.frame]
    C = np.einsum("bsij,sj->bsi", Ff[..., :3, :3], model.local) + Ff[..., :3, 3]
    radius = np.broadcast_to(model.radius, C.shape[:2])
    if len(model.seg_s):
        A = F[:, model.seg_frames[:, 0]][..., :3, 3]
        Bp = F[:, model.seg_frames[:, 1]][..., :3, 3]
        L = np.linalg.norm(Bp - A, axis=-1)
        kept = np.maximum(L - model.seg_cut, 0.0)
        s = (model.seg_s * np.divide(kept, L, out=np.zeros_like(L), where=L > 0))[..., None]
        Cs = (1.0 - s) * A + s * Bp
        rs = np.hypot(model.seg_rho, 0.5 * model.seg_h * kept)
        C = np.concatenate([C, Cs], axis=1)
        radius = np.concatenate([radius, rs], axis=1)
    return np.ascontiguousarray(C), np.ascontiguousarray(radius)


@dataclass(frozen=True)
class Clearances:
    """Proxy clearances of a batch of configurations.

    Attributes:
        margin: (B,) smallest ``clearance − required`` over the spheres [m] (≥ 0: met).
        chest: (B,) smallest sphere clearance to the chest [m] (inf if not counted).
        table: (B,) smallest sphere clearance to the table [m] (inf if not counted).
    """

    margin: np.ndarray
    chest: np.ndarray
    table: np.ndarray


class ClearanceProxy:
    """Proxy clearances of one robot in one patient scene (NumPy + Numba).

    Args:
        robot_name: Robot name or file.
        patient: The patient model (chest semi-axes, table top).
        settings: Clearance settings.
        design_bounds: Design bounds (see :func:`build_sphere_model`).
    """

    def __init__(self, robot_name: str, patient, settings: ClearanceSettings,
                 design_bounds=None):
        self.spec = read_chain_spec(robot_name)
        self.settings = settings
        self.model = build_sphere_model(robot_name, settings, design_bounds)
        self.a = float(patient.semi_axis_lateral)
        self.b = float(patient.semi_axis_vertical)
        if self.a < self.b:
            raise OptdesignError("the clearance proxy needs semi_axis_lateral >= "
                                 "semi_axis_vertical")
        self.top_z = float(patient.table.top_z)
        self.required = np.ascontiguousarray(self.model.required_all)

    def evaluate(self, design, p_s: np.ndarray, Q: np.ndarray, geometry=None) -> Clearances:
        """Clearances of configurations Q (B, n) of a design with the patient at ``p_s``."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        B = Q.shape[0]
        out = [np.empty(B), np.empty(B), np.empty(B)]
        if B:
            m = self.model
            F = np.ascontiguousarray(extended_frames(self.spec, design, Q, geometry))
            min_margins(F, m.frame, m.local, m.radius, m.seg_frames[:, 0].copy(),
                        m.seg_frames[:, 1].copy(), m.seg_s, m.seg_rho, m.seg_h, m.seg_cut,
                        self.required,
                        self.settings.table, self.settings.chest, self.a, self.b,
                        float(p_s[0]), float(p_s[2] - self.b), float(p_s[2] + self.top_z),
                        *out)
        return Clearances(*out)

    def roots(self, design, p_s: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """(B, S) roots t of (D1) of every sphere centre (start values of the lifted NLP)."""
        C, _ = sphere_centres(self.model, extended_frames(self.spec, design, Q))
        return chest_roots(C, p_s, self.a, self.b)
