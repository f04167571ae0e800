"""Planned joint paths between lifted configurations: OMPL 2.0, RRT-Connect, simplified.

A transition whose straight joint path between the two lifted configurations is in
contact gets a planned one (:func:`plan_motion`):

* state space: the joints as an ``ob.RealVectorStateSpace`` bounded by the joint limits
  intersected with a box of ``CheckSettings.plan_box`` around the two ends;
* validity: the same FCL model and walk as the verification
  (:meth:`~optdesign.collision.checks.CollisionChecker.segment_free`), every category
  required free — links and bracket vs chest, everything vs table, self, and the probe vs
  the chest (the probe is lifted off the skin during the move);
* motions: a Python ``ob.MotionValidator`` that densifies each motion at ``joint_step``
  (≤ 1° per joint, as :func:`~optdesign.collision.paths.densify`) and checks the samples in
  one batch, so the planner's checks are the verification's checks of those samples;
* RRT-Connect, then ``PathSimplifier``: ``reduceVertices``, ``partialShortcutPath``
  (shortcuts in a subset of the joints), ``reduceVertices`` again — fixed step counts, no
  time limit, so that the result depends on the seed only;
* termination: ``plan_checks`` motion checks (deterministic) or ``plan_time`` seconds,
  whichever comes first; either gives the recorded status ``timeout``;
* seed: ``ompl.util.RNG.setSeed(seed)`` before each query (OMPL then re-seeds every new
  sampler from it, so one process repeats a query exactly; its warning that sampling had
  already started is silenced with the log level).

Transitions use it through a roadmap (:func:`build_roadmap`): the lifted configurations
joined by their free straight moves, its components bridged by such queries; a planned move
is the shortest route on the roadmap, greedily shortcut (:func:`shortcut`).

The planned waypoints are densified and checked again by the caller
(:func:`optdesign.collision.verify.verify_design`) with the full clearance walk.
:func:`plan_many` shares the queries among forked processes (one query at a time, results
independent of which process planned them).
"""

from __future__ import annotations

import multiprocessing
import time
from dataclasses import dataclass

import numpy as np

from optdesign.collision.checks import CATEGORIES, CollisionChecker
from optdesign.collision.paths import joint_path
from optdesign.collision.settings import CheckSettings
from optdesign.errors import OptdesignError

#: Statuses of a query: ``exact`` (a path joins the two ends), ``timeout`` (check or time
#: budget spent), ``failed`` (the planner stopped without a path), ``invalid start`` /
#: ``invalid goal`` (an end is in contact: nothing to plan).
STATUSES = ("exact", "timeout", "failed", "invalid start", "invalid goal")


@dataclass(frozen=True, eq=False)
class PlanResult:
    """Outcome of one planning query.

    Attributes:
        status: One of :data:`STATUSES`.
        waypoints: (k, nq) simplified waypoints from start to goal (empty without a path).
        time: Wall time of the query, planning and simplification [s].
        checks: Motion checks made by the planner and the simplifier [-].
        samples: Configurations searched by those checks [-].
        raw_waypoints: Waypoints before simplification [-].
    """

    status: str
    waypoints: np.ndarray
    time: float
    checks: int
    samples: int
    raw_waypoints: int = 0

    @property
    def solved(self) -> bool:
        """Whether a path was found."""
        return self.status == "exact"


def _ompl():
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError as exc:  # pragma: no cover - ompl is a dependency
        raise OptdesignError(f"motion planning needs OMPL 2.0 (pip install ompl): {exc}") from None
    return ob, og, ou


