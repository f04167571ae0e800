"""Which code made a result: the package version, the git commit and the source fingerprint.

* :func:`package_version`: the version setuptools-scm derives from git (the last tag, the
  commits since and the commit hash, ``+d<date>`` when the tree has uncommitted changes);
  the installed distribution's version where the source is not a git checkout or
  setuptools-scm is not installed; :data:`FALLBACK_VERSION` where neither is known.
* :func:`git_state`: the commit of the checkout and whether its tracked files are unchanged
  (``None`` for each outside a git checkout or without git).
* :func:`source_fingerprint`: SHA-256 of what computes a stored result — the package's
  source, the robot and patient data files, the numerical libraries' versions and the BLAS
  kernels in use. Two results with the same fingerprint were computed by the same code on
  the same data, whatever git says (the checkpoints of a study are keyed by it).
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from optdesign.config import REPO_ROOT

#: The version of a source tree without git metadata (``[tool.setuptools_scm]
#: fallback_version`` of pyproject.toml, the same value).
FALLBACK_VERSION = "0.1.0"

#: Distributions whose versions enter the source fingerprint: the libraries whose round-off
#: or algorithms reach a stored number.
LIBRARIES = ("numpy", "scipy", "numba", "casadi", "pinocchio", "cma", "python-fcl")


def _git(*args: str) -> str | None:
    """Output of ``git ARGS`` in the repository (None without git or outside a checkout)."""
    if not (REPO_ROOT / ".git").exists():
        return None
    try:
        r = subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True,
                           timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout if r.returncode == 0 else None


def git_state() -> dict:
    """``{"commit": hex or None, "tree_clean": bool or None}`` of the source checkout.

    ``tree_clean`` is whether every tracked file equals the commit (untracked files, such
    as a results folder being written, do not count).
    """
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit.strip() if commit else None,
            "tree_clean": None if status is None else status.strip() == ""}


@lru_cache(maxsize=1)
def package_version() -> str:
    """The package's version (module docstring: git first, then the installed metadata)."""
    if (REPO_ROOT / ".git").exists():
        try:
            from setuptools_scm import get_version

            return get_version(root=str(REPO_ROOT), fallback_version=FALLBACK_VERSION)
        except Exception:  # noqa: BLE001 - no setuptools-scm, no git: the metadata below
            pass
    try:
        return metadata.version("optdesign")
    except metadata.PackageNotFoundError:
        return FALLBACK_VERSION


@lru_cache(maxsize=1)
def source_fingerprint() -> str:
    """SHA-256 of the code and data that compute a stored result.

    The package's ``*.py``, the ``robots/`` and ``patient/`` files, the versions of the
    numerical libraries (:data:`LIBRARIES`) and the BLAS kernels and threads in use
    (:func:`~optdesign.results_format.provenance.blas_in_use`).
    """
    from optdesign.results_format.provenance import blas_in_use

    h = hashlib.sha256()
    package = Path(__file__).resolve().parents[1]
    files = [(p.relative_to(package.parent), p) for p in sorted(package.rglob("*.py"))]
    from optdesign.config import data_dir

    for kind in ("robots", "patient"):
        files += [(p.relative_to(data_dir(kind).parent), p)
                  for p in sorted(data_dir(kind).rglob("*")) if p.is_file()]
    for name, p in files:
        h.update(str(name).encode())
        h.update(hashlib.sha256(p.read_bytes()).digest())
    for lib in LIBRARIES:
        try:
            h.update(f"{lib}={metadata.version(lib)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{lib}=absent".encode())
    # the BLAS kernels and threads in use change the round-off, and so the results
    h.update(json.dumps(blas_in_use(), sort_keys=True).encode())
    return h.hexdigest()
