"""The search budget in one word: ``quick``, ``default`` or ``thorough``.

The global search's settings depend on one another — the lifted NLP starts from the minima
of the first ``lifted.from_starts`` nested starts, each hopping chain lifts the minima of its
own ``from_starts`` starts (so ``chains · from_starts ≤ multistart.starts``), the exact
judge searches from ``starts`` designs, ``evaluations`` each — so a smaller or larger
search means changing several keys together. A preset does that:

* ``default`` — the study's own settings, unchanged;
* ``quick`` — a first look at a new robot: every count capped at the value below (a study
  already smaller keeps its own), one hopping chain. Meant for one 6- or 7-joint robot in
  about two minutes on two cores; ``optdesign bench study --budget quick`` measures it
  (on the default study the UR5 finishes within that with a buildable design, the UR5+1's
  exact judge takes it past). The optimum it finds is a design to look at, not the
  seed-robust one;
* ``thorough`` — twice the study's counts (starts, lifted starts and the nested starts they
  come from, generations and patience, exact-judge and descent evaluations), for a result
  whose seed spread is to be halved.

The preset is chosen by the study key ``[budget] preset`` or by ``optdesign run --budget``
(which wins); the record names it (``provenance.json`` and the first lines of
``summary.md``).
"""

from __future__ import annotations

from dataclasses import replace

from optdesign.errors import InputError

#: The presets, in increasing size.
PRESETS = ("quick", "default", "thorough")

#: ``quick``: table → key → cap. The nested starts: 12 uniform starts find the main basins
#: of a 7-variable design space often enough for a first look (the paper uses 64); the
#: lifted NLP from the best 2 of the first 6 minima, 3 re-branching rounds; 3 hopping
#: generations of 4 perturbations per elite; the exact judge from 2 starts of 120 designs
#: and one narrower search of 120 (with fewer, the UR5's search ended on a design that
#: fails a target), on a 12-value grid of the 7th joint with 8 candidates checked per
#: point (the UR5+1's judge cost the same as with 16 values and 12 checks), and its final
#: choice of configurations on a 181-value grid (2° apart); one relaxation run of 48
#: designs per search for a robot left unbuildable.
QUICK_CAPS = {
    "multistart": {"starts": 12},
    "lifted": {"starts": 2, "from_starts": 6, "rounds": 3},
    "hopping": {"generations": 3, "patience": 2, "per_elite": 4, "coordinate_moves": 2,
                "chains": 1},
    "exact": {"starts": 2, "evaluations": 120, "restarts": 1, "restart_evaluations": 120,
              "grid_points": 12, "checks": 8, "final_grid_points": 181,
              "final_bisections": 20},
    "relaxation": {"seeds": 1, "evaluations": 48, "optimise_evaluations": 40},
    "descent": {"cma_evaluations": 500, "swap_solves": 4, "kick_passes": 1,
                "settle_solves": 2},
}

#: ``thorough``: table → keys doubled.
THOROUGH_DOUBLED = {
    "multistart": ("starts",),
    "lifted": ("starts", "from_starts"),
    "hopping": ("generations", "patience"),
    "exact": ("starts", "evaluations", "restart_evaluations"),
    "descent": ("cma_evaluations",),
}


def _quick(settings, caps: dict[str, int]):
    return replace(settings, **{k: min(getattr(settings, k), v) for k, v in caps.items()})


def _thorough(settings, keys: tuple[str, ...]):
    return replace(settings, **{k: 2 * getattr(settings, k) for k in keys})


def apply_budget(study, preset: str):
    """The study with the settings of ``preset`` (module docstring); ``study.budget`` names it.

    Args:
        study: A study as its file gives it (:func:`~optdesign.study.config.load_study`).
        preset: One of :data:`PRESETS`.

    Raises:
        InputError: ``preset`` is not one of :data:`PRESETS`.
    """
    if preset not in PRESETS:
        raise InputError(f"budget preset must be one of {list(PRESETS)}, got {preset!r}")
    if preset == "default":
        return study.with_overrides(budget=preset)
    if preset == "quick":
        change, table = _quick, QUICK_CAPS
    else:
        change, table = _thorough, THOROUGH_DOUBLED
    kw = {name: change(getattr(study, name), table[name]) for name in table}
    kw["hopping_robots"] = {r: change(h, table["hopping"])
                            for r, h in study.hopping_robots.items()}
    return study.with_overrides(budget=preset, **kw)


def budget_settings(study) -> dict[str, dict[str, int]]:
    """The settings a preset touches, as the study now has them (for the record)."""
    keys = {name: sorted(set(QUICK_CAPS.get(name, {})) | set(THOROUGH_DOUBLED.get(name, ())))
            for name in (*QUICK_CAPS, *THOROUGH_DOUBLED)}
    return {name: {k: getattr(getattr(study, name), k) for k in ks} for name, ks in keys.items()}
