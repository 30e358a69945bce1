"""The last step of the per-axis pipeline: the certificate, and the online filter as the floor.

The online filter's output is a feasible point of the design (smooth V4 filter: V4, V3 with
b = d, free damping; filter (19): V2). So every axis ends with either the designed samples,
when they hold the checker's certificate and track at least as well as the filter (ISE), or
the filter's output (status ``filter``), unless a design option excludes it
(:func:`filter_admissible`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Dict, FrozenSet, Optional, Tuple

import numpy as np

from ..conditions import check
from ..filters import filter_problem
from ..filters.paper import MultiLevelFilter, run
from ..metrics import ise
from ..problem import DesignOptions, Problem
from ..profile import AxisProfile, Profile
from ..sampled import HELD_CERTIFICATE, check_sampled, held_bounds, held_epsilon
from .result import AxisReport, SolveStatus
from .storages import SAMPLED_MARGIN

def single(t: np.ndarray, name: str, ax: AxisProfile) -> Profile:
    """A one-axis :class:`Profile`.

    Parameters
    ----------
    t : ndarray, shape (N + 1,)
        Sample times [s].
    name : str
        Axis name.
    ax : AxisProfile
        The axis.

    Returns
    -------
    Profile
    """
    return Profile(t=t, axes={name: ax})


def axis_certificate(t: np.ndarray, name: str, ax: AxisProfile, storage: str, alpha: float):
    """The checker's verdict on one axis (V2/V3 with the design's alpha, see :func:`design`).

    Parameters
    ----------
    t, name, ax
        As :func:`single`: sample times [s], axis name, the axis's k [N/m], d [N s/m] (and b).
    storage : {"v4", "v2", "v3"}
        Storage function checked.
    alpha : float
        alpha [1/s], used for V2 and V3.

    Returns
    -------
    Certificate
    """
    return check(single(t, name, ax), storage, alpha=alpha if storage in ("v2", "v3") else None)


def held_applies(t: np.ndarray, des: AxisProfile, ax: Optional[AxisProfile] = None) -> bool:
    """Whether the designer plans for the held V3 storage on this axis (``des``: its desired
    profile, from which the designer takes the plan): some desired damping, and a rate fast
    enough for the stiffness (vicopt.sampled.held_bounds gives a plan; docs/sampled.md, limits);
    and, for a profile ``ax`` to be certified, a damping > 0 at every sample (where d = 0 the
    V3 family has no storage, vicopt.sampled.held_refusal: zero_stiffness's optimum stays at
    k = d = 0). Elsewhere the held certificate is reported, not imposed.

    Parameters
    ----------
    t : ndarray, shape (N + 1,)
        Sample times [s].
    des : AxisProfile
        The axis's desired profile (k [N/m], d [N s/m], mass [kg]).
    ax : AxisProfile, optional
        The profile to be certified; None: the plan only.
    """
    dt = float(t[1] - t[0])
    kmax, dmax = float(np.max(des.k)), float(np.max(des.d))
    if ax is not None and not np.all(ax.d > 0):
        return False
    return dmax > 0 and held_bounds(kmax, dmax, des.mass, dt)[1] is not None


def held_verdict(t: np.ndarray, name: str, ax: AxisProfile, storage: str, des: AxisProfile) -> str:
    """Why a V4 or V3 axis fails its held-profile certificate (docs/sampled.md: V4 the held V3
    storage ``v3-held``, V3 the held V3 storage with the axis's own b, ``v3``), or "" when it
    holds, when it does not apply (:func:`held_applies`) and for other storages.

    Parameters
    ----------
    t : ndarray, shape (N + 1,)
        Sample times [s].
    name : str
        Axis name.
    ax : AxisProfile
        The axis's profile (designed or the filter's output; V3: with its ``b`` column).
    storage : str
        The design's storage; ``"v4"`` and ``"v3"`` are checked.
    des : AxisProfile
        The axis's desired profile (the plan, :func:`held_applies`).
    """
    if storage not in ("v4", "v3") or not held_applies(t, des, ax):
        return ""
    held = HELD_CERTIFICATE[storage]
    cert = check_sampled(single(t, name, ax), held)
    if cert.holds:
        return ""
    a = cert.axes[0]
    return (f"held certificate ({held}) fails: worst period {a.min_margin:.3g} at t = {a.t_min:.3f} s, "
            f"{a.n_violations} periods, {a.n_storage_violations} storage samples"
            + (f" ({a.reason})" if a.reason else ""))


def held_failure(t: np.ndarray, name: str, ax: AxisProfile, storage: str, des: AxisProfile) -> str:
    """:func:`held_verdict` where the held certificate is required of a design: V4 (its design
    imposes the v3-held conditions, so failing it is a solver bug); "" for other storages. A V3
    design is not required to pass it: among V3's candidates those that pass it are preferred
    (:func:`vicopt.designer.run._v3_candidates`), and its verdict is reported.

    Parameters
    ----------
    t, name, ax, storage, des
        As :func:`held_verdict`.
    """
    return held_verdict(t, name, ax, storage, des) if storage == "v4" else ""


def v3_held_b(t: np.ndarray, name: str, ax: AxisProfile, des: AxisProfile, alpha: float) -> np.ndarray:
    """The b [N s/m] a V4-type axis (the V4 candidate of V3, the smooth filter's output) carries
    as a V3 profile: (1 - epsilon) d, the b of the held V3 storage ``v3-held``
    (:func:`vicopt.sampled.held_epsilon`), where the design plans for the held storage
    (:func:`held_applies`), epsilon < 1 and the axis holds both V3's sample certificate (25)-(27)
    and the held certificate with that b; else d (the V4 embedding of V3, which holds (25)-(27)
    wherever V4's (29)-(30) hold). With b = (1 - epsilon) d, (27) is (1 - epsilon) (30)/2 -
    epsilon kdot/2: a profile at (30)'s limit while k rises fails it (r9-156 of the random suite,
    explicit damping: -0.2 relative).

    Parameters
    ----------
    t : ndarray, shape (N + 1,)
        Sample times [s].
    name : str
        Axis name.
    ax : AxisProfile
        The axis (k [N/m], d [N s/m], mass [kg]).
    des : AxisProfile
        Its desired profile (the plan, :func:`held_applies`).
    alpha : float
        alpha of the V3 sample check [1/s].
    """
    return v3_held_b_checked(t, name, ax, des, alpha)[0]


def v3_held_b_checked(t: np.ndarray, name: str, ax: AxisProfile, des: AxisProfile, alpha: float
                      ) -> Tuple[np.ndarray, bool]:
    """:func:`v3_held_b` and whether it has already found, for that b, both V3's sample
    certificate (:func:`axis_certificate` with ``alpha``) and the held one (:func:`held_verdict`
    "") to hold: True where it returns (1 - epsilon) d (it checked both to choose it), False
    where it returns d (nothing checked for that b). V3's candidates
    (:func:`vicopt.designer.run._v3_candidates`) then need not check the V4 candidate again.

    Parameters
    ----------
    t, name, ax, des, alpha
        As :func:`v3_held_b`.

    Returns
    -------
    b : ndarray, shape (N + 1,)
        [N s/m].
    checked : bool
    """
    d = np.asarray(ax.d, float)
    if held_applies(t, des, ax):
        eps = held_epsilon(ax.k, d, float(ax.mass), float(t[1] - t[0]))
        if eps < 1.0:
            b = (1.0 - eps) * d
            held = replace(ax, extra={**ax.extra, "b": b})
            if axis_certificate(t, name, held, "v3", alpha).holds and not held_verdict(t, name, held, "v3", des):
                return b, True
    return d.copy(), False


def failed_rows(cert) -> str:
    """The failing rows of a certificate in one phrase: axis, condition, minimum relative margin and its time [s]."""
    return ", ".join(f"{r['axis']} {r['condition']} min relative {r['min_relative']:.3g} at t = {r['t_min_s']:.3f} s"
                     for r in cert.rows() if not r["holds"])


def filter_admissible(opts: DesignOptions, fax: AxisProfile, kbar: np.ndarray) -> str:
    """Why the filter's output is not a feasible point of the design's options ("" if it is).

    Parameters
    ----------
    opts : DesignOptions
        ``never_above_desired`` (the filter lags behind a fall) and, with free damping, ``d_min``
        [N s/m].
    fax : AxisProfile
        The filter's output on the axis.
    kbar : ndarray, shape (N + 1,)
        Desired stiffness [N/m].

    Returns
    -------
    str
    """
    if opts.never_above_desired and np.any(fax.k > kbar):
        return "the filter's output exceeds the desired stiffness (never_above_desired)"
    if opts.damping == "free" and opts.d_min is not None and float(np.min(fax.d)) < opts.d_min:
        return "the filter's damping is below d_min"
    return ""


def never_worse(problem: Problem, storage: str, opts: DesignOptions, alpha: float, prof: Profile,
                 reports: Dict[str, AxisReport], filt: Profile, desired: Profile,
                 certified: FrozenSet[str] = frozenset()) -> Tuple[Profile, Dict[str, AxisReport]]:
    """Per axis: keep the designed samples when they hold the certificate and their ISE is at most the filter's;
    otherwise take the filter's output (a feasible point of the design) and say so in the axis's status.

    Options the filter does not satisfy (``never_above_desired``, a ``d_min`` above its damping)
    exclude this fallback and the comparison.

    Parameters
    ----------
    problem : Problem
        Grid of the profiles.
    storage : {"v4", "v2", "v3"}
        Storage of the certificate.
    opts : DesignOptions
        The design's options.
    alpha : float
        alpha of V2/V3 [1/s].
    prof : Profile
        The designed profile.
    reports : dict of str to AxisReport
        The designed axes' reports.
    filt : Profile
        The online filter's output.
    desired : Profile
        The desired profile (for the ISE [s]).
    certified : frozenset of str
        Axes of ``prof`` already found to hold :func:`axis_certificate` (``storage``, ``alpha``):
        not checked again (V3's candidates are each checked before one is chosen).

    Returns
    -------
    profile : Profile
        Per axis the design or the filter's output.
    reports : dict of str to AxisReport
        Updated statuses and details.
    """
    t = problem.times()
    axes, out = dict(prof.axes), dict(reports)
    for name, ax in prof.axes.items():
        rep = reports[name]
        des = single(t, name, desired.axes[name])
        fax = filt.axes[name]
        not_admissible = filter_admissible(opts, fax, desired.axes[name].k)
        reason, tracks_worse = "", False  # tracks_worse: certified, but its ISE exceeds the filter's
        if rep.status is SolveStatus.FAILED:
            reason = rep.detail
        else:
            cert = None if name in certified else axis_certificate(t, name, ax, storage, alpha)
            holds = cert is None or cert.holds
            held_why = held_failure(t, name, ax, storage, desired.axes[name]) if holds else ""
            if not holds:
                reason = "certificate fails: " + failed_rows(cert)
            elif held_why:  # not expected: the design imposes it
                reason = held_why
            else:
                e_ax, e_f = ise(single(t, name, ax), des), ise(single(t, name, fax), des)
                if e_ax > e_f and not not_admissible:
                    reason, tracks_worse = f"ISE {e_ax:.6g} s above the filter's {e_f:.6g} s", True
        if not reason:
            continue
        if storage == "v3":  # its b, where the filter's output is needed as a V3 profile
            fax = filter_axis_b(problem, name, fax)
        fcert = axis_certificate(t, name, fax, storage, alpha)
        f_held = held_failure(t, name, fax, storage, desired.axes[name])
        f_ok = fcert.holds and not f_held
        f_why = failed_rows(fcert) if not fcert.holds else f_held
        if tracks_worse and not f_ok:
            # the filter's output is no feasible point here (it fails the certificate): the
            # certified design stands
            out[name] = replace(rep, detail="; ".join(x for x in (rep.detail, f"{reason}, but the filter's output "
                                                                   f"fails the certificate: {f_why}") if x))
            continue
        if not_admissible:
            out[name] = replace(rep, status=SolveStatus.FAILED, detail=f"{reason}; no fallback: {not_admissible}")
        elif f_ok:
            axes[name] = fax
            out[name] = replace(rep, status=SolveStatus.FILTER, detail=reason)
        else:
            out[name] = replace(rep, status=SolveStatus.FAILED,
                                detail=f"{reason}; the filter's output fails too: {f_why}")
    return Profile(t=prof.t, axes=axes, meta=prof.meta), out


def v2_start_profile(problem: Problem, alpha: float) -> Profile:
    """Filter (19) run with the V2 design's alpha and its per-period margin: a feasible point of
    the V2 design with free damping (``MultiLevelFilter(margin=SAMPLED_MARGIN)``: (13) over every
    period at both of its samples with the margin, hence (13) on the central differences, and
    the "alpha-monotone" condition; (12) d >= alpha m holds since d stays between desired
    dampings, each >= alpha m). Filter (19) itself runs with the problem's alpha (min d / max m,
    SAMPLED_ALPHA above the design's) and no margin, so its output is no such point; this one
    tracks about 1 % worse (the margin slows every rate-limited rise by 1 %).

    Parameters
    ----------
    problem : Problem
        Grid, beta [1/s], masses [kg], desired profile.
    alpha : float
        The design's alpha [1/s].

    Returns
    -------
    Profile
        k [N/m], d [N s/m] per axis.
    """
    axes = {name: v2_start_axis(problem, name, alpha) for name in problem.axis_names}
    return Profile(t=problem.times(), axes=axes, meta={"method": "v2-design-start", "problem": problem.name})


def v2_start_axis(problem: Problem, name: str, alpha: float, shift: int = 0, monotone: bool = True) -> AxisProfile:
    """One axis of :func:`v2_start_profile`, the filter driven by the desired profile advanced by
    ``shift`` samples (kbar[n + shift], the last value held beyond the end; non-causal, as the
    design may be). The output starts at kbar[0] and holds the same per-period conditions for
    any input, so it is a feasible point of the V2 design with free damping for every shift
    (with ``monotone`` False, of V2's conditions with ``alpha`` only: no alpha-monotone cap).

    Parameters
    ----------
    problem : Problem
        Grid, beta [1/s], the axis's mass [kg] and desired profile.
    name : str
        Axis name.
    alpha : float
        The design's alpha [1/s].
    shift : int
        Samples by which the filter's input leads the desired profile (>= 0).
    monotone : bool
        The alpha-monotone cap of free damping (``MultiLevelFilter(monotone=...)``); default True.

    Returns
    -------
    AxisProfile
        k [N/m], d [N s/m].
    """
    des = problem.desired_axis(name)
    k_in = np.concatenate([des.k[shift:], np.full(shift, des.k[-1])])
    d_in = np.concatenate([des.d[shift:], np.full(shift, des.d[-1])])
    st = MultiLevelFilter("v2", des.mass, problem.beta, problem.dt, float(des.k[0]), float(des.d[0]),
                          alpha=alpha, margin=SAMPLED_MARGIN, monotone=monotone)
    k, d = run(st, k_in, d_in)
    return AxisProfile(k=k, d=d, mass=des.mass)


#: Leads tried by :func:`v2_best_lead` [samples]: 0 and powers of two up to 256 (0.5 ms .. 1 s at
#: 250 Hz - 4 kHz); on the random suite the best lead of an axis lay between 2 and 200 samples.
V2_LEADS = (0,) + tuple(2 ** j for j in range(9))


def v2_best_lead(problem: Problem, name: str, alpha: float, monotone: bool = True) -> Tuple[AxisProfile, int]:
    """The start of :func:`v2_start_axis` with the lead of :data:`V2_LEADS` that tracks best (ISE):
    the V2 design's own floor. Without a lead it tracks about 1 % worse than filter (19) (the
    per-period margin); a lead of a few samples more than makes up for it on every axis measured
    (docs/designer.md).

    Parameters
    ----------
    problem : Problem
        As :func:`v2_start_axis`.
    name : str
        Axis name.
    alpha : float
        The design's alpha [1/s].
    monotone : bool
        As :func:`v2_start_axis`.

    Returns
    -------
    axis : AxisProfile
        The best start.
    lead : int
        Its lead [samples].
    """
    t = problem.times()
    des = single(t, name, problem.desired_axis(name))
    best = None
    N = len(t) - 1
    for lead in V2_LEADS:
        if lead > N:
            break
        ax = v2_start_axis(problem, name, alpha, lead, monotone)
        e = ise(single(t, name, ax), des)
        if best is None or e < best[0]:
            best = (e, ax, lead)
    return best[1], best[2]


def filter_profile(problem: Problem, storage: str, with_b: bool = True) -> Profile:
    """The online filter whose output is a feasible point of the design: smooth V4 (V4, V3, free
    damping), filter (19) (V2). For V3 its b is that of the held V3 storage, (1 - epsilon) d,
    where the output holds V3's sample certificate and the held one with it (the smooth filter
    plans for v3-held, docs/sampled.md), else d (:func:`v3_held_b`); with ``with_b`` False the
    axes carry no b, to be derived (:func:`filter_axis_b`) only where the output is used as a
    V3 profile (the V3 design: its candidate or its fallback, a few axes at most).

    Parameters
    ----------
    problem : Problem
        Grid, beta [1/s], masses [kg], desired profile.
    storage : {"v4", "v2", "v3"}
        The design's storage.
    with_b : bool, optional
        V3: derive each axis's b (default); False leaves it to :func:`filter_axis_b`.

    Returns
    -------
    Profile
        k [N/m], d [N s/m] per axis (V3 with ``with_b``: and b [N s/m]).
    """
    # the smooth filter in C where available (vicopt.filters.native: the same doubles, paper_1d 35 -> 2 ms)
    filt = filter_problem(problem, "v2" if storage == "v2" else "v4-smooth", native=True)
    return filter_with_b(problem, filt) if storage == "v3" and with_b else filt


def filter_with_b(problem: Problem, filt: Profile) -> Profile:
    """The smooth filter's output ``filt`` as a V3 profile: :func:`filter_axis_b` on every axis."""
    return Profile(t=filt.t, axes={n: filter_axis_b(problem, n, a) for n, a in filt.axes.items()}, meta=filt.meta)


def filter_axis_b(problem: Problem, name: str, ax: AxisProfile) -> AxisProfile:
    """The smooth filter's output on axis ``name`` as a V3 profile: with the b of
    :func:`filter_profile` (:func:`v3_held_b` with the problem's alpha), unless it carries one.

    Parameters
    ----------
    problem : Problem
        Grid and the axis's desired profile.
    name : str
        Axis name.
    ax : AxisProfile
        The filter's output on the axis (k [N/m], d [N s/m]).

    Returns
    -------
    AxisProfile
        ``ax`` with ``extra["b"]`` [N s/m].
    """
    if "b" in ax.extra:
        return ax
    b = v3_held_b(problem.times(), name, ax, problem.desired_axis(name), problem.alpha())
    return replace(ax, extra={**ax.extra, "b": b})


