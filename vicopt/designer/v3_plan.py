"""V3's plan for the held V3 storage with the design's own b on an axis (:mod:`.storages`'s V3
conditions, docs/sampled.md): the margin of d - b and the b outside the windows and at the
b-free solve's start. Used by the window solve (:mod:`.window_solve`) and by :mod:`.run`'s V3
candidates.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np

from ..sampled import held_bounds

#: V3 outside the windows: b = V3_B_OUTSIDE * dbar (constant on each level; (26) d - b >= 0
#: then holds with a margin, which the designed constraints need).
V3_B_OUTSIDE = 1.0 - 1e-7

#: V3's held conditions on b: d_n - b_n, d_n - b_{n+1} >= V3_HELD_B_OMEGA (omega dt)^2 d_n
#: (:func:`v3_held_b_margin`).
V3_HELD_B_OMEGA = 1.0


class V3HeldPlan(NamedTuple):
    """V3's plan for the held V3 storage with the design's own b on one axis (storages.v3).

    ``margin``: the relative margin of d_n - b_n, d_n - b_{n+1} >= margin d_n [-];
    ``eps``: b = (1 - eps) d outside the windows and at the b-free solve's start [-], the
    epsilon the V4 design plans for (:func:`vicopt.sampled.held_bounds`), so that the V4 optimum
    with its held conditions and that b is a feasible point of V3's held conditions.
    """

    margin: float
    eps: float


def v3_held_plan(kbar: np.ndarray, dbar: np.ndarray, m: float, dt: float) -> Optional[V3HeldPlan]:
    """V3's held plan on an axis (:class:`V3HeldPlan`), or None where the design does not plan
    for the held V3 storage (as V4: no desired damping, or no held plan, 2 (omega dt)^2 > 1/2;
    :func:`vicopt.designer.certify.held_applies`).

    The margin is V3_HELD_B_OMEGA (omega dt)^2, omega^2 = max kbar / m: the d - b that the force
    direction of a constant level needs is about 0.2 (omega dt)^2 d (docs/sampled.md), this keeps
    five times that; the v3-held rule's epsilon keeps 2 (omega dt)^2 + 2 r_max. With b = (1 - eps)
    d and eps the V4 plan's epsilon_max = 2 r_max + 2 (omega dt)^2, a damping that rises by a ratio
    r_n <= r_max per period (the V4 design's "held rise") gives d_n - b_{n+1} of about
    (eps - 2 r_n) d_n >= 2 (omega dt)^2 d_n, above the margin.

    Parameters
    ----------
    kbar, dbar : ndarray, shape (N + 1,)
        Desired stiffness [N/m] and damping [N s/m] of the axis.
    m : float
        Mass [kg].
    dt : float
        Period [s].
    """
    k_max, d_max = float(np.max(kbar)), float(np.max(dbar))
    if not d_max > 0:
        return None
    eps = held_bounds(k_max, d_max, m, dt)[1]
    if eps is None:
        return None
    return V3HeldPlan(V3_HELD_B_OMEGA * max(k_max, 0.0) / m * dt * dt, eps)


def v3_b_start(d: np.ndarray, plan: Optional[V3HeldPlan]) -> np.ndarray:
    """V3's b [N s/m] where it is not designed (outside the windows) and the b-free solve's start:
    V3_B_OUTSIDE d without a held plan (b at d: the V4 embedding), (1 - plan.eps) d with one."""
    return (V3_B_OUTSIDE if plan is None else 1.0 - plan.eps) * np.asarray(d, float)
