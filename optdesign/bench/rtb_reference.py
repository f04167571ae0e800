"""Reference side of ``optdesign bench ik``: roboticstoolbox-python's C++ ``ik_LM``.

roboticstoolbox-python (rtb) is a benchmark-only dependency: it is never imported by the
package. Its solver runs in a *worker* process started with whichever interpreter has rtb
(``--rtb-python PATH``, by default the current one), so the reference can live in a separate
virtual environment when its pins clash with ours. The module has two halves:

* host side (imported by :mod:`optdesign.bench.ik`): :func:`locate_python`,
  :func:`chain_description` (the DH rows and tool of a :class:`~optdesign.robots.Robot`) and
  :class:`RtbWorker`, which starts the worker and sends it requests;
* worker side (``python rtb_reference.py --serve DIR``): imports only the standard library,
  NumPy and rtb, builds an rtb ``DHRobot`` from the *same DH table* (``RevoluteDH`` rows for
  the standard convention, ``RevoluteMDH`` for Craig's modified one) with our probe transform
  as its ``tool``, so that both engines solve the pose of the same frame, the probe frame at C.

Protocol: one JSON object per line on the worker's stdin/stdout; arrays travel as ``.npz``
files in ``DIR``. Timings are taken inside the worker around the solve loop only.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import traceback
from pathlib import Path

import numpy as np

#: rtb solves with ``E = ½ eᵀ e < tol`` (``e`` = position and angle-axis error, unit mask);
#: 5e-19 means ‖e‖ < 1e-9, which implies position < 1e-9 m and angle < 1e-9 rad.
TOL_E_FOR_1E9 = 5e-19

#: Request modes of :meth:`RtbWorker.solve`.
MODES = ("restarts", "seeds")

INSTALL_HINT = (
    "install it into this environment with `pip install roboticstoolbox-python` "
    "(or `pip install -e '.[bench]'`), or pass --rtb-python PATH naming an interpreter "
    "that has it (e.g. a separate venv: `python3 -m venv rtbvenv && "
    "rtbvenv/bin/pip install roboticstoolbox-python`)"
)


# =====================================================================================
# Host side
# =====================================================================================
def _error(msg: str) -> Exception:
    from optdesign.errors import OptdesignError

    return OptdesignError(msg)


def locate_python(path: str | None) -> str:
    """Interpreter that runs the rtb worker.

    Args:
        path: ``--rtb-python`` as given, or None for the current interpreter.

    Raises:
        OptdesignError: No such interpreter, or (for the default) rtb is not importable here;
            the message says how to install it.
    """
    if path is None:
        import importlib.util

        if importlib.util.find_spec("roboticstoolbox") is None:
            raise _error(
                f"roboticstoolbox-python (the reference of `bench ik`) is not importable from "
                f"{sys.executable}; {INSTALL_HINT}"
            )
        return sys.executable
    p = Path(path).expanduser()
    if not (p.is_file() and os.access(p, os.X_OK)):
        raise _error(f"--rtb-python {path}: not an executable file")
    return str(p)


def chain_description(robot) -> dict:
    """DH rows, limits and tool of ``robot`` as plain numbers for the worker.

    ``tool`` is the probe frame at C in the terminal DH frame Σ_n (``flange⁻¹ · tip`` of
    :class:`~optdesign.robots.geometry.ChainGeometry`): rtb's last DH row already ends at Σ_n.
    """
    spec, g = robot.spec, robot.geometry
    rows = []
    for j in spec.joints:
        rows.append({
            "type": j.type,
            "a": spec.resolve(j.a, robot.design),
            "alpha": j.alpha,
            "d": spec.resolve(j.d, robot.design),
            "theta": j.theta,
            "lower": j.lower,
            "upper": j.upper,
        })
    tool = np.linalg.solve(g.flange, g.tip)
    return {"name": spec.name, "convention": spec.convention, "rows": rows,
            "tool": tool.tolist()}


class RtbWorker:
    """A running rtb worker (use as a context manager).

    Args:
        python: Interpreter with roboticstoolbox-python (see :func:`locate_python`).
        workdir: Folder for the exchanged ``.npz`` files.
        chain: :func:`chain_description` of the robot.
    """

    def __init__(self, python: str, workdir: Path, chain: dict):
        self.python = python
        self.dir = Path(workdir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self._count = 0
        self._proc = subprocess.Popen(
            [python, "-u", str(Path(__file__).resolve()), "--serve", str(self.dir)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        self.info = self._request({"cmd": "hello", "chain": chain})

    def __enter__(self) -> RtbWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the worker (it exits when its stdin closes)."""
        if self._proc.poll() is None:
            try:
                self._proc.stdin.close()
                self._proc.wait(timeout=30)
            except (OSError, subprocess.TimeoutExpired):
                self._proc.kill()

    def _file(self, stem: str) -> Path:
        self._count += 1
        return self.dir / f"{stem}_{self._count}.npz"

    def _request(self, req: dict) -> dict:
        if self._proc.poll() is not None:
            raise _error(f"rtb worker ({self.python}) exited: {self._proc.stderr.read()[-2000:]}")
        self._proc.stdin.write(json.dumps(req) + "\n")
        self._proc.stdin.flush()
        line = self._proc.stdout.readline()
        if not line:
            err = self._proc.stderr.read()[-2000:].strip() or "no message"
            hint = f"; {INSTALL_HINT}" if "No module named" in err else ""
            raise _error(f"rtb worker ({self.python}) died: {err}{hint}")
        reply = json.loads(line)
        if not reply.get("ok"):
            hint = f"; {INSTALL_HINT}" if "No module named" in reply.get("error", "") else ""
            raise _error(f"rtb worker ({self.python}): {reply.get('error')}{hint}")
        return reply

    def fk(self, q: np.ndarray) -> np.ndarray:
        """(M, 4, 4) rtb FK of the probe frame at C for configurations ``q`` (M, n)."""
        f = self._file("fk_in")
        np.savez(f, q=np.atleast_2d(np.asarray(q, dtype=float)))
        reply = self._request({"cmd": "fk", "file": str(f)})
        with np.load(reply["file"]) as z:
            return z["T"]

    def put_targets(self, targets: np.ndarray, seeds: np.ndarray) -> str:
        """Send (N, 4, 4) targets and (S, n) seeds once; returns their handle."""
        f = self._file("targets")
        np.savez(f, targets=np.ascontiguousarray(targets, dtype=float),
                 seeds=np.ascontiguousarray(seeds, dtype=float))
        return str(f)

    def solve(self, handle: str, *, mode: str, ilimit: int, tol: float,
              workers: int = 1) -> dict:
        """One timed ``ik_LM`` pass over every target.

        Args:
            handle: From :meth:`put_targets`.
            mode: ``restarts``: one call per target, ``q0`` = seed 1, ``slimit`` = S (rtb's
                own uniform random restarts after the first search); ``seeds``: our S seeds
                in order, one ``slimit=1`` call each, until the first success.
            ilimit: Iterations per search.
            tol: rtb's tolerance on ``E = ½ eᵀ e``.
            workers: Processes sharing the targets (contiguous chunks, a forked pool).

        Returns:
            ``seconds`` (wall time of the pass) and arrays ``q`` (N, n), ``success`` (N,),
            ``searches`` (N,) searches used, ``iterations`` (N,), ``residual`` (N,) rtb's E.
        """
        if mode not in MODES:
            raise _error(f"mode must be one of {MODES}, got {mode!r}")
        out = self._file("solve_out")
        reply = self._request({"cmd": "solve", "file": handle, "out": str(out), "mode": mode,
                               "ilimit": int(ilimit), "tol": float(tol),
                               "workers": int(workers)})
        with np.load(out) as z:
            res = {k: z[k] for k in z.files}
        res["seconds"] = reply["seconds"]
        return res


