"""Lower bounds of the tracking objective [s] (:func:`.axis.objective_value`) of one axis, by which
V3 skips a candidate's solve where it cannot win (:mod:`.run`, ``docs/designer.md`` "V3: candidates
per axis").

- :func:`objective_floor`: the objective's minimum with no passivity condition and no window, k
  within the stiffness box [min kbar, max kbar] that every window imposes; a lower bound for the
  V4, V3 and V2 designs alike. Unbounded, the minimum is one banded least-squares solve
  (:func:`_smoothing_minimum`); in the box it is bounded from below by the Lagrangian dual value
  at the multipliers of a small banded interior point (:func:`_box_smoothing_minimum`).
- :func:`window_floor`: the same minimum over one window's samples, the rest at the desired
  values, k within that window's box: a lower bound of the window's part of the objective, by
  which V3 keeps the V4 optimum on a window instead of solving it again with b free.
- :func:`v2_objective_bound`: a lower bound of the V2 candidate's objective from (13), which caps
  how fast k + alpha d can rise, and (damping by ratio) k itself: k_{n+1} <= (1 + 2 alpha dt)
  k_n, a linear condition under which the box minimum above is a convex quadratic program
  (:func:`_rate_box_smoothing_minimum`, bounded from below at its dual multipliers as the box
  minimum); with explicit damping k_n + alpha L <= k_0 + alpha d_0 + 2 alpha dt sum_{j<n} k_j
  (L a lower bound of d), the same kind of program in the partial sums of k
  (:func:`_cumulative_rate_minimum`).

Own code rather than a library's: the box minimum must be a proven lower bound (weak duality at
multipliers >= 0, whatever the iterations reach) in O(N) over up to 1e5 samples with a
pentadiagonal Hessian; scipy's bounded least squares is dense (0.4-15 s at N = 120-150) and it is
the test's reference (``tests/test_designer_v3_skips.py``).
"""

from __future__ import annotations

from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np
from scipy.linalg import cho_solve_banded, cholesky_banded

from ..problem import DesignOptions, Problem
from ..profile import AxisProfile
from .axis import objective_span

def _pivot_minimum(parts: Callable, hi: float, points: int = 65, rounds: int = 6, enough: float = np.inf) -> float:
    """A lower bound of min over v in [0, hi] of A(v) + B(v), ``parts(v) -> (A, B)`` for an array v,
    A non-increasing and B non-decreasing in v (see :func:`v2_objective_bound`): on a grid v_0 <
    ... < v_M of the interval, A(v) + B(v) >= A(v_{i+1}) + B(v_i) on [v_i, v_{i+1}]; the interval
    that gives the smallest of these is refined the same way (its sub-interval bounds are no
    smaller), ``rounds`` times at most, until that bound is within 1e-3 of a value A + B attains
    or an interval not refined gives less; the bound is the smallest over the intervals. After
    each round that smallest is a lower bound already (refining raises it only): it is returned
    once it reaches ``enough`` (the caller compares the bound with that value only)."""
    lo, best, others = 0.0, np.inf, np.inf
    for _ in range(rounds):
        v = np.linspace(lo, hi, points)
        A, B = parts(v)
        bounds = A[1:] + B[:-1]
        i = int(np.argmin(bounds))
        others = min(others, float(np.min(np.delete(bounds, i))))  # intervals not refined
        if min(float(bounds[i]), others) >= enough:
            return min(float(bounds[i]), others)
        best = min(best, float(np.min(A + B)))
        lo, hi = float(v[i]), float(v[i + 1])
        if best - bounds[i] <= 1e-3 * best or others <= bounds[i]:
            break
    return min(float(bounds[i]), others)


def _error_parts(kb_after: np.ndarray, ga: np.ndarray, kb_before: np.ndarray, gb: np.ndarray, k_of: Callable
                 ) -> Callable:
    """parts(v) -> (A, B) of :func:`_pivot_minimum`: A(v) = sum (kbar_n - k_of(v ga_n))_+^2 over the
    samples after the pivot, B(v) = sum (k_of(v gb_n) - kbar_n)_+^2 over those before [(N/m)^2]."""

    def parts(v):
        v = np.asarray(v, float)[:, None]
        e1 = np.maximum(kb_after - k_of(v * ga), 0.0)
        e0 = np.maximum(k_of(v * gb) - kb_before, 0.0)
        return np.sum(e1 * e1, axis=1), np.sum(e0 * e0, axis=1)

    return parts


#: Smallest rise of z = log(k + alpha d) - n log(1 + 2 alpha dt) over an ascent of a continuous
#: desired profile for which :func:`v2_objective_bound` evaluates a bound (smaller ascents are
#: left out, which keeps it a lower bound): 1e-3, a relative excess of 0.1 % of the V2 rate.
V2_ASCENT_MIN = 1e-3


