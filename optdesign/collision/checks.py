"""Minimum clearance and first contact of configurations and sampled paths, with FCL.

Four categories of pairs are checked, each reported on its own:

* ``patient`` — every robot part except the probe (links, bracket, added joint, rail …)
  against the chest;
* ``probe`` — the probe body without its contact zone (``CheckSettings.contact_length``
  behind the face at C) against the chest;
* ``table`` — every robot part, the whole probe included, against the table;
* ``self`` — body pairs that are neither adjacent in the chain nor in *structural* contact
  (touching in every one of ``structural_samples`` random configurations within the limits,
  e.g. across a zero-length link or a probe that passes through a housing by design);
  for a URDF robot whose file names an SRDF, the pairs of two of its links are instead left
  out exactly when the SRDF's ``<disable_collisions>`` lists them (as MoveIt writes it);
  the excluded pairs are listed in the report.

Shapes and distances: one FCL object per part, moved with ``setRotation`` /
``setTranslation``. Convex and primitive pairs give signed distances (negative =
penetration depth). A non-convex link mesh (the UR5's) is checked through its convex slab
cover (which contains it); where two covers touch, the contact is confirmed on the BVH
meshes of the two bodies, and the mesh distance replaces the cover's if they do not touch.
So a contact is a contact of the meshes, and a clearance is never larger than the meshes'
(beyond the tolerance below), though it may be smaller by up to the covers' margin.

A *group* is a configuration or the samples of one path. Per category:

1. every (sample, pair) gets a conservative lower bound from bounding spheres (NumPy,
   all samples at once; for the chest a Lipschitz bound on the analytic elliptic cylinder,
   see :mod:`.scene`);
2. pairs are taken in the order of their smallest bound; each is walked along the samples
   by *conservative advancement*: after an FCL distance d at sample s, the next samples are
   skipped while d minus the accumulated motion bound (the displacement of one body seen
   from the other, :meth:`CollisionChecker._motion`) stays above the threshold
   ``max(0, best − tol(best))``, and samples whose sphere bound is above it are skipped;
3. the first distance ≤ 0 found is the first contact (later pairs then search only the
   samples before it, threshold 0); without contact the clearance is the minimum to within
   :func:`clearance_tolerance` plus one sample step's motion bound (the advancement after a
   distance uses the threshold lowered by that step, since the sampling cannot resolve
   less).

The walk is exact for contacts (no sample of a path escapes) because every skip is backed
by a bound; ``tests/test_collision.py`` compares it with brute force.
"""

from __future__ import annotations

import bisect
import math
import multiprocessing
from dataclasses import dataclass

import fcl
import numpy as np

from optdesign.collision.geometry import RobotGeometry
from optdesign.collision.meshes import shared_fcl_geometry
from optdesign.collision.scene import Scene
from optdesign.errors import OptdesignError
from optdesign.kinematics.numeric import chain_frames
from optdesign.robots.transforms import rigid_inverse

CATEGORIES = ("patient", "probe", "table", "self")
_CHEST, _TABLE = -1, -2
_CHUNK = 20000  # samples per batch of frames and lower bounds
#: Tolerance of a contact-free minimum clearance d: the minimum over the samples lies in
#: [d − tol(d) − δ, d] with tol(d) = max(CLEARANCE_ABS_TOL, CLEARANCE_REL_TOL · d) and δ the
#: largest motion bound of one sample step of the pair (the resolution of the sampling).
CLEARANCE_ABS_TOL = 1e-3
CLEARANCE_REL_TOL = 0.1


def clearance_tolerance(d: float) -> float:
    """Tolerance tol(d) [m] of a reported contact-free minimum clearance ``d`` [m].

    The minimum over the samples is at least ``d − tol(d) − δ`` (δ: one sample step's
    motion bound, see :data:`CLEARANCE_REL_TOL`) and at most d for convex shapes.
    """
    return max(CLEARANCE_ABS_TOL, CLEARANCE_REL_TOL * d) if np.isfinite(d) else 0.0


@dataclass(frozen=True)
class Contact:
    """Where a clearance is attained, or where contact first happens.

    Attributes:
        sample: Sample index inside its group (0 for a configuration).
        clearance: FCL distance there [m] (≤ 0 in contact).
        body_a: Robot body.
        body_b: Other body (``chest``, ``table`` or a robot body).
    """

    sample: int
    clearance: float
    body_a: str
    body_b: str


