"""Metrics of a scenario's runs and the verdicts on paper 000's claims.

Every number and finding of paper 000's text that a scenario can check becomes a claim
``{"claim", "paper", "ours", "verdict", "why"}``; the criterion of each verdict is stated in
its ``why``. Errors are of the probe frame at C against the reference ``x_des`` (position
error per world axis; the maximum over the run and the RMS).
"""

from __future__ import annotations

import math

import numpy as np

from optdesign.kinematics.rotations import quaternion_matrices
from optdesign.sim.claims import claim
from optdesign.sim.torque import laws

#: Paper 000 §3.3: errors of the 0.8 m line in the fully redundant mode [m].
PAPER_LINE_ERRORS = {"x": 1.6e-5, "y": 1.39e-4, "z": 2.9e-5}


def _errors(tr) -> dict:
    e = tr.x[:, :3] - tr.x_des[:, :3]
    return {"max_abs": np.abs(e).max(axis=0).tolist(), "rms": np.sqrt((e**2).mean(0)).tolist(),
            "final": e[-1].tolist()}


def _manipulability(model, Q: np.ndarray, every: int) -> tuple[np.ndarray, np.ndarray]:
    idx = np.arange(0, len(Q), every)
    w8 = np.array([laws.yoshikawa(model.jacobian(q)) for q in Q[idx]])
    w7 = np.array([laws.yoshikawa(model.jacobian(q)[:, 1:]) for q in Q[idx]])
    return idx, np.vstack([w8, w7])


def _peak_torque(tr, effort) -> list[float]:
    return (np.abs(tr.tau).max(axis=0) / effort).tolist()


def evaluate(setup, runs: dict) -> dict:
    """The metrics and claims of the runs ``{case: (Case, Trajectory, wall)}``."""
    return globals()[f"_{setup.scenario.kind}"](setup, runs)


