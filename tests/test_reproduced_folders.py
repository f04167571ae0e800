"""The committed results folders: each one is recognised as the tool's own output.

A re-run of a study, a scenario or a sweep replaces its committed folder with ``--force``
only if the folder is recognised as written by optdesign (by its ``provenance.json`` or, for
folders kept without one, by the files its command always writes). This checks the
committed results, not the code alone; run it with ``pytest -m reproduced``.
"""

import pytest

from optdesign.config import REPO_ROOT
from optdesign.results_format.output import is_own
from optdesign.sim.torque.runner import MESH_STORE

pytestmark = pytest.mark.reproduced

RESULTS = REPO_ROOT / "results"
#: Every committed output folder: the studies' results, the scenarios' and the sweeps'. The
#: scenarios' mesh store beside them (``results/sim/meshes``) is no command's output folder:
#: files are only added to it, under names of their content, and none is ever replaced.
FOLDERS = sorted([p.parent for p in RESULTS.glob("*/study.toml")]
                 + [p for p in (RESULTS / "sim").iterdir() if p.is_dir()
                    and p.name != MESH_STORE]
                 + [p for p in (RESULTS / "sweeps").iterdir() if p.is_dir()])


def test_the_committed_output_folders_are_found():
    """Rule: the committed results hold studies, scenarios and sweeps to check below."""
    names = {p.relative_to(RESULTS).as_posix() for p in FOLDERS}
    assert {"filippeschi2021", "ur10_example", "sim/cooperative_circle",
            "sweeps/smoke"} <= names


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda p: p.relative_to(RESULTS).as_posix())
def test_every_committed_output_folder_is_recognised_as_the_tools_own(folder):
    """Rule: every committed output folder is optdesign's own, so a re-run may replace it."""
    assert is_own(folder), folder
