"""provenance.json names the code that made a result: version from git, commit, clean tree."""

import subprocess

import pytest

from optdesign.config import REPO_ROOT
from optdesign.optimize.checkpoint import source_fingerprint as checkpoint_fingerprint
from optdesign.results_format import source
from optdesign.results_format.provenance import provenance


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True,
                          check=True).stdout.strip()


def test_provenance_records_the_commit_the_tree_state_and_the_source_fingerprint():
    """Rule: the record's commit is HEAD, its clean flag is git's, its fingerprint the checkpoints'.

    The version is the one setuptools-scm derives from the same git checkout (it names the
    commit's short hash), and the source fingerprint is the one that keys the checkpoints.
    """
    if not (REPO_ROOT / ".git").exists():
        pytest.skip("the source is not a git checkout")
    pkg = provenance("a = 1\n", seed=1, command="test")["package"]
    assert pkg["commit"] == _git("rev-parse", "HEAD")
    assert pkg["tree_clean"] == (_git("status", "--porcelain", "--untracked-files=no") == "")
    assert pkg["source_fingerprint"] == checkpoint_fingerprint()
    assert len(pkg["source_fingerprint"]) == 64
    # setuptools-scm is a dependency, so the version is the checkout's, not the install's
    # (an editable install's metadata keeps the commit it was installed at)
    # (at a tagged commit with a clean tree the version is the tag's, without a hash)
    assert f"g{pkg['commit'][:7]}" in pkg["optdesign"] or "+" not in pkg["optdesign"], \
        pkg["optdesign"]


def test_a_tree_without_git_records_no_commit_and_the_installed_or_fallback_version(
        tmp_path, monkeypatch):
    """Rule: outside a git checkout commit and clean flag are None, the version still known.

    The version is then the installed distribution's, or the fallback version of
    pyproject.toml's ``[tool.setuptools_scm]`` where the package is not installed.
    """
    import tomllib

    monkeypatch.setattr(source, "REPO_ROOT", tmp_path)
    source.package_version.cache_clear()
    try:
        assert source.git_state() == {"commit": None, "tree_clean": None}
        version = source.package_version()
    finally:
        source.package_version.cache_clear()
    assert isinstance(version, str) and version
    fallback = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())[
        "tool"]["setuptools_scm"]["fallback_version"]
    assert fallback == source.FALLBACK_VERSION
