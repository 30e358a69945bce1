"""The smooth V4 filter (``v4-smooth``): second order, valid through increases and decreases.

Why: filter (36) is first order; on a decrease it jumps gammadot from about 0 to -beta in one
sample, so d-double-dot is an impulse and condition (30) fails (docs/conditions-and-filters.md §4); at the end
of a rise, where the h3 branch hands over to the beta branch, gammaddot jumps to
-beta gammadot while gammadot = h3, and (30) fails again. The exact condition (31) keeps the
gammaddot term:

    -a1 gammaddot + (a2 + a3 gamma) gammadot - (a4 gamma + a5 gamma^2 + a6) <= 0.

With a1 = dd > 0 (damping rises with stiffness) it bounds how fast gammadot may *fall*
(gammaddot >= (gammadot - h3) / tau, tau = a1 / (a2 + a3 gamma) [s]) and leaves rises free; on
a decrease (dd < 0) it bounds how fast the fall may *start*. So a passive profile must keep the
damping rate continuous wherever it falls, and must brake before reaching a higher level.

Design (discrete, at the controller rate, on the same grid and difference formulas as the
checker). The state is (k[n], d[n]) and the forward rates of the previous sample,
kdot[n-1] = (k[n] - k[n-1]) / dt and ddot[n-1]. At each sample, with the desired level (k1, d1):

1. Aim: the straight line from (k[n], d[n]) to (k1, d1), i.e. the paper's transition (15)-(16)
   re-anchored at the current point, gamma = 0, e = 1 - gamma = 1. While nothing forces d off the
   line, re-aiming every sample gives the same line as anchoring once at the level change.
2. Desired rate along the line, in units of that gamma:
   ``u = min(beta, u_brake, 0.99 h2_min)``: the paper's beta branch; on rises with rising damping
   (a1 > 0) capped by the largest rate from which braking at the (31) limit still stops within
   the remaining distance, and by 99 % of the smallest (29) bound ahead (h2 at the lower of k and
   k1), so that (29) never forces braking. With h3 at its smallest over the transition (sampled
   at gamma = 0, 1/2, 1) and tau at the current point (it only falls along the transition), the
   stopping distance from rate u is h3 tau (ln(h3/(h3-u)) - u/h3) <= tau u^2 / (2 (h3 - u)), so
   u_brake = (sqrt(1 + 2 tau h3) - 1) / tau, with tau inflated by 10 % plus one sample.
   The desired rates are kdot = u (k1 - k), ddot = u (d1 - d).
3. Exact conditions at sample n, central differences, both linear in the new rates
   (kdot[n], ddot[n]) given the past samples (a small margin covers floating-point rounding):
   (29)  k - (ddot[n] + ddot[n-1]) / 2 >= 0,
   (30)  c_d ddot[n] + c_k kdot[n] + c_0 >= 0 with c_d = 1/dt - d/m, c_k = -1/2.
   If (29) fails, both rates are scaled down along the line. If (30) fails and slowing down along
   the line helps (a decrease, or a rise with constant damping), the rate is slowed along the
   line; if only speeding up would help (the damping rate cannot fall that fast), the stiffness
   rate is kept and the damping rate alone is raised to the (30) limit: d runs ahead of the line
   for a few samples and the next re-aim takes it back. If that breaks (29), the damping rate is
   held at the (29) limit and the stiffness rate lowered until (30) holds (lowering kdot always
   helps (30)).

4. The held V3 storage (docs/sampled.md, ``vicopt check --storage v3-held --sampled``): the
   damping's rise per period is capped (r_n <= rise_cap), the storage at n stays positive on the
   forward difference, and (27) over period n-1 on the held profile's stencil
   (:func:`vicopt.formulas.v3_held`) holds with margin HELD_MARGIN for every epsilon the
   certificate can pick (<= eps_max): a lower bound on the damping rate, which never hurts (30).
   The bounds come from the run's k_max, d_max (:func:`vicopt.sampled.held_bounds`).

Rises start at once (an upward step of kdot adds a positive impulse to d-double-dot, which (30)
allows), follow min(beta, u_brake) just under h3 and brake at the (31) limit; decreases ramp at
the (31) limit and end on the beta branch. Every downward change of the damping rate is bounded:
it is continuous wherever (31) needs it. The output is a (k, d) pair per sample; it stays on the
paper's straight transitions except for the samples where step 3 lets d run ahead.
"""

