"""``optdesign bench sim``: the 8-DoF controller + plant loop of the torque family at 1 kHz.

Workload: the ``examination`` scenario (``studies/sim/examination.toml``): the chosen
design on its axis, the fully redundant Cartesian compliance with null-space stabilisation
(compiled law), the integral force loop and the skin contact at every window — contact
included — for the scenario's whole reference (≈ 58 s simulated). The process is pinned to
one core. Target: ≥ 30× faster than real time.

References, in the same run on the same plant (median of the repeats, µs per 1 ms step):

* *plain loop*: per step Pinocchio RNEA + the frame Jacobian + one ``mj_step`` (the scale
  a 1 kHz loop is judged against: about 31 µs, 32× real time), no control law, no contact,
  no recording;
* *mj_step alone*: the physics' own cost, the limit of any controller in this loop.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

TARGET_REALTIME = 30.0


def add_arguments(p) -> None:
    """Options: ``--repeats``, ``--core``."""
    p.add_argument("--repeats", type=int, default=3, help="repeats (median reported)")
    p.add_argument("--core", type=int, default=0, help="CPU core to pin the process to")


def _plain_loop(setup, steps: int) -> float:
    import mujoco
    import pinocchio as pin

    m, d = setup.plant.model, setup.plant.data
    pm, pd = setup.model.model, setup.model.data
    setup.plant.reset(setup.q0)
    zero = np.zeros(pm.nv)
    t0 = time.perf_counter()
    for _ in range(steps):
        q, dq = d.qpos.copy(), d.qvel.copy()
        tau = pin.rnea(pm, pd, q, dq, zero)
        pin.computeFrameJacobian(pm, pd, q, setup.model.frame, pin.LOCAL_WORLD_ALIGNED)
        d.ctrl[:] = tau
        mujoco.mj_step(m, d)
    return (time.perf_counter() - t0) / steps


def _mj_alone(setup, steps: int) -> float:
    import mujoco

    m, d = setup.plant.model, setup.plant.data
    setup.plant.reset(setup.q0)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return (time.perf_counter() - t0) / steps


def run(args) -> int:
    """Run the benchmark; write ``sim.md`` / ``sim.json`` into ``args.out``."""
    import tempfile

    from optdesign.sim.scenario import load_scenario
    from optdesign.sim.torque.runner import Setup
    from optdesign.sim.torque.simulate import run as simulate

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.core})
    scenario = load_scenario("examination")
    with tempfile.TemporaryDirectory() as tmp:
        setup = Setup(scenario, Path(tmp))
        case = scenario.cases[0]
        steps = setup.reference.steps
        if args.quick:
            from optdesign.sim.torque.references import Reference

            r = setup.reference
            k = min(steps, 5000)
            setup.reference = Reference(r.dt, r.p[:k], r.R[:k], r.v[:k], r.q_ref[:k], r.f_d[:k])
            steps = k
        simulate(setup.plant, setup.model, setup.controller(case), setup.reference,
                 setup.q0)  # warm-up (compiled kernels)
        loop, plain, alone, contact = [], [], [], []
        for _ in range(max(1, args.repeats)):
            t0 = time.perf_counter()
            tr = simulate(setup.plant, setup.model, setup.controller(case), setup.reference,
                          setup.q0)
            loop.append((time.perf_counter() - t0) / steps)
            contact.append(float((np.abs(tr.f_contact).sum(axis=1) > 0).mean()))
            plain.append(_plain_loop(setup, steps))
            alone.append(_mj_alone(setup, steps))
    med = {k: statistics.median(v) for k, v in (("loop", loop), ("plain", plain),
                                                 ("mj_step", alone))}
    dt = scenario.timestep
    realtime = {k: dt / v for k, v in med.items()}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = {
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "machine": {"cpu": platform.processor() or platform.machine(),
                    "cores": os.cpu_count(), "pinned_core": args.core},
        "workload": {"scenario": "examination", "steps": steps, "timestep_s": dt,
                     "contact_fraction": statistics.median(contact), "quick": bool(args.quick)},
        "us_per_step": {k: [x * 1e6 for x in v] for k, v in (("loop", loop), ("plain", plain),
                                                              ("mj_step", alone))},
        "median_us_per_step": {k: v * 1e6 for k, v in med.items()},
        "realtime_factor": realtime, "target_realtime": TARGET_REALTIME,
        "meets_target": realtime["loop"] >= TARGET_REALTIME,
        "ratio_loop_to_plain": med["loop"] / med["plain"],
    }
    (out / "sim.json").write_text(json.dumps(result, indent=1) + "\n")
    verdict = "meets" if result["meets_target"] else "does NOT meet"
    md = [
        "# `optdesign bench sim` — the 8-DoF controller + plant loop at 1 kHz", "",
        f"Produced by `optdesign bench sim{' --quick' if args.quick else ''}` on "
        f"{result['date']}, pinned to core {args.core} of {os.cpu_count()}; median of "
        f"{len(loop)} repeats. Workload: the `examination` scenario ({steps} steps of "
        f"{dt * 1e3:g} ms, skin contact in {100 * result['workload']['contact_fraction']:.0f} %"
        " of them), fully redundant compliance + null space + force loop, every step recorded.",
        "", "| loop | µs per step (median) | × real time |", "|---|---|---|",
        f"| ours: controller (Pinocchio model) + MuJoCo plant + skin contact | "
        f"{med['loop'] * 1e6:.1f} | {realtime['loop']:.1f} |",
        f"| reference: plain loop, RNEA + Jacobian + mj_step, no law, no contact | "
        f"{med['plain'] * 1e6:.1f} | {realtime['plain']:.1f} |",
        f"| reference: mj_step alone | {med['mj_step'] * 1e6:.1f} | {realtime['mj_step']:.1f} |",
        "", f"Target ≥ {TARGET_REALTIME:g}× real time on one core: ours "
        f"{realtime['loop']:.1f}× — {verdict} the target; ours costs "
        f"{result['ratio_loop_to_plain']:.2f}× the plain loop.", ""]
    (out / "sim.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0
