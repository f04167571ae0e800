"""Constant joint placements of a chain under a design, shared by every back end.

Each DH row becomes ``placement_i · J(q_i)`` with ``J`` a rotation about (revolute) or a
translation along (prismatic) the local z axis, so that

    ``T_0C(q) = P_0 J(q_0) P_1 J(q_1) … P_{n-1} J(q_{n-1}) P_tip``

where ``P_i = post_{i-1} · pre_i`` and, per convention (paper 001 Table 1),
standard ``pre_i = Rz(θ_i^off)``, ``post_i = Tz(d_i) Tx(a_i) Rx(α_i)``;
modified ``pre_i = Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i^off)``, ``post_i = Tz(d_i)``;
urdf: ``pre_i``, ``post_i`` as read from the URDF (:mod:`optdesign.robots.urdf_chain`).
``P_tip = post_{n-1} · T_p · Tz(‖GC‖)`` with ``T_p`` of paper 001, eq. 2.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Mapping

import numpy as np

from optdesign.robots.spec import ChainSpec
from optdesign.robots.transforms import rot_x, rot_z, trans


@dataclass(frozen=True)
class ChainGeometry:
    """Numeric placements of a chain.

    Attributes:
        placements: (n, 4, 4) ``P_i``, pose of joint i's frame in the previous joint's frame.
        tip: (4, 4) ``P_tip``, probe frame at C in the last joint's frame.
        flange: (4, 4) ``post_{n-1}``, the terminal DH frame Σ_n in the last joint's frame.
        prismatic: (n,) whether each joint is prismatic.
    """

    placements: np.ndarray
    tip: np.ndarray
    flange: np.ndarray
    prismatic: np.ndarray


def probe_transform(spec: ChainSpec, design: Mapping[str, float]) -> np.ndarray:
    """``T_p`` (paper 001, eq. 2): ``Rx(β)`` with translation ``p_G`` from Σ_n to G."""
    r = spec.resolve
    t = spec.tool
    T = rot_x(r(t.beta, design))
    T[:3, 3] = (r(t.x, design), r(t.y, design), r(t.z, design))
    return T


def _row_transforms(convention: str, theta: float, alpha: float, a: float,
                    d: float) -> tuple[np.ndarray, np.ndarray]:
    if convention == "standard":
        return rot_z(theta), trans(z=d) @ trans(x=a) @ rot_x(alpha)
    return rot_x(alpha) @ trans(x=a) @ rot_z(theta), trans(z=d)


def _row_pair(convention: str, row: tuple) -> tuple[np.ndarray, np.ndarray]:
    """``(pre_i, post_i)`` of one numeric row: (θ, α, a, d), or URDF (pre, post) flattened."""
    if convention == "urdf":
        return tuple(np.array(m, dtype=float).reshape(4, 4) for m in row)
    return _row_transforms(convention, *row)


def _rows(spec: ChainSpec, design: Mapping[str, float]) -> tuple:
    """The chain's numeric rows under ``design`` (hashable: the cache key of the placements)."""
    if spec.convention == "urdf":
        return tuple((j.pre, j.post) for j in spec.joints)
    return tuple((j.theta, j.alpha, spec.resolve(j.a, design), spec.resolve(j.d, design))
                 for j in spec.joints)


def pre_post(spec: ChainSpec, design: Mapping[str, float]) -> tuple[list, list]:
    """The ``pre_i`` and ``post_i`` transforms of every row (see module docstring)."""
    pre, post = zip(*(_row_pair(spec.convention, r) for r in _rows(spec, design)))
    return list(pre), list(post)


@lru_cache(maxsize=64)
def _placements(convention: str, rows: tuple) -> tuple[np.ndarray, np.ndarray]:
    """(P_0 … P_{n-1}, post_{n-1}) of numeric rows (:func:`_rows`); cached, read-only.

    Optimisers evaluate thousands of designs of one chain whose rows rarely change (most
    design variables are in the tool), so the rows' transforms are built once.
    """
    pre, post = zip(*(_row_pair(convention, r) for r in rows))
    P = np.array([pre[0]] + [post[i - 1] @ pre[i] for i in range(1, len(rows))])
    flange = post[-1].copy()
    P.flags.writeable = False
    flange.flags.writeable = False
    return P, flange


def chain_geometry(spec: ChainSpec, design: Mapping[str, float]) -> ChainGeometry:
    """Placements ``P_i`` and ``P_tip`` of the chain under ``design``."""
    placements, flange = _placements(spec.convention, _rows(spec, design))
    tip = flange @ probe_transform(spec, design)
    tip[:3, 3] += tip[:3, 2] * spec.tool.contact_offset  # · Tz(‖GC‖)
    prismatic = np.array([j.type == "prismatic" for j in spec.joints])
    return ChainGeometry(placements, tip, flange, prismatic)