@dataclass(frozen=True)
class CategoryResult:
    """Clearance of one category of pairs over a group of samples.

    Attributes:
        clearance: Minimum distance over samples and pairs [m]; ≤ 0 means contact
            (``inf`` when the category has no pairs).
        closest: Where the minimum is attained.
        first_contact: First sample in contact, or None.
    """

    clearance: float
    closest: Contact | None
    first_contact: Contact | None

    @property
    def in_contact(self) -> bool:
        """Whether some sample of the group is in contact in this category."""
        return self.first_contact is not None


class _Walk:
    """Search state of one group in one category (see :meth:`CollisionChecker._category`)."""

    def __init__(self, m: int, F: np.ndarray):
        self.m, self.F = m, F
        self.best, self.best_at = math.inf, (0, 0)
        self.first_s, self.first = m, None
        self.thr = math.inf
        self.cache: dict = {}


def _transform(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


class CollisionChecker:
    """Clearances of a robot geometry in a scene (module docstring).

    Args:
        geometry: The robot's collision model.
        scene: Chest and table in Σ_0.

    Attributes:
        excluded: ``(body_a, body_b, reason)`` of every body pair not checked for
            self-collision.
        pairs: Per category, the (part, other) index pairs checked (other: a part index,
            or -1 chest, -2 table).
    """

    def __init__(self, geometry: RobotGeometry, scene: Scene):
        self.geometry, self.scene = geometry, scene
        self.robot = geometry.robot
        parts = geometry.parts
        self._objs = [fcl.CollisionObject(shared_fcl_geometry(p.shape)) for p in parts]
        self._env = {
            _CHEST: fcl.CollisionObject(scene.chest.fcl_geometry()),
            _TABLE: fcl.CollisionObject(scene.table.fcl_geometry(), _transform(scene.table_pose)),
        }
        self._mesh = np.array([p.shape.kind == "mesh" for p in parts])
        self._surface = {p.body: fcl.CollisionObject(shared_fcl_geometry(p.surface))
                         for p in parts if p.surface is not None}
        self._has_surface = np.array([p.surface is not None for p in parts])
        self._body = np.array([p.body for p in parts])
        self.surface_calls = 0
        self._offsets = np.array([p.offset for p in parts])
        self._frame = np.array([p.frame for p in parts])
        self._radius = np.array([p.shape.radius for p in parts])
        c = np.array([np.append(p.shape.centre, 1.0) for p in parts])
        self._centre_in_frame = np.einsum("pij,pj->pi", self._offsets, c)[:, :3]
        surf = [p.surface if p.surface is not None else p.shape for p in parts]
        cs = np.array([np.append(sh.centre, 1.0) for sh in surf])
        self._surf_centre = np.einsum("pij,pj->pi", self._offsets, cs)[:, :3]
        self._surf_radius = np.array([sh.radius for sh in surf])
        self._confirmed = False  # whether the last distance was measured on the meshes
        self._signed = fcl.DistanceRequest(enable_signed_distance=True)
        self._unsigned = fcl.DistanceRequest()
        self.exact_calls = 0
        self.validity_samples = 0  # samples searched by :meth:`segment_free`

        def with_role(role):
            return [i for i, p in enumerate(parts) if role in p.roles]

        self.pairs = {
            "patient": np.array([(i, _CHEST) for i in with_role("patient")], dtype=int),
            "probe": np.array([(i, _CHEST) for i in with_role("probe")], dtype=int),
            "table": np.array([(i, _TABLE) for i in with_role("table")], dtype=int),
        }
        decided, disabled = self._srdf_pairs()
        adjacent = [p for p in geometry.adjacent_pairs if p not in decided]
        self.excluded = [(geometry.bodies[a].name, geometry.bodies[b].name, "adjacent")
                         for a, b in adjacent]
        self.excluded += [(geometry.bodies[a].name, geometry.bodies[b].name,
                           f"SRDF disable_collisions ({why or 'no reason given'})")
                          for (a, b), why in disabled.items()]
        skip = set(adjacent) | decided  # the SRDF decides the pairs of its links
        candidates = self._candidate_body_pairs(skip)
        skip = set(adjacent) | set(disabled)
        structural = self._structural(candidates)
        n = geometry.settings.structural_samples
        for a, b in structural:
            same = geometry.bodies[a].frame == geometry.bodies[b].frame
            why = "rigidly connected, " if same else ""
            self.excluded.append((geometry.bodies[a].name, geometry.bodies[b].name,
                                  f"structural ({why}in contact in all {n} random "
                                  "configurations)"))
        skip |= set(structural)
        self.pairs["self"] = self._part_pairs(self._candidate_body_pairs(skip))
        self._group_self_pairs()

    # -- pair bookkeeping ----------------------------------------------------------------
    def _srdf_pairs(self) -> tuple[set[tuple[int, int]], dict[tuple[int, int], str]]:
        """The body pairs an SRDF decides, and those of them it leaves out (with its reason).

        With an SRDF (``[urdf] srdf``), a pair of two of the URDF's link bodies is checked
        unless the SRDF lists it; pairs with one of our bodies (bracket, probe) follow the
        chain's rule. Without one, no pair is decided.
        """
        src = getattr(self.robot.spec, "urdf", None)
        if src is None or src.srdf is None:
            return set(), {}
        index = {b.name: k for k, b in enumerate(self.geometry.bodies)}
        links = [index[lk] for lk, _ in src.links if lk in index]
        decided = {(a, b) for a in links for b in links if a < b}
        disabled = {}
        for p in src.disabled_collisions:
            if p.link1 in index and p.link2 in index and p.link1 != p.link2:
                a, b = sorted((index[p.link1], index[p.link2]))
                disabled[(a, b)] = p.reason
        return decided, disabled

    def _group_self_pairs(self) -> None:
        """Body spheres and ``_body_pairs``: (body a, body b, part-pair indices) of self."""
        g = self.geometry
        nb = len(g.bodies)
        self._body_frame = np.array([b.frame for b in g.bodies])
        self._body_centre = np.zeros((nb, 3))
        self._body_radius = np.zeros(nb)
        for k in range(nb):
            pts = [p.shape.vertices @ p.offset[:3, :3].T + p.offset[:3, 3]
                   for p in g.parts if p.body == k]
            if not pts:
                continue
            v = np.vstack(pts)
            c = 0.5 * (v.min(axis=0) + v.max(axis=0))
            # the sphere must hold the parts' own bounding spheres (primitives are exact)
            r = max(np.linalg.norm(ctr - c) + rad for ctr, rad in
                    ((self._centre_in_frame[i], self._radius[i])
                     for i, p in enumerate(g.parts) if p.body == k))
            self._body_centre[k], self._body_radius[k] = c, r
        groups: dict = {}
        for n, (i, j) in enumerate(self.pairs["self"]):
            key = (g.parts[i].body, g.parts[j].body)
            groups.setdefault(key, []).append(n)
        self._body_pairs = [(a, b, np.array(v, dtype=int)) for (a, b), v in groups.items()]

    def _candidate_body_pairs(self, skip) -> list[tuple[int, int]]:
        nb = len(self.geometry.bodies)
        return [(a, b) for a in range(nb) for b in range(a + 1, nb) if (a, b) not in skip]

    def _part_pairs(self, body_pairs) -> np.ndarray:
        parts = self.geometry.parts
        by_body: dict[int, list[int]] = {}
        for i, p in enumerate(parts):
            if "self" in p.roles:
                by_body.setdefault(p.body, []).append(i)
        out = [(i, j) for a, b in body_pairs for i in by_body.get(a, [])
               for j in by_body.get(b, [])]
        return np.array(out, dtype=int).reshape(-1, 2)

    def pair_bodies(self, category: str, k: int) -> tuple[str, str]:
        """Names of the two bodies of pair ``k`` of a category."""
        i, j = self.pairs[category][k]
        bodies = self.geometry.bodies
        a = bodies[self.geometry.parts[i].body].name
        b = {_CHEST: "chest", _TABLE: "table"}.get(j)
        return a, b if b is not None else bodies[self.geometry.parts[j].body].name

    # -- bounds and exact distances ------------------------------------------------------
    def part_poses(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (M, n_parts, 3, 3) and translations (M, n_parts, 3) of the parts."""
        M, P = frames.shape[0], len(self._frame)
        R, t = np.empty((M, P, 3, 3)), np.empty((M, P, 3))
        for k in np.unique(self._frame):
            idx = np.flatnonzero(self._frame == k)
            A = frames[:, k, :3, :3]
            R[:, idx] = A[:, None] @ self._offsets[None, idx, :3, :3]
            t[:, idx] = np.swapaxes(A @ self._offsets[idx, :3, 3].T, 1, 2)
            t[:, idx] += frames[:, None, k, :3, 3]
        return R, t

    def _centres(self, frames: np.ndarray) -> np.ndarray:
        """World centres of the parts' bounding spheres, (M, n_parts, 3)."""
        out = np.empty(frames.shape[:1] + (len(self._frame), 3))
        for k in np.unique(self._frame):
            idx = np.flatnonzero(self._frame == k)
            F = frames[:, k]
            out[:, idx] = np.swapaxes(F[:, :3, :3] @ self._centre_in_frame[idx].T, 1, 2)
            out[:, idx] += F[:, None, :3, 3]
        return out

    def lower_bounds(self, frames: np.ndarray, c: np.ndarray | None = None) -> dict:
        """Conservative lower bounds of every pair's distance, (M, n_pairs) per category.

        Args:
            frames: (M, nq+1, 4, 4) joint frames.
            c: Their bounding-sphere centres (:meth:`_centres`), if already computed.
        """
        c = self._centres(frames) if c is None else c
        r = self._radius
        out = {}
        for cat in ("patient", "probe"):
            i = self.pairs[cat][:, 0]
            out[cat] = self.scene.chest_lower_bound(c[:, i], r[i])
        i = self.pairs["table"][:, 0]
        out["table"] = self.scene.table_lower_bound(c[:, i], r[i])
        cb = self._body_centres(frames)
        a = np.array([bp[0] for bp in self._body_pairs], dtype=int)
        b = np.array([bp[1] for bp in self._body_pairs], dtype=int)
        d = cb[:, a] - cb[:, b]
        out["self"] = (np.sqrt(np.einsum("mpk,mpk->mp", d, d))
                       - (self._body_radius[a] + self._body_radius[b]))
        return out

    def _body_centres(self, frames: np.ndarray) -> np.ndarray:
        """World centres of the bodies' bounding spheres, (M, n_bodies, 3)."""
        out = np.empty(frames.shape[:1] + (len(self._body_frame), 3))
        for k in np.unique(self._body_frame):
            idx = np.flatnonzero(self._body_frame == k)
            F = frames[:, k]
            out[:, idx] = np.swapaxes(F[:, :3, :3] @ self._body_centre[idx].T, 1, 2)
            out[:, idx] += F[:, None, :3, 3]
        return out

    def distance(self, category: str, k: int, F: np.ndarray) -> float:
        """FCL distance of pair ``k`` of a category at one configuration.

        Args:
            category: One of :data:`CATEGORIES`.
            k: Pair index in ``pairs[category]``.
            F: (nq+1, 4, 4) joint frames of the configuration.

        Returns:
            Distance [m]; negative (penetration depth) or 0 in contact.
        """
        R, t = self.part_poses(F[None])
        return self._distance(category, k, R[0], t[0])

    def _distance(self, category: str, k: int, R: np.ndarray, t: np.ndarray) -> float:
        """:meth:`distance` from the part poses ``R`` (n_parts, 3, 3), ``t`` (n_parts, 3)."""
        i, j = self.pairs[category][k]
        if j >= 0:
            return self._pair_distance(i, j, R[i], t[i], R[j], t[j])
        return self._pair_distance(i, j, R[i], t[i], None, None)

    def _pair_distance(self, i, j, Ri, ti, Rj, tj) -> float:
        """FCL distance of part i (pose Ri, ti) to part j (Rj, tj) or to the chest/table."""
        self._confirmed = False
        a = self._objs[i]
        a.setRotation(Ri)
        a.setTranslation(ti)
        if j >= 0:
            other, mesh = self._objs[j], self._mesh[i] or self._mesh[j]
            other.setRotation(Rj)
            other.setTranslation(tj)
        else:
            other, mesh = self._env[j], self._mesh[i]
        self.exact_calls += 1
        d = fcl.distance(a, other, self._unsigned if mesh else self._signed,
                         fcl.DistanceResult())
        if mesh:
            return max(d, 0.0)
        if d <= 0.0 and (self._has_surface[i] or (j >= 0 and self._has_surface[j])):
            return self._confirm(i, j, Ri, ti, Rj, tj, d)
        return d

    def _confirm(self, i, j, Ri, ti, Rj, tj, d_cover: float) -> float:
        """Distance on the meshes where the convex covers touch (module docstring)."""
        self.surface_calls += 1
        a = self._surface_object(i, Ri, ti)
        b = self._env[j] if j < 0 else self._surface_object(j, Rj, tj)
        d = fcl.distance(a, b, self._unsigned, fcl.DistanceResult())
        self._confirmed = d > 0.0
        return d if d > 0.0 else d_cover

    def _surface_object(self, i: int, R, t):
        if not self._has_surface[i]:
            return self._objs[i]  # already placed: the part is exact
        obj = self._surface[self._body[i]]
        obj.setRotation(R)
        obj.setTranslation(t)
        return obj

    def _poses_at(self, i: int, F: np.ndarray, idx: np.ndarray):
        """Rotations (n, 3, 3) and translations (n, 3) of part i at samples ``idx`` of F."""
        A = F[idx, self._frame[i]]
        off = self._offsets[i]
        R = A[:, :3, :3] @ off[:3, :3]
        t = A[:, :3, :3] @ off[:3, 3] + A[:, :3, 3]
        return R, t

    def _structural(self, candidates) -> list[tuple[int, int]]:
        """Body pairs in contact in every random configuration (see module docstring)."""
        n = self.geometry.settings.structural_samples
        if n == 0 or not candidates:
            return []
        rng = np.random.default_rng(self.geometry.settings.seed)
        prism = self.robot.geometry.prismatic
        lo = np.where(prism, self.robot.lower, np.maximum(self.robot.lower, -np.pi))
        hi = np.where(prism, self.robot.upper, np.minimum(self.robot.upper, np.pi))
        frames = chain_frames(self.robot.geometry, rng.uniform(lo, hi, size=(n, self.robot.nq)))
        saved = self.pairs.get("self")
        c = self._centres(frames)
        out = []
        for a, b in candidates:
            self.pairs["self"] = self._part_pairs([(a, b)])
            if not len(self.pairs["self"]):
                continue
            i, j = self.pairs["self"].T
            lb = np.linalg.norm(c[:, i] - c[:, j], axis=-1) - self._radius[i] - self._radius[j]
            if (lb > 0).all(axis=1).any():
                continue
            if all(any(self.distance("self", k, F) <= 0 for k in np.flatnonzero(lb[s] <= 0))
                   for s, F in enumerate(frames)):
                out.append((a, b))
        self.pairs["self"] = saved if saved is not None else np.zeros((0, 2), dtype=int)
        return out

    # -- groups --------------------------------------------------------------------------
    def _motion(self, i: int, j: int, F: np.ndarray, cache: dict, surface: bool) -> np.ndarray:
        """Bound on the change of the distance of parts i, j between consecutive samples [m].

        The distance of two bodies changes by at most the displacement of one of them seen
        from the other, ``|Δc_b^a| + r_b ‖ΔR_ab‖₂`` with ``T_ab = T_a⁻¹ T_b`` the pose of the
        part on the later frame in the earlier one's frame (the chest and the table are on
        the base frame), so joints outside the chain between them do not count. With
        ``surface`` the bounding sphere of the whole body mesh is used (for distances
        measured on the meshes, see :meth:`_confirm`).
        """
        if j < 0:
            fa, fb, mover = 0, self._frame[i], i
        else:
            fa, fb = self._frame[i], self._frame[j]
            mover = j if fb >= fa else i
            fa, fb = min(fa, fb), max(fa, fb)
        key = (fa, fb)
        if key not in cache:
            T = F[:, fb] if fa == 0 else rigid_inverse(F[:, fa]) @ F[:, fb]
            dR = np.linalg.norm(np.diff(T[:, :3, :3], axis=0), axis=(-2, -1)) / np.sqrt(2)
            cache[key] = (T, dR)
        T, dR = cache[key]
        mkey = (key, mover, surface)
        if mkey not in cache:
            centre = (self._surf_centre if surface else self._centre_in_frame)[mover]
            radius = (self._surf_radius if surface else self._radius)[mover]
            dc = np.diff(T[:, :3, :3] @ centre + T[:, :3, 3], axis=0)
            cache[mkey] = np.sqrt(np.einsum("ij,ij->i", dc, dc)) + radius * dR
        return cache[mkey]

    def _category(self, cat, L, frames, offset, centres=None,
                  threshold: float = math.inf) -> CategoryResult:
        """First contact and minimum clearance of one group in one category.

        Args:
            cat: Category.
            L: (m, k) lower bounds of the group's samples and the category's pairs [m]; for
                ``self`` the bounds of the body pairs (:attr:`_body_pairs`), refined to part
                pairs only for the body pairs that get walked.
            frames: Frames of the chunk.
            offset: Index of the group's first sample in ``frames``.
            centres: The chunk's part sphere centres (:meth:`_centres`), if computed.
            threshold: Initial search threshold; 0 searches contacts only (the clearance
                returned is then that of the pairs measured, ``inf`` if none was).

        See the module docstring: after an FCL distance d at sample s the walk resumes at
        the first sample s' with ``Σ_{s ≤ t < s'} δ_t ≥ d − threshold`` (δ from
        :meth:`_motion`, with the whole body's sphere when d was measured on the meshes).
        """
        m, k = L.shape
        if k == 0:
            return CategoryResult(float("inf"), None, None)
        w = _Walk(m, frames[offset:offset + m])
        w.thr = threshold
        if centres is not None:
            w.cache["centres"] = centres[offset:offset + m]
        lmin = L.min(axis=0)
        for p in np.argsort(lmin, kind="stable"):
            if lmin[p] > w.thr:
                break  # sorted by their smallest bound: none of the rest qualifies
            if cat != "self":
                self._walk_pair(cat, int(p), L[:, p], w)
                continue
            sub = self._body_pairs[p][2]  # the part pairs of this body pair
            Lp = self._self_bounds(sub, w)
            pmin = Lp.min(axis=0)
            for q in np.argsort(pmin, kind="stable"):
                if pmin[q] > w.thr:
                    break
                self._walk_pair(cat, int(sub[q]), Lp[:, q], w)
        if w.first is not None:
            s, p, d = w.first
            c = Contact(s, d, *self.pair_bodies(cat, p))
            return CategoryResult(d, c, c)
        s, p = w.best_at
        return CategoryResult(w.best, Contact(s, w.best, *self.pair_bodies(cat, p)), None)

    def _self_bounds(self, sub: np.ndarray, w: _Walk) -> np.ndarray:
        """Sphere bounds (m, len(sub)) of self part pairs ``sub`` over a group's samples."""
        if "centres" not in w.cache:
            w.cache["centres"] = self._centres(w.F)
        c = w.cache["centres"]
        i, j = self.pairs["self"][sub].T
        d = c[:, i] - c[:, j]
        return np.sqrt(np.einsum("mpk,mpk->mp", d, d)) - (self._radius[i] + self._radius[j])

    def _walk_pair(self, cat: str, p: int, lp: np.ndarray, w: _Walk) -> None:
        """Walk pair ``p`` of a category along a group's samples (conservative advancement)."""
        cand = np.flatnonzero(lp[:w.first_s] <= w.thr)
        if not cand.size:
            return
        F, m = w.F, w.m
        i, j = (int(v) for v in self.pairs[cat][p])
        Ri, ti = self._poses_at(i, F, cand)
        Rj, tj = self._poses_at(j, F, cand) if j >= 0 else (Ri, ti)
        bounds = lp[cand].tolist()
        samples = cand.tolist()
        P = {}
        n, ptr = len(samples), 0
        while ptr < n:
            s = samples[ptr]
            if s >= w.first_s:
                break
            if bounds[ptr] > w.thr:
                ptr += 1
                continue
            d = self._pair_distance(i, j, Ri[ptr], ti[ptr], Rj[ptr] if j >= 0 else None,
                                    tj[ptr] if j >= 0 else None)
            if d <= 0.0:
                w.first_s, w.first, w.thr = s, (s, p, d), 0.0
                return
            if d < w.best:
                w.best, w.best_at = d, (s, p)
                w.thr = min(w.thr, max(0.0, d - max(CLEARANCE_ABS_TOL,
                                                    CLEARANCE_REL_TOL * d)))
            if m == 1:
                return
            surface = self._confirmed
            if surface not in P:  # prefix sums of the motion bound: Σ δ over [s, s')
                dp = self._motion(i, j, F, w.cache, surface)
                P[surface] = np.concatenate([[0.0], np.cumsum(dp)]).tolist()
            Pk = P[surface]
            # next sample whose distance may fall to thr: P[s'] - P[s] >= d - thr; without
            # contact, thr is lowered by the motion bound of one sample step (resolution)
            thr = w.thr if w.first is not None or w.thr == 0.0 else max(
                0.0, w.thr - (Pk[s + 1] - Pk[s] if s + 1 < len(Pk) else 0.0))
            nxt = max(bisect.bisect_left(Pk, Pk[s] + (d - thr)), s + 1)
            ptr = bisect.bisect_left(samples, nxt, ptr + 1)

    def segment_free(self, Q: np.ndarray, cats=CATEGORIES) -> bool:
        """Whether no sample of ``Q`` is in contact in any of ``cats`` (contact search only).

        The same walk as :meth:`check_groups` with the threshold at 0: a sample is in
        contact exactly when :meth:`check_groups` would report a contact there.

        Args:
            Q: (m, nq) configurations (a state or the samples of a motion).
            cats: Categories that must be free of contact.
        """
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        frames = chain_frames(self.robot.geometry, Q)
        c = self._centres(frames)
        lbs = self.lower_bounds(frames, c)
        self.validity_samples += len(Q)
        return not any(self._category(cat, lbs[cat], frames, 0, c, 0.0).in_contact
                       for cat in cats)

    def check_groups(self, groups: list[np.ndarray], progress=None, workers: int = 1) -> list:
        """Clearances of groups of configurations.

        Args:
            groups: Each an (m, nq) array of configurations (a configuration or a path).
            progress: Optional callable ``progress(done, total)`` in samples.
            workers: Processes to share the groups among (``fork`` start method; groups are
                dealt round-robin, results come back in order).

        Returns:
            Per group, ``{category: CategoryResult}``.
        """
        if workers > 1 and len(groups) >= 2 * workers:
            return self._check_parallel(groups, workers, progress)
        results: list[dict] = []
        total = sum(len(g) for g in groups)
        done, start = 0, 0
        while start < len(groups):
            stop, m = start, 0
            while stop < len(groups) and (m == 0 or m + len(groups[stop]) <= _CHUNK):
                m += len(groups[stop])
                stop += 1
            Q = np.concatenate(groups[start:stop])
            frames = chain_frames(self.robot.geometry, Q)
            c = self._centres(frames)
            lbs = self.lower_bounds(frames, c)
            a = 0
            for g in groups[start:stop]:
                b = a + len(g)
                results.append({cat: self._category(cat, lbs[cat][a:b], frames, a, c)
                                for cat in CATEGORIES})
                a = b
            done += m
            start = stop
            if progress is not None:
                progress(done, total)
        return results

    def _check_parallel(self, groups, workers: int, progress) -> list:
        """:meth:`check_groups` in ``workers`` forked processes."""
        global _SHARED
        try:
            ctx = multiprocessing.get_context("fork")
        except ValueError:
            raise OptdesignError("collision checks with workers > 1 need the 'fork' start "
                                 "method (Linux); use workers=1") from None
        _SHARED = (self, groups)
        try:
            with ctx.Pool(workers) as pool:
                shares = pool.map(_check_share, [(k, workers) for k in range(workers)])
        finally:
            _SHARED = None
        results: list = [None] * len(groups)
        for k, (res, calls, surf) in enumerate(shares):
            results[k::workers] = res
            self.exact_calls += calls
            self.surface_calls += surf
        if progress is not None:
            total = sum(len(g) for g in groups)
            progress(total, total)
        return results


_SHARED = None  # (checker, groups) seen by forked workers


def _check_share(args):
    """Worker: check every ``workers``-th group starting at ``k``."""
    k, workers = args
    checker, groups = _SHARED
    checker.exact_calls = checker.surface_calls = 0
    res = checker.check_groups(groups[k::workers])
    return res, checker.exact_calls, checker.surface_calls
