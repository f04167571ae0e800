"""Model commands: ``optdesign robots``, ``optdesign kappa``, ``optdesign patient``."""

from __future__ import annotations

import argparse
import math

from optdesign.cli.arguments import Command, int_in


# --- optdesign robots ------------------------------------------------------------------
def _robot_names() -> list[str]:
    """Every robot name: the current folder's ``robots/`` and the shipped ones."""
    from optdesign.config import search_dirs

    return sorted({p.stem for d in search_dirs("robots") for p in d.glob("*.toml")})


def _robots_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("names", nargs="*", help="robot names or TOML paths (default: all)")


def _robots(args) -> int:
    from optdesign.robots import read_chain_spec

    names = args.names or _robot_names()
    for name in names:
        s = read_chain_spec(name)
        print(f"## {s.name}: {s.title}")
        kind = (f"from the URDF {s.urdf.path.name} ({s.urdf.base_link} → "
                f"{s.urdf.flange_link})" if s.urdf is not None else f"{s.convention} DH")
        print(f"DoF {s.nq}, {kind}, design variables {list(s.design_names)}, "
              f"κ̃ = {s.kappa_max:g} (L = {s.length_scale:g} m)")
        print(f"source: {s.source}")
        dh = s.urdf is None
        print("| joint | type | " + ("a [m] | α [deg] | d [m] | θ_off [deg] | " if dh else "")
              + "limits | effort |")
        print("|---|---|" + ("---|---|---|---|" if dh else "") + "---|---|")
        for j in s.joints:
            if j.type == "revolute":
                lim = f"[{math.degrees(j.lower):.0f}, {math.degrees(j.upper):.0f}] deg"
                eff = f"{j.effort:g} Nm"
            else:
                lim = f"[{j.lower:.3f}, {j.upper:.3f}] m"
                eff = f"{j.effort:g} N"
            rows = (f"{_fmt(j.a)} | {math.degrees(j.alpha):.1f} | {_fmt(j.d)} | "
                    f"{math.degrees(j.theta):.1f} | " if dh else "")
            print(f"| {j.name} | {j.type} | {rows}{lim} | {eff} |")
        print()
    return 0


# --- optdesign kappa -------------------------------------------------------------------
def _kappa_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("names", nargs="*", help="robot names or TOML paths (default: all)")
    p.add_argument("--samples", type=int_in(1, 1_000_000), default=2000,
                   help="random configurations (at most 10⁶)")
    p.add_argument("--seed", type=int_in(0, 2**32 - 1), default=0)


def _kappa(args) -> int:
    import numpy as np

    from optdesign.index import condition_number
    from optdesign.robots import load_robot

    names = args.names or _robot_names()
    degs = (20, 10, 5, 2, 1)
    print(f"Median κ of {args.samples} random configurations (seed {args.seed}) with the "
          "approach joint set to θ from its singular zero; L from each robot file.")
    print("| robot | joint | κ̃ | random q | " + " | ".join(f"{d}°" for d in degs) + " |")
    print("|---|---|---|---|" + "---|" * len(degs))
    for name in names:
        r = load_robot(name)
        Q = r.random_configurations(args.samples, np.random.default_rng(args.seed))
        med = [float(np.median([condition_number(r.jacobian(q), r.length_scale) for q in Q]))]
        j = r.spec.approach_joint
        for d in degs:
            if j is None:
                med.append(float("nan"))
                continue
            Qd = Q.copy()
            Qd[:, j - 1] = np.radians(d)
            med.append(float(np.median([condition_number(r.jacobian(q), r.length_scale)
                                        for q in Qd])))
        print(f"| {name} | {j or '–'} | {r.kappa_max:g} | " + " | ".join(f"{m:.0f}" for m in med)
              + " |")
    return 0


# --- optdesign patient -----------------------------------------------------------------
def _patient_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", nargs="?", default="average", help="patient name or TOML path")
    p.add_argument("--plot", metavar="OUT.png", help="write the Figure-2-style plot here")


def _patient(args) -> int:
    from optdesign.patient import load_patient
    from optdesign.patient.plot import patient_table, plot_patient

    patient = load_patient(args.file)
    print(patient_table(patient))
    if args.plot:
        plot_patient(patient, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _fmt(v) -> str:
    return v if isinstance(v, str) else f"{v:.4f}"


COMMANDS = (
    Command("robots", "table of the robot chains: DoF, convention, limits, torques",
            _robots_args, _robots),
    Command("kappa", "κ along the approach to each chain's wrist singularity (how κ̃ is set)",
            _kappa_args, _kappa),
    Command("patient", "the patient model: points, windows, λ; optional plot",
            _patient_args, _patient),
)