def _line(setup, runs) -> dict:
    model, sc = setup.model, setup.scenario
    r = sc.reference
    cases, claims = {}, []
    for name, (case, tr, _) in runs.items():
        idx, w = _manipulability(model, tr.q, 100)
        m = {"mode": case.mode, "errors": _errors(tr), "axis_travel": float(tr.q[-1, 0] -
                                                                             tr.q[0, 0]),
             "axis_speed_max": float(np.abs(tr.dq[:, 0]).max()),
             "peak_torque_fraction": _peak_torque(tr, model.effort),
             "manipulability": {"t": tr.t[idx].tolist(), "platform": w[0].tolist(),
                                "arm": w[1].tolist()}}
        if case.mode == "decoupled":
            y_rel = tr.x[:, 1] - tr.q[:, 0]
            moving = np.abs(tr.q[:, 0] - tr.q[0, 0]) > 1e-3
            m["axis_start_s"] = float(tr.t[np.argmax(moving)]) if moving.any() else None
            m["arm_y_at_axis_start"] = float(y_rel[np.argmax(moving)]) if moving.any() else None
            m["arm_y_max"] = float(np.abs(y_rel - y_rel[0]).max())
        cases[name] = m
    main_name, (main_case, tr, _) = next(iter(runs.items()))
    m = cases[main_name]
    speed = np.abs(setup.reference.v[:, :3]).max(axis=0)
    lag = (sc.K_d[:3] * speed / sc.K_p[:3]).tolist()
    final_err = float(np.abs(m["errors"]["final"]).max())
    if main_case.mode == "redundant":
        ours = {k: m["errors"]["max_abs"][i] for i, k in enumerate("xyz")}
        ok = all(ours[k] <= 3 * PAPER_LINE_ERRORS[k] for k in "xyz")
        claims.append(claim(
            "errors between desired and performed line remain low (x, y, z) [m]",
            PAPER_LINE_ERRORS, {"max_abs": ours, "rms": dict(zip("xyz", m["errors"]["rms"],
                                                                  strict=True))}, ok,
            "criterion: our maximum error within 3x the paper's per axis. With eq. 3 as written"
            " (damping on ẋ, not on ẋ_d − ẋ) the error during motion is the lag K_d ẋ/K_p: "
            f"at this line's peak speed {speed.max():.3f} m/s it is "
            + ", ".join(f"{k} {v:.2e}" for k, v in zip("xyz", lag, strict=True))
            + " m; the paper does not give its line's timing (a peak-speed that gives its "
            "1.39e-4 m in y would be ~1 mm/s)."
            + _variant_note(cases, runs)))
        claims.append(claim(
            "the desired trajectory is entirely executed by the platform", "yes",
            {"final_error_m": final_err, "axis_travel_m": m["axis_travel"]},
            final_err < 1e-3 and abs(m["axis_travel"]) > 0.01,
            "criterion: final position error < 1 mm with the axis taking part (> 10 mm)."))
        w8 = np.array(m["manipulability"]["platform"])
        w7 = np.array(m["manipulability"]["arm"])
        drops = float(max(0.0, (np.maximum.accumulate(w8) - w8).max() / w8.max()))
        claims.append(claim(
            "the 8-DoF platform's manipulability is always increasing along the line (Fig. 12)",
            "always increasing", {"start": float(w8[0]), "max": float(w8.max()),
                                  "end": float(w8[-1]), "largest_drop_fraction": drops},
            drops < 0.01,
            "criterion: never more than 1 % below its running maximum (sampled every 0.1 s)."))
        claims.append(claim(
            "the arm's own manipulability does not fall (Fig. 12)", "does not fall",
            {"start": float(w7[0]), "min": float(w7.min()), "end": float(w7[-1])},
            w7.min() >= 0.9 * w7[0],
            "criterion: the 7-DoF arm's sqrt(det(J Jᵀ)) stays above 90 % of its start value."))
        alone = [n for n, (c, _, _) in runs.items() if c.mode == "decoupled"
                 and (c.x_lim or 0) > r["length"]]
        if alone:
            a = cases[alone[0]]
            err = float(np.abs(a["errors"]["final"]).max())
            claims.append(claim(
                "the 0.8 m line exceeds the Panda's own workspace (arm alone cannot track it)",
                "exceeds", {"arm_alone_final_error_m": err,
                            "with_axis_final_error_m": final_err}, err > 0.05 > final_err,
                "criterion: with the axis locked the final error exceeds 50 mm; with the axis "
                "it is below 50 mm."))
            wa = np.array(a["manipulability"]["arm"])
            claims.append(claim(
                "performed by the arm alone, the manipulability would decrease to zero (the "
                "workspace limit is reached)", "decreases to zero",
                {"arm_alone_start": float(wa[0]), "arm_alone_min": float(wa.min())},
                wa.min() <= 0.2 * wa[0],
                "criterion: the arm's sqrt(det(J Jᵀ)) falls below 20 % of its start value."))
    else:
        x_lim = setup.controller(main_case).axis.x_lim
        ok_switch = m["axis_start_s"] is not None and abs(
            abs(m["arm_y_at_axis_start"] - (tr.x[0, 1] - tr.q[0, 0])) - x_lim) < 0.02
        claims.append(claim(
            "inside ±X_lim the axis holds and the arm moves; beyond, the axis moves and the "
            "arm holds its Y (§4.1, X_lim = ±0.45 m)", "switch at X_lim = 0.45 m",
            {"axis_start_s": m["axis_start_s"], "arm_y_at_axis_start_m":
             m["arm_y_at_axis_start"], "arm_y_travel_max_m": m["arm_y_max"]},
            bool(ok_switch and m["arm_y_max"] <= x_lim + 0.02),
            "criterion: the axis starts moving (> 1 mm) when the arm's Y relative to the axis "
            "is within 20 mm of X_lim, and never goes more than 20 mm beyond it."))
        vmax = setup.speed_limit
        claims.append(claim(
            "the axis moves within its imposed speed (Table 1: 10 mm/s)", vmax,
            m["axis_speed_max"], m["axis_speed_max"] <= 1.05 * vmax,
            "criterion: peak axis speed within 5 % of the limit."))
        claims.append(claim(
            "the decoupled mode completes the line", "yes (experimentally validated)",
            {"final_error_m": final_err, "axis_travel_m": m["axis_travel"]}, final_err < 1e-3,
            "criterion: final position error < 1 mm (the axis at 10 mm/s takes the 0.35 m "
            "beyond X_lim in ~35 s)."))
    return {"cases": cases, "claims": claims, "lag_prediction_m": lag,
            "peak_reference_speed_m_s": speed.tolist(), **_jsonable(setup.info)}


