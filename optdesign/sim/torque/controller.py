"""The torque controllers of paper 000 for the Panda on a linear axis.

Two modes, both ``τ = Jᵀ F_task + τ_ℵ + τ_comp`` (eq. 4) with the Cartesian compliance
``F_task = K_p (x_d − x) − K_d ẋ`` (eq. 3) and τ_comp by Newton–Euler:

* ``redundant`` (§3): the full 6×8 Jacobian; the null space stabilises the joints at the
  reference ``q_ref`` (eq. 5; ``q_init`` in the paper, a moving reference along a verified
  joint path in the examination scenario).
* ``decoupled`` (§4): the arm's own 6×7 Jacobian; the axis is a separate servo, in speed
  mode within its speed limit (Table 1: 10 mm/s) or in position mode, moved by the
  manipulator/axis switching of §4.1 (:func:`.laws.switching_targets`, X_lim = ±0.45 m);
  the arm's null space carries the joint-limit avoidance of eq. 6 (none, classical
  constant K_JLA, or the adaptive K_JLA of Table 3) or, without JLA settings, eq. 5.

Force along the probe axis (paper 001 §3.1, 12 N): an explicit integral force loop on the
impedance set-point (indirect force control): while a force ``f_d`` is wanted the set-point
moves along the probe axis ``z_p`` by ``d``, ``ḋ = k_f (f_d − f)``, with ``f = −z_pᵀ F_skin``
the measured normal push (the F/T sensor's reading); when no force is wanted ``d`` relaxes
to zero with the time constant ``release_time`` (``law = "setpoint"``).

``law = "explicit"`` (the examination's): an explicit force controller along ``z_p`` on top
of the impedance, with a contact switch. While a force is wanted and the probe does not touch
(push below ``touch_force``) the set-point moves along ``z_p`` at ``approach_speed``, only as
far as needed; at the touch the loop switches to force control: along ``z_p`` the stiffness
term of eq. 3 is replaced by

    F_z = f_r + k_p (f_r − f) + k_i ∫ (f_r − f) dt − D_f ż_p,

a PI on the force error with feed-forward of the wanted force ``f_r`` — a minimum-jerk ramp
over ``ramp_time`` from the push at the touch to ``f_d`` — and the damping ``D_f`` along the
probe axis; the integral runs once the ramp is done (the feed-forward carries the ramp, so
the integral does not wind up on the ramp's lag) and is bounded by ``integral_limit``; the
other five directions keep eq. 3 (the position part projected off ``z_p``). With
``feedforward_stiffness`` k̄ > 0, ``D_f ḟ_r / k̂`` is added during the ramp: the probe's speed
the ramp needs is not damped. k̂ is the contact's secant stiffness along ``z_p`` since the
touch, ``(f − f_touch) / (z − z_touch)``, held in [k̄/8, k̄] (k̄ before the probe has moved
1 mm). A probe tilted by θ from the skin's normal meets the skin's stiffness k as about
``k cos θ (cos θ + μ sin θ)`` along its axis (0.3 k at 60°), so the ramp asks it to travel
several centimetres, which the damping alone delays by ``D_f / k̂``.
The set-point's offset ``d`` follows the probe along ``z_p`` during force control, so that
the impedance takes over without a jump when the press ends (``d`` then relaxes to zero).
Only the compiled fully redundant loop runs it (:func:`.kernels.redundant_step`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from optdesign.sim.torque import laws
from optdesign.sim.torque.kernels import (
    SINGULAR_DAMPING,
    SINGULAR_SIGMA,
    projected,
    redundant_torque,
)

MODES = ("redundant", "decoupled")
FORCE_LAWS = ("setpoint", "explicit")
JLA_MODES = ("none", "classical", "adaptive")
AXIS_MODES = ("speed", "position")


@dataclass(frozen=True)
class Gains:
    """Cartesian and null-space gains (paper 000 §3.3); vectors are diagonals."""

    K_p: np.ndarray
    K_d: np.ndarray
    K_p_null: np.ndarray
    K_d_null: np.ndarray
    damping: str = "velocity"  # eq. 3: −K_d ẋ; "velocity_error": K_d (ẋ_d − ẋ)
    #: The singularity-robust projector's (ε, λ_max) (:func:`.kernels.projected`).
    singular: tuple[float, float] = (SINGULAR_SIGMA, SINGULAR_DAMPING)


@dataclass(frozen=True)
class JointLimitAvoidance:
    """Eq. 6 in the arm's null space: ``mode`` none / classical (constant ``K``) / adaptive."""

    mode: str
    K: np.ndarray              # classical K_JLA diagonal [√(N m rad)]
    D: np.ndarray              # D_JLA [N m s/rad]
    lim_min: np.ndarray        # adaptive thresholds q_lim,min [rad]
    lim_max: np.ndarray        # q_lim,max [rad]
    k_max: np.ndarray          # weighting limit [√(N m rad)]
    units: str = "sqrt"
    scale: float = 1.0         # factor on the applied K_JLA term (sensitivity studies)


