"""The ``min-time`` objective: the earliest arrival of a single transition per axis.

The profile is held at the first level until the desired switch (a min-time design is causal:
started earlier, any arrival time could be met). The arrival sample n_T is the first from which
k stays within :data:`~vicopt.designer.options.MIN_TIME_TOL` of the step from the new level.
The earliest feasible n_T is found by bisection: a probe fixes the band from n_T on (bounds on
gamma) and solves the ``track`` problem under it with IPOPT, which reports infeasible probes
(the banded interior point does not detect infeasibility). The upper end of the bisection is
the arrival of the causal ``track`` optimum (feasible); the first probe is at 80 % of it; the
bisection stops at a resolution of 1 % of that arrival time (at least one sample).

A min-time design carries the sample certificate of its storage only: V4's conditions of the
held V3 storage (:func:`.storages.v4`, docs/sampled.md) are left out. With them, the IPOPT
probes of a 1,000-sample window took 20 s to minutes each (they are infeasible by design, and
IPOPT's restoration phase on (30) together with the held (27), two conditions of nearly the
same row, filled MUMPS's factorisation in), against about 1.5 s without.
"""

from __future__ import annotations

import time
from typing import Callable, Dict, Optional

import numpy as np

from ..conditions import check
from ..filters import filter_problem
from ..errors import InputError, SolveError
from ..metrics import ise
from ..problem import DesignOptions, Problem
from ..profile import AxisProfile, Profile
from .options import MIN_TIME_TOL
from .axis import design_axis
from .result import DesignResult, SolveStatus
from .windows import switch_samples


def _arrival(k: np.ndarray, k1: float, step: float, s: int) -> int:
    # (1 + 1e-6): the solvers may sit on the band's bound up to their bound tolerance
    off = np.flatnonzero(np.abs(k[s:] - k1) > MIN_TIME_TOL * (1 + 1e-6) * step)
    return s + (int(off[-1]) + 1 if off.size else 0)


def _probe(problem: Problem, name: str, storage: str, probe_opts: DesignOptions, alpha: float, best,
           k1: float, step: float, s: int, n_t: int, progress: Optional[Callable]):
    """Is an arrival at sample n_t feasible? The track problem with k in the band from n_t on,
    solved with IPOPT (it detects infeasibility, which the interior point of ipm.py does not),
    from the best profile so far time-compressed to arrive at n_t."""
    t = problem.times()
    arr = _arrival(best.k, k1, step, s)
    n_idx = np.arange(len(best.k), dtype=float)
    src = np.where(n_idx >= s, s + (n_idx - s) * (arr - s) / max(n_t - s, 1), n_idx)
    src = np.minimum(src, len(best.k) - 1)
    init = (np.interp(src, n_idx, best.k), np.interp(src, n_idx, best.d), None)
    pr = design_axis(problem, name, storage, probe_opts, alpha, init, progress, arrive=n_t, held=False)
    mass = problem.axes[name].mass
    ok = not pr.failures and check(Profile(t=t, axes={name: AxisProfile(k=pr.k, d=pr.d, mass=mass)}), storage,
                                   alpha=alpha if storage == "v2" else None).holds
    return (ok and _arrival(pr.k, k1, step, s) <= n_t), pr


def design_min_time(problem: Problem, opts: DesignOptions, progress: Optional[Callable] = None) -> DesignResult:
    """Min-time design (see module docstring).

    Parameters
    ----------
    problem : Problem
        The problem designed.
    opts : DesignOptions
        Options; ``storage`` v4 or v2.
    progress : callable, optional
        Called with progress updates of the solves.

    Returns
    -------
    DesignResult
        ``objective_value`` is the largest arrival time after the switch over the axes [s].

    Raises
    ------
    InputError
        ``storage`` v3 (min-time is available for v4 and v2).
    """

    t_start = time.perf_counter()
    storage = opts.storage
    if storage == "v3":
        raise InputError("objective", "min-time", "is available for storage v4 and v2")
    track = opts.model_copy(update={"causal": True, "objective": "track"})
    probe_opts = track.model_copy(update={"solver": "ipopt"})
    alpha = problem.alpha()
    filt = filter_problem(problem, "v2" if storage == "v2" else "v4-smooth", native=True)
    inits = {n: (a.k, a.d, None) for n, a in filt.axes.items()}
    axes: Dict[str, AxisProfile] = {}
    reports = {}
    iters = 0
    arrivals = []
    t = problem.times()
    for name in problem.axis_names:
        des = problem.desired_axis(name)
        sw = switch_samples(des.k, des.d)
        if len(sw) != 1:
            raise InputError("objective", "min-time", f"needs exactly one desired switch per axis "
                             f"(axis {name} has {len(sw)})")
        s = int(sw[0])
        k1, step = float(des.k[s]), abs(float(des.k[s] - des.k[s - 1]))
        if step == 0:
            raise InputError("objective", "min-time", f"axis {name}: the stiffness does not change")
        best = design_axis(problem, name, storage, track, alpha, inits[name], progress, held=False)
        iters += best.iterations
        if best.failures:
            raise SolveError("; ".join(best.failures))
        hi = _arrival(best.k, k1, step, s)
        resolution = max(1, (hi - s) // 100)  # bisection stops at 1 % of the track arrival time

        lo = s + int(0.8 * (hi - s))  # first guess of an infeasible arrival
        ok, pr = _probe(problem, name, storage, probe_opts, alpha, best, k1, step, s, lo, progress)
        iters += pr.iterations
        if ok:
            hi, best, lo = lo, pr, s
        while hi - lo > resolution:
            mid = (lo + hi) // 2
            ok, pr = _probe(problem, name, storage, probe_opts, alpha, best, k1, step, s, mid, progress)
            iters += pr.iterations
            if ok:
                hi, best = mid, pr
            else:
                lo = mid
        arrivals.append(float(t[hi] - t[s]))
        axes[name] = AxisProfile(k=best.k, d=best.d, mass=des.mass)
        reports[name] = best.report
    prof = Profile(t=t, axes=axes, meta={"method": f"offline-{storage}-min-time", "problem": problem.name,
                                         "storage": storage, "objective": "min-time"})
    cert = check(prof, storage)
    total = time.perf_counter() - t_start
    return DesignResult(profile=prof, storage=storage, objective="min-time", solver=opts.solver,
                        objective_value=max(arrivals), ise=ise(prof, problem.desired_profile()), certificate=cert,
                        success=cert.holds, status=SolveStatus.CONVERGED if cert.holds else SolveStatus.FAILED,
                        iterations=iters, build_s=0.0, solve_s=total, axes=reports,
                        alpha=alpha if storage == "v2" else None, options=opts.model_dump(),
                        detail="" if cert.holds else "certificate fails")
