"""Transitions between target configurations: joint-space paths and lifted probe paths.

* Lift (:func:`lifts`): the probe backs off the skin along −z_p by the lift height,
  orientation fixed, tracked by damped least squares — or, where the arm cannot pull back
  along its axis, along a direction turned towards the vertical (:func:`lift_directions`);
  the transitions of
  :mod:`.verify` are lift at A, a joint path between the two lifted configurations (straight,
  or planned by :mod:`.plan`), and the lift at B reversed.
* Joint path from ``q_a`` to ``q_b``: ``q(s) = q_a + s (q_b − q_a)``, sampled so that no
  joint moves more than ``joint_step`` between samples (the configurations are used as
  given, without wrapping revolute angles: that is the motion a controller commands).
* Lifted path (the probe leaves the skin, travels above it and comes down):

  1. *lift*: C moves back along −z_p by the lift height h, orientation fixed, tracked by
     damped least squares from ``q_a`` (:func:`~optdesign.collision.tracking.track`);
  2. *move*: the pose travels from above A to above B. In Σ_S the contact point's (x, y)
     goes linearly from A to B, z follows the chest surface ``surface_z(x)`` (plus the ends'
     offsets from it, zero for points on the skin), the orientation turns uniformly about
     one axis (geodesic), and C is held h back along the current −z_p; tracked from the
     end of the lift;
  3. *reconfigure*: a joint path from where the tracking arrived to the configuration that
     the lift from ``q_b`` reaches (both hold the same lifted pose; they differ when the
     tracker arrives in another IK branch, or when it failed and the move stops early);
  4. *lower*: the lift from ``q_b``, reversed.

  All four are then filled in by joint interpolation so that the ≤ ``joint_step`` rule
  holds between every pair of consecutive samples. A lift that the tracker cannot follow
  leaves the lifted paths of that configuration unbuilt, recorded with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optdesign.collision.settings import CheckSettings
from optdesign.collision.tracking import track
from optdesign.kinematics.numeric import rotation_exp, rotation_log, tip_poses

PHASES = ("joint", "lift", "move", "reconfigure", "lower")


@dataclass(frozen=True, eq=False)
class PathSamples:
    """Samples of one transition.

    Attributes:
        a: Index of the start configuration.
        b: Index of the end configuration.
        kind: ``joint`` or ``lifted``.
        Q: (m, nq) sampled configurations (empty if the path could not be built).
        phase: (m,) index into :data:`PHASES` of each sample.
        note: Why the path is incomplete or how it was built (empty if nothing to say).
        tracked: Whether the Cartesian tracking of every phase reached its poses.
        reconfigure: Largest joint change of the reconfiguration phase [rad].
    """

    a: int
    b: int
    kind: str
    Q: np.ndarray
    phase: np.ndarray
    note: str = ""
    tracked: bool = True
    reconfigure: float = 0.0

    @property
    def max_step(self) -> float:
        """Largest joint change between consecutive samples [rad] / [m]."""
        return float(np.abs(np.diff(self.Q, axis=0)).max()) if len(self.Q) > 1 else 0.0


def densify(Q: np.ndarray, step: float, phase: np.ndarray | None = None):
    """Insert joint interpolations so that no joint moves more than ``step`` per sample.

    Args:
        Q: (m, nq) configurations, in order.
        step: Largest joint change between consecutive samples [rad] / [m].
        phase: Optional (m,) labels; inserted samples take the label of the sample they
            lead to.

    Returns:
        ``(Q_dense, phase_dense)``.
    """
    Q = np.asarray(Q, dtype=float)
    phase = np.zeros(len(Q), dtype=int) if phase is None else np.asarray(phase)
    if len(Q) < 2:
        return Q.copy(), phase.copy()
    d = np.diff(Q, axis=0)
    n = np.maximum(np.ceil(np.abs(d).max(axis=1) / step - 1e-12).astype(int), 1)
    seg = np.repeat(np.arange(len(d)), n)
    frac = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + 1) / np.repeat(n, n)
    out = np.vstack([Q[:1], Q[seg] + frac[:, None] * d[seg]])
    return out, np.concatenate([phase[:1], phase[seg + 1]])


def joint_path(qa: np.ndarray, qb: np.ndarray, step: float) -> np.ndarray:
    """Linear joint path from ``qa`` to ``qb`` with joint steps ≤ ``step``, shape (m, nq)."""
    Q, _ = densify(np.stack([qa, qb]), step)
    return Q


def _lift_poses(T: np.ndarray, lift: float, k: int, direction: np.ndarray | None = None
                ) -> np.ndarray:
    """(n, k+1, 4, 4): poses T with C moved by 0 … lift along ``direction``, orientation fixed.

    ``direction``: (n, 3) unit vectors in Σ_0 (default: −z_p of each pose, the pull-back).
    """
    d = -T[:, :3, 2] if direction is None else np.asarray(direction, dtype=float)
    u = np.linspace(0.0, 1.0, k + 1)
    P = np.repeat(T[:, None], k + 1, axis=1)
    P[..., :3, 3] += (u[None, :, None] * lift) * d[:, None, :]
    return P


#: Lift directions tried in order (:func:`lift_directions`): the pull-back along −z_p, then
#: directions turned from it towards the vertical ``+z_0`` (away from the chest and the
#: table) by these fractions of the angle between them.
LIFT_TURNS = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)


def lift_directions(T: np.ndarray) -> np.ndarray:
    """(len(LIFT_TURNS), n, 3): the lift directions of probe poses T (n, 4, 4), in order.

    The first is −z_p. The optimum's configurations sit at κ = κ̃ and some at the edge of the
    reach, where the arm cannot pull the probe back along its own axis; the others turn it
    towards ``+z_0`` (up, off the patient lying on the table) along the great circle, the last
    being vertical. Where −z_p is already vertical (or opposite) every entry is −z_p.
    """
    a = -T[:, :3, 2]
    up = np.array([0.0, 0.0, 1.0])
    angle = np.arccos(np.clip(a @ up, -1.0, 1.0))
    out = np.empty((len(LIFT_TURNS),) + a.shape)
    for j, t in enumerate(LIFT_TURNS):
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.sin(angle)
            wa = np.where(s > 1e-9, np.sin((1 - t) * angle) / s, 1.0)
            wu = np.where(s > 1e-9, np.sin(t * angle) / s, 0.0)
        d = wa[:, None] * a + wu[:, None] * up
        out[j] = d / np.linalg.norm(d, axis=1, keepdims=True)
    return out


def _move_poses(Ta, Tb, patient, p_s, lift, settings: CheckSettings):
    """Poses of the move phase for every pair, and each pair's number of steps."""
    a_lat = patient.semi_axis_lateral
    ca, cb = Ta[:, :3, 3] - p_s, Tb[:, :3, 3] - p_s
    on_chest = (np.abs(ca[:, 0]) < a_lat) & (np.abs(cb[:, 0]) < a_lat)
    w = rotation_log(np.swapaxes(Ta[:, :3, :3], 1, 2) @ Tb[:, :3, :3])

    def poses(s):  # s: (B, K) in [0, 1]
        R = Ta[:, None, :3, :3] @ rotation_exp(s[..., None] * w[:, None, :])
        c = ca[:, None] + s[..., None] * (cb - ca)[:, None]
        x = np.clip(c[..., 0], -a_lat, a_lat)
        surf = np.asarray(patient.surface_z(x))
        za = ca[:, 2] - np.asarray(patient.surface_z(np.clip(ca[:, 0], -a_lat, a_lat)))
        zb = cb[:, 2] - np.asarray(patient.surface_z(np.clip(cb[:, 0], -a_lat, a_lat)))
        z_follow = surf + (1 - s) * za[:, None] + s * zb[:, None]
        c[..., 2] = np.where(on_chest[:, None], z_follow, c[..., 2])
        T = np.zeros(s.shape + (4, 4))
        T[..., :3, :3], T[..., 3, 3] = R, 1.0
        T[..., :3, 3] = p_s + c - lift * R[..., :, 2]
        return T

    fine = poses(np.repeat(np.linspace(0, 1, 65)[None], len(Ta), axis=0))
    length = np.linalg.norm(np.diff(fine[..., :3, 3], axis=1), axis=-1).sum(axis=1)
    angle = np.linalg.norm(w, axis=1)
    k = np.maximum(np.ceil(np.maximum(length / settings.cart_step,
                                      angle / settings.rot_step)).astype(int), 1)
    K = int(k.max())
    s = np.minimum(np.arange(K + 1)[None, :] / k[:, None], 1.0)
    return poses(s), k, on_chest