def plan_motion(checker: CollisionChecker, qa: np.ndarray, qb: np.ndarray,
                settings: CheckSettings, seed: int, cats=CATEGORIES) -> PlanResult:
    """Plan a contact-free joint path from ``qa`` to ``qb`` (module docstring).

    Args:
        checker: The FCL model of the robot in its scene.
        qa: Start configuration [rad] / [m].
        qb: Goal configuration.
        settings: ``joint_step``, ``plan_time``, ``plan_checks``, ``plan_box``.
        seed: OMPL seed of this query (≥ 1).
        cats: Categories required free of contact.

    Returns:
        The :class:`PlanResult`; never raises on a planner failure.
    """
    ob, og, ou = _ompl()
    t0 = time.perf_counter()
    qa, qb = np.asarray(qa, dtype=float), np.asarray(qb, dtype=float)
    n = len(qa)
    start_samples = checker.validity_samples
    for q, what in ((qa, "invalid start"), (qb, "invalid goal")):
        if not checker.segment_free(q[None], cats):
            return PlanResult(what, np.zeros((0, n)), time.perf_counter() - t0, 0,
                              checker.validity_samples - start_samples)
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed))
    robot = checker.robot
    box = settings.plan_box
    lo = np.maximum(robot.lower, np.minimum(qa, qb) - box)
    hi = np.minimum(robot.upper, np.maximum(qa, qb) + box)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()
    step = settings.joint_step

    def vec(state) -> np.ndarray:
        return np.array([state[i] for i in range(n)])

    ss.setStateValidityChecker(lambda state: checker.segment_free(vec(state)[None], cats))

    class _Motion(ob.MotionValidator):
        def __init__(self, si):
            super().__init__(si)
            self.calls = 0

        def checkMotion(self, s1, s2, *rest):  # noqa: N802 - OMPL's name
            self.calls += 1
            return checker.segment_free(joint_path(vec(s1), vec(s2), step)[1:], cats)

    motion = _Motion(si)
    si.setMotionValidator(motion)
    a, b = space.allocState(), space.allocState()
    for i in range(n):
        a[i], b[i] = float(qa[i]), float(qb[i])
    ss.setStartAndGoalStates(a, b)
    planner = og.RRTConnect(si)
    planner.setRange(settings.plan_range)
    ss.setPlanner(planner)
    ss.setup()
    deadline = t0 + settings.plan_time
    limit = settings.plan_checks

    def stop() -> bool:
        return motion.calls >= limit or time.perf_counter() > deadline

    solved = ss.solve(ob.PlannerTerminationCondition(stop))
    exact = bool(solved) and ss.haveExactSolutionPath()
    if not exact:
        status = "timeout" if stop() else "failed"
        return PlanResult(status, np.zeros((0, n)), time.perf_counter() - t0, motion.calls,
                          checker.validity_samples - start_samples)
    path = ss.getSolutionPath()
    raw = path.getStateCount()
    simplifier = og.PathSimplifier(si)
    simplifier.reduceVertices(path)
    simplifier.partialShortcutPath(path)
    simplifier.reduceVertices(path)
    W = np.array([vec(path.getState(k)) for k in range(path.getStateCount())])
    W[0], W[-1] = qa, qb
    return PlanResult("exact", W, time.perf_counter() - t0, motion.calls,
                      checker.validity_samples - start_samples, raw)


_SHARED = None  # (checker, queries, settings, cats) seen by forked workers


def _plan_one(k: int) -> PlanResult:
    checker, queries, settings, cats = _SHARED
    qa, qb, seed = queries[k]
    try:
        return plan_motion(checker, qa, qb, settings, seed, cats)
    except Exception as exc:  # a recorded verdict, never a lost batch
        return PlanResult(f"failed ({type(exc).__name__}: {exc})", np.zeros((0, len(qa))),
                          0.0, 0, 0)


def plan_many(checker: CollisionChecker, queries, settings: CheckSettings,
              cats=CATEGORIES) -> list[PlanResult]:
    """Plan many queries ``(qa, qb, seed)``, in ``settings.workers`` forked processes.

    Returns:
        One :class:`PlanResult` per query, in order.
    """
    global _SHARED
    queries = list(queries)
    _SHARED = (checker, queries, settings, cats)
    try:
        if settings.workers > 1 and len(queries) > 1:
            try:
                ctx = multiprocessing.get_context("fork")
            except ValueError:
                raise OptdesignError("planning with workers > 1 needs the 'fork' start "
                                     "method (Linux); use workers=1") from None
            with ctx.Pool(min(settings.workers, len(queries))) as pool:
                return pool.map(_plan_one, range(len(queries)), chunksize=1)
        return [_plan_one(k) for k in range(len(queries))]
    finally:
        _SHARED = None


# --------------------------------------------------------------------------- roadmap
@dataclass(frozen=True, eq=False)
class Query:
    """One RRT-Connect query that bridges two components of the roadmap.

    Attributes:
        a: Start node (target index).
        b: Goal node.
        seed: Its OMPL seed.
        result: The outcome.
    """

    a: int
    b: int
    seed: int
    result: PlanResult


