"""Placements → frames and Jacobian of C in CasADi, with the design symbolic too.

The ``pin`` wheel has no ``pinocchio.casadi``; this module builds the chain product
``T_0C(q, p) = P_0(p) J(q_0) … P_tip(p)`` of :mod:`optdesign.kinematics.numeric` with SX
expressions in which the end-effector design ``p`` (in ``spec.design_names`` order) is
symbolic too, so that NLPs get exact derivatives in both joints and design. The placements
come from the DH rows of a chain description (:class:`~optdesign.robots.spec.ChainSpec`:
``nq``, ``joints``, ``tool``, ``convention``, ``design_names``, ``name``), split as in
:mod:`optdesign.robots.geometry` (``P_i = post_{i-1} · pre_i``) but multiplied factor by
factor. The lifted NLP's solutions depend on the last bit of these expressions: keep the
order of the products when editing.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


def _rx(t):
    c, s = ca.cos(t), ca.sin(t)
    return ca.vertcat(
        ca.horzcat(1, 0, 0, 0), ca.horzcat(0, c, -s, 0), ca.horzcat(0, s, c, 0),
        ca.horzcat(0, 0, 0, 1),
    )


def _rz(t):
    c, s = ca.cos(t), ca.sin(t)
    return ca.vertcat(
        ca.horzcat(c, -s, 0, 0), ca.horzcat(s, c, 0, 0), ca.horzcat(0, 0, 1, 0),
        ca.horzcat(0, 0, 0, 1),
    )


def _tr(x=0, y=0, z=0):
    return ca.vertcat(
        ca.horzcat(1, 0, 0, x), ca.horzcat(0, 1, 0, y), ca.horzcat(0, 0, 1, z),
        ca.horzcat(0, 0, 0, 1),
    )


@dataclass(frozen=True)
class SymbolicKinematics:
    """CasADi functions of a chain.

    Attributes:
        pose: ``pose(q, p) -> 4×4`` pose of the probe frame at C in Σ_0.
        jacobian: ``jacobian(q, p) -> 6×n`` geometric Jacobian of C (``v_C`` then ``ω``, Σ_0).
        design_names: Order of the entries of ``p``.
    """

    pose: ca.Function
    jacobian: ca.Function
    design_names: tuple[str, ...]


def _design_values(spec, p):
    """``val(v)``: the number ``v``, or the entry of ``p`` named ``v``."""
    sym = {name: p[i] for i, name in enumerate(spec.design_names)}

    def val(v):
        return sym[v] if isinstance(v, str) else v

    return val


def _joint_frames(spec, q, val):
    """Frames of every joint before and after its motion, and ``post_{n-1}``.

    ``before[i] = after[i-1] · post_{i-1} · pre_i`` (``after[-1] = I``, ``post_{-1} = I``),
    ``after[i] = before[i] · J(q_i)``.
    """
    T = ca.SX.eye(4)
    before, after = [], []
    post_prev = ca.SX.eye(4)
    for i, j in enumerate(spec.joints):
        a, d = val(j.a), val(j.d)
        if spec.convention == "urdf":  # constant transforms read from the URDF
            pre = ca.SX(ca.DM(np.array(j.pre, dtype=float).reshape(4, 4)))
            post = ca.SX(ca.DM(np.array(j.post, dtype=float).reshape(4, 4)))
        elif spec.convention == "standard":
            pre = _rz(j.theta)
            post = _tr(z=d) @ _tr(x=a) @ _rx(j.alpha)
        else:
            pre = _rx(j.alpha) @ _tr(x=a) @ _rz(j.theta)
            post = _tr(z=d)
        T = T @ post_prev @ pre
        before.append(T)
        T = T @ (_tr(z=q[i]) if j.type == "prismatic" else _rz(q[i]))
        after.append(T)
        post_prev = post
    return before, after, post_prev


def symbolic_kinematics(spec) -> SymbolicKinematics:
    """Build the CasADi FK and Jacobian functions of point C for ``spec`` (a ``ChainSpec``)."""
    n = spec.nq
    q = ca.SX.sym("q", n)
    p = ca.SX.sym("p", len(spec.design_names))
    val = _design_values(spec, p)
    before, after, post_prev = _joint_frames(spec, q, val)
    axes = [F[:3, 2] for F in before]
    origins = [F[:3, 3] for F in before]
    T = after[-1]
    t = spec.tool
    Tp = _tr(val(t.x), val(t.y), val(t.z)) @ _rx(val(t.beta))  # eq. 2: [Rx(β) p_G]
    T = T @ post_prev @ Tp @ _tr(z=t.contact_offset)
    pC = T[:3, 3]
    cols = []
    for i, j in enumerate(spec.joints):
        z = axes[i]
        if j.type == "prismatic":
            cols.append(ca.vertcat(z, ca.SX.zeros(3)))
        else:
            cols.append(ca.vertcat(ca.cross(z, pC - origins[i]), z))
    J = ca.horzcat(*cols)
    return SymbolicKinematics(
        pose=ca.Function(f"{spec.name}_pose", [q, p], [T], ["q", "p"], ["T"]),
        jacobian=ca.Function(f"{spec.name}_jacobian", [q, p], [J], ["q", "p"], ["J"]),
        design_names=spec.design_names,
    )


def symbolic_frames(spec) -> ca.Function:
    """``frames(q, p) -> (F_0, …, F_n, F_flange, F_G)``: the frames of a chain in Σ_0.

    ``F_0`` is the base, ``F_k`` the frame after joint k − 1's motion (``Robot.joint_poses``
    layout), ``F_flange = F_n · post_{n−1}`` the terminal DH frame Σ_n and
    ``F_G = F_flange · T_p`` the frame at G (paper 001, eq. 2).
    """
    q = ca.SX.sym("q", spec.nq)
    p = ca.SX.sym("p", len(spec.design_names))
    val = _design_values(spec, p)
    _, after, post_prev = _joint_frames(spec, q, val)
    t = spec.tool
    flange = after[-1] @ post_prev
    frames = [ca.SX.eye(4), *after, flange,
              flange @ _tr(val(t.x), val(t.y), val(t.z)) @ _rx(val(t.beta))]
    return ca.Function(f"{spec.name}_frames", [q, p], frames)
