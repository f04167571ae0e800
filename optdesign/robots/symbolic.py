"""Symbolic kinematics in CasADi, built from the same DH data as the Pinocchio model.

The ``pin`` wheel has no ``pinocchio.casadi``; this module rebuilds
``T_0C(q, p) = P_0(p) J(q_0) … P_tip(p)`` (see :mod:`optdesign.robots.geometry`) with
SX expressions in which the end-effector design ``p`` (in ``spec.design_names`` order)
is symbolic too, so that NLPs get exact derivatives in both joints and design.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from optdesign.robots.spec import ChainSpec, Param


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


def symbolic_kinematics(spec: ChainSpec) -> SymbolicKinematics:
    """Build the CasADi FK and Jacobian functions of point C for ``spec``."""
    n = spec.nq
    q = ca.SX.sym("q", n)
    p = ca.SX.sym("p", len(spec.design_names))
    sym = {name: p[i] for i, name in enumerate(spec.design_names)}

    def val(v: Param):
        return sym[v] if isinstance(v, str) else v

    T = ca.SX.eye(4)
    axes, origins = [], []
    post_prev = ca.SX.eye(4)
    for i, j in enumerate(spec.joints):
        a, d = val(j.a), val(j.d)
        if spec.convention == "standard":
            pre = _rz(j.theta)
            post = _tr(z=d) @ _tr(x=a) @ _rx(j.alpha)
        else:
            pre = _rx(j.alpha) @ _tr(x=a) @ _rz(j.theta)
            post = _tr(z=d)
        T = T @ post_prev @ pre
        axes.append(T[:3, 2])
        origins.append(T[:3, 3])
        T = T @ (_tr(z=q[i]) if j.type == "prismatic" else _rz(q[i]))
        post_prev = post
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


def symbolic_frames(spec: ChainSpec) -> ca.Function:
    """``frames(q, p) -> (F_0, …, F_n, F_flange, F_G)``: the frames of a chain in Σ_0.

    ``F_0`` is the base, ``F_k`` the frame after joint k − 1's motion (``Robot.joint_poses``
    layout), ``F_flange = F_n · post_{n−1}`` the terminal DH frame Σ_n and
    ``F_G = F_flange · T_p`` the frame at G (paper 001, eq. 2).
    """
    q = ca.SX.sym("q", spec.nq)
    p = ca.SX.sym("p", len(spec.design_names))
    sym = {name: p[i] for i, name in enumerate(spec.design_names)}

    def val(v: Param):
        return sym[v] if isinstance(v, str) else v

    T = ca.SX.eye(4)
    frames = [T]
    post_prev = ca.SX.eye(4)
    for i, j in enumerate(spec.joints):
        a, d = val(j.a), val(j.d)
        if spec.convention == "standard":
            pre = _rz(j.theta)
            post = _tr(z=d) @ _tr(x=a) @ _rx(j.alpha)
        else:
            pre = _rx(j.alpha) @ _tr(x=a) @ _rz(j.theta)
            post = _tr(z=d)
        T = T @ post_prev @ pre
        T = T @ (_tr(z=q[i]) if j.type == "prismatic" else _rz(q[i]))
        frames.append(T)
        post_prev = post
    t = spec.tool
    flange = T @ post_prev
    frames += [flange, flange @ _tr(val(t.x), val(t.y), val(t.z)) @ _rx(val(t.beta))]
    return ca.Function(f"{spec.name}_frames", [q, p], frames)
