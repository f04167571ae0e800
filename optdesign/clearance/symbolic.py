"""The clearance proxy in CasADi, for the lifted NLP.

Per point i and sphere j of the cover (:mod:`.spheres`) the NLP gets one variable
``t_ij`` (the root of Eberly's function, :mod:`.distance` eq. D1) and the constraints

    (a u/(t + a²))² + (b v/(t + b²))² − 1 = 0,   t ≥ −b²                         (D1)
    t · √(u²/(t + a²)² + v²/(t + b²)²) − r_j ≥ c_j + m                           (D2)
    z_j − z_table − r_j ≥ c_j + m                                                (table)

with ``(u, v)`` the sphere centre relative to the chest axis (both depend on q_i and on the
design, p_s included), c_j the required clearance and m the NLP margin. (D1) has a single
root on ``t > −b²``, so t is the distance parameter of the nearest point and (D2) is the
exact signed distance: the same numbers as the nested evaluator's proxy.

Self-collision (:class:`~optdesign.clearance.spheres.SelfModel`): per point and
checked body pair k one smooth constraint on the soft minimum of its sphere–sphere distances
``d_ij = ‖c_i − c_j‖ − r_i − r_j``,

    −τ · log Σ_(i,j) ∈ k exp(−d_ij / τ)  ≥  s + m                                 (S)

(``τ`` = :data:`SOFTMIN_LENGTH`, s the required self-clearance). The soft minimum is a
lower bound of the minimum (by at most τ · log of the number of pairs near the minimum),
so (S) implies the nested evaluator's test ``min d_ij ≥ s``; one constraint per body pair
instead of one per sphere pair (~1400–1900 per point) keeps the NLP small, and the soft
minimum is smooth where the nearest sphere pair changes.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from optdesign.kinematics.symbolic import symbolic_frames

#: τ of the soft minimum (S) [m]: the constraint is at most τ · log(pairs near the minimum)
#: (a few mm) stricter than the nested test.
SOFTMIN_LENGTH = 0.002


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


def self_pair_distances_sx(model, frames) -> ca.SX:
    """SX vector of ``‖c_i − c_j‖ − r_i − r_j`` for every sphere pair of a SelfModel."""
    centres, radii = sphere_centres_sx(model, frames)
    out = []
    for i, j in model.pairs:
        d = centres[int(i)] - centres[int(j)]
        out.append(ca.sqrt(ca.dot(d, d)) - radii[int(i)] - radii[int(j)])
    return ca.vertcat(*out)


def self_softmin_sx(model, pair_distances: ca.SX) -> ca.SX:
    """SX vector (K,): the soft minimum (S) of every checked body pair's distances."""
    out = []
    for k in range(len(model.body_pairs)):
        idx = np.flatnonzero(model.pair_body == k)
        out.append(-SOFTMIN_LENGTH * ca.logsumexp(-pair_distances[idx.tolist()]
                                                  / SOFTMIN_LENGTH))
    return ca.vertcat(*out)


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
            ``(eq, ineq, lower)``: equality residuals (D1), inequalities (D2, table per
            sphere, then (S) per checked body pair) and their lower bounds ``c_j + m``
            (``s + m`` for (S)).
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
        sm = px.self_model
        if sm is not None and len(sm.body_pairs):
            ineq.append(self_softmin_sx(sm, self_pair_distances_sx(sm, frames)))
            lower += [px.settings.self_clearance + self.margin] * len(sm.body_pairs)
        return ca.vertcat(*eq), ca.vertcat(*ineq), np.array(lower)

    @property
    def t_lower(self) -> float:
        """Lower bound of every t [m²] (just above −b², where (D1) has its pole)."""
        return -self.proxy.b ** 2 * (1.0 - 1e-9)
