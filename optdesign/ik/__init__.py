"""Inverse kinematics: batched damped least squares, seeds, closed-form UR5 branches."""

from optdesign.ik.result import IKResult
from optdesign.ik.seeds import default_seeds
from optdesign.ik.solve import solve_ik

__all__ = ["IKResult", "default_seeds", "solve_ik"]
