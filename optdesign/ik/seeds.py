"""Multistart seeds: configurations spanning the joint space within the limits.

Paper 001 §3.6 solves every target from six configurations "spanning the joint space within
the joint limits". Here they are the first points of a scrambled Halton sequence in the box
``[max(lower, −π), min(upper, π)]`` of each revolute joint (a wider range adds only
2π-equivalent postures) and ``[lower, upper]`` of each prismatic one; deterministic for a
given ``seed``.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from optdesign.errors import InputError

DEFAULT_SEED_COUNT = 6


def seed_box(robot) -> tuple[np.ndarray, np.ndarray]:
    """Box the seeds are drawn from (see module docstring), shape (nq,) each."""
    prism = robot.geometry.prismatic
    lo = np.where(prism, robot.lower, np.maximum(robot.lower, -np.pi))
    hi = np.where(prism, robot.upper, np.minimum(robot.upper, np.pi))
    return lo, hi


def default_seeds(robot, count: int = DEFAULT_SEED_COUNT, seed: int = 0) -> np.ndarray:
    """``count`` seed configurations (count, nq), deterministic for ``seed``.

    Args:
        robot: The chain (its limits and joint types are used).
        count: Number of seeds (the paper uses 6).
        seed: Seed of the scrambled Halton sequence.
    """
    if count < 1:
        raise InputError(f"seed count must be >= 1, got {count}")
    lo, hi = seed_box(robot)
    sampler = qmc.Halton(d=robot.nq, scramble=True, seed=seed)
    return qmc.scale(sampler.random(count), lo, hi)
