"""A robot chain with its end-effector design: limits, FK and Jacobian of the contact point C.

Numeric kinematics come from a Pinocchio model built from the DH data (one model per design);
the symbolic CasADi kinematics of :mod:`optdesign.kinematics.symbolic` are built from the same
data and tested against it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
import pinocchio as pin

from optdesign.errors import InputError
from optdesign.robots.geometry import ChainGeometry, chain_geometry
from optdesign.robots.spec import ChainSpec, read_chain_spec

PROBE_FRAME = "probe_C"
FLANGE_FRAME = "flange"


def _se3(T: np.ndarray) -> pin.SE3:
    return pin.SE3(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def build_pinocchio_model(spec: ChainSpec, geometry: ChainGeometry) -> pin.Model:
    """Pinocchio model of the chain, with the operational frame ``probe_C`` at C."""
    model = pin.Model()
    model.name = spec.name
    parent = 0
    for i, j in enumerate(spec.joints):
        jm = pin.JointModelPZ() if j.type == "prismatic" else pin.JointModelRZ()
        parent = model.addJoint(
            parent,
            jm,
            _se3(geometry.placements[i]),
            j.name,
            np.array([j.effort]),
            np.array([1e3]),
            np.array([j.lower]),
            np.array([j.upper]),
        )
        model.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
        model.addJointFrame(parent)
    model.addFrame(pin.Frame(PROBE_FRAME, parent, _se3(geometry.tip), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame(FLANGE_FRAME, parent, _se3(geometry.flange), pin.FrameType.OP_FRAME))
    return model


class Robot:
    """A serial chain with a fixed end-effector design.

    Attributes:
        spec: The chain's data (:class:`~optdesign.robots.spec.ChainSpec`).
        design: Named end-effector design values [m], [rad].
        nq: Number of joints.
        lower, upper: Joint limits [rad] or [m], shape (nq,).
        effort: Torque/force limits [Nm] or [N], shape (nq,).
        geometry: Constant placements shared with the IK kernels.
    """

    def __init__(self, spec: ChainSpec, design: Mapping[str, float] | None = None):
        self.spec = spec
        self.design = spec.check_design(design)
        self.geometry = chain_geometry(spec, self.design)
        self.model = build_pinocchio_model(spec, self.geometry)
        self.data = self.model.createData()
        self._fid = self.model.getFrameId(PROBE_FRAME)
        self.lower = np.array([j.lower for j in spec.joints])
        self.upper = np.array([j.upper for j in spec.joints])
        self.effort = np.array([j.effort for j in spec.joints])

    # -- description -------------------------------------------------------------------
    @property
    def name(self) -> str:
        """Short name of the chain (``ur5``, ``panda``, …)."""
        return self.spec.name

    @property
    def nq(self) -> int:
        """Number of joints."""
        return self.spec.nq

    @property
    def joint_names(self) -> list[str]:
        """Joint names in chain order."""
        return [j.name for j in self.spec.joints]

    @property
    def kappa_max(self) -> float:
        """Acceptability threshold κ̃ of the scaled condition number (paper 001 §3.6)."""
        return self.spec.kappa_max

    @property
    def length_scale(self) -> float:
        """Characteristic length L [m] dividing the linear rows of J for κ (paper 001 §3.6)."""
        return self.spec.length_scale

    def with_design(self, **design: float) -> Robot:
        """The same chain with some design variables changed."""
        return Robot(self.spec, {**self.design, **design})

    def __repr__(self) -> str:
        d = ", ".join(f"{k}={v:.4g}" for k, v in self.design.items())
        return f"Robot({self.name!r}, nq={self.nq}, {d})"

    # -- kinematics --------------------------------------------------------------------
    def check_q(self, q: np.ndarray, *, limits: bool = False) -> np.ndarray:
        """Validate a configuration vector (length ``nq``, finite; optionally in limits)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,) or not np.isfinite(q).all():
            raise InputError(f"{self.name}: q must be {self.nq} finite values, got {q!r}")
        if limits:
            from optdesign.errors import JointLimitError

            bad = np.flatnonzero((q < self.lower) | (q > self.upper))
            if bad.size:
                i = int(bad[0])
                raise JointLimitError(i, q[i], self.lower[i], self.upper[i])
        return q

    def fk(self, q: np.ndarray) -> np.ndarray:
        """4×4 pose of the probe frame at C in the base frame Σ_0.

        Args:
            q: Joint configuration [rad] / [m], shape (nq,).
        """
        q = self.check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self._fid].homogeneous.copy()

    def flange_pose(self, q: np.ndarray) -> np.ndarray:
        """4×4 pose of the terminal DH frame Σ_n (before ``T_p``) in the base frame."""
        q = self.check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.model.getFrameId(FLANGE_FRAME)].homogeneous.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """6×nq geometric Jacobian of point C (paper 001, eq. 1): rows ``v_C`` then ``ω``.

        Both expressed in the base frame Σ_0.
        """
        q = self.check_q(q)
        return pin.computeFrameJacobian(
            self.model, self.data, q, self._fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).copy()

    def joint_poses(self, q: np.ndarray) -> np.ndarray:
        """(nq+1, 4, 4) poses of the base and of every joint frame (after its motion)."""
        q = self.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        return np.array([M.homogeneous for M in self.data.oMi])

    def random_configurations(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` configurations drawn uniformly within the joint limits, shape (n, nq)."""
        return rng.uniform(self.lower, self.upper, size=(n, self.nq))


def load_robot(name_or_path: str | Path, design: Mapping[str, float] | None = None) -> Robot:
    """Load a chain from ``robots/`` by name (or a TOML path) with an end-effector design.

    Args:
        name_or_path: ``ur5``, ``ur5p1``, ``panda``, ``panda_axis``, ``pa10`` or a file path.
        design: Named design values (e.g. ``{"x_G": 0.02, "beta": -1.15}``) in [m], [rad];
            missing names take the file's defaults.

    Raises:
        ConfigError: The data file is malformed (names file, key, expected, found).
        InputError: An unknown design variable.
    """
    return Robot(read_chain_spec(name_or_path), design)
