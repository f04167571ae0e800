"""Property-based tests of the command line: no input gives a traceback.

Every command is driven in-process (``optdesign.cli.main``) with mutated files of every
kind — study, robot, URDF, patient, sweep, both kinds of scenario, a results folder's
records — and with mutated arguments. A mutation replaces a value (wrong types; huge,
negative, NaN or infinite numbers), deletes a key, adds an unknown one, or damages the
bytes (truncated, garbage inserted, not UTF-8). The rule: exit status 0 or 2, and on 2 one
line on stderr, ``optdesign <command>: error: …``.

Only validation paths run, so that no mutation can start an optimisation: ``sweep
--dry-run`` (the study and sweep files), ``robots`` and ``kappa --samples 3`` (robot and
URDF files), ``patient``, ``simulate --dry-run``, and on the records ``check``, ``report``,
``compare``, ``sensitivity`` and ``figures``. Each test prints how many inputs it tried and
the exits it saw, and asserts it saw both exits (so that its inputs reach the valid and
the invalid side).
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import shutil
import socket
import sys
import tomllib
from collections import Counter
from pathlib import Path

import pytest
import tomli_w
from conftest import FIXTURE_RESULTS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from optdesign.cli import main
from optdesign.config import REPO_ROOT

sys.path.insert(0, str(Path(__file__).parent))
from test_config_fuzz import VALUES, _leaves, _mutated  # noqa: E402

#: Values that stress the ranges: huge, tiny, negative, not finite.
EXTREMES = st.sampled_from([0, -1, -10**9, 10**18, 2**63 - 1, 1e308, -1e308, 1e-308,
                            math.nan, math.inf, -math.inf, 0.5, ""])
#: What a mutated TOML value may be.
TOML_VALUES = st.one_of(VALUES, EXTREMES)

#: Settings of every test here: repeatable, no deadline (the first call compiles kernels).
FUZZ = dict(deadline=None, derandomize=True, database=None,
            suppress_health_check=[HealthCheck.function_scoped_fixture,
                                   HealthCheck.too_slow])


def _toml(path: Path) -> dict:
    return tomllib.loads(path.read_text())


def call(argv: list[str]) -> tuple[int, str]:
    """``(exit status, stderr)`` of ``optdesign ARGV`` run in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 2
    return code, err.getvalue()


#: Commands whose exit status 1 is a verdict on valid input (a mismatch, a difference).
VERDICTS = ("check", "compare")


def judge(seen: Counter, argv: list[str]) -> int:
    """Run ``argv``; assert exit 0 or 2 and, on 2, one line of error; count the exit.

    A verdict (exit 1 of :data:`VERDICTS`) counts as 0: the input was read.
    """
    code, err = call(argv)
    if code == 1 and argv[0] in VERDICTS:
        code = 0
    seen[code] += 1
    assert "Traceback" not in err, err
    assert code in (0, 2), f"{argv}: exit {code}: {err}"
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("optdesign") and ": error: " in lines[0], \
            err
    return code


def report(name: str, seen: Counter, tried: int) -> None:
    """Print the counts and require both exits (the inputs reach both sides)."""
    print(f"{name}: {tried} inputs, exits {dict(sorted(seen.items()))}")
    assert sum(seen.values()) == tried and seen[0] >= 1 and seen[2] >= 1, seen


# ------------------------------------------------------------------------- mutations
def _damaged(text: bytes, how: str, at: float, junk: bytes) -> bytes:
    """``text`` truncated, with ``junk`` inserted, or replaced by it (``at`` in [0, 1])."""
    k = int(at * len(text))
    if how == "truncate":
        return text[:k]
    if how == "insert":
        return text[:k] + junk + text[k:]
    return junk


BYTES = st.tuples(st.sampled_from(["truncate", "insert", "replace"]),
                  st.floats(0, 1), st.binary(min_size=1, max_size=12))


def toml_mutation(data: dict):
    """A strategy of mutated TOML texts of ``data`` (bytes)."""
    leaf = st.tuples(st.sampled_from(sorted(_leaves(data), key=str)),
                     st.sampled_from(["replace", "delete", "unknown", "keep"]), TOML_VALUES)

    def build(choice):
        kind, args = choice
        if kind == "leaf":
            path, action, value = args
            if action == "keep":
                return tomli_w.dumps(data).encode()
            return tomli_w.dumps(_mutated(data, path, action, value)).encode()
        return _damaged(tomli_w.dumps(data).encode(), *args)

    return st.one_of(st.tuples(st.just("leaf"), leaf),
                     st.tuples(st.just("bytes"), BYTES)).map(build)