@dataclass(eq=False)
class Roadmap:
    """Lifted configurations joined by free moves: straight edges, then planned bridges.

    Attributes:
        tops: ``{node: lifted configuration}`` of the usable targets.
        edges: ``{(u, v): waypoints from u to v}`` (both directions stored).
        queries: The bridging queries made, in order.
        time: Wall time of the bridging queries [s].
        comp: ``{node: component id}`` once computed (:meth:`component`).
        budget_spent: Bridging stopped with queries left because the planning budget
            (``CheckSettings.plan_budget``) was spent.
    """

    tops: dict
    edges: dict
    queries: list
    time: float = 0.0
    comp: dict | None = None
    budget_spent: bool = False

    def component(self) -> dict:
        """``{node: component id}`` (smallest node of its component)."""
        comp = {}
        for n in sorted(self.tops):
            if n in comp:
                continue
            stack, comp[n] = [n], n
            while stack:
                u = stack.pop()
                for (x, y) in self.edges:
                    if x == u and y not in comp:
                        comp[y] = n
                        stack.append(y)
        return comp

    def route(self, a: int, b: int) -> list[int] | None:
        """Shortest node sequence from a to b by joint-space length (Dijkstra), or None."""
        import heapq

        dist, prev, heap = {a: 0.0}, {}, [(0.0, a)]
        adj: dict = {}
        for (u, v), W in self.edges.items():
            adj.setdefault(u, []).append((v, float(np.linalg.norm(np.diff(W, axis=0),
                                                                  axis=1).sum())))
        while heap:
            d, u = heapq.heappop(heap)
            if u == b:
                break
            if d > dist.get(u, np.inf):
                continue
            for v, w in sorted(adj.get(u, [])):
                if d + w < dist.get(v, np.inf):
                    dist[v], prev[v] = d + w, u
                    heapq.heappush(heap, (d + w, v))
        if b not in dist:
            return None
        nodes = [b]
        while nodes[-1] != a:
            nodes.append(prev[nodes[-1]])
        return nodes[::-1]

    def waypoints(self, nodes: list[int]) -> np.ndarray:
        """Waypoints along a node sequence (the edges' waypoints joined)."""
        parts = [self.edges[(u, v)] for u, v in zip(nodes[:-1], nodes[1:], strict=True)]
        return np.vstack([parts[0]] + [p[1:] for p in parts[1:]])


def build_roadmap(checker: CollisionChecker, tops: dict, free_pairs, settings: CheckSettings,
                  cats=CATEGORIES, batch: int = 2, attempts: int = 2) -> Roadmap:
    """Join the lifted configurations: free straight moves, then RRT-Connect bridges.

    Components of the graph of free straight moves are bridged by planning between their
    closest lifted configurations (joint-space distance): candidate queries, at most
    ``attempts`` per pair of components, are taken closest first, ``batch`` at a time
    (planned in parallel by :func:`plan_many`), skipping those whose components a previous
    bridge has joined. The batch size is fixed (not the worker count) so that the queries
    made, and so the result, do not depend on ``settings.workers``; query k is seeded with
    ``plan_seed + k``. No new batch starts once ``settings.plan_budget`` seconds are spent
    (a bound on the whole verification's time for any design).

    Args:
        checker: The FCL model.
        tops: ``{node: lifted configuration}``.
        free_pairs: Node pairs whose straight move is free.
        settings: Planner settings.
        cats: Categories required free.
        batch: Queries planned together.
        attempts: Queries allowed per pair of components.
    """
    t0 = time.perf_counter()
    edges = {}
    for a, b in free_pairs:
        edges[(a, b)] = np.stack([tops[a], tops[b]])
        edges[(b, a)] = np.stack([tops[b], tops[a]])
    rm = Roadmap(dict(tops), edges, [])
    nodes = sorted(tops)
    cand = sorted(((float(np.linalg.norm(tops[a] - tops[b])), a, b)
                   for i, a in enumerate(nodes) for b in nodes[i + 1:]))
    tried: dict = {}
    while True:
        comp = rm.component()
        if len(set(comp.values())) <= 1:
            break
        if time.perf_counter() - t0 > settings.plan_budget:
            rm.budget_spent = True
            break
        picked, used = [], set()
        for _, a, b in cand:
            ca, cb = comp[a], comp[b]
            key = (min(ca, cb), max(ca, cb))
            if ca == cb or key in used or tried.get(key, 0) >= attempts or \
                    any(q.a == a and q.b == b for q in rm.queries):
                continue
            picked.append((a, b))
            used.add(key)
            if len(picked) == batch:
                break
        if not picked:
            break
        for a, b in picked:
            key = (min(comp[a], comp[b]), max(comp[a], comp[b]))
            tried[key] = tried.get(key, 0) + 1
        k0 = len(rm.queries)
        results = plan_many(checker, [(tops[a], tops[b], settings.plan_seed + k0 + k)
                                      for k, (a, b) in enumerate(picked)], settings, cats)
        for k, ((a, b), r) in enumerate(zip(picked, results, strict=True)):
            rm.queries.append(Query(a, b, settings.plan_seed + k0 + k, r))
            if r.solved:
                edges[(a, b)] = r.waypoints
                edges[(b, a)] = r.waypoints[::-1]
    rm.time = time.perf_counter() - t0
    return rm


def shortcut(checker: CollisionChecker, W: np.ndarray, step: float,
             cats=CATEGORIES) -> np.ndarray:
    """Greedy shortcutting: from each kept waypoint, jump to the farthest one in free sight.

    Deterministic; a jump is taken when the straight joint path to it, sampled at ``step``,
    is free (:meth:`~optdesign.collision.checks.CollisionChecker.segment_free`).
    """
    out, i, m = [W[0]], 0, len(W)
    while i < m - 1:
        j = m - 1
        while j > i + 1 and not checker.segment_free(joint_path(W[i], W[j], step)[1:], cats):
            j -= 1
        out.append(W[j])
        i = j
    return np.array(out)
