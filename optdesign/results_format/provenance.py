"""Provenance of a results folder: ``provenance.json``.

What produced the folder: the merged configuration (its text and SHA-256), the code (the
package version from git, the commit, whether the tree was clean, and the source fingerprint
of :mod:`optdesign.results_format.source`), the dependency versions, the machine (CPU model,
cores, OS, Python), the seed and the command line. ``optdesign compare`` leaves the file out
(it differs between machines by design).
"""

from __future__ import annotations

import datetime
import hashlib
import os
import platform
import sys
from importlib import metadata
from pathlib import Path

#: Distributions whose versions are recorded.
DEPENDENCIES = ("numpy", "scipy", "numba", "pin", "casadi", "python-fcl", "trimesh", "cma",
                "ompl", "mujoco", "matplotlib", "example-robot-data", "dask", "distributed",
                "tomli_w")

FILE = "provenance.json"


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def cpu_model() -> str:
    """The CPU model name (``/proc/cpuinfo`` on Linux, else ``platform.processor()``)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def blas_in_use() -> dict:
    """The kernels and threads of NumPy's OpenBLAS in this process (see ``PINNED_ENVIRONMENT``).

    ``core`` is what OpenBLAS reports (``scipy_openblas_get_corename64_``), ``None`` where
    NumPy is not linked to scipy-openblas (another BLAS, another platform).
    """
    import ctypes
    import glob

    import numpy

    core = None
    libs = Path(numpy.__file__).parent.parent / "numpy.libs"
    for path in sorted(glob.glob(str(libs / "libscipy_openblas64_*.so"))):
        try:
            get = ctypes.CDLL(path).scipy_openblas_get_corename64_
        except (OSError, AttributeError):
            continue
        get.restype = ctypes.c_char_p
        core = get().decode()
        break
    return {"core": core, "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")}


def config_hash(text: str) -> str:
    """SHA-256 of a configuration's text (hex)."""
    return hashlib.sha256(text.encode()).hexdigest()


def provenance(config_text: str, *, seed: int | None, command: str, extra: dict | None = None
               ) -> dict:
    """The provenance record (module docstring).

    Args:
        config_text: The merged configuration as written into the folder (TOML text).
        seed: The study's random seed.
        command: The command line that produced the folder.
        extra: More entries (e.g. the sweep cell's parameters).
    """
    from optdesign.results_format.source import git_state, package_version, source_fingerprint

    return {
        "command": command,
        "seed": seed,
        "config_sha256": config_hash(config_text),
        "config": config_text,
        "package": {"optdesign": package_version(), **git_state(),
                    "source_fingerprint": source_fingerprint()},
        "dependencies": {d: _version(d) for d in DEPENDENCIES},
        "python": sys.version.split()[0],
        "machine": {"cpu": cpu_model(), "cores": os.cpu_count(), "os": platform.platform(),
                    "host": platform.node()},
        "blas": blas_in_use(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        **(extra or {}),
    }