def _shallow_leaves(d, depth: int, prefix=()):
    """Leaves of a JSON value down to ``depth``, the first two entries of each list."""
    if depth == 0:
        return
    items = d.items() if isinstance(d, dict) else enumerate(d[:2]) if isinstance(d, list) else ()
    for k, v in items:
        yield (*prefix, k)
        yield from _shallow_leaves(v, depth - 1, (*prefix, k))


def _json_mutated(data, path: tuple, action: str, value):
    out = copy.deepcopy(data)
    node = out
    for k in path[:-1]:
        node = node[k]
    last = path[-1]
    if action == "delete":
        node.pop(last) if isinstance(node, dict) else node.pop(last)
    elif action == "unknown" and isinstance(node, dict):
        node[f"{last}_x"] = value
    else:
        node[last] = value
    return out


JSON_VALUES = st.one_of(VALUES, EXTREMES, st.none(),
                        st.lists(st.one_of(st.none(), st.floats()), max_size=3))


# ------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    """A one-robot results folder (the UR5 of the default study's stored results)."""
    src = FIXTURE_RESULTS / "filippeschi2021"
    d = tmp_path_factory.mktemp("results") / "one"
    d.mkdir()
    (d / "study.toml").write_text((src / "study.toml").read_text().replace(
        'robots = ["ur5", "ur5p1", "panda"]', 'robots = ["ur5"]'))
    summary = json.loads((src / "summary.json").read_text())
    summary["rows"] = [r for r in summary["rows"] if r["robot"] == "ur5"]
    (d / "summary.json").write_text(json.dumps(summary))
    for f in ("ur5.json", "timings.json", "provenance.json"):
        shutil.copy(src / f, d / f)
    return d


@pytest.fixture(scope="module")
def busy_port():
    """A port this machine listens on, on every IPv4 and IPv6 interface."""
    with contextlib.ExitStack() as stack:
        v4 = stack.enter_context(socket.socket())
        v4.bind(("0.0.0.0", 0))
        v4.listen()
        port = v4.getsockname()[1]
        if socket.has_ipv6:
            v6 = stack.enter_context(socket.socket(socket.AF_INET6))
            v6.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            with contextlib.suppress(OSError):  # no IPv6 here: nothing to serve on either
                v6.bind(("::", port))
                v6.listen()
        yield port


class _NoServer:
    """Stands in for the viser server: ``view`` must have refused before building one."""

    def __init__(self, *args, **kwargs):
        raise AssertionError("view would serve")


# ------------------------------------------------------------------------- file kinds
STUDY = _toml(REPO_ROOT / "studies" / "filippeschi2021.toml")
SWEEP = _toml(REPO_ROOT / "studies" / "sweeps" / "smoke.toml")
ROBOT = _toml(REPO_ROOT / "robots" / "ur5.toml")
PATIENT = _toml(REPO_ROOT / "patient" / "average.toml")
LINE = _toml(REPO_ROOT / "studies" / "sim" / "line_redundant.toml")
COOPERATIVE = _toml(REPO_ROOT / "studies" / "sim" / "cooperative_translational.toml")


@pytest.mark.parametrize("kind, data, examples", [
    ("study", STUDY, 40), ("sweep", SWEEP, 30), ("robot", ROBOT, 40),
    ("patient", PATIENT, 40), ("scenario", LINE, 40), ("cooperative", COOPERATIVE, 40)])
def test_every_mutated_file_kind_gives_exit_0_or_one_line_and_2(tmp_path, kind, data,
                                                                 examples):
    """Every mutated file kind gives exit 0 or one line and 2.

    Rule: a study, sweep, robot, patient or scenario file with any value replaced, key
    deleted, unknown key added, or its bytes damaged is either valid or refused with the
    package's one-line error and exit status 2; never a traceback.
    """
    seen, tried = Counter(), [0]
    target = tmp_path / f"{kind}.toml"

    def argv() -> list[str]:
        if kind == "study":
            (tmp_path / "sweep.toml").write_text(tomli_w.dumps(dict(SWEEP, base=str(target))))
            return ["sweep", str(tmp_path / "sweep.toml"), "--dry-run"]
        if kind == "sweep":
            return ["sweep", str(target), "--dry-run"]
        if kind == "robot":
            return ["kappa", str(target), "--samples", "3"] if tried[0] % 3 == 0 else \
                ["robots", str(target)]
        if kind == "patient":
            return ["patient", str(target)]
        return ["simulate", str(target), "--dry-run"]

    @settings(max_examples=examples, **FUZZ)
    @given(text=toml_mutation(data))
    def run(text):
        tried[0] += 1
        target.write_bytes(text)
        judge(seen, argv())

    run()
    report(kind, seen, tried[0])


