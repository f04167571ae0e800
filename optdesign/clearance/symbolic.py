"""The clearance proxy in CasADi, for the lifted NLP (issue 5).

Per point i and sphere j of the cover (:mod:`.spheres`) the NLP gets one variable
``t_ij`` (the root of Eberly's function, :mod:`.distance` eq. D1) and the constraints

    (a u/(t + a²))² + (b v/(t + b²))² − 1 = 0,   t ≥ −b²                         (D1)
    t · √(u²/(t + a²)² + v²/(t + b²)²) − r_j ≥ c_j + m                           (D2)
    z_j − z_table − r_j ≥ c_j + m                                                (table)

with ``(u, v)`` the sphere centre relative to the chest axis (both depend on q_i and on the
design, p_s included), c_j the required clearance and m the NLP margin. (D1) has a single
root on ``t > −b²``, so t is the distance parameter of the nearest point and (D2) is the
exact signed distance: the same numbers as the nested evaluator's proxy.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from optdesign.robots.symbolic import symbolic_frames


def sphere_centres_sx(model, frames) -> tuple[list, list]:
    """Centres (SX 3-vectors) and radii of every sphere from the extended frames (SX)."""
    centres, radii = [], []
    for k, c, r in zip(model.frame, model.local, model.radius, strict=True):
        F = frames[int(k)]
        centres.append(F[:3, :3] @ ca.DM(c) + F[:3, 3])
        radii.append(float(r))
    for (ka, kb), s, rho, h, cut in zip(model.seg_frames, model.seg_s, model.seg_rho,
                                        model.seg_h, model.seg_cut, strict=True):
        pa, pb = frames[int(ka)][:3, 3], frames[int(kb)][:3, 3]
        L = ca.norm_2(pb - pa)
        kept = ca.fmax(L - cut, 0.0) if cut > 0 else L
        frac = s * kept / ca.fmax(L, 1e-12) if cut > 0 else s
        centres.append((1.0 - frac) * pa + frac * pb)
        radii.append(ca.sqrt(rho ** 2 + 0.25 * h ** 2 * kept ** 2))
    return centres, radii


class SymbolicClearance:
    """Clearance constraints of one robot (module docstring).

    Args:
        proxy: The nested evaluator's :class:`~optdesign.clearance.spheres.ClearanceProxy`.
    """

    def __init__(self, proxy):
        self.proxy = proxy
        self.frames = symbolic_frames(proxy.spec)
        self.size = proxy.model.size
        self.margin = float(proxy.settings.nlp_margin)

    def point(self, q, p, p_s, t) -> tuple[ca.SX, ca.SX, np.ndarray]:
        """Constraints of one point.

        Args:
            q: SX joints.
            p: SX end-effector design (``design_names`` order).
            p_s: SX placement of Σ_S in Σ_0 (3,) [m].
            t: SX (S,) roots of (D1).

        Returns:
            ``(eq, ineq, lower)``: equality residuals (D1), inequalities (D2, table) and
            their lower bounds ``c_j + m``.
        """
        px = self.proxy
        a, b = px.a, px.b
        frames = self.frames(q, p)
        centres, radii = sphere_centres_sx(px.model, frames)
        req = px.required + self.margin
        eq, ineq, lower = [], [], []
        for j, (c, r) in enumerate(zip(centres, radii, strict=True)):
            if px.settings.chest:
                u = c[0] - p_s[0]
                v = c[2] - p_s[2] + b
                ea, eb = 1.0 / (t[j] + a * a), 1.0 / (t[j] + b * b)
                eq.append((a * u * ea) ** 2 + (b * v * eb) ** 2 - 1.0)
                ineq.append(t[j] * ca.sqrt((u * ea) ** 2 + (v * eb) ** 2) - r)
                lower.append(req[j])
            if px.settings.table:
                ineq.append(c[2] - p_s[2] - px.top_z - r)
                lower.append(req[j])
        return ca.vertcat(*eq), ca.vertcat(*ineq), np.array(lower)

    @property
    def t_lower(self) -> float:
        """Lower bound of every t [m²] (just above −b², where (D1) has its pole)."""
        return -self.proxy.b ** 2 * (1.0 - 1e-9)