def v2_objective_bound(problem: Problem, name: str, opts: DesignOptions, alpha: float, des: AxisProfile,
                       enough: float = np.inf, points: Sequence[np.ndarray] = ()) -> float:
    """A lower bound of the ``track`` objective [s] (:func:`.axis.objective_value`) of any profile
    of axis ``name`` that V3's V2 candidate can return; 0 where none is derived.

    The V2 design imposes (13) over every period that touches a free sample, with the held
    profile's forward differences (``storages.v2``, "(13) period n", with a margin >= 0): 2 alpha
    k_n - (k_{n+1} - k_n)/dt - alpha (d_{n+1} - d_n)/dt >= 0. With u = k + alpha d and d >= 0
    that is u_{n+1} <= lam u_n, lam = 1 + 2 alpha dt. Every switch (a sample where the desired
    level changes) is a free sample of its window (``windows.initial_windows``: lo <= s <= hi;
    merging and growing only widen), so every period over which the desired level changes
    touches a free sample, and over the others (k, d) is constant, where the same holds: u_{n+1}
    <= lam u_n over every period. With the damping-ratio rule d = 2 zeta sqrt(m k) at every
    sample (coupled windows and desired levels alike), u = phi(k) = k + g sqrt(k), g = 2 alpha
    zeta sqrt(m), increasing, and k = phi^-1(u). Around a pivot sample s, with v = u_{s-1}:
    k_n <= phi^-1(v lam^(n - s + 1)) for n >= s and k_n >= phi^-1(v lam^-(s - 1 - n)) for n < s,
    so the tracking error over sets of samples after and before s is at least A(v) + B(v), the
    distances to those bounds (A non-increasing in v, B non-decreasing), minimised over v by
    :func:`_pivot_minimum`. The sets of different pivots are disjoint, so their bounds add up;
    the curvature term (>= 0) is left out.

    - Step schedules: a pivot at each rising switch s (kbar from a to c > a), after it the samples
      to the next switch, before it those from the previous switch (when that switch is not
      itself a rise, whose samples after it are counted there); v <= phi(c) at the minimum.
    - Continuous profiles: in z_n = log phi(kbar_n) - n log lam a feasible profile is
      non-increasing; on each ascent of z (samples p .. q, z rising, by at least V2_ASCENT_MIN) a
      pivot at the first sample s where z reaches its midpoint, before it p .. s - 1, after it s
      to the start of the next ascent; v <= v* = max_{n >= s} phi(kbar_n) / lam^(n - s + 1) (A = 0
      beyond it) and v <= phi(kbar_0) lam^(s - 1) (the chain from the first sample, the desired
      value). Only the interior samples 1 .. N - 1 count.
    - The rate floor (:func:`_v2_rate_floor`), tighter where the curvature term or several rises
      matter (r9-195 of the random suite: 0.047 against the pivots' 1.8e-6, the V2 candidate
      0.063): on a rise k_{n+1} > k_n the damping-ratio rule makes d_{n+1} >= d_n, so (13) gives
      k_{n+1} - k_n <= 2 alpha dt k_n; on a fall k_{n+1} <= k_n <= lam k_n (k >= 0). So k_{n+1}
      <= lam k_n over every period (over the periods that touch no free sample k is constant),
      a linear condition; with the stiffness box of :func:`objective_floor`, which V2's feasible
      set is within, the minimum of the whole objective (the curvature term included) over these
      conditions is a convex quadratic program, bounded from below at its dual multipliers
      (:func:`_rate_box_smoothing_minimum`). The bound returned is the larger of the two.

    - Explicit damping (:func:`_explicit_v2_floor`; a window can be made free, where d has no
      upper bound, so neither k = phi^-1(u) nor the rate floor holds): d >= L on every sample
      (:func:`_explicit_damping_floor`), so k_n <= u_n - alpha L, and u_{n+1} <= u_n + 2 alpha dt
      k_n over every period (as above), u_0 = kbar_0 + alpha dbar_0: k_n + alpha L <= u_0 + 2
      alpha dt sum_{j<n} k_j whatever d does before (a damping raised early banks the rise).
      The minimum of the whole objective within the stiffness box under that linear condition
      is a convex quadratic program, bounded from below at its dual multipliers
      (:func:`_cumulative_rate_minimum`). Random suite, all 129 explicit-damping axes of seeds
      9, 31, 73 whose V2 candidate V3 solved: the bound is below that candidate's objective on
      every one (0.3-99.9 % of it) and excludes it on 38.

    Only with coupled damping (``opts.damping``; free damping has its d terms): 0 otherwise, and
    the caller solves V2. A solution that a fallback solver returns outside its constraints by
    its tolerance is not covered.

    Parameters
    ----------
    problem : Problem
        Grid (dt [s]) and the axis's mass [kg] and damping ratio.
    name : str
        Axis name.
    opts : DesignOptions
        Design options (the damping mode).
    alpha : float
        alpha of V2 [1/s], as V3's V2 candidate runs with it.
    des : AxisProfile
        Desired kbar[n] [N/m], dbar[n] [N s/m] of the axis.
    enough : float, optional
        [s] Where the bound is only compared with this value: the rate floor is not computed
        where the pivots reach it, and its iterations stop once the answer is known (as
        :func:`objective_floor`'s); default inf.
    points : sequence of ndarray, optional
        Stiffness series k[n] [N/m] of the axis (V3's other candidates): where one is a feasible
        point of the rate floor's quadratic program with an objective below ``enough``
        (:func:`_rate_feasible_below`), that program's minimum, hence its dual bound, is below
        ``enough`` too, and the rate floor is not computed: the pivots' bound is returned, below
        ``enough`` as the larger of the two would be (the same answer to bound < enough).

    Returns
    -------
    float
        The bound [s], in the unit of :func:`.axis.objective_value`; 0 where none is derived.
    """
    spec = problem.axes[name]
    if opts.damping != "coupled" or alpha <= 0:
        return 0.0
    if spec.damping_ratio is None:  # explicit damping
        sk = objective_span(des.k)
        if np.isfinite(enough) and any(_cumulative_feasible_below(des.k, des.d, k, problem.dt, opts, alpha, spec.mass,
                                                                  sk, enough) for k in points):
            return 0.0
        return _explicit_v2_floor(des.k, des.d, problem.dt, opts, alpha, spec.mass, sk, enough)
    kbar, dt = des.k, problem.dt
    sk = objective_span(kbar)
    g = 2.0 * alpha * float(spec.damping_ratio) * np.sqrt(spec.mass)
    lam = 1.0 + 2.0 * alpha * dt

    def k_of(u):  # phi^-1
        r = 0.5 * (np.sqrt(g * g + 4.0 * np.maximum(u, 0.0)) - g)
        return r * r

    if not problem.desired_is_steps(name):
        pivots = dt * _continuous_v2_bound(kbar, g, lam, k_of) / (sk * sk)
    else:
        pivots = _steps_v2_bound(problem, name, kbar, g, lam, k_of, sk, enough)
    if pivots >= enough:
        return pivots
    if np.isfinite(enough) and any(_rate_feasible_below(kbar, k, problem.dt, opts, lam, sk, enough) for k in points):
        return pivots
    return max(pivots, _v2_rate_floor(kbar, problem.dt, opts, lam, sk, enough))


#: Relative margin below ``enough`` that :func:`_rate_feasible_below` requires of a point's value
#: (the rate floor's dual bound is its program's minimum to rounding, ~1e-12 relative).
RATE_POINT_RTOL = 1e-9


def _rate_box(kbar: np.ndarray, sk: float) -> Tuple[np.ndarray, float, float]:
    """The rate floor's normalised target kbar / S_k and its box [lo, hi] (that of
    :func:`objective_floor`, widened alike)."""
    target = kbar / sk
    lo, hi = float(np.min(kbar)) / sk, float(np.max(kbar)) / sk
    widen = FLOOR_BOX_WIDEN * (hi - lo) + 1e-9 * max(abs(hi), 1.0 / sk)
    return target, lo - widen, hi + widen


def _rate_feasible_below(kbar: np.ndarray, k: np.ndarray, dt: float, opts: DesignOptions, lam: float, sk: float,
                         enough: float) -> bool:
    """Whether the stiffness series ``k`` [N/m] is a feasible point of :func:`_v2_rate_floor`'s
    quadratic program (x = k / S_k: x_0 = kbar_0 / S_k, every x_n in its box, x_{n+1} <= lam x_n
    over every period) whose objective there (the program's own, :func:`_smoothing_value` [s])
    is below ``enough`` / (1 + RATE_POINT_RTOL). Then the program's minimum is below it, and so
    is its dual bound (weak duality): the rate floor cannot reach ``enough``."""
    x = np.asarray(k, float) / sk
    target, lo, hi = _rate_box(kbar, sk)
    if x.shape != target.shape or len(x) < 3 or x[0] != target[0] or not np.all(np.isfinite(x)):
        return False
    if float(np.min(x[1:])) < lo or float(np.max(x[1:])) > hi or not np.all(x[1:] <= lam * x[:-1]):
        return False
    value, _ = _smoothing_value(target, float(opts.regularisation) / dt ** 4, x[1:])
    return dt * value < enough / (1.0 + RATE_POINT_RTOL)


def _v2_rate_floor(kbar: np.ndarray, dt: float, opts: DesignOptions, lam: float, sk: float, enough: float) -> float:
    """The rate part of :func:`v2_objective_bound` [s]: the minimum of the objective (tracking and
    curvature terms, k_0 = kbar_0) over k within the stiffness box of :func:`objective_floor`
    (widened alike) and k_{n+1} <= lam k_n over every period, by
    :func:`_rate_box_smoothing_minimum` on kbar / S_k (the rate condition is homogeneous)."""
    target, lo, hi = _rate_box(kbar, sk)
    return _rate_box_smoothing_minimum(target, dt, float(opts.regularisation), lo, hi, lam, enough)