URDF = Path(__import__("optdesign.reference_models", fromlist=["urdf_path"]).urdf_path(
    "ur_description/urdf/ur10_robot.urdf"))


def test_a_mutated_urdf_gives_exit_0_or_one_line_and_2(tmp_path):
    """A mutated URDF gives exit 0 or one line and 2.

    Rule: a robot file naming a URDF whose bytes are damaged (truncated, garbage, not
    XML) or whose numbers are replaced (huge, NaN, text) is read or refused with one line
    and exit status 2.
    """
    import re

    text = URDF.read_text()
    numbers = [m.span() for m in re.finditer(r"-?\d+\.\d+(e-?\d+)?", text)]
    robot = (REPO_ROOT / "robots" / "ur10.toml").read_text().replace(
        'file = "example-robot-data:ur_description/urdf/ur10_robot.urdf"',
        f'file = "{tmp_path / "robot.urdf"}"')
    (tmp_path / "ur10.toml").write_text(robot)
    seen, tried = Counter(), [0]

    @settings(max_examples=40, **FUZZ)
    @given(how=st.one_of(
        st.tuples(st.just("number"), st.integers(0, len(numbers) - 1),
                  st.sampled_from(["nan", "inf", "1e308", "-1e308", "x", "", "1 2"])),
        st.tuples(st.just("bytes"), BYTES),
        st.just(("keep",))))
    def run(how):
        tried[0] += 1
        if how[0] == "number":
            a, b = numbers[how[1]]
            data = (text[:a] + how[2] + text[b:]).encode()
        elif how[0] == "bytes":
            data = _damaged(text.encode(), *how[1])
        else:
            data = text.encode()
        (tmp_path / "robot.urdf").write_bytes(data)
        judge(seen, ["robots", str(tmp_path / "ur10.toml")])

    run()
    report("urdf", seen, tried[0])


RECORD_FILES = ("ur5.json", "summary.json", "timings.json", "provenance.json")


def test_mutated_records_give_exit_0_or_one_line_and_2(tmp_path, results):
    """Mutated records give exit 0 or one line and 2.

    Rule: ``check``, ``report``, ``compare`` and ``sensitivity`` on a results folder one
    of whose JSON files has a value replaced or deleted, an unknown key, or damaged bytes:
    exit 0 (or 1 for a verdict of ``check`` / ``compare``, counted as 0 here) or the
    one-line error and 2.
    """
    folder = tmp_path / "r"
    data = {f: json.loads((results / f).read_text()) for f in RECORD_FILES}
    leaves = {f: sorted(_shallow_leaves(d, 3), key=str) for f, d in data.items()}
    seen, tried = Counter(), [0]

    @settings(max_examples=60, **FUZZ)
    @given(f=st.sampled_from(RECORD_FILES), command=st.sampled_from(
               ["check", "report", "compare", "sensitivity"]),
           how=st.one_of(st.tuples(st.just("leaf"), st.integers(0, 10**6),
                                   st.sampled_from(["replace", "delete", "unknown", "keep"]),
                                   JSON_VALUES),
                         st.tuples(st.just("bytes"), BYTES)))
    def run(f, command, how):
        tried[0] += 1
        shutil.rmtree(folder, ignore_errors=True)
        shutil.copytree(results, folder)
        text = json.dumps(data[f]).encode()
        if how[0] == "leaf":
            _, i, action, value = how
            if action != "keep":
                path = leaves[f][i % len(leaves[f])]
                text = json.dumps(_json_mutated(data[f], path, action, value)).encode()
        else:
            text = _damaged(text, *how[1])
        (folder / f).write_bytes(text)
        argv = [command, str(folder)] + ([str(results)] if command == "compare" else []) + (
            ["--kappa", "40", "80"] if command == "sensitivity" else [])
        code, err = call(argv)
        seen[0 if code == 1 else code] += 1  # 1: a verdict (a mismatch, a difference)
        assert "Traceback" not in err, err
        assert code in (0, 1, 2), f"{argv}: exit {code}: {err}"
        if code == 2:
            assert len(err.splitlines()) == 1 and ": error: " in err, err

    run()
    report("records", seen, tried[0])


