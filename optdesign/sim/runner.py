"""``optdesign simulate SCENARIO``: run every case of a scenario and write its results.

The scenario's family (:mod:`.families`) simulates the cases and writes their trajectories;
this runner writes ``metrics.json`` and ``provenance.json`` (:mod:`.results`), then lets the
family draw its figures and ``report.md`` from the metrics.
"""

from __future__ import annotations

from pathlib import Path

from optdesign.sim.families import families
from optdesign.sim.results import results_dir, write_json
from optdesign.sim.scenario import Scenario, load_scenario


def run_scenario(scenario: Scenario | str | Path, out_dir: str | Path | None = None,
                 progress: bool = False) -> dict:
    """Simulate every case of a scenario and write its results folder.

    Args:
        scenario: A loaded :class:`~.scenario.Scenario`, a name of ``studies/sim/`` or a path.
        out_dir: The results folder; default ``results/sim/<scenario>/``.
        progress: Show the progress of each case.

    Returns:
        The metrics (also in ``metrics.json``), with the list ``claims``.
    """
    from optdesign.results_format.provenance import FILE, provenance

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    out = Path(out_dir) if out_dir is not None else results_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    outcome = families()[sc.family].run(sc, out, progress)
    write_json(out / "metrics.json", outcome.metrics)
    write_json(out / FILE, provenance(Path(sc.path).read_text(), seed=None,
                                      command=f"optdesign simulate {sc.name}"))
    outcome.finish()
    return outcome.metrics