def _steps_v2_bound(problem: Problem, name: str, kbar: np.ndarray, g: float, lam: float, k_of: Callable,
                    sk: float, enough: float = np.inf) -> float:
    """The step-schedule pivots of :func:`v2_objective_bound` [s] (one pivot at each rising switch).
    With one pivot and a finite ``enough`` [s], :func:`_pivot_minimum` stops refining once its
    bound reaches ``enough`` (random suite r9-087 axis y: 0.37 s against an ``enough`` of 0.018
    s, 64 ms with every round); where it does not, the bound is the one without ``enough``."""
    dt = problem.dt
    N = len(kbar) - 1
    sw = [int(s) for s in problem.desired_switches(name)]
    edges = [0] + sw + [N + 1]
    pivots = []
    for j, s in enumerate(sw):
        a, c = float(kbar[s - 1]), float(kbar[s])
        if c <= a:
            continue
        prev_rise = j > 0 and kbar[sw[j - 1]] > kbar[sw[j - 1] - 1]
        after = np.arange(max(s, 1), min(edges[j + 2], N))  # interior samples s .. next switch - 1
        before = np.arange(max(edges[j], 1), s) if not prev_rise else np.arange(0)
        ga = lam ** (after - s + 1.0)
        gb = lam ** -(s - 1.0 - before)
        pivots.append((_error_parts(c, ga, a, gb, k_of), c + g * np.sqrt(c)))
    scale = dt / (sk * sk)
    if len(pivots) == 1:
        return scale * _pivot_minimum(*pivots[0], enough=enough / scale)
    total = 0.0
    for parts, hi in pivots:
        total += _pivot_minimum(parts, hi)
    return scale * total


def _continuous_v2_bound(kbar: np.ndarray, g: float, lam: float, k_of: Callable) -> float:
    """The continuous-profile part of :func:`v2_objective_bound`: a lower bound of sum_{n=1}^{N-1}
    (kbar_n - k_n)^2 [(N/m)^2] over the profiles with u_{n+1} <= lam u_n, u = phi(k), k_0 = kbar_0."""
    N = len(kbar) - 1
    if N < 3:
        return 0.0
    n = np.arange(N + 1, dtype=float)
    ubar = kbar + g * np.sqrt(np.maximum(kbar, 0.0))
    with np.errstate(divide="ignore"):
        z = np.log(np.maximum(ubar, 1e-300)) - n * np.log(lam)
    up = np.diff(z) > 0.0  # period n -> n + 1 rises
    # ascents: maximal runs of rising periods, samples p .. q
    starts = np.flatnonzero(up & ~np.concatenate(([False], up[:-1])))
    ends = np.flatnonzero(up & ~np.concatenate((up[1:], [False]))) + 1
    keep = z[ends] - z[starts] >= V2_ASCENT_MIN
    starts, ends = starts[keep], ends[keep]
    total = 0.0
    for j, (p, q) in enumerate(zip(starts, ends, strict=True)):
        mid = 0.5 * (z[p] + z[q])
        s = int(p + 1 + np.flatnonzero(z[p + 1:q + 1] >= mid)[0])
        stop = int(starts[j + 1]) if j + 1 < len(starts) else N
        after = np.arange(s, min(stop, N))  # interior samples s .. next ascent - 1
        before = np.arange(max(int(p), 1), s)
        if after.size == 0:
            continue
        ga = lam ** (after - s + 1.0)
        gb = lam ** -(s - 1.0 - before)
        hi = min(float(np.max(ubar[after] / ga)), float(ubar[0] * lam ** (s - 1.0)))
        total += _pivot_minimum(_error_parts(kbar[after], ga, kbar[before], gb, k_of), hi, points=33, rounds=5)
    return total


def _smoothing_system(target: np.ndarray, dt: float, rho: float, nl: int = 1, nr: int = 0
                      ) -> Tuple[np.ndarray, np.ndarray, float]:
    """The quadratic of :func:`_smoothing_minimum` in y = x_nl .. x_(M - nr), the first ``nl`` and
    last ``nr`` samples fixed at the target (M = len(target) - 1): its Hessian's half H (f(y) =
    y^T H y - 2 r^T y + const) in upper banded form (rows 0-2), r, and c = rho / dt^4 [-] (rho
    [s^4], dt [s])."""
    M = len(target) - 1
    c = rho / dt ** 4
    # H over x_0 .. x_M in upper banded form (tracking at 1 .. M - 1, curvature centred there)
    diag = np.zeros(M + 1)
    diag[0:M - 1] += 1.0
    diag[1:M] += 4.0
    diag[2:M + 1] += 1.0
    off1 = np.zeros(M)
    off1[0:M - 1] -= 2.0
    off1[1:M] -= 2.0
    track = np.zeros(M + 1)
    track[1:M] = 1.0
    ab = np.zeros((3, M + 1))
    ab[2] = c * diag + track
    ab[1, 1:] = c * off1
    ab[0, 2:] = c
    # the fixed samples' couplings move to the right-hand side: r = (P target - H x_fixed)[free]
    xf = np.asarray(target, float).copy()
    xf[nl:M + 1 - nr] = 0.0
    hx = ab[2] * xf
    hx[:-1] += ab[1, 1:] * xf[1:]
    hx[1:] += ab[1, 1:] * xf[:-1]
    hx[:-2] += ab[0, 2:] * xf[2:]
    hx[2:] += ab[0, 2:] * xf[:-2]
    rhs = (track * target - hx)[nl:M + 1 - nr].copy()
    ab = ab[:, nl:M + 1 - nr].copy()
    ab[1, 0] = 0.0  # couplings of the first free samples with the fixed ones before them
    ab[0, 0:2] = 0.0
    return ab, rhs, c


def _smoothing_value(target: np.ndarray, c: float, y: np.ndarray, nl: int = 1, nr: int = 0
                     ) -> Tuple[float, np.ndarray]:
    """f(y) = sum_{n=1}^{M-1} [(target_n - x_n)^2 + c (x_{n+1} - 2 x_n + x_{n-1})^2], x = (target_0
    .. target_(nl-1), y, the last nr targets), and its gradient in y (evaluated directly, not
    from H)."""
    M = len(target) - 1
    x = np.concatenate((target[:nl], y, target[M + 1 - nr:]))
    second = x[2:] - 2.0 * x[1:-1] + x[:-2]
    value = float(np.sum((target[1:M] - x[1:M]) ** 2) + c * np.sum(second * second))
    # gradient in x: 2 P (x - target) + 2 c (D^T D x), then its free entries
    dtd = (np.concatenate((second, [0.0, 0.0])) - 2.0 * np.concatenate(([0.0], second, [0.0]))
           + np.concatenate(([0.0, 0.0], second)))
    g = 2.0 * c * dtd
    g[1:M] += 2.0 * (x[1:M] - target[1:M])
    return value, g[nl:M + 1 - nr]


def _dual_value(target: np.ndarray, c: float, factor: np.ndarray, rhs: np.ndarray, zl: np.ndarray, zu: np.ndarray,
                lo: float, hi: float, nl: int = 1, nr: int = 0) -> float:
    """The Lagrangian dual function of min f(y) over lo <= y <= hi (f of :func:`_smoothing_value`)
    at multipliers zl, zu >= 0 of y >= lo and y <= hi: min over every y of f(y) - zl^T (y - lo) -
    zu^T (hi - y), at most the box minimum for any such multipliers (weak duality). The
    minimiser solves 2 H y = 2 r + zl - zu (``factor``: H's banded Cholesky factor); the value
    is that at the computed y less the Newton decrement G^T H^-1 G / 4 (G the gradient of the
    Lagrangian there), the minimum whatever the solve's rounding in y (a quadratic)."""
    w = zl - zu
    y = cho_solve_banded((factor, False), rhs + 0.5 * w)
    value, g = _smoothing_value(target, c, y, nl, nr)
    G = g - w
    return (value - float(w @ y) + lo * float(np.sum(zl)) - hi * float(np.sum(zu))
            - 0.25 * float(G @ cho_solve_banded((factor, False), G)))


