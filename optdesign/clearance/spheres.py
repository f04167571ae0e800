"""Sphere cover of a robot and the clearances of batches of configurations.

The proxy of a robot's collision model (:mod:`optdesign.collision.geometry`) is a set of
spheres that **contain** it, so that a sphere's clearance is a lower bound of the part's:

* every convex link piece (the FCL cover, which contains the link mesh) is cut into slices
  of thickness ≤ ``slab_thickness`` along the principal axis that gives the smallest
  spheres; each slice (its vertices plus the piece's edge crossings of the two planes, whose
  hull is the slice, :func:`optdesign.collision.meshes.slab_points`) is enclosed in one
  sphere (Bădoiu–Clarkson centre, radius = farthest point); fixed primitives likewise;
* fixed cylinders of radius ρ (the UR5+1 added-joint housing) get k spheres on their axis,
  spacing h ≤ ``segment_spacing``, radius ``√(ρ² + (h/2)²)``, which cover the cylinder
  between their centres. The bracket (flange → G) and the UR5+1 rod depend on the design:
  they are cut into k equal pieces (k fixed by the longest segment within the design
  bounds, piece ≤ ``segment_spacing``), each covered by the sphere at its midpoint of
  radius ``√(ρ² + (h/2)²)`` (h the piece length), so the spheres end at the cylinder's
  ends instead of bulging a radius beyond them; their centres interpolate between two
  frames of the chain (flange and G; joint 6 and the added joint). The bracket is covered
  up to G unless ``bracket_free_length`` (default 0) leaves its last part out;
* the probe (G → C) is **not** in the proxy: it touches the skin at C by design and its
  orientation is fixed by the task (paper 001, eq. 12), so no design changes its clearance;
  the FCL verification still reports it (``probe body–patient``).

Frames: index ``k ≤ n`` is ``Robot.joint_poses`` (0 = base, k = after joint k − 1);
``n + 1`` is the flange Σ_n, ``n + 2`` is G (``Σ_n · T_p``, paper 001 eq. 2).

Clearance of a sphere = signed distance of its centre (:mod:`.distance`) minus its radius.
Conservative for the table plane and, outside the chest, for the cylinder (infinite along
y_S).

Self-collision: :func:`build_self_model` covers every body, the bracket and the
probe included, with a coarser cover of the same construction (``self_slab_thickness``),
and lists the sphere pairs of the checked body pairs; the self distance of a configuration
is ``min ‖c_i − c_j‖ − r_i − r_j`` over them, a lower bound of the FCL distance of those
bodies (the spheres contain the FCL parts). Which body pairs are checked, and why the
others are not, is in :func:`self_body_pairs`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from optdesign.clearance.distance import chest_roots, min_margins, self_min
from optdesign.clearance.settings import ClearanceSettings
from optdesign.collision import meshes as ms
from optdesign.collision.geometry import build_robot_geometry
from optdesign.collision.settings import CheckSettings
from optdesign.errors import OptdesignError
from optdesign.kinematics.numeric import chain_frames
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
    return max(1, int(math.ceil(longest / spacing)))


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


@dataclass(frozen=True)
class _Sphere:
    """One sphere of a cover: fixed (``seg`` None) or on a design-dependent segment."""

    body: str        # FCL body name
    kind: str        # FCL body kind (link, fixed, bracket, probe)
    label: str       # body name, or the segment part's name
    frame: int = 0
    local: tuple = (0.0, 0.0, 0.0)
    radius: float = 0.0
    seg: tuple | None = None   # (frame a, frame b, s, rho, h, cut)


def _cover(robot_name, thickness, spacing, free_length, bounds, probe: bool) -> list[_Sphere]:
    """Spheres containing the FCL model of a robot (module docstring), probe if asked."""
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
    out = []
    for p0, p1 in zip(g0.parts, g1.parts, strict=True):
        body = g0.bodies[p0.body]
        if body.kind == "probe":
            if probe and p0.name == "probe":
                # the probe cylinder G → C lies along z of G (frame n + 2), fixed there
                gc = float(spec.tool.contact_offset)
                k = max(1, int(math.ceil(gc / spacing)))
                r = math.hypot(check.probe_radius, gc / (2 * k))
                out += [_Sphere(body.name, body.kind, body.name, n + 2,
                                (0.0, 0.0, gc * (m + 0.5) / k), r) for m in range(k)]
            continue
        if p0.name in DESIGN_SEGMENTS:
            codes = DESIGN_SEGMENTS[p0.name]
            rho = check.bracket_radius if p0.name == "bracket" else p0.shape.dims[0]
            k = _segment_count(spec, codes, (lo, hi), spacing)
            a, b = (_frame_index(c, n) for c in codes)
            cut = free_length if p0.name == "bracket" else 0.0
            for sk in (np.arange(k) + 0.5) / k:   # midpoints of k equal pieces
                out.append(_Sphere(body.name, body.kind, p0.name,
                                   seg=(a, b, float(sk), rho, 1.0 / k, cut)))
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
            out.append(_Sphere(body.name, body.kind, body.name, p0.frame,
                               tuple(p0.offset[:3, :3] @ c + p0.offset[:3, 3]), float(r)))
    return out


def _arrays(spheres: list[_Sphere]):
    """Fixed-sphere and segment-sphere arrays of a cover (fixed ones first)."""
    fixed = [s for s in spheres if s.seg is None]
    seg = [s for s in spheres if s.seg is not None]
    sg = np.array([s.seg[:2] for s in seg], dtype=np.int64).reshape(-1, 2)

    def col(i):
        return np.array([s.seg[i] for s in seg], dtype=float)

    return (fixed + seg, np.array([s.frame for s in fixed], dtype=np.int64),
            np.array([s.local for s in fixed], dtype=float).reshape(-1, 3),
            np.array([s.radius for s in fixed], dtype=float), sg, col(2), col(3), col(4),
            col(5))


@lru_cache(maxsize=16)
def _build(robot_name, min_clearance, bracket_clearance, free_length, thickness, spacing,
           bounds):
    spec = read_chain_spec(robot_name)
    ordered, frame, local, radius, sg, s, rho, h, cut = _arrays(
        _cover(robot_name, thickness, spacing, free_length, bounds, probe=False))
    req = np.array([bracket_clearance if x.kind == "bracket" else min_clearance
                    for x in ordered])
    nf = len(frame)
    return SphereModel(spec.name, spec.nq, frame, local, radius, req[:nf], sg, s, rho, h,
                       req[nf:], cut, tuple(x.label for x in ordered))


# -- self-collision ----------------------------------------------------------------------
@dataclass(frozen=True)
class SelfModel:
    """Sphere cover of every body (bracket, probe included) and the sphere pairs checked.

    Attributes:
        robot: Robot name; ``n`` joints.
        frame, local, radius: Fixed spheres (as :class:`SphereModel`).
        seg_frames, seg_s, seg_rho, seg_h, seg_cut: Segment spheres (as
            :class:`SphereModel`; ``seg_cut`` is 0: the whole bracket).
        body: (S,) body index of every sphere (fixed ones first) into ``bodies``.
        bodies: Body names, in chain order (those of the FCL model).
        body_pairs: (K, 2) checked body pairs (indices into ``bodies``).
        pairs: (P, 2) sphere index pairs of the checked body pairs.
        pair_body: (P,) index of each sphere pair's body pair in ``body_pairs``.
        excluded: ``(body a, body b, reason)`` of every non-checked body pair.
    """

    robot: str
    n: int
    frame: np.ndarray
    local: np.ndarray
    radius: np.ndarray
    seg_frames: np.ndarray
    seg_s: np.ndarray
    seg_rho: np.ndarray
    seg_h: np.ndarray
    seg_cut: np.ndarray
    body: np.ndarray
    bodies: tuple[str, ...]
    body_pairs: np.ndarray
    pairs: np.ndarray
    pair_body: np.ndarray
    excluded: tuple[tuple[str, str, str], ...]

    @property
    def size(self) -> int:
        """Number of spheres."""
        return len(self.frame) + len(self.seg_s)

    @property
    def pair_start(self) -> np.ndarray:
        """(K + 1,) offsets of each body pair's sphere pairs in ``pairs`` (body-pair major)."""
        return np.searchsorted(self.pair_body, np.arange(len(self.body_pairs) + 1))

    def pair_names(self, k: int) -> tuple[str, str]:
        """Names of body pair k."""
        a, b = self.body_pairs[k]
        return self.bodies[a], self.bodies[b]