def _variant_note(cases, runs) -> str:
    for name, (case, _, _) in list(runs.items())[1:]:
        if case.damping == "velocity_error":
            e = cases[name]["errors"]["max_abs"]
            return (f" With damping on the velocity error (case '{name}') the maximum errors "
                    f"are x {e[0]:.2e}, y {e[1]:.2e}, z {e[2]:.2e} m.")
    return ""


def _rotation_about_axis(quats: np.ndarray, R0: np.ndarray) -> np.ndarray:
    """Unwrapped rotation angle about the start axis z_p of orientations (N, 4 w-x-y-z) [rad]."""
    E = R0.T @ quaternion_matrices(quats)
    return np.unwrap(np.arctan2(E[:, 1, 0], E[:, 0, 0]))


def rotation_angles(tr) -> tuple[np.ndarray, np.ndarray]:
    """``(φ_d, φ_r)``: desired and achieved self-rotation about the probe axis [rad]."""
    R0 = quaternion_matrices(tr.x_des[:1, 3:])[0]
    return _rotation_about_axis(tr.x_des[:, 3:], R0), _rotation_about_axis(tr.x[:, 3:], R0)


def _self_rotation(setup, runs) -> dict:
    model, sc = setup.model, setup.scenario
    r = sc.reference
    cases = {}
    lo7, hi7 = model.lower[-1], model.upper[-1]
    t_rot0, t_rot1 = r["t_start"], r["t_start"] + r["move_time"]
    for name, (case, tr, _) in runs.items():
        phi_d, phi_r = rotation_angles(tr)
        rot = (tr.t >= t_rot0) & (tr.t <= t_rot1)
        push = -tr.f_contact[:, 2]
        m = {"jla": case.jla, "K_jla": list(case.K_jla) if case.K_jla else None,
             "desired_deg": math.degrees(phi_d[-1]), "achieved_deg": math.degrees(phi_r[-1]),
             "q7_max_deg": math.degrees(tr.q[:, -1].max()),
             "q7_min_deg": math.degrees(tr.q[:, -1].min()),
             "q7_limit_deg": [math.degrees(lo7), math.degrees(hi7)],
             "push_during_rotation_N": {"mean": float(push[rot].mean()),
                                        "min": float(push[rot].min()),
                                        "max": float(push[rot].max())},
             "peak_torque_fraction": _peak_torque(tr, model.effort),
             "errors": _errors(tr), "reflex_stop_s": tr.reflex_t}
        if tr.k_jla is not None and case.jla == "adaptive":
            j = sc.jla
            lo, hi = model.lower[1:] + j["margin"], model.upper[1:] - j["margin"]
            inside = ((tr.q[:, 1:] >= lo) & (tr.q[:, 1:] <= hi)).all(axis=1)
            crossed = [k + 1 for k in range(7) if ((tr.q[:, k + 1] < lo[k]) |
                                                   (tr.q[:, k + 1] > hi[k])).any()]
            m["joints_past_threshold"] = crossed
            m["k_jla_max"] = tr.k_jla.max(axis=0).tolist()
            m["inside_fraction"] = float(inside.mean())
            m["k_jla_inside_max"] = float(tr.k_jla[inside].max()) if inside.any() else None
            m["tau_null_inside_max_Nm"] = (float(np.abs(tr.tau_null[inside]).max())
                                           if inside.any() else None)
        cases[name] = m
    claims = []
    by = {}
    for n, (c, _, _) in runs.items():  # the first case of each JLA mode at the paper's scale
        if c.jla_scale == 1.0:
            by.setdefault(c.jla, n)
    scaled = {n: cases[n]["achieved_deg"] for n, (c, _, _) in runs.items() if c.jla_scale != 1.0}
    need = math.degrees(setup.info["angle"])
    if "none" in by:
        m = cases[by["none"]]
        stalled = m["achieved_deg"] < need - 10 and m["q7_max_deg"] > math.degrees(hi7) - 2
        claims.append(claim(
            "without JLA the rotation stalls: joint 7 reaches its mechanical limit (Figs. 17-18)",
            "stalls at the limit", {"desired_deg": need, "achieved_deg": m["achieved_deg"],
                                    "q7_max_deg": m["q7_max_deg"]}, stalled,
            "criterion: achieved rotation > 10° short of the desired one, joint 7 within 2° of "
            "its limit."))
    classical = [n for n, (c, _, _) in runs.items() if c.jla == "classical"]
    if classical and "none" in by:
        base = cases[by["none"]]["achieved_deg"]
        got = {n: cases[n]["achieved_deg"] for n in classical}
        complete = {n: v >= need - 5 for n, v in got.items()}
        claims.append(claim(
            "classical constant K_JLA (Table 2) only partly helps: the rotation is still not "
            "completed (Fig. 19)", "partial", {"achieved_deg": got, "without_jla_deg": base,
                                               "desired_deg": need},
            not any(complete.values()) and max(got.values()) > base + 1,
            "criterion: no classical case within 5° of the desired rotation, and at least one "
            "case gaining > 1° over no JLA."))
    if "adaptive" in by:
        m = cases[by["adaptive"]]
        claims.append(claim(
            "adaptive K_JLA completes the self-rotation (Fig. 20)", "completed",
            {"desired_deg": need, "achieved_deg": m["achieved_deg"]},
            m["achieved_deg"] >= need - 5,
            "criterion: the achieved rotation within 5° of the desired one (the paper notes an "
            "offset at the end from the low K_p). K_JLA read as √(N m rad), applied squared to "
            "eq. 7's normalised gradient."
            + (" Sensitivity (cases with the JLA torque scaled, not the paper's values): "
               + ", ".join(f"{n} {v:.1f}°" for n, v in scaled.items()) if scaled else "")))
        claims.append(claim(
            "with adaptive JLA the weights rest at zero while the joints are inside their "
            "thresholds: no useless null-space torque (Figs. 21-22)", "zero",
            {"k_jla_inside_max": m.get("k_jla_inside_max"),
             "null_torque_inside_max_Nm": m.get("tau_null_inside_max_Nm")},
            m.get("k_jla_inside_max") in (0.0, None),
            "criterion: K_JLA = 0 at every step with all joints inside; what remains of τ_ℵ "
            "there is eq. 6's damping −D_JLA q̇ projected."))
        claims.append(claim(
            "only joints two and seven reach the joint-limit thresholds (adaptive, Fig. 21)",
            [2, 7], m.get("joints_past_threshold"), m.get("joints_past_threshold") == [2, 7],
            "criterion: the same set of joints past their thresholds."))
        p = m["push_during_rotation_N"]
        claims.append(claim(
            "the contact force is held at 12 N during the rotation (paper 001 §3.1)",
            r["force"], p, abs(p["mean"] - r["force"]) < 1 and p["min"] > r["force"] - 3,
            "criterion: mean within ±1 N of 12 N, never below 9 N (our addition: the paper's "
            "rotation is not in contact)."))
    return {"cases": cases, "claims": claims, **_jsonable(setup.info)}