def _smoothing_minimum(target: np.ndarray, dt: float, rho: float, nl: int = 1, nr: int = 0) -> float:
    """min over x with x_0 = target_0 of sum_{n=1}^{N-1} dt [(target_n - x_n)^2 + rho
    (central_second(x)_n)^2] [s, for a dimensionless ``target``]: the tracking objective of one
    series with no condition but its first sample (every design starts at the desired value);
    with ``nl``, ``nr``: the first nl and the last nr samples fixed at the target (a window
    between fixed samples, :func:`window_floor`).

    A strictly convex quadratic in y = x_1 .. x_N (rho > 0, N >= 2: its Hessian 2 H, H = P +
    (rho / dt^4) D^T D restricted to y, P the identity on samples 1 .. N-1, D the second
    difference, is positive definite: P y = 0 and D x = 0 with x_0 fixed leave y = 0 only if
    x_0 = 0, and H does not depend on x_0; more fixed samples restrict y further), solved by one
    banded Cholesky factorisation; the value is that of the computed point less the Newton
    decrement g^T H^-1 g / 4 (g its gradient), which is the minimum whatever the solve's
    rounding in y (exact for a quadratic). 0 for rho = 0 or N < 2 (the target itself)."""
    N = len(target) - 1
    if rho <= 0 or N < 2:
        return 0.0
    ab, rhs, c = _smoothing_system(target, dt, rho, nl, nr)
    zero = np.zeros(len(rhs))
    return max(dt * _dual_value(target, c, cholesky_banded(ab), rhs, zero, zero, 0.0, 0.0, nl, nr), 0.0)


#: Relative duality gap at which :func:`_box_smoothing_minimum` stops, and its iteration limit (it
#: returns the best dual value reached either way, a lower bound whatever the gap).
BOX_GAP_RTOL = 1e-10
BOX_MAX_ITER = 60


def _box_smoothing_minimum(target: np.ndarray, dt: float, rho: float, lo: float, hi: float,
                           enough: float = np.inf, nl: int = 1, nr: int = 0) -> float:
    """The lower bound of :func:`_box_smoothing_bracket` [s]."""
    return _box_smoothing_bracket(target, dt, rho, lo, hi, enough, nl, nr)[0]


def _box_smoothing_bracket(target: np.ndarray, dt: float, rho: float, lo: float, hi: float,
                           enough: float = np.inf, nl: int = 1, nr: int = 0,
                           state: Optional[dict] = None) -> Tuple[float, float]:
    """(lower, upper) [s]: lower as below; upper the objective at a point in the box (the last
    iterate clipped into it, the smallest such value seen; inf where none is evaluated), at least
    the minimum.

    A lower bound, within BOX_GAP_RTOL of it where the iterations converge, of the minimum of
    :func:`_smoothing_minimum`'s objective [s] over lo <= x_n <= hi (n = 1 .. N; lo <= target_0
    <= hi), by a primal-dual interior point on the box-constrained quadratic (Mehrotra's
    predictor-corrector, one banded Cholesky factorisation of 2 H + diag(z / s) an iteration,
    O(N)). The value returned is not the interior point's objective but the largest Lagrangian
    dual value (:func:`_dual_value`) at its multipliers, which are >= 0 at every iterate: each is
    a proven lower bound (weak duality), so the bound is valid whether or not the iterations
    converge. At least :func:`_smoothing_minimum` (multipliers 0). Where hi - lo <= 0, that.

    ``enough`` [s]: the iterations stop once the bound reaches it, or once the objective at the
    iterate clipped into the box (a feasible point: at least the box minimum) is below it, where
    no bound can reach it (the caller's question, whether the minimum is at least ``enough``, is
    answered either way); none runs where the unconstrained minimum clipped into the box is
    below it (the lower bound returned then that of :func:`_smoothing_minimum`). ``nl``, ``nr``:
    as :func:`_smoothing_minimum` (the box on the free samples only).

    ``state``: a dict (empty at the first call) in which the call leaves where its iterations
    stopped; a later call with the same series and box but another ``enough`` resumes there. The
    iterates do not depend on ``enough`` (only where they stop does), so the resumed call gives
    the answer a fresh one would: where the saved iterate already decides its ``enough`` it
    stops there (its bound or point holds for the fresh iterations too: they never pass a bound
    >= enough above a point < enough), else it continues the same iterations (r31-152 of the
    random suite, V3 asks at 0.0095394 then 0.0095067: 35 + 36 ms fresh, 35 + 2 ms resumed)."""
    st = {} if state is None else state
    if "done" in st:  # the iterations have ended (or never ran): the same answer for any enough
        return st["done"]
    if "factor" not in st:
        N = len(target) - 1
        if rho <= 0 or N < 2:
            st["done"] = (0.0, np.inf)
            return st["done"]
        ab, rhs, c = _smoothing_system(target, dt, rho, nl, nr)
        factor = cholesky_banded(ab)
        zero = np.zeros(len(rhs))
        best = _dual_value(target, c, factor, rhs, zero, zero, 0.0, 0.0, nl, nr)
        width = hi - lo
        if not width > 0:
            st["done"] = (max(dt * best, 0.0), np.inf)
            return st["done"]
        y = cho_solve_banded((factor, False), rhs)
        if float(np.min(y)) >= lo and float(np.max(y)) <= hi:  # the unconstrained minimum is in the box
            st["done"] = (max(dt * best, 0.0), dt * _smoothing_value(target, c, y, nl, nr)[0])
            return st["done"]
        # the unconstrained minimum clipped into the box, a feasible point: where it is below
        # enough, no bound reaches enough and the iterations would only find that out (the
        # answer the same; a step's ringing clipped, r9-182 of the random suite: 7.5 -> 1 ms)
        clipped = dt * _smoothing_value(target, c, np.clip(y, lo, hi), nl, nr)[0]
        st.update(ab=ab, rhs=rhs, c=c, factor=factor, best=best, y=y, clipped=clipped)
    if "it" not in st:  # the iterations not started
        if np.isfinite(enough) and st["clipped"] < enough:
            return max(dt * st["best"], 0.0), st["clipped"]
        width = hi - lo
        y = np.clip(st["y"], lo + 1e-2 * width, hi - 1e-2 * width)
        _, g = _smoothing_value(target, st["c"], y, nl, nr)
        mu = max(1e-2 * float(np.mean(np.abs(g))) * width, 1e-300)
        sl, su = y - lo, hi - y
        st.update(it=0, y=y, sl=sl, su=su, zl=mu / sl, zu=mu / su, upper=np.inf)
    ab, rhs, c, factor = st["ab"], st["rhs"], st["c"], st["factor"]
    nfree = len(rhs)  # free samples
    best, upper = st["best"], st["upper"]  # upper: the objective at the iterate clipped into the box, where evaluated
    y, sl, su, zl, zu = st["y"], st["sl"], st["su"], st["zl"], st["zu"]

    def longest(x, dx):  # the largest step in [0, 1] that keeps x + a dx >= 0
        neg = dx < 0
        return min(1.0, float(np.min(-x[neg] / dx[neg]))) if neg.any() else 1.0

    ended = True  # the iterations ended for a reason other than enough (converged, stalled, the limit)
    it = st["it"]
    while it < BOX_MAX_ITER:
        value, g = _smoothing_value(target, c, y, nl, nr)
        gap = float(zl @ sl + zu @ su)
        if value - best <= BOX_GAP_RTOL * abs(value) or not gap > 1e-15 * abs(value):
            break
        if dt * best >= enough:
            ended = False
            break
        if np.isfinite(enough):
            upper = min(upper, dt * _smoothing_value(target, c, np.clip(y, lo, hi), nl, nr)[0])
            if upper < enough:
                ended = False
                break
        rd = g - zl + zu
        M = 2.0 * ab
        M[2] += zl / sl + zu / su
        try:
            F = cholesky_banded(M)
        except (np.linalg.LinAlgError, ValueError):  # rounding: stop with the bound reached
            break

        def newton(rcl, rcu, F=F, rd=rd, sl=sl, su=su, zl=zl, zu=zu):
            # (2 H + Z_l / S_l + Z_u / S_u) dy = -rd + rcl / s_l - rcu / s_u, rc the complementarity
            # residuals; the multipliers' steps from the linearised z s = target
            dy = cho_solve_banded((F, False), -rd + rcl / sl - rcu / su)
            return dy, (rcl - zl * dy) / sl, (rcu + zu * dy) / su

        dya, dzla, dzua = newton(-zl * sl, -zu * su)  # predictor (affine scaling)
        ap = min(longest(sl, dya), longest(su, -dya))
        ad = min(longest(zl, dzla), longest(zu, dzua))
        gap_a = float((zl + ad * dzla) @ (sl + ap * dya) + (zu + ad * dzua) @ (su - ap * dya))
        target_mu = (max(gap_a, 0.0) / gap) ** 3 * gap / (2 * nfree)
        dy, dzl, dzu = newton(target_mu - zl * sl - dya * dzla, target_mu - zu * su + dya * dzua)
        ap = 0.995 * min(longest(sl, dy), longest(su, -dy))
        ad = 0.995 * min(longest(zl, dzl), longest(zu, dzu))
        # the slacks are variables of their own (y - lo rounds to 0 near a bound that is a level)
        y_new, sl_new, su_new = y + ap * dy, sl + ap * dy, su - ap * dy
        zl_new, zu_new = zl + ad * dzl, zu + ad * dzu
        if not (np.all(np.isfinite(y_new)) and np.all(sl_new > 0) and np.all(su_new > 0)
                and np.all(zl_new > 0) and np.all(zu_new > 0)):
            break
        y, sl, su, zl, zu = y_new, sl_new, su_new, zl_new, zu_new
        if float(zl @ sl + zu @ su) <= 1e-6 * abs(value):  # near the end: the dual value (a solve)
            q = _dual_value(target, c, factor, rhs, zl, zu, lo, hi, nl, nr)
            if np.isfinite(q):
                best = max(best, q)
        it += 1
    out = max(dt * best, 0.0), min(upper, dt * _smoothing_value(target, c, np.clip(y, lo, hi), nl, nr)[0])
    if ended:
        st.clear()
        st["done"] = out
    else:
        st.update(it=it, y=y, sl=sl, su=su, zl=zl, zu=zu, best=best, upper=upper)
    return out


