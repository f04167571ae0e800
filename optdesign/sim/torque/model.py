"""The controller's robot model: Pinocchio, built from the exported URDF.

On a real robot the controller has its own model of the arm, not the physics; here it is
Pinocchio's, read from the URDF that ``optdesign export`` writes for the design, while the
plant is MuJoCo's reading of the MJCF (:mod:`.plant`). Both come from the same data (the
study's DH rows, the example-robot-data inertias, the data file's carriage mass), built
independently; ``tests/test_control_model.py`` checks that they describe the same robot.

Per control step :meth:`ControllerModel.update` computes, at the measured ``(q, q̇)``:
the pose of the probe frame at C, its 6×n geometric Jacobian in Σ_0 (rows v_C, then ω;
paper 000 eq. 1) and the compensation torque ``τ_comp = C(q, q̇) q̇ + g(q)`` by recursive
Newton–Euler (paper 000 eq. 4, §3.3: gravity, Coriolis and centrifugal).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

#: Name of the frame at the contact centroid C in the exported URDF.
TCP_FRAME = "probe_tip"


@dataclass
class ModelState:
    """What the controller knows after :meth:`ControllerModel.update` (all in Σ_0)."""

    p: np.ndarray       # (3,) position of C [m]
    R: np.ndarray       # (3, 3) orientation of the probe frame
    J: np.ndarray       # (6, n) geometric Jacobian of C: rows v_C, ω
    tau_comp: np.ndarray  # (n,) C(q, q̇) q̇ + g(q) [N m, N]


class ControllerModel:
    """Pinocchio model of the exported robot (module docstring)."""

    def __init__(self, urdf: str | Path, armature=None, tcp: str = TCP_FRAME):
        """Read the model.

        Args:
            urdf: The exported URDF.
            armature: Reflected motor inertia per joint (the robot data file's
                ``[dynamics] armature``; the URDF has no field for it).
            tcp: The frame at C.
        """
        self.model = pin.buildModelFromUrdf(str(urdf))
        if armature is not None:
            self.model.armature = np.asarray(armature, dtype=float)
        self.data = self.model.createData()
        if not self.model.existFrame(tcp):
            raise ValueError(f"{urdf}: no frame {tcp!r}")
        self.frame = self.model.getFrameId(tcp)
        self.joint_names = [self.model.names[i] for i in range(1, self.model.njoints)]
        self.nq = self.model.nq
        self.lower = np.array(self.model.lowerPositionLimit)
        self.upper = np.array(self.model.upperPositionLimit)
        self.effort = np.array(self.model.effortLimit)

    def update(self, q: np.ndarray, dq: np.ndarray) -> ModelState:
        """Kinematics and compensation at ``(q, q̇)`` (module docstring)."""
        m, d = self.model, self.data
        J = np.ascontiguousarray(pin.computeFrameJacobian(m, d, q, self.frame,
                                                          pin.LOCAL_WORLD_ALIGNED))
        tau = pin.nonLinearEffects(m, d, q, dq)
        M = d.oMf[self.frame]  # placed by computeFrameJacobian
        return ModelState(M.translation, M.rotation, J, tau)

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(p, R)`` of the probe frame at C in Σ_0 for ``q``."""
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.frame]
        return M.translation.copy(), M.rotation.copy()

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ by the articulated-body algorithm (no contact, no friction)."""
        return pin.aba(self.model, self.data, q, dq, tau).copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """The 6×n Jacobian of C at ``q`` (Σ_0; rows v_C, ω)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacement(self.model, self.data, self.frame)
        return pin.getFrameJacobian(self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED)