#: Why a body pair two places apart in the chain (one body between them) is not checked.
ONE_BETWEEN = ("one body between them: the spheres of both overlap across the middle "
               "body's two joints in most configurations (conservative covers of joint "
               "housings), so the term would reject postures the meshes allow; the exact "
               "FCL check judges this pair")
RIGID_ONE_BETWEEN = ("rigidly joined through the bracket: their relative pose is fixed by "
                     "the design, not by q; the exact FCL check judges this pair")


def self_body_pairs(bodies, kinds) -> tuple[list[tuple[int, int]], list[tuple[str, str, str]]]:
    """Checked body pairs of a serial chain of bodies, and the excluded ones with reasons.

    Bodies form a chain (base … last link, [added joint], bracket, probe); consecutive ones
    are adjacent (joined by a joint or bolted) and never checked, as in the FCL
    verification. Pairs with one body between them are not checked either
    (:data:`ONE_BETWEEN`; the last link–probe pair, :data:`RIGID_ONE_BETWEEN`). Every pair
    at least three places apart is checked: those are the pairs that fold into each other
    (UR5 upper arm–wrist, Panda links 0–1 vs 5–7, the bracket and probe against the arm).
    """
    checked, excluded = [], []
    rigid = {"bracket", "probe"}
    for a in range(len(bodies)):
        for b in range(a + 1, len(bodies)):
            if b - a == 1:
                excluded.append((bodies[a], bodies[b], "adjacent"))
            elif b - a == 2:
                why = RIGID_ONE_BETWEEN if kinds[b] in rigid and kinds[a + 1] in rigid \
                    else ONE_BETWEEN
                excluded.append((bodies[a], bodies[b], why))
            else:
                checked.append((a, b))
    return checked, excluded