def test_figures_of_mutated_records_give_exit_0_or_one_line_and_2(tmp_path, results):
    """Figures of mutated records give exit 0 or one line and 2.

    Rule: ``figures`` on a record with a key deleted or of the wrong type is drawn or
    refused with one line and exit status 2 (few examples: a drawing takes seconds).
    """
    folder = tmp_path / "r"
    rec = json.loads((results / "ur5.json").read_text())
    seen, tried = Counter(), [0]
    cases = [("keep", None), ("delete", "points"), ("replace", "nested"),
             ("replace", "design"), ("delete", "lifted")]
    for action, key in cases:
        tried[0] += 1
        shutil.rmtree(folder, ignore_errors=True)
        shutil.copytree(results, folder)
        bad = dict(rec)
        if action == "delete":
            bad.pop(key, None)
        elif action == "replace":
            bad[key] = [1, "x"]
        (folder / "ur5.json").write_text(json.dumps(bad))
        judge(seen, ["figures", str(folder)])
    report("figures", seen, tried[0])


# ------------------------------------------------------------------------- arguments
def _int(text: str, lo: float, hi: float) -> bool:
    """Whether ``text`` is an integer argparse would read in ``[lo, hi]``."""
    try:
        return lo <= int(text) <= hi
    except ValueError:
        return False


ARG = st.one_of(st.text(max_size=8), EXTREMES.map(str),
                st.integers(-10**12, 10**12).map(str), st.sampled_from(["--", "-x", "=", " "]))


def test_mutated_arguments_give_exit_0_or_one_line_and_2(tmp_path, results, busy_port,
                                                        monkeypatch):
    """Mutated arguments give exit 0 or one line and 2.

    Rule: every validation-only command with its arguments replaced by text, huge,
    negative or non-finite numbers, unknown options: exit 0 or the one-line error and 2.
    ``view`` is given ports out of range or in use and any host, and so never serves (its
    server is replaced by one that fails the test if built); a benchmark name is never a
    real one and ``kappa`` samples at most 100 configurations.
    """
    import viser

    from optdesign.bench import BENCHMARKS

    monkeypatch.setattr(viser, "ViserServer", _NoServer)
    seen, tried = Counter(), [0]
    r = str(results)
    design = ["x_s=0.55", "y_s=-0.23", "z_s=0.11", "x_G=0.017", "y_G=-0.019", "z_G=0.161",
              "beta_deg=-65.9"]

    def commands(a: str, b: str) -> list[list[str]]:
        return [
            ["evaluate", "filippeschi2021", "--robot", "ur5", "--design", *design[:-1],
             f"beta_deg={a}"],
            ["evaluate", "filippeschi2021", "--robot", a, "--design", *design],
            ["kappa", "ur5", "--samples", a], ["kappa", a], ["robots", a], ["patient", a],
            ["sensitivity", r, "--kappa", a, b], ["check", a], ["report", a],
            ["compare", r, a], ["figures", str(tmp_path / a)],
            ["view", r, "--port", a, "--host", b],
            ["view", r, "--port", str(busy_port), "--host", a],
            ["sweep", a, "--dry-run"], ["sweep", "smoke", "--dry-run", "--workers", a],
            ["simulate", a, "--dry-run"], ["run", str(tmp_path / a), "--starts", b],
            ["bench", a], [a], [a, b], ["check", r, a],
            ["export", r, "--robot", a, "--out", str(tmp_path / "export")],
            ["clearance", a], ["infeasibility", str(tmp_path / a), "--robot", b],
            ["collide", str(tmp_path / "none"), "--plan-time", a, "--joint-step-deg", b],
        ]

    n = len(commands("", ""))

    @settings(max_examples=150, **FUZZ)
    @given(which=st.integers(0, n - 1), a=ARG, b=ARG)
    def run(which, a, b):
        tried[0] += 1
        argv = commands(a, b)[which]
        if argv[0] == "view" and argv[2] == "--port" and _int(a, 1, 65535):
            argv[3] = str(busy_port)  # a port this machine already serves
        if argv[0] == "kappa" and "--samples" in argv and _int(a, 101, math.inf):
            argv[3] = "100"
        if argv[0] == "bench" and argv[1] in BENCHMARKS:
            argv[1] += "x"
        judge(seen, argv)

    run()
    report("arguments", seen, tried[0])
