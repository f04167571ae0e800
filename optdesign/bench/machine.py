"""``optdesign bench machine``: does the study's answer depend on the machine?

The seed-robust search asks that the same command on two machines give M within 1e-6 relative
and the same design, or that a difference be explained by a measured cause (CPU kernels, thread
scheduling). With one machine at hand, this benchmark runs the same study command once per
*variant* of the things that differ between machines and compares every result with the
reference run, field by field (:func:`optdesign.results_format.compare.compare_folders`):

* ``reference``: the command as given (``--workers 2``), in the package's pinned
  floating-point environment (``optdesign.PINNED_ENVIRONMENT``: OpenBLAS's Nehalem kernels,
  one BLAS thread);
* ``one worker``: ``--workers 1`` (another process scheduling: every solve in one process);
* ``one thread``: ``NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1`` (no threaded compiled kernels);
* ``NumPy SIMD``: ``NPY_DISABLE_CPU_FEATURES=X86_V3``: NumPy's universal functions without
  their AVX2/FMA code paths, as on a CPU without them;
* ``Numba CPU``: ``NUMBA_CPU_NAME=generic`` with an empty cache: the compiled kernels built for
  a generic x86-64 instead of this CPU;
* ``BLAS kernels``: ``OPENBLAS_CORETYPE=Haswell``: the pin overridden by the kernels OpenBLAS
  picks for this CPU unpinned (AVX2) — what another machine would use without the pin;
* ``BLAS threads``: ``OPENBLAS_NUM_THREADS=2``: the pin overridden by two BLAS threads, as
  OpenBLAS starts on a 2-core machine unpinned.

The last two show what the pin protects against; they are expected to differ.

Each variant is one subprocess, one after the other. A variant *reproduces* the reference
when M agrees within 1e-6 relative and the design within 1e-6 of each variable's range; it is
*identical* when no JSON field differs (wall-clock fields left out). Writes ``machine.md`` and
``machine.json``.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

from optdesign.bench.study import timed_study_run
from optdesign.cli.arguments import add_robots, add_workers
from optdesign.results_format.compare import compare_folders

#: The same command on two machines gives M within this relative difference (machine independence).
M_RTOL = 1e-6
#: ... and the same design: every variable within this fraction of its range.
X_RTOL = 1e-6

#: (name, what differs, environment overrides, workers; None = the --workers given).
VARIANTS = (
    ("reference", "the command as given", {}, None),
    ("one worker", "`--workers 1`", {}, 1),
    ("one thread", "`NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1`",
     {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}, None),
    ("NumPy SIMD", "`NPY_DISABLE_CPU_FEATURES=X86_V3`",
     {"NPY_DISABLE_CPU_FEATURES": "X86_V3"}, None),
    ("Numba CPU", "`NUMBA_CPU_NAME=generic`, empty Numba cache",
     {"NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": "{tmp}/numba-generic"}, None),
    ("BLAS kernels", "`OPENBLAS_CORETYPE=Haswell` (pin overridden)",
     {"OPENBLAS_CORETYPE": "Haswell"}, None),
    ("BLAS threads", "`OPENBLAS_NUM_THREADS=2` (pin overridden)",
     {"OPENBLAS_NUM_THREADS": "2"}, None),
)

#: Variants that override the pinned environment: expected to differ, not a failure.
OVERRIDES_PIN = frozenset({"BLAS kernels", "BLAS threads"})


def add_arguments(p) -> None:
    """Options of ``optdesign bench machine``."""
    p.add_argument("--study", default="filippeschi2021", help="study to run")
    p.add_argument("--seed", type=int, help="override the study's seed")
    add_robots(p, help="only these robots of the study")
    add_workers(p, what="processes per run (the reference)")
    p.add_argument("--variants", nargs="+", metavar="NAME",
                   help="only these variants (names of the module docstring; the reference "
                        "always runs)")
    p.add_argument("--from-json", metavar="PATH",
                   help="re-tabulate the runs stored in a machine.json (no study is run)")


def _command(args, out_dir: Path, workers: int) -> list[str]:
    cmd = [sys.executable, "-m", "optdesign", "run", args.study, "--out", str(out_dir),
           "--workers", str(workers), "--no-progress", "--no-figures", "--no-collisions"]
    if args.robots:
        cmd += ["--robots", *args.robots]
    if args.seed is not None:
        cmd += ["--seed", str(args.seed)]
    if args.quick:
        cmd += ["--starts", "4"]
    return cmd


def _robots(out_dir: Path, summary: dict) -> dict:
    robots = {}
    for row in summary["rows"]:
        rec = json.loads((out_dir / f"{row['robot']}.json").read_text())
        robots[row["robot"]] = {"M": rec["M"], "method": rec["method"],
                                "x": [rec["design"][v] for v in rec["variables"]],
                                "variables": rec["variables"],
                                "range": [rec["bounds"][v][1] - rec["bounds"][v][0]
                                          for v in rec["variables"]]}
    return robots


def _against(ref: dict, run: dict) -> dict:
    """Per robot: relative M difference, largest scaled design difference, verdict."""
    out = {}
    for name, r in ref.items():
        o = run.get(name)
        if o is None:
            out[name] = {"reproduces": False, "why": "no result"}
            continue
        dm = abs(o["M"] - r["M"]) / abs(r["M"])
        dx = max(abs(a - b) / w for a, b, w in zip(o["x"], r["x"], r["range"]))
        out[name] = {"dM_rel": dm, "dx_scaled": dx, "same_method": o["method"] == r["method"],
                     "reproduces": dm <= M_RTOL and dx <= X_RTOL}
    return out


def run(args) -> int:
    """Run every variant and write ``machine.md`` / ``machine.json``."""
    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
        args.study, args.seed, args.quick = data["study"], data["seed"], data["quick"]
        command = data.get("command") or " ".join(
            ["optdesign"] + _command(args, Path("DIR"), data["runs"][0]["workers"])[3:])
        return _write(args, data["runs"], command, data.get("load_average_end"))
    chosen = [v for v in VARIANTS if v[0] == "reference" or not args.variants
              or v[0] in args.variants]
    unknown = set(args.variants or ()) - {v[0] for v in VARIANTS}
    if unknown:
        sys.stderr.write(f"unknown variants {sorted(unknown)}; known: "
                         f"{[v[0] for v in VARIANTS]}\n")
        return 2
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        ref_dir = None
        for name, what, env_over, workers in chosen:
            out_dir = Path(tmp) / name.replace(" ", "-")
            env = dict(os.environ, **{k: v.format(tmp=tmp) for k, v in env_over.items()})
            cmd = _command(args, out_dir, workers or args.workers)
            print(f"[{name}] {what}", flush=True)
            try:
                wall, _, summary = timed_study_run(cmd, out_dir, env, label=f"[{name}] the run")
            except RuntimeError as exc:
                sys.stderr.write(f"{exc}\n")
                return 1
            rec = {"variant": name, "what": what, "env": env_over,
                   "workers": workers or args.workers, "wall_time": wall,
                   "robots": _robots(out_dir, summary)}
            if ref_dir is None:
                ref_dir, ref = out_dir, rec
                command = " ".join(["optdesign"] + cmd[3:]).replace(str(out_dir), "DIR")
            else:
                diff, files, fields = compare_folders(ref_dir, out_dir)
                rec.update(fields_compared=fields, fields_differing=len(diff),
                           first_differences=diff[:5],
                           against=_against(ref["robots"], rec["robots"]))
            runs.append(rec)
    return _write(args, runs, command)


def _write(args, runs: list[dict], command: str, load=None) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ref = runs[0]
    robots = list(ref["robots"])
    data = {"study": args.study, "seed": args.seed, "robots": robots, "runs": runs,
            "command": command,
            "M_rtol": M_RTOL, "x_rtol": X_RTOL, "cpu_count": os.cpu_count(),
            "quick": bool(args.quick), "load_average_end": load or os.getloadavg()}
    (out / "machine.json").write_text(json.dumps(data, indent=1) + "\n")
    opts = [f"--study {args.study}"] if args.study != "filippeschi2021" else []
    opts += [f"--seed {args.seed}"] if args.seed is not None else []
    opts += [f"--robots {' '.join(args.robots)}"] if args.robots else []
    opts += ["--quick"] if args.quick else []
    lines = ["# Benchmark: does the answer depend on the machine?", "",
             f"Produced by `optdesign bench machine{' ' + ' '.join(opts) if opts else ''}`: "
             f"the study command (reference: `{command}`, each variant with its own DIR) once "
             "per variant of what differs between machines, "
             f"in subprocesses one after the other ({os.cpu_count()} CPUs, shared machine; "
             f"load average at the end {data['load_average_end'][0]:.2f}). A variant "
             f"reproduces the reference when M agrees within {M_RTOL:g} relative and every "
             f"design variable within {X_RTOL:g} of its range; fields differing counts every "
             "JSON field of the results that differs at all (wall-clock fields left out).", "",
             "| variant | what differs | wall [s] | "
             + " | ".join(f"{r}: M [1e-4] | {r}: ΔM/M | {r}: max Δx / range" for r in robots)
             + " | fields differing | reproduces |",
             "|---|---|---|" + "---|---|---|" * len(robots) + "---|---|"]
    for run in runs:
        cells = [run["variant"], run["what"], f"{run['wall_time']:.0f}"]
        against = run.get("against", {})
        for r in robots:
            m = run["robots"].get(r, {}).get("M", float("nan"))
            a = against.get(r)
            cells += [f"{m * 1e4:.6f}",
                      "—" if a is None else f"{a.get('dM_rel', float('nan')):.1e}",
                      "—" if a is None else f"{a.get('dx_scaled', float('nan')):.1e}"]
        if "against" in run:
            cells += [f"{run['fields_differing']} of {run['fields_compared']}",
                      "yes" if all(a["reproduces"] for a in against.values()) else "**no**"]
        else:
            cells += ["—", "—"]
        lines.append("| " + " | ".join(cells) + " |")
    differ = [run["variant"] for run in runs[1:]
              if not all(a["reproduces"] for a in run["against"].values())]
    bad = [v for v in differ if v not in OVERRIDES_PIN]
    lines += ["", ("Every variant in the pinned environment reproduces the reference."
                   if not bad else "Variants in the pinned environment that do not reproduce "
                   "the reference: " + ", ".join(bad) + "."),
              "Variants that override the pin (expected to differ) and differ: "
              + (", ".join(v for v in differ if v in OVERRIDES_PIN) or "none") + "."]
    for run in runs[1:]:
        if run["first_differences"]:
            lines += ["", f"First differing fields, {run['variant']}:", ""]
            lines += [f"- `{d}`" for d in run["first_differences"]]
    lines.append("")
    (out / "machine.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 1 if bad else 0