@dataclass(frozen=True, eq=False)
class Lift:
    """The lift of the probe off the skin at one target configuration.

    Attributes:
        Q: (m, nq) samples from the target configuration to the lifted one (joint steps
            ≤ ``joint_step``); the lower phase is the same path reversed.
        ok: Whether the tracker followed every pose of the lift.
        note: Why not (empty when ``ok``).
        reached: Lift height reached along ``direction`` [m] (the full height when ``ok``;
            a lift the tracker stopped keeps the poses reached, its last sample the
            tracker's configuration at the first pose it missed).
        direction: (3,) unit direction of C's motion in Σ_0 (−z_p unless the pull-back is
            not trackable, see :func:`lift_directions`).
        turn: Its entry of :data:`LIFT_TURNS` (0: along −z_p; 1: vertical).
    """

    Q: np.ndarray
    ok: bool
    note: str = ""
    reached: float = 0.0
    direction: np.ndarray | None = None
    turn: float = 0.0

    @property
    def top(self) -> np.ndarray:
        """The lifted configuration (C held ``reached`` along ``direction``)."""
        return self.Q[-1]


def lifts(robot, Qc: np.ndarray, lift: float, settings: CheckSettings,
          turns: tuple[float, ...] = LIFT_TURNS) -> list[Lift]:
    """Lift phases of configurations: C backs off by ``lift``, orientation fixed.

    Each configuration is lifted along −z_p; where the tracker cannot follow that to the full
    height, along the next of :func:`lift_directions` (turned towards the vertical), and so
    on; the first direction followed to the full height is kept, else the one that got
    furthest (a partial lift, which still serves if the probe is off the skin there).

    Args:
        robot: The chain.
        Qc: (n, nq) target configurations.
        lift: Lift height h [m].
        settings: Steps and tracking tolerances.
        turns: The entries of :data:`LIFT_TURNS` to try, in order (all by default; one to
            lift along that direction only).

    Returns:
        One :class:`Lift` per configuration; an untracked or turned lift says why in its note
        (naming the joints at a limit, the usual reason, or near-singularity).
    """
    s = settings
    Tc = tip_poses(robot.geometry, Qc)
    kl = max(int(np.ceil(lift / s.cart_step)), 1)
    every = lift_directions(Tc)
    dirs = np.stack([every[LIFT_TURNS.index(t)] for t in turns])
    best: list[Lift | None] = [None] * len(Qc)
    first_note: list[str] = [""] * len(Qc)
    todo = np.arange(len(Qc))
    for j, turn in enumerate(turns):
        if todo.size == 0:
            break
        L, ok = track(robot, Qc[todo], _lift_poses(Tc[todo], lift, kl, dirs[j, todo]),
                      tol_pos=s.ik_tol_pos, tol_rot=s.ik_tol_rot, iterations=s.ik_iterations,
                      damping=s.ik_damping)
        for r, i in enumerate(todo):
            cand = _one_lift(robot, L[r], ok[r], lift, kl, dirs[j, i], turn)
            if j == 0:
                first_note[i] = cand.note
            if best[i] is None or cand.reached > best[i].reached:
                best[i] = cand
        todo = np.array([i for i in todo if not best[i].ok], dtype=int)
    out = []
    for i, b in enumerate(best):
        if b.turn > 0.0 and len(turns) > 1 and turns[0] == 0.0:
            where = "vertically" if b.turn == 1.0 else f"turned {b.turn:.0%} of the way " \
                                                        "from −z_p to the vertical"
            pull = first_note[i].replace("lift stops", "the −z_p lift stops")
            b = Lift(b.Q, b.ok, f"lifted {where}: {pull}" + (f"; {b.note}" if b.note else ""),
                     b.reached, b.direction, b.turn)
        out.append(Lift(densify(b.Q, s.joint_step)[0], b.ok, b.note, b.reached, b.direction,
                        b.turn))
    return out


