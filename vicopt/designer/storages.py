"""The designer's constraints of each storage function on one three-sample stencil.

The condition formulas are :mod:`vicopt.formulas` (shared with the checker and the filters),
evaluated on CasADi SX values of the stencil with the checker's differences: central first
difference (x_{n+1} - x_{n-1}) / (2 dt), three-point second difference
(x_{n+1} - 2 x_n + x_{n-1}) / dt^2, at the centre sample.

- V4: (29), (30); with the held V3 storage's bounds also "(27) held", "held rise" and "held
  storage" (:func:`v4`, docs/sampled.md).
- V2: (13). (12) d - alpha m >= 0 is not a constraint but a consequence of the bounds: coupled,
  d is monotone in k between two levels whose dampings are >= alpha m (definition of alpha);
  free, d >= d_min >= alpha m is a bound (it holds with equality at the lowest level, where a
  constraint with a safety margin would be infeasible). With free damping the designer adds
  2 k - ddot >= 0 ("alpha-monotone"), which makes (13) hold for every alpha' >= alpha, so the
  result also passes the checker's V2 with the profile's own alpha (min d / max m >= alpha).
- V3: (25), (26), (27) with b(t) a decision trajectory, b >= b_min > 0 a bound. (26) is linear
  and imposed without the safety margin (the solver's residual, about 1e-8 of d, is all the
  checker sees; b = d, the V4 embedding, sits on it), also at the last sample N (the checker's
  (26) covers every sample); (27) with half the V4 margin (at b = d it is half of (30), and half
  of a V4 optimum's (30) margin keeps the V4 optimum, the V3 start, strictly feasible). With
  ``held_b_margin`` set, also the held V3 storage's conditions with the design's own b
  ("(27) held b", "held b" in place of (26), "held storage b", :func:`v3`, docs/sampled.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Dict, FrozenSet, List, NamedTuple, Optional, Tuple

import casadi as ca

from .. import formulas
from ..sampled import HELD_MARGIN

Triple = Tuple[ca.SX, ca.SX, ca.SX]

#: V3's (27) margin is half of this (see module docstring).
V4_MARGIN = 1e-6

#: Relative margin of V2's per-period (13) and the fraction by which the design's alpha stays
#: below min d / max m: together they make V2 designs pass the sampled-data check
#: (docs/sampled.md; 2.5 % ISE on paper_1d).
SAMPLED_MARGIN = 1e-2
SAMPLED_ALPHA = 1e-3
#: The fractions tried, in order, where a V2 design with SAMPLED_ALPHA fails the sampled check
#: (designer.run._v2_sampled_retry).
SAMPLED_ALPHA_RETRY = (1e-2, 1e-1)

#: Width of the smoothing of max(kdot, 0) in the held (27) of V4, relative to (27)'s scale (see v4).
HELD_SMOOTH = 0.1


class Condition(NamedTuple):
    """One condition ``expr >= 0``: its name (paper numbering), expression, the checker's scale
    (as an expression, same unit), a constant normaliser of the same unit for conditioning, and
    optionally its own relative safety margin (default: the designer's DESIGN_MARGIN)."""

    name: str
    expr: ca.SX
    scale: ca.SX
    norm: float
    margin: Optional[float] = None
    #: the condition for the last period of the grid (N-1 -> N) on the stage centred at N, as
    #: (expr, scale) in samples N-1 and N only; None: not imposed there (the checker has no
    #: sample condition at N)
    end: Optional[Tuple[ca.SX, ca.SX]] = None


@dataclass(frozen=True)
class Stencil:
    """Physical series on one stencil and the axis constants.

    k, d, b: triples (n-1, n, n+1) of stiffness [N/m], damping and V3's b [N s/m] (b None outside
    V3); mass m [kg]; dt [s]; alpha of V2 [1/s]; k_max, d_max: largest stiffness and damping of
    the window (normalisers); free_damping: d is a decision trajectory.
    """

    k: Triple
    d: Triple
    b: Optional[Triple]
    mass: float
    dt: float
    alpha: float
    k_max: float
    d_max: float
    free_damping: bool
    #: rise cap and epsilon bound of the held V3 storage (vicopt.sampled.held_bounds); V4 only,
    #: None: no held conditions
    held_cap: float = math.inf
    held_eps: Optional[float] = None
    #: V3 only: relative margin of the held conditions d_n - b_n, d_n - b_{n+1} >= it * d_n
    #: (:func:`v3`); None: no held conditions
    held_b_margin: Optional[float] = None
    #: V4's conditions left out because the others imply them on this window (:func:`rise_implies`)
    omit: FrozenSet[str] = frozenset()
    #: V4: the held (27)'s smoothing width [N/(m s)], a constant of the window (:func:`held_delta`);
    #: None: HELD_SMOOTH times the condition's scale, per stage
    held_delta: Optional[float] = None
    #: alpha > 0 (V2's choice of normaliser), given where alpha is a CasADi symbol (a stage
    #: template, transcription.WindowModel.structure); None: decided from alpha
    alpha_positive: Optional[bool] = None

    def first(self, x: Triple) -> ca.SX:
        """Central first difference at the centre sample."""
        return (x[2] - x[0]) / (2.0 * self.dt)

    def second(self, x: Triple) -> ca.SX:
        """Three-point second difference at the centre sample."""
        return (x[2] - 2.0 * x[1] + x[0]) / (self.dt * self.dt)


def _finite(x) -> bool:
    """x finite; a CasADi symbol counts as finite (a stage template has a symbol for a constant
    only where the window's value is finite: transcription.WindowModel.structure)."""
    return isinstance(x, (ca.SX, ca.MX)) or math.isfinite(x)


def v4(st: Stencil) -> List[Condition]:
    """(29) k - ddot >= 0 [N/m]; (30) 2 (d/m)(k - ddot) - kdot + dddot >= 0 [N/(m s)].

    With ``held_eps`` set, also the conditions under which the held V3 storage certifies the
    profile as the controller applies it (docs/sampled.md), for the period from the stencil's
    first sample to its centre:

    - "(27) held": (27) on the held stencil (formulas.v3_held) with margin HELD_MARGIN for every
      epsilon in [0, held_eps]. With 2 X(1) the margin at epsilon = 0, s its scale and
      kdot = (k_{n+1} - k_n)/dt, 2 X(1 - eps) = (1 - eps) 2 X(1) - eps kdot and the scale is
      (1 - eps) s, so both ends hold iff Y = 2 X(1) - HELD_MARGIN s >= c max(kdot, 0),
      c = held_eps / (1 - held_eps). It is imposed as one condition, Y >= c h(kdot), with h
      the C1 upper bound of max(kdot, 0) that is quadratic on |kdot| <= delta = HELD_SMOOTH s
      (h(0) = delta/4: a relative margin c HELD_SMOOTH / 4 more at kdot = 0), or on
      |kdot| <= ``held_delta``, HELD_SMOOTH times a lower bound of s over the window, where that
      is set (:func:`held_delta`: h is nondecreasing in delta, so the feasible set contains that
      of delta = HELD_SMOOTH s, and h >= max(kdot, 0) still; fewer instructions). Two conditions,
      one per end, are the same up to a relative 1e-2 wherever kdot is small: where both were
      active the KKT matrix was nearly singular and IPOPT's MUMPS factorisation filled in
      (minutes per iteration on a 1,000-sample min-time probe).
    - "held rise": the damping's rise ratio <= held_cap;
    - "held storage": the storage positive on the forward difference with twice HELD_MARGIN.
    """
    t = formulas.v4(st.k[1], st.d[1], st.first(st.k), st.first(st.d), st.second(st.d), st.mass)
    out = [Condition("(29)", *t["(29)"], st.k_max),
           Condition("(30)", *t["(30)"], 2 * st.d_max * st.k_max / st.mass)]
    if st.held_eps is None:
        return out
    (k0, k1, _), (d0, d1, d2) = st.k, st.d
    norm = 2 * st.d_max * st.k_max / st.mass
    two_x, s = formulas.v3_held(k0, k1, d0, d1, d2, st.mass, st.dt, 1.0)
    c = st.held_eps / (1.0 - st.held_eps)
    kdot = (k1 - k0) / st.dt
    delta = HELD_SMOOTH * s if st.held_delta is None else st.held_delta
    # h = max(kdot, 0) for |kdot| >= delta, (kdot + delta)^2 / (4 delta) inside, written as
    # max(kdot, 0) + max(delta - |kdot|, 0)^2 / (4 delta) (the same function: inside, for either
    # sign of kdot, max(kdot, 0) + (delta - |kdot|)^2 / (4 delta) = (kdot + delta)^2 / (4 delta)),
    # whose derivatives replay in fewer instructions (paper_1d's stage derivatives 452 -> 422)
    # than those of the clipped form (q + delta)^2 / (4 delta) + max(kdot - delta, 0),
    # q = min(max(kdot, -delta), delta); finite at delta = 0 (h = max(kdot, 0))
    h = ca.fmax(kdot, 0.0) + ca.fmax(delta - ca.fabs(kdot), 0.0) ** 2 / (4.0 * delta + 1e-300)
    # the last period of the grid: the storage ends at p_N = b_N^2/m (formulas.v3_held_end);
    # its scale is the same 2 b_bar k_n/m, so the same smoothed max(kdot, 0) serves
    two_x_end, _ = formulas.v3_held_end(k0, d0, d1, st.mass, st.dt, 1.0)
    out.append(Condition("(27) held", two_x - c * h, s, norm, margin=HELD_MARGIN,
                         end=(two_x_end - c * h, s)))
    if _finite(st.held_cap):
        rise = (st.held_cap * (d0 + d1) - (d1 - d0), d0 + d1)
        out.append(Condition("held rise", *rise, 2 * st.d_max, end=rise))
    store = (k0 * (1 - st.dt * d0 / st.mass) * (1 - 2 * HELD_MARGIN) - (d1 - d0) / st.dt, k0)
    out.append(Condition("held storage", *store, st.k_max, end=store))
    return [cd for cd in out if cd.name not in st.omit] if st.omit else out


#: :func:`held_delta` gives a constant smoothing width only where the window's lower bound of the
#: held (27)'s scale is at least this fraction of its upper bound (the smoothing at most this
#: much narrower, relative to the scale, than HELD_SMOOTH s anywhere on the window).
HELD_DELTA_RANGE = 1e-2


def held_delta(s_lo: float, s_hi: float) -> Optional[float]:
    """A constant smoothing width of the held (27) for a window [N/(m s)], or None.

    h(kdot; delta) = max(kdot, 0) + max(delta - |kdot|, 0)^2 / (4 delta) is nondecreasing in delta
    (d/d delta of (delta - a)^2 / (4 delta) is (delta - a)(delta + a) / (4 delta^2) >= 0 for
    delta >= a = |kdot|), so with delta = HELD_SMOOTH s_lo <= HELD_SMOOTH s at every stage the
    condition Y >= c h admits every point the per-stage width admits, and h >= max(kdot, 0) keeps
    it sufficient for the held storage (:func:`v4`). A constant width has derivatives in kdot
    alone (paper_1d's stage derivatives 379 -> 323 instructions).

    Parameters
    ----------
    s_lo, s_hi : float
        Lower and upper bounds over the window of the scale s = (d_{n-1} + d_n) k_{n-1} / m of the
        held (27) [N/(m s)].

    Returns
    -------
    float or None
        HELD_SMOOTH s_lo, or None (the per-stage width) where s_lo <= 0, a bound is not finite, or
        s_lo < HELD_DELTA_RANGE s_hi.
    """
    if not (math.isfinite(s_lo) and math.isfinite(s_hi) and s_lo > 0.0 and s_lo >= HELD_DELTA_RANGE * s_hi):
        return None
    return HELD_SMOOTH * s_lo


#: Relative slack by which :func:`rise_implies` asks its bounds to hold (rounding of the bounds
#: themselves and a solver residual of the rise condition, ~1e-8, are far below it).
IMPLIED_SLACK = 1e-3


def rise_implies(cap: float, dt: float, mass: float, margin: float, d_hi: float, d_over_k: float) -> FrozenSet[str]:
    """V4's conditions that "held rise" implies on a window: "held storage" and "(29)".

    "held rise" of period n-1 -> n (the stage centred at n) is d_n - d_{n-1} <= cap (d_{n-1} + d_n),
    i.e. d_n (1 - cap) <= d_{n-1} (1 + cap) (any sign of d; 0 <= cap < 1). Then

    - d_n - d_{n-1} <= 2 cap d_{n-1} / (1 - cap), so "held storage" of the same stage,
      k_{n-1} (1 - dt d_{n-1}/m)(1 - 2 HELD_MARGIN) - (d_n - d_{n-1})/dt >= margin k_{n-1}, holds
      wherever (1 - 2 HELD_MARGIN)(1 - dt d_hi/m) - margin >= 2 cap/((1 - cap) dt) d_{n-1}/k_{n-1};
    - with "held rise" of period n -> n+1 too, d_{n+1} <= d_n (1 + cap)/(1 - cap) and
      d_{n-1} >= d_n (1 - cap)/(1 + cap), so ddot_n = (d_{n+1} - d_{n-1})/(2 dt) <=
      2 cap d_n / ((1 - cap^2) dt), and (29), k_n - ddot_n >= margin k_n, holds wherever
      1 - margin >= 2 cap / ((1 - cap^2) dt) d_n/k_n.

    Both are asked with a relative IMPLIED_SLACK more, for every sample of the window, from
    upper bounds of d and of d/k over the window's variable bounds and fixed samples (k > 0).
    The caller checks that every stage centred on a sample with (29) has "held rise" on both of
    its periods (on the window's last stage the second period is that of its two fixed samples).
    The feasible set is then the same with and without the implied rows: the design, the
    checker's (29) and the held storage are unchanged, with fewer rows to solve with.

    Parameters
    ----------
    cap : float
        Rise cap of the held V3 storage [-] (:attr:`Stencil.held_cap`).
    dt : float
        Period [s].
    mass : float
        Mass [kg].
    margin : float
        The designer's relative safety margin of both conditions [-].
    d_hi : float
        Upper bound of the damping on the window [N s/m].
    d_over_k : float
        Upper bound of d / k on the window [s].

    Returns
    -------
    frozenset of str
        The implied conditions' names (empty where cap is not in [0, 1) or a bound is not finite).
    """
    if not (0.0 <= cap < 1.0 and math.isfinite(d_hi) and math.isfinite(d_over_k) and dt > 0.0):
        return frozenset()
    out = set()
    need = (1.0 + IMPLIED_SLACK) * d_over_k
    if (1.0 - 2.0 * HELD_MARGIN) * (1.0 - dt * d_hi / mass) - margin >= need * 2.0 * cap / ((1.0 - cap) * dt):
        out.add("held storage")
    if 1.0 - margin >= need * 2.0 * cap / ((1.0 - cap * cap) * dt):
        out.add("(29)")
    return frozenset(out)


def v2(st: Stencil) -> List[Condition]:
    """(13) 2 alpha k - kdot - alpha ddot >= 0 [N/(m s)] (and alpha-monotone with free damping).

    Also (13) over each period, with the differences of the held profile (forward from the centre
    sample and backward to it): the sampled-data condition of V2 tends to these as dt -> 0
    (docs/sampled.md), and a margin of SAMPLED_MARGIN on them, with the design's alpha a fraction
    SAMPLED_ALPHA below the desired min d / max m (so that (12) is strict), makes the designed
    profile pass ``vicopt check --sampled`` at the controller rate. They also remove the odd-even
    mode that central differences cannot see.
    """
    k, dd = st.k[1], st.first(st.d)
    t = formulas.v2(k, st.d[1], st.first(st.k), dd, st.mass, st.alpha)
    # normaliser [N/(m s)]: 2 alpha k_max; with alpha = 0 (a desired damping of 0), where (13) is
    # -kdot >= 0, the rate k_max / dt of a full step in one sample (a zero normaliser made the
    # constraint values infinite)
    positive = st.alpha > 0 if st.alpha_positive is None else st.alpha_positive
    norm = 2 * st.alpha * st.k_max if positive else st.k_max / st.dt
    out = [Condition("(13)", *t["(13)"], norm)]
    for name, i in (("(13) period n", 1), ("(13) period n-1", 0)):
        kp, dp = (st.k[i + 1] - st.k[i]) / st.dt, (st.d[i + 1] - st.d[i]) / st.dt
        held = formulas.v2(st.k[i], st.d[i], kp, dp, st.mass, st.alpha)["(13)"]
        out.append(Condition(name, *held, norm, margin=SAMPLED_MARGIN))
    if st.free_damping:
        out.append(Condition("alpha-monotone", 2 * k - dd, 2 * k, 2 * st.k_max))
    return out


def v3(st: Stencil) -> List[Condition]:
    """(25) c >= 0 [N/m]; (26) d - b >= 0 [N s/m]; (27) (b/m)(k - bdot) - cdot/2 >= 0 [N/(m s)].

    (26) also at the last sample N (on the stage centred there, ``Condition.end``): the checker
    evaluates it at every sample, and a free end left b_N unbounded above (r9-187 of the random
    suite: b_N - d_N = 0.0155 N s/m).

    With ``held_b_margin`` set, also the conditions under which the held V3 storage with the
    design's own b (:func:`vicopt.sampled.held_storage_b`, ``check_sampled(profile, "v3")``)
    certifies the profile as the controller applies it, for the period from the stencil's first
    sample to its centre (and, on the stage centred at N, the grid's last period N-1 -> N,
    where p_N = b_N^2/m), each the leading order of one direction of the period's form
    (docs/sampled.md, "What the derivation needs of b"):

    - "(27) held b": the e direction, 2 X_n >= HELD_MARGIN 2 b_bar k_n/m (formulas.v3_held_b;
      formulas.v3_held_b_end at the last period);
    - "held b" instead of (26): b_n <= (1 - eps) smin(d_{n-1}, d_n) <= (1 - eps) min(d_{n-1}, d_n),
      eps = held_b_margin: d_n - b_n and d_{n-1} - b_n >= eps d, the velocity and the force
      directions (formulas.v3_held_b_state "b_n", "b_n+1"), and (26) with it;
    - "held storage b": P_n >= 0 on the forward difference, with HELD_MARGIN.
    """
    t = formulas.v3(st.k[1], st.d[1], st.b[1], st.first(st.k), st.first(st.d), st.first(st.b), st.second(st.b),
                    st.mass)
    norm30 = st.d_max * st.k_max / st.mass
    out = [Condition("(25)", *t["(25)"], st.k_max)]
    eps = st.held_b_margin
    if eps is None:
        out.append(Condition("(26)", *t["(26)"], st.d_max, margin=0.0, end=(st.d[1] - st.b[1], st.d[1])))
    else:
        # "held b": b_n <= (1 - eps) smin(d_{n-1}, d_n), smin(a, c) = (a + c)/2 - sqrt(((a - c)/2)^2 +
        # delta^2) <= min(a, c), delta = eps (a + c)/2: one smooth condition for d_{n-1} - b_n and
        # d_n - b_n >= eps d (formulas.v3_held_b_state "b_n+1" of period n-1 and "b_n" of period
        # n), which implies (26). As two conditions they are nearly parallel wherever d is
        # constant and b at its cap (the same variable b_n, d_{n-1} ~ d_n): the interior point
        # crawled at mu 1.5e-4 to its iteration limit on a 62-sample window of r9-067.
        b1 = st.b[1]
        a_, c_ = st.d[0], st.d[1]
        half = 0.5 * (a_ + c_)
        smin = half - ca.sqrt(0.25 * (a_ - c_) ** 2 + (eps * half) ** 2)
        cap = ((1.0 - eps) * smin - b1, half)
        out.append(Condition("held b", *cap, st.d_max, end=cap))
    out.append(Condition("(27)", *t["(27)"], norm30, margin=0.5 * V4_MARGIN))
    if eps is None:
        return out
    (k0, k1, _), (d0, d1, _), (b0, b1, b2) = st.k, st.d, st.b
    two_x = formulas.v3_held_b(k0, k1, d0, d1, b0, b1, b2, st.mass, st.dt)
    two_x_end = formulas.v3_held_b_end(k0, d0, b0, b1, st.mass, st.dt)
    out.append(Condition("(27) held b", *two_x, 2 * norm30, margin=HELD_MARGIN, end=two_x_end))
    state = formulas.v3_held_b_state(k0, d0, b0, b1, st.mass, st.dt)
    out.append(Condition("held storage b", *state["storage"], st.k_max, margin=HELD_MARGIN, end=state["storage"]))
    return out


STRATEGIES: Dict[str, Callable[[Stencil], List[Condition]]] = {"v2": v2, "v3": v3, "v4": v4}
