"""One window of an axis through transcription and solver: the window's stage NLP
(:mod:`.transcription`), its start (the initial profile, warm from an earlier solution where
there is one), the solver (banded interior point :mod:`.ipm`, IPOPT as fallback, or the
reference solvers), second attempts, and the window's physical samples and status
(:class:`WindowSolution`). :mod:`.axis` places, grows and merges the windows.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, replace
from typing import Callable, Optional, Tuple

import numpy as np

from ..problem import DesignOptions, Problem
from ..sampled import held_bounds
from . import fatrop, ipm, ipopt
from .coupling import coupled_rule
from .nlp import SolverResult, Termination
from .options import MIN_TIME_TOL
from .result import SolveStatus
from .transcription import DampingRule, WindowModel, stage_nlp
from .v3_plan import v3_b_start, v3_held_plan
from .windows import Window, samples_at

SOLVERS = {"ipm": "banded primal-dual interior point (O(N) per iteration)",
           "ipopt": "IPOPT with MUMPS (CasADi nlpsol), reference",
           "fatrop": "fatrop (CasADi nlpsol, OCP structure), reference"}

#: Convergence tolerance of the solvers (scaled KKT error, normalised constraint violation).
SOLVER_TOL = 1e-8

#: Final barrier parameter of the banded interior point. V4 and V2 with coupled damping: 1e-9.
#: V3 and free damping: 1e-8. With 1e-9 their KKT error, 1e-6 at the first iterate at
#: mu ~ 2.5e-9, then wandered at 1e-2..1 until the iteration limit on long windows: at that mu
#: the condensed Newton matrix has diagonal entries from 1e5 to 1e20 (sigma = z/s of constraints
#: active with slacks ~1e-9 over thousands of samples), its Cholesky factorisation fails for
#: rounding reasons, and the inertia correction (delta ~1e6..1e9) turns the steps into short
#: gradient steps (docs/designer.md, "Why V3 and free damping stalled"). At 1e-8 they end
#: "converged (acceptable)": feasible, KKT error <= ipm.ACCEPTABLE_KKT and no longer decreasing.
IPM_MU_MIN_COUPLED = 1e-9
IPM_MU_MIN_V3_FREE = 1e-8

#: Largest window (variables) handed to IPOPT when the banded interior point fails on it
#: (IPOPT took 90-150 s on 48,000-sample windows; beyond this the axis falls back to the filter).
IPOPT_FALLBACK_MAX_VARS = 12000
IPOPT_FALLBACK_MAX_ITER = 200

#: Iteration limit of the interior point on a wide window (transcription.WIDE_RANGE).
WIDE_MAX_ITER = 1000

#: The same on V4's wide windows with coupled damping (storage "v4", not free). There the interior
#: point crawls: the full step leaves c > 0 (826 of r31-033's last 900 iterations; one second-order
#: correction restores it in 20), the fraction to the boundary on the slacks' linearisation is
#: 0.09 (median) and the feasible step 0.033, and the first violated stage moves by 0.5-1 sample an
#: iteration (1154 -> 787 over iterations 50-600): a front travelling through the rise of k, the
#: objective falling at every iteration. No feasible trial is rejected by the merit (watchdog and
#: nonmonotone acceptance change nothing). Random suite, from their limit of 1,000 (`feasible`):
#: r9-158 and r137-158 converge after 1,085 and 1,083 iterations, r31-033 after 1,556 (ISE
#: 1.1024 -> 0.9625 s); r73-108 needs 5,838 (ISE 1.287 -> 0.716 s at 17 s CPU), is cut here
#: (docs/designer.md, "The inertia correction's floor"). These windows now start from a coarse
#: grid's solution (COARSE_STEP), the filter's output where that solve does not succeed.
WIDE_V4_MAX_ITER = 2000

#: The interior point's bound push on a wide window with coupled damping: the default 1e-2 of the
#: log-stiffness range moves the start's samples at k_lo by 15 % of k_lo (a step at the window's
#: edge that (30) forbids); 1e-4 moves them by 0.14 %. r9-033 of the random suite (edge-huge):
#: iteration limit (1000, feasible) with 1e-2, acceptable after 382 iterations with 1e-4. With
#: free damping it did not help (the damping variable's push dominates).
WIDE_BOUND_PUSH = 1e-4

#: Initial barrier parameter of V3's b-free solve on the windows that are not wide. The solve
#: starts from the V4 design (b = (1 - eps_max) d with a held plan, (1 - 1e-7) d without),
#: feasible for V3; from ipm.solve's default mu0 = 0.1 the first iterations move it to the centre
#: of the feasible set and back (r9-087 of the random suite: 237 iterations, 119 from this mu0;
#: r9-172 259 and 129; same objective to 1e-6). It is a value of the default's barrier sequence
#: (0.1, 0.02, 2.8e-3, 1.5e-4, 1.8e-6, mu_min): from 1e-3 the sequence stopped at 1.8e-7, above
#: ipm.ACCEPTABLE_MU, where the KKT error's rounding floor at 4 kHz (4e-6) keeps it (r9-184:
#: iteration limit). Continuous profiles too since the start is the V4 design with its held
#: conditions: from the V4 design without them a warm start on r9-024 (4 kHz) stayed at the V4
#: optimum, a local optimum of V3, where the default start found an objective 10 x lower (0.45 %
#: lower on r9-104); from the held V4 design both starts reach the same ISE there (r9-024
#: 0.0160417 s, 324 -> 220 iterations; r9-104 1.08037e-6 s). Not on wide windows (1 -> 1e6 -> 1
#: N/m), where V4 cannot follow the step and V3 can: the V3 optimum is far from the start
#: (r9-108: iteration limit, ISE 0.31 against 0.017). A warm solve that does not succeed is
#: solved again from the default.
V3_WARM_MU0 = 2.8284e-3

#: Iteration limit of that warm solve: successful ones took 20-62 iterations on 40 suite
#: problems, one on r9-046 more than 100; one that has not succeeded by then is solved again
#: from the default (r9-067: a 62-sample window took 300 warm iterations without success, then
#: 265 from the default), and where neither succeeds the better feasible iterate is kept.
V3_WARM_MAX_ITER = 150

#: V3 on a wide window: b's variable is normalised by this fraction of the window's largest
#: damping, c = b / (WIDE_V3_B_REF d_max) (elsewhere c = b / d_max). From the V4 optimum on a
#: 1 -> 1e6 -> 1 N/m step, with c = b / d_max, the b-free solve sat at mu = 0.1 for 280-650
#: iterations: V4's active (30) makes (27) active, the barrier's multipliers there grow to mu / s
#: ~ 1e5, and the bilinear b k terms of (27) (log-stiffness variable: k L, L = ln(k_hi / k_lo))
#: times those multipliers made the Newton matrix indefinite; its inertia correction (delta ~
#: 1e13 I) turned the steps into tiny gradient steps. The correction acts on the normalised
#: variables, and b's cross terms with k scale with its normaliser. Random suite, the 8
#: `edge-huge` problems of seed 9 (b-free iterations, then ISE): 594-1000 (r9-008 at the limit,
#: the axis IPOPT's V4 candidate, ISE 1.4997 s) -> 282-888, every one acceptable at ISE 0.01709
#: - 0.01710 s (+0.01-0.06 %); 0.1: one failed from its infeasible start (r9-033; then 190-380),
#: 0.03: ISE +0.2-0.5 %. Where the solve with it does not succeed, the window is solved again
#: with c = b / d_max (``solve_window``).
WIDE_V3_B_REF = 0.3

#: Bound push of the second warm attempt of V3's b-free solve, where the first (ipm's bound push
#: 1e-2) does not succeed. On a free-damping window the V4 optimum's damping sits at its bound
#: d_min up to the window's edge; pushed 1e-2 of its range inside, the free samples' damping
#: steps away from the fixed neighbours' and V3's (27) fails there by a relative -1 (r9-096 of
#: the random suite, explicit damping: the warm solve 150 and the default one 300 iterations
#: without success, then IPOPT; status fallback, 8.6 s CPU). With 1e-4: 31 iterations, acceptable,
#: 1.7 s, ISE +5e-7 relative. Not the first attempt's push: on coupled windows the stiffness's
#: plateaus on its bounds, pushed 1e-4 inside, took longer (r9-057: 40 -> 133 iterations), and on
#: free-damping windows of 15 explicit-damping suite problems 1-4 % more iterations. This retry
#: is watched as the first attempt is (``_WarmWatch``: still infeasible after
#: V3_WARM_INFEASIBLE_ITER iterations, or stalled under inertia corrections), then ipm's default
#: start follows: r257-000-steps' 7,601-sample window (axis z) ran it 150 iterations at mu0 with a
#: KKT error of 1e2 (corrections in 52) before the default start's 135 (objective 0.78 against the
#: retry's 5.2: V3's optimum is far from V4's there); now stopped after 27, V3 CPU 5.4 -> 3.9 s.
V3_WARM_RETRY_PUSH = 1e-4

#: Iterations of the continuation of V3's warm attempt where it ends at its iteration limit
#: (V3_WARM_MAX_ITER) on a feasible iterate: ipm.solve again from that iterate (its multipliers
#: re-centred, z = mu / s) at that iterate's barrier parameter, with the bound push
#: V3_WARM_CONTINUE_PUSH (the iterate is inside its bounds already), before any new start. The
#: warm attempts that end so crawl at mu 1.5e-4 (steps of 1/128-1/256: the full step makes the
#: curved (27) and "(27) held b" negative on ~100 stages, and ipm's feasible mode backtracks
#: until c(x) > 0) and are past the crawl at the limit: r9-067 of the random suite, a 62-sample window at the end of the horizon, both
#: warm attempts 150 iterations each, then 156 from ipm's default start to the same objective (to
#: 1e-8, the default one's crawl the same); continued, 27 (V3 CPU 1.97 -> 1.03 s); r31-067,
#: r67-122 alike (V3 CPU 2.20 -> 0.84 s, 1.74 -> 0.67 s). Where the continuation does not
#: succeed either, the warm attempt with the smaller bound push and ipm's default start follow
#: as before (the better feasible iterate of all stands). With V3_MAX_SOC those three end before
#: the limit (54, 36, 61 iterations); the continuation stays for crawls that do not.
V3_WARM_CONTINUE = 150
V3_WARM_CONTINUE_PUSH = 1e-8

#: Second-order corrections per iteration of the interior point on V3's windows (``ipm.solve``'s
#: ``max_soc``; IPOPT's default; elsewhere 1): each one while it reduces the trial's violation
#: (ipm.KAPPA_SOC). The warm attempts that crawled to their limit (V3_WARM_CONTINUE) had a full step
#: that met the linearised conditions (fraction to the boundary 1) and left the curved (27) and
#: "(27) held b" negative on ~100 stages by 1e-3, after one correction still: halved 6-10 times,
#: steps of 2^-6 .. 2^-10, the KKT error down ~1 % an iteration. With up to four: r31-067's
#: 62-sample window 150 + 64 -> 49 iterations (ACCEPTABLE, the same objective to 1e-8), r73-182's
#: 104-sample window 150 + 131 -> 36, r9-067's 62-sample window 150 + 27 -> 61 (with 6, 31 on
#: r31-067 and no other change; 4 follows IPOPT). Not on wide windows, which keep one: with the
#: inertia correction's floor 1e-20 (ipm.DELTA_MIN_FEASIBLE) r9-108's b-free window took 185
#: iterations and 619 trial points with four, 180 and 546 with one. Also ``ipm.solve``'s
#: ``feasible_trials`` there: while infeasible, a trial point that satisfies every condition is
#: judged by its merit on the slack reset s = c it gets once accepted, not on s + a ds with an l1
#: term (the linearisation's slacks above the curved (27) on ~200 stages): r101-082's 2191-sample
#: window rejected feasible full steps for 9 iterations and accepted shorter infeasible ones, the
#: warm attempt stopped infeasible after 31 iterations, the smaller push's ended infeasible after
#: 31, the default start took 99; now 48, warm, the same objective (to 1e-9); r9-162's 2356-sample
#: window 31 + 36 -> 37, r9-015's 1326-sample window 31 + 47 -> 29.
V3_MAX_SOC = 4

#: V3's first warm attempt (bound push 1e-2) that is still infeasible after this many iterations
#: is stopped (ipm.solve's ``stop``; termination STOPPED) and the window goes on to the attempt
#: with the smaller bound push (V3_WARM_RETRY_PUSH): the default push moved the V4 optimum's
#: samples on a bound to where V3's conditions fail, and the l1 phase from there ran 114 and 150
#: iterations (r9-162 axis y, window 1066-3421, then converged at 137; r9-096 axis x, to the
#: warm limit, then 28 with the smaller push). Now 31 + 36 and 31 + 28. On r9-000 .. r9-039 the
#: warm attempts were feasible after at most 8 iterations but one (r9-015 axis y, 40, converged at
#: 62; now 31 + 47). Not the smaller push from the start: where the pushed start is infeasible
#: only for a few iterations it converged sooner with 1e-2 (r9-057 axis x, window 4636-10849: 46
#: iterations with 1e-2 from an infeasible pushed start, 105 with 1e-4).
V3_WARM_INFEASIBLE_ITER = 30

#: V3's first warm attempt that stalls under inertia corrections is stopped (ipm.solve's
#: ``stop``; termination STOPPED) and the window goes on to ipm's default start (mu0 0.1) at once,
#: without the continuation or the attempt with the smaller bound push: at a feasible iterate, its
#: KKT error has not halved in V3_WARM_STALL_ITER iterations at one barrier parameter, and the
#: previous iteration's Newton matrix needed the inertia correction (delta I) in at least
#: V3_WARM_STALL_CORRECTED of them. That is negative curvature on the barrier path from the V4
#: optimum (a start far from V3's optimum), not a crawl. Random suite r73-055 (damping ratio
#: 0.069, axis x, a 582-sample window): the warm attempt sat at mu0 for its 150 iterations with
#: an inertia correction in 136 (KKT error 605 -> 159), its continuation took 49; ipm's default
#: start 44 (the same objective to 1e-9); now 13 + 44. Of the 1,018 warm first attempts of the
#: V3 designs of seeds 9, 31, 73 (200 problems each) the rule stops that one alone (with 8-20
#: iterations and a fraction 0.5 or 0.75 the same; in the attempts that converged, no stretch of
#: 12 such iterations had a correction, of 8 at most 1); without the corrections' condition (the
#: KKT error alone, 8-25 iterations) it stopped 9-165 warm attempts that converged. The other
#: warm attempts at their limit are crawls without corrections (V3_WARM_CONTINUE: r9-067,
#: r31-067, r73-172, r73-182, 62-122 samples), better continued late than stopped: stopped at
#: mu 1.5e-4 (iterations 21-39) and continued, 150 more to the limit; from ipm's default start
#: 295 and 300 (r31-067, r73-182: that start crawls too).
V3_WARM_STALL_ITER = 12
V3_WARM_STALL_CORRECTED = 0.5

#: Initial barrier parameter of the solve of a grown window with the monotone barrier update
#: (free damping, V2; not wide) where every window it grew from has a solution: it starts from
#: those solutions (the filter's output on the added samples), and from ipm's default mu0 = 0.1
#: the first iterations moved that start away and back. A value of ipm's default barrier
#: sequence (0.1, 0.02, 2.8e-3, 1.5e-4, ...). Random suite, r9-191 (explicit damping; its last
#: growth, 6,289 -> 6,396 samples): 107 iterations from 0.1, 49 from 0.02, 23 from 1.5e-4. Over
#: 11 slow suite problems with grown free windows the sum of (samples x iterations) of all their
#: solves fell by 3-33 % on 10 (0.02: 0-23 %), the ISE the same to 1e-6 except r31-166 (-1.2e-5
#: relative) and r9-036 (+0.22 %, cost +18 %: the first grown window's warm solve ends on another
#: local optimum, judged unsettled, grown once more; with 0.02 as before). Not with the adaptive
#: barrier (V4 coupled windows): r31-090's grown window took 150 warm iterations (acceptable)
#: where the default start converged in 32, and r9-040 cost +44 %. Not where a window it grew
#: from has no solution (the start is partly the filter's output there). A warm solve that does
#: not succeed within GROWN_WARM_MAX_ITER iterations is solved again from ipm's default start
#: (the better feasible iterate of the two stands).
GROWN_MU0 = 1.5e-4
GROWN_WARM_MAX_ITER = 150


#: A start whose constraint violation max(0, -min c) (normalised units) is at most this is "nearly
#: feasible": the online filter's output meets the checker but may miss the design's rows by their
#: margins (1e-6 of (30) and "(27) held", plus rounding). Where the interior point ends
#: ``infeasible`` from such a start, the window is solved once more from it with the bound push
#: NEAR_START_PUSH and the initial barrier parameter NEAR_START_MU0 (``_solve_nlp``). Random suite
#: seed 73, r73-099 (a 4 kHz continuous profile, axis x's one window of 12,000 samples, free
#: damping from its coupled attempt): the start misses (30) and "(27) held" by up to 6.1e-6 on 94
#: stages; from ipm's default (mu0 = 0.1, push 1e-2) the l1 phase diverges (the push moves the
#: first free sample off k_lo, next to fixed samples at k_lo: (30) fails by 383; the multipliers
#: mu / s on the many nearly active (30) rows make the Lagrangian's Hessian indefinite, the inertia
#: correction grows to delta ~ 1e34 and the penalty nu to 1e28, steps of 1e-9; the same with push
#: 1e-4 / 1e-6: stalled at a violation of 0.55 / 5.7e-3). Iterations of the retry (all acceptable,
#: ISE 0.013406 s against the filter's 0.97 s): mu0 0.1 with push 1e-9 254, 0.02 246, 2.8e-3 130
#: (1.5e-4: the coupled window's retry sat at the iteration limit); at mu0 2.8e-3 push 1e-2 / 1e-6
#: / 1e-7 / 1e-8 / 1e-9 / 1e-10 / 1e-12: 173 / 200 / 129 / 123 / 130 / 113 / 157. The coupled
#: start of that window (the filter's k with the rule's d) misses the rows by 0.5 and is not
#: retried: from it the retry stalled or ended at the iteration limit with an ISE of 0.93-0.94 s.
#: Not on wide windows (1 -> 1e6 N/m steps; on r9-033 and r9-058 with free damping the filter's
#: output satisfies every designed constraint, the feasible set has no interior at the window's
#: edge, and ``_solve_nlp`` keeps that start): there the retry ran to the iteration limit, ISE 1.49999 -> 1.4257 s but CPU 2.0 ->
#: 8.6 s and 1.6 -> 8.0 s (r9-033, r9-058). Nor where the start satisfies every row (violation
#: 0: kept below where the interior point finds no interior near it): r9-040's free-damping axis y,
#: a 6,310-sample window, ran the retry to its iteration limit (300, 3.4 s), and the axis's windows
#: then grew otherwise: ISE +4.4e-5 relative, CPU 2.4 -> 6.1 s.
NEAR_START_VIOLATION = 1e-4
NEAR_START_PUSH = 1e-9
NEAR_START_MU0 = V3_WARM_MU0

#: Width of the box 0 <= g <= K_FIXED_BOX that holds the normalised stiffness g = (k - k_lo) / dk,
#: dk = max(k, 1 N/m), at its level on a window where the desired stiffness is constant (a
#: damping-only window: explicit damping that changes at a constant stiffness, whose damping is
#: free). The box was 1e-12: the barrier's curvature of a variable in a box of width W is about
#: 8 mu / W^2, 1e21 at mu = 1.5e-4, and the Newton matrix with those entries (every stiffness
#: sample) did not factorise without the inertia correction's smallest shift, 1e-12 of the largest
#: diagonal entry (1.2e9), which turned the damping's steps into gradient steps of 1e-6: the KKT
#: error fell by 1 % per iteration (random suite r53-046, axis x: a 6,871-sample window 300
#: iterations to the iteration limit, 3.1 s). With 1e-6 (8 mu / W^2 = 1.2e9 at mu = 1.5e-4, below
#: the regularisation's rho / dt^4 terms at kHz rates) the same window converges in 41 iterations
#: (0.5 s). The stiffness then differs from its level by at most 1e-6 of dk (the tracking term
#: keeps it near g = 0; windows.EDGE_TOL is 1e-4).
K_FIXED_BOX = 1e-6


@dataclass(frozen=True)
class WindowSolution:
    """Physical samples of one solved window and its solver outcome."""

    k: np.ndarray
    d: np.ndarray
    b: Optional[np.ndarray]
    gamma: np.ndarray  # normalised stiffness of the free samples
    gamma_left: float  # normalised stiffness of the fixed neighbours
    gamma_right: float
    result: SolverResult
    rule: DampingRule
    build_s: float
    solve_s: float
    status: SolveStatus
    detail: str
    retry: Optional[Callable[[], "WindowSolution"]] = None  # the deferred IPOPT fallback
    bias: float = 0.0  # barrier offset of a plateau on a bound, normalised (windows.unsettled_edges)


#: V4's wide windows with coupled damping start from a coarse grid's solution: the window solved
#: first on every COARSE_STEP-th sample (period COARSE_STEP dt, the same conditions and objective;
#: ``_coarse_start``) for COARSE_ITER iterations, its stiffness variable (log k) interpolated
#: linearly onto every sample. From the filter's output the interior point crawls (a front of
#: active (29), (30) moving by 0.5-1 sample an iteration, WIDE_V4_MAX_ITER); the coarse iterate has
#: the optimum's early, slow rise of log k from the window's start (r73-108: k above 1 % of the
#: log range from sample 84 on, the optimum 55, the filter's output 541). The coarse solve does not
#: converge itself (it stalls at mu 1.8e-6 as the fine windows do, objective 749 -> 738 in 3,000
#: iterations on r73-108): its first iterations give the shape. The interpolated start violates
#: (30) by 1e2-3e2 (normalised) where the coarse samples meet the fixed levels; the interior
#: point's l1 phase repairs it. Random suite (V4, ``random_problems.run_one``, fine iterations):
#: r73-108 2,000 (`feasible`, ISE 1.153 s) -> 323 (acceptable, 0.7162 s: the optimum main reaches
#: after 5,838), r9-158 1,085 -> 249, r137-158 1,083 -> 195, r31-033 1,556 -> 1,544. Steps 3-20
#: and 25-400 coarse iterations tried (docs/designer.md, "Wide windows"): 4, 6, 10 and step 5
#: with 25 coarse iterations left r73-108 at the limit. Where the solve from the coarse start does
#: not succeed, the window is solved from the filter's output as before and the better stands.
COARSE_STEP = 5
COARSE_ITER = 80
#: Iterations of the fine solve from the coarse start before the window goes to the filter's
#: output (at most; the window's own limit where lower). Where the coarse start helps, the fine
#: solve succeeds in 195-323 iterations (r137-158, r9-158, huge_step.yaml, r73-108); where it
#: does not, it crawled to WIDE_V4_MAX_ITER before the filter's start ran its own 2,000:
#: r263-108-edge-edge-huge (1 -> 1e6 -> 1 N/m, 500 Hz) 7.7 s CPU against 3.3 s without the coarse
#: start, the same ISE (the filter's start stands). r31-033 also succeeds from the coarse start
#: (1,544 iterations, as from the filter's output: 1,556) and now takes the filter's.
COARSE_FINE_MAX_ITER = 500
#: Fewest free samples of a window that gets the coarse start (the coarse window has 1 / COARSE_STEP).
COARSE_MIN_SAMPLES = 200


def _coarse_start(model: WindowModel, left: np.ndarray, right: np.ndarray, P: np.ndarray, lb: np.ndarray,
                  ub: np.ndarray, x0: np.ndarray, lo: int, N: int) -> Optional[Tuple[np.ndarray, SolverResult]]:
    """A start for a wide V4 window: the window on every COARSE_STEP-th free sample (period
    COARSE_STEP dt; the same fixed neighbours, conditions and objective) solved from ``x0`` for
    COARSE_ITER iterations, its variables interpolated linearly onto the free samples (log k on a
    wide window; the fixed neighbours' levels one coarse period outside the first and last coarse
    samples).

    Parameters
    ----------
    model : WindowModel
        The window's model (period dt [s]).
    left, right : ndarray, shape (2 p,)
        The fixed neighbour samples (normalised).
    P : ndarray, shape (6, n + 2)
        The stage parameters of the free samples and their two neighbours.
    lb, ub : ndarray, shape (n, p)
        The variables' bounds.
    x0 : ndarray, shape (n, p)
        The start (normalised).
    lo : int
        The first free sample.
    N : int
        The grid's last sample.

    Returns
    -------
    (ndarray, SolverResult) or None
        The interpolated start (n p,) and the coarse solve's result; None where the coarse solve
        ends without a feasible iterate.
    """
    n, p = x0.shape
    step = COARSE_STEP
    rel = np.arange(-1, (n - 1) // step + 2) * step  # the coarse stages' centres, from the first free sample
    Pc = np.array(P[:, np.clip(rel + 1, 0, n + 1)], float)
    centre = lo + rel
    Pc[4] = ((centre >= 1) & (centre <= N - 1)).astype(float)
    Pc[5] = (centre == N).astype(float)
    free = rel[1:-1]
    nlp = stage_nlp(replace(model, dt=step * model.dt), left, right, Pc, lb[free].ravel(), ub[free].ravel())
    res = ipm.solve(nlp, x0[free].ravel(), tol=SOLVER_TOL, max_iter=COARSE_ITER, mu_min=IPM_MU_MIN_COUPLED,
                    bound_push=WIDE_BOUND_PUSH, barrier="monotone")
    if not _feasible(res):
        return None
    X = res.x.reshape(-1, p)
    at = np.concatenate([[-step], free, [free[-1] + step]])
    ends = left.reshape(2, p)[1], right.reshape(2, p)[0]
    xs = np.column_stack([np.interp(np.arange(n), at, np.concatenate([[ends[0][j]], X[:, j], [ends[1][j]]]))
                          for j in range(p)])
    return np.clip(xs, lb, ub).ravel(), res


def _barrier_rule(storage: str, free: bool, wide: bool) -> str:
    """The interior point's barrier update (``ipm.solve``'s ``barrier``): adaptive on V4 windows
    with coupled damping that are not wide, monotone elsewhere (docs/designer.md, "Solvers")."""
    return "adaptive" if (storage == "v4" and not free and not wide) else "monotone"


def _second_try(first: SolverResult, second: SolverResult) -> SolverResult:
    """The outcome of a window solved twice (``first`` failed): ``second``, or ``first`` where
    neither succeeded and ``first`` is the better certified-feasible iterate. Its iteration count
    is both runs' where ``second`` stands, ``first``'s alone where ``first`` stands (as the two
    call sites counted them)."""
    res = second
    if not second.success and _feasible(first) and (not _feasible(second) or first.f <= second.f):
        res = first
    return replace(res, iterations=first.iterations + (second.iterations if res is not first else 0))


def _solve_nlp(nlp, x0: np.ndarray, storage: str, free: bool, opts: DesignOptions, arrive: Optional[int],
               max_iter: int, progress: Optional[Callable], fallback: bool = True, bound_push: float = 1e-2,
               mu0: Optional[float] = None, barrier: str = "monotone", warm_max_iter: int = V3_WARM_MAX_ITER,
               wide: bool = False):
    """Run the chosen solver; the banded interior point falls back to IPOPT on small windows
    (``fallback``; the designer defers it to the windows that are not grown again).

    Returns (result, status, detail, deferred): ``deferred`` when the fallback applied but was
    not run. A solve from ``mu0`` (a warm start) that does not succeed within ``warm_max_iter``
    iterations is solved again from ipm's default (V3: first continued from its last iterate
    where that is feasible, V3_WARM_CONTINUE, then with a smaller bound push; its first attempt
    stopped where it is still infeasible after V3_WARM_INFEASIBLE_ITER iterations). A solve that
    finds no feasible point from a nearly feasible start is solved once more from it with a
    smaller bound push and barrier parameter, except on ``wide`` windows (NEAR_START_VIOLATION).
    V3's windows get V3_MAX_SOC corrections where not ``wide``, and ``feasible_trials``; their warm
    attempts (from V3_WARM_MU0) ``relax_crawl``: the barrier parameter raised back where the steps
    after a large decrease crawl."""
    if opts.solver == "ipopt":
        res = ipopt.solve(nlp, x0, tol=SOLVER_TOL)
    elif opts.solver == "fatrop":
        res = fatrop.solve(nlp, x0, tol=SOLVER_TOL)
    else:
        mu_min = IPM_MU_MIN_COUPLED if (storage != "v3" and not free) else IPM_MU_MIN_V3_FREE
        warm_iter = max_iter if mu0 is None else min(max_iter, warm_max_iter)
        v3_warm = mu0 is not None and storage == "v3"
        watch = _WarmWatch() if v3_warm and bound_push > V3_WARM_RETRY_PUSH else None
        if storage == "v3":  # every ipm.solve below (V3_MAX_SOC)
            solve = functools.partial(ipm.solve, max_soc=1 if wide else V3_MAX_SOC, feasible_trials=True)
        else:
            solve = ipm.solve
        res = solve(nlp, x0, tol=SOLVER_TOL, max_iter=warm_iter, progress=progress, mu_min=mu_min,
                    bound_push=bound_push, barrier=barrier, **({} if mu0 is None else {"mu0": mu0}),
                    stop=watch, relax_crawl=v3_warm)
        stalled = watch is not None and watch.reason == "stalled"
        if v3_warm and res.termination is Termination.MAX_ITER and _feasible(res) and V3_WARM_CONTINUE > 0:
            # the warm start ran out of iterations at a feasible iterate: continued from there
            # at its barrier parameter (V3_WARM_CONTINUE) before any new start
            warm = res
            res = solve(nlp, res.x, tol=SOLVER_TOL, max_iter=V3_WARM_CONTINUE, progress=progress, mu_min=mu_min,
                        bound_push=V3_WARM_CONTINUE_PUSH, barrier=barrier, mu0=max(res.mu, mu_min))
            res = _second_try(warm, res)
        if v3_warm and not res.success and bound_push > V3_WARM_RETRY_PUSH and not stalled:
            # the warm start failed: again with a smaller bound push (the V4 optimum's samples on
            # a bound, pushed inside, can violate V3's conditions), then from ipm's default
            warm = res
            res = solve(nlp, x0, tol=SOLVER_TOL, max_iter=warm_iter, progress=progress, mu_min=mu_min,
                        bound_push=V3_WARM_RETRY_PUSH, barrier=barrier, mu0=mu0, relax_crawl=True,
                        stop=_WarmWatch())
            res = _second_try(warm, res)
        if mu0 is not None and not res.success:  # the warm start failed: the solve from ipm's default
            warm = res
            res = solve(nlp, x0, tol=SOLVER_TOL, max_iter=max_iter, progress=progress, mu_min=mu_min,
                        bound_push=bound_push, barrier=barrier)
            res = _second_try(warm, res)
        if barrier != "monotone" and not res.success and res.termination is not Termination.INFEASIBLE:
            # the adaptive barrier update failed where the monotone one succeeds (random suite
            # r9-162-end, axis x: "no further decrease at KKT error 0.017", then 10 s of IPOPT;
            # monotone: acceptable in 0.4 s). Both are the same until the first feasible iterate,
            # so an infeasible run is not repeated.
            first = res
            res = solve(nlp, x0, tol=SOLVER_TOL, max_iter=max_iter, progress=progress, mu_min=mu_min,
                        bound_push=bound_push, barrier="monotone", **({} if mu0 is None else {"mu0": mu0}))
            res = _second_try(first, res)
        if (not wide and res.termination is Termination.INFEASIBLE and arrive is None
                and 0.0 < _violation(nlp, x0) <= NEAR_START_VIOLATION):
            # no feasible point found from a nearly feasible start: once more from it, nearly
            # unpushed and at a smaller barrier parameter (NEAR_START_VIOLATION; a start that
            # satisfies every row is kept below instead)
            first = res
            res = solve(nlp, x0, tol=SOLVER_TOL, max_iter=max_iter, progress=progress, mu_min=mu_min,
                        bound_push=NEAR_START_PUSH, barrier=barrier, mu0=NEAR_START_MU0)
            res = _second_try(first, res)
            res = replace(res, status=f"{res.status} (solved again from the nearly feasible start with bound push "
                                      f"{NEAR_START_PUSH:g} and mu0 {NEAR_START_MU0:.2g}; first: {first.status})")
        kkt = None
        if not res.success and arrive is None and _satisfies(nlp, x0):
            kkt = _start_kkt(nlp, x0)
        infeasible = res.termination is Termination.INFEASIBLE
        if kkt is not None and (infeasible or kkt <= SOLVER_TOL):
            # the start satisfies every designed constraint but the interior point finds no
            # strictly feasible point near it: the feasible set has no interior there (k = 0 and
            # d = 0 at a window's edge: (29) k - ddot >= 0 then forbids any rise of d, hence of k
            # with coupled damping, docs/designer.md). IPOPT has no interior to work in either
            # (it ran for minutes on such a window); the start stands. The same when the
            # interior point fails otherwise (V4 with the held conditions: "line search failed"
            # on that window) and the start is a KKT point with zero constraint multipliers.
            start = replace(res, x=np.asarray(x0, float).copy(), primal_infeasibility=0.0, f=_objective(nlp, x0),
                            kkt_error=kkt,
                            termination=Termination.CONVERGED if kkt <= SOLVER_TOL else res.termination,
                            status=f"the start (online filter's output) satisfies every designed constraint, "
                                   f"KKT error {kkt:.2g} with zero constraint multipliers, and is kept; the "
                                   + ("interior point found no strictly feasible point" if infeasible
                                      else "interior point failed") + f" ({res.status})")
            ok = kkt <= SOLVER_TOL
            return start, SolveStatus.CONVERGED if ok else SolveStatus.FEASIBLE, start.status, False
        if not res.success and arrive is None and res.termination is Termination.MAX_ITER and _feasible(res):
            # at its iteration limit on a feasible iterate, the interior point's last iterate
            # stands: IPOPT, from the same start with fewer iterations, converged after none of
            # these (random suite, all four modes: the 1 -> 1e6 N/m steps r9-133, r9-158, r9-183,
            # 200 IPOPT iterations and 3-4 s each, then this same iterate); it converged only
            # where the interior point found no feasible point (r9-008, below)
            return res, SolveStatus.FEASIBLE, f"ipm: {res.status} (feasible; IPOPT not tried)", False
        if not res.success and arrive is None and nlp.n * nlp.p <= IPOPT_FALLBACK_MAX_VARS:
            if not fallback:
                status = SolveStatus.FEASIBLE if _feasible(res) else SolveStatus.FAILED
                return res, status, f"ipm: {res.status}", True
            return _fallback(nlp, x0, res) + (False,)
    if not res.success:
        if _feasible(res) and arrive is None:
            return res, SolveStatus.FEASIBLE, f"{res.solver}: {res.status}", False
        return res, SolveStatus.FAILED, f"{res.solver}: {res.status}", False
    if res.acceptable:
        return res, SolveStatus.ACCEPTABLE, f"{res.solver}: {res.status}", False
    return res, SolveStatus.CONVERGED, "", False


def _fallback(nlp, x0: np.ndarray, res: SolverResult):
    """IPOPT on a window where the interior point ended with ``res`` (not a success)."""
    fb = ipopt.solve(nlp, x0, tol=SOLVER_TOL, max_iter=IPOPT_FALLBACK_MAX_ITER)
    detail = f"ipm: {res.status}; ipopt: {fb.status}"
    if fb.success:
        return fb, SolveStatus.FALLBACK, detail
    if _feasible(res):
        return res, SolveStatus.FEASIBLE, detail
    return fb, SolveStatus.FAILED, detail


def _stencils(nlp, x: np.ndarray) -> np.ndarray:
    """Stage stencils Z (3p, n + 2) of the free samples x and the window's fixed neighbours."""
    X = np.concatenate([nlp.left, np.asarray(x, float), nlp.right]).reshape(-1, nlp.p)
    return np.concatenate([X[:-2].T, X[1:-1].T, X[2:].T], axis=0)


