"""``optdesign bench ik``: batched DLS IK vs roboticstoolbox-python's C++ ``ik_LM``.

Both engines solve the same N random reachable targets (FK of uniform in-limit configurations)
for the pose of the same frame, the probe frame at C, with the same seed budget: S + R
searches of at most ``--max-iter`` iterations each, stopping at the first success (ours: the
S seeds, then ``solve_ik``'s R restart seeds for the targets the S seeds left unsolved; rtb:
``slimit = S + R``, or the same S + R seeds in turn). In one run, repeats are
interleaved (ours, then each rtb variant, then again) and the medians are quoted with their
ratios. Every success either engine reports is re-checked here by FK (``Robot.fk``): position
error < 1e-9 m, rotation angle (log map) < 1e-9 rad and every joint within its limits.

The rtb side runs in a worker process (:mod:`optdesign.bench.rtb_reference`), whose
interpreter ``--rtb-python`` may belong to another virtual environment.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from optdesign.cli.arguments import add_robots
from optdesign.errors import OptdesignError
from optdesign.ik.solve import DEFAULT_RESTARTS
from optdesign.kinematics.numeric import rotation_angle

TOL_POS = 1e-9  # [m], success threshold of the verification and of our engine
TOL_ROT = 1e-9  # [rad]
THROUGHPUT_RATIO_TARGET = 10.0  # batched throughput over the C++ ik_LM the engine must beat
THROUGHPUT_TARGET = 100_000.0  # [solves/s], batched engine on the 2-core machine
SUCCESS_TARGET = 0.999  # verified success of ours on reachable targets: a lost point costs 1e8 in M


def add_arguments(p) -> None:
    """Options of ``optdesign bench ik``."""
    add_robots(p, default=["ur5", "ur5p1", "panda"], help="robot names (default ur5 ur5p1 panda)")
    p.add_argument("--targets", type=int, help="targets per robot (default 10000; quick 200)")
    p.add_argument("--seeds", type=int, default=6, help="seeds S tried first per target")
    p.add_argument("--restarts", type=int, default=DEFAULT_RESTARTS,
                   help="restart seeds R for the targets the S seeds leave unsolved (ours: "
                        "solve_ik's restarts; rtb gets the same budget S + R)")
    p.add_argument("--max-iter", type=int, default=100,
                   help="iterations per search (our max_iter = rtb ilimit)")
    p.add_argument("--repeats", type=int, help="timed repeats (default 5; quick 2)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random targets")
    p.add_argument("--rtb-python", metavar="PATH",
                   help="interpreter with roboticstoolbox-python (default: this one)")
    p.add_argument("--rtb-workers", type=int, default=len(os.sched_getaffinity(0)),
                   help="processes of the parallel rtb variant (default: usable CPUs)")
    p.add_argument("--skip-rtb", action="store_true",
                   help="our engine only, for smoke tests; the report says so")


# --- verification ----------------------------------------------------------------------
def verify(robot, targets: np.ndarray, q: np.ndarray, claimed: np.ndarray) -> dict:
    """Re-check claimed solutions by our FK.

    Args:
        robot: The chain.
        targets: (N, 4, 4) target poses of the probe frame at C.
        q: (N, n) returned configurations [rad] / [m].
        claimed: (N,) the engine's own success flags.

    Returns:
        ``success`` (claimed and verified), ``pos_err`` [m], ``rot_err`` [rad] (inf where q
        is not finite), ``in_limits``, all (N,).
    """
    N = targets.shape[0]
    pe, re = np.full(N, np.inf), np.full(N, np.inf)
    finite = np.isfinite(q).all(axis=1)
    idx = np.flatnonzero(finite)
    if idx.size:
        T = np.array([robot.fk(q[i]) for i in idx])
        pe[idx] = np.linalg.norm(T[:, :3, 3] - targets[idx, :3, 3], axis=1)
        R = np.swapaxes(targets[idx, :3, :3], -1, -2) @ T[:, :3, :3]
        re[idx] = rotation_angle(R)
    in_limits = finite & ((q >= robot.lower) & (q <= robot.upper)).all(axis=1)
    ok = claimed & in_limits & (pe < TOL_POS) & (re < TOL_ROT)
    return {"success": ok, "pos_err": pe, "rot_err": re, "in_limits": in_limits}


def _summary(robot, targets, q, claimed, seconds, searches, iterations) -> dict:
    v = verify(robot, targets, q, claimed)
    ok = v["success"]
    med = (lambda a: float(np.median(a[ok]))) if ok.any() else (lambda a: float("nan"))
    mx = (lambda a: float(np.max(a[ok]))) if ok.any() else (lambda a: float("nan"))
    return {
        "seconds": float(seconds),
        "solves_per_s": targets.shape[0] / seconds,
        "success_reported": float(np.mean(claimed)),
        "success_verified": float(np.mean(ok)),
        "false_successes": int(np.sum(claimed & ~ok)),
        "pos_err_median": med(v["pos_err"]), "pos_err_max": mx(v["pos_err"]),
        "rot_err_median": med(v["rot_err"]), "rot_err_max": mx(v["rot_err"]),
        "searches_mean": float(np.mean(searches)),
        "iterations_mean": float(np.mean(iterations)),
    }


# --- the two engines -------------------------------------------------------------------
def _ours(robot, targets, seeds, max_iter: int, threads: int,
          restarts: int = DEFAULT_RESTARTS) -> tuple[dict, float]:
    import numba

    from optdesign.ik import solve_ik

    prev = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        t0 = time.perf_counter()
        res = solve_ik(robot, targets, seeds, tol_pos=TOL_POS, tol_rot=TOL_ROT,
                       max_iter=max_iter, stop_at_first=True, restarts=restarts,
                       return_jacobian=False)
        dt = time.perf_counter() - t0
    finally:
        numba.set_num_threads(prev)
    # stop_at_first keeps the seed runs used in .iterations (total) and the final q
    return {"q": res.q[:, 0], "success": res.success[:, 0], "iterations": res.iterations[:, 0],
            "searches": _searches_used(res)}, dt


def _searches_used(res) -> np.ndarray:
    used = getattr(res, "seeds_used", None)
    if used is None:
        return np.full(res.q.shape[0], np.nan)
    return np.asarray(used)


def _engines(args, threads: int) -> list[dict]:
    rows = [{"key": "ours", "engine": f"optdesign solve_ik ({threads} threads)",
             "threads": threads}]
    if threads > 1:
        rows.append({"key": "ours_1", "engine": "optdesign solve_ik (1 thread)", "threads": 1})
    if not args.skip_rtb:
        rows.append({"key": "rtb_restarts", "engine": "rtb ik_LM, q0 = seed 1 + own restarts",
                     "mode": "restarts", "workers": 1})
        rows.append({"key": "rtb_seeds", "engine": "rtb ik_LM, our S + R seeds in turn",
                     "mode": "seeds", "workers": 1})
        if args.rtb_workers > 1:
            rows.append({"key": "rtb_restarts_par",
                         "engine": f"rtb ik_LM, q0 = seed 1 + own restarts, "
                                   f"{args.rtb_workers} processes",
                         "mode": "restarts", "workers": args.rtb_workers})
    return rows


def bench_robot(name: str, args, rtb_python: str | None, tmp: Path) -> dict:
    """Measure every engine on one robot; returns the raw record."""
    import numba

    from optdesign.bench import rtb_reference as ref
    from optdesign.ik.seeds import default_seeds
    from optdesign.robots import load_robot

    robot = load_robot(name)
    rng = np.random.default_rng(args.seed)
    q_true = robot.random_configurations(args.targets, rng)
    targets = np.array([robot.fk(q) for q in q_true])
    seeds = default_seeds(robot, args.seeds)
    budget = default_seeds(robot, args.seeds + args.restarts)  # rtb: the same S + R seeds
    rows = _engines(args, numba.get_num_threads())
    rec = {"robot": name, "nq": robot.nq, "design": robot.design, "n_targets": args.targets,
           "seeds": seeds.tolist(), "restarts": args.restarts, "rows": rows}

    worker = None
    if not args.skip_rtb:
        worker = ref.RtbWorker(rtb_python, tmp / name, ref.chain_description(robot))
        rec["rtb"] = worker.info
    try:
        if worker is not None:  # same kinematics, checked before any timing
            q_chk = np.vstack([q_true[:4], seeds, np.zeros(robot.nq)[None]])
            q_chk = np.clip(q_chk, robot.lower, robot.upper)
            diff = float(np.abs(worker.fk(q_chk) - np.array([robot.fk(q) for q in q_chk])).max())
            rec["fk_check_max_abs_diff"] = diff
            rec["fk_check_configurations"] = len(q_chk)
            if not diff < 1e-9:
                raise OptdesignError(f"{name}: rtb FK differs from ours by {diff:.3g} (> 1e-9)")
            handle = worker.put_targets(targets, budget)
            warm = worker.put_targets(targets[:16], budget)
        _ours(robot, targets[:16], seeds, args.max_iter, 1, args.restarts)  # compile the kernels
        for r in rows:
            r["runs"] = []
            if "mode" in r:
                worker.solve(warm, mode=r["mode"], ilimit=args.max_iter,
                             tol=ref.TOL_E_FOR_1E9, workers=r["workers"])
        solved = {}  # verified success per target of each row's last repeat
        for _ in range(args.repeats):
            for r in rows:
                if "mode" in r:
                    out = worker.solve(handle, mode=r["mode"], ilimit=args.max_iter,
                                       tol=ref.TOL_E_FOR_1E9, workers=r["workers"])
                    dt = out["seconds"]
                else:
                    out, dt = _ours(robot, targets, seeds, args.max_iter, r["threads"],
                                    args.restarts)
                r["runs"].append(_summary(robot, targets, out["q"], out["success"], dt,
                                          out["searches"], out["iterations"]))
                solved[r["engine"]] = out
        ok = {e: verify(robot, targets, o["q"], o["success"])["success"]
              for e, o in solved.items()}
        mine = ok[rows[0]["engine"]]
        rec["unsolved_overlap"] = [
            {"engine": e, "unsolved_by_both": int((~mine & ~v).sum()),
             "unsolved_only_by_ours": int((~mine & v).sum()),
             "unsolved_only_by_this": int((mine & ~v).sum())}
            for e, v in ok.items() if e != rows[0]["engine"]]
    finally:
        if worker is not None:
            worker.close()
    for r in rows:
        sps = [x["solves_per_s"] for x in r["runs"]]
        r["solves_per_s_median"] = float(np.median(sps))
        r["solves_per_s_range"] = [float(min(sps)), float(max(sps))]
        for k in ("success_verified", "success_reported", "pos_err_median", "rot_err_median"):
            r[k] = float(np.median([x[k] for x in r["runs"]]))
        r["false_successes_max"] = max(x["false_successes"] for x in r["runs"])
    ours = rows[0]["solves_per_s_median"]
    for r in rows:
        r["ratio_ours_over_this"] = ours / r["solves_per_s_median"]
    return rec


# --- report ----------------------------------------------------------------------------
def _environment(threads: int) -> dict:
    import numba

    try:
        import pinocchio

        pin_version = pinocchio.__version__
    except ImportError:  # not needed by the benchmark itself
        pin_version = None
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text()
                .splitlines() if ln.startswith("model name")), platform.processor())
    return {"python": platform.python_version(), "numpy": np.__version__,
            "numba": numba.__version__, "numba_threads": threads, "pinocchio": pin_version,
            "cpu_count": os.cpu_count(), "cpus_usable": len(os.sched_getaffinity(0)),
            "cpu_model": cpu, "platform": platform.platform()}


def _targets_met(rec: dict) -> list[str]:
    rows = {r["key"]: r for r in rec["rows"]}
    ours = rows["ours"]
    sure = ours["success_verified"] >= SUCCESS_TARGET and not ours["false_successes_max"]
    out = [f"ours ≥ {THROUGHPUT_TARGET:,.0f} solves/s: "
           f"{'met' if ours['solves_per_s_median'] >= THROUGHPUT_TARGET else 'NOT met'} "
           f"({ours['solves_per_s_median']:,.0f})",
           f"ours ≥ {100 * SUCCESS_TARGET:.1f}% verified success with 0 false successes: "
           f"{'met' if sure else 'NOT met'} ({100 * ours['success_verified']:.2f}%, "
           f"{ours['false_successes_max']} false)"]
    ref = [r for r in rec["rows"] if "mode" in r]
    if ref:
        fastest = max(ref, key=lambda r: r["solves_per_s_median"])
        surest = max(ref, key=lambda r: r["success_verified"])
        fast = fastest["ratio_ours_over_this"] >= THROUGHPUT_RATIO_TARGET
        good = ours["success_verified"] >= surest["success_verified"]
        out.append(f"≥ {THROUGHPUT_RATIO_TARGET:g}× every rtb variant at equal or better "
                   f"success than every rtb variant: {'met' if fast and good else 'NOT met'} "
                   f"(throughput ratio {fastest['ratio_ours_over_this']:.2f}× vs the fastest, "
                   f"{fastest['engine']}: {'met' if fast else 'NOT met'}; success "
                   f"{100 * ours['success_verified']:.2f}% vs the best, {surest['engine']}, "
                   f"{100 * surest['success_verified']:.2f}%: {'met' if good else 'NOT met'})")
    return out


def _finite(x):
    """``x`` with NaN / inf floats as None, so that ``ik.json`` is strict JSON."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def write_report(out: Path, result: dict) -> None:
    """Write ``ik.md`` (table and settings) and ``ik.json`` (raw timings) into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "ik.json").write_text(json.dumps(_finite(result), indent=1, allow_nan=False))
    s, env = result["settings"], result["environment"]
    L = ["# IK benchmark: optdesign `solve_ik` vs roboticstoolbox-python `ik_LM` (C++)", "",
         f"Produced by `{result['command']}` on {result['date']}"
         + (" — **quick mode (small sizes), not the reference numbers**" if s["quick"] else "")
         + ".", ""]
    if s["skip_rtb"]:
        L += ["**The rtb reference was not run (`--skip-rtb`): no ratios.**", ""]
    L += [f"Solves/s = targets / wall time of one pass over all {s['targets']} targets (median "
          f"over {s['repeats']} interleaved repeats, min–max in brackets). Success = verified "
          "by our FK: position < 1e-9 m, rotation angle < 1e-9 rad, joints within limits "
          "(the engine's own claim in brackets). Ratio = our solves/s (all threads) / the "
          "row's. Pose errors: medians over verified successes.", "",
          "| robot | engine | solves/s median [min–max] | success verified [claimed] | "
          "false successes | ratio | median pos err [m] | median rot err [rad] | "
          "searches/target | iterations/target |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for rec in result["robots"]:
        for r in rec["rows"]:
            lo, hi = r["solves_per_s_range"]
            last = r["runs"][-1]
            srch = "—" if np.isnan(last["searches_mean"]) else f"{last['searches_mean']:.2f}"
            L.append(
                f"| {rec['robot']} | {r['engine']} | {r['solves_per_s_median']:,.0f} "
                f"[{lo:,.0f}–{hi:,.0f}] | {100 * r['success_verified']:.2f}% "
                f"[{100 * r['success_reported']:.2f}%] | {r['false_successes_max']} | "
                f"{r['ratio_ours_over_this']:.2f} | {r['pos_err_median']:.1e} | "
                f"{r['rot_err_median']:.1e} | {srch} | {last['iterations_mean']:.1f} |")
    L += ["", "## Unsolved targets: ours vs each other engine", "",
          "Verified outcomes of each engine's last repeat, per target, against our first row.",
          "", "| robot | engine | unsolved by both | only by ours | only by this engine |",
          "|---|---|---|---|---|"]
    for rec in result["robots"]:
        for u in rec.get("unsolved_overlap", []):
            L.append(f"| {rec['robot']} | {u['engine']} | {u['unsolved_by_both']} | "
                     f"{u['unsolved_only_by_ours']} | {u['unsolved_only_by_this']} |")
    L += ["", "## Targets", ""]
    for rec in result["robots"]:
        L += [f"- {rec['robot']}: {t}" for t in _targets_met(rec)]
    L += ["", "## Settings", "",
          f"- targets: FK of {s['targets']} configurations uniform within the joint limits "
          f"(numpy default_rng({s['seed']})), the pose of the probe frame at C with the "
          "robot's default design; the same (N, 4, 4) array goes to both engines",
          f"- seed budget: S + R = {s['seeds']} + {s['restarts']} searches per target at "
          f"most, stop at the first success; ≤ {s['max_iter']} iterations per search (our "
          "`max_iter`, rtb `ilimit`)",
          "- ours: `solve_ik(robot, targets, default_seeds(robot, S), tol_pos=1e-9, "
          "tol_rot=1e-9, stop_at_first=True, restarts=R, return_jacobian=False)`, default "
          "damping (Chan–Lawrence): the S seeds (the paper's six), then R restart seeds only "
          "for the targets the S left unsolved; seeds and restart seeds are the first S + R "
          "points of the deterministic scrambled-Halton sequence",
          f"- rtb: `ETS.ik_LM(Tep, q0, ilimit={s['max_iter']}, slimit, tol={s['rtb_tol']:g}, "
          "joint_limits=True, method='chan', k=1.0)` on `DHRobot(...).ets()` built from our "
          "DH rows (RevoluteDH / RevoluteMDH) with our probe transform as `tool`; "
          f"tol = {s['rtb_tol']:g} on E = ½ eᵀe means ‖e‖ < 1e-9 (position and angle-axis), "
          "so rtb's own criterion implies ours. Variants: *own restarts*: one call per target "
          "with q0 = our seed 1 and slimit = S + R (rtb draws the later q0 itself, uniformly "
          "in the limits, from C `rand()`; `ETS.ik_LM` does not take a matrix of q0); *our "
          "seeds in turn*: our S + R seeds one `slimit=1` call each until success (the "
          "identical seed set, paying rtb's Python call overhead once per search); "
          "*processes*: the "
          "targets split in contiguous chunks over a forked `multiprocessing` pool",
          "- timing: wall clock around the solve only (ours: the `solve_ik` call including "
          "its input checks; rtb: the Python loop of `ik_LM` calls inside the worker); "
          "kernels compiled and pools started before timing",
          "- FK agreement rtb vs ours, checked before timing (max |ΔT| over 4 targets' "
          "configurations, the S seeds and q = 0; must be < 1e-9): "
          + (", ".join(f"{rec['robot']} {rec['fk_check_max_abs_diff']:.1e}"
                       for rec in result["robots"] if "fk_check_max_abs_diff" in rec)
             or "not run"),
          f"- machine: {env['cpu_model']}, {env['cpu_count']} CPUs ({env['cpus_usable']} "
          f"usable), {env['platform']}; load average at start / end: "
          f"{result['loadavg'][0]} / {result['loadavg'][1]} (the machine is shared; medians "
          "over interleaved repeats)",
          f"- versions: optdesign side Python {env['python']}, NumPy {env['numpy']}, Numba "
          f"{env['numba']} ({env['numba_threads']} threads), Pinocchio {env['pinocchio']}"]
    rtb = next((rec["rtb"] for rec in result["robots"] if "rtb" in rec), None)
    if rtb:
        L.append(f"- rtb side: roboticstoolbox-python {rtb['rtb']}, NumPy {rtb['numpy']}, "
                 f"Python {rtb['python']} (`{rtb['executable']}`)")
    L += ["", "Raw timings and per-repeat outcomes: `ik.json`.", ""]
    (out / "ik.md").write_text("\n".join(L))


def run(args) -> int:
    """Run the benchmark and write ``ik.md`` / ``ik.json`` into ``args.out``."""
    import datetime

    import numba

    from optdesign.bench import rtb_reference as ref

    args.targets = args.targets or (200 if args.quick else 10_000)
    args.repeats = args.repeats or (2 if args.quick else 5)
    if args.targets < 1 or args.repeats < 1 or args.seeds < 1 or args.max_iter < 1:
        raise OptdesignError("--targets, --repeats, --seeds and --max-iter must be >= 1")
    if args.restarts < 0:
        raise OptdesignError("--restarts must be >= 0")
    rtb_python = None if args.skip_rtb else ref.locate_python(args.rtb_python)
    threads = numba.get_num_threads()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench_ik_") as tmp:
        robots = [bench_robot(n, args, rtb_python, Path(tmp)) for n in args.robots]
    cmd = (f"optdesign bench ik --robots {' '.join(args.robots)} --targets {args.targets} --seeds "
           f"{args.seeds} --restarts {args.restarts} --max-iter {args.max_iter} --repeats "
           f"{args.repeats} --seed {args.seed}"
           + (" --skip-rtb" if args.skip_rtb else f" --rtb-workers {args.rtb_workers}")
           + (f" --rtb-python {args.rtb_python}" if args.rtb_python else ""))
    result = {
        "command": cmd,
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "settings": {"targets": args.targets, "seeds": args.seeds, "restarts": args.restarts,
                     "max_iter": args.max_iter,
                     "repeats": args.repeats, "seed": args.seed, "tol_pos": TOL_POS,
                     "tol_rot": TOL_ROT, "rtb_tol": ref.TOL_E_FOR_1E9, "quick": bool(args.quick),
                     "skip_rtb": bool(args.skip_rtb), "rtb_workers": args.rtb_workers},
        "environment": _environment(threads),
        "loadavg": [round(load0, 2), round(os.getloadavg()[0], 2)],
        "robots": robots,
    }
    out = Path(args.out)
    write_report(out, result)
    print((out / "ik.md").read_text())
    return 0
