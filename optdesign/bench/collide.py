"""``optdesign bench collide``: one design's 21 configurations and 210 transitions.

Workload: by default the stored UR5+1 design of the collision-aware study
(``results/filippeschi2021/ur5p1.json``, read with the record reader of
``optdesign collide``): of the stored designs the one whose transitions need the most
planning (RRT-Connect bridges as well as roadmap routes); ``--record PATH`` takes another
stored record, ``--record table2`` the earlier closed-form workload (the UR5 with the
Table 2 end-effector of paper 001, x_G, y_G, z_G, β = 0.017, −0.019, 0.161 m, −65.9°; p_s the
first point of an 11³ grid inside the bounds of paper 001 §4 (eq. 13), centre outwards, at which the
closed-form IK reaches all 21 targets; per target the branch with the largest μ̃ among
those with κ < κ̃). :func:`verify_design` then checks the 21 configurations, their lifts
(h = 5 cm), the 210 straight moves between the lifted configurations, plans the moves in
contact (roadmap + OMPL RRT-Connect bridges, shortcuts) and checks the planned moves again:
its wall time, planning included, is the quantity against the 30 s target (median of the
repeats).

References measured in the same run, on the same samples (a subset spread over every
straight joint path between the targets, extrapolated per sample to every configuration
the verification searched — its checked samples plus the planner's motion checks):

* *naive*: per sample, new FCL objects are built for every body (BVH meshes of the URDF
  collision meshes, primitives elsewhere) and ``fcl.distance`` is called for every pair of
  every category — no prefilter, no reuse;
* *no prefilter*: our reused convex objects, every pair of every sample (``setTransform``
  only, no bounds, no conservative advancement).
"""

from __future__ import annotations

import datetime
import itertools
import json
import math
import os
import platform
import statistics
import time
from pathlib import Path

import fcl
import numpy as np

from optdesign.cli.arguments import add_lift, add_workers

TARGET_S = 30.0
DEFAULT_RECORD = "results/filippeschi2021/ur5p1.json"
UR5_TABLE2 = {"x_G": 0.017, "y_G": -0.019, "z_G": 0.161, "beta": math.radians(-65.9)}


def add_arguments(p) -> None:
    """Options of ``optdesign bench collide``."""
    p.add_argument("--repeats", type=int, help="timed runs of verify_design (default 3)")
    add_workers(p, what="processes of verify_design")
    add_lift(p)
    p.add_argument("--reference-samples", type=int,
                   help="samples timed for the references (default 400; quick 60)")
    p.add_argument("--record", default=DEFAULT_RECORD,
                   help=f"stored <robot>.json to verify (default {DEFAULT_RECORD}); "
                        "'table2' for the closed-form Table 2 workload")


def record_workload(path):
    """Robot, patient, p_s, configurations and names of a stored record."""
    from optdesign import load_patient, load_robot
    from optdesign.results_format import read_design_record as read_record

    rec = read_record(path)
    robot = load_robot(rec.chain, rec.design)
    rec = read_record(path, robot.nq)
    return robot, load_patient(rec.patient), rec.p_s, rec.q, list(rec.names)


def workload(patient):
    """The UR5 with the Table 2 design, p_s and 21 configurations (module docstring)."""
    from optdesign import load_robot, optimisation_targets
    from optdesign.ik.analytic_ur5 import ur5_ik
    from optdesign.index import condition_number, force_index
    from optdesign.robots.geometry import probe_transform
    from optdesign.robots.transforms import trans

    robot = load_robot("ur5", UR5_TABLE2)
    J = robot.spec.joints
    dh = (J[0].d, J[1].a, J[2].a, J[3].d, J[4].d, J[5].d)
    T_flange_C = probe_transform(robot.spec, robot.design) @ trans(z=robot.spec.tool.contact_offset)
    lo, hi = np.array([0.35, 0.10, -0.40]), np.array([0.90, 0.60, 0.10])  # paper 001 §4, eq. 13
    grid = np.array(list(itertools.product(*(np.linspace(a, b, 11) for a, b in zip(lo, hi)))))
    grid = grid[np.argsort(np.linalg.norm((grid - (lo + hi) / 2) / (hi - lo), axis=1),
                           kind="stable")]
    for p_s in grid:
        p_s = np.array(p_s)
        targets = optimisation_targets(patient, p_s)
        q, valid = ur5_ik(targets.poses @ np.linalg.inv(T_flange_C), *dh)
        if not valid.any(axis=1).all():
            continue
        Q = np.full((21, 6), np.nan)
        for i in range(21):
            best = -1.0
            for b in np.flatnonzero(valid[i]):
                k = float(condition_number(robot.jacobian(q[i, b]), robot.length_scale))
                mu = force_index(robot, q[i, b]) if k < robot.kappa_max else -1.0
                if mu > best:
                    best, Q[i] = mu, q[i, b]
        if np.isfinite(Q).all():
            return robot, p_s, Q, list(targets.names)
    raise RuntimeError("no p_s of the grid reaches all 21 targets")


