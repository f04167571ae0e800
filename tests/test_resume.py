"""Resume: finished starts are checkpointed as they finish and an interrupted study resumes."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from optdesign.optimize.checkpoint import (
    CheckpointingExecutor,
    CheckpointStore,
    decode,
    encode,
    fingerprint,
)
from optdesign.optimize.executor import InProcessExecutor
from optdesign.optimize.lifted import LiftedResult
from optdesign.optimize.multistart import LocalRun
from optdesign.results_format.compare import WALL_CLOCK_KEYS
from optdesign.study.config import load_study

sys.path.insert(0, str(Path(__file__).parent))
from test_study import ROOT, tiny_study  # noqa: E402

#: Items computed by :class:`Square` in this process (the test's counter).
CALLS: list = []


class Square:
    """A worker object that counts its calls: ``(a * x**2, start)`` of item ``(start, x)``."""

    def __init__(self, a: float):
        self.a = a

    def __call__(self, item):
        """The run of item ``(start, x)``."""
        i, x = item
        CALLS.append(i)
        return LocalRun(i, x, self.a * x**2, float(self.a * x @ x), 3, "ok", 0.0)


def _same(a, b) -> bool:
    """Equal encodings: same types, same values bit for bit (NaN included)."""
    return json.dumps(encode(a), sort_keys=True) == json.dumps(encode(b), sort_keys=True)


def test_codec_round_trip_is_lossless():
    """Rule: a stored result reads back bit for bit.

    Arrays (dtype, shape, NaN, −0.0), floats, numpy scalars, tuples, non-string keys and
    the package's dataclasses.
    """
    rng = np.random.default_rng(1)
    x = rng.standard_normal(7) * 1e-300
    x[2], x[3], x[4] = np.nan, -0.0, np.inf
    obj = {"start_x": x, "result": LiftedResult(
        x=x, q=rng.standard_normal((21, 6)), w=np.zeros((21, 6), np.float32), objective=0.1 + 0.2,
        status="Solve_Succeeded", success=True, iterations=np.int64(12), wall_time=1 / 3,
        mu=np.arange(21.0), kappa=np.full(21, np.nan), constraint_violation=float("-inf"),
        history=(("Solve_Succeeded", 5e-324),)),
        "M": np.float64(2.0) / 3, "flags": np.array([True, False]), 3: [None, -0.0, (1, "a")]}
    from optdesign.optimize.exact_judge import Judgement
    from optdesign.problem import Evaluation

    ev = Evaluation(x=x, M=1e8 / 3, mu=rng.random(21), q=np.full((21, 7), np.nan),
                    kappa=rng.random(21), pose_err=rng.random((21, 2)),
                    feasible=np.zeros(21, bool), n_solutions=np.arange(21), clearance=None)
    obj["judgement"] = Judgement(ev, rng.random(21), np.ones(21, int), ("", "no IK") * 10 + ("",))
    back = decode(json.loads(json.dumps(encode(obj))))
    assert _same(back, obj) and type(back["judgement"].evaluation) is Evaluation
    assert back["result"].x.tobytes() == x.tobytes() and back["result"].w.dtype == np.float32
    assert type(back["M"]) is np.float64 and back["M"] == obj["M"]
    assert back[3][2] == (1, "a") and isinstance(back["result"].history[0], tuple)
    assert back["result"].x.flags.writeable


def test_the_key_sees_every_bit_of_the_input_and_the_study_settings():
    """Rule: keys differ for inputs one ulp apart and for changed study settings.

    They do not depend on the study's location, name or output folder.
    """
    a = np.array([0.1, 0.2])
    b = a.copy()
    b[1] = np.nextafter(b[1], 1.0)
    assert fingerprint((0, a)) != fingerprint((0, b)) != fingerprint((1, b))
    s = load_study("filippeschi2021_paper")
    moved = replace(s, path=Path("/elsewhere.toml"), output=Path("/tmp/x"), name="other")
    assert fingerprint((s, "ur5")) == fingerprint((moved, "ur5"))
    for changed in (replace(s, multistart=replace(s.multistart, fd_step=2e-5)),
                    replace(s, w_u=s.w_u * (1 + 1e-15)), replace(s, penalty_mode="flat")):
        assert fingerprint((changed, "ur5")) != fingerprint((s, "ur5"))


def _map(store, a, xs):
    ex = CheckpointingExecutor(InProcessExecutor(), store)
    seen = []
    out = ex.map(Square, (a,), list(enumerate(xs)), progress=seen.append)
    assert len(seen) == len(xs)
    return out, ex


def test_stored_items_are_not_computed_again_and_come_back_identical(tmp_path):
    """Rule: every finished item is stored when it finishes and not computed again.

    A second map takes it from the store (no call) and returns exactly what the computation
    returned, in item order.
    """
    xs = list(np.random.default_rng(0).standard_normal((5, 3)))
    store = CheckpointStore(tmp_path / "ck")
    CALLS.clear()
    first, ex = _map(store, 1.5, xs)
    assert CALLS == [0, 1, 2, 3, 4] and ex.computed["Square"] == 5
    assert len(list((tmp_path / "ck" / "Square").glob("*.json"))) == 5
    assert not list((tmp_path / "ck").rglob("*.tmp"))  # written to a temporary, renamed
    CALLS.clear()
    again, ex = _map(store, 1.5, xs + [xs[4] + 1.0])  # one new item
    assert CALLS == [5] and ex.reused["Square"] == 5
    assert _same(again[:5], first)
    assert [r.start for r in again] == [0, 1, 2, 3, 4, 5]


def test_an_item_asked_twice_in_one_run_is_a_repeat_not_a_resume(tmp_path):
    """Rule: only checkpoints written before this run count as resumed.

    One executor computes an item, then is asked for it again: the second answer comes from
    the store, identical and without a call, and is counted under ``repeated``, so that a
    fresh run does not report "resumed" (the resume log line). A new executor on the same
    store counts the same item as reused.
    """
    from optdesign.study.run import resume_line

    xs = list(np.random.default_rng(1).standard_normal((2, 3)))
    store = CheckpointStore(tmp_path / "ck")
    ex = CheckpointingExecutor(InProcessExecutor(), store)
    CALLS.clear()
    first = ex.map(Square, (2.0,), list(enumerate(xs)))
    again = ex.map(Square, (2.0,), [(1, xs[1])])
    assert CALLS == [0, 1] and _same(again[0], first[1])
    assert ex.reused["Square"] == 0 and ex.repeated["Square"] == 1
    assert resume_line(ex).startswith("resumed: 0 of 3 solves")
    _, later = _map(store, 2.0, xs)
    assert later.reused["Square"] == 2 and later.repeated["Square"] == 0


def test_a_corrupt_or_misplaced_checkpoint_is_recomputed_not_a_crash(tmp_path):
    """Rule: a truncated, non-JSON or renamed checkpoint is ignored, not a crash.

    The item is computed again (and the file replaced); the result equals the
    uninterrupted one.
    """
    xs = list(np.random.default_rng(1).standard_normal((3, 2)))
    store = CheckpointStore(tmp_path / "ck")
    CALLS.clear()
    first, _ = _map(store, 2.0, xs)
    files = sorted((tmp_path / "ck" / "Square").glob("*.json"), key=os.path.getmtime)
    text = files[0].read_text()
    files[0].write_text(text[: len(text) // 2])  # truncated
    files[1].write_text("\x00garbage")
    files[2].rename(files[2].with_name("0" * 64 + ".json"))  # content under another key
    CALLS.clear()
    again, ex = _map(store, 2.0, xs)
    assert sorted(CALLS) == [0, 1, 2] and ex.reused["Square"] == 0
    assert _same(again, first)
    CALLS.clear()
    _map(store, 2.0, xs)
    assert CALLS == []  # replaced by good checkpoints


def test_a_checkpoint_of_another_setting_is_not_used(tmp_path):
    """Rule: a checkpoint made with other worker settings (here ``a``) is never used."""
    xs = [np.array([1.0, 2.0])]
    store = CheckpointStore(tmp_path / "ck")
    CALLS.clear()
    _map(store, 1.0, xs)
    other, ex = _map(store, 3.0, xs)
    assert CALLS == [0, 0] and ex.reused["Square"] == 0 and other[0].f == 15.0


# -- the study, interrupted ----------------------------------------------------------------
STARTS = "6"


def _cmd(study, out, *extra):
    return [sys.executable, "-m", "optdesign", "run", str(study), "--out", str(out),
            "--starts", STARTS, "--workers", "1", "--no-figures", "--no-collisions",
            "--no-progress", *extra]


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def _strip(v):
    if isinstance(v, dict):
        return {k: _strip(x) for k, x in v.items() if k not in WALL_CLOCK_KEYS}
    if isinstance(v, list):
        return [_strip(x) for x in v]
    return v


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory):
    """A study SIGKILLed once 3 starts are stored, then run again with the same command."""
    tmp = tmp_path_factory.mktemp("resume")
    study = tiny_study(tmp, methods='["nested"]')
    out = tmp / "out"
    stage = tmp / "out.partial" / ".checkpoints" / "ur5p1" / "LocalSolver"
    proc = subprocess.Popen(_cmd(study, out), cwd=ROOT, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 600
    while len(list(stage.glob("*.json"))) < 3 and proc.poll() is None:
        assert time.monotonic() < deadline, "no checkpoints appeared"
        time.sleep(0.02)
    assert proc.poll() is None, f"the run ended before it could be killed: {proc.stderr.read()}"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    stored = sorted(stage.glob("*.json"))
    assert not out.exists() and 3 <= len(stored) < int(STARTS)
    resumed = subprocess.run(_cmd(study, out), cwd=ROOT, env=_env(), capture_output=True,
                             text=True)
    assert resumed.returncode == 0, resumed.stderr
    ref = subprocess.run(_cmd(study, tmp / "ref", "--no-checkpoints"), cwd=ROOT, env=_env(),
                         capture_output=True, text=True)
    assert ref.returncode == 0, ref.stderr
    return {"out": out, "ref": tmp / "ref", "stored": stored,
            "log": resumed.stdout, "tmp": tmp}


def test_a_killed_study_resumes_with_the_same_record(killed_and_resumed):
    """Rule (resume): a study SIGKILLed mid-way and run again gives the same results.

    The robot record and the summary of an uninterrupted run (wall times aside).
    """
    r = killed_and_resumed
    a = json.loads((r["out"] / "ur5p1.json").read_text())
    b = json.loads((r["ref"] / "ur5p1.json").read_text())
    assert _strip(a) == _strip(b)
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (r["out"], r["ref"]))
    assert _strip(sa) == _strip(sb)


def test_the_resumed_study_did_not_recompute_the_stored_starts(killed_and_resumed):
    """Rule (resume): every start stored before the kill is not computed again.

    The run's count of reused solves equals the checkpoints found after the kill; only the
    others are computed.
    """
    r = killed_and_resumed
    n = len(r["stored"])
    m = re.search(r"\[ur5p1\] resumed: (\d+) of (\d+) solves from checkpoints "
                  r"\(LocalSolver (\d+)/(\d+)\)", r["log"])
    assert m, r["log"]
    assert [int(g) for g in m.groups()] == [n, int(STARTS), n, int(STARTS)]


def test_checkpoints_leave_no_trace_in_the_results(killed_and_resumed):
    """Rule: once the results folder is complete its checkpoints are gone.

    The results folder holds no dot-folder (record discovery, check, compare see only
    results) and the same files as a run without checkpoints.
    """
    r = killed_and_resumed
    assert not (r["tmp"] / "out.partial").exists()
    assert not [p for p in r["out"].iterdir() if p.name.startswith(".")]
    assert sorted(p.name for p in r["out"].iterdir()) == sorted(
        p.name for p in r["ref"].iterdir())


def test_a_finished_robot_record_is_taken_from_its_checkpoint(tmp_path, monkeypatch):
    """Rule (resume): a study interrupted (Ctrl-C) after a robot's record resumes after it.

    The robot's start checkpoints give way to its record checkpoint; the rerun does not run
    the robot again and writes its record byte for byte; ``fresh`` discards the checkpoints.
    """
    from optdesign.study import pipeline

    study = load_study(tiny_study(tmp_path, robots='["ur5p1", "ur5"]'))
    out, partial = tmp_path / "out", tmp_path / "out.partial"
    kw = {"executor": InProcessExecutor(), "figures": False, "collisions": False,
          "progress": False}
    real, calls = pipeline.run_robot, []
    monkeypatch.setattr(pipeline, "run_robot",
                        lambda s, name, **k: calls.append(name) or real(s, name, **k))

    def interrupt_after_first(msg):
        if msg.startswith("[ur5p1] M ="):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        pipeline.run_study(study, out, log=interrupt_after_first, **kw)
    assert [p.name for p in (partial / ".checkpoints" / "ur5p1").iterdir()] == ["record"]
    with pytest.raises(KeyboardInterrupt):  # fresh: the stored record is not used
        pipeline.run_study(study, out, fresh=True, log=interrupt_after_first, **kw)
    assert calls == ["ur5p1", "ur5p1"]
    first = (partial / "ur5p1.json").read_bytes()
    logs: list = []
    pipeline.run_study(study, out, log=logs.append, **kw)
    assert calls == ["ur5p1", "ur5p1", "ur5"] and "[ur5p1] record taken from checkpoints" in logs
    assert (out / "ur5p1.json").read_bytes() == first
    assert not partial.exists()