# =====================================================================================
# Worker side: standard library, NumPy and roboticstoolbox only (no optdesign import)
# =====================================================================================
_ETS = None  # the rtb ETS of the chain, global so that forked pool processes inherit it


def _build_robot(chain: dict):
    import roboticstoolbox as rtb
    from spatialmath import SE3

    links = []
    for r in chain["rows"]:
        kw = {"a": r["a"], "alpha": r["alpha"], "qlim": [r["lower"], r["upper"]]}
        if r["type"] == "prismatic":  # joint value along z on top of the row's d
            kw.update(theta=r["theta"], offset=r["d"])
            cls = rtb.PrismaticDH if chain["convention"] == "standard" else rtb.PrismaticMDH
        else:
            kw.update(d=r["d"], offset=r["theta"])
            cls = rtb.RevoluteDH if chain["convention"] == "standard" else rtb.RevoluteMDH
        links.append(cls(**kw))
    tool = SE3(np.array(chain["tool"]), check=False)
    return rtb.DHRobot(links, tool=tool, name=chain["name"])


def _solve_chunk(args) -> tuple:
    """Solve a chunk of targets in this process; returns the per-target arrays."""
    targets, seeds, mode, ilimit, tol = args
    ets = _ETS
    N, n = targets.shape[0], seeds.shape[1]
    q = np.empty((N, n))
    ok = np.zeros(N, dtype=bool)
    searches = np.zeros(N, dtype=np.int64)
    iters = np.zeros(N, dtype=np.int64)
    resid = np.empty(N)
    S = seeds.shape[0]
    if mode == "restarts":
        q0 = seeds[0]
        for i in range(N):
            sol = ets.ik_LM(targets[i], q0=q0, ilimit=ilimit, slimit=S, tol=tol)
            q[i], ok[i], iters[i], resid[i] = sol.q, sol.success, sol.iterations, sol.residual
            searches[i] = min(sol.searches + 1, S) if sol.success else S
    else:
        for i in range(N):
            total = 0
            for s in range(S):
                sol = ets.ik_LM(targets[i], q0=seeds[s], ilimit=ilimit, slimit=1, tol=tol)
                total += sol.iterations
                if sol.success:
                    break
            q[i], ok[i], iters[i], resid[i] = sol.q, sol.success, total, sol.residual
            searches[i] = s + 1
    return q, ok, searches, iters, resid


