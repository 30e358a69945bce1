"""The designer's entry point :func:`design`: every axis through the per-axis pipeline.

Per axis (axes are decoupled given V2's alpha): :func:`.axis.design_axis` from the online
filter's output, then :func:`.certify.never_worse`; for V3 the best of the V4, V2 and V3
candidates per axis; finally the checker's certificate of the whole profile. See
``docs/designer.md``.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Callable, Dict, FrozenSet, List, Optional, Tuple

import numpy as np

from ..conditions import check, profile_alpha
from ..errors import InputError
from ..filters import filter_problem
from ..metrics import ise
from ..sampled import check_sampled
from ..problem import DesignOptions, Problem
from ..profile import AxisProfile, Profile
from .axis import design_axis, objective_value
from .blas import one_blas_thread
from .v3_plan import v3_b_start, v3_held_plan
from .mintime import design_min_time
from .bounds import objective_floor, v2_objective_bound, window_floor
from .certify import (axis_certificate, failed_rows, filter_admissible, filter_axis_b, filter_profile, filter_with_b,
                      held_failure, held_verdict, never_worse, single, v2_best_lead, v2_start_profile,
                      v3_held_b_checked)
from .result import AxisReport, DesignResult, SolveStatus, worst_kkt
from .storages import SAMPLED_ALPHA, SAMPLED_ALPHA_RETRY
from .windows import Window

def _run(problem: Problem, storage: str, opts: DesignOptions, alpha: float,
         inits: Dict[str, Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]],
         progress: Optional[Callable], desired: Profile, windows: Optional[Dict[str, AxisReport]] = None,
         held: bool = True, only: Optional[List[str]] = None
         ) -> Tuple[Profile, Dict[str, AxisReport], int, float, float, List[str]]:
    axes, reports = {}, {}
    iters, build_s, solve_s, failures = 0, 0.0, 0.0, []
    for name in problem.axis_names if only is None else only:
        wins = None
        if windows is not None:  # reuse the windows of an earlier design (V3 from its V4 start)
            wins = [Window(w.lo, w.hi, w.switches) for w in windows[name].windows]
        out = design_axis(problem, name, storage, opts, alpha, inits[name], progress, windows=wins,
                          desired=desired.axes[name], held=held)
        extra = {"b": out.b} if out.b is not None else {}
        axes[name] = AxisProfile(k=out.k, d=out.d, mass=problem.axes[name].mass, extra=extra)
        reports[name] = out.report
        iters += out.iterations
        build_s += out.build_s
        solve_s += out.solve_s
        failures += out.failures
    prof = Profile(t=problem.times(), axes=axes, meta={"method": f"offline-{storage}", "problem": problem.name})
    return prof, reports, iters, build_s, solve_s, failures


def _filter_inits(problem: Problem, method: str, with_b: bool, only: Optional[List[str]] = None):
    """The online filter's output per axis as a design's start (k, d, b or None), on the axes
    ``only`` (default all; :func:`vicopt.filters.filter_problem`)."""
    filt = filter_problem(problem, method, only, native=True)
    return {n: (a.k, a.d, a.d.copy() if with_b else None) for n, a in filt.axes.items()}


#: Relative slack of the V4 candidate's objective above :func:`objective_floor` within which V3 keeps
#: that candidate without the b-free and V2 solves: the V3 result is then at most this fraction
#: above the best objective any candidate could have. On the random suite the V4 candidate of
#: continuous profiles that V4 can follow sits 1.5e-6-2.5e-5 above the floor (the interior point's
#: tolerance), the next 4.8e-3 above (seed 9, problems 0-39); step schedules 1.5e-2 and more
#: above the floor without the stiffness box, single steps (V4 = V3 = V2) within 1e-4 with it.
V3_FLOOR_RTOL = 1e-4

#: Relative slack of the comparison of V2's objective bound with the best V3 candidate (the bound's
#: 1-D minimisation is exact to about 1e-12 relative; this keeps rounding on the side of solving).
V2_BOUND_RTOL = 1e-6


def _best_candidate(cands: List[list], verdict: Callable[[list], str]) -> Optional[list]:
    """The candidate V3 keeps on one axis: the lowest objective among those that hold the held
    certificate with their own b, else the lowest objective (ties: the first added), as
    ``min(cands, key=(verdict != "", objective))``. ``cands``: [objective [s], axis, report,
    held verdict, ...] in the order added, the verdict None where not known yet; it is computed
    (``verdict(candidate)``, :func:`.certify.held_verdict`; it may set the axis's b, the V4
    candidate's) and stored only for the candidates in
    ascending objective up to the first that holds: a candidate above one that holds cannot be
    chosen, whatever its verdict (on r9-182 of the random suite the V2 candidate, above the
    b-free optimum that holds it). None where there is no candidate."""
    if not cands:
        return None
    if not all(np.isfinite(c[0]) for c in cands):  # no order to trust: every verdict, and min itself
        for c in cands:
            c[3] = verdict(c) if c[3] is None else c[3]
        return min(cands, key=lambda c: (bool(c[3]), c[0]))
    order = sorted(cands, key=lambda c: c[0])  # stable: ties in the order added
    for c in order:
        c[3] = verdict(c) if c[3] is None else c[3]
        if not c[3]:
            return c
    return order[0]


def _v3_candidates(problem: Problem, opts: DesignOptions, alpha: float, v4: Profile, rep4: Dict[str, AxisReport],
                   progress: Optional[Callable], desired: Profile, filt: Profile
                   ) -> Tuple[Profile, Dict[str, AxisReport], int, float, float, FrozenSet[str]]:
    """V3 contains V4 (b = d) and V2 (b = alpha m): per axis, the best of the V4 optimum, the V2
    optimum and the V3 optimum started from the V4 one (b free), among those that hold V3. The
    V2 optimum is computed only on the axes where it can be the best (:func:`v2_objective_bound`).
    Neither the V3 nor the V2 optimum where the best candidate so far holds both certificates and
    its objective is within V3_FLOOR_RTOL of :func:`objective_floor`, a lower bound of the
    minimum with no condition but the stiffness box [min kbar, max kbar] (below which no
    candidate's objective is): the result is then at most that
    fraction above the best any candidate could give. On the other axes the b-free solve keeps
    the V4 optimum, its start, on the windows where that is within V3_FLOOR_RTOL of
    :func:`.bounds.window_floor` (:func:`_windows_at_floor`), and solves the others; where the
    candidate so formed fails V3's sample certificate, the kept windows are solved too.

    Every candidate holds V3's sample certificate (25)-(27). Where the axis plans for the held
    V3 storage (:func:`.certify.held_applies`), those that also hold the held certificate with
    their own b (:func:`.certify.held_verdict`, ``check_sampled(profile, "v3")``) come first:
    the b-free solve imposes the held conditions with its b (storages.v3), the V4 optimum
    carries the v3-held storage's b = (1 - epsilon) d where that holds both (else b = d,
    :func:`.certify.v3_held_b`), the V2 optimum b = alpha m; the smooth filter's output
    (``filt``, b as for the V4 optimum) is a candidate too, so that where no design holds the
    held certificate and the filter does, the axis is the filter's (status ``filter``). Where
    none holds it, the best by objective stands and its note says that the held certificate
    fails. The last value returned: the axes whose result holds V3's sample certificate (every
    candidate is checked; :func:`.certify.never_worse` need not check it again)."""
    t = problem.times()
    cands: Dict[str, list] = {n: [] for n in problem.axis_names}

    def judge(n, c):  # a candidate's held verdict with its own b
        return held_verdict(t, n, c[1], "v3", desired.axes[n])

    def add(prof, reps, label, b_of, only=None, verdict=judge):
        # b_of(n, a) -> (b, checked): checked True when V3's sample certificate and the held one
        # with that b are already known to hold (v3_held_b_checked found them choosing b), "cert"
        # when the sample certificate is; returns the axes whose candidate holds V3's sample
        # certificate. The held verdict (None: not known yet) only where the choice needs it
        # (_best_candidate: ``verdict(n, c)``)
        added = set()
        for n, a in prof.axes.items():
            if reps[n].status is SolveStatus.FAILED or (only is not None and n not in only):
                continue
            b, checked = b_of(n, a)
            ax = replace(a, extra={"b": b})
            if not checked and not axis_certificate(t, n, ax, "v3", alpha).holds:
                continue
            value = objective_value(problem, single(t, n, ax), opts, desired)  # of k (and d): the same for any b
            cands[n].append([value, ax, replace(reps[n], note=f"V3 result: {label}"),
                             "" if checked is True else None, verdict])
            added.add(n)
        return added

    # the V4 optimum: its b (1 - eps) d where that holds both certificates (v3_held_b_checked), else d;
    # where b = d holds V3's sample certificate the candidate is there either way, and its b and
    # verdict are found only where the choice needs them (on r9-182 of the random suite the b-free
    # optimum, lower and held, is chosen without them); elsewhere now, as the candidate's existence
    # depends on them
    def v4_verdict(n, c):
        b, checked = v3_held_b_checked(t, n, v4.axes[n], desired.axes[n], alpha)
        if checked:
            c[1] = replace(v4.axes[n], extra={"b": b})
            return ""
        return judge(n, c)

    def v4_b(n, a):
        d = a.d.copy()
        if axis_certificate(t, n, replace(a, extra={"b": d}), "v3", alpha).holds:
            return d, "cert"
        return v3_held_b_checked(t, n, a, desired.axes[n], alpha)

    add(v4, rep4, "V4 optimum (b = (1 - eps) d where that holds, else d)", v4_b, verdict=v4_verdict)

    def b_start(n, a):
        des = desired.axes[n]
        return v3_b_start(a.d, v3_held_plan(des.k, des.d, des.mass, problem.dt))

    def best(n):
        return _best_candidate(cands[n], lambda c: c[4](n, c))

    # the b-free and V2 solves only where they can win: not where the V4 candidate holds both
    # certificates and its objective is within V3_FLOOR_RTOL of the minimum with no condition
    # (objective_floor), below which no candidate's objective can be; the V2 solve not either
    # where the b-free optimum is at the floor
    # per axis, [lower, upper] of the floor from the calls so far (objective_floor's ``bracket``):
    # the second call, after the b-free solve, is mostly answered from the first one's
    brackets = {n: [0.0, np.inf, {}] for n in problem.axis_names}  # and where the floor's iterations stopped

    def at_floor(n):  # the best candidate so far holds the held certificate and is at the floor
        if not cands[n]:
            return False
        # first the floor against the lowest objective (the best's is not below it): where the
        # floor is below that, no held verdict is needed for the answer
        enough = min(c[0] for c in cands[n]) / (1.0 + V3_FLOOR_RTOL)
        if objective_floor(problem, n, opts, desired.axes[n], enough, brackets[n]) < enough:
            return False
        c = best(n)
        if c is None or c[3]:
            return False
        enough = c[0] / (1.0 + V3_FLOOR_RTOL)
        return objective_floor(problem, n, opts, desired.axes[n], enough, brackets[n]) >= enough

    floor = frozenset(n for n in problem.axis_names if at_floor(n))
    for n in floor:
        rep = cands[n][0][2]
        cands[n][0][2] = replace(rep, note=f"{rep.note}, within {V3_FLOOR_RTOL:g} of the objective's minimum with no "
                                           "condition but the stiffness box (no b-free or V2 solve)")
    start = {n: (a.k, a.d, b_start(n, a)) for n, a in v4.axes.items()}
    solve3 = [n for n in problem.axis_names if n not in floor]
    rep3: Dict[str, AxisReport] = dict(rep4)  # the axes not solved keep the V4 design's report
    it3, b3, s3 = 0, 0.0, 0.0
    # the b-free solve keeps the V4 optimum (its start) on the windows where that is within
    # V3_FLOOR_RTOL of window_floor, a lower bound of what the solve can reach there
    kept = {n: _windows_at_floor(problem, opts, v4, rep4[n], desired, n) for n in solve3}

    def b_free(only, keep):  # the b-free solve on the axes ``only``, ``keep``: the windows not solved
        wins = {n: replace(rep4[n], windows=[w for w in rep4[n].windows if (w.lo, w.hi) not in keep[n]])
                for n in only}
        solved = [n for n in only if wins[n].windows]
        prof, reps, it, bs, ss = None, {}, 0, 0.0, 0.0
        if solved:
            prof, reps, it, bs, ss, _ = _run(problem, "v3", opts, alpha, start, progress, desired, windows=wins,
                                             only=solved)
            reps = dict(reps)
        axes = {}
        for n in only:
            a4 = v4.axes[n]
            if n not in reps:  # every window kept: the start itself
                axes[n], reps[n] = replace(a4, extra={"b": start[n][2].copy()}), rep4[n]
                continue
            a = prof.axes[n]
            k, d, b = a.k.copy(), a.d.copy(), a.extra["b"].copy()
            for lo, hi in keep[n]:
                k[lo:hi + 1], d[lo:hi + 1], b[lo:hi + 1] = a4.k[lo:hi + 1], a4.d[lo:hi + 1], start[n][2][lo:hi + 1]
            axes[n] = replace(a, k=k, d=d, extra={"b": b})
            if keep[n]:
                reps[n] = replace(reps[n], windows=sorted(reps[n].windows + [w for w in rep4[n].windows
                                                                           if (w.lo, w.hi) in keep[n]],
                                                          key=lambda w: w.lo))
        return Profile(t=t, axes=axes), reps, it, bs, ss

    def label(n, keep):
        if not keep[n]:
            return "V3 optimum (b free)"
        return (f"V3 optimum (b free; the V4 optimum kept on {len(keep[n])} of {len(rep4[n].windows)} windows, "
                f"within {V3_FLOOR_RTOL:g} of their objective's minimum with no condition but the window's "
                "stiffness box)")

    if solve3:
        v3prof, reps, it3, b3, s3 = b_free(solve3, kept)
        rep3.update(reps)
        got = set()
        for n in solve3:
            got |= add(v3prof, reps, label(n, kept), lambda n, a: (a.extra["b"], False), only=[n])
        # where the candidate with V4's windows kept fails V3's sample certificate, those windows
        # are solved too: the b-free optimum as without the skip (windows are solved independently)
        again = [n for n in solve3 if kept[n] and n not in got and reps[n].status is not SolveStatus.FAILED]
        if again:
            v3prof, reps, it, bs, ss = b_free(again, {n: () for n in again})
            it3, b3, s3 = it3 + it, b3 + bs, s3 + ss
            rep3.update(reps)
            add(v3prof, reps, "V3 optimum (b free)", lambda n, a: (a.extra["b"], False))

    # the V2 candidate only on the axes where it can win: where a lower bound of its objective
    # (v2_objective_bound) is below the best candidate's so far, or no candidate holds the
    # held certificate
    def v2_can_win(n):  # a lower bound of the V2 candidate's objective is below the best so far
        # (the candidates so far as points: where one is feasible for the bound's rate floor
        # below ``enough``, that floor is not computed, the answer the same)
        enough = best(n)[0] * (1.0 + V2_BOUND_RTOL)
        return v2_objective_bound(problem, n, opts, alpha, desired.axes[n], enough,
                                  points=[c[1].k for c in cands[n]]) < enough

    need = [n for n in problem.axis_names if n not in floor and not at_floor(n)
            and (best(n) is None or best(n)[3] or v2_can_win(n))]
    iters, b_s, s_s = 0, 0.0, 0.0
    if need:
        v2prof, rep2, iters, b_s, s_s, _ = _run(problem, "v2", opts, alpha,
                                              _filter_inits(problem, "v2", False, only=need), progress, desired,
                                              only=need)
        add(v2prof, rep2, "V2 optimum (b = alpha m)", lambda n, a: (np.full_like(a.d, alpha * a.mass), False))
    # the smooth filter's output, where no design holds the held certificate
    freps = {n: replace(rep3[n], status=SolveStatus.FILTER,
                        detail="no V3 design holds the held certificate with its own b: " + best(n)[3]
                        if best(n) is not None else "no V3 design holds its certificate")
             for n in problem.axis_names}
    add(filt, freps, "the smooth V4 filter's output", lambda n, a: (filter_axis_b(problem, n, a).extra["b"], False),
        only=[n for n in problem.axis_names if best(n) is None or best(n)[3]])
    axes, reps = {}, {}
    for n in problem.axis_names:
        c = best(n)
        if c is not None:
            _, axes[n], reps[n], held, _ = c
            if held:
                reps[n] = replace(reps[n], note=f"{reps[n].note}; {held}")
        else:  # nothing certified: left to never_worse (the filter's output)
            axes[n] = replace(v4.axes[n], extra={"b": v4.axes[n].d.copy()})
            reps[n] = replace(rep3[n], status=SolveStatus.FAILED,
                              detail="no V3 candidate holds its certificate: " + (rep3[n].detail or "V3 solve"))
    prof = Profile(t=t, axes=axes, meta={**v4.meta, "method": "offline-v3"})
    certified = frozenset(n for n in problem.axis_names if best(n) is not None)
    return prof, reps, iters + it3, b_s + b3, s_s + s3, certified


def _windows_at_floor(problem: Problem, opts: DesignOptions, v4: Profile, rep: AxisReport, desired: Profile,
                      n: str) -> Tuple[Tuple[int, int], ...]:
    """The windows (lo, hi) of axis ``n``'s V4 design (``rep``) on which V3's b-free solve keeps
    the V4 optimum, its start: where the V4 optimum's part of the objective (the terms centred at
    lo - 1 .. hi + 1, :func:`.axis.objective_value` with ``window``) is within V3_FLOOR_RTOL of
    :func:`.bounds.window_floor`, below which the b-free solve cannot bring that part (it keeps
    the samples outside the window and the window's stiffness box). The windows are solved
    independently (each between fixed desired samples), so the b-free candidate with these
    windows kept is at most V3_FLOOR_RTOL above the one with every window solved, in objective
    (only windows whose neighbours are 3 samples away or more, as windows.merge leaves them: no
    term of one window's part then has a sample of another). No window (an empty tuple) where
    the V4 design failed on the axis."""
    if rep.status is SolveStatus.FAILED:
        return ()
    one = single(problem.times(), n, v4.axes[n])
    out = []
    wins = sorted(rep.windows, key=lambda w: w.lo)
    for i, w in enumerate(wins):
        if (i > 0 and w.lo - wins[i - 1].hi < 3) or (i + 1 < len(wins) and wins[i + 1].lo - w.hi < 3):
            continue
        part = objective_value(problem, one, opts, desired, window=(w.lo, w.hi))
        enough = part / (1.0 + V3_FLOOR_RTOL)
        if part > 0 and window_floor(problem, n, opts, desired.axes[n], w.lo, w.hi, enough) >= enough:
            out.append((w.lo, w.hi))
    return tuple(out)


#: Weight of the damping tracking term in the V2 free-damping candidate of a coupled design
#: (:func:`_v2_candidates`): the comparison is on k (ISE); with the default 0.1 the free design
#: traded k's tracking for d's and ended worse than its own start on r9-174 of the random suite.
V2_FREE_WD = 1e-3


def _certified_ise(t: np.ndarray, name: str, ax: AxisProfile, rep: AxisReport, alpha: float, des: Profile
                   ) -> Optional[float]:
    """ISE [s] of one V2 axis against the desired ``des`` when it holds V2 with ``alpha``, else None."""
    if rep.status is SolveStatus.FAILED or not axis_certificate(t, name, ax, "v2", alpha).holds:
        return None
    return ise(single(t, name, ax), des)


def _v2_candidates(problem: Problem, opts: DesignOptions, alpha: float, prof: Profile, reports: Dict[str, AxisReport],
                   filt: Profile, progress: Optional[Callable], desired: Profile
                   ) -> Tuple[Profile, Dict[str, AxisReport], int, float, float]:
    """V2, per axis whose design does not hold its certificate or tracks worse than filter (19)
    (ISE): the best certified of that design, the V2 design with free damping (only with coupled
    damping; with free damping that is the design already run) from filter (19) run with the
    design's alpha and per-period margin (:func:`.certify.v2_start_axis`, a feasible point of it)
    with the best lead of its input (:func:`.certify.v2_best_lead`), and that start itself
    (status ``filter``); with coupled damping, where none of these tracks as well as filter (19),
    also that start without the alpha-monotone cap (a condition of free damping only, which
    slows a fall of k whose damping rises; status ``filter``). Why coupled damping can track
    worse: with d tied to k (the damping-ratio rule) the design's feasible set does not contain
    filter (19)'s output, whose damping follows the straight (k, d) line to each target
    (docs/designer.md, "What never worse means for V2")."""
    t = problem.times()
    axes, reps = dict(prof.axes), dict(reports)
    iters, build_s, solve_s = 0, 0.0, 0.0

    def start_candidate(n: str, why: str, des, ax: AxisProfile, lead: int, order: int, cap: str = "") -> tuple:
        """Axis ``n``'s start ``ax`` (filter (19) with the design's alpha and per-period margin,
        ``cap`` naming its caps where not the default, its input ``lead`` samples ahead) as the
        candidate (ISE or None where uncertified, order, axis, report with status ``filter``)."""
        rep = replace(reports[n], status=SolveStatus.FILTER,
                      detail=f"{why}; the axis is filter (19) run with the design's alpha and per-period margin{cap}"
                             + (f", its input {lead} samples ahead" if lead else ""))
        return _certified_ise(t, n, ax, rep, alpha, des), order, ax, rep

    for n in problem.axis_names:
        des = single(t, n, desired.axes[n])
        e_filter = ise(single(t, n, filt.axes[n]), des)
        e_design = _certified_ise(t, n, prof.axes[n], reports[n], alpha, des)
        if e_design is not None and e_design <= e_filter:
            continue
        why = (f"the design tracks worse than filter (19) (ISE {e_design:.6g} s against {e_filter:.6g} s)"
               if e_design is not None else "the design fails: " + (
                   reports[n].detail if reports[n].status is SolveStatus.FAILED
                   else failed_rows(axis_certificate(t, n, prof.axes[n], "v2", alpha))))
        cands = [(e_design, 0, prof.axes[n], reports[n])]  # (ISE, order, axis, report)
        lax, lead = v2_best_lead(problem, n, alpha)
        if opts.damping == "coupled":
            free = opts.model_copy(update={"damping": "free", "damping_weight": V2_FREE_WD})
            out = design_axis(problem, n, "v2", free, alpha, (lax.k.copy(), lax.d.copy(), None), progress,
                              desired=desired.axes[n])
            iters, build_s, solve_s = iters + out.iterations, build_s + out.build_s, solve_s + out.solve_s
            fax = AxisProfile(k=out.k, d=out.d, mass=lax.mass)
            cands.append((_certified_ise(t, n, fax, out.report, alpha, des), 1, fax,
                          replace(out.report, note=f"V2 with free damping: {why}")))
        cands.append(start_candidate(n, why, des, lax, lead, 2))
        cands = [c for c in cands if c[0] is not None]
        if opts.damping == "coupled" and not any(c[0] <= e_filter for c in cands):
            # the coupled design has no alpha-monotone condition (free damping's 2 k - ddot >= 0):
            # the start without that cap, where it slowed a fall of k whose damping rises (r211-101)
            max_, mlead = v2_best_lead(problem, n, alpha, monotone=False)
            cand = start_candidate(n, why, des, max_, mlead, 3, cap=" on (13), no alpha-monotone cap")
            if cand[0] is not None:
                cands.append(cand)
        if cands:
            _, _, axes[n], reps[n] = min(cands, key=lambda c: (c[0], c[1]))
    return Profile(t=t, axes=axes, meta=prof.meta), reps, iters, build_s, solve_s


def _v3_refusal(problem: Problem, desired: Profile) -> str:
    """Why V3 cannot serve a desired damping of 0: the checker's own conditions. V3 holds when
    (26) d - b >= 0 and b > 0 hold at every sample (``vicopt.conditions``, rows "(26)"
    and "b>0"), so d > 0 there; the design's damping is the desired one wherever it holds a level
    (outside its windows, and on coupled windows at the levels), so a desired damping of 0 at a
    sample leaves no b. (The checker's rounding tolerance on (26), 1e-12 of the axis's largest
    damping, is not a margin to design into.)"""
    t = problem.times()
    for name, ax in desired.axes.items():
        zero = np.flatnonzero(ax.d[1:-1] <= 0.0)
        if zero.size:
            return (f"V3's conditions (26) d - b >= 0 and b > 0 need d > 0 at every sample; axis {name} has a "
                    f"desired damping of 0 from t = {t[zero[0] + 1]:.3f} s ({zero.size} samples), which the design "
                    f"keeps; use storage v4 or a positive damping")
    return "V3's conditions (26) d - b >= 0 and b > 0 need d > 0; a desired damping is 0"


def design(problem: Problem, opts: DesignOptions, progress: Optional[Callable] = None) -> DesignResult:
    """Design the profile of ``problem`` for ``opts.storage`` (see module docstring).

    Every axis ends with a certified profile whose ISE is at most the online filter's: the
    optimum when the solver finds one, else the filter's output (status ``filter``).

    Parameters
    ----------
    problem : Problem
        The problem designed.
    opts : DesignOptions
        Options (:func:`vicopt.designer.resolve` merges the problem's and the caller's).
    progress : callable, optional
        Called with progress updates of the solves.

    Returns
    -------
    DesignResult
        ``success`` is False only when not even the filter's output holds the certificate
        (status ``failed``); the caller decides (``vicopt solve`` raises SolveError).
    """
    # one BLAS thread: the designer's linear algebra is banded, O(N) level-1/2 work (dot products,
    # pbtrf at half-bandwidth 3p - 1, MUMPS in the IPOPT fallback) that threads do not speed up;
    # OpenBLAS threads a dot product above 10,000 entries, and on a shared machine its waiting
    # threads cost more than the product (r9-024 of the random suite, 12,000-sample windows:
    # 2.24 s CPU with OpenBLAS's 2 threads, 0.90 s with 1)
    # (:func:`.blas.one_blas_thread`: threadpoolctl's limit without its ~1 ms library scan per design)
    with one_blas_thread():
        return _design(problem, opts, progress)


def _pipeline(problem: Problem, storage: str, opts: DesignOptions, alpha: float, filt: Profile,
              progress: Optional[Callable], desired: Profile
              ) -> Tuple[Profile, Dict[str, AxisReport], int, float, float]:
    """Every axis designed, the V2 / V3 candidates, then the filter floor (:func:`.certify.never_worse`)."""
    # V2 with free damping starts from filter (19) with the design's alpha and margin, a feasible
    # point of it (filter (19)'s own output is not); every other design from the online filter
    init_of = v2_start_profile(problem, alpha) if storage == "v2" and opts.damping == "free" else filt
    inits = {n: (a.k, a.d, None) for n, a in init_of.axes.items()}
    # V3's V4 candidate with the held V3 storage's conditions, as the V4 design: with b = (1 - eps) d
    # it is a feasible point of V3's held conditions on its own b (v3_plan.v3_held_plan), the start of
    # the b-free solve
    prof, reports, iters, b_s, s_s, _ = _run(problem, "v2" if storage == "v2" else "v4", opts, alpha, inits,
                                             progress, desired)
    if storage == "v2":
        prof, reports, it2, b2, s2 = _v2_candidates(problem, opts, alpha, prof, reports, filt, progress, desired)
        iters, b_s, s_s = iters + it2, b_s + b2, s_s + s2
    certified: FrozenSet[str] = frozenset()
    if storage == "v3":
        prof, reports, it3, b3, s3, certified = _v3_candidates(problem, opts, alpha, prof, reports, progress, desired,
                                                               filt)
        iters, b_s, s_s = iters + it3, b_s + b3, s_s + s3
    prof, reports = never_worse(problem, storage, opts, alpha, prof.with_meta(method=f"offline-{storage}"), reports, filt,
                                 desired, certified)
    return prof, reports, iters, b_s, s_s


def _v2_sampled_retry(problem: Problem, opts: DesignOptions, alpha: float, filt: Profile,
                      progress: Optional[Callable], desired: Profile, prof: Profile, reports: Dict[str, AxisReport]
                      ) -> Tuple[Profile, Dict[str, AxisReport], float, int, float, float]:
    """V2 designs with alpha SAMPLED_ALPHA below min d / max m can fail the sampled V2 check:
    where the damping is at its lowest level, (12) d - alpha m >= 0 holds with only that
    fraction as margin, too little for the held period at coarse rates (random suite: 32 of 200,
    at 100-250 Hz and on explicit-damping windows whose free damping sits at d_min; docs/designer.md). There the whole design runs again with alpha
    further below (SAMPLED_ALPHA_RETRY), and the retry is kept when it passes the sample
    certificate and the sampled check and no axis tracks worse than both filter (19) and the
    first design (ISE). Returns (profile, reports, alpha, iterations, build [s], solve [s])."""
    iters, b_s, s_s = 0, 0.0, 0.0
    if alpha <= 0 or opts.damping not in ("coupled", "free"):
        return prof, reports, alpha, iters, b_s, s_s
    first = check_sampled(prof, "v2", alpha=alpha)
    if first.holds:
        return prof, reports, alpha, iters, b_s, s_s
    t = problem.times()
    base = profile_alpha(desired)
    for frac in SAMPLED_ALPHA_RETRY:
        a2 = base * (1.0 - frac)
        p2, r2, it, b, sv = _pipeline(problem, "v2", opts, a2, filt, progress, desired)
        iters, b_s, s_s = iters + it, b_s + b, s_s + sv
        if any(r.status is SolveStatus.FAILED for r in r2.values()) or not check(p2, "v2", alpha=a2).holds \
                or not check_sampled(p2, "v2", alpha=a2).holds:
            continue
        worse = []
        for n in problem.axis_names:
            des = single(t, n, desired.axes[n])
            e2 = ise(single(t, n, p2.axes[n]), des)
            if e2 > ise(single(t, n, filt.axes[n]), des) and e2 > ise(single(t, n, prof.axes[n]), des):
                worse.append(n)
        if worse:
            continue
        a = min(first.axes, key=lambda x: x.min_margin) if first.axes else None
        why = (f"alpha {frac:g} below min d / max m: with {SAMPLED_ALPHA:g} the sampled V2 check failed"
               + (f" (worst period {a.min_margin:.3g} at t = {a.t_min:.3f} s)" if a is not None else ""))
        r2 = {n: replace(r, note="; ".join(x for x in (r.note, why) if x)) for n, r in r2.items()}
        return p2, r2, a2, iters, b_s, s_s
    return prof, reports, alpha, iters, b_s, s_s


def _design(problem: Problem, opts: DesignOptions, progress: Optional[Callable]) -> DesignResult:
    if opts.objective == "min-time":
        return design_min_time(problem, opts, progress)
    t_start = time.perf_counter()
    storage = opts.storage
    desired = problem.desired_profile()
    alpha = profile_alpha(desired)  # = problem.alpha(): min desired d / max m
    if storage == "v2":  # (12) strict, for the sampled-data certificate (storages.SAMPLED_ALPHA)
        alpha *= 1.0 - SAMPLED_ALPHA
    if storage == "v3" and alpha <= 0:
        raise InputError("storage", "v3", _v3_refusal(problem, desired))
    # V3: the filter's b only on the axes where its output is used as a V3 profile (filter_axis_b)
    filt = filter_profile(problem, storage, with_b=storage != "v3")
    prof, reports, iters, b_s, s_s = _pipeline(problem, storage, opts, alpha, filt, progress, desired)
    if storage == "v2":
        prof, reports, alpha, it2, b2, s2 = _v2_sampled_retry(problem, opts, alpha, filt, progress, desired, prof,
                                                              reports)
        iters, b_s, s_s = iters + it2, b_s + b2, s_s + s2
    # V2 (and V3's b = alpha m) with the design's alpha: any alpha <= min d / max m makes (12) hold
    cert_alpha = alpha if storage in ("v2", "v3") else None
    cert = check(prof, storage, alpha=cert_alpha)
    replaced = False  # the whole profile replaced by the filter's output after never_worse
    if not cert.holds:  # every axis holds on its own: not expected
        reason = "certificate fails: " + failed_rows(cert)
        if storage == "v3":
            filt = filter_with_b(problem, filt)
        if check(filt, storage, alpha=cert_alpha).holds and not any(filter_admissible(opts, a, desired.axes[n].k)
                                                                    for n, a in filt.axes.items()):
            prof = Profile(t=prof.t, axes=dict(filt.axes), meta=prof.meta)
            reports = {n: replace(r, status=SolveStatus.FILTER, detail=reason) for n, r in reports.items()}
            replaced = True
        else:
            reports = {n: replace(r, status=SolveStatus.FAILED, detail=reason) for n, r in reports.items()}
        cert = check(prof, storage, alpha=cert_alpha)
    if storage == "v4":  # the held-profile certificate (docs/sampled.md): failing it is a solver bug
        # never_worse has checked it on every axis it kept (the design or the filter's output): left
        # to check are the axes that failed (their detail becomes the held failure, if there is one)
        # and the filter's output where it replaced the whole profile above
        for n, a in prof.axes.items():
            if not (replaced or reports[n].status is SolveStatus.FAILED):
                continue
            why = held_failure(prof.t, n, a, storage, desired.axes[n])
            if why:
                reports[n] = replace(reports[n], status=SolveStatus.FAILED, detail=why)
    status = SolveStatus.worst([r.status for r in reports.values()])
    detail = "; ".join(f"axis {n} {r.status.value}: {r.detail}" for n, r in reports.items() if r.detail)
    kkt = worst_kkt([r.kkt_error for r in reports.values() if r.status is not SolveStatus.FILTER])
    ok = cert.holds and status is not SolveStatus.FAILED
    value = objective_value(problem, prof, opts, desired)
    total = time.perf_counter() - t_start
    return DesignResult(profile=prof.with_meta(storage=storage, objective=opts.objective), storage=storage,
                        objective=opts.objective, solver=opts.solver, objective_value=value,
                        ise=ise(prof, desired), certificate=cert, success=ok, status=status,
                        iterations=iters, build_s=b_s, solve_s=total - b_s, axes=reports,
                        alpha=alpha if storage in ("v2", "v3") else None, options=opts.model_dump(),
                        kkt_error=kkt, detail=detail)
