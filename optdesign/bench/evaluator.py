"""``optdesign bench evaluator``: one nested evaluation (21 points × 6 seeds) of Algorithm 1.

Measured side by side in one run:

* ours — :class:`~optdesign.study.evaluator.NestedEvaluator` (compiled batched DLS, compiled
  μ̃/κ), with 1 and with 2 threads;
* reference — the same algorithm written the plain way: a Python loop over points and
  seeds, each a damped least-squares loop on Pinocchio's FK and Jacobian, μ̃ and κ with
  NumPy (what a direct port of the paper's MATLAB loop over ``ikine`` looks like).

Both evaluate the same designs (seeded, within the study bounds) and must agree on which
points are feasible; the report gives medians and the ratio. Target: ≤ 2 ms
median for the UR5.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from optdesign.index import condition_number, mu_tilde, probe_frame_jacobian
from optdesign.kinematics.numeric import rotation_log
from optdesign.robots import Robot

TARGET_MS = 2.0


def add_arguments(p) -> None:
    """Options of ``optdesign bench evaluator``."""
    p.add_argument("--robot", default="ur5", help="robot of the default study")
    p.add_argument("--designs", type=int, default=20, help="designs evaluated per repeat")
    p.add_argument("--repeats", type=int, default=10, help="repeats of our evaluator")


def reference_evaluate(ev, x: np.ndarray, max_iter: int = 100) -> tuple[float, np.ndarray]:
    """Algorithm 1 the plain way (Python loops, Pinocchio, NumPy); returns (M, feasible)."""
    p_s, design = ev.split(x)
    robot = Robot(ev.spec, design)
    T_all = ev.points.poses(p_s)
    mus, feas = [], []
    for T in T_all:
        best = np.inf
        for q0 in ev.seeds:
            q = q0.copy()
            for _ in range(max_iter):
                F = robot.fk(q)
                e = np.concatenate([T[:3, 3] - F[:3, 3], rotation_log(T[:3, :3] @ F[:3, :3].T)])
                if np.linalg.norm(e[:3]) < ev.study.ik.tol_pos and \
                        np.linalg.norm(e[3:]) < ev.study.ik.tol_rot:
                    J = robot.jacobian(q)
                    if condition_number(J, ev.spec.length_scale) < ev.kappa_max:
                        best = min(best, float(mu_tilde(probe_frame_jacobian(J, T[:3, :3]),
                                                        ev.w_t, ev.w_u)))
                    break
                J = robot.jacobian(q)
                lam2 = 0.01 * 0.5 * e @ e + 1e-10
                dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), e)
                q = np.clip(q + dq, ev.joint_lower, ev.joint_upper)
        feas.append(np.isfinite(best))
        mus.append(best if np.isfinite(best) else ev.study.penalty)
    return float(np.dot(ev.points.lam, mus)), np.array(feas)


def run(args) -> int:
    """Run the benchmark and write ``evaluator.md`` / ``evaluator.json``."""
    import numba

    from optdesign.study.config import load_study
    from optdesign.study.evaluator import NestedEvaluator

    study = load_study("filippeschi2021")
    ev = NestedEvaluator(study, args.robot)
    rng = np.random.default_rng(7)
    n_designs = 5 if args.quick else args.designs
    repeats = 2 if args.quick else args.repeats
    X = rng.uniform(ev.lower, ev.upper, size=(n_designs, len(ev.lower)))
    for x in X:  # compile / warm caches
        ev.evaluate(x)
    ours = {}
    for threads in (1, 2):
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        ts = []
        for _ in range(repeats):
            for x in X:
                t = time.perf_counter()
                ev.evaluate(x)
                ts.append(time.perf_counter() - t)
        ours[threads] = ts
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    ref_ts, agree = [], 0
    for x in X[: max(2, n_designs // 4)]:
        t = time.perf_counter()
        _, feas_ref = reference_evaluate(ev, x)
        ref_ts.append(time.perf_counter() - t)
        agree += int(np.array_equal(feas_ref, ev.evaluate(x).feasible))
    med = {k: float(np.median(v)) * 1e3 for k, v in ours.items()}
    ref_med = float(np.median(ref_ts)) * 1e3
    best_threads = min(med, key=med.get)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = {"robot": args.robot, "designs": n_designs, "repeats": repeats,
            "ours_ms": {str(k): [t * 1e3 for t in v] for k, v in ours.items()},
            "reference_ms": [t * 1e3 for t in ref_ts], "feasibility_agreement":
            f"{agree}/{len(ref_ts)}", "cpu_count": os.cpu_count(),
            "python": platform.python_version(), "quick": bool(args.quick)}
    (out / "evaluator.json").write_text(json.dumps(data, indent=1) + "\n")
    lines = [
        "# Benchmark: one nested evaluation (Algorithm 1, 21 points × 6 seeds)", "",
        "Produced by `optdesign bench evaluator"
        + (" --quick" if args.quick else "") + "`. Medians over "
        f"{repeats} × {n_designs} seeded designs in the bounds of `studies/filippeschi2021.toml` "
        f"({args.robot}); {os.cpu_count()} CPUs; the machine is shared, so compare ratios.", "",
        "| engine | median [ms] | ratio to ours (best) |", "|---|---|---|",
    ]
    for k in (1, 2):
        lines.append(f"| ours, {k} thread{'s' if k > 1 else ''} | {med[k]:.3f} | "
                     f"{med[k] / med[best_threads]:.2f} |")
    lines.append(f"| reference: Python loop on Pinocchio + NumPy | {ref_med:.1f} | "
                 f"{ref_med / med[best_threads]:.0f} |")
    verdict = "met" if med[best_threads] <= TARGET_MS else "NOT met"
    lines += ["", f"Target ≤ {TARGET_MS} ms median: **{verdict}** "
              f"({med[best_threads]:.3f} ms with {best_threads} thread(s)). Feasible-point sets "
              f"agree with the reference on {agree}/{len(ref_ts)} designs (different DLS "
              "details may converge differently on hard points).", ""]
    (out / "evaluator.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0
