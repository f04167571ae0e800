"""Mesh utilities: convex slab covers of link meshes, primitive meshes, FCL geometries.

A link mesh is replaced (``link_shapes = "convex"``) by the convex hulls of ``k`` slabs cut
along its principal axis. Each slab's hull is built from the mesh vertices inside the slab
plus the points where mesh edges cross the two cutting planes: the solid slab's boundary
is made of triangle pieces and planar caps whose corners are all among those points, so the
hull contains the slab, and the union of the hulls contains the mesh (clearances computed
on it are never larger than on the mesh).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import fcl
import numpy as np
import trimesh

from optdesign.errors import InputError


@dataclass(frozen=True, eq=False)
class Shape:
    """A collision shape in its own frame, with a mesh for bounds and plots.

    Attributes:
        kind: ``convex``, ``mesh``, ``cylinder``, ``box`` or ``sphere``.
        vertices: (V, 3) mesh vertices in the shape frame [m].
        faces: (F, 3) triangle indices.
        dims: Primitive dimensions: cylinder (radius, length), box (x, y, z), sphere (r,).
        centre: Centre of the bounding sphere in the shape frame [m].
        radius: Radius of the bounding sphere, which contains the whole shape [m].
    """

    kind: str
    vertices: np.ndarray
    faces: np.ndarray
    dims: tuple[float, ...] = ()
    centre: np.ndarray | None = None
    radius: float = 0.0

    def fcl_geometry(self):
        """A new FCL collision geometry of this shape."""
        if self.kind == "cylinder":
            return fcl.Cylinder(*self.dims)
        if self.kind == "box":
            return fcl.Box(*self.dims)
        if self.kind == "sphere":
            return fcl.Sphere(*self.dims)
        if self.kind == "convex":
            flat = np.hstack([np.full((len(self.faces), 1), 3), self.faces]).ravel()
            return fcl.Convex(np.ascontiguousarray(self.vertices), len(self.faces), flat)
        model = fcl.BVHModel()
        model.beginModel(len(self.vertices), len(self.faces))
        model.addSubModel(np.ascontiguousarray(self.vertices), np.ascontiguousarray(self.faces))
        model.endModel()
        return model


#: FCL geometries of the shapes, built once per shape (the link covers are cached per mesh
#: file, :func:`mesh_cover`, so every design of a search shares them).
_SHARED_GEOMETRY: "weakref.WeakKeyDictionary[Shape, object]" = weakref.WeakKeyDictionary()


def shared_fcl_geometry(shape: Shape):
    """The FCL geometry of ``shape``, built on first use and shared afterwards.

    An FCL geometry holds no pose (its :class:`fcl.CollisionObject` does), so collision
    objects of any number of checkers may share it; building a link's bounding-volume
    hierarchy once instead of at every design is what this saves.
    """
    geometry = _SHARED_GEOMETRY.get(shape)
    if geometry is None:
        geometry = _SHARED_GEOMETRY[shape] = shape.fcl_geometry()
    return geometry


def _bounded(kind, vertices, faces, dims=(), exact_radius=None) -> Shape:
    v = np.asarray(vertices, dtype=float)
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    radius = float(np.linalg.norm(v - centre, axis=1).max())
    if exact_radius is not None:
        centre, radius = np.zeros(3), exact_radius
    return Shape(kind, v, np.asarray(faces, dtype=np.int64), tuple(float(d) for d in dims),
                 centre, radius)


def cylinder(radius: float, length: float, sections: int = 24) -> Shape:
    """Cylinder along z, centred on the origin.

    Args:
        radius: Radius [m].
        length: Length along z [m].
        sections: Facets of the plotting/bounding mesh (its rim vertices lie on the circle).
    """
    m = trimesh.creation.cylinder(radius=radius, height=length, sections=sections)
    return _bounded("cylinder", m.vertices, m.faces, (radius, length),
                    exact_radius=float(np.hypot(radius, length / 2)))


def box(extents) -> Shape:
    """Box with the given full extents (x, y, z) [m], centred on the origin."""
    m = trimesh.creation.box(extents=extents)
    return _bounded("box", m.vertices, m.faces, tuple(extents),
                    exact_radius=float(np.linalg.norm(extents) / 2))


def sphere(radius: float) -> Shape:
    """Sphere of the given radius [m] at the origin."""
    m = trimesh.creation.icosphere(subdivisions=1, radius=radius)
    return _bounded("sphere", m.vertices, m.faces, (radius,), exact_radius=radius)


def convex(points: np.ndarray) -> Shape:
    """Convex hull of points [m] as an ``fcl.Convex`` shape."""
    h = trimesh.convex.convex_hull(np.asarray(points, dtype=float))
    return _bounded("convex", h.vertices, h.faces)


def mesh_shape(mesh: trimesh.Trimesh) -> Shape:
    """The mesh itself as an ``fcl.BVHModel`` shape."""
    return _bounded("mesh", mesh.vertices, mesh.faces)


class MeshError(InputError):
    """A collision mesh is missing or unreadable.

    Attributes:
        path: The mesh file.
        link: The link it belongs to (or None).
    """

    def __init__(self, path, problem: str, link: str | None = None):
        self.path, self.link = Path(path), link
        whose = f" of link {link}" if link else ""
        super().__init__(f"collision mesh{whose} {problem}: {path} (the meshes come from "
                         "the example-robot-data package: reinstall it, or check "
                         "optdesign.reference_models)")


def load_mesh(path, link: str | None = None) -> trimesh.Trimesh:
    """Load an STL collision mesh (metres) as one triangle mesh.

    Raises:
        MeshError: The file is missing, unreadable or holds no triangles.
    """
    if not Path(path).is_file():
        raise MeshError(path, "is missing", link)
    try:
        m = trimesh.load(str(path), force="mesh")
    except (OSError, ValueError) as exc:
        raise MeshError(path, f"cannot be read ({exc})", link) from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise MeshError(path, "holds no triangles", link)
    return m


def slab_points(vertices: np.ndarray, edges: np.ndarray, axis: np.ndarray,
                cuts: np.ndarray) -> list[np.ndarray]:
    """Points whose convex hulls cover the slabs between successive ``cuts`` along ``axis``.

    Args:
        vertices: (V, 3) mesh vertices [m].
        edges: (E, 2) unique mesh edges.
        axis: Unit cutting direction, shape (3,).
        cuts: Increasing plane offsets along ``axis`` [m], first ≤ min, last ≥ max.

    Returns:
        One (K, 3) point array per slab: its vertices and the edge–plane crossings of its
        two bounding planes.
    """
    t = vertices @ axis
    a, b = edges[:, 0], edges[:, 1]
    out = []
    for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
        pts = [vertices[(t >= lo) & (t <= hi)]]
        for c in (lo, hi):
            cross = (t[a] - c) * (t[b] - c) < 0
            if cross.any():
                w = ((c - t[a[cross]]) / (t[b[cross]] - t[a[cross]]))[:, None]
                pts.append(vertices[a[cross]] + w * (vertices[b[cross]] - vertices[a[cross]]))
        out.append(np.vstack(pts))
    return out


def convex_pieces(mesh: trimesh.Trimesh, max_aspect: float = 1.5) -> list[Shape]:
    """Cover a mesh by the convex hulls of slabs cut along its principal axis.

    Args:
        mesh: The link mesh [m].
        max_aspect: Largest slab length over the mesh's width across the axis [-].

    Returns:
        Convex shapes whose union contains the mesh (see module docstring).
    """
    v = np.asarray(mesh.vertices, dtype=float)
    c = v.mean(axis=0)
    _, _, vt = np.linalg.svd(v - c, full_matrices=False)
    axis = vt[0]
    t = (v - c) @ axis
    length = t.max() - t.min()
    across = v - c - np.outer(t, axis)
    width = 2.0 * np.linalg.norm(across, axis=1).max()
    k = int(np.clip(np.ceil(length / (max_aspect * max(width, 1e-9))), 1, 8))
    cuts = np.linspace(t.min(), t.max(), k + 1) + c @ axis
    cuts[0], cuts[-1] = cuts[0] - 1e-12, cuts[-1] + 1e-12
    pieces = slab_points(v, np.asarray(mesh.edges_unique), axis, cuts)
    return [convex(p) for p in pieces if len(p) >= 4]


def segment_frame(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """4×4 frame with origin at the midpoint of p0→p1 and z along it (for a cylinder)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    n = np.linalg.norm(d)
    z = d / n if n > 0 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, 0.5 * (p0 + p1)
    return T


@dataclass(frozen=True, eq=False)
class MeshCover:
    """A link mesh, its convex slab cover and whether the mesh is itself convex.

    Attributes:
        surface: The mesh as a ``mesh`` (BVH) shape.
        pieces: Convex shapes whose union contains the mesh.
        convex: The mesh is convex (hull volume within 0.1 % of its volume), so the
            cover is the mesh itself and needs no confirmation.
    """

    surface: Shape
    pieces: tuple[Shape, ...]
    convex: bool


@lru_cache(maxsize=64)
def mesh_cover(path: str, max_aspect: float, link: str | None = None) -> MeshCover:
    """Load a mesh and build its convex cover (cached per file and ``max_aspect``)."""
    mesh = load_mesh(path, link)
    convex_mesh = bool(mesh.is_watertight and mesh.convex_hull.volume <= 1.001 * mesh.volume)
    pieces = tuple(convex_pieces(mesh, max_aspect))
    return MeshCover(mesh_shape(mesh), pieces, convex_mesh)
