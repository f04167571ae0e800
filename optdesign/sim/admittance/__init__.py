"""The admittance family: virtual fixtures and singularity-robust inversion (paper 002).

Paper 002 (Castillo Cruces 2008), ch. 5–6:

* :mod:`.fixtures` — the preferred-direction matrix D and the projectors P_U, P_V
  (thesis eqs. 5.2–5.4) and the virtual-fixture classes of §5.8;
* :mod:`.spline` — the Catmull–Rom reference trajectory with arc-length parametrisation and
  closest-point search (eqs. 5.26–5.30, appendices B–C);
* :mod:`.admittance` — the admittance law with position / quaternion errors, boundaries and
  manual / autonomous error compensation (eqs. 5.5–5.25, §5.10);
* :mod:`.inversion` — damped least squares with Nakamura's damping and the adjoint-Jacobian
  method (eqs. 6.25–6.66);
* :mod:`.simulate` — the velocity-level loop (200 Hz admittance loop, first-order joint
  velocity lag with velocity limits, joint position limits as mechanical stops, seeded
  operator);
* :mod:`.scenario`, :mod:`.runner`, :mod:`.report` — the scenarios with
  ``family = "admittance"`` of ``studies/sim/`` and their results in
  ``results/sim/<scenario>/``.

Every run here is the kinematic (velocity-level) model of :mod:`.simulate`; none uses MuJoCo.
All quantities are SI (m, rad, s, N, N m); vectors are in the robot base frame Σ_0 unless a
docstring says otherwise.
"""

from optdesign.sim.families import Family, register

#: The scenario kinds: the admittance experiments of thesis §5.9 and the tele-echography
#: fixtures, and the singularity experiments of §6.5.
KINDS = ("admittance", "singularity")

#: The top-level keys of an admittance scenario besides the shared ones.
KEYS = frozenset({"rate_hz", "frame_yaw_deg", "robot", "fixture", "law", "inversion",
                  "operator", "paper"})


def _read(root, shared):
    from optdesign.sim.admittance.scenario import read_scenario

    return read_scenario(root, shared)


def _run(scenario, out, progress):
    from optdesign.sim.admittance.runner import run

    return run(scenario, out, progress)


FAMILY = register(Family(
    name="admittance",
    summary="admittance virtual fixtures, DLS / adjoint-Jacobian inversion (paper 002)",
    kinds=KINDS, keys=KEYS, read=_read, run=_run))
