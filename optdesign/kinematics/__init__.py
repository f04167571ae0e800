"""One kinematics for every consumer: placements → frames, Jacobian of C, rotation log map.

* :mod:`.numeric` — NumPy/Numba (the IK kernels, μ̃/κ, collision, clearance, benchmarks);
* :mod:`.symbolic` — CasADi, with the design symbolic too (the lifted NLP, the clearance
  constraints);
* :mod:`.rotations` — unit quaternions of rotation matrices and back (the simulators'
  trajectories and the admittance law's orientation error).

Both are tested against each other and against Pinocchio (``Robot.fk``/``Robot.jacobian``)
in ``tests/test_kinematics.py``. This package imports nothing of ``optdesign`` but
:mod:`optdesign.errors`; a chain's placements come from :mod:`optdesign.robots.geometry`.
"""
