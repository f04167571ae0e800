"""κ̃ sensitivity of stored optima: each stored design re-evaluated under other κ̃."""

from __future__ import annotations

from pathlib import Path

#: κ̃ values of the sensitivity table written with every run.
DEFAULT_KAPPAS = (30.0, 45.0, 60.0, 90.0, 120.0, 1e9)


def write_sensitivity(folder: Path, kappas, command_line: str) -> str:
    """Write ``kappa_sensitivity.md``: stored optima re-evaluated under other κ̃."""
    import numpy as np

    from optdesign.results_format import read_study_record, record_path
    from optdesign.study.config import load_study
    from optdesign.study.evaluator import NestedEvaluator

    folder = Path(folder)
    study = load_study(folder / "study.toml", recorded=True)
    lines = ["# κ̃ sensitivity of the stored optima", "",
             f"Produced by `{command_line}`: each robot's stored design "
             "is re-evaluated by the nested evaluator (paper seeds plus the stored joints) with "
             "another κ̃. The design is not re-optimised, so this shows how much of M rests on "
             "points near the κ bound.", "",
             "| robot | " + " | ".join(f"κ̃ = {k:g}" for k in kappas) + " |",
             "|---|" + "---|" * len(kappas)]
    # a run restricted by --robots stores only its robots' records
    for name in [n for n in study.robots if record_path(folder, n).exists()]:
        rec = read_study_record(record_path(folder, name))
        q = np.array([p["q"] for p in rec["points"] if p["feasible"]], dtype=float)
        cells = []
        for k in kappas:
            ev = NestedEvaluator(study.with_overrides(kappa_max={name: k}), name)
            e = ev.evaluate(ev.vector(rec["design"]), extra_seeds=q if len(q) else None)
            n = int(e.feasible.sum())
            cells.append(f"{e.M * 1e4:.4g}e-4" if n == 21 else f"{n}/21 feasible")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    (folder / "kappa_sensitivity.md").write_text(text)
    return text