@dataclass(frozen=True)
class AxisServo:
    """The decoupled mode's axis drive (paper 000 §2.2, §4.1)."""

    mode: str = "speed"
    speed_limit: float = 0.010  # [m/s]
    x_lim: float = 0.45         # X_lim [m]
    K_v: float = 2000.0         # velocity-loop gain [N s/m]
    K_pos: float = 5.0          # position-loop gain [1/s] (speed command = K_pos (s_d − s))


@dataclass(frozen=True)
class ForceLoop:
    """Force control along the probe axis (module docstring): ``law`` and its gains."""

    k_f: float = 0.01           # setpoint law: [m/(N s)]
    release_time: float = 0.3   # [s]
    max_depth: float = 0.08     # |d| bound [m]
    law: str = "setpoint"
    k_p: float = 0.0            # explicit law: proportional gain on the force error [N/N]
    k_i: float = 0.0            # integral gain [1/s]
    damping: float = 0.0        # D_f along the probe axis [N s/m]
    ramp_time: float = 0.5      # ramp of the wanted force after the touch [s]
    touch_force: float = 1.0    # push that counts as a touch [N]
    approach_speed: float = 0.02  # set-point speed along z_p before the touch [m/s]
    integral_limit: float = 6.0   # |k_i ∫ e_f| bound (anti-windup) [N]
    feedforward_stiffness: float = 0.0  # k̂ bound of the ramp's speed feed-forward [N/m]; 0: off

    def explicit_parameters(self) -> np.ndarray:
        """``(law, k_p, k_i, D_f, ramp, touch, v_approach, integral limit, k̂)`` for the kernel."""
        return np.array([1.0 if self.law == "explicit" else 0.0, self.k_p, self.k_i,
                         self.damping, self.ramp_time, self.touch_force, self.approach_speed,
                         self.integral_limit, self.feedforward_stiffness])


