"""Shared fixtures: seeded generators, the robot names and the fixture results folders."""

from pathlib import Path

import numpy as np
import pytest

ROBOTS = ["ur5", "ur5p1", "panda", "panda_axis", "pa10"]

#: Small copies of committed results folders that the unit tests read as their input
#: (``tests/fixtures/README.md``); the tests of the committed results themselves are the
#: ``test_reproduced_*.py`` modules (marker ``reproduced``).
FIXTURE_RESULTS = Path(__file__).resolve().parent / "fixtures" / "results"

#: The default study's collision-free problem with paper 001's 40 mm probe holder (a fixture
#: study file): the problem the tests' fixture designs were found on.
COLLISION_FREE_40MM = Path(__file__).resolve().parent / "fixtures" / "studies" / \
    "collision_free_40mm.toml"


@pytest.fixture(autouse=True, scope="session")
def _robot_variants_in_a_temporary_folder(tmp_path_factory):
    """Robot variants are written to a temporary folder.

    The robot files a study's ``[robot.<name>]`` table makes go there, not into the user's
    cache (``optdesign.robots.variants``).
    """
    import os

    from optdesign.robots.variants import ROOT_VARIABLE

    old = os.environ.get(ROOT_VARIABLE)
    os.environ[ROOT_VARIABLE] = str(tmp_path_factory.mktemp("optdesign-cache"))
    yield
    if old is None:
        os.environ.pop(ROOT_VARIABLE, None)
    else:
        os.environ[ROOT_VARIABLE] = old


@pytest.fixture
def rng():
    """A seeded generator (seed 20210101), so every test is repeatable."""
    return np.random.default_rng(20210101)


def pytest_collection_modifyitems(config, items):
    """Run the tests marked ``long`` first.

    With ``pytest -n 2`` (pytest-xdist) the long test then starts at once on one worker,
    while the other worker takes the rest of the suite, instead of starting last and
    leaving the other worker idle until it ends.
    """
    items.sort(key=lambda item: item.get_closest_marker("long") is None)
