"""The fixture rule: unit tests read small fixtures; the committed results are one group.

Unit tests use small fixtures under ``tests/`` where they test code
(``tests/fixtures/results/``, :data:`conftest.FIXTURE_RESULTS`); the tests that check the
committed results are one clearly named group: the ``test_reproduced_*.py`` modules, whose
tests carry the ``reproduced`` marker (the reproduced optima and simulations the users rely
on). A test module that names the repository's ``results`` folder as a path is such a
module, or each test naming it carries the marker.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from optdesign.config import REPO_ROOT

TESTS = Path(__file__).resolve().parent
MODULES = sorted(TESTS.glob("test_*.py"))
GROUP = "test_reproduced_"


def _parts(node: ast.expr) -> tuple[ast.expr, list[ast.expr]]:
    """The leftmost operand of a chain ``a / b / c`` and the operands joined to it."""
    joined = []
    while isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
        joined.insert(0, node.right)
        node = node.left
    return node, joined


def _repository_rooted(node: ast.expr) -> bool:
    """Whether ``node`` is the repository folder: a ``*root*`` name or one built on __file__."""
    if isinstance(node, ast.Name) and "root" in node.id.lower():
        return True
    return any(isinstance(n, ast.Name) and n.id == "__file__" for n in ast.walk(node))


def _first_component(node: ast.expr) -> str | None:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value.split("/", 1)[0]
    return None


def _names_results(node: ast.AST, repo: Path) -> bool:
    """Whether ``node`` names the repository's ``results`` folder (or a path inside it).

    Either a join ``<repository folder> / "results" …`` or a string literal
    ``"results/…"`` naming an existing path of the repository (relative to its folder, as
    the commands run from it read it); a folder named ``results`` under ``tmp_path`` or
    any other folder is not the repository's.
    """
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
        root, joined = _parts(node)
        return (bool(joined) and _repository_rooted(root)
                and _first_component(joined[0]) == "results")
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        text = node.value
        return (text.startswith("results/") and text.rstrip("/") != "results"
                and (repo / text).exists())
    return False


def _reproduced(decorators: list[ast.expr]) -> bool:
    """Whether one of ``decorators`` (or a ``pytestmark`` value) is the reproduced marker."""
    for d in decorators:
        for n in ast.walk(d):
            if isinstance(n, ast.Attribute) and n.attr == "reproduced":
                return True
    return False


def _module_marked(tree: ast.Module) -> bool:
    """Whether the module sets ``pytestmark`` to (a list holding) the reproduced marker."""
    return any(isinstance(node, ast.Assign)
               and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in node.targets)
               and _reproduced([node.value]) for node in tree.body)


def offending_lines(source: str, name: str, repo: Path = REPO_ROOT) -> list[int]:
    """Lines of a test module naming the repository's ``results`` outside the group.

    Nothing is outside the group in a ``test_reproduced_*.py`` module or a module marked
    ``reproduced`` as a whole; elsewhere, a line is outside unless it lies in a function
    marked ``reproduced``.
    """
    tree = ast.parse(source)
    if name.startswith(GROUP) or _module_marked(tree):
        return []
    marked = set()
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and _reproduced(
                node.decorator_list):
            marked |= {id(n) for n in ast.walk(node)}
    return sorted({n.lineno for n in ast.walk(tree)
                   if _names_results(n, repo) and id(n) not in marked})


def test_the_check_finds_each_form_of_a_path_into_the_committed_results():
    """Rule: the check can fail: each form of a path into ``results/`` is found.

    Joins on the repository folder and literals naming a committed path are found; a
    ``results`` folder under ``tmp_path`` or another folder, the fixtures, a literal naming
    no committed path, a marked test and a module of the group are not.
    """
    found = ['x = REPO_ROOT / "results" / "sim"', 'x = ROOT / "results/filippeschi2021"',
             'x = Path(__file__).resolve().parents[1] / "results" / "ur10_example"',
             'main(["check", "results/filippeschi2021"])']
    for line in found:
        assert offending_lines(line, "test_x.py") == [1], line
    for line in ['x = tmp_path / "results" / "ur5.json"', 'x = proj / "results" / "quick"',
                 'x = FIXTURE_RESULTS / "filippeschi2021"', 'x = ["results/provenance.json"]',
                 'x = Path(__file__).parent / "fixtures" / "results"',
                 '@pytest.mark.reproduced\ndef test_a():\n    x = REPO_ROOT / "results"']:
        assert offending_lines(line, "test_x.py") == [], line
    assert offending_lines(found[0], "test_reproduced_x.py") == []
    assert offending_lines("import pytest\npytestmark = pytest.mark.reproduced\n" + found[0],
                           "test_x.py") == []


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_only_the_reproduced_group_reads_the_committed_results(path):
    """Rule: a test naming the repository's ``results`` folder is in the reproduced group.

    Its module is a ``test_reproduced_*.py`` module or the test carries the ``reproduced``
    marker; a unit test of the code reads the fixtures under ``tests/fixtures/`` instead.
    """
    lines = offending_lines(path.read_text(), path.name)
    assert not lines, (f"{path.name}: lines {lines} name the committed results/; read "
                       "tests/fixtures/results/ (conftest.FIXTURE_RESULTS) or move the test "
                       "to a test_reproduced_*.py module")


@pytest.mark.parametrize("path", [p for p in MODULES if p.name.startswith(GROUP)],
                         ids=lambda p: p.name)
def test_every_module_of_the_group_carries_the_reproduced_marker(path):
    """Rule: each ``test_reproduced_*.py`` module marks all its tests ``reproduced``.

    So ``pytest -m reproduced`` runs the whole group and ``-m "not reproduced"`` none of it.
    """
    assert _module_marked(ast.parse(path.read_text())), path.name


def test_the_fixture_folders_hold_no_figure_and_stay_small():
    """Rule: the fixture results folders keep only what the tests read: no figure, < 2 MB."""
    files = [p for p in (TESTS / "fixtures" / "results").rglob("*") if p.is_file()]
    assert files and not [p for p in files if p.suffix in (".png", ".svg", ".pdf")]
    assert sum(p.stat().st_size for p in files) < 2_000_000
