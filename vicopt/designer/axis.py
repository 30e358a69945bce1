"""The per-axis pipeline of the designer: windows -> transcription -> solver.

:func:`design_axis` takes one axis's desired samples kbar[n], dbar[n] on the grid (step
schedules and continuous profiles alike) and an initial profile (the online filter's output),
places windows around the desired changes (:mod:`.windows`), transcribes each window
(:mod:`.transcription`, with the conditions of :mod:`.storages`), solves it (banded interior
point, IPOPT as fallback) and grows the windows that bind. The certificate and the filter
fallback of the axis are :mod:`.certify`; :mod:`.run` strings the axes together.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from ..conditions import central_second
from ..problem import DesignOptions, Problem
from ..profile import AxisProfile, Profile
from . import window_solve
from .coupling import explicit_free_reason
from .options import MOVE_TOL
from .result import AxisReport, SolveStatus, WindowReport, worst_kkt
from .v3_plan import v3_b_start, v3_held_plan
from .window_solve import WindowSolution
from .windows import Window, grow, initial_windows, merge, unsettled_edges

#: Rounds of window growth before giving up on a window that keeps binding.
MAX_GROW_ROUNDS = 5


@dataclass
class _AxisOutcome:
    k: np.ndarray
    d: np.ndarray
    b: Optional[np.ndarray]
    report: AxisReport
    iterations: int
    build_s: float
    solve_s: float
    failures: List[str]


def objective_span(x: np.ndarray) -> float:
    """The scale S [unit of x] that normalises a series in the objective (:func:`objective_value`):
    its range, or where it is constant its largest magnitude, at least 1."""
    s = float(np.max(x) - np.min(x))
    return s if s > 0 else max(float(np.max(np.abs(x))), 1.0)


#: Largest correction of :func:`no_rise`, relative to the axis's largest stiffness: the
#: interior point's residual on a zero-margin -kdot >= 0 (1e-12 .. 1.4e-8 N/m on the random
#: suite's alpha = 0 and zero-damping problems); a larger rise is left for the certificate to refuse.
NO_RISE_RTOL = 1e-6


def no_rise(k: np.ndarray, stride: int = 1) -> np.ndarray:
    """Where the design's conditions on k reduce to -kdot >= 0 with a zero scale: V2 with
    alpha = 0 (a desired damping of 0: (13) is -kdot >= 0, over every period too, "(13) period
    n", scale 2 alpha k = 0) and V4 with d = 0 at every sample (damping ratio 0: (30) is
    -kdot >= 0 on the central differences only, scale 2 d k / m = 0). There is neither a design
    margin nor a checker tolerance. The interior point meets it to its residual, and the designed
    k rose by 1e-12 to 1.4e-8 N/m where it must stay (the random suite's edge-zeta0 and
    edge-damping-only problems); the checker, exact there, refused those designs. The feasible
    set is the sequences whose every ``stride``-th sample is non-increasing (stride 1: V2's
    per-period conditions; stride 2: V4's central differences k_{n+1} <= k_{n-1}, which leave the
    odd and even samples apart): the design is replaced by the running minimum of each such
    subsequence, k_n = min(k_n, k_{n-stride}, ...), which is in it exactly (every difference is
    <= 0 in floating point) and moves no sample by more than the largest rise it removes. Where
    that exceeds NO_RISE_RTOL of the largest stiffness, k is returned as it is (not a residual).

    Parameters
    ----------
    k : ndarray, shape (N + 1,)
        Designed stiffness [N/m] of the axis, k[0] the desired start.
    stride : {1, 2}
        Distance of the samples a condition compares.

    Returns
    -------
    ndarray, shape (N + 1,)
        k [N/m], non-increasing (per subsequence) where the correction is a residual.
    """
    low = k.copy()
    for j in range(stride):
        low[j::stride] = np.minimum.accumulate(k[j::stride])
    if float(np.max(k - low)) > NO_RISE_RTOL * max(float(np.max(np.abs(k))), 1e-300):
        return k
    return low


def _transition_report(t: np.ndarray, k: np.ndarray, kbar: np.ndarray, sw: List[int]) -> Tuple[List, List]:
    """Per desired switch s_j (sorted): lead [s] = how long before s_j the profile leaves the
    previous level for good (by more than MOVE_TOL of the step; NaN if that level was never
    reached), arrival [s] = when after s_j it first comes within MOVE_TOL of the new level
    (NaN if not before the switch after next). Vectorised over the switches."""
    if not sw:
        return [], []
    s = np.asarray(sw)
    N1 = len(k)
    n = np.arange(N1)
    steps = np.abs(kbar[s] - kbar[s - 1])
    tol_at = MOVE_TOL * steps
    starts = np.r_[0, s]  # segment i is [starts[i], starts[i + 1]); kbar is constant on it
    lens = np.diff(np.r_[starts, N1])
    near_own = np.abs(k - kbar)  # distance to the level of the sample's own segment
    # lead: last sample of the segment before s_j that is still at the previous level
    tol_before = np.repeat(np.r_[tol_at, 0.0], lens)
    last = np.maximum.reduceat(np.where(near_own <= tol_before, n, -1), starts)[:-1]
    first_moved = last + 1
    lead = np.where(first_moved < s, t[s] - t[np.minimum(first_moved, N1 - 1)], 0.0)
    lead = np.where(last < 0, np.nan, lead)
    # arrival: first sample from s_j on within tolerance of the new level, in the segment of s_j
    # or, failing that, in the next one
    big = N1 + 10
    tol_own = np.repeat(np.r_[0.0, tol_at], lens)
    hit_a = np.minimum.reduceat(np.where(near_own <= tol_own, n, big), starts)[1:]
    prev_level = np.repeat(np.r_[kbar[0], kbar[s - 1]], lens)  # level of the segment before
    tol_prev = np.repeat(np.r_[0.0, 0.0, tol_at[:-1]], lens)
    hit_b_seg = np.minimum.reduceat(np.where(np.abs(k - prev_level) <= tol_prev, n, big), starts)
    hit_b = np.r_[hit_b_seg[2:], big]
    hit = np.where(hit_a < big, hit_a, hit_b)
    arrival = np.where(hit < big, t[np.minimum(hit, N1 - 1)] - t[s], np.nan)
    zero = steps == 0.0
    return np.where(zero, 0.0, lead).tolist(), np.where(zero, 0.0, arrival).tolist()


def _no_pre_rise(windows: List[Window], kbar: np.ndarray, opts: DesignOptions) -> List[Window]:
    """never_above_desired: a window whose first switch is a rise starts at that switch (k may
    not rise before kbar does; a fall may still start early)."""
    if not opts.never_above_desired:
        return windows
    out = []
    for w in windows:
        s0 = w.switches[0]
        out.append(Window(max(w.lo, s0), w.hi, w.switches) if kbar[s0] > kbar[s0 - 1] else w)
    return out


def design_axis(problem: Problem, axis: str, storage: str, opts: DesignOptions, alpha: float,
                 init: Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]],
                 progress: Optional[Callable], arrive: Optional[int] = None,
                 windows: Optional[List[Window]] = None, desired: Optional[AxisProfile] = None,
                 held: bool = True) -> _AxisOutcome:
    """One axis through the pipeline: windows around the changes of the desired samples, each transcribed and solved
    from the initial profile, windows that bind grown and solved again.

    Parameters
    ----------
    problem : Problem
        The problem (grid, rate [Hz], axis mass [kg]).
    axis : str
        Axis name.
    storage : {"v4", "v2", "v3"}
        Storage whose conditions are imposed on the samples.
    opts : DesignOptions
        Design options (objective weights, damping mode, causal, solver, ...).
    alpha : float
        alpha of V2/V3 [1/s].
    init : tuple of (ndarray, ndarray, ndarray or None), each shape (N + 1,)
        Initial k [N/m], d [N s/m] and b [N s/m] (the online filter's output).
    progress : callable or None
        Called with progress updates of the solves.
    arrive : int, optional
        The min-time band: k must lie in the band from this sample on (:mod:`.mintime`).
    windows : list of Window, optional
        Windows to solve instead of the initial ones.
    desired : AxisProfile, optional
        kbar[n], dbar[n] on the grid, any shape; default ``problem.desired_axis(axis)``.
    held : bool, optional
        V4: impose the conditions of the held V3 storage (:func:`.storages.v4`; default). The
        min-time design leaves them out (:mod:`.mintime`).

    Returns
    -------
    _AxisOutcome
        The designed k, d, b, the axis report, iteration count, build and solve times [s] and
        the failures.
    """
    # V3 and min-time probes keep their initial windows (V3: those of its V4 start)
    rounds = 0 if (storage == "v3" or arrive is not None) else MAX_GROW_ROUNDS
    max_iter = 150 if arrive is not None else 300
    des = problem.desired_axis(axis) if desired is None else desired
    kbar, dbar = des.k, des.d
    N = len(kbar) - 1
    spans = (objective_span(kbar), objective_span(dbar))
    if windows is None:
        windows = _no_pre_rise(initial_windows(kbar, dbar, init[0], problem.rate_hz, opts.causal,
                                               d_filter=init[1]), kbar, opts)
    axis_free = explicit_free_reason(problem.axes[axis].damping_ratio, opts, kbar, dbar, windows)
    cache: Dict[Tuple[int, int], WindowSolution] = {}
    build_s = solve_s = 0.0
    iters = 0
    # a grown window starts from the solution of the window it grew from (the filter elsewhere)
    start = tuple(None if x is None else np.array(x, float) for x in init)
    solved: List[Tuple[int, int, bool]] = []  # the last round's windows: lo, hi, a solution found
    for rnd in range(rounds + 1):
        grown: List[Window] = []
        changed = False
        for w in windows:
            key = (w.lo, w.hi)
            if key not in cache:
                # a grown window starts warm where every window it grew from has a solution (not
                # from the filter's output where a window found none)
                inner = [ok for lo, hi, ok in solved if w.lo <= lo and hi <= w.hi]
                # IPOPT fallback deferred: a window that is grown again is solved again
                cache[key] = window_solve.solve_window(
                    problem, axis, w, storage, opts, alpha, kbar, dbar, start, spans, progress, arrive, max_iter,
                    fallback=False, held=held, grown=bool(inner) and all(inner), free_why=axis_free)
                r = cache[key]
                if r.status is not SolveStatus.FAILED:
                    idx = slice(w.lo, w.hi + 1)
                    start[0][idx], start[1][idx] = r.k, r.d
                    if start[2] is not None and r.b is not None:
                        start[2][idx] = r.b
                build_s += r.build_s
                solve_s += r.solve_s
                iters += r.result.iterations
            r = cache[key]
            left_moves, right_moves = unsettled_edges(r.gamma, r.gamma_left, r.gamma_right, r.bias)
            if r.rule.free:  # free damping: the damping must settle onto the fixed level too
                dl, dr = unsettled_edges(r.d / spans[1], dbar[w.lo - 1] / spans[1], dbar[min(w.hi + 1, N)] / spans[1])
                left_moves, right_moves = left_moves or dl, right_moves or dr
            if r.status is SolveStatus.FAILED:
                # no solution on this window (e.g. a damping rise at a low constant stiffness,
                # which V2's (13) lets rise only at 2 k per second, does not fit): grow both sides
                left_moves = right_moves = True
            g = grow(w, left_moves, right_moves, N, opts.causal)
            changed |= (g.lo, g.hi) != key
            grown.append(g)
        if not changed or rnd == rounds:
            break
        solved = [(w.lo, w.hi, cache[(w.lo, w.hi)].status is not SolveStatus.FAILED) for w in windows]
        windows = _no_pre_rise(merge(grown, opts.causal), kbar, opts)
    for w in windows:  # the final windows: the deferred IPOPT fallbacks
        r = cache[(w.lo, w.hi)]
        if r.retry is not None:
            cache[(w.lo, w.hi)] = r2 = r.retry()
            build_s += r2.build_s - r.build_s
            solve_s += r2.solve_s - r.solve_s
            iters += r2.result.iterations - r.result.iterations
    k, d = kbar.copy(), dbar.copy()
    b = (v3_b_start(dbar, v3_held_plan(kbar, dbar, problem.axes[axis].mass, problem.dt) if held else None)
         if storage == "v3" else None)
    reports, failures, rules, notes = [], [], [], []
    t = problem.times()
    for w in windows:
        sol = cache[(w.lo, w.hi)]
        res = sol.result
        idx = slice(w.lo, w.hi + 1)
        k[idx], d[idx] = sol.k, sol.d
        if b is not None:
            b[idx] = sol.b
        if sol.rule.label not in rules:
            rules.append(sol.rule.label)
        where = f"axis {axis}, window {t[w.lo]:.3f}-{t[w.hi]:.3f} s"
        reports.append(WindowReport(w.lo, w.hi, float(t[w.lo]), float(t[w.hi]), res.iterations, sol.status, res.f,
                                    w.switches, kkt_error=res.kkt_error, solver=res.solver,
                                    detail=sol.detail))
        if sol.status is SolveStatus.FAILED:
            failures.append(f"{where}: {sol.detail}")
        elif sol.detail:
            notes.append(f"{where}: {sol.detail}")
    if storage == "v2" and alpha <= 0.0:
        k = no_rise(k)
    elif storage == "v4" and not np.any(d):
        k = no_rise(k, stride=2)
    sw = sorted(int(s) for w in windows for s in w.switches)
    lead, arrival = _transition_report(t, k, kbar, sw)
    label = "; ".join(rules) if rules else ("free" if opts.damping == "free" else "coupled")
    status = SolveStatus.worst([r.status for r in reports])
    rep = AxisReport(axis=axis, damping=label, windows=reports, switch_times=[float(t[s]) for s in sw],
                     lead_s=lead, arrival_s=arrival, status=status,
                     kkt_error=worst_kkt([r.kkt_error for r in reports]), detail="; ".join(failures + notes))
    return _AxisOutcome(k, d, b, rep, iters, build_s, solve_s, failures)


def objective_value(problem: Problem, profile: Profile, opts: DesignOptions, desired: Optional[Profile] = None,
                    window: Optional[Tuple[int, int]] = None) -> float:
    """The documented ``track`` objective of a profile on the whole grid [s].

    sum over axes of sum_{n=1}^{N-1} dt [((kbar - k)/S_k)^2 + rho (kddot / S_k)^2], plus with free
    damping w_d sum dt [((dbar - d)/S_d)^2 + rho (dddot / S_d)^2]; S the span of the desired
    series of the axis.

    Parameters
    ----------
    problem : Problem
        Grid and desired profile.
    profile : Profile
        The profile evaluated, on the problem's grid.
    opts : DesignOptions
        Its ``regularisation`` rho [s^4], ``damping`` mode and damping weight w_d.
    desired : Profile, optional
        The desired profile; default the problem's.
    window : (int, int), optional
        (lo, hi): only the terms centred at samples lo - 1 .. hi + 1 (within 1 .. N - 1), those
        that the samples lo .. hi of a window enter (:func:`.bounds.window_floor`); default all.

    Returns
    -------
    float
        The objective [s].
    """
    dt = problem.dt
    total = 0.0
    for name, ax in profile.axes.items():
        des = problem.desired_axis(name) if desired is None else desired.axes[name]
        N = len(des.k) - 1
        # the centres 1 .. N - 1 as positions in the arrays of interior samples (central_second's)
        c = slice(0, N - 1) if window is None else slice(max(window[0] - 2, 0), min(window[1] + 1, N - 1))
        sk = objective_span(des.k)
        total += dt * float(np.sum(((des.k[1:-1][c] - ax.k[1:-1][c]) / sk) ** 2))
        total += dt * opts.regularisation * float(np.sum((central_second(ax.k, dt)[c] / sk) ** 2))
        if opts.damping == "free":
            sd = objective_span(des.d)
            total += dt * opts.damping_weight * float(np.sum(((des.d[1:-1][c] - ax.d[1:-1][c]) / sd) ** 2))
            total += dt * opts.damping_weight * opts.regularisation * float(
                np.sum((central_second(ax.d, dt)[c] / sd) ** 2))
    return total
