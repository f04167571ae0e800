"""``optdesign bench sim``: the torque family's controller + plant loop at 1 kHz, per robot.

Workload: each robot's examination scenario (``studies/sim/examination.toml`` for the Panda
on its axis, ``examination_panda.toml`` on its fixed base, ``examination_ur5.toml``,
``examination_ur5p1.toml``): the chosen design, the
fully redundant Cartesian compliance (compiled law), the explicit force loop, the skin
contact and MuJoCo's link contacts with chest and table, for the scenario's whole reference.
The process is pinned to one core. Target: every examination ≥ 30× faster than real time.

Measured per robot: the set-up (export, transitions, reference; not part of the loop), the
first run's extra time over a warm run (loading or compiling the compiled kernels, reported
and excluded), and per warm run the simulated time over the loop's wall time and over its
process CPU time. The machine is shared: the CPU figure is what the loop costs whatever the
other processes do, the wall figure what it took here (the load average is recorded). The
verdict uses the CPU figure. References on the same plant (µs per 1 ms step): a *plain
loop* (Pinocchio RNEA + the frame Jacobian + one ``mj_step``, no law, no contact, no
recording) and *mj_step alone* (the physics' own cost, contacts on).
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

#: The examination scenario of each robot.
SCENARIOS = {"panda_axis": "examination", "panda": "examination_panda",
             "ur5": "examination_ur5", "ur5p1": "examination_ur5p1"}


def add_arguments(p) -> None:
    """Options: ``--repeats``, ``--core``, ``--robots``."""
    p.add_argument("--repeats", type=int, default=3, help="warm repeats (median reported)")
    p.add_argument("--core", type=int, default=0, help="CPU core to pin the process to")
    p.add_argument("--robots", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS),
                   help="robots whose examination is timed")


def _plain_loop(setup, steps: int) -> float:
    import mujoco
    import pinocchio as pin

    m, d = setup.plant.model, setup.plant.data
    pm, pd = setup.model.model, setup.model.data
    setup.plant.reset(setup.q0)
    zero = np.zeros(pm.nv)
    t0 = time.process_time()
    for _ in range(steps):
        q, dq = d.qpos.copy(), d.qvel.copy()
        tau = pin.rnea(pm, pd, q, dq, zero)
        pin.computeFrameJacobian(pm, pd, q, setup.model.frame, pin.LOCAL_WORLD_ALIGNED)
        d.ctrl[:] = tau
        mujoco.mj_step(m, d)
    return (time.process_time() - t0) / steps


def _mj_alone(setup, steps: int) -> float:
    import mujoco

    m, d = setup.plant.model, setup.plant.data
    setup.plant.reset(setup.q0)
    t0 = time.process_time()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return (time.process_time() - t0) / steps


def _timed(simulate, setup, case):
    w0, c0 = time.perf_counter(), time.process_time()
    tr = simulate(setup.plant, setup.model, setup.controller(case), setup.reference, setup.q0)
    return time.perf_counter() - w0, time.process_time() - c0, tr


def bench_robot(robot: str, repeats: int, quick: bool) -> dict:
    """Time one robot's examination (module docstring)."""
    import tempfile

    from optdesign.sim.scenario import load_scenario
    from optdesign.sim.torque.references import Reference
    from optdesign.sim.torque.runner import Setup
    from optdesign.sim.torque.simulate import run as simulate

    scenario = load_scenario(SCENARIOS[robot])
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        setup = Setup(scenario, Path(tmp) / scenario.name)  # meshes: tmp/meshes
        setup_s = time.perf_counter() - t0
        case = scenario.cases[0]
        steps = setup.reference.steps
        if quick:
            r = setup.reference
            steps = min(steps, 5000)
            setup.reference = Reference(r.dt, r.p[:steps], r.R[:steps], r.v[:steps],
                                        r.q_ref[:steps], r.f_d[:steps])
        first_wall, _, _ = _timed(simulate, setup, case)
        wall, cpu, contact, links = [], [], [], []
        for _ in range(max(1, repeats)):
            w, c, tr = _timed(simulate, setup, case)
            wall.append(w)
            cpu.append(c)
            contact.append(float((np.abs(tr.f_contact).sum(axis=1) > 0).mean()))
            links.append(int(sum(e["steps"] for e in (tr.contacts or {}).values())))
        plain = _plain_loop(setup, min(steps, 20000))
        alone = _mj_alone(setup, min(steps, 20000))
    sim_s = steps * scenario.timestep
    w, c = statistics.median(wall), statistics.median(cpu)
    return {"scenario": scenario.name, "steps": steps, "simulated_s": sim_s,
            "joints": int(setup.model.nq), "setup_s": setup_s,
            "first_run_extra_s": max(0.0, first_wall - min(wall)),
            "loop_wall_s": wall, "loop_cpu_s": cpu,
            "realtime_wall": sim_s / w, "realtime_cpu": sim_s / c,
            "us_per_step_cpu": {"loop": 1e6 * c / steps, "plain": 1e6 * plain,
                                "mj_step": 1e6 * alone},
            "skin_contact_fraction": statistics.median(contact),
            "link_contact_steps": max(links),
            "meets_target": sim_s / c >= TARGET_REALTIME}


