"""Shared fixtures: seeded generators and the robot names."""

import numpy as np
import pytest

ROBOTS = ["ur5", "ur5p1", "panda", "panda_axis", "pa10"]


@pytest.fixture
def rng():
    """A seeded generator (seed 20210101), so every test is repeatable."""
    return np.random.default_rng(20210101)
