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


def seed_box(robot, full_range: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Box the seeds are drawn from (see module docstring), shape (nq,) each.

    Args:
        robot: The chain.
        full_range: Instead of cutting each revolute range to ``[−π, π]``, keep all of a
            range up to 2π wide (e.g. ``[0.8, 5.5]`` rad, which the cut would halve), and a
            2π window of a wider one (``[−π, π]`` where the range holds it, so that the
            paper's arms keep their box).
    """
    prism = robot.geometry.prismatic
    if full_range:
        lower, upper = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
        wide = upper - lower > 2 * np.pi
        hi_w = np.minimum(np.maximum(lower, -np.pi) + 2 * np.pi, upper)
        lo = np.where(~prism & wide, hi_w - 2 * np.pi, lower)
        hi = np.where(~prism & wide, hi_w, upper)
        return lo, hi
    lo = np.where(prism, robot.lower, np.maximum(robot.lower, -np.pi))
    hi = np.where(prism, robot.upper, np.minimum(robot.upper, np.pi))
    return lo, hi


def default_seeds(robot, count: int = DEFAULT_SEED_COUNT, seed: int = 0,
                  full_range: bool = False) -> np.ndarray:
    """``count`` seed configurations (count, nq), deterministic for ``seed``.

    The first ``k`` seeds of a count ``n > k`` are the ``k`` seeds of count ``k``.

    Args:
        robot: The chain (its limits and joint types are used).
        count: Number of seeds (the paper uses 6).
        seed: Seed of the scrambled Halton sequence.
        full_range: Draw from the whole joint ranges (:func:`seed_box`).
    """
    if count < 1:
        raise InputError(f"seed count must be >= 1, got {count}")
    lo, hi = seed_box(robot, full_range)
    sampler = qmc.Halton(d=robot.nq, scramble=True, seed=seed)
    return qmc.scale(sampler.random(count), lo, hi)