@dataclass
class Controller:
    """One of the two modes (module docstring) with its settings."""

    mode: str
    gains: Gains
    lower: np.ndarray
    upper: np.ndarray
    jla: JointLimitAvoidance | None = None
    axis: AxisServo = field(default_factory=AxisServo)
    force: ForceLoop = field(default_factory=ForceLoop)
    depth: float = 0.0                      # force loop state d [m]
    last_null: np.ndarray | None = None     # τ_ℵ of the last step (for the report)
    last_k_jla: np.ndarray | None = None    # K_JLA of the last step (adaptive)

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"controller mode must be one of {list(MODES)}, got {self.mode!r}")

    def update_depth(self, f_d: float, f_meas: float, dt: float) -> float:
        """One step of the force loop (module docstring); returns the offset d [m]."""
        if f_d == f_d:  # not NaN: the force loop integrates
            d = self.depth + dt * self.force.k_f * (f_d - f_meas)
            self.depth = max(-self.force.max_depth, min(self.force.max_depth, d))
        else:
            self.depth -= dt * self.depth / self.force.release_time
        return self.depth

    def packed_gains(self) -> np.ndarray:
        """``(K_p, K_d, K_p,null, K_d,null)`` for :func:`.kernels.redundant_step`."""
        g = self.gains
        return np.concatenate([g.K_p, g.K_d, g.K_p_null, g.K_d_null]).astype(float)

    def torque(self, q: np.ndarray, dq: np.ndarray, st, p_d: np.ndarray, R_d: np.ndarray,
               v_d: np.ndarray, q_ref: np.ndarray, f_d: float, f_meas: float, dt: float
               ) -> np.ndarray:
        """Joint torques (forces for the axis) for one step.

        Args:
            q: Measured joint positions.
            dq: Measured joint velocities.
            st: The model's :class:`~.model.ModelState` at ``(q, dq)``.
            p_d: Desired position of C [m].
            R_d: Desired orientation of the probe frame.
            v_d: Desired twist (v, ω) of the probe frame at C.
            q_ref: Null-space reference (eq. 5).
            f_d: Wanted push along the probe axis [N], or NaN for none.
            f_meas: Measured push along the probe axis [N].
            dt: Control period [s].
        """
        if self.force.law != "setpoint":
            raise ValueError("the explicit force law runs in the compiled fully redundant "
                             "loop only (no joint-limit reflex, mode = \"redundant\")")
        self.update_depth(f_d, f_meas, dt)
        g = self.gains
        if self.mode == "redundant":  # compiled: the benchmarked 8-DoF loop
            tau, self.last_null = redundant_torque(
                st.J, st.p, st.R, q, dq, st.tau_comp, p_d, R_d, v_d, q_ref, g.K_p, g.K_d,
                g.K_p_null, g.K_d_null, self.depth, g.damping == "velocity_error",
                np.asarray(g.singular, dtype=float))
            return tau
        error = np.empty(6)
        error[:3] = p_d + self.depth * st.R[:, 2] - st.p
        error[3:] = laws.rotation_error(R_d, st.R)
        return self._decoupled(q, dq, st, error, p_d, v_d, q_ref)

    def _decoupled(self, q, dq, st, error, p_d, v_d, q_ref) -> np.ndarray:
        g, ax = self.gains, self.axis
        s, ds = q[0], dq[0]
        y_arm, s_des = laws.switching_targets(p_d[1], s, ax.x_lim)
        error[1] += y_arm - p_d[1]
        if ax.mode == "position":
            v_cmd = ax.K_pos * (s_des - s)
        else:
            v_cmd = max(-ax.speed_limit, min(ax.speed_limit, ax.K_pos * (s_des - s)))
        Ja = np.ascontiguousarray(st.J[:, 1:])
        qa, dqa = q[1:], dq[1:]
        xdot = Ja @ dqa + st.J[:, 0] * ds
        F = laws.task_force(g.K_p, g.K_d, error, xdot,
                            v_d if g.damping == "velocity_error" else None)
        j = self.jla
        if j is None:
            null = laws.null_stabilisation(g.K_p_null[1:], g.K_d_null[1:], q_ref[1:], qa, dqa)
        else:
            lo, hi = self.lower[1:], self.upper[1:]
            if j.mode == "adaptive":
                K = laws.adaptive_jla_gain(qa, lo, hi, j.lim_min, j.lim_max, j.k_max)
            elif j.mode == "classical":
                K = j.K
            else:
                K = np.zeros_like(qa)
            self.last_k_jla = K
            null = laws.jla_torque(np.sqrt(j.scale) * K if j.units == "sqrt" else j.scale * K,
                                   j.D, qa, dqa, lo, hi, j.units)
        tau_null = projected(Ja, null, np.asarray(g.singular, dtype=float))
        self.last_null = tau_null
        tau = np.empty_like(q)
        tau[0] = ax.K_v * (v_cmd - ds) + st.tau_comp[0]
        tau[1:] = Ja.T @ F + tau_null + st.tau_comp[1:]
        return tau