class _WarmWatch:
    """``ipm.solve``'s ``stop`` for V3's first warm attempt: its iterate is still infeasible after
    V3_WARM_INFEASIBLE_ITER iterations (``reason`` "infeasible"), or it stalls under inertia
    corrections (V3_WARM_STALL_ITER; ``reason`` "stalled")."""

    def __init__(self):
        self.reason: Optional[str] = None
        self._mu: Optional[float] = None  # the barrier parameter of the stretch counted
        self._best = np.inf  # the stretch's KKT error it has not halved since
        self._since, self._corrected = 0, 0

    def __call__(self, iteration: int, kkt: float, f: Optional[float], mu: float, delta: float) -> bool:
        if f is None:
            if iteration > V3_WARM_INFEASIBLE_ITER:
                self.reason = "infeasible"
            return self.reason is not None
        if mu != self._mu:
            self._mu, self._best, self._since, self._corrected = mu, np.inf, 0, 0
        if kkt < 0.5 * self._best:
            self._best, self._since, self._corrected = kkt, 0, 0
        else:
            self._since += 1
            self._corrected += delta > 0.0
        if self._since >= V3_WARM_STALL_ITER and self._corrected >= V3_WARM_STALL_CORRECTED * self._since:
            self.reason = "stalled"
        return self.reason is not None