def run(args) -> int:
    """Run the benchmark; write ``sim.md`` / ``sim.json`` into ``args.out``."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.core})
    rows = {r: bench_robot(r, args.repeats, bool(args.quick)) for r in args.robots}
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = {"date": datetime.datetime.now().isoformat(timespec="seconds"),
              "machine": {"cpu": platform.processor() or platform.machine(),
                          "cores": os.cpu_count(), "pinned_core": args.core,
                          "load_average": list(load) if load else None},
              "quick": bool(args.quick), "repeats": args.repeats,
              "target_realtime": TARGET_REALTIME, "robots": rows,
              "meets_target": all(r["meets_target"] for r in rows.values())}
    (out / "sim.json").write_text(json.dumps(result, indent=1) + "\n")
    md = ["# `optdesign bench sim` — each robot's examination, controller + plant at 1 kHz",
          "", f"Produced by `optdesign bench sim{' --quick' if args.quick else ''}` on "
          f"{result['date']}, pinned to core {args.core} of {os.cpu_count()}, median of "
          f"{args.repeats} warm runs; load average "
          + (", ".join(f"{x:.1f}" for x in load) if load else "unknown")
          + " (a shared machine: the verdict uses the loop's process CPU time). Workload: "
          "the examination scenario of each robot — fully redundant compliance, explicit "
          "force loop, skin contact, MuJoCo's link contacts with chest and table on, every "
          "step recorded.", "",
          "| robot | scenario | joints | simulated [s] | set-up [s] | first-run extra [s] | "
          "loop CPU [s] | × real time (CPU) | loop wall [s] | × real time (wall) | "
          "µs/step loop · plain · mj_step (CPU) | link contact steps |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        u = r["us_per_step_cpu"]
        md.append(f"| {name} | `{r['scenario']}` | {r['joints']} | {r['simulated_s']:.1f} | "
                  f"{r['setup_s']:.1f} | {r['first_run_extra_s']:.1f} | "
                  f"{statistics.median(r['loop_cpu_s']):.2f} | {r['realtime_cpu']:.1f} | "
                  f"{statistics.median(r['loop_wall_s']):.2f} | {r['realtime_wall']:.1f} | "
                  f"{u['loop']:.1f} · {u['plain']:.1f} · {u['mj_step']:.1f} | "
                  f"{r['link_contact_steps']} |")
    verdict = "meets" if result["meets_target"] else "does NOT meet"
    md += ["", f"Target ≥ {TARGET_REALTIME:g}× real time for every examination (simulated "
           "time over the loop's CPU time; set-up and the first run's kernel loading "
           f"excluded, reported above): {verdict} the target.", ""]
    (out / "sim.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0