from __future__ import annotations

import math
from typing import List, Optional, Sequence, Tuple

from ..formulas import v3_held_forward, v4_coefficients, v4_forward
from ..sampled import HELD_MARGIN, held_bounds

_EPS = 2.220446049250313e-16


class SmoothV4Filter:
    """Second-order V4 filter for a multi-level desired profile (streaming).

    Parameters
    ----------
    mass : float
        m [kg].
    beta : float
        Gain of the tracking branch [1/s].
    dt : float
        Control period [s].
    k_init, d_init : float
        Output at t_0 [N/m], [N s/m]; the profile is at rest before t_0.
    k_max, d_max : float, optional
        Largest stiffness [N/m] and damping [N s/m] of the run, for the held V3 storage
        (docs/sampled.md); default: the largest targets seen so far.

    Attributes
    ----------
    conflicts : int
        Samples where no admissible pair of rates was found (none expected; the checker would
        report the sample).
    """

    #: return a fixed point's output without computing the step again (``_fixed``); False
    #: computes every step (tests/test_filters.py compares the two bit for bit)
    _shortcut = True

    def __init__(self, mass: float, beta: float, dt: float, k_init: float, d_init: float,
                 k_max: Optional[float] = None, d_max: Optional[float] = None):
        self.m, self.beta, self.dt = float(mass), float(beta), float(dt)
        self.k, self.d = float(k_init), float(d_init)
        self.k1, self.d1 = self.k, self.d
        self.kdot = 0.0  # (k[n] - k[n-1]) / dt [N/(m s)]
        self.ddot = 0.0  # (d[n] - d[n-1]) / dt [N/m]
        self.conflicts = 0
        self.n = 0
        self._tol = 0.0
        #: the last step left the state (k, d, kdot, ddot) exactly as it found it: with the same
        #: target every later step does too (step is a function of the state and the target)
        self._fixed = False
        # range of the run, for the held storage's epsilon (docs/sampled.md); grows with the targets
        self.k_max = max(self.k, 0.0 if k_max is None else float(k_max))
        self.d_max = max(self.d, 0.0 if d_max is None else float(d_max))
        self._held_bounds()
        self._set_target(self.k1, self.d1)

    def _held_bounds(self) -> None:
        """Rise cap and epsilon bound of the held V3 storage (:func:`vicopt.sampled.held_bounds`)."""
        self.rise_cap, self.eps_max = held_bounds(self.k_max, self.d_max, self.m, self.dt)

    def _set_target(self, k1: float, d1: float) -> None:
        self.k1, self.d1 = k1, d1
        if k1 > self.k_max or d1 > self.d_max:
            self.k_max, self.d_max = max(self.k_max, k1), max(self.d_max, d1)
            self._held_bounds()
        kmax = max(abs(self.k), abs(k1))
        dmax = max(abs(self.d), abs(d1))
        dt, m = self.dt, self.m
        # margin kept on (30) against rounding of the checker's differences [N/(m s)]
        self._tol = 256.0 * _EPS * (4.0 * dmax / (dt * dt) + 2.0 * kmax / dt + 2.0 * dmax * kmax / m
                                    + 2.0 * dmax * dmax / (m * dt))

    def _target_constants(self) -> Tuple[float, ...]:
        """The target and what :meth:`steps` computes of it once per target: k1 [N/m], d1 [N s/m],
        the (30) margin [N/(m s)], eps_max, 1 - eps_max and the rise cap's 2 rise_cap [-] and
        (1 - rise_cap) dt [s] (the same products the step's expressions form first)."""
        e, r = self.eps_max, self.rise_cap
        return (self.k1, self.d1, self._tol, e, None if e is None else 1.0 - e, 2.0 * r, (1.0 - r) * self.dt)

    def hold(self, k_des: float, d_des: float, count: int) -> Optional[Tuple[float, float]]:
        """``count`` steps with the desired level (k_des, d_des) at once, where the state is a
        fixed point of :meth:`step` for that level; None (nothing done) where it is not.

        The state is a fixed point when the target is (k_des, d_des) already and either the last
        step left the state unchanged bit for bit (``_fixed``) or the output sits on the target
        at rest: then each of the ``count`` steps would return (k, d) and change nothing but the
        sample counter.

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
        if k_des != self.k1 or d_des != self.d1:
            return None
        if not (self._fixed or (self.k1 - self.k == 0.0 and self.d1 - self.d == 0.0
                                and self.kdot == 0.0 and self.ddot == 0.0)):
            return None
        self.n += count
        return self.k, self.d

    def step(self, k_des: float, d_des: float) -> Tuple[float, float]:
        """Return (k[n], d[n]); advance to t_{n+1} with the desired level (kbar[n], dbar[n])."""
        return self.steps((k_des,), (d_des,))[0]

    def steps(self, k_des: Sequence[float], d_des: Sequence[float]) -> List[Tuple[float, float]]:
        """:meth:`step` for each sample of ``k_des``, ``d_des`` in turn: the outputs
        [(k[n], d[n]), ...], bit for bit those of one :meth:`step` call per sample (it is that
        loop: :meth:`step` is this method on one sample). The state lives in local variables
        during the loop and is written back after the last sample [N/m, N s/m, rates as
        :attr:`kdot`, :attr:`ddot`], which keeps the per-sample cost of the batch form
        (:func:`vicopt.filters.run`) at the arithmetic of the step.
        """
        if len(k_des) != len(d_des):
            raise ValueError(f"k_des and d_des differ in length ({len(k_des)} and {len(d_des)})")
        out: List[Tuple[float, float]] = []
        append = out.append
        sign = math.copysign
        coefficients, forward, held_forward = v4_coefficients, v4_forward, v3_held_forward
        shortcut = self._shortcut
        k, d, v_p, w_p = self.k, self.d, self.kdot, self.ddot
        fixed, conflicts, n = self._fixed, self.conflicts, self.n
        dt, m, beta_u = self.dt, self.m, self.beta
        k1, d1, tol, eps_max, beta_rose, cap2, cap_den = self._target_constants()
        margin, store_q, sqrt = HELD_MARGIN, 1.0 - 2.0 * HELD_MARGIN, math.sqrt
        try:
            for k_in, d_in in zip(k_des, d_des, strict=True):
                n += 1
                if k_in != k1 or d_in != d1:
                    self.k, self.d = k, d  # _set_target reads the current point
                    self._set_target(float(k_in), float(d_in))
                    k1, d1, tol, eps_max, beta_rose, cap2, cap_den = self._target_constants()
                    fixed = False
                elif fixed and shortcut:  # a fixed point of the step (settled one rounding short of the target)
                    append((k, d))
                    continue
                conflicts_in = conflicts
                ek, ed = k1 - k, d1 - d
                if ek == 0.0 and ed == 0.0 and v_p == 0.0 and w_p == 0.0:
                    append((k, d))
                    continue
                # 2. desired rate along the line to the target
                u = beta_u
                if ed > 0.0:
                    # u_brake: the largest rate [1/s, in units of the line from (k, d) to the target]
                    # from which (31)-limited braking stops at the target
                    _, a2, a3, a4, a5, a6 = coefficients(k, d, ek, ed, m)
                    if a2 > 0.0:
                        h3 = a6 / a2
                        den = a2 + 0.5 * a3
                        if den > 0.0:
                            x = (0.5 * a4 + 0.25 * a5 + a6) / den
                            h3 = x if x < h3 else h3
                        den = a2 + a3
                        if den > 0.0:
                            x = (a4 + a5 + a6) / den
                            h3 = x if x < h3 else h3
                        if h3 <= 0.0:  # e.g. k = d = 0: (29) allows no rise of d, so no rate can brake in time
                            ub = 0.0
                        else:
                            tau = 1.1 * ed / a2 + dt
                            ub = (sqrt(1.0 + 2.0 * tau * h3) - 1.0) / tau
                    else:  # a2 <= 0: the braking deceleration is at least a6 / a1
                        ub = sqrt(2.0 * a6 / ed) / 1.1 if a6 > 0.0 else 0.0
                    if ub < u:
                        u = ub
                    ub = 0.99 * (k1 if k1 < k else k) / ed
                    if ub < u:
                        u = ub
                v, w = u * ek, u * ed
                # 3. exact (29) and (30) at sample n (formulas.v4_forward: (30) = c_d w - v/2 + c0)
                w_29, c_d, _, c0 = forward(k, d, v_p, w_p, m, dt)
                w_hi = w_29 * (1.0 - 1e-12)
                if w > w_hi:
                    if w_hi > 0.0:
                        v, w = v * w_hi / w, w_hi
                    else:
                        v, w = 0.0, w_hi
                c0 = c0 - tol
                if c_d * w - 0.5 * v + c0 < 0.0:
                    a_line = c_d * ed - 0.5 * ek
                    if a_line < 0.0 and u > 0.0:
                        # slowing along the line helps: largest admissible fraction of the line rate
                        s = c0 / (-a_line * u)
                        s = 0.0 if s < 0.0 else s
                        v, w = v * s, w * s
                        if c_d * w - 0.5 * v + c0 < 0.0:
                            w = (0.5 * v - c0) / c_d
                    elif c_d > 0.0:
                        w = (0.5 * v - c0) / c_d  # damping rate raised to the (30) limit
                    if w > w_hi:
                        w = w_hi
                        v = 2.0 * (c_d * w + c0)  # stiffness rate lowered until (30) holds
                    if c_d * w - 0.5 * v + c0 < -1e-9 * abs(c0) or w > w_29:
                        conflicts += 1
                # 4. the held V3 storage (docs/sampled.md): (27) over period n-1 on the held profile's
                # stencil for every epsilon in [0, eps_max] (a lower bound on w), the storage at n
                # positive definite and the damping's rise per period at most rise_cap (upper bounds)
                w_top = w_hi
                if eps_max is not None:
                    # smallest w for which (27) of the held storage holds over period n-1 with margin
                    # HELD_MARGIN for every epsilon in [0, eps_max]: with beta = 1 - epsilon,
                    # 2 X = beta (a0 + c_w w) - v_p (formulas.v3_held_forward), affine in beta, so the
                    # two ends of the interval suffice, and only one matters: beta = 1 - eps_max when
                    # the stiffness rose (v_p > 0), else beta = 1
                    s, a0, c_w = held_forward(k, d, v_p, w_p, m, dt)
                    beta = beta_rose if v_p > 0.0 else 1.0
                    w_lo = (margin * s + v_p / beta - a0) / c_w + tol / c_w
                    if d > 0.0:
                        # the storage bound with twice the margin: where d rises at the (29) limit while k
                        # rises, (27) over the next period needs dddot >= kdot + (2d/m)(ddot - k) + margin
                        x = k * (1.0 - dt * d / m) * store_q
                        y = cap2 * d / cap_den  # 2 rise_cap d / ((1 - rise_cap) dt)
                        x = (y if y < x else x) * (1.0 - 1e-12)
                        w_top = x if x < w_top else w_top
                else:
                    w_lo = -math.inf
                if w < w_lo:
                    w = w_lo
                if w > w_top:
                    w = w_top
                    if w < w_lo:
                        conflicts += 1
                    if c_d * w - 0.5 * v + c0 < 0.0:
                        v = 2.0 * (c_d * w + c0)  # stiffness rate lowered until (30) holds
                if k + dt * v < 0.0:  # the rounding margin must not push k (or d) below 0 (a level k = 0)
                    v = -k / dt
                if d + dt * w < 0.0:
                    w = -d / dt
                append((k, d))
                k_new, d_new = k + dt * v, d + dt * w
                # the same state bit for bit (the sign of a zero rate included) and no conflict counted
                fixed = (k_new == k and d_new == d and v == v_p and w == w_p and conflicts == conflicts_in
                         and sign(1.0, v) == sign(1.0, v_p) and sign(1.0, w) == sign(1.0, w_p)
                         and sign(1.0, k_new) == sign(1.0, k) and sign(1.0, d_new) == sign(1.0, d))
                k, d, v_p, w_p = k_new, d_new, v, w
        finally:  # the state of the last sample stepped, also when one raised
            self.k, self.d, self.kdot, self.ddot = k, d, v_p, w_p
            self._fixed, self.conflicts, self.n = fixed, conflicts, n
        return out
