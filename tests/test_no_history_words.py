"""The project speaks of itself: no tracked file names the history of its making.

A reader of the code, the studies or the results meets the concepts by their names ("the
seed-robust search", "the collision-free requirement") and the papers by their sections
and equations, never a numbered work session or tracker issue, nor the external
specification the papers were first read with (a document outside the repository).
"""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: A numbered session or issue (the word, optionally plural, then a number, optionally
#: after "#"), or the external specification by its all-capitals name. Spelled in pieces so
#: that this file does not match itself.
HISTORY_WORD = re.compile(
    r"(?i:\b(?:" + "sess" + r"ion|" + "iss" + r"ue)s?[\s_-]*#?\d)"
    + r"|\b" + "S" + r"PEC\b")

#: The same in a file's path (``robustness_<word>15.json``).
HISTORY_PATH = re.compile(r"(?i:" + "sess" + r"ion[\s_-]*\d|" + "iss" + r"ue[\s_-]*\d)")


def tracked_files() -> list[str]:
    """Every file git tracks in the repository (paths relative to its root)."""
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                         check=True).stdout
    return [p for p in out.decode().split("\0") if p]


def is_binary(data: bytes) -> bool:
    """A file with a NUL byte in its first 8 kB is binary (git's own rule)."""
    return b"\0" in data[:8192]


def history_words(text: str) -> list[tuple[int, str]]:
    """``(line number, line)`` of every line of ``text`` with a history word."""
    return [(n, line.strip()) for n, line in enumerate(text.splitlines(), start=1)
            if HISTORY_WORD.search(line)]


def test_the_pattern_finds_each_form_of_a_history_word():
    """Rule: the check can fail: each form of a history word is found, concept names are not."""
    words = ["see " + "sess" + "ion 16", "sess" + "ions 15 and 16", "Iss" + "ue 9: the goal",
             "(iss" + "ue 10)", "iss" + "ues 3 and 9", "S" + "PEC §4", "read S" + "PEC.md"]
    for w in words:
        assert history_words(w), w
    for ok in ["the seed-robust search", "RobotSpec", "robots/spec.py", "a spec of the sweep",
               "paper 001 §4, eq. 13", "an issue of conditioning", "the session's log"]:
        assert not history_words(ok), ok
    assert HISTORY_PATH.search("results/bench/machine_" + "sess" + "ion11.json")


def test_no_tracked_file_contains_a_history_word():
    """Rule: no tracked text file, and no tracked path, names a session, an issue or the spec.

    Every file of ``git ls-files`` but binary ones (images, meshes); the failure names each
    file and line.
    """
    found = []
    for rel in tracked_files():
        if HISTORY_PATH.search(rel):
            found.append(f"{rel}: (its path)")
        path = ROOT / rel
        if not path.is_file():  # deleted in the work tree, not yet committed
            continue
        data = path.read_bytes()
        if is_binary(data):
            continue
        text = data.decode("utf-8", errors="replace")
        found += [f"{rel}:{n}: {line[:160]}" for n, line in history_words(text)]
    if found:
        pytest.fail(f"{len(found)} history words:\n" + "\n".join(found[:300]), pytrace=False)