#: Paper 000 §3.3's gains (the Panda on its axis; axis first in the null space).
PAPER_GAINS = {"K_p": [500.0, 200.0, 500.0, 40.0, 40.0, 40.0], "K_d": "2.2 √K_p",
               "K_p_null": [100.0, 7.0, 4.0, 4.0, 5.0, 4.0, 3.0, 4.0],
               "K_d_null": "26 √K_p,null (axis), 0.9 √K_p,null (arm)",
               "force": "none: paper 000's law is the Cartesian compliance alone"}


def press_blocks(f_d: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` step of each block of wanted force (finite ``f_d``)."""
    pressing = np.isfinite(f_d).astype(int)
    starts = np.flatnonzero(np.diff(np.r_[0, pressing]) == 1)
    ends = np.flatnonzero(np.diff(np.r_[pressing, 0]) == -1)
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def press_metrics(push: np.ndarray, dt: float, f_d: float, touch: float, band: float,
                  settle_time: float) -> dict:
    """Settling, overshoot and error of one press (``push`` over its steps) [s], [N].

    The touch is the first step with ``push ≥ touch``; the settling time is from the touch
    to the first step after which the push stays within ``f_d ± band`` to the press's end
    (None if it never does); the RMS error and the peak-to-peak are over the settled part,
    and over the last ``settle_time`` for the mean.
    """
    touched = np.flatnonzero(push >= touch)
    out = {"touch_s": None, "settling_time_s": None, "overshoot_N": None,
           "rms_error_N": None, "peak_to_peak_settled_N": None}
    last = push[-max(1, int(round(settle_time / dt))):]
    out.update(push_mean_N=float(last.mean()), push_min_N=float(last.min()),
               push_max_N=float(last.max()))
    if not len(touched):
        return out
    i_t = int(touched[0])
    outside = np.flatnonzero(np.abs(push - f_d) > band)
    i_s = int(outside[-1]) + 1 if len(outside) else 0
    i_s = max(i_s, i_t)
    out["touch_s"] = i_t * dt
    out["overshoot_N"] = float(push[i_t:].max() - f_d)
    if i_s < len(push):
        seg = push[i_s:]
        out["settling_time_s"] = (i_s - i_t) * dt
        out["rms_error_N"] = float(np.sqrt(((seg - f_d) ** 2).mean()))
        out["peak_to_peak_settled_N"] = float(seg.max() - seg.min())
    return out


def pairs_during(contacts: dict, t0: float, t1: float) -> dict[str, float]:
    """``{pair: seconds in contact within [t0, t1]}`` from :attr:`Plant.contacts`' spans."""
    out = {}
    for pair, c in contacts.items():
        s = sum(max(0.0, min(b, t1) - max(a, t0)) for a, b in c.get("spans_s", ()))
        if s > 0 or any(t0 <= a <= t1 for a, _ in c.get("spans_s", ())):
            out[pair] = round(float(s), 3)
    return out


def target_clearances(collisions: dict | None, window: str) -> dict:
    """The window's target as ``optdesign collide`` verified it: tilt and clearances.

    ``probe_tilt_deg`` (the probe axis from the skin's normal), ``bracket_clearance_mm``
    and ``arm_clearance_mm`` (FCL, bracket and links to the chest at the target
    configuration, before the press); empty without a verification.
    """
    for c in (collisions or {}).get("configurations", ()):
        if c.get("name") == window:
            return {"probe_tilt_deg": round(math.degrees(c["probe_tilt"]), 1),
                    "bracket_clearance_mm": round(1e3 * c["bracket_clearance"], 1),
                    "arm_clearance_mm": round(1e3 * c["arm_clearance"], 1)}
    return {}


def _examination(setup, runs) -> dict:
    model, sc = setup.model, setup.scenario
    r = sc.reference
    name, (case, tr, _) = next(iter(runs.items()))
    push = -tr.f_contact[:, 2]
    dt = sc.timestep
    fl = sc.force
    windows = []
    for w, (a, b) in zip(r["windows"], press_blocks(setup.reference.f_d), strict=True):
        m = press_metrics(push[a:b + 1], dt, r["force"], fl["touch_force"], r["band"],
                          r["settle_time"])
        m["window"] = w
        m["press_s"] = [a * dt, b * dt]
        if tr.link_contacts is not None:
            hit = np.flatnonzero(tr.link_contacts[a:b + 1] > 0)
            m["link_contact_steps"] = int(len(hit))
            m["push_at_first_link_contact_N"] = float(push[a + hit[0]]) if len(hit) else None
            m["link_contact_pairs"] = pairs_during(tr.contacts or {}, a * dt, b * dt)
        m.update(target_clearances(setup.collisions, w))
        m["accepted"] = bool(not m.get("link_contact_steps")
                             and m["settling_time_s"] is not None
                             and m["settling_time_s"] <= r["reach_time"]
                             and m["rms_error_N"] <= r["rms_max"]
                             and m["overshoot_N"] <= r["band"])
        windows.append(m)
    moving = ~np.isfinite(setup.reference.f_d)
    e = np.linalg.norm(tr.x[:, :3] - tr.x_des[:, :3], axis=1)
    Rd, Ra = quaternion_matrices(tr.x_des[:, 3:]), quaternion_matrices(tr.x[:, 3:])
    cos = np.clip((np.einsum("nij,nij->n", Rd, Ra) - 1) / 2, -1.0, 1.0)
    ang = np.degrees(np.arccos(cos))
    peak = _peak_torque(tr, model.effort)
    contacts = {k: {f: v for f, v in c.items() if f != "spans_s"}
                for k, c in (tr.contacts or {}).items()}  # the spans are per window above
    n_contacts = int(sum(c["steps"] for c in contacts.values()))
    touched = [w["window"] for w in windows if w.get("link_contact_steps")]
    m = {"windows": windows,
         "tracking_error_max_m": float(e[moving].max()),
         "tracking_error_rms_m": float(np.sqrt((e[moving] ** 2).mean())),
         "orientation_error_max_deg": float(ang[moving].max()),
         "orientation_error_rms_deg": float(np.sqrt((ang[moving] ** 2).mean())),
         "peak_torque_fraction": peak, "legs": setup.info.get("legs"),
         "skin_depth_at_force_mm": 1e3 * r["force"] / sc.skin.stiffness,
         "link_contacts": {"simulated": bool(sc.link_contacts), "steps": n_contacts,
                           "pairs": contacts}}
    held = all(abs(w["push_mean_N"] - r["force"]) <= 1.0 for w in windows)
    ok = [w["window"] for w in windows if w["accepted"]]
    settle = {w["window"]: w["settling_time_s"] for w in windows}
    worst_rms = max((w["rms_error_N"] if w["rms_error_N"] is not None else math.inf)
                    for w in windows)
    worst_over = max((w["overshoot_N"] if w["overshoot_N"] is not None else math.inf)
                     for w in windows)
    lim = r["torque_fraction_max"]
    claims = [
        claim("the probe is pressed with 12 N at every window (paper 001 §3.1)", r["force"],
              {w["window"]: round(w["push_mean_N"], 3) for w in windows}, held,
              f"criterion: the mean push over the last {r['settle_time']:g} s of each press "
              "within ±1 N."),
        claim("force control a sonographer accepts: at every window the push reaches "
              f"{r['force']:g} ± {r['band']:g} N within {r['reach_time']:g} s of the touch and "
              f"stays in the band, RMS error ≤ {r['rms_max']:g} N, no overshoot beyond it",
              {"settling_time_s": f"≤ {r['reach_time']:g}", "rms_error_N": f"≤ {r['rms_max']:g}",
               "overshoot_N": f"≤ {r['band']:g}"},
              {"settling_time_s": settle, "worst_rms_error_N": worst_rms,
               "worst_overshoot_N": worst_over,
               "accepted": f"{len(ok)}/{len(windows)}"}, len(ok) == len(windows),
              "criterion: per window, no link contact during the press, the settling time "
              "(touch to the last exit from the band) within the bound, the RMS error after "
              "it within the bound and the largest push minus 12 N within the band (ours, "
              "not a claim of the papers)."),
        claim("no link touches the chest or the table at any step",
              0, {"contact_steps": n_contacts, "simulated": bool(sc.link_contacts),
                  "pairs": sorted(contacts), "during_the_presses_at": touched},
              bool(sc.link_contacts) and n_contacts == 0,
              "criterion: MuJoCo's contacts on (links and bracket with chest and table, probe "
              "with table) and none at any 1 ms step." if sc.link_contacts else
              "not simulated: plant.link_contacts = false."),
        claim(f"no joint torque above {100 * lim:g} % of its limit during the examination",
              f"< {lim:g}", max(peak), max(peak) < lim,
              f"criterion: peak |τ_i| / τ_max,i below {lim:g} for every joint."),
    ]
    return {"cases": {name: m}, "claims": claims, "gains": _gains_side_by_side(sc),
            **_jsonable(setup.info)}


def _gains_side_by_side(sc) -> dict:
    """The scenario's gains beside paper 000's (its law has no force loop)."""
    kdf = (sc.K_d / np.sqrt(sc.K_p)).round(6).tolist()
    kdn = np.divide(sc.K_d_null, np.sqrt(sc.K_p_null), out=np.zeros_like(sc.K_d_null),
                    where=sc.K_p_null > 0).round(6).tolist()
    fl = dict(sc.force)
    return {"paper_000": PAPER_GAINS,
            "ours": {"K_p": sc.K_p.tolist(), "K_d_factor": kdf, "K_p_null": sc.K_p_null.tolist(),
                     "K_d_null_factor": kdn, "damping": sc.damping, "force": fl}}


def _jsonable(info: dict) -> dict:
    out = {}
    for k, v in info.items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        out[k] = v
    return out
