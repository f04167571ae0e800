"""The certificate of a study's buildable optima, per robot: for ``report`` and ``check``.

A study with the collision-free requirement (``[clearance]``) whose records were chosen by
the exact judge (``exact`` among its methods) is certified by
:func:`optdesign.optimize.exact_certificate.certify_buildable`: at every target, no
κ-feasible closed-form candidate (every branch; for 7-joint chains the ``[exact]`` final grid
of the 7th joint with its κ̃ boundaries bisected) that passes the exact mesh requirement, and
the lift off the skin the judge requires of its final design, has a lower μ̃ than the
stored configuration. Studies without it keep the closed-form certification stored in
each record (``certification``: no mesh requirement to pass).

The certificate takes minutes per robot (every rival is checked on the meshes), so a
results folder keeps it in ``certificate.json`` (:func:`folder_certificates`), each robot's
beside the M and design it certifies: ``optdesign report`` computes it again only for a
record that changed. ``optdesign check --certificate`` always computes it afresh.
"""

from __future__ import annotations

import json
from pathlib import Path

from optdesign.collision.settings import DEFAULT_LIFT
from optdesign.errors import InputError
from optdesign.study.config import Study


def applies(study: Study) -> bool:
    """Whether the study's records get the mesh certificate (clearance and exact judge)."""
    return study.clearance is not None and "exact" in study.methods


def robot_certificate(study: Study, robot: str, record: dict) -> dict | None:
    """The mesh certificate of one robot's record (JSON form), or None.

    None when the study does not apply (:func:`applies`) or the chain has no closed form.
    """
    if not applies(study):
        return None
    from optdesign.optimize.exact_certificate import certify_buildable
    from optdesign.study.problem import design_problem

    try:
        cert = certify_buildable(design_problem(study, robot), record, study.clearance,
                                 grid_points=study.exact.final_grid_points,
                                 bisections=study.exact.final_bisections, lift=DEFAULT_LIFT)
    except InputError:
        return None
    return cert.as_record()


def certificates(study: Study, records: dict[str, dict]) -> dict[str, dict | None]:
    """:func:`robot_certificate` of every robot of ``records``."""
    return {name: robot_certificate(study, name, rec) for name, rec in records.items()}


#: The file of a results folder that keeps the certificates.
FILE = "certificate.json"


def _of(record: dict) -> dict:
    """What a certificate certifies: the record's M and design."""
    return {"M": record["M"], "design": record["design"]}


def folder_certificates(study: Study, records: dict[str, dict], folder: Path
                        ) -> dict[str, dict | None]:
    """The certificates of a results folder's records, kept in ``folder/certificate.json``.

    A robot's kept certificate is used when it certifies the record's M and design, else it
    is computed again (:func:`robot_certificate`) and the file rewritten. An empty dict
    when the study does not apply.
    """
    if not applies(study):
        return {}
    path = Path(folder) / FILE
    try:
        kept = json.loads(path.read_text())["robots"]
    except (OSError, ValueError, KeyError, TypeError):
        kept = {}
    out, changed = {}, False
    for name, rec in records.items():
        k = kept.get(name)
        if isinstance(k, dict) and k.get("of") == json.loads(json.dumps(_of(rec))):
            out[name] = k["certificate"]
            continue
        out[name] = robot_certificate(study, name, rec)
        kept[name] = {"of": _of(rec), "certificate": out[name]}
        changed = True
    if changed or not path.exists():
        path.write_text(json.dumps({"study": study.name, "robots": kept}, indent=1) + "\n")
    return out


def verdict(name: str, cert: dict | None) -> str:
    """One line: the robot's points certified, and the failing points with their rivals."""
    if cert is None:
        return f"{name}: no closed form, no mesh certificate"
    bad = [p for p in cert["points"] if not p["certified"]]
    line = (f"{name}: {cert['points_certified']}/{len(cert['points'])} points certified, "
            f"{cert['candidates_checked']} candidates checked on the meshes, "
            f"{cert['wall_time']:.0f} s")
    if bad:
        line += "; not certified: " + "; ".join(_failing(p) for p in bad)
    return line


def check_folder(folder: Path) -> dict[str, dict | None]:
    """The certificates of a results folder's records, computed afresh (not kept).

    An empty dict when its study (``folder/study.toml``) does not apply.
    """
    from optdesign.results_format import read_json, record_candidates
    from optdesign.study.config import load_study

    study = load_study(Path(folder) / "study.toml", recorded=True)
    if not applies(study):
        return {}
    records = {}
    for p in record_candidates(Path(folder)):
        rec = read_json(p)
        records[rec["robot"]] = rec
    return certificates(study, records)


def _failing(p: dict) -> str:
    if p["best_rival_mu"] is not None:
        return (f"{p['name']} a buildable μ̃ {p['best_rival_mu']:.4g} below the stored "
                f"{_mu(p['mu_stored'])}")
    return f"{p['name']} the stored configuration fails the requirement"


def markdown(certs: dict[str, dict | None]) -> list[str]:
    """The summary's section: one row per robot, each failing point with its best rival."""
    if not any(certs.values()):
        return []
    grid = next((c["grid_points"] for c in certs.values() if c and c["grid_points"]), None)
    L = ["", "## Certificate of the buildable configurations", "",
         "At every target, every κ-feasible closed-form IK candidate (every branch"
         + (f"; for 7-joint chains {grid} values of the 7th joint with every change of "
            "feasibility bisected onto κ̃" if grid else "")
         + ") with a lower μ̃ than the stored configuration is checked on the FCL meshes "
         "against the clearance requirement and the lift off the skin (the exact judge's "
         "rules), best first. A point is certified when its stored configuration passes "
         "and none of them does; a lower candidate that passes is the point's best rival, "
         "and a failure of the certificate (`optdesign.optimize.exact_certificate`). M with "
         "the best rivals: M at the same design with each failing point's best rival in "
         "place of its stored configuration.", "",
         "| robot | points certified | candidates checked | best rival's μ̃ (stored μ̃) | "
         "M [1e-4] stored → with the best rivals | wall [s] (CPU) |",
         "|---|---|---|---|---|---|"]
    for name, c in certs.items():
        if c is None:
            L.append(f"| {name} | no closed form | – | – | – | – |")
            continue
        Ms, Mr = c.get("M_stored"), c.get("M_best_rivals")
        Mtxt = "–" if Ms is None else f"{_m4(Ms)} → {_m4(Mr)}"
        cpu = f" ({c['cpu_time']:.0f})" if c.get("cpu_time") is not None else ""
        bad = [p for p in c["points"] if not p["certified"]]
        rivals = "; ".join(
            f"**{p['name']}** {p['best_rival_mu']:.4g} ({_mu(p['mu_stored'])})"
            if p["best_rival_mu"] is not None else f"**{p['name']}** stored configuration fails"
            for p in bad) or "none lower"
        L.append(f"| {name} | {c['points_certified']}/{len(c['points'])} | "
                 f"{c['candidates_checked']} | {rivals} | {Mtxt} | "
                 f"{c['wall_time']:.0f}{cpu} |")
    return L


def _m4(M: float) -> str:
    """M in 1e-4, or in full where a penalty (a point without a configuration) is in it."""
    return f"{M * 1e4:.4f}" if M < 1.0 else f"{M:.4g} (penalised)"


def _mu(v) -> str:
    return "none stored" if v is None else f"{v:.4g}"
