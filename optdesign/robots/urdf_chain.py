"""A serial chain read from a URDF between a named base link and flange link.

The joints between ``base_link`` and ``flange_link`` give the chain; fixed joints are folded
into the constant transforms. A URDF joint moves its child by ``O_k · R(a_k, q)`` (revolute)
or ``O_k · T(a_k q)`` (prismatic), ``O_k`` its ``<origin>`` and ``a_k`` its ``<axis>``. With
``A_k`` a rotation taking ``z`` to ``a_k``, ``R(a_k, q) = A_k Rz(q) A_kᵀ``, so the chain is
the product of :mod:`optdesign.robots.geometry` with motions about local ``z``::

    T_base,flange(q) = pre_0 J(q_0) post_0 · pre_1 J(q_1) post_1 · … · pre_{n-1} J(q_{n-1})
                       · post_{n-1}

    pre_k = F_k · O_k · A_k,   post_k = A_kᵀ (k < n-1),   post_{n-1} = A_{n-1}ᵀ · F_n

where ``F_k`` is the product of the fixed joints from the previous moving joint's child (the
base for k = 0) to joint k's parent, and ``F_n`` those from the last moving joint's child to
the flange. Between the base and the lowest common ancestor of base and flange only fixed
joints may lie (they are passed upwards, inverted). Joint limits and efforts come from the
URDF's ``<limit>``. A ``continuous`` joint (a revolute joint without position limits) is a
revolute joint of range ±2π, as the UR5's full-turn joints: every angle is reached twice over
the range and the collision paths wrap such a joint into [−π, π) (``wrap_full_turns``), so
an unbounded turn adds nothing; it still needs its ``<limit effort>``. Joints of other types
are refused, as are missing limits or efforts, with the file and the element named.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optdesign.errors import ConfigError
from optdesign.robots.transforms import rot_x, rot_y, rot_z

#: URDF joint types of a chain's moving joints, and the one folded into the transforms.
MOVING_TYPES, FIXED_TYPE = ("revolute", "prismatic", "continuous"), "fixed"
#: The range given to a ``continuous`` joint [rad]: two full turns, as the UR5's ±2π.
CONTINUOUS_RANGE = (-2.0 * math.pi, 2.0 * math.pi)


@dataclass(frozen=True)
class UrdfJoint:
    """One moving joint of the chain (SI units, radians)."""

    name: str
    type: str
    lower: float
    upper: float
    effort: float
    pre: np.ndarray  # (4, 4)
    post: np.ndarray  # (4, 4)


@dataclass(frozen=True)
class UrdfChainData:
    """The chain between ``base`` and ``flange`` of a URDF.

    Attributes:
        path: The URDF file.
        base: Base link (our frame Σ_0).
        flange: Flange link (the frame the tool is mounted on).
        joints: Moving joints, base to flange.
        links: ``(link, frame)`` of every link on the chain: our frame index (0 = base,
            k = after moving joint k − 1) that carries it.
    """

    path: Path
    base: str
    flange: str
    joints: tuple[UrdfJoint, ...]
    links: tuple[tuple[str, int], ...]


def _floats(path: Path, key: str, text: str | None, n: int, default: str) -> list[float]:
    parts = (text if text is not None else default).split()
    try:
        values = [float(v) for v in parts]
    except ValueError:
        values = []
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ConfigError(path, key, f"{n} finite numbers", repr(text))
    return values


def _origin(path: Path, key: str, el) -> np.ndarray:
    """``<origin xyz rpy>`` as a 4×4 (URDF: R = Rz(yaw) Ry(pitch) Rx(roll))."""
    T = np.eye(4)
    if el is None:
        return T
    x, y, z = _floats(path, f"{key}.origin.xyz", el.get("xyz"), 3, "0 0 0")
    r, p, w = _floats(path, f"{key}.origin.rpy", el.get("rpy"), 3, "0 0 0")
    T[:3, :3] = (rot_z(w) @ rot_y(p) @ rot_x(r))[:3, :3]
    T[:3, 3] = (x, y, z)
    return T


def axis_alignment(a: np.ndarray) -> np.ndarray:
    """A rotation ``A`` (4×4) with ``A · e_z = a`` for a unit vector ``a``."""
    a = np.asarray(a, dtype=float) / np.linalg.norm(a)
    A = np.eye(4)
    c = float(a[2])
    if c > 1.0 - 1e-12:
        return A
    if c < -1.0 + 1e-12:
        return rot_x(math.pi)
    k = np.cross([0.0, 0.0, 1.0], a)
    k /= np.linalg.norm(k)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    s = math.sqrt(max(0.0, 1.0 - c * c))
    A[:3, :3] = np.eye(3) + s * K + (1.0 - c) * K @ K
    return A


def _limits(path: Path, key: str, lim, continuous: bool = False) -> tuple[float, float, float]:
    """``(lower, upper, effort)`` of a joint's ``<limit>``; ConfigError naming what is wrong.

    A continuous joint needs only the effort; its range is :data:`CONTINUOUS_RANGE`.
    """
    attrs = ("effort",) if continuous else ("lower", "upper", "effort")
    if lim is None:
        raise ConfigError(path, f"{key}.limit", f"a <limit> with {', '.join(attrs)}",
                          "no <limit>")
    vals = list(CONTINUOUS_RANGE) if continuous else []
    for attr in attrs:
        if lim.get(attr) is None:
            raise ConfigError(path, f"{key}.limit.{attr}", "a number", "missing")
        vals.append(_floats(path, f"{key}.limit.{attr}", lim.get(attr), 1, "")[0])
    lower, upper, effort = vals
    if not lower < upper:
        raise ConfigError(path, f"{key}.limit", "lower < upper", f"{lower}, {upper}")
    if not effort > 0:
        raise ConfigError(path, f"{key}.limit.effort", "a positive effort", effort)
    return lower, upper, effort


def _parent_joints(path: Path, root) -> dict:
    """``child link -> joint`` of every joint of the URDF, each link with one parent joint.

    Raises:
        ConfigError: A joint without ``<parent link=…>`` or ``<child link=…>``, or a link
            that is the child of two joints (not a tree of links).
    """
    parent_joint: dict = {}
    for i, el in enumerate(root.findall("joint")):  # not the <joint> of a <transmission>
        key = f"joint[{el.get('name') or i}]"
        for tag in ("parent", "child"):
            sub = el.find(tag)
            if sub is None or not sub.get("link"):
                raise ConfigError(path, f"{key}.{tag}", f"a <{tag} link=\"…\"/> element",
                                  "missing" if sub is None else "no link attribute")
        link = el.find("child").get("link")
        if link in parent_joint:
            raise ConfigError(path, f"link[{link}]", "the child of one joint (a tree of links)",
                              f"the child of joints {parent_joint[link].get('name')!r} and "
                              f"{el.get('name')!r}")
        parent_joint[link] = el
    return parent_joint


def read_urdf_chain(path: str | Path, base: str, flange: str) -> UrdfChainData:
    """The serial chain of ``path`` from link ``base`` to link ``flange`` (module docstring).

    Raises:
        ConfigError: The file does not parse; a link is missing; the links do not form a
            tree (a joint without parent or child, a link with two parent joints) or a
            serial chain (a moving joint above the base, or no path); a joint of another
            type; missing or bad ``<limit>`` values — naming the file and the element.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ConfigError(path, "<robot>", "a readable URDF (XML) file", str(exc)) from None
    if root.tag != "robot":
        raise ConfigError(path, "<robot>", "a URDF whose root element is <robot>", root.tag)
    links = {el.get("name") for el in root.iter("link")}
    for name, what in ((base, "base_link"), (flange, "flange_link")):
        if name not in links:
            raise ConfigError(path, f"link[{name}]", f"the {what} among the URDF's links",
                              sorted(links))
    parent_joint = _parent_joints(path, root)

    def ancestors(link):  # [link, parent, grandparent, …] up to the root
        out, seen = [link], {link}
        while out[-1] in parent_joint:
            up = parent_joint[out[-1]].find("parent").get("link")
            if up in seen:
                raise ConfigError(path, f"joint[{parent_joint[out[-1]].get('name')}]",
                                  "a tree of links", "a loop")
            out.append(up)
            seen.add(up)
        return out

    up_base, up_flange = ancestors(base), ancestors(flange)
    common = next((lk for lk in up_base if lk in set(up_flange)), None)
    if common is None:
        raise ConfigError(path, f"link[{flange}]", f"a link connected to {base!r}",
                          "no common ancestor")
    up = up_base[: up_base.index(common)]  # base … below the common ancestor
    down = list(reversed(up_flange[: up_flange.index(common)]))  # below common … flange
    F = np.eye(4)
    for link in up:
        el = parent_joint[link]
        key = f"joint[{el.get('name')}]"
        if el.get("type") != FIXED_TYPE:
            raise ConfigError(path, key, f"only fixed joints between {base!r} and the chain's "
                              f"root {common!r} (a serial chain from the base)",
                              f"type {el.get('type')!r}")
        F = F @ np.linalg.inv(_origin(path, key, el.find("origin")))
    moving: list[tuple] = []  # (name, type, lower, upper, effort, pre, A) per moving joint
    chain_links = [(base, 0)] + [(lk, 0) for lk in up[1:]] + ([(common, 0)] if up else [])
    for link in down:
        el = parent_joint[link]
        name, kind = el.get("name"), el.get("type")
        key = f"joint[{name}]"
        O = _origin(path, key, el.find("origin"))
        if kind == FIXED_TYPE:
            F = F @ O
            chain_links.append((link, len(moving)))
            continue
        if kind not in MOVING_TYPES:
            raise ConfigError(path, f"{key}.type", f"one of {[*MOVING_TYPES, FIXED_TYPE]}",
                              repr(kind))
        axis = el.find("axis")
        a = np.array(_floats(path, f"{key}.axis.xyz",
                             axis.get("xyz") if axis is not None else None, 3, "1 0 0"))
        if np.linalg.norm(a) < 1e-9:
            raise ConfigError(path, f"{key}.axis.xyz", "a non-zero axis", a.tolist())
        lower, upper, effort = _limits(path, key, el.find("limit"), kind == "continuous")
        A = axis_alignment(a)
        kind = "revolute" if kind == "continuous" else kind
        moving.append((name, kind, lower, upper, effort, F @ O @ A, A))
        F = np.eye(4)
        chain_links.append((link, len(moving)))
    if not moving:
        raise ConfigError(path, f"link[{flange}]", f"moving joints between {base!r} and it",
                          "none")
    # post_k = A_kᵀ, and the last one also carries the fixed joints up to the flange
    joints = [UrdfJoint(*m[:6], m[6].T @ (F if k == len(moving) - 1 else np.eye(4)))
              for k, m in enumerate(moving)]
    return UrdfChainData(path, base, flange, tuple(joints), tuple(chain_links))