def _dual_linear(target: np.ndarray, c: float, factor: np.ndarray, rhs: np.ndarray, q: np.ndarray,
                 const: float) -> float:
    """min over every y of f(y) - q^T y + const (f of :func:`_smoothing_value`): the Lagrangian
    dual function of :func:`_rate_box_smoothing_minimum` at its multipliers (q = -C^T z, const =
    -z^T h). As :func:`_dual_value`: the minimiser solves 2 H y = 2 r + q (``factor``: H's banded
    Cholesky factor), the value is that at the computed y less the Newton decrement."""
    y = cho_solve_banded((factor, False), rhs + 0.5 * q)
    value, g = _smoothing_value(target, c, y)
    G = g - q
    return value - float(q @ y) + const - 0.25 * float(G @ cho_solve_banded((factor, False), G))


def _longest(x: np.ndarray, dx: np.ndarray) -> float:
    """The largest step a in [0, 1] that keeps x + a dx >= 0 (x > 0)."""
    neg = dx < 0
    return min(1.0, float(np.min(-x[neg] / dx[neg]))) if neg.any() else 1.0


def _predictor_corrector(value_grad: Callable, v: np.ndarray, g0: np.ndarray, width: float, cons: Callable,
                         rows: Callable, rows_t: Callable, matrix: Callable, dual: Callable, best: float, dt: float,
                         enough: float) -> float:
    """The primal-dual interior point of :func:`_rate_box_smoothing_minimum` and
    :func:`_cumulative_rate_minimum`: a convex quadratic in v with three groups of linear
    inequalities C v <= h (Mehrotra's predictor-corrector, one banded Cholesky factorisation an
    iteration), returning the largest Lagrangian dual value ``dual(z)`` at its multipliers
    (weak duality: a lower bound at every iterate) [s, times dt], at least ``best``.

    Parameters
    ----------
    value_grad : callable
        v -> (objective, its gradient in v).
    v : numpy.ndarray
        The start, inside the box; ``g0`` the objective's gradient there (in the unknowns it
        sets the first barrier parameter with ``width``, the box's width).
    cons : callable
        v -> the three groups' h - C v; ``rows`` dv -> the groups' C dv, ``rows_t`` their C^T.
    matrix : callable
        d (the groups' z / s) -> the Newton matrix 2 H + C^T diag(d) C, upper banded.
    dual : callable
        z -> the Lagrangian dual value (``best`` at z = 0), unscaled (times ``dt`` returned).
    enough : float
        [s]: the iterations stop once the bound reaches it, or once the objective at an iterate
        that satisfies every inequality exactly (a feasible point) is below it.
    """
    mu = max(1e-2 * float(np.mean(np.abs(g0))) * width, 1e-300)
    s = [np.maximum(r, 1e-2 * width) for r in cons(v)]  # slacks (the rows' h - C v where that is larger)
    z = [mu / si for si in s]
    m = sum(len(si) for si in s)
    for _ in range(BOX_MAX_ITER):
        value, g = value_grad(v)
        r = cons(v)
        gap = float(sum(si @ zi for si, zi in zip(s, z, strict=True)))
        if dt * best >= enough or not gap > 1e-15 * abs(value):
            break
        if all(float(np.min(ri)) >= 0.0 for ri in r):  # v is feasible: the minimum is at most its value
            if value - best <= BOX_GAP_RTOL * abs(value) or (np.isfinite(enough) and dt * value < enough):
                break
        rd = g + rows_t(z)  # the Lagrangian's gradient
        rp = [si - ri for si, ri in zip(s, r, strict=True)]  # C v + s - h
        d = [zi / si for si, zi in zip(s, z, strict=True)]
        try:
            F = cholesky_banded(matrix(d))
        except (np.linalg.LinAlgError, ValueError):
            break

        def newton(rc, F=F, rd=rd, rp=rp, s=s, z=z):
            # (2 H + C^T D C) dv = -rd - C^T S^-1 (Z rp - rc); ds = -rp - C dv; dz = S^-1 (Z (rp + C dv) - rc)
            w = [(zi * rpi - rci) / si for si, zi, rpi, rci in zip(s, z, rp, rc, strict=True)]
            dv = cho_solve_banded((F, False), -rd - rows_t(w))
            cd = rows(dv)
            ds = [-rpi - cdi for rpi, cdi in zip(rp, cd, strict=True)]
            dz = [(zi * (rpi + cdi) - rci) / si for si, zi, rpi, cdi, rci in zip(s, z, rp, cd, rc, strict=True)]
            return dv, ds, dz

        _, dsa, dza = newton([si * zi for si, zi in zip(s, z, strict=True)])  # predictor (affine scaling)
        ap = min(_longest(si, dsi) for si, dsi in zip(s, dsa, strict=True))
        ad = min(_longest(zi, dzi) for zi, dzi in zip(z, dza, strict=True))
        gap_a = float(sum((si + ap * dsi) @ (zi + ad * dzi) for si, dsi, zi, dzi in zip(s, dsa, z, dza, strict=True)))
        sig_mu = (max(gap_a, 0.0) / gap) ** 3 * gap / m
        dv, ds, dz = newton([si * zi + dsi * dzi - sig_mu for si, zi, dsi, dzi in zip(s, z, dsa, dza, strict=True)])
        ap = 0.995 * min(_longest(si, dsi) for si, dsi in zip(s, ds, strict=True))
        ad = 0.995 * min(_longest(zi, dzi) for zi, dzi in zip(z, dz, strict=True))
        v_new = v + ap * dv
        s_new = [si + ap * dsi for si, dsi in zip(s, ds, strict=True)]
        z_new = [zi + ad * dzi for zi, dzi in zip(z, dz, strict=True)]
        if not (np.all(np.isfinite(v_new)) and all(np.all(si > 0) for si in s_new)
                and all(np.all(zi > 0) for zi in z_new)):
            break
        v, s, z = v_new, s_new, z_new
        q = dual(z)
        if np.isfinite(q):
            best = max(best, q)
    return max(dt * best, 0.0)