def build_self_model(robot_name: str, settings: ClearanceSettings,
                     design_bounds: tuple[np.ndarray, np.ndarray] | None = None) -> SelfModel:
    """The self-collision sphere cover of a robot (module docstring, :func:`self_body_pairs`).

    Same construction as :func:`build_sphere_model` with slices of
    ``settings.self_slab_thickness``, the whole bracket and the probe (along z of G).
    """
    return _build_self(robot_name, settings.self_slab_thickness, settings.segment_spacing,
                       None if design_bounds is None else tuple(map(tuple, design_bounds)))


@lru_cache(maxsize=16)
def _build_self(robot_name, thickness, spacing, bounds):
    spec = read_chain_spec(robot_name)
    g = build_robot_geometry(Robot(spec, spec.check_design({})), CheckSettings())
    names = tuple(b.name for b in g.bodies)
    kinds = tuple(b.kind for b in g.bodies)
    ordered, frame, local, radius, sg, s, rho, h, cut = _arrays(
        _cover(robot_name, thickness, spacing, 0.0, bounds, probe=True))
    body = np.array([names.index(x.body) for x in ordered], dtype=np.int64)
    checked, excluded = self_body_pairs(names, kinds)
    pairs, pair_body = [], []
    for k, (a, b) in enumerate(checked):
        ia, ib = np.flatnonzero(body == a), np.flatnonzero(body == b)
        pairs += [(i, j) for i in ia for j in ib]
        pair_body += [k] * (len(ia) * len(ib))
    return SelfModel(spec.name, spec.nq, frame, local, radius, sg, s, rho, h, cut, body,
                     names, np.array(checked, dtype=np.int64).reshape(-1, 2),
                     np.array(pairs, dtype=np.int64).reshape(-1, 2),
                     np.array(pair_body, dtype=np.int64), tuple(excluded))


def self_distances(model: SelfModel, F: np.ndarray) -> np.ndarray:
    """(B, K) smallest sphere–sphere distance of every checked body pair [m] (NumPy).

    ``‖c_i − c_j‖ − r_i − r_j`` minimised over the pair's spheres; a lower bound of the
    FCL distance of the two bodies (negative: the spheres overlap).
    """
    C, r = sphere_centres(model, F)
    i, j = model.pairs.T
    d = np.linalg.norm(C[:, i] - C[:, j], axis=-1) - r[:, i] - r[:, j]
    out = np.full((F.shape[0], len(model.body_pairs)), np.inf)
    np.minimum.at(out.T, model.pair_body, d.T)
    return out


def extended_frames(spec, design, Q: np.ndarray, geometry=None) -> np.ndarray:
    """(B, n+3, 4, 4) frames of configurations: base, every joint, flange, G (Σ_0)."""
    g = geometry if geometry is not None else chain_geometry(spec, design)
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    return chain_frames(g, Q, (g.flange, probe_transform(spec, design)))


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
        self_distance: (B,) smallest sphere–sphere distance of the checked body pairs
            (:class:`SelfModel`) [m] (inf without a self-collision term); ``margin``
            includes ``self_distance − self_clearance``.
    """

    margin: np.ndarray
    chest: np.ndarray
    table: np.ndarray
    self_distance: np.ndarray | None = None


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
        self.self_model = None
        if settings.self_clearance is not None:
            self.self_model = build_self_model(robot_name, settings, design_bounds)

    def self_distances(self, design, Q: np.ndarray) -> np.ndarray:
        """(B, K) smallest sphere distance of every checked body pair (:func:`self_distances`)."""
        return self_distances(self.self_model, extended_frames(self.spec, design, Q))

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
        sd = None
        if self.self_model is not None:
            sd = np.full(B, np.inf)
            if B:
                m = self.self_model
                self_min(F, m.frame, m.local, m.radius, m.seg_frames[:, 0].copy(),
                         m.seg_frames[:, 1].copy(), m.seg_s, m.seg_rho, m.seg_h, m.seg_cut,
                         m.body, m.body_pairs[:, 0].copy(), m.body_pairs[:, 1].copy(),
                         m.pair_start, m.pairs, sd)
                np.minimum(out[0], sd - self.settings.self_clearance, out=out[0])
        return Clearances(*out, self_distance=sd)

    def roots(self, design, p_s: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """(B, S) roots t of (D1) of every sphere centre (start values of the lifted NLP)."""
        C, _ = sphere_centres(self.model, extended_frames(self.spec, design, Q))
        return chest_roots(C, p_s, self.a, self.b)