def _reference_times(robot, patient, p_s, samples, settings) -> dict:
    """Per-sample times of the naive and the no-prefilter references [s]."""
    from dataclasses import replace

    from optdesign.collision import CollisionChecker, build_robot_geometry, build_scene
    from optdesign.collision.checks import CATEGORIES
    from optdesign.kinematics.numeric import chain_frames

    scene = build_scene(patient, p_s, sections=settings.chest_sections)
    frames = chain_frames(robot.geometry, samples)
    # naive: rebuild every object per sample, BVH meshes, every pair
    mesh_checker = CollisionChecker(
        build_robot_geometry(robot, replace(settings, link_shapes="mesh")), scene)
    parts = mesh_checker.geometry.parts
    req = fcl.DistanceRequest()
    t0 = time.perf_counter()
    for F in frames:
        objs = []
        for p in parts:
            T = F[p.frame] @ p.offset
            objs.append(fcl.CollisionObject(p.shape.fcl_geometry(),
                                            fcl.Transform(T[:3, :3], T[:3, 3])))
        env = {-1: fcl.CollisionObject(scene.chest.fcl_geometry()),
               -2: fcl.CollisionObject(scene.table.fcl_geometry(),
                                       fcl.Transform(scene.table_pose[:3, :3],
                                                     scene.table_pose[:3, 3]))}
        for cat in CATEGORIES:
            for i, j in mesh_checker.pairs[cat]:
                fcl.distance(objs[i], objs[j] if j >= 0 else env[j], req, fcl.DistanceResult())
    naive = (time.perf_counter() - t0) / len(frames)
    # no prefilter: our reused convex objects, every pair
    checker = CollisionChecker(build_robot_geometry(robot, settings), scene)
    t0 = time.perf_counter()
    for F in frames:
        R, t = checker.part_poses(F[None])
        for cat in CATEGORIES:
            for k in range(len(checker.pairs[cat])):
                checker._distance(cat, k, R[0], t[0])
    plain = (time.perf_counter() - t0) / len(frames)
    return {"naive_per_sample_s": naive, "no_prefilter_per_sample_s": plain,
            "pairs_mesh": {c: len(mesh_checker.pairs[c]) for c in CATEGORIES},
            "pairs_convex": {c: len(checker.pairs[c]) for c in CATEGORIES}}


def _outcome(rep) -> list:
    """Per transition: status, kind and clearances (to compare runs)."""
    return [(t.status, t.kind, None if not t.categories else
             {c: r.clearance for c, r in t.categories.items()}) for t in rep.transitions]


def run(args) -> int:
    """Run the benchmark and write ``collide.md`` / ``collide.json`` into ``args.out``."""
    from optdesign import load_patient
    from optdesign.collision import CheckSettings, verify_design
    from optdesign.collision.paths import joint_path

    repeats = args.repeats or (1 if args.quick else 3)
    n_ref = args.reference_samples or (60 if args.quick else 400)
    if args.record == "table2":
        patient = load_patient("average")
        robot, p_s, Q, names = workload(patient)
        source = "closed-form Table 2 workload"
    else:
        robot, patient, p_s, Q, names = record_workload(args.record)
        source = args.record
    if args.quick:
        Q, names = Q[:7], names[:7]
    settings = CheckSettings(workers=args.workers)
    load0 = os.getloadavg()
    walls, cpus, rep = [], [], None
    for k in range(repeats):
        print(f"collide bench: run {k + 1}/{repeats} ({len(names)} configurations)")
        c0, t0 = time.process_time(), time.perf_counter()
        rep = verify_design(robot, patient, p_s, Q, names, lift=args.lift, settings=settings)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        print(f"collide bench: {walls[-1]:.2f} s ({rep.plan_time:.2f} s planning)")
    t0 = time.perf_counter()
    single = verify_design(robot, patient, p_s, Q, names, lift=args.lift,
                           settings=CheckSettings(workers=1))
    single_wall = time.perf_counter() - t0
    # reference samples: spread over every straight joint path between the targets
    ok = np.isfinite(Q).all(axis=1)
    paths = [joint_path(Q[a], Q[b], settings.joint_step)
             for a, b in itertools.combinations(np.flatnonzero(ok), 2)]
    allq = np.concatenate([Q[ok]] + paths)
    pick = np.linspace(0, len(allq) - 1, min(n_ref, len(allq))).astype(int)
    print(f"collide bench: references on {len(pick)} samples")
    ref = _reference_times(robot, patient, p_s, allq[pick], settings)
    med = statistics.median(walls)
    searched = rep.samples + rep.plan_samples
    c = rep.counts()
    result = {
        "command": "optdesign bench collide" + (" --quick" if args.quick else "")
        + (f" --record {args.record}" if args.record != DEFAULT_RECORD else ""),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "quick": bool(args.quick), "source": source,
        "robot": robot.name, "design": robot.design, "p_s": list(map(float, p_s)),
        "points": names, "configurations": int(np.isfinite(Q).all(axis=1).sum()),
        "lift": args.lift, "workers": args.workers,
        "samples": rep.samples, "plan_samples": rep.plan_samples, "searched": searched,
        "transitions": len(rep.transitions), "counts": c,
        "queries": [{"a": a, "b": b, "seed": sd, "status": r.status, "time_s": r.time,
                     "motion_checks": r.checks} for a, b, sd, r in rep.queries],
        "exact_calls": rep.exact_calls,
        "wall_s": walls, "wall_median_s": med, "cpu_main_process_s": cpus,
        "plan_s": rep.plan_time, "check_s": rep.check_time,
        "wall_single_process_s": single_wall,
        "target_s": TARGET_S, "ratio_to_target": med / TARGET_S,
        **ref,
        "naive_total_estimate_s": ref["naive_per_sample_s"] * searched,
        "no_prefilter_total_estimate_s": ref["no_prefilter_per_sample_s"] * searched,
        "verdict": {"collision_free": rep.collision_free,
                    "configurations_free": rep.configurations_free,
                    "transitions_free": rep.transitions_free},
        "same_result_single_process": _outcome(rep) == _outcome(single),
        "loadavg": [load0, os.getloadavg()],
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version()},
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "collide.json").write_text(json.dumps(result, indent=1, default=float) + "\n")
    (out / "collide.md").write_text(_markdown(result))
    print(f"collide bench: median {med:.2f} s ({med / TARGET_S:.2f} × the {TARGET_S:.0f} s "
          f"target); wrote {out / 'collide.md'}")
    return 0


