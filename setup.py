"""Build hook: the shipped data travels inside the wheel as ``optdesign/_data``.

The repository keeps ``robots/ patient/ studies/`` at its top level (an editable install and
a source checkout read them there); a built wheel carries a copy of them under
``optdesign/_data/``, where :func:`optdesign.config.shipped_data_root` finds them, so that a
non-editable ``pip install .`` reads the same data. ``results/`` is not package data.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

#: The top-level folders copied into the wheel.
DATA_FOLDERS = ("robots", "patient", "studies")


class BuildWithData(build_py):
    """``build_py`` that also copies :data:`DATA_FOLDERS` into ``optdesign/_data``."""

    def run(self):
        """Build the package, then copy the data folders beside it."""
        super().run()
        if self.editable_mode:
            return
        root = Path(__file__).resolve().parent
        dest = Path(self.build_lib) / "optdesign" / "_data"
        for name in DATA_FOLDERS:
            shutil.rmtree(dest / name, ignore_errors=True)
            shutil.copytree(root / name, dest / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


setup(cmdclass={"build_py": BuildWithData})
