"""Why a target point has no usable IK solution at a design: the first requirement it fails.

A point of the nested evaluation (paper 001, Algorithm 1) is feasible when one of its IK
runs converges, its condition number κ lies below κ̃ and, with a clearance requirement, its
sphere proxy clears the chest and the table. An infeasible point is given the first of
these it fails, over all of its runs:

* ``joint limit`` — no run converged, and at least one stalled at a joint limit with its
  step pointing outwards (the pose needs a joint beyond its range);
* ``no IK`` — no run converged (none reached the pose within the tolerances);
* ``κ above κ̃`` — runs converged, each with κ ≥ κ̃ (the smallest κ is stated);
* ``contact`` — κ-feasible runs exist, each with the proxy closer to the chest or the table
  than the requirement (the smallest shortfall is stated).
"""

from __future__ import annotations

import numpy as np

from optdesign.ik.kernels import STATUS_CONVERGED, STATUS_LIMIT_BOUND

#: The reasons, in the order they are tested.
REASONS = ("joint limit", "no IK", "κ above κ̃", "contact")


def point_reasons(status: np.ndarray, kappa: np.ndarray, kappa_max: float,
                  margin: np.ndarray | None = None) -> list[str | None]:
    """The reason of every point (None where the point is feasible).

    Args:
        status: (N, S) IK status of each point and seed.
        kappa: (N, S) κ of each run (inf where it did not converge).
        kappa_max: κ̃.
        margin: (N, S) proxy clearance minus requirement [m] (NaN where not converged), or
            None without a clearance requirement.

    Returns:
        One entry per point: None, or a reason of :data:`REASONS` with its number.
    """
    ok = status == STATUS_CONVERGED
    out: list[str | None] = []
    for i in range(status.shape[0]):
        conv = ok[i]
        if not conv.any():
            out.append(REASONS[0] if (status[i] == STATUS_LIMIT_BOUND).any() else REASONS[1])
            continue
        low = conv & (kappa[i] < kappa_max)
        if not low.any():
            out.append(f"{REASONS[2]} (smallest κ {float(kappa[i][conv].min()):.3g} ≥ "
                       f"κ̃ = {kappa_max:g})")
            continue
        if margin is not None and not (margin[i][low] >= 0.0).any():
            out.append(f"{REASONS[3]} (proxy clearance {-float(np.nanmax(margin[i][low])):.3g} "
                       "m short of the requirement)")
            continue
        out.append(None)
    return out