def _violation(nlp, x: np.ndarray) -> float:
    """The constraint violation max(0, -min c(x)) of x (normalised units; inf where a value is
    not finite or x is outside its bounds)."""
    if np.any(x < nlp.lb) or np.any(x > nlp.ub):
        return float("inf")
    with np.errstate(all="ignore"):
        _, c = nlp.evaluate(_stencils(nlp, x), nlp.params)
    c = np.asarray(c)
    return float(max(0.0, -np.min(c, initial=0.0))) if np.all(np.isfinite(c)) else float("inf")


def _satisfies(nlp, x: np.ndarray) -> bool:
    """x is within the bounds and every designed constraint c(x) >= 0 holds (finite values)."""
    return _violation(nlp, x) == 0.0


def _start_kkt(nlp, x: np.ndarray) -> float:
    """KKT error of a feasible x with zero constraint multipliers: the largest objective gradient
    component that no bound multiplier can take (at a lower bound a positive component is taken,
    at an upper bound a negative one). 0 means x is a first-order (KKT) point."""
    n, p = nlp.n, nlp.p
    with np.errstate(all="ignore"):
        g3, _, _ = nlp.derivatives(_stencils(nlp, x), nlp.params, np.zeros(nlp.ms * (n + 2)))
    i = np.arange(n + 2)
    gidx = (i[None, :] - 2) * p + np.arange(3 * p)[:, None]  # stage i is centred on free sample i - 1
    valid = (gidx >= 0) & (gidx < n * p)
    grad = np.bincount(gidx[valid], weights=np.asarray(g3)[valid], minlength=n * p)
    grad = np.where((x <= nlp.lb) & (grad > 0), 0.0, grad)
    grad = np.where((x >= nlp.ub) & (grad < 0), 0.0, grad)
    return float(np.max(np.abs(grad), initial=0.0)) if np.all(np.isfinite(grad)) else float("inf")