def _markdown(r: dict) -> str:
    med = r["wall_median_s"]
    naive, plain = r["naive_total_estimate_s"], r["no_prefilter_total_estimate_s"]
    d = ", ".join(f"{k} = {v:.4g}" for k, v in r["design"].items())
    c = r["counts"]
    timeouts = sum(q["status"] == "timeout" for q in r["queries"])
    lines = [
        "# Collision benchmark: 21 configurations and 210 transitions, planning included", "",
        f"Produced by `{r['command']}` on {r['date']}"
        + (" — **quick mode (7 configurations), not the reference numbers**" if r["quick"]
           else "") + ".", "",
        f"Workload: {r['source']} — {r['robot']} ({d}), p_s = "
        f"({', '.join(f'{v:.3f}' for v in r['p_s'])}) m, {len(r['points'])} targets "
        f"({r['configurations']} with a configuration), "
        f"{r['transitions']} transitions (lift h = {r['lift'] * 1e3:.0f} mm, move between the "
        "lifted configurations, lower; ≤ 1°/joint between samples). Outcome: "
        f"{c['straight']} straight, {c['planned']} planned, {c['timeout']} time-outs, "
        f"{c['failed']} failed; {len(r['queries'])} RRT-Connect queries ({timeouts} time-outs). "
        f"{r['samples']} configurations checked plus {r['plan_samples']} searched by the "
        f"planner and the shortcuts; {r['exact_calls']} FCL distance calls in the main "
        "process.", "",
        "| quantity | value |", "|---|---|",
        f"| `verify_design` wall time, planning included, median of {len(r['wall_s'])} "
        f"({r['workers']} processes) | **{med:.2f} s** "
        f"(runs: {', '.join(f'{w:.2f}' for w in r['wall_s'])}) |",
        f"| of which planning (last run) | {r['plan_s']:.2f} s |",
        f"| ratio to the {r['target_s']:.0f} s target | {r['ratio_to_target']:.2f} "
        f"({'met' if med <= r['target_s'] else 'NOT met'}) |",
        f"| same, 1 process | {r['wall_single_process_s']:.2f} s |",
        f"| naive reference (objects rebuilt per sample, BVH meshes, every pair), "
        f"extrapolated to the {r['searched']} configurations searched | {naive:.0f} s "
        f"({naive / med:.0f}× slower; {r['naive_per_sample_s'] * 1e3:.2f} ms/sample) |",
        f"| no-prefilter reference (reused convex objects, every pair), extrapolated | "
        f"{plain:.0f} s ({plain / med:.0f}× slower; "
        f"{r['no_prefilter_per_sample_s'] * 1e3:.2f} ms/sample) |",
        f"| identical verdicts and clearances with 1 and {r['workers']} processes | "
        f"{r['same_result_single_process']} |",
        "",
        "The references are timed on the same run's samples (spread over the straight joint "
        "paths between the targets) and multiplied by the number of configurations the "
        "verification searched. Pairs per sample: "
        + ", ".join(f"{k} {n}" for k, n in r["pairs_convex"].items()) + " (convex parts); "
        + ", ".join(f"{k} {n}" for k, n in r["pairs_mesh"].items()) + " (mesh bodies).", "",
        f"Verdict of the workload: collision-free {r['verdict']['collision_free']} "
        f"(targets free {r['verdict']['configurations_free']}, transitions free "
        f"{r['verdict']['transitions_free']}; see `optdesign collide` for the details).", "",
        f"Machine: {r['machine']['cpu_count']} CPUs, {r['machine']['platform']}, Python "
        f"{r['machine']['python']}; load average at start / end "
        f"{r['loadavg'][0][0]:.2f} / {r['loadavg'][1][0]:.2f} (shared machine).", "",
        "Raw timings: `collide.json`.", "",
    ]
    return "\n".join(lines)