class _Server:
    def __init__(self, folder: Path, out):
        self.dir, self.out = folder, out
        self.pools: dict[int, object] = {}
        self.cache: dict[str, tuple] = {}

    def reply(self, obj: dict) -> None:
        self.out.write(json.dumps(obj) + "\n")
        self.out.flush()

    def hello(self, req: dict) -> dict:
        global _ETS
        import platform

        import roboticstoolbox as rtb
        from roboticstoolbox.ets import fknm

        robot = _build_robot(req["chain"])
        _ETS = robot.ets()
        if not getattr(fknm, "_C_AVAILABLE", True):
            raise RuntimeError("roboticstoolbox's compiled extension is not available")
        return {"rtb": rtb.__version__, "numpy": np.__version__,
                "python": platform.python_version(), "executable": sys.executable,
                "ets": str(_ETS)}

    def fk(self, req: dict) -> dict:
        with np.load(req["file"]) as z:
            q = z["q"]
        T = np.array([_ETS.fkine(qi).A for qi in q])
        f = Path(req["file"]).with_name(Path(req["file"]).stem + "_T.npz")
        np.savez(f, T=T)
        return {"file": str(f)}

    def _pool(self, workers: int):
        if workers not in self.pools:
            import multiprocessing as mp

            pool = mp.get_context("fork").Pool(workers)
            pool.map(abs, range(4 * workers))  # processes up before any timing
            self.pools[workers] = pool
        return self.pools[workers]

    def solve(self, req: dict) -> dict:
        if req["file"] not in self.cache:
            with np.load(req["file"]) as z:
                self.cache[req["file"]] = (z["targets"], z["seeds"])
        targets, seeds = self.cache[req["file"]]
        mode, ilimit, tol, workers = req["mode"], req["ilimit"], req["tol"], req["workers"]
        if workers <= 1:
            t0 = time.perf_counter()
            parts = [_solve_chunk((targets, seeds, mode, ilimit, tol))]
            seconds = time.perf_counter() - t0
        else:
            pool = self._pool(workers)
            chunks = [(c, seeds, mode, ilimit, tol) for c in np.array_split(targets, workers)]
            t0 = time.perf_counter()
            parts = pool.map(_solve_chunk, chunks, chunksize=1)
            seconds = time.perf_counter() - t0
        q, ok, searches, iters, resid = (np.concatenate(a) for a in zip(*parts))
        np.savez(req["out"], q=q, success=ok, searches=searches, iterations=iters,
                 residual=resid)
        return {"seconds": seconds}

    def serve(self, lines) -> None:
        for line in lines:
            req = json.loads(line)
            try:
                self.reply({"ok": True, **getattr(self, req["cmd"])(req)})
            except Exception:  # reported to the host, which raises its own error
                self.reply({"ok": False, "error": traceback.format_exc(limit=3)})
        for pool in self.pools.values():
            pool.close()


def _serve(folder: str) -> None:
    # stdout carries the protocol only: anything rtb prints goes to stderr
    out = os.fdopen(os.dup(sys.stdout.fileno()), "w")
    sys.stdout = sys.stderr
    _Server(Path(folder), out).serve(sys.stdin)


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "--serve":
        sys.exit("usage: python rtb_reference.py --serve DIR")
    _serve(sys.argv[2])
