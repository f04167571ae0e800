"""Collision-aware optimum: a smooth minimum-clearance proxy for both methods.

The report of a collision-aware study (``clearance.md``) is
:mod:`optdesign.study.clearance_report`.

* :mod:`.settings` — the study's ``[clearance]`` table (:class:`ClearanceSettings`);
* :mod:`.distance` — signed distance of points to the chest's elliptic cylinder and to the
  table plane (NumPy/Numba, exact Newton on Eberly's root function);
* :mod:`.spheres` — the sphere cover of a robot (:class:`SphereModel`) built from the FCL
  collision geometry, and the clearances of batches of configurations;
* :mod:`.symbolic` — the same clearances in CasADi for the lifted NLP;
"""

from optdesign.clearance.settings import ClearanceSettings

__all__ = ["ClearanceSettings"]