def _one_lift(robot, L: np.ndarray, ok: np.ndarray, lift: float, kl: int, direction,
              turn: float) -> Lift:
    """The :class:`Lift` of one tracked pose sequence, not yet densified (see :func:`lifts`)."""
    if ok.all():
        return Lift(L, True, reached=lift, direction=direction, turn=turn)
    k = int(np.argmin(ok))  # first pose missed (pose 0 is the start itself)
    q = L[-1]
    lim = np.flatnonzero((np.abs(q - robot.lower) < 1e-6) | (np.abs(q - robot.upper) < 1e-6))
    why = (f"joint {', '.join(str(j + 1) for j in lim)} at its limit" if lim.size
           else "no convergence: near-singular")
    reached = (k - 1) * lift / kl
    return Lift(L[:k + 1], False, f"lift stops at {reached * 1e3:.0f} of {lift * 1e3:.0f} mm "
                                  f"({why})", reached, direction, turn)


def lifted_paths(robot, patient, p_s, Qc: np.ndarray, pairs, lift: float,
                 settings: CheckSettings, labels=None) -> list[PathSamples]:
    """Lifted paths (module docstring) between configuration pairs.

    Args:
        robot: The chain.
        patient: The patient model (its surface guides the move).
        p_s: Origin of Σ_S in Σ_0, shape (3,) [m].
        Qc: (n, nq) target configurations.
        pairs: (a, b) index pairs into ``Qc``.
        lift: Lift height h along −z_p [m].
        settings: Steps and tracking tolerances.
        labels: Names of the configurations used in the notes (default: their indices).

    Returns:
        One :class:`PathSamples` per pair, in order.
    """
    s = settings
    opts = dict(tol_pos=s.ik_tol_pos, tol_rot=s.ik_tol_rot, iterations=s.ik_iterations,
                damping=s.ik_damping)
    Tc = tip_poses(robot.geometry, Qc)
    kl = max(int(np.ceil(lift / s.cart_step)), 1)
    L, lift_ok = track(robot, Qc, _lift_poses(Tc, lift, kl), **opts)
    lift_ok = lift_ok.all(axis=1)
    pairs = [tuple(p) for p in pairs]
    good = [p for p in pairs if lift_ok[p[0]] and lift_ok[p[1]]]
    out = {}
    if good:
        A, B = (np.array(v) for v in zip(*good, strict=True))
        Ta, Tb = Tc[A], Tc[B]
        M, k, on_chest = _move_poses(Ta, Tb, patient, np.asarray(p_s, float), lift, s)
        Qm, ok = track(robot, L[A, -1], M, **opts)
        for n, (a, b) in enumerate(good):
            okn = ok[n, : k[n] + 1]
            last = k[n] if okn.all() else max(int(np.argmin(okn)) - 1, 0)
            move = Qm[n, : last + 1]
            target = L[b, -1]
            reconf = joint_path(move[-1], target, s.joint_step)
            seq = [L[a], move[1:], reconf[1:], L[b][::-1][1:]]
            ph = [np.full(len(x), PHASES.index(name)) for x, name in
                  zip(seq, ("lift", "move", "reconfigure", "lower"), strict=True)]
            Q, phase = densify(np.vstack(seq), s.joint_step, np.concatenate(ph))
            notes = []
            if not okn.all():
                notes.append(f"move tracking stopped at {last / k[n]:.0%}; joint path from there")
            if not on_chest[n]:
                notes.append("contact point off the chest: straight move")
            out[(a, b)] = PathSamples(a, b, "lifted", Q, phase, "; ".join(notes),
                                      bool(okn.all()), float(np.abs(move[-1] - target).max()))
    result = []
    for a, b in pairs:
        if (a, b) in out:
            result.append(out[(a, b)])
            continue
        bad = [str(labels[i]) if labels is not None else str(i) for i in (a, b)
               if not lift_ok[i]]
        result.append(PathSamples(a, b, "lifted", np.zeros((0, robot.nq)), np.zeros(0, int),
                                  f"the lift at {', '.join(bad)} is not trackable", False))
    return result
