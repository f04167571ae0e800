"""The patient's chest and the examination table, placed in the robot base frame.

Σ_S is parallel to Σ_0 and at ``p_s`` (paper 001, eq. 3), so both bodies are translated
only. The chest is the closed elliptic cylinder of the patient file (semi-axes a, b, axis
at z = −b, torso ``y ∈ torso_y_range``) as a convex polyhedron (``fcl.Convex``, vertices
on the ellipse, so it lies inside the analytic surface by at most the sagitta, 0.1 mm at
128 sections). Convex means solid: a body wholly inside the chest is in collision. The
table is the box of :meth:`ExamTable.box`.

Conservative lower bounds used by the prefilter (:mod:`.checks`), valid for the analytic
chest (which contains the polyhedron): the gauge ``f(x, z) = ‖((x)/a, (z + b)/b)‖`` is
Lipschitz with constant ``1/min(a, b)``, so a point with ``f > 1`` lies at least
``(f − 1)·min(a, b)`` from the ellipse; with the distance outside the torso's y range
``d_y``, the distance to the closed cylinder is at least ``hypot(max(d_e, 0), d_y)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optdesign.collision import meshes as ms
from optdesign.errors import InputError
from optdesign.patient.model import Patient


@dataclass(frozen=True, eq=False)
class Scene:
    """Patient chest and table in the robot base frame.

    Attributes:
        patient: The patient model.
        p_s: Origin of Σ_S in Σ_0, shape (3,) [m].
        chest: The chest polyhedron in Σ_0.
        table: The table box (shape centred on its own frame).
        table_pose: (4, 4) pose of the table box in Σ_0.
        table_centre: Table centre in Σ_0, shape (3,) [m].
        table_half: Table half-extents, shape (3,) [m].
    """

    patient: Patient
    p_s: np.ndarray
    chest: ms.Shape
    table: ms.Shape
    table_pose: np.ndarray
    table_centre: np.ndarray
    table_half: np.ndarray

    def chest_lower_bound(self, c: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Lower bound of the distance from spheres to the chest (module docstring).

        Args:
            c: (..., 3) sphere centres in Σ_0 [m].
            r: Radii, broadcastable to ``c[..., 0]`` [m].

        Returns:
            Lower bounds [m] (≤ 0 where the sphere may touch the chest).
        """
        P = self.patient
        a, b = P.semi_axis_lateral, P.semi_axis_vertical
        x = c[..., 0] - self.p_s[0]
        y = c[..., 1] - self.p_s[1]
        z = c[..., 2] - self.p_s[2]
        f = np.hypot(x / a, (z + b) / b)
        d_e = np.maximum((f - 1.0) * min(a, b), 0.0)
        y0, y1 = P.torso_y_range
        d_y = np.maximum(np.maximum(y0 - y, y - y1), 0.0)
        return np.hypot(d_e, d_y) - r

    def table_lower_bound(self, c: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Distance from spheres to the table box (exact for the sphere) [m]."""
        d = np.maximum(np.abs(c - self.table_centre) - self.table_half, 0.0)
        return np.linalg.norm(d, axis=-1) - r


def chest_mesh(patient: Patient, sections: int = 128) -> ms.Shape:
    """The closed elliptic-cylinder chest in Σ_S as a convex shape.

    Args:
        patient: The patient model (semi-axes, torso range).
        sections: Number of vertices around the ellipse.
    """
    a, b = patient.semi_axis_lateral, patient.semi_axis_vertical
    t = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    ring = np.stack([a * np.cos(t), np.zeros_like(t), -b + b * np.sin(t)], axis=1)
    pts = []
    for y in patient.torso_y_range:
        r = ring.copy()
        r[:, 1] = y
        pts.append(r)
    return ms.convex(np.vstack(pts))


def build_scene(patient: Patient, p_s, *, sections: int = 128) -> Scene:
    """Place the chest and the table at ``p_s``.

    Args:
        patient: The patient model.
        p_s: Origin of Σ_S in Σ_0, shape (3,) [m].
        sections: Facets around the chest ellipse.

    Raises:
        InputError: ``p_s`` is not 3 finite numbers.
    """
    p_s = np.asarray(p_s, dtype=float)
    if p_s.shape != (3,) or not np.isfinite(p_s).all():
        raise InputError(f"p_s must be 3 finite numbers [m], got {p_s!r}")
    local = chest_mesh(patient, sections)
    chest = ms.Shape("convex", local.vertices + p_s, local.faces, (), local.centre + p_s,
                     local.radius)
    centre, half = patient.table.box()
    centre = centre + p_s
    pose = np.eye(4)
    pose[:3, 3] = centre
    table = ms.box(2.0 * half)
    return Scene(patient, p_s.copy(), chest, table, pose, centre, half)
