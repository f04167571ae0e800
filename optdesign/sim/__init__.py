"""Simulated examinations of a chosen design: one scenario format, one runner, two families.

What every simulator shares lives here:

* :mod:`.scenario` — a scenario file ``studies/sim/<name>.toml``: its ``family`` (which
  control family simulates it), ``kind``, title, source, duration and ``[[cases]]``, read and
  validated (an unknown key is a :class:`~optdesign.errors.ConfigError`);
* :mod:`.families` — the registry of the control families, keyed by the ``family`` a
  scenario declares;
* :mod:`.trajectory` — a recorded run and its file ``trajectory.npz``;
* :mod:`.claims` — a claim of a paper with our number and its verdict;
* :mod:`.results` — the results folder ``results/sim/<scenario>/`` and its files;
* :mod:`.runner` — ``optdesign simulate SCENARIO``: load, run every case, write.

One sub-package per control family registers itself:

* :mod:`.torque` — torque-level Cartesian impedance (paper 000) of the Panda on its linear
  axis, MuJoCo plant and Pinocchio model;
* :mod:`.admittance` — admittance control with virtual fixtures and singularity-robust
  inversion (paper 002), a velocity-level kinematic model.
"""
