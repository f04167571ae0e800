"""``optdesign bench landscape``: is the UR5's optimum found by a larger global search?

For the UR5 the inner problem of Algorithm 1 has a closed form: at a design, every target's
κ-feasible closed-form IK branches (:func:`optdesign.ik.certify.closed_form_solutions`)
give the best μ̃ exactly, so ``M*(x) = Σ λ_i min_b μ̃_ib(x)`` (eq. 9) is the problem's
objective without any IK seed — the landscape itself, with no luck in the inner solver.
This benchmark searches it globally with CMA-ES with restarts (pycma; random starts in the
bounds, the population doubled every second restart, IPOP-style) from several seeds, at
several budgets of objective evaluations, and reports per budget the best M per seed and its
spread: the measured trade-off between budget and reproducibility of a plain global search.
A point without a κ-feasible branch adds 1e-2 to M (far above any feasible M ~ 1e-4).

The study's own result (``optdesign run``, its hopping over lifted NLPs) is compared with
these in the report when ``results/bench/robustness.json`` exists.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from optdesign.errors import InputError

#: Added to M for each point without a κ-feasible closed-form branch.
INFEASIBLE_POINT = 1e-2


def add_arguments(p) -> None:
    """Options of ``optdesign bench landscape``."""
    p.add_argument("--study", default="filippeschi2021_paper",
                   help="study whose UR5 problem to use")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--budgets", type=int, nargs="+", default=[5000, 20000, 60000],
                   help="objective evaluations per search")
    p.add_argument("--from-json", metavar="PATH",
                   help="re-tabulate the searches stored in a landscape JSON (none is run)")


def closed_form_objective(problem):
    """``M*(x)`` of a UR5 design problem by the closed form (module docstring).

    The per-point best is :func:`optdesign.ik.certify.certify`'s closed-form optimum.
    """
    from optdesign.ik.certify import certify
    from optdesign.robots import Robot

    if problem.spec.nq != 6:
        raise InputError(f"bench landscape needs a 6-joint chain with a closed form, got "
                         f"{problem.spec.name}")
    unused = np.zeros(problem.n_points)  # certify compares with a multistart; none here

    def M(x: np.ndarray) -> float:
        p_s, design = problem.split(x)
        best = certify(Robot(problem.spec, design), problem.target_poses(p_s), unused,
                       kappa_max=problem.kappa_max, w_u=problem.w_u).mu_closed_form
        bad = ~np.isfinite(best)
        return float(problem.points.lam @ np.where(bad, 0.0, best)) + INFEASIBLE_POINT * bad.sum()

    return M


def cma_restarts(f, lower, upper, budget: int, seed: int) -> tuple[float, np.ndarray, int]:
    """CMA-ES with restarts on ``f`` over the box; (best f, best x, restarts)."""
    import cma

    rng = np.random.default_rng(seed)
    span = upper - lower
    best_f, best_u, n, runs, pop = np.inf, None, 0, 0, 10
    while n < budget:
        es = cma.CMAEvolutionStrategy(rng.random(len(lower)), 0.3,
                                      {"bounds": [0.0, 1.0], "popsize": pop, "verbose": -9,
                                       "seed": int(rng.integers(1, 2**30)),
                                       "maxfevals": budget - n, "tolfun": 1e-12,
                                       "tolx": 1e-7})
        while not es.stop():
            U = es.ask()
            es.tell(U, [f(lower + np.clip(u, 0.0, 1.0) * span) for u in U])
        n += es.countevals
        runs += 1
        if es.result.fbest < best_f:
            best_f, best_u = float(es.result.fbest), np.clip(es.result.xbest, 0.0, 1.0)
        if runs % 2 == 0:
            pop = min(2 * pop, 160)
    return best_f, lower + best_u * span, runs


def run(args) -> int:
    """Run the benchmark; writes ``landscape.{md,json}`` into ``args.out``."""
    from optdesign.results_format.files import write_json
    from optdesign.study.config import load_study
    from optdesign.study.problem import design_problem

    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "landscape.md").write_text(_report(data, out, Path(args.from_json)))
        print(f"wrote {out / 'landscape.md'}")
        return 0
    study = load_study(args.study)
    problem = design_problem(study, "ur5")
    f = closed_form_objective(problem)
    seeds = args.seeds[:2] if args.quick else args.seeds
    budgets = [200] if args.quick else args.budgets
    rows = []
    for budget in budgets:
        for seed in seeds:
            t0 = time.perf_counter()
            M, x, restarts = cma_restarts(f, problem.lower, problem.upper, budget, seed)
            rows.append({"budget": budget, "seed": seed, "M": M, "x": x.tolist(),
                         "restarts": restarts, "wall_time": time.perf_counter() - t0})
            print(f"budget {budget}, seed {seed}: M = {M * 1e4:.4f}e-4 "
                  f"({restarts} restarts, {rows[-1]['wall_time']:.0f} s)", flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = {"study": study.name, "robot": "ur5", "seeds": seeds, "budgets": budgets,
            "variables": list(problem.variables), "runs": rows, "quick": bool(args.quick)}
    write_json(out / "landscape.json", data)
    (out / "landscape.md").write_text(_report(data, out))
    print(f"wrote {out / 'landscape.md'}")
    return 0


def _report(d: dict, out: Path, source: Path | None = None) -> str:
    seeds = d["seeds"]
    cmd = (f"optdesign bench landscape --study {d['study']} --seeds "
           f"{' '.join(map(str, seeds))} --budgets {' '.join(map(str, d['budgets']))}"
           + (" --quick" if d["quick"] else ""))
    if source is not None:
        cmd = (f"optdesign bench landscape --from-json {source}` from the searches stored "
               f"there, made by `{cmd}")
    L = ["# Benchmark: a larger global search of the UR5's exact objective", "",
         f"Produced by `{cmd}`. The objective is M*(x) = Σ λ_i min_b "
         "μ̃_ib(x) with every target's κ-feasible closed-form IK branch (exact for the UR5, "
         "no IK seed involved); the search is CMA-ES with restarts (random starts in the "
         "bounds, population doubled every second restart). Best M [1e-4] per seed and its "
         "spread (max/min − 1) against the 1 % goal:", "",
         "| evaluations | " + " | ".join(f"seed {s}" for s in seeds)
         + " | spread | wall per search [s] (median) |",
         "|---|" + "---|" * len(seeds) + "---|---|"]
    for b in d["budgets"]:
        rs = [r for r in d["runs"] if r["budget"] == b]
        M = np.array([r["M"] for r in rs])
        L.append(f"| {b} | " + " | ".join(f"{m * 1e4:.4f}" for m in M)
                 + f" | {100 * (M.max() / M.min() - 1):.1f} % | "
                 f"{np.median([r['wall_time'] for r in rs]):.0f} |")
    last = [r for r in d["runs"] if r["budget"] == d["budgets"][-1]]
    L += ["", f"Designs at {d['budgets'][-1]} evaluations ({', '.join(d['variables'])}; m, "
          "rad):", ""]
    L += [f"- seed {r['seed']}: M {r['M'] * 1e4:.4f}e-4, x = "
          + ", ".join(f"{v:.3f}" for v in r["x"]) for r in last]
    rob = out / "robustness.json"
    if rob.exists():
        try:
            ms = json.loads(rob.read_text())["table"]["ur5"]["M"]
            L += ["", "The study's final method (`results/bench/robustness.json`, hopping over "
                  "lifted NLPs) gave " + ", ".join(f"{m * 1e4:.4f}" for m in ms)
                  + " (1e-4) over its seeds."]
        except (KeyError, TypeError, ValueError):
            pass
    return "\n".join(L) + "\n"