def _unconstrained(target: np.ndarray, dt: float, rho: float) -> tuple:
    """The rate floors' common start: :func:`_smoothing_system`'s (ab, rhs, c), H's banded
    Cholesky factor and the dual value at z = 0 (:func:`_smoothing_minimum`'s, unscaled)."""
    ab, rhs, c = _smoothing_system(target, dt, rho)
    factor = cholesky_banded(ab)
    zero = np.zeros(len(rhs))
    return ab, rhs, c, factor, _dual_value(target, c, factor, rhs, zero, zero, 0.0, 0.0)


def _rate_box_smoothing_minimum(target: np.ndarray, dt: float, rho: float, lo: float, hi: float, lam: float,
                                enough: float = np.inf) -> float:
    """A lower bound [s] of the minimum of :func:`_smoothing_minimum`'s objective (x_0 = target_0
    fixed, x_1 .. x_N free) over lo <= x_n <= hi and the rate condition x_{n+1} <= lam x_n
    (n = 0 .. N - 1; lam >= 1, 0 <= lo <= target_0 <= hi), by a primal-dual interior point on
    that quadratic with its linear inequalities C x <= h (the box and the rates; Mehrotra's
    predictor-corrector, one banded Cholesky factorisation of 2 H + C^T (Z / S) C an iteration,
    half-bandwidth 2 as H's, O(N)). As :func:`_box_smoothing_minimum`, the value returned is the
    largest Lagrangian dual value (:func:`_dual_linear`) at its multipliers z >= 0, a proven
    lower bound at every iterate (weak duality), whether or not the iterations converge; at
    least :func:`_smoothing_minimum` (z = 0).

    ``enough`` [s]: the iterations stop once the bound reaches it, or once the objective at an
    iterate that satisfies every inequality exactly (a feasible point: at least the minimum) is
    below it."""
    if rho <= 0 or len(target) < 3:
        return 0.0
    ab, rhs, c, factor, best = _unconstrained(target, dt, rho)
    nf = len(rhs)  # x_1 .. x_N
    if not hi - lo > 0:
        return max(dt * best, 0.0)
    t0 = float(target[0])
    brate = np.zeros(nf)
    brate[0] = lam * t0  # x_1 <= lam x_0, x_0 fixed

    def rate(y):  # A y: x_{n+1} - lam x_n over the free samples (the fixed x_0 in brate)
        out = y.copy()
        out[1:] -= lam * y[:-1]
        return out

    def rate_t(v):  # A^T v
        out = v.copy()
        out[:-1] -= lam * v[1:]
        return out

    def cons(y):  # h - C y for the rows (y <= hi, lo <= y, A y <= brate)
        return hi - y, y - lo, brate - rate(y)

    y = cho_solve_banded((factor, False), rhs)
    if all(float(np.min(s)) >= 0.0 for s in cons(y)):  # the unconstrained minimum satisfies them all
        return max(dt * best, 0.0)
    width = hi - lo
    y = np.clip(y, lo + 1e-2 * width, hi - 1e-2 * width)
    _, g = _smoothing_value(target, c, y)

    def rows(dy):  # C dy
        return dy, -dy, rate(dy)

    def c_t(v):  # C^T v for v = (v_hi, v_lo, v_rate)
        return v[0] - v[1] + rate_t(v[2])

    def matrix(d):  # 2 H + C^T diag(d) C, upper banded as ab
        M = 2.0 * ab
        M[2] += d[0] + d[1] + d[2]
        M[2, :-1] += lam * lam * d[2][1:]
        M[1, 1:] -= lam * d[2][1:]
        return M

    def dual(z):
        return _dual_linear(target, c, factor, rhs, -c_t(z),
                            lo * float(np.sum(z[1])) - hi * float(np.sum(z[0])) - float(z[2] @ brate))

    return _predictor_corrector(lambda v: _smoothing_value(target, c, v), y, g, width, cons, rows, c_t, matrix,
                                dual, best, dt, enough)


#: Relative margin by which :func:`_explicit_v2_floor` lowers its damping floor L [-] (of the
#: axis's largest desired damping): the fallback solver's bounds and the coupling's levels
#: (``coupling.LEVEL_RTOL``) hold only to rounding.
EXPLICIT_D_MARGIN = 1e-6


def _explicit_damping_floor(dbar: np.ndarray, opts: DesignOptions, alpha: float, mass: float) -> float:
    """L [N s/m]: a lower bound of d on every sample of a V2 design of an axis with explicit
    damping. Outside the windows d = dbar; on a coupled window d is affine in k between the
    window's levels (``coupling.coupled_rule``) with k within the window's box, so d lies between
    two desired values; on a free window d >= d_min = max(opts.d_min or min dbar, alpha m)
    (``window_solve.solve_window``, V2). L = min(min dbar, that d_min), less EXPLICIT_D_MARGIN of
    max |dbar|."""
    low = float(np.min(dbar))
    free = max(low if opts.d_min is None else float(opts.d_min), alpha * mass)
    return min(low, free) - EXPLICIT_D_MARGIN * max(float(np.max(np.abs(dbar))), 1e-300)


def _explicit_v2_floor(kbar: np.ndarray, dbar: np.ndarray, dt: float, opts: DesignOptions, alpha: float, mass: float,
                       sk: float, enough: float) -> float:
    """The explicit-damping bound of :func:`v2_objective_bound` [s]: the minimum of the objective
    (tracking and curvature terms of k, k_0 = kbar_0) over k within the stiffness box of
    :func:`objective_floor` (widened alike) and k_n + alpha L <= u_0 + 2 alpha dt sum_{j<n} k_j
    (n = 1 .. N; u_0 = kbar_0 + alpha dbar_0, L of :func:`_explicit_damping_floor`), by
    :func:`_cumulative_rate_minimum` on kbar / S_k."""
    target, lo, hi = _rate_box(kbar, sk)
    h = (float(kbar[0]) * (1.0 + 2.0 * alpha * dt) + alpha * float(dbar[0])
         - alpha * _explicit_damping_floor(dbar, opts, alpha, mass)) / sk
    return _cumulative_rate_minimum(target, dt, float(opts.regularisation), lo, hi, 2.0 * alpha * dt, h, enough)


