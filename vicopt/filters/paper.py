"""The paper's online passivity filters (19) (V2) and (36) (V4), as steppers.

Discrete time, as on the controller (docs/conditions-and-filters.md §3): forward Euler at the control period
dt [s],

    gamma[n+1] = clip(gamma[n] + dt * rate(gamma[n], gammabar[n]), 0, 1),

with rate = min(beta (gammabar - gamma), a gamma + b) for (19) and
rate = min(h2(gamma), h3(gamma), beta (gammabar - gamma)) for (36). Decreases (gammabar below
gamma) follow the beta branch, as in the paper.

Two forms:

- :class:`TwoLevelFilter`: fixed levels (k0, d0) -> (k1, d1), input gammabar[n] in [0, 1]
  (the paper's form, Section III, with dk > 0).
- :class:`MultiLevelFilter`: input the desired (kbar[n], dbar[n]); at each change of the desired
  level the transition is re-anchored at the current (k, d) with gamma = 0 and target gammabar = 1
  (docs/conditions-and-filters.md §3: by the intrinsic form of h2, h3 both give the same trajectory).

Each ``step`` takes the desired value at t_n, returns the output (k[n], d[n]) [N/m, N s/m] that
the controller applies at t_n, and advances the state to t_{n+1}. :func:`run` applies a stepper
over a whole profile (the batch form); it calls the same ``step`` and so agrees exactly.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from ..formulas import v2_forward_cap
from .segment import Segment

LAWS = ("v2", "v4")


def _rate(law: str, seg: Segment, g: float, gbar: float, beta: float) -> float:
    """gammadot [1/s] of (19) or (36) at gamma = g with target gbar."""
    r = beta * (gbar - g)
    if law == "v4":
        h = seg.h2(g)
        if h < r:
            r = h
        h = seg.h3(g)
        if h < r:
            r = h
    else:
        h = seg.v2_bound(g)
        if h < r:
            r = h
    return r


def _clip01(g: float) -> float:
    return 0.0 if g < 0.0 else (1.0 if g > 1.0 else g)


class TwoLevelFilter:
    """The paper's filter between two fixed levels, driven by gammabar[n].

    Parameters
    ----------
    law : {"v2", "v4"}
        (19) or (36).
    k0, d0, k1, d1 : float
        Levels [N/m], [N s/m]; the paper assumes k1 > k0 and d1 >= d0.
    mass : float
        m [kg].
    beta : float
        Filter gain [1/s].
    dt : float
        Control period [s].
    alpha : float
        alpha of V2 [1/s] (law "v2" only).
    gamma0 : float
        Initial gamma.
    """

    def __init__(self, law: str, k0: float, d0: float, k1: float, d1: float, mass: float,
                 beta: float, dt: float, alpha: float = 0.0, gamma0: float = 0.0):
        if law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {law!r}")
        self.law, self.beta, self.dt = law, float(beta), float(dt)
        self.seg = Segment(float(k0), float(d0), float(k1), float(d1), float(mass), float(alpha))
        self.gamma = float(gamma0)
        self.n = 0

    def step(self, gamma_bar: float) -> float:
        """Return gamma[n]; advance to gamma[n+1] with gammabar[n] = ``gamma_bar``."""
        g = self.gamma
        self.gamma = _clip01(g + self.dt * _rate(self.law, self.seg, g, gamma_bar, self.beta))
        self.n += 1
        return g


class MultiLevelFilter:
    """The paper's filter for a multi-level desired profile, re-anchored at each level change.

    Parameters
    ----------
    law : {"v2", "v4"}
        (19) or (36).
    mass : float
        m [kg].
    beta : float
        Filter gain [1/s].
    dt : float
        Control period [s].
    k_init, d_init : float
        Output at t_0 [N/m], [N s/m] (the problem's kbar(0), dbar(0)).
    alpha : float
        alpha of V2 [1/s] (law "v2" only).
    margin : float
        Law "v2" only: 0 (default) is the paper's filter (19). A relative margin mu > 0 caps
        every step so that (13) holds over the period with the held profile's forward
        differences, at both of its samples, with the margin: r <= 2 alpha (1 - mu) k[n] and
        r <= 2 alpha (1 - mu) k[n+1], r = (k[n+1] - k[n] + alpha (d[n+1] - d[n])) / dt, and
        (d[n+1] - d[n]) / dt <= 2 (1 - mu) min(k[n], k[n+1]) (the designer's "alpha-monotone"
        condition of free damping). These are the V2 designer's per-period conditions
        (vicopt.designer.storages.v2); with the designer's alpha the output is a feasible point
        of the V2 design with free damping (docs/designer.md, "What never worse means for V2").
    monotone : bool
        Law "v2" with ``margin`` > 0 only: False drops the alpha-monotone cap and keeps the two
        (13) caps, a feasible point of V2's conditions with the design's alpha but not of the
        design with free damping (the coupled V2 design's last candidate; default True).
    """

    def __init__(self, law: str, mass: float, beta: float, dt: float, k_init: float, d_init: float,
                 alpha: float = 0.0, margin: float = 0.0, monotone: bool = True):
        if law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {law!r}")
        self.law, self.m, self.beta, self.dt, self.alpha = law, float(mass), float(beta), float(dt), float(alpha)
        self.margin = float(margin)
        self.monotone = bool(monotone)
        self.seg = Segment(float(k_init), float(d_init), float(k_init), float(d_init), self.m, self.alpha)
        self.gamma = 0.0
        self.n = 0
        self.r_prev = 0.0  # V2: kdot + alpha ddot of the previous forward step [N/(m s)]
        self.guarded = 0   # V2: samples where the central-difference guard below slowed the step
        self._fixed = False  # the last step left the state (seg, gamma, r_prev, guarded) unchanged

    def step(self, k_des: float, d_des: float) -> Tuple[float, float]:
        """Return (k[n], d[n]); advance to t_{n+1} with the desired level (kbar[n], dbar[n]).

        Law ``v2`` adds a guard for desired levels that move every sample (continuous profiles):
        (19) bounds the forward rate kdot + alpha ddot by 2 alpha k at the anchor, while the
        checker evaluates (13) with central differences, the mean of two forward rates. Where the
        line to the target has the damping move against the stiffness (a target that reverses
        while d lags behind k), the mean may exceed 2 alpha k[n] by O(dt); the guard caps the new
        forward rate r[n] at 4 alpha k[n] - r[n-1], so (13) holds at sample n on the checker's
        stencil. On the paper's transitions (one level change, damping moving with stiffness)
        the cap is above (19)'s own bound and never binds."""
        seg, g = self.seg, self.gamma
        g_in, r_in, guarded_in = g, self.r_prev, self.guarded
        k = seg.k0 + g * seg.delta_k
        d = seg.d0 + g * seg.delta_d
        fresh = k_des != seg.k1 or d_des != seg.d1
        if fresh:
            seg = self.seg = Segment(k, d, float(k_des), float(d_des), self.m, self.alpha)
            g = 0.0
        if seg.moving:
            g_new = _clip01(g + self.dt * _rate(self.law, seg, g, 1.0, self.beta))
            if self.law == "v2":
                comb = seg.v2den  # alpha dd + dk: r = gammadot (dk + alpha dd)
                cap = v2_forward_cap(k, self.r_prev, self.alpha)  # (13) at sample n
                if comb > 0.0 and (g_new - g) * comb > cap * self.dt:
                    g_new = g + max(cap, 0.0) * self.dt / comb * (1.0 - 1e-12)
                    self.guarded += 1
                if self.margin > 0.0:
                    g_new = g + self._period_cap(seg, k, g_new - g)
                self.r_prev = (g_new - g) * comb / self.dt
            g = g_new
        elif self.law == "v2":
            self.r_prev = 0.0
        self.gamma = g
        self.n += 1
        self._fixed = not fresh and g == g_in and self.r_prev == r_in and self.guarded == guarded_in
        return k, d

    def hold(self, k_des: float, d_des: float, count: int) -> Optional[Tuple[float, float]]:
        """``count`` steps with the desired level (k_des, d_des) at once, where the state is a
        fixed point of :meth:`step` for that level; None (nothing done) where it is not.

        The state is a fixed point when the target is (k_des, d_des) already (no re-anchoring)
        and the last step, with that target, left gamma, the previous rate and the guard's counter
        unchanged bit for bit: :meth:`step` is a function of that state and its input alone (the
        sample counter only counts), so each of the ``count`` steps would return the same (k, d)
        and change nothing but the counter. (:func:`run` uses it on long runs of constant input,
        as for the smooth V4 filter.)

        Parameters
        ----------
        k_des, d_des : float
            The desired level [N/m], [N s/m] of the ``count`` samples.
        count : int
            Number of samples.

        Returns
        -------
        (float, float) or None
            The output (k [N/m], d [N s/m]) of each of those samples, with the sample counter
            advanced by ``count``; None when the state is not a fixed point for that level.
        """
        seg = self.seg
        if not self._fixed or k_des != seg.k1 or d_des != seg.d1:
            return None
        self.n += count
        return seg.k0 + self.gamma * seg.delta_k, seg.d0 + self.gamma * seg.delta_d


    def _period_cap(self, seg: Segment, k: float, step: float) -> float:
        """The step of gamma, at most ``step``, capped by the per-period conditions of ``margin``
        (class docstring); each is linear in the step s: s c <= rhs, binding where c > 0."""
        dt, a, q = self.dt, self.alpha, 1.0 - self.margin
        dk_neg = min(seg.delta_k, 0.0)
        caps = ((seg.v2den / dt, 2.0 * a * q * k),                              # (13) at k[n]
                (seg.v2den / dt - 2.0 * a * q * seg.delta_k, 2.0 * a * q * k),  # (13) at k[n+1]
                (seg.delta_d / dt - 2.0 * q * dk_neg, 2.0 * q * k))            # alpha-monotone
        if not self.monotone:
            caps = caps[:2]
        for c, rhs in caps:
            if c > 0.0 and step * c > rhs:
                step = max(rhs, 0.0) / c
        return step


#: Shortest run of constant desired input that :func:`run` steps in blocks of HOLD_BLOCK samples,
#: checking after each block whether the stepper's state is a fixed point (its ``hold``).
HOLD_RUN = 256
HOLD_BLOCK = 32


def run(stepper, k_des: np.ndarray, d_des: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Batch form: apply a stepper over whole desired arrays, one :meth:`step` per sample (the
    smooth V4 filter's ``steps``, that loop over a run of samples, where the stepper has one).

    The outputs are those of the sample-by-sample loop bit for bit: where the desired input is
    constant for at least HOLD_RUN samples and the stepper has a ``hold`` method (the smooth V4
    filter), the samples after its state became a fixed point of the step for that input are
    filled with its output instead of being stepped (paper_1d: 7,904 of its 30,001 samples are stepped).

    Parameters
    ----------
    stepper : MultiLevelFilter or SmoothV4Filter
        A fresh stepper (:func:`vicopt.filters.make_stepper`).
    k_des : ndarray, shape (N + 1,)
        Desired stiffness [N/m].
    d_des : ndarray, shape (N + 1,)
        Desired damping [N s/m].

    Returns
    -------
    k, d : ndarray, shape (N + 1,)
        Filtered stiffness [N/m] and damping [N s/m].
    """
    step = stepper.step
    many = getattr(stepper, "steps", None)  # the smooth V4 filter's loop over samples
    hold = getattr(stepper, "hold", None)
    k_list, d_list = k_des.tolist(), d_des.tolist()
    if len(k_list) != len(d_list):
        raise ValueError(f"k_des and d_des differ in length ({len(k_list)} and {len(d_list)})")

    def steps(lo: int, hi: int) -> np.ndarray:
        if many is not None:
            out = many(k_list[lo:hi], d_list[lo:hi])
        else:
            out = [step(kb, db) for kb, db in zip(k_list[lo:hi], d_list[lo:hi], strict=True)]
        return np.array(out, dtype=float).reshape(-1, 2)

    n1 = len(k_list)
    if hold is None or n1 < HOLD_RUN:
        kd = steps(0, n1)
        return kd[:, 0].copy(), kd[:, 1].copy()
    # runs of constant desired input of at least HOLD_RUN samples: stepped HOLD_BLOCK samples at
    # a time until the stepper's state is a fixed point for that input (``hold``), whose
    # remaining outputs are then all the same. Every other sample is stepped one by one
    k_arr, d_arr = np.asarray(k_des, float), np.asarray(d_des, float)
    bounds = np.r_[0, np.flatnonzero((k_arr[1:] != k_arr[:-1]) | (d_arr[1:] != d_arr[:-1])) + 1, n1]
    parts = []
    pos = 0
    for r in np.flatnonzero(np.diff(bounds) >= HOLD_RUN).tolist():
        lo, hi = int(bounds[r]), int(bounds[r + 1])
        if lo > pos:
            parts.append(steps(pos, lo))
        pos = lo
        while pos < hi:
            nxt = min(hi, pos + HOLD_BLOCK)
            parts.append(steps(pos, nxt))
            pos = nxt
            if pos < hi:
                held = hold(k_list[pos], d_list[pos], hi - pos)
                if held is not None:
                    parts.append(np.tile(np.array(held, dtype=float), (hi - pos, 1)))
                    pos = hi
    if pos < n1:
        parts.append(steps(pos, n1))
    kd = np.concatenate(parts)
    return kd[:, 0].copy(), kd[:, 1].copy()


def run_two_level(stepper: TwoLevelFilter, gamma_bar: np.ndarray) -> np.ndarray:
    """Batch form of :class:`TwoLevelFilter`: gamma[n] for gammabar[n]."""
    step = stepper.step
    return np.array([step(g) for g in gamma_bar.tolist()])
