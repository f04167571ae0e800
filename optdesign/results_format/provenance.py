"""Provenance of a results folder: ``provenance.json`` (issue 15).

What produced the folder: the merged configuration (its text and SHA-256), the package and
dependency versions, the machine (CPU model, cores, OS, Python), the seed and the command
line. ``optdesign compare`` leaves the file out (it differs between machines by design).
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
    return {
        "command": command,
        "seed": seed,
        "config_sha256": config_hash(config_text),
        "config": config_text,
        "package": {"optdesign": _version("optdesign")},
        "dependencies": {d: _version(d) for d in DEPENDENCIES},
        "python": sys.version.split()[0],
        "machine": {"cpu": cpu_model(), "cores": os.cpu_count(), "os": platform.platform(),
                    "host": platform.node()},
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        **(extra or {}),
    }