def _cumulative_feasible_below(kbar: np.ndarray, dbar: np.ndarray, k: np.ndarray, dt: float, opts: DesignOptions,
                               alpha: float, mass: float, sk: float, enough: float) -> bool:
    """As :func:`_rate_feasible_below`, for :func:`_explicit_v2_floor`'s program: whether ``k``
    [N/m] (k_0 = kbar_0, within the box) satisfies x_n <= h + c sum_{1 <= j < n} x_j (x = k / S_k,
    its constants) and its objective is below ``enough`` / (1 + RATE_POINT_RTOL)."""
    x = np.asarray(k, float) / sk
    target, lo, hi = _rate_box(kbar, sk)
    if x.shape != target.shape or len(x) < 3 or x[0] != target[0] or not np.all(np.isfinite(x)):
        return False
    y = x[1:]
    if float(np.min(y)) < lo or float(np.max(y)) > hi:
        return False
    h = (float(kbar[0]) * (1.0 + 2.0 * alpha * dt) + alpha * float(dbar[0])
         - alpha * _explicit_damping_floor(dbar, opts, alpha, mass)) / sk
    prior = np.concatenate(([0.0], np.cumsum(y)[:-1]))  # sum_{1 <= j < n} x_j
    if not np.all(y <= h + 2.0 * alpha * dt * prior):
        return False
    value, _ = _smoothing_value(target, float(opts.regularisation) / dt ** 4, y)
    return dt * value < enough / (1.0 + RATE_POINT_RTOL)


def _cumulative_rate_minimum(target: np.ndarray, dt: float, rho: float, lo: float, hi: float, c: float, h: float,
                             enough: float = np.inf) -> float:
    """A lower bound [s] of the minimum of :func:`_smoothing_minimum`'s objective (x_0 = target_0
    fixed, x_1 .. x_N free) over lo <= x_n <= hi and x_n <= h + c sum_{1 <= j < n} x_j (n = 1 ..
    N; c >= 0; a cumulative rate: with u_n = h + c sum_{j<n} x_j, u_{n+1} = u_n + c x_n and
    x_n <= u_n).

    In the partial sums P_n = x_1 + ... + x_n (P_0 = 0, x_n = P_n - P_{n-1}) every condition is
    two-banded: P_n - P_{n-1} within the box, P_n - (1 + c) P_{n-1} <= h, and the objective's
    Hessian D^T (2 H) D (D the difference, H that of :func:`_smoothing_system`) has half-bandwidth
    3; a primal-dual interior point in P as :func:`_rate_box_smoothing_minimum`'s (Mehrotra's
    predictor-corrector, one banded Cholesky factorisation an iteration, O(N)). Its multipliers z
    >= 0 (of the box rows and the rate rows) give the Lagrangian dual value, evaluated in x
    (:func:`_dual_linear`: the rows' coefficients on x_j are the box's and z_j - c sum_{n>j}
    z_n), a proven lower bound at every iterate (weak duality); the largest is returned, at least
    :func:`_smoothing_minimum` (z = 0). ``enough`` [s]: as :func:`_rate_box_smoothing_minimum`."""
    if rho <= 0 or len(target) < 3:
        return 0.0
    ab, rhs, cc, factor, best = _unconstrained(target, dt, rho)
    nf = len(rhs)  # x_1 .. x_N
    lam = 1.0 + c
    y = cho_solve_banded((factor, False), rhs)  # the unconstrained minimum, in x
    prior = np.concatenate(([0.0], np.cumsum(y)[:-1]))
    if float(np.min(y)) >= lo and float(np.max(y)) <= hi and np.all(y <= h + c * prior):
        return max(dt * best, 0.0)
    # the Hessian in P: (D^T H D), H = ab (upper banded, half-bandwidth 2), as upper banded rows 0-3
    Hd = [ab[2], ab[1, 1:], ab[0, 2:]]  # H's diagonals 0, 1, 2

    def hdiag(i, j):  # H_{i, j} for index arrays (0 outside the band or the range)
        off = np.abs(i - j)
        ok = (i >= 0) & (j >= 0) & (i < nf) & (j < nf) & (off <= 2)
        out = np.zeros(len(i))
        for o in range(3):
            sel = ok & (off == o)
            out[sel] = Hd[o][np.minimum(i[sel], j[sel])]
        return out

    # (D^T H D)_{a, b} = sum_{i, j} D_{i a} H_{i j} D_{j b}, D_{a a} = 1, D_{a + 1, a} = -1
    idx = np.arange(nf)
    HP = np.zeros((4, nf))
    for o in range(4):
        a, b = idx[:nf - o], idx[o:]
        v = hdiag(a, b) - hdiag(a + 1, b) - hdiag(a, b + 1) + hdiag(a + 1, b + 1)
        HP[3 - o, o:] = v

    def dif(P):  # D P: x from the partial sums
        out = P.copy()
        out[1:] -= P[:-1]
        return out

    def dif_t(v):  # D^T v
        out = v.copy()
        out[:-1] -= v[1:]
        return out

    def rate(P):  # P_n - lam P_{n-1}
        out = P.copy()
        out[1:] -= lam * P[:-1]
        return out

    def rate_t(v):
        out = v.copy()
        out[:-1] -= lam * v[1:]
        return out

    def cons(P):  # h - C P for the rows (x <= hi, lo <= x, rate <= h)
        x = dif(P)
        return hi - x, x - lo, h - rate(P)

    def c_t(v):  # C^T v in P
        return dif_t(v[0] - v[1]) + rate_t(v[2])

    def dual(z):  # the Lagrangian dual value at z, in x: q = -(coefficients of the rows on x)
        tail = np.concatenate((np.cumsum(z[2][::-1])[::-1][1:], [0.0]))  # sum_{n > j} z_n
        q = -(z[0] - z[1] + z[2] - c * tail)
        return _dual_linear(target, cc, factor, rhs, q, lo * float(np.sum(z[1])) - hi * float(np.sum(z[0]))
                            - h * float(np.sum(z[2])))

    width = hi - lo
    x = np.clip(y, lo + 1e-2 * width, hi - 1e-2 * width)
    _, g = _smoothing_value(target, cc, x)

    def matrix(d):  # 2 D^T H D + D^T diag(d_hi + d_lo) D + R^T diag(d_rate) R, upper banded (HP's rows)
        M = 2.0 * HP
        e = d[0] + d[1]
        M[3] += e
        M[3, :-1] += e[1:]
        M[2, 1:] -= e[1:]
        M[3] += d[2]
        M[3, :-1] += lam * lam * d[2][1:]
        M[2, 1:] -= lam * d[2][1:]
        return M

    def value_grad(P):  # the objective at x = D P, its gradient in P
        value, gx = _smoothing_value(target, cc, dif(P))
        return value, dif_t(gx)

    def rows(dP):  # C dP
        dx = dif(dP)
        return dx, -dx, rate(dP)

    return _predictor_corrector(value_grad, np.cumsum(x), g, width, cons, rows, c_t, matrix, dual, best, dt, enough)


