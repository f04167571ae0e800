"""Locating the reference URDFs and meshes of the ``example-robot-data`` package.

The PyPI wheel ships no Python module; its files live under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots``.
"""

from __future__ import annotations

import site
import sys
from pathlib import Path

from optdesign.errors import OptdesignError

_SUBDIR = Path("cmeel.prefix") / "share" / "example-robot-data" / "robots"


def example_robot_data_dir() -> Path:
    """Folder holding ``ur_description``, ``panda_description``, … of example-robot-data.

    Raises:
        OptdesignError: The package is not installed (``pip install example-robot-data``).
    """
    roots = [*sys.path, *site.getsitepackages(), site.getusersitepackages()]
    for root in roots:
        candidate = Path(root) / _SUBDIR
        if candidate.is_dir():
            return candidate
    raise OptdesignError(
        "example-robot-data not found in site-packages; install it with "
        "`pip install example-robot-data`"
    )


def urdf_path(relative: str) -> Path:
    """Path of a file of example-robot-data, e.g. ``ur_description/urdf/ur5_robot.urdf``."""
    p = example_robot_data_dir() / relative
    if not p.is_file():
        raise OptdesignError(f"example-robot-data has no file {relative}")
    return p