def _objective(nlp, x: np.ndarray) -> float:
    with np.errstate(all="ignore"):
        f, _ = nlp.evaluate(_stencils(nlp, x), nlp.params)
    return float(np.sum(f))


def _barrier_bias(res: SolverResult, w: float) -> float:
    """How far inside a bound that is also its target the interior point leaves a plateau, in
    the linearly normalised stiffness g = (k - k_lo) / dk that :func:`windows.unsettled_edges`
    judges (``w`` the weight of the tracking term w (gbar - g)^2 of each stage).

    The barrier sees the variable s of :class:`WindowModel` (s = g, or the normalised sqrt(k)
    with the damping-ratio rule), bounded by 0 <= s <= 1. Near the bound, with h = |g - g_b| the
    offset from the bound's level and delta = |s - s_b|, the barrier's stationarity
    2 w h (dh/ddelta) = mu / delta reads 2 w h (delta dh/ddelta) = mu. For s = g, delta dh/ddelta
    = h and h = sqrt(mu / 2w). For s = normalised sqrt(k) (r = r_lo + dr s, g = (r^2 - k_lo)/dk),
    h = A delta + B delta^2 at the lower bound (A = 2 r_lo dr / dk, B = dr^2 / dk), so
    delta dh/ddelta lies in [h, 2h] and h in [sqrt(mu / 4w), sqrt(mu / 2w)] (the lower end at
    k_lo = 0); at the upper bound h = A delta - B delta^2 (A = 2 r_hi dr / dk >= 2B),
    delta dh/ddelta = h - B delta^2 >= h (1 - delta / 2), h = sqrt(mu / 2w) (1 + O(delta)).
    For the log-stiffness variable of a wide window (k = k_lo (k_hi / k_lo)^s, L = ln(k_hi / k_lo))
    h = (k_lo / dk)(e^(L delta) - 1) at the lower bound, delta dh/ddelta = h L delta e^(L delta)
    / (e^(L delta) - 1) >= h, so h <= sqrt(mu / 2w); at the upper bound h = (k_hi / dk)(1 - e^(-L
    delta)), delta dh/ddelta = h (1 - L delta / 2 + ...), with L delta ~ h there.
    The offset in g is sqrt(mu / 2w) in every variable to first order. An iterate that is not
    centred on mu has, at a plateau held at its bound, stationarity 2 w h - z_b = r (r the dual
    residual) and complementarity z_b h <= c (c the largest complementarity product), so
    2 w h^2 <= c + r h and h <= sqrt(c / 2w) + r / 2w.

    Returns sqrt(max(mu, c) / 2w) + r / 2w for a solution the interior point accepted, with c
    and r those of the returned iterate (``res.complementarity``, ``res.dual_residual``,
    unscaled); where those are not reported (NaN), sqrt(max(mu, e) / 2w) with e its KKT error;
    0 for a failed window (grown as before) and for the other solvers. The allowance does not
    hang on whether the run stopped converged or acceptable: r31-055-steps' window (axis z,
    2,894 samples) stopped acceptable at KKT error 3.3e-6, all of it dual residual (c = mu =
    1e-9), and sqrt(e / 2w) = 2.2e-3 counted its left edge, 2.5e-3 off (67 x sqrt(mu / 2w)), as
    settled; sqrt(max(mu, c) / 2w) + r / 2w = 4.3e-5 grows it, as a converged run one
    iteration later does (docs/designer.md, "the inertia correction's floor").
    """
    if not (res.solver == "ipm" and res.success and np.isfinite(res.kkt_error)):
        return 0.0
    c, r = res.complementarity, res.dual_residual
    if np.isfinite(c) and np.isfinite(r):
        return float(np.sqrt(max(res.mu, c) / (2.0 * w)) + r / (2.0 * w))
    return float(np.sqrt(max(res.mu, res.kkt_error) / (2.0 * w)))