#: Relative widening of the stiffness box [min kbar, max kbar] of :func:`objective_floor` (IPOPT,
#: the fallback, relaxes its bounds by 1e-8 of the normalised variable's range [0, 1], a window's
#: k_hi - k_lo <= max kbar - min kbar).
FLOOR_BOX_WIDEN = 1e-7


def objective_floor(problem: Problem, name: str, opts: DesignOptions, des: AxisProfile,
                    enough: float = np.inf, bracket: Optional[List[float]] = None) -> float:
    """A lower bound of the ``track`` objective [s] (:func:`.axis.objective_value`) of any profile
    of axis ``name``: its minimum with no passivity condition and no window, every sample free
    but k within [min kbar, max kbar] (widened by FLOOR_BOX_WIDEN of that range), which V4's,
    V3's and V2's feasible sets are all within: outside its windows a design keeps k = kbar, and
    each window bounds its k by the smallest and largest kbar on the window and its two
    neighbours each side (``window_solve.solve_window``: k_lo, k_hi; a coupled or free d, b and the
    passivity conditions only restrict further).

    The objective of one axis is dt sum_{n=1}^{N-1} [((kbar - k)/S_k)^2 + rho (kddot/S_k)^2]
    plus, with free damping, w_d times the same in d and S_d; k and d enter separate terms, so
    the minimum is the sum of :func:`_box_smoothing_minimum` of kbar / S_k over that box and (free
    damping) :func:`_smoothing_minimum` of dbar / S_d times w_d (d unbounded). With coupled
    damping d follows k and has no term.

    Parameters
    ----------
    problem : Problem
        Grid (dt [s]).
    name : str
        Axis name.
    opts : DesignOptions
        ``regularisation`` rho [s^4], the damping mode and ``damping_weight`` w_d.
    des : AxisProfile
        Desired kbar[n] [N/m], dbar[n] [N s/m] of the axis.
    enough : float, optional
        [s] Where the bound is only compared with this value: the box minimum's iterations stop
        once the answer (bound >= enough or not) is known (:func:`_box_smoothing_minimum`), so
        the bound returned is tight only near ``enough``; default inf (as tight as they get).
    bracket : list of two floats (and a dict), optional
        [s] [lower, upper] from earlier calls on the same axis and options (start: [0, inf]): a
        lower bound of the minimum and the objective of a point in the box (at least the
        minimum). Where it answers the question (lower >= enough, or upper < enough: then no
        bound reaches ``enough``), its lower bound is returned without iterations (the answer
        the iterations would give: they stop at the first bound >= enough, and none is where
        the minimum is below it); else the bracket is narrowed by this call's. V3 asks twice per
        axis, before and after the b-free solve (``run._v3_candidates``), with an ``enough``
        lower by 4e-4 - 1e-2 relative, and the gap of the first answer is 1-60 % (seed 9 r9-087,
        r9-127, r9-082). A third item, a dict (start: empty), keeps where the box minimum's
        iterations stopped, and a call that iterates resumes there (``state`` of
        :func:`_box_smoothing_bracket`: the same answer).

    Returns
    -------
    float
        The bound [s].
    """
    if bracket is not None:
        if bracket[0] >= enough or bracket[1] < enough:
            return bracket[0]
    lower, upper = _floor_of(des.k, des.d, des.k, problem.dt, opts, objective_span(des.k), objective_span(des.d),
                             enough, bracketed=True, state=bracket[2] if bracket is not None and len(bracket) > 2 else None)
    if bracket is not None:
        bracket[0], bracket[1] = max(bracket[0], lower), min(bracket[1], upper)
    return lower


def _floor_of(kbar: np.ndarray, dbar: np.ndarray, kbox: np.ndarray, dt: float, opts: DesignOptions, sk: float,
              sd: float, enough: float, nl: int = 1, nr: int = 0, bracketed: bool = False,
              state: Optional[dict] = None):
    """The floor of :func:`objective_floor` and :func:`window_floor` [s]: the box minimum of the
    series kbar [N/m] (its first sample fixed) within [min kbox, max kbox] widened by
    FLOOR_BOX_WIDEN, plus with free damping w_d times the unbounded minimum of dbar [N s/m]; S_k =
    ``sk``, S_d = ``sd`` the spans of the whole axis's desired series; ``nl``, ``nr``: as
    :func:`_smoothing_minimum`. ``bracketed``: (that lower bound, the objective of a point in the
    box, :func:`_box_smoothing_bracket`) instead; ``state``: that of :func:`_box_smoothing_bracket`."""
    rho = float(opts.regularisation)
    target = kbar / sk
    lo, hi = float(np.min(kbox)) / sk, float(np.max(kbox)) / sk
    # a window whose kbar is constant bounds k within 1e-12 max(k_hi, 1 N/m) of k_lo (axis.py)
    widen = FLOOR_BOX_WIDEN * (hi - lo) + 1e-9 * max(abs(hi), 1.0 / sk)
    total = 0.0
    if opts.damping == "free":
        total = float(opts.damping_weight) * _smoothing_minimum(dbar / sd, dt, rho, nl, nr)
    lower, upper = _box_smoothing_bracket(target, dt, rho, lo - widen, hi + widen, enough - total, nl, nr, state)
    return (total + lower, total + upper) if bracketed else total + lower


def window_floor(problem: Problem, name: str, opts: DesignOptions, des: AxisProfile, lo: int, hi: int,
                 enough: float = np.inf) -> float:
    """A lower bound [s] of the part of the ``track`` objective (:func:`.axis.objective_value`
    with ``window=(lo, hi)``: the terms centred at samples lo - 1 .. hi + 1) of any profile of
    axis ``name`` that keeps k = kbar (and d = dbar) outside the window lo .. hi and k within
    the window's box inside it: [min kbar, max kbar] over samples lo - 2 .. hi + 2 (clamped into
    the grid), the bounds every window solve imposes (``window_solve.solve_window``: k_lo, k_hi), widened
    as in :func:`objective_floor`. The passivity conditions, b and a coupled d only restrict
    further, so V3's b-free solve of that window (from whatever start) returns no less.

    That minimum, of the series k_{lo-2} .. k_{hi+2} (clamped into the grid) with the samples
    outside the window fixed at kbar and its terms centred at lo - 1 .. hi + 1 (those in 1 .. N -
    1; the tracking terms of the fixed samples are 0): :func:`_box_smoothing_minimum` with
    ``nl``, ``nr`` fixed samples, and with free damping w_d times :func:`_smoothing_minimum` of
    dbar over the same samples (d unbounded, a relaxation). The spans S_k, S_d are the whole
    axis's, as in the objective.

    Parameters
    ----------
    problem : Problem
        Grid (dt [s]).
    name : str
        Axis name.
    opts : DesignOptions
        ``regularisation`` rho [s^4], the damping mode and ``damping_weight`` w_d.
    des : AxisProfile
        Desired kbar[n] [N/m], dbar[n] [N s/m] of the axis.
    lo, hi : int
        The window's first and last free sample (1 <= lo <= hi <= N).
    enough : float, optional
        [s] As in :func:`objective_floor`.

    Returns
    -------
    float
        The bound [s]; 0 for a window too short for a term.
    """
    N = len(des.k) - 1
    a, b = max(lo - 2, 0), min(hi + 2, N)  # the series x_0 .. x_M = samples a .. b
    box = des.k[np.clip(np.arange(lo - 2, hi + 3), 0, N)]
    return _floor_of(des.k[a:b + 1], des.d[a:b + 1], box, problem.dt, opts, objective_span(des.k),
                     objective_span(des.d), enough, lo - a, b - hi)
