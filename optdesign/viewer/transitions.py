"""Joint paths of the verified transitions, rebuilt for display.

``optdesign collide`` stores per transition how the arm moves between two lifted
configurations (``kind`` straight or planned, and the planned ``waypoints``), and per target
the lifted configuration (``ends[].top``). A transition A → B is shown as the verification
moves it: the lift at A (C backs off along its lift direction, :func:`optdesign.collision.
paths.lifts`, recomputed with the stored lift height), the move between the lifted
configurations (the straight joint path, or the planned waypoints densified), and the lift at
B reversed. Without a verification record the path is the straight joint path, said so in
:attr:`TransitionPath.note`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optdesign.collision.paths import densify, joint_path, lifts
from optdesign.collision.settings import CheckSettings
from optdesign.errors import InputError
from optdesign.results_format import read_json

#: Largest joint change between displayed samples [rad] / [m].
DISPLAY_STEP = 0.02

#: A recomputed lift whose top differs from the stored one by more than this [rad] is not
#: used (the stored top is joined by a straight joint segment instead).
TOP_TOLERANCE = 1e-6


@dataclass(frozen=True)
class TransitionPath:
    """A displayed transition.

    Attributes:
        a: Start target.
        b: End target.
        Q: (m, nq) joint samples from A's configuration to B's.
        kind: ``straight``, ``planned`` (the verification's move) or ``unverified``.
        status: The verification's verdict (``free``, ``contact``, …; empty if unverified).
        note: How the path was built where that is worth saying.
    """

    a: str
    b: str
    Q: np.ndarray
    kind: str
    status: str = ""
    note: str = ""


def robot_collisions(results_dir: str | Path, robot_name: str) -> dict | None:
    """The robot's entry of ``RESULTS_DIR/collisions.json``, or None if there is none."""
    path = Path(results_dir) / "collisions.json"
    if not path.exists():
        return None
    for entry in read_json(path).get("robots", []):
        if entry.get("robot") == robot_name:
            return entry
    return None


class TransitionPaths:
    """Transition paths between the stored target configurations of one robot.

    Args:
        robot: The chain of the design.
        configurations: ``{target: q}`` stored target configurations.
        collisions: The robot's entry of ``collisions.json`` (or None).
    """

    def __init__(self, robot, configurations: dict[str, np.ndarray],
                 collisions: dict | None):
        self.robot, self.q = robot, configurations
        self.collisions = collisions
        self._moves = {}
        self._tops = {}
        if collisions is not None:
            for t in collisions.get("transitions", []):
                self._moves[(t["a"], t["b"])] = t
            for e in collisions.get("ends", []):
                if e.get("top") is not None:
                    self._tops[e["name"]] = np.asarray(e["top"], dtype=float)
        self._lift_cache: dict[str, np.ndarray] = {}

    def _lift(self, name: str) -> np.ndarray:
        """Samples from the target configuration up to its stored lifted one."""
        if name not in self._lift_cache:
            q, top = self.q[name], self._tops[name]
            lift = float(self.collisions.get("lift", 0.05))
            Q = lifts(self.robot, q[None], lift, CheckSettings())[0].Q
            if np.abs(Q[-1] - top).max() > TOP_TOLERANCE:
                Q = joint_path(q, top, DISPLAY_STEP)
            self._lift_cache[name] = densify(Q, DISPLAY_STEP)[0]
        return self._lift_cache[name]

    def path(self, a: str, b: str) -> TransitionPath:
        """The displayed path from target ``a`` to target ``b`` (module docstring)."""
        for n in (a, b):
            if n not in self.q:
                raise InputError(f"no stored configuration for target {n!r}")
        move = self._moves.get((a, b)) or self._moves.get((b, a))
        if a == b:
            return TransitionPath(a, b, self.q[a][None].copy(), "straight", "free")
        if move is None or a not in self._tops or b not in self._tops:
            return TransitionPath(a, b, joint_path(self.q[a], self.q[b], DISPLAY_STEP),
                                  "unverified", "",
                                  "no verified transition in collisions.json: the straight "
                                  "joint path, not checked")
        reverse = (move["a"], move["b"]) != (a, b)
        if move.get("waypoints"):
            W = np.asarray(move["waypoints"], dtype=float)
            middle = densify(W[::-1] if reverse else W, DISPLAY_STEP)[0]
        else:
            middle = joint_path(self._tops[a], self._tops[b], DISPLAY_STEP)
        Q = np.vstack([self._lift(a), middle[1:], self._lift(b)[::-1][1:]])
        return TransitionPath(a, b, Q, move.get("kind", ""), move.get("status", ""),
                              move.get("note", ""))