def _feasible(res: SolverResult) -> bool:
    """The last iterate satisfies every designed constraint (the interior point keeps its
    iterates feasible once they are); the certificate step checks it independently."""
    return res.solver == "ipm" and np.isfinite(res.f) and res.primal_infeasibility == 0.0


def solve_window(problem: Problem, axis: str, w: Window, storage: str, opts: DesignOptions, alpha: float,
                 kbar: np.ndarray, dbar: np.ndarray, init: Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]],
                 spans: Tuple[float, float], progress: Optional[Callable], arrive: Optional[int] = None,
                 max_iter: int = 300, fallback: bool = True, held: bool = True,
                 free_why: Optional[str] = None, b_scale: Optional[float] = None,
                 grown: bool = False) -> "WindowSolution":
    """Build and solve one window (see :mod:`vicopt.designer.transcription`); ``arrive`` adds the
    min-time band from that sample on; ``fallback=False`` defers the IPOPT fallback to the
    solution's ``retry``; ``held=False`` leaves out V4's held-storage conditions; ``free_why``
    makes the window's damping free, for that reason; ``b_scale`` the fraction of the window's
    largest damping that normalises V3's b (default :data:`WIDE_V3_B_REF` on wide windows, else 1).

    Coupled damping starts from the initial stiffness with the rule's damping, which is not the
    initial profile (the online filter's output keeps its own d) and need not satisfy the
    conditions: where the interior point finds no feasible point from there, the window is
    solved with free damping from the initial (k, d), a feasible point of that problem, instead
    of by the IPOPT fallback (r31-159 of the random suite: a 2 kHz continuous profile with a
    damping ratio, (30) failing on 118 samples of the coupled start; 16 s of IPOPT). Not on wide
    windows: on the 1 -> 1e6 N/m step r9-008 IPOPT converges in 2 s, the free V3 solve took 18 s.
    V4's wide windows with coupled damping start from a coarse grid's solution (COARSE_STEP; from
    the filter's output where that solve does not succeed).

    Parameters
    ----------
    problem : Problem
        The problem (grid, rate [Hz], axis mass [kg]).
    axis : str
        Axis name.
    w : Window
        The window's free samples lo .. hi.
    storage : {"v4", "v2", "v3"}
        Storage whose conditions are imposed on the samples.
    opts : DesignOptions
        Design options (objective weights, damping mode, causal, solver, ...).
    alpha : float
        alpha of V2/V3 [1/s].
    kbar, dbar : ndarray, shape (N + 1,)
        Desired stiffness [N/m] and damping [N s/m] of the axis.
    init : tuple of (ndarray, ndarray, ndarray or None), each shape (N + 1,)
        The start: stiffness [N/m], damping [N s/m] and V3's b [N s/m] (None except for V3), the
        fixed samples outside the window included.
    spans : tuple of float
        The objective's normalisers of k [N/m] and d [N s/m] (:func:`.axis.objective_span`).
    progress : callable or None
        Called with progress updates of the solve.
    arrive : int, optional
        First sample of the min-time band, None without.
    max_iter : int
        Iteration limit of the solver.
    fallback : bool
        Run the IPOPT fallback at once (False: deferred to the solution's ``retry``).
    held : bool
        Impose V4's held-storage conditions.
    free_why : str, optional
        Why the window's damping is free (None: by ``opts.damping`` and the coupling).
    b_scale : float, optional
        The fraction of the window's largest damping that normalises V3's b.
    grown : bool
        The window grew from windows that all have a solution (a warm start, GROWN_MU0).

    Returns
    -------
    WindowSolution
    """
    spec = problem.axes[axis]
    m = spec.mass
    N = len(kbar) - 1
    kl, dl = samples_at(kbar, w.lo - 2, w.hi + 3), samples_at(dbar, w.lo - 2, w.hi + 3)  # window and its neighbours
    k_lo, k_hi = float(np.min(kl)), float(np.max(kl))
    dk = k_hi - k_lo
    k_fixed = dk == 0.0
    if k_fixed:
        dk = max(k_hi, 1.0)
    free = opts.damping == "free" or free_why is not None
    rule = None
    free_label = f"free: d tracked with weight {opts.damping_weight:g}, d >= d_min"
    if free_why is not None:
        free_label = f"free on this window ({free_why}): d tracked with weight {opts.damping_weight:g}"
    if not free:
        rule, why = coupled_rule(spec.damping_ratio, m, kl, dl)
        if rule is None:
            free = True
            free_label = f"free on this window ({why}): d tracked with weight {opts.damping_weight:g}"
    # a damping scale for the normalisers when the desired damping is 0 (damping ratio 0)
    d_floor = 1e-6 * np.sqrt(max(k_hi, 1e-300) * m)
    if free:
        rule = DampingRule(free=True, label=free_label)
        d_min = float(np.min(dbar)) if opts.d_min is None else float(opts.d_min)
        if storage in ("v2", "v3"):
            d_min = max(d_min, alpha * m)
        d_lo = d_min
        dd = max(float(np.max(dl)) - d_lo, 1e-3 * max(float(np.max(dl)), 1.0))
        d_max = max(float(np.max(dl)), d_floor)
    else:
        d_lo, dd = 0.0, 1.0
        d_max = max(float(np.max(dl)), float(rule.of(np.array([k_hi]))[0]), d_floor)
    wide = WindowModel.is_wide(k_lo, k_hi)
    if b_scale is None:
        b_scale = WIDE_V3_B_REF if (storage == "v3" and wide and opts.solver == "ipm") else 1.0
    b_ref = b_scale * d_max  # [N s/m]
    b_min = 0.5 * alpha * m if alpha > 0 else 1e-6 * d_max
    held_cap, held_eps = float("inf"), None
    if held and storage == "v4" and float(np.max(dbar)) > 0:
        # the held V3 storage's bounds, from the whole axis (vicopt.sampled.held_bounds); none
        # where the design does not plan for it (certify.held_applies: no desired damping)
        held_cap, held_eps = held_bounds(float(np.max(kbar)), float(np.max(dbar)), m, problem.dt)
    # V3: the held V3 storage with the design's own b (storages.v3), where the axis plans for it
    plan = v3_held_plan(kbar, dbar, m, problem.dt) if held and storage == "v3" else None
    model = WindowModel(storage=storage, mass=m, dt=problem.dt, alpha=alpha, k_lo=k_lo, dk=dk, damping=rule,
                        d_lo=d_lo, dd=dd, b_ref=b_ref, k_max=max(k_hi, 1e-300), d_max=d_max,
                        rho=opts.regularisation, w_d=opts.damping_weight, wide=wide, held_cap=held_cap,
                        held_eps=held_eps, held_b_margin=None if plan is None else plan.margin)
    bound_push = 1e-2
    # V3's b-free solve starts from the V4 design, feasible: a small initial barrier parameter
    # keeps it near there (V3_WARM_MU0); not on wide windows
    warm = storage == "v3" and not wide and opts.solver == "ipm"
    mu0 = V3_WARM_MU0 if warm else None  # None: ipm.solve's default
    warm_max_iter = V3_WARM_MAX_ITER
    if (grown and storage != "v3" and arrive is None and opts.solver == "ipm"
            and _barrier_rule(storage, free, wide) == "monotone" and not wide):
        # a grown window starts from the solution of the window it grew from (GROWN_MU0)
        mu0, warm_max_iter = GROWN_MU0, GROWN_WARM_MAX_ITER
    if wide:  # log-stiffness windows take more iterations (371-496 on the 1 -> 1e6 -> 1 N/m step)
        max_iter = max(max_iter, WIDE_V4_MAX_ITER if (storage == "v4" and not free) else WIDE_MAX_ITER)
        if not free:
            bound_push = WIDE_BOUND_PUSH
    n, p = w.n, model.p
    idx = slice(w.lo, w.hi + 1)
    centres = np.arange(w.lo - 1, w.hi + 2)  # stages of the free samples and their neighbours
    active = ((centres >= 1) & (centres <= N - 1)).astype(float)
    P = np.vstack([(samples_at(kbar, w.lo - 1, w.hi + 2) - k_lo) / dk, np.full(n + 2, (dk / spans[0]) ** 2),
                   (samples_at(dbar, w.lo - 1, w.hi + 2) - d_lo) / dd, np.full(n + 2, (dd / spans[1]) ** 2), active,
                   (centres == N).astype(float)])
    # bounds, sample-major (g[, e][, c])
    lb = np.zeros((n, p))
    ub = np.ones((n, p))
    if k_fixed:
        ub[:, 0] = K_FIXED_BOX
    if opts.never_above_desired:
        ub[:, 0] = np.maximum(np.minimum(1.0, model.gamma_of(kbar[idx])), 1e-12)
    if arrive is not None and arrive <= w.hi:  # min-time probe: within MIN_TIME_TOL from sample `arrive` on
        j = max(0, arrive - w.lo)
        k_a, k_b = float(kbar[max(w.lo - 1, 0)]), float(kbar[min(w.hi + 1, N)])
        tol = MIN_TIME_TOL * abs(k_b - k_a)
        if k_b >= k_a:
            lb[j:, 0] = model.gamma_of(np.array([k_hi - tol]))[0]
        else:
            ub[j:, 0] = model.gamma_of(np.array([k_lo + tol]))[0]
    if free:
        ub[:, 1] = np.inf
    if storage == "v3":
        lb[:, -1] = b_min / b_ref
        ub[:, -1] = np.inf
    fixed_b = None if storage != "v3" else v3_b_start(dbar, plan)

    def fixed(lo, hi):
        return model.normalised(samples_at(kbar, lo, hi), samples_at(dbar, lo, hi),
                                None if fixed_b is None else samples_at(fixed_b, lo, hi)).ravel()

    left, right = fixed(w.lo - 2, w.lo), fixed(w.hi + 1, w.hi + 3)
    k0, d0, b0 = init
    x0 = model.normalised(k0[idx], d0[idx], None if b0 is None else b0[idx])
    x0 = np.clip(x0, lb, np.where(np.isfinite(ub), ub, x0))
    t0 = time.perf_counter()
    nlp = stage_nlp(model, left, right, P, lb.ravel(), ub.ravel())
    t1 = time.perf_counter()

    def run_from(x, iters: int, start_mu0: Optional[float], warm_iters: int):
        # _solve_nlp from ``x`` with this window's solver settings (wide windows: the monotone rule)
        return _solve_nlp(nlp, x, storage, free, opts, arrive, iters, progress, fallback, bound_push, start_mu0,
                          _barrier_rule(storage, free, wide), warm_iters, wide=wide)

    coarse = None
    if (COARSE_STEP > 1 and wide and storage == "v4" and not free and arrive is None and not grown
            and opts.solver == "ipm" and model.held_eps is None and n >= COARSE_MIN_SAMPLES):
        coarse = _coarse_start(model, left, right, P, lb, ub, x0, w.lo, N)
    if coarse is not None:  # COARSE_STEP; the solve from the filter's output where it does not succeed
        xs, cres = coarse
        fine_iter = min(max_iter, COARSE_FINE_MAX_ITER)
        first = run_from(xs, fine_iter, None, fine_iter)
        how = f"from the coarse-grid start (every {COARSE_STEP}th sample, {cres.iterations} iterations)"
        res, status, detail, deferred = first
        if not first[0].success:
            second = run_from(x0.ravel(), max_iter, mu0, warm_max_iter)
            one, two = first[0], second[0]
            keep = not two.success and _feasible(one) and (not _feasible(two) or one.f <= two.f)
            res, status, detail, deferred = first if keep else second
            how = (f"{how}; {one.status}, then from the filter's output: {two.status}; the "
                   + ("first" if keep else "second") + " stands")
            res = replace(res, iterations=one.iterations + two.iterations)
        detail = f"{detail} ({how})" if detail else how
    else:
        res, status, detail, deferred = run_from(x0.ravel(), max_iter, mu0, warm_max_iter)
    t2 = time.perf_counter()

    def again(**change) -> "WindowSolution":
        # the window solved again with ``change``; this attempt's iterations and times count too
        sol = solve_window(problem, axis, w, storage, opts, alpha, kbar, dbar, init, spans, progress, arrive,
                            max_iter, fallback, held, **{"free_why": free_why, "b_scale": b_scale, "grown": grown,
                                                         **change})
        return replace(sol, result=replace(sol.result, iterations=res.iterations + sol.result.iterations),
                       build_s=sol.build_s + (t1 - t0), solve_s=sol.solve_s + (t2 - t1))

    if (not free and not wide and arrive is None and opts.solver == "ipm"
            and res.termination is Termination.INFEASIBLE and not _satisfies(nlp, x0.ravel())):
        return again(free_why=(f"the coupled start, the initial stiffness with the rule's damping, is infeasible "
                               f"and the interior point found no feasible point ({res.status})"), b_scale=None)

    if b_scale != 1.0 and not res.success and arrive is None:
        # V3 on a wide window: where b's scaled normaliser does not succeed, the window is solved
        # again with b / d_max (before any IPOPT fallback)
        return again(b_scale=1.0)

    def solution(res, status, detail, solve_s, retry=None):
        X = res.x.reshape(n, p)
        k, d, b = model.physical(X)
        # window-edge settling is judged on k normalised linearly (the variable may be sqrt(k))
        g_lin = (np.array([kbar[w.lo - 1], kbar[min(w.hi + 1, N)]]) - k_lo) / dk
        return WindowSolution(k, d, b, (k - k_lo) / dk, float(g_lin[0]), float(g_lin[1]), res, rule, t1 - t0,
                               solve_s, status, detail, retry, _barrier_bias(res, (dk / spans[0]) ** 2))

    def retry():  # the deferred IPOPT fallback, from the same start
        t3 = time.perf_counter()
        out = _fallback(nlp, x0.ravel(), res)
        return solution(*out, t2 - t1 + time.perf_counter() - t3)

    return solution(res, status, detail, t2 - t1, retry if deferred else None)
