"""A primal-dual interior-point method for stage-structured NLPs, with banded linear algebra.

The designer's problems have one block of ``p`` variables per sample and every objective term
and constraint of sample i depends only on samples i-1, i, i+1 (central differences of the
checker). The Newton matrix of the condensed primal-dual system,

    W = hess(f - z^T c) + J^T diag(z / s) J + diag(zl / (x - lb) + zu / (ub - x)),

is therefore banded with half-bandwidth 3 p - 1, and one Newton step costs O(N): a banded
Cholesky factorisation (LAPACK ``pbtrf``, called directly, as ``scipy.linalg.cholesky_banded``
does). This is
what a general sparse solver (IPOPT with MUMPS) does not exploit well on long horizons.

The problem is :class:`vicopt.designer.nlp.StageNLP` (stage i couples samples i-1, i, i+1).

Method (after Wächter and Biegler, "On the implementation of an interior-point filter
line-search algorithm", Math. Prog. 106, 2006, simplified): slacks s for c(x) - s = 0, bound
multipliers zl, zu; the Newton step is condensed onto x; inertia is corrected by adding
delta I until the Cholesky factorisation succeeds (at feasible iterates first, once, ROUNDING_SHIFT
of each diagonal entry: the factorisation's rounding near the largest entries; delta from
DELTA_MIN_FEASIBLE of the largest diagonal entry at feasible iterates, DELTA_MIN_L1 in the l1
phase); fraction-to-the-boundary rule with
tau = 0.995; Armijo backtracking on an l1 merit function while infeasible (with the trial
slacks raised onto the constraint values where those are larger while the violation exceeds
INFEASIBLE_THETA: a smaller merit than the plain step's, in the l1 term and in the barrier),
and on the pure barrier function once
c(x) > 0 (then s = c(x) and every later iterate stays feasible; where the full step leaves the
region c(x) > 0, up to ``max_soc`` second-order corrections are tried before backtracking
(while each reduces the trial's violation by KAPPA_SOC), IPOPT's: the same factorisation with
the constraints' departure from their linearisation along the step, c(x + a dx) - s - a J dx,
as the primal residual, kept where the corrected point is feasible and passes the full step's
Armijo test; on a V3 b-free window of r9-108 in the random suite 321 -> 193 iterations, where
5-7 halvings per iteration for c(x) > 0 had ended on steps of 1/128 with a full
fraction-to-the-boundary step); monotone barrier update
mu <- max(mu_min, min(0.2 mu, mu^1.5)) once the barrier error is below 10 mu (one decrease per
iteration at most; also, once feasible, when the error sits at or below ROUNDING_KKT without
halving for FLOOR_STALL iterations: the rounding floor, which 10 mu may not reach; with
``relax_crawl`` raised back to the geometric mean of the last two values where the steps after a
decrease by more than CRAWL_DROP crawl, CRAWL_ITER shorter than CRAWL_ALPHA), or (``barrier=
"adaptive"``) once feasible Mehrotra's predictor-corrector: the affine-scaling step (mu = 0)
from the same factorisation predicts the complementarity mu_aff, mu = (mu_aff / mu_c)^3 mu_c
(mu_c the average complementarity, ADAPTIVE_DROP bounding the decrease per iteration) and the
step carries the second-order correction of the complementarity; back to the monotone update
for good when the KKT error stops decreasing (KKT_PROGRESS; the acceptable and stall tests
below apply from then on).
Termination: scaled KKT error <= tol (it includes the complementarity max(s z), so the barrier
parameter need not have reached mu_min), or "acceptable" when the iterate is feasible at
mu <= ACCEPTABLE_MU and the predicted merit decrease is below rounding (or the KKT error,
<= ACCEPTABLE_KKT, has not halved in 15 iterations, or in 5 when it is <= ROUNDING_KKT: the rounding
floor of the dual residual, about 4e-7 at 4 kHz, where rho / dt^4 enters the Hessian);
"stalled" (not a success) when a KKT error above STALL_KKT has not halved in STALL_LIMIT
iterations near mu_min; "infeasible" (not a success) when the constraint violation has not
decreased by 1 % in INFEASIBLE_STALL iterations. When the method fails, or stops with a last
iterate whose KKT error exceeds ACCEPTABLE_KKT, after a feasible iterate with a KKT error <=
ACCEPTABLE_KKT, it returns that iterate (the one with the smallest error), as acceptable, with
its error; likewise when near mu_min the error stays above an earlier BEST_KKT for BEST_STALL
iterations (with either barrier update). An acceptable last iterate otherwise stands (the
smallest mu, the least biased).

Stage values and derivatives come from CasADi functions of one stencil, evaluated for all
samples at once (:mod:`vicopt.designer.vectorize`; no Python loop over samples).
"""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np
from scipy.linalg import cho_solve_banded
from scipy.linalg.lapack import dpbtrf, dpbtrs

from . import native
from .nlp import SolverResult, StageNLP, Termination

#: KKT error accepted when the iterate is feasible and the error has stalled at the final mu.
ACCEPTABLE_KKT = 1e-4

#: Iterations without a 1 % decrease of the constraint violation max(0, -min c) after which the
#: problem is declared infeasible (status "infeasible: ...", not a success), when the violation
#: exceeds INFEASIBLE_THETA.
INFEASIBLE_STALL = 30
INFEASIBLE_THETA = 1e-6

#: A feasible iterate with a KKT error <= BEST_KKT is returned as acceptable when, near the final
#: barrier parameter, the error has not halved for BEST_STALL iterations (the steps after a
#: barrier decrease to ~mu_min can stay far from it at kHz rates, e.g. a KKT error of 2e-6 at
#: mu = 1.8e-6, then 0.1 .. 10 for 40 iterations at mu = 2.5e-9 on a 4 kHz window; r9-154 of the
#: random suite: 9.9e-6 at mu = 1.8e-6, then 0.05 .. 0.2 for 49 iterations until the STALL_LIMIT
#: stop returned that iterate anyway). The rounding floor, as ROUNDING_KKT. The test applies
#: while the adaptive barrier runs too: its progress test (KKT_PROGRESS) passes an error that
#: creeps down by 0.01 % an iteration (r31-084 of the random suite, a 4,744-sample window: a KKT
#: error of 1.4e-8 at mu_min, then 3e-3 with accepted steps of 2^-15 until the iteration limit,
#: 300 iterations, 4.1 s; with the test 29 iterations, the same ISE).
BEST_KKT = 1e-5
BEST_STALL = 10

#: A KKT error at or below this that has not halved in 5 iterations at the final barrier
#: parameter is the rounding floor of the dual residual (rho / dt^4 and the (30) d-ddot term
#: 1 / dt^2 enter the Newton system): 4e-7 .. 4e-6 at 1-4 kHz, where the error then wanders
#: within a factor 1.5 for the 15 iterations of the general test (r9-024 of the random suite,
#: 4 kHz: 30 of its 95 iterations).
ROUNDING_KKT = 1e-5

#: Iterations at one barrier parameter, feasible, in which a barrier error at or below
#: ROUNDING_KKT (but above 10 mu) has not halved, after which the monotone update lowers mu
#: anyway: the error is then the rounding floor of the dual residual, which 10 mu cannot reach
#: (random suite r9-154, a 12,000-sample V4 window at 4 kHz: an error of 3e-6 at mu = 1.5e-7, a
#: mu above ACCEPTABLE_MU, for 250 iterations until the iteration limit; with the decrease 300 ->
#: 54 iterations, 4.5 -> 0.5 s, the same ISE).
FLOOR_STALL = 5

#: Largest barrier parameter at which the acceptable test applies.
ACCEPTABLE_MU = 1e-7

#: Iterations near the final mu (<= 10 mu_min), feasible, without halving the best KKT error,
#: after which the method gives up (status "stalled", not a success; the designer falls back to
#: IPOPT or reports the certified iterate as not converged). With mu_min = 1e-9 on long V3 or
#: free-damping windows the error wandered at 1e-2..1 for hundreds of iterations
#: (docs/designer.md, "Why V3 and free damping stalled"); stopping early only saves that time.
STALL_LIMIT = 40

#: ... and only while the current KKT error is above this (a window whose error creeps at 1e-3
#: can still end "acceptable", e.g. a V3 step of 2 -> 22 N/m after 235 iterations).
STALL_KKT = 1e-2


class _Layout:
    """Index maps from stencil entries to the global sample-major vector and the band.

    Stage i (i = 0 .. n + 1) is centred on block sample i - 1; its stencil entry a (0 .. 3p - 1)
    is the global variable (i - 2) p + a. On a vector padded by 2p on the left and on the right,
    that is i p + a: the entries a of all stages form one strided slice, so scattering a
    stencil array is 3p slice additions (and the band, whose entry (a, b) lies on diagonal
    a - b, 3p (3p + 1) / 2), with no index arrays. Entries on the padding are fixed samples and
    are dropped.
    """

    def __init__(self, n: int, p: int):
        self.n, self.p, self.w = n, p, 3 * p
        self.bw = self.w - 1
        self._m = (n + 2) * p  # length of one strided slice

    def stencils(self, x: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Z of shape (3p, n + 2), C-contiguous: column i is the stencil centred on block sample
        i - 1, row a the strided slice a, a + p, ... of the padded vector (one copy per row: with
        p = 2 on 8,095 samples 177 -> 28 us a call, where the concatenation of the transposed
        (n + 4, p) blocks copied element by element; p = 1 the same 11 us)."""
        pad = np.concatenate([left, x, right])
        out = np.empty((self.w, self.n + 2))
        for a in range(self.w):
            out[a] = pad[a:a + self._m:self.p]
        return out

    def scatter_vec(self, v: np.ndarray) -> np.ndarray:
        """Sum of the stencil entries v (3p, n + 2) onto the n p variables."""
        p, m = self.p, self._m
        out = np.zeros((self.n + 4) * p)
        for a in range(self.w):
            out[a:a + m:p] += v[a]
        return out[2 * p:2 * p + self.n * p]

    def scatter_band(self, H) -> np.ndarray:
        """Lower band (LAPACK storage, band[k, j] = A[j + k, j]) of the sum of the stage
        matrices H (3p, 3p, n + 2), read as H[a][b] for b <= a only (an array, or the rows
        H[a][:a + 1] of the lower triangle)."""
        p, m, size = self.p, self._m, self.n * self.p
        full = np.zeros((self.bw + 1, (self.n + 4) * p))
        for a in range(self.w):
            for b in range(a + 1):
                full[a - b, b:b + m:p] += H[a][b]
        band = full[:, 2 * p:2 * p + size].copy()
        for k in range(1, self.bw + 1):  # A[j + k, j] beyond the last variable: a fixed sample
            band[k, max(0, size - k):] = 0.0
        return band


#: np.sum of an array without numpy's Python wrapper (``_sum(a, None)``: np.add.reduce over every axis,
#: the call np.sum makes for an ndarray, the same pairwise sums; 2-3 us a call of ~900 per small design).
#: f_s, sum f(x) of :func:`_merit_parts`, is a Python float throughout (np.sum of it is itself).
_sum = np.add.reduce

#: Adaptive barrier: it starts once the iterate is feasible; mu = sigma mu_c (Mehrotra: mu_c the
#: average complementarity, sigma = (mu_aff / mu_c)^3 from the affine-scaling step), within
#: [mu_min, mu0] and at least the previous mu / ADAPTIVE_DROP (without that bound, r9-044 of
#: the random suite dropped mu from 2e-3 to 7e-8 at a KKT error of 4e2 and ended on the IPOPT
#: fallback, 24 s). An iteration continues it while its KKT error is at most KKT_PROGRESS
#: times one of the last KKT_REFS errors (IPOPT's kkt-error globalisation of its free mode);
#: otherwise, or when it reaches mu_min with no predicted decrease left short of the
#: tolerance, the monotone update takes over for good, from MONOTONE_RESTART times the
#: average complementarity.
ADAPTIVE_DROP = 50.0
KKT_PROGRESS = 0.9999
KKT_REFS = 4
MONOTONE_RESTART = 0.8

#: Fraction-to-the-boundary parameter.
TAU = 0.995

#: The second-order corrections of the feasible line search (``max_soc``) go on while each one
#: reduces the trial point's constraint violation max(0, -min c) by this factor at least (IPOPT's
#: kappa_soc): a correction that does not is the last (the backtracking on the plain step
#: follows). With ``max_soc = 1`` it never applies.
KAPPA_SOC = 0.99

#: ``relax_crawl``: after a monotone barrier decrease by more than CRAWL_DROP, where the next
#: CRAWL_ITER accepted steps are all shorter than CRAWL_ALPHA, the barrier parameter is raised
#: to the geometric mean of the two (once per decrease). After the decrease 1.8e-6 -> 1e-8 of a
#: V3 b-free window, a block of b samples that go to their lower bound moved a sample every two
#: iterations under the fraction to the boundary (steps 0.004-0.1; r73-071 of the random suite: 54
#: iterations at 1e-8 and 26 at 1.8e-6, 92 in all); at the intermediate value the iterate
#: re-centres in full steps (57 in all; docs/designer.md, "Crawls after a barrier decrease").
CRAWL_DROP = 20.0
CRAWL_ITER = 3
CRAWL_ALPHA = 0.2

#: Where the Newton matrix's Cholesky factorisation fails, it is first tried once more with each
#: diagonal entry raised by this fraction of itself (at least of 1): the rounding of the
#: factorisation, local to the rows of the largest entries, before the global correction delta I
#: (delta from DELTA_MIN_FEASIBLE or DELTA_MIN_L1 of the largest diagonal entry up). An active
#: condition whose Jacobian row couples several samples (the held (27) on b: second differences with
#: entries ~4e5 in the normalised variables) puts sig J^T J ~ 1.6e16 into the matrix; rounding there
#: (1e-16 of it, ~2) fails the factorisation of a matrix that is positive definite block by block,
#: and the global floor (1.6e4 on every diagonal entry) then dominated the curvature of b's slow
#: modes elsewhere (eigenvalues 0.1 .. 1e2 on the window's last 1,000 samples): every step a short
#: proximal step, the dual residual falling by 0.3-1 % an iteration at mu = 1.8e-6 until the
#: iteration limit (random suite r31-154, r73-129; docs/designer.md, "V3: candidates per axis").
#: Where the matrix is indefinite this try fails and the global correction follows as before. Only
#: at feasible iterates (c(x) > 0): in the l1 phase it let r9-008's wide V4 window (1,725 samples)
#: become feasible and end acceptable at its iteration limit (1,000) instead of "infeasible" after
#: 203, and that design tracked worse than the filter (ISE 1.49999 s, the axis kept the filter's)
#: where IPOPT's fallback had reached 1.49975 s.
ROUNDING_SHIFT = 1e-16

#: The global inertia correction delta I starts from this fraction of the Newton matrix's largest
#: diagonal entry (dimensionless; delta in normalised units) at feasible iterates (c(x) > 0): IPOPT's
#: delta_w_min (1e-20). That entry is the barrier's curvature of a few variables near a bound, or
#: sig J^T J of held conditions, 1e17-1e22 on the wide windows; the former floor 1e-12 put 1e5-1e10
#: on every variable where the matrix needed 1-2 (r31-008's V4 window, 1,725 samples: 900 steps of
#: 1e-5 to its limit of 1,000; converged in 332 with 1e-20). Random suite, seeds 9 and 31, all four
#: modes: V4 r9-133, r9-183, r31-008, r31-158 `feasible` -> `acceptable`, ISE 1.5-2.2 % lower, V3 CPU
#: -3 to -4 % (docs/designer.md, "the inertia correction's floor").
DELTA_MIN_FEASIBLE = 1e-20

#: The same start in the l1 (infeasible) phase (dimensionless). 1e-20 there too made the
#: free-damping windows of the 1 -> 1e6 N/m steps run to their iteration limit instead of stopping
#: "infeasible" (r9-058 0.82 -> 8.62 s, r9-108 `feasible` -> `filter`).
DELTA_MIN_L1 = 1e-12


#: The banded factorisation and solve in C (:func:`vicopt.designer.native.banded`: LAPACK's
#: unblocked algorithm on numpy's layout, without its per-column BLAS calls), None where no C
#: compiler is found (then LAPACK). Looked up once, on first use.
_NATIVE: list = []


def _banded():
    if not _NATIVE:
        _NATIVE.append(native.banded())
    return _NATIVE[0]


def _cholesky(band: np.ndarray) -> Optional[np.ndarray]:
    """Lower banded Cholesky factor of ``band`` (LAPACK storage; overwritten), None where the
    matrix is not positive definite: the C factorisation (:func:`_banded`), else LAPACK
    ``dpbtrf`` itself, as scipy's ``cholesky_banded`` calls it, without that wrapper's checks,
    copy and exception (0.04 ms a call). The C one on paper_1d's 9,675-sample window: 0.05
    against LAPACK's 0.4 ms (the same algorithm, LAPACK's column by column through BLAS calls)."""
    if band.size == 0:
        return band
    fast = _banded()
    if fast is not None and band.flags.c_contiguous and band.dtype == np.float64:
        return band if fast[0](band) == 0 else None
    factor, info = dpbtrf(band, lower=1, overwrite_ab=1)
    if info < 0:
        raise ValueError(f"dpbtrf: illegal value in argument {-info}")
    return factor if info == 0 else None


def _shifted_cholesky(band: np.ndarray, shift):
    """:func:`_cholesky` of ``band`` with ``shift`` (a scalar or one value per unknown) added to its
    diagonal, on a copy (``band`` is kept for the next try); None where it fails."""
    trial = band.copy()
    trial[0] += shift
    return _cholesky(trial)


def _cho_solve(factor: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve with the factor of :func:`_cholesky` (C, else LAPACK ``dpbtrs``, as ``cho_solve_banded``)."""
    if rhs.size == 0:
        return cho_solve_banded((factor, True), rhs, check_finite=False)
    fast = _banded()
    if fast is not None and factor.flags.c_contiguous and factor.dtype == np.float64 and rhs.ndim == 1:
        x = np.array(rhs, dtype=np.float64)  # a copy: the solve overwrites it
        fast[1](factor, x)
        return x
    x, info = dpbtrs(factor, rhs, lower=1)
    if info != 0:
        raise ValueError(f"dpbtrs: illegal value in argument {-info}")
    return x


def _kernels():
    """The fused passes in C (:func:`vicopt.designer.native.kernels`), None where no C compiler is
    found or ``VICOPT_REPLAY=numpy`` (then the numpy functions below, the reference). Looked up
    once, on first use."""
    if not _KERNELS:
        _KERNELS.append(native.kernels())
    return _KERNELS[0]


#: :func:`_kernels`, once looked up.
_KERNELS: list = []


def _band_np(lay: "_Layout", jac_s, hess_s, sig, zl_dl, zu_du, L, U) -> tuple:
    """(band, max |band[0]|) of the Newton matrix hess + J^T diag(sig) J + diag(L(zl_dl) + U(zu_du))
    (the lower triangle b <= a of the stage matrices, the only entries the band reads; the same
    einsum per row, 6 of the 9 entries)."""
    band = lay.scatter_band([hess_s[a, :a + 1] + np.einsum("ri,ri,rbi->bi", sig, jac_s[:, a], jac_s[:, :a + 1])
                             for a in range(lay.w)])
    band[0] += L(zl_dl, 0.0) + U(zu_du, 0.0)
    return band, float(np.max(np.abs(band[0]))) if band.size else 0.0


def _rhs_np(lay: "_Layout", jac_s, grad, mu: float, cs, s, sig, r, cl, cu, dl, du, L, U) -> tuple:
    """(rhs, mcs, mcl, mcu): mcs = (mu - cs) / s, mcl = (mu - cl) / dl, mcu = (mu - cu) / du and the
    condensed right-hand side -grad + J^T (mcs - sig r) + L(mcl) - U(mcu) (cs, cl, cu, r None: 0)."""
    mcs = (mu - (0.0 if cs is None else cs)) / s
    rhs = -grad + lay.scatter_vec(np.einsum("rai,ri->ai", jac_s, mcs if r is None else mcs - sig * r))
    mcl, mcu = (mu - (0.0 if cl is None else cl)) / dl, (mu - (0.0 if cu is None else cu)) / du
    rhs += L(mcl, 0.0) - U(mcu, 0.0)
    return rhs, mcs, mcl, mcu


def _kkt_np(grad, jtz, zl, zu, s, z, rp, dl, du, L, U) -> tuple:
    """(sz, dlzl, duzu, maxima, sig, zl_dl, zu_du) of the convergence test: s z, L(dl zl, 0), U(du zu, 0)
    and [max sz, max dlzl, max duzu, max |grad - jtz - zl + zu| (the dual residual), max(0, max |rp|)
    (the primal residual c - s; None: 0)], each NaN where an entry is NaN (numpy's max; an empty max
    is not taken); and the Newton matrix's ratios z / s, zl / dl, zu / du (computed with them)."""
    sz, dlzl, duzu = s * z, L(dl * zl, 0.0), U(du * zu, 0.0)
    big = [float(np.max(v)) if v.size else -np.inf for v in (sz, dlzl, duzu, np.abs(grad - jtz - zl + zu))]
    big.append(0.0 if rp is None else float(np.max(np.abs(rp), initial=0.0)))
    return sz, dlzl, duzu, big, z / s, zl / dl, zu / du


def _comp_mu_np(mu: float, sz, zl, zu, dl, du, L, U) -> list:
    """The barrier error's complementarity terms: the largest |sz - mu|, |L(dl zl - mu, 0)|, |U(du zu -
    mu, 0)| (from 0; NaN where an entry is NaN)."""
    return [float(np.max(np.abs(sz - mu), initial=0.0)), float(np.max(np.abs(L(dl * zl - mu, 0.0)), initial=0.0)),
            float(np.max(np.abs(U(du * zu - mu, 0.0)), initial=0.0))]


#: The multipliers' safeguard (IPOPT's kappa_sigma): z within [mu / (ks s), ks mu / s] after each step.
KAPPA_SIGMA = 1e10


def _update_np(ad: float, mu: float, ks: float, z, dz, s, zl, dzl, zu, dzu, x, lb, ub, L, U) -> tuple:
    """(z, zl, zu, dl, du) after the dual step ad: z + ad dz within [mu / (ks s), ks mu / s], zl + ad dzl
    within [mu / (ks dl), ks mu / dl] with dl = L(x - lb, 1) the new x's distance (0 where the bound
    is infinite), zu likewise with du = U(ub - x, 1) (s, x the new iterate's; normalised units)."""
    z = z + ad * dz
    zl = zl + ad * dzl
    zu = zu + ad * dzu
    z = np.minimum(np.maximum(z, mu / (ks * s)), ks * mu / s)
    dl = L(x - lb, 1.0)
    du = U(ub - x, 1.0)
    zl = L(np.minimum(np.maximum(zl, mu / (ks * dl)), ks * mu / dl), 0.0)
    zu = U(np.minimum(np.maximum(zu, mu / (ks * du)), ks * mu / du), 0.0)
    return z, zl, zu, dl, du


def _predictor_np(ap: float, ad: float, s, ds, z, dz, dl, dx, zl, dzl, du, zu, dzu, L, U) -> tuple:
    """(sz, dlzl, duzu, cs, cl, cu) of Mehrotra's predictor from the affine-scaling step (ds, dz, dx, dzl,
    dzu) and its lengths ap, ad: the complementarity products at the trial point, (s + ap ds) (z + ad dz),
    L((dl + ap dx) (zl + ad dzl), 0), U((du - ap dx) (zu + ad dzu), 0) (:func:`_mean_comp`'s), and the
    second-order corrections ap ad ds dz, L(ap ad dx dzl, 0), U(-ap ad dx dzu, 0) (normalised units)."""
    s_a, z_a = s + ap * ds, z + ad * dz
    dl_a, zl_a, du_a, zu_a = dl + ap * dx, zl + ad * dzl, du - ap * dx, zu + ad * dzu
    return (s_a * z_a, L(dl_a * zl_a, 0.0), U(du_a * zu_a, 0.0), ap * ad * ds * dz, L(ap * ad * dx * dzl, 0.0),
            U(-ap * ad * dx * dzu, 0.0))


def _min_ratio(dv: np.ndarray, v: np.ndarray, mask: Optional[np.ndarray] = None) -> float:
    """The smallest ratio dv / v (0 where ``mask`` is False, NaN ignored; +inf where there is
    none): :func:`_to_boundary`'s argument."""
    q = dv / v
    return float(np.fmin.reduce(q if mask is None else np.where(mask, q, 0.0), axis=None, initial=np.inf))


def _step_np(lay: "_Layout", jac_s, dx, c, s, z, sig, mcs, zl, zu, dl, du, mcl, mcu, zl_dl, zu_du, L, U,
             ml, mu_) -> tuple:
    """(Jdx, ds, dz, dzl, dzu, mins, qs, ql, qu): the step of s and of the multipliers from dx (mcs,
    mcl, mcu None: the affine-scaling step, mu = 0), the smallest ratios ds / s, dx / dl, -dx / du, dz /
    z, dzl / zl, dzu / zu (0 where a bound is infinite, NaN ignored) of the fraction to the boundary
    (:func:`_to_boundary`) and the ratios qs = ds / s, ql = L(dx / dl, 0), qu = U(dx / du, 0) (the
    barrier's directional derivative, -mu (sum qs + sum ql - sum qu))."""
    zeros = np.zeros(2 * lay.p)
    Jdx = np.einsum("rai,ai->ri", jac_s, lay.stencils(dx, zeros, zeros))
    ds = Jdx + c - s
    dz = (-z if mcs is None else mcs - z) - sig * ds
    dzl = L((-zl if mcl is None else mcl - zl) - zl_dl * dx, 0.0)
    dzu = U((-zu if mcu is None else mcu - zu) + zu_du * dx, 0.0)
    mins = np.array([_min_ratio(ds, s), _min_ratio(dx, dl, ml), _min_ratio(-dx, du, mu_), _min_ratio(dz, z),
                     _min_ratio(dzl, zl, ml), _min_ratio(dzu, zu, mu_)])
    return Jdx, ds, dz, dzl, dzu, mins, ds / s, L(dx / dl, 0.0), U(dx / du, 0.0)


def _rhs(ctx: tuple, grad, mu: float, cs, s, sig, r, cl, cu, dl, du) -> tuple:
    """:func:`_rhs_np` in C where the kernels are available; ctx = (kernels or None, layout, J, L, U,
    the masks of L and U or None)."""
    K, lay, jac_s, L, U, ml, mu_ = ctx
    if K is None:
        return _rhs_np(lay, jac_s, grad, mu, cs, s, sig, r, cl, cu, dl, du, L, U)
    return K.rhs(lay.n, lay.p, jac_s, grad, mu, cs, s, sig, r, cl, cu, dl, du, ml, mu_)


def _step(ctx: tuple, at: tuple, dx, mcs, mcl, mcu) -> tuple:
    """:func:`_step_np` in C where the kernels are available (ctx as :func:`_rhs`'s; at = (c, s, z,
    sig, zl, zu, dl, du, zl_dl, zu_du) of the iterate)."""
    K, lay, jac_s, L, U, ml, mu_ = ctx
    c, s, z, sig, zl, zu, dl, du, zl_dl, zu_du = at
    if K is None:
        return _step_np(lay, jac_s, dx, c, s, z, sig, mcs, zl, zu, dl, du, mcl, mcu, zl_dl, zu_du, L, U, ml, mu_)
    return K.step(lay.n, lay.p, jac_s, dx, c, s, z, sig, mcs, zl, zu, dl, du, mcl, mcu, zl_dl, zu_du, ml, mu_)


def _to_boundary(m: float, tau: float = TAU) -> float:
    """:func:`_max_step` from the smallest ratio m = min(dv / v): tau / (-m), at most 1."""
    worst = -m
    if not worst > 0.0:  # no entry decreases
        return 1.0
    return min(1.0, tau / worst)


def _arr(v):
    """A correction term: None for the scalar 0.0 (no correction), else the array itself."""
    return None if isinstance(v, float) else v


def _max_step(v: np.ndarray, dv: np.ndarray, mask: Optional[np.ndarray] = None, tau: float = TAU) -> float:
    """Largest step in (0, 1] keeping v + step dv >= (1 - tau) v (v > 0 where ``mask`` holds).

    tau / max(-dv / v) over the entries where dv < 0 (NaN entries ignored): one division and
    one reduction over the arrays, no boolean indexing (85 us a call on 10,000 samples)."""
    # fmin ignores NaN entries (as the comparison dv < 0 did); no entry: +inf, a full step
    return _to_boundary(_min_ratio(dv, v, mask), tau)


def _extent(c: np.ndarray) -> tuple:
    """(min, max) of c, NaN where c holds a NaN ((inf, -inf) when empty): the tests on the
    constraint values, c > 0 everywhere (min > 0) and c finite (-inf < min, max < inf), from two
    reductions, computed once per evaluated point (the test np.all(c > 0) was taken up to three
    times of the same values, and np.all(np.isfinite(c)) once more: 5 passes over ms (n + 2)
    entries, 21 us each on paper_1d's first window)."""
    return float(np.minimum.reduce(c, axis=None, initial=np.inf)), float(np.maximum.reduce(c, axis=None, initial=-np.inf))


def _finite(f: float, ext: tuple) -> bool:
    """f and every c finite, from c's :func:`_extent` ``ext``."""
    return bool(np.isfinite(f)) and -np.inf < ext[0] and ext[1] < np.inf


def _mean_comp(sz, dlzl, duzu, count: int) -> float:
    """Average complementarity over ``count`` pairs from the products s z, (x - lb) zl, (ub - x) zu (zero
    where a bound is infinite)."""
    tot = float(_sum(sz, None)) + float(_sum(dlzl, None)) + float(_sum(duzu, None))
    return tot / max(1, count)


def _selector(mask: np.ndarray) -> Callable:
    """``sel(a, fill)``: np.where(mask, a, fill), or ``a`` itself where the mask is all True."""
    if mask.all():
        return lambda a, fill: a
    return lambda a, fill: np.where(mask, a, fill)


#: Products of the barrier's factors within [PROD_RANGE, 1 / PROD_RANGE] are taken the logarithm
#: of once (:func:`_log_sums`); outside, every factor's logarithm is summed.
PROD_RANGE = 1e-250


def _log_factors_np(xx, ss, lb, ub, L, U) -> tuple:
    """(ps, pb, lo, hi) of :func:`_log_sums`: the products of each stage's slacks ss (ms, n + 2), in row
    order, and of each variable's two bound distances, L(xx - lb, 1) U(ub - xx, 1), and the smallest and
    largest of 1 and their entries (NaN where one is NaN: the sums are then NaN on either path)."""
    ps = np.multiply.reduce(ss, axis=0) if ss.ndim == 2 else ss
    pb = L(xx - lb, 1.0) * U(ub - xx, 1.0)
    lo = float(np.minimum(np.min(ps, initial=1.0), np.min(pb, initial=1.0)))
    hi = float(np.maximum(np.max(ps, initial=1.0), np.max(pb, initial=1.0)))
    return ps, pb, lo, hi


def _log_sums(xx, ss, lb, ub, L, U, factors: Optional[Callable] = None) -> tuple:
    """The sums of log s and of log(x - lb) + log(ub - x) over the slacks and the finite bounds
    (L, U: their :func:`_selector`): the barrier without its factor mu, kept for the accepted
    point (the next iteration's merit at its current point).

    The logarithm is the costliest ufunc of the line search (6.7 ns an entry where numpy has no
    SIMD logarithm, e.g. without AVX-512: 0.45 ms of the 67,700 entries on paper_1d's
    9,675-sample window): it is taken of the products of each stage's ms slacks and of each
    variable's two bound distances, which sum the same logarithms to rounding (a relative
    1e-16 per product), unless a product leaves [PROD_RANGE, 1 / PROD_RANGE] (under- or
    overflow: then the logarithms of the factors, as NaN for a non-positive one). The products
    and their range are :func:`_log_factors_np`'s, or ``factors(xx, ss)``'s (the same in C, one
    pass: :meth:`vicopt.designer.native.Kernels.log_factors`); the logarithms and sums numpy's."""
    ps, pb, lo, hi = _log_factors_np(xx, ss, lb, ub, L, U) if factors is None else factors(xx, ss)
    if PROD_RANGE <= lo and hi <= 1.0 / PROD_RANGE:  # NaN fails too
        return _sum(np.log(ps), None), _sum(np.log(pb), None)
    return _sum(np.log(ss), None), _sum(np.log(L(xx - lb, 1.0)), None) + _sum(np.log(U(ub - xx, 1.0)), None)


def _barrier(sums: tuple, mu: float) -> float:
    """Log-barrier terms -mu (sum log s + sum log(x - lb) + sum log(ub - x)) from :func:`_log_sums`."""
    bar = -mu * sums[0]
    bar -= mu * sums[1]
    return float(bar)


def _merit_parts(nlp: StageNLP, lay: _Layout, x):
    """The objective sum f(x) and the constraint values c(x) (ms, n + 2)."""
    f, c = nlp.evaluate(lay.stencils(x, nlp.left, nlp.right), nlp.params)
    return float(_sum(f, None)), c


def solve(nlp: StageNLP, x0: np.ndarray, tol: float = 1e-8, max_iter: int = 200,
          mu0: float = 1e-1, mu_min: float = 1e-9, progress: Optional[Callable[[int, float, float], None]] = None,
          bound_push: float = 1e-2, barrier: str = "monotone", max_soc: int = 1,
          stop: Optional[Callable[[int, float, Optional[float], float, float], bool]] = None,
          feasible_trials: bool = False, relax_crawl: bool = False) -> SolverResult:
    """Solve a :class:`StageNLP` from ``x0`` (need not be feasible).

    Parameters
    ----------
    nlp : StageNLP
    x0 : ndarray, shape (n * p,)
        Initial guess (moved strictly inside the bounds).
    tol : float
        Tolerance on the scaled KKT error and on the primal infeasibility max |c(x) - s|.
    max_iter : int
    mu0 : float
        Initial barrier parameter.
    mu_min : float
        Final barrier parameter (the bias of a solution at a bound is about sqrt(mu_min)).
    progress : callable, optional
        Called as ``progress(iteration, mu, kkt_error)``.
    bound_push : float
        A start closer to a bound than bound_push max(1, |bound|) (and bound_push of a finite
        range) is moved that far inside (IPOPT's bound_push and bound_frac).
    barrier : {"monotone", "adaptive"}
        The barrier parameter's update (module docstring): monotone, or adaptive (Mehrotra's
        predictor-corrector) once feasible, back to monotone for good when the KKT error stops
        decreasing.
    max_soc : int
        Second-order corrections tried, once feasible, when the full step leaves c(x) > 0
        (module docstring; the later ones while each reduces the violation, KAPPA_SOC); 0: plain
        backtracking. ``window_solve`` asks V3_MAX_SOC of V3's windows.
    stop : callable, optional
        Called at every iterate that has not converged, as ``stop(iteration, kkt, f, mu, delta)``
        with its scaled KKT error, f = sum f(x) where it is feasible (c(x) > 0), else None, the
        barrier parameter of the iteration and the inertia correction delta of the previous
        iteration's Newton matrix (0 where it factorised without, or with the rounding try
        alone; normalised units); True ends the run there with termination ``STOPPED`` (not a
        success; that iterate and its KKT error are returned, status "stopped by the caller";
        ``window_solve``: V3's warm start still infeasible after V3_WARM_INFEASIBLE_ITER
        iterations, or stalled under inertia corrections, V3_WARM_STALL_ITER).
    feasible_trials : bool
        While infeasible, judge a trial point that satisfies every constraint (c > 0) by its
        merit with the slacks on the constraint values (s = c: no l1 term, the slack reset it
        gets once accepted) instead of s + a ds (``window_solve``: V3's windows, V3_MAX_SOC).
    relax_crawl : bool
        Raise the barrier parameter back to the geometric mean of the last two where the steps
        after a large monotone decrease crawl (CRAWL_DROP, CRAWL_ITER, CRAWL_ALPHA;
        ``window_solve``: V3's warm b-free attempts).
    """
    if barrier not in ("monotone", "adaptive"):
        raise ValueError(f"barrier must be 'monotone' or 'adaptive', not {barrier!r}")
    lay = _Layout(nlp.n, nlp.p)
    lb, ub = nlp.lb, nlp.ub
    hl, hu = np.isfinite(lb), np.isfinite(ub)
    # initial point strictly inside the bounds
    x = np.asarray(x0, float).copy()
    span = np.where(hl & hu, ub - lb, 1.0)
    push = np.minimum(bound_push * np.maximum(np.abs(np.where(hl, lb, 0)), 1.0), bound_push * span)
    push = np.where(hl & hu, np.minimum(push, 0.25 * span), push)
    x = np.where(hl, np.maximum(x, lb + push), x)
    x = np.where(hu, np.minimum(x, ub - push), x)
    mu = mu0
    f_s, c = _merit_parts(nlp, lay, x)  # the first iteration's values too
    s = np.maximum(c, 1e-2)
    z = mu / s
    zl = np.where(hl, mu / np.where(hl, x - lb, 1.0), 0.0)
    zu = np.where(hu, mu / np.where(hu, ub - x, 1.0), 0.0)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return _solve_loop(nlp, lay, x, f_s, c, s, z, zl, zu, mu, tol, max_iter, mu_min, progress,
                           barrier == "adaptive", max_soc, stop, feasible_trials, relax_crawl)


def _solve_loop(nlp, lay, x, f_s, c, s, z, zl, zu, mu, tol, max_iter, mu_min, progress, adaptive, max_soc,
                stop=None, feasible_trials=False, relax_crawl=False):
    """The iterations from (x, s, z, zl, zu), f_s = sum f(x) and c = c(x) (module docstring).

    Every quantity is computed once per iteration (the feasibility test, s z, the residuals,
    the step bounds of x) and the log sums of the barrier at the accepted trial point are kept
    for the next iteration's merit: the same iterates and values as computing them where used."""
    lb, ub = nlp.lb, nlp.ub
    hl, hu = np.isfinite(lb), np.isfinite(ub)
    # np.where(hl, a, fill) without the pass over the samples where every bound is finite
    L, U = _selector(hl), _selector(hu)
    ml, mu_ = (None if hl.all() else hl), (None if hu.all() else hu)  # the masks of _max_step
    nu = 1.0
    n_fail = 0
    best_kkt, stall = np.inf, 0
    best_late, stall_late = np.inf, 0
    best_theta, stall_inf = np.inf, 0
    delta_prev = 0.0
    status, term = "maximum iterations reached", Termination.MAX_ITER
    kkt = np.inf
    use_best = False
    best = None  # (kkt, x, s, z, mu, comp, e_dual) of the feasible iterate with the smallest KKT error so far
    comp, e_dual = np.nan, np.nan  # the last evaluated iterate's largest complementarity product and dual residual
    monotone = False  # adaptive barrier: switched back to the monotone update for good
    mu_next = None  # adaptive barrier: the monotone mu after its switch within an iteration
    floor_mu, floor_best, floor_stall = None, np.inf, 0  # monotone update: the barrier error at one mu
    # relax_crawl: the barrier parameter before the last monotone decrease (None once raised or
    # without one) and the accepted steps shorter than CRAWL_ALPHA in a row since that decrease
    drop_from, short = None, 0
    kkt_refs: list = []  # adaptive barrier: the KKT errors of its last KKT_REFS iterations
    n_comp = z.size + int(np.sum(hl)) + int(np.sum(hu))
    mu_max = mu
    sums = None  # (x, s, _log_sums(x, s)) of the last accepted trial point
    zeros = np.zeros(2 * nlp.p)  # the fixed samples of a step's stencils
    c_ext = _extent(c)  # of c, the constraint values at x, throughout
    dl, du = L(x - lb, 1.0), U(ub - x, 1.0)  # the bound distances of x, throughout
    no_resid = np.zeros_like(c)  # r_prim where s is c itself (feasible: s = c(x))
    K = _kernels()
    lbc, ubc = np.ascontiguousarray(lb, dtype=np.float64), np.ascontiguousarray(ub, dtype=np.float64)  # K.update's
    # the barrier's products and their range in C where the kernels are (_log_sums; ss 2-d, as c)
    logf = None if K is None else (lambda xx, ss: K.log_factors(lay.n, lay.p, ss, xx, lbc, ubc, ml, mu_))
    it = 0
    for it in range(1, max_iter + 1):
        Z = lay.stencils(x, nlp.left, nlp.right)
        grad_s, jac_s, hess_s = nlp.derivatives(Z, nlp.params, z)
        grad = lay.scatter_vec(grad_s)
        jtz = lay.scatter_vec(np.einsum("rai,ri->ai", jac_s, z)) if K is None else K.jt(lay.n, lay.p, jac_s, z)
        # ---------------------------------------------------------- convergence test
        # once feasible s is c itself (the slack reset): c - s is 0 exactly
        r_prim = no_resid if s is c else c - s
        # s z, the bounds' products, the largest entries and the Newton matrix's ratios (_kkt_np; in C where
        # the kernels are)
        rp = None if s is c else r_prim
        sz, dlzl, duzu, mx, sig, zl_dl, zu_du = (_kkt_np(grad, jtz, zl, zu, s, z, rp, dl, du, L, U)
                                                 if K is None or not x.size else
                                                 K.kkt(lay.n, lay.p, grad, jtz, zl, zu, s, z, rp, dl, du, ml, mu_))
        # s, z, zl, zu, x - lb, ub - x are >= 0 at every iterate (the start's z = mu / s, s >= 0.01,
        # then the fraction to the boundary and the multipliers' clipping onto [mu / (ks s),
        # ks mu / s] with s > 0): |s z| = s z etc., so no absolute values are taken
        comp = max(np.float64(mx[0]) if s.size else 0.0, mx[1] if x.size else 0.0, mx[2] if x.size else 0.0)
        sd = max(1.0, (_sum(z, None) + _sum(zl, None) + _sum(zu, None)) / max(1, z.size + x.size) / 100.0)
        e_dual = mx[3]
        e_prim = 0.0 if s is c else mx[4]
        kkt0 = max(e_dual / sd, e_prim, comp / sd)
        kkt_prev, kkt = kkt, kkt0
        if progress is not None:
            progress(it, mu, kkt0)
        feasible_it = bool(c_ext[0] > 0)  # c > 0; c is that of x for the whole iteration
        if feasible_it and (best is None or kkt0 < best[0]):
            best = (kkt0, x, s, z, mu, comp, e_dual)  # no copies: the loop never writes an iterate's arrays
        # kkt0 includes the complementarity max(s z) itself: at kkt0 <= tol the iterate is a
        # solution to the tolerance whatever the barrier parameter it was computed for
        if kkt0 <= tol and e_prim <= tol:
            status, term = "converged", Termination.CONVERGED
            break
        # acceptable point: feasible, barrier parameter small, KKT error small and stalled (the
        # barrier parameter itself may stall above mu_min when the barrier error cannot reach
        # 10 mu for rounding reasons, e.g. the 1/dt^2 of (30) at 4 kHz)
        # (not while the adaptive barrier runs: its mu is small early, and its own progress test
        # hands over to the monotone update, after which these tests apply)
        settling = not (adaptive and not monotone)
        if settling and mu <= ACCEPTABLE_MU and feasible_it:
            if kkt0 < 0.5 * best_kkt:
                best_kkt, stall = kkt0, 0
            else:
                stall += 1
            if (stall >= 15 and best_kkt <= ACCEPTABLE_KKT) or (stall >= 5 and best_kkt <= ROUNDING_KKT):
                status, term = "converged (acceptable)", Termination.ACCEPTABLE
                break
        if stop is not None and stop(it, kkt0, f_s if feasible_it else None, mu, delta_prev):
            status, term = f"stopped by the caller (KKT error {kkt0:.2g})", Termination.STOPPED
            break
        # give up (not a success) when a large KKT error no longer decreases near the final mu
        if mu <= 10.0 * mu_min and feasible_it:
            if kkt0 < 0.5 * best_late:
                best_late, stall_late = kkt0, 0
            else:
                stall_late += 1
            if settling and stall_late >= STALL_LIMIT and kkt0 > STALL_KKT:
                status, term = (f"stalled: KKT error {kkt0:.2g} not halved in {STALL_LIMIT} iterations at mu = {mu:.2g}",
                                Termination.STALLED)
                break
        # near the final mu the KKT error of an earlier feasible iterate may not be reached again
        # (rounding of the condensed system at kHz rates): return that iterate; also while the
        # adaptive barrier runs, whose progress test a creeping error passes (BEST_STALL)
        if (mu <= 10.0 * mu_min and feasible_it and best is not None and best[0] <= BEST_KKT
                and stall_late >= BEST_STALL):
            status, term, use_best = "converged (acceptable)", Termination.ACCEPTABLE, True
            break
        # infeasibility: the constraint violation no longer decreases (the l1 merit has found a
        # point that is stationary for the violation, not a feasible one)
        theta = float(max(0.0, -min(c_ext[0], 0.0)))  # max(0, -min c)
        if theta > 0.0:
            if theta < 0.99 * best_theta:
                best_theta, stall_inf = theta, 0
            else:
                stall_inf += 1
            if stall_inf >= INFEASIBLE_STALL and theta > INFEASIBLE_THETA:
                status = (f"infeasible: the constraint violation stalled at {theta:.3g} (normalised units) "
                          f"for {INFEASIBLE_STALL} iterations")
                term = Termination.INFEASIBLE
                break
        # barrier error and mu update; the adaptive barrier (module docstring) once feasible,
        # while the KKT error keeps decreasing
        free_mode = adaptive and feasible_it and not monotone
        if free_mode:
            if kkt_refs and not any(kkt0 <= KKT_PROGRESS * r for r in kkt_refs):
                monotone = True  # for the rest of the run, from the current complementarity
                free_mode = False
                mu = max(mu_min, MONOTONE_RESTART * _mean_comp(sz, dlzl, duzu, n_comp))
            else:
                kkt_refs.append(kkt0)
                if len(kkt_refs) > KKT_REFS:
                    kkt_refs.pop(0)
        if not free_mode:
            # one decrease per iteration at most: IPOPT repeats the test after each decrease,
            # and from a start that is already centred and nearly stationary (the online
            # filter's output on a free-damping window) that dropped mu from 0.1 to 1.8e-6 at
            # once; the iterate then sat at mu = 1.8e-6 until the iteration limit (random suite
            # seed 31, r31-031: 298 of 300 iterations there, 1.1 s of a window that was grown
            # and solved again; the design 3.65 -> 0.72 s CPU)
            comp_mu = max(*(_comp_mu_np(mu, sz, zl, zu, dl, du, L, U) if K is None or not x.size else
                            K.comp_mu(lay.n, lay.p, mu, sz, zl, zu, dl, du, ml, mu_)))
            e_mu = max(e_dual / sd, e_prim, comp_mu / sd)
            # ... or, once feasible, when the barrier error sits at the rounding floor of the
            # dual residual above 10 mu (module docstring, FLOOR_STALL)
            if mu != floor_mu:
                floor_mu, floor_best, floor_stall = mu, np.inf, 0
            if e_mu < 0.5 * floor_best:
                floor_best, floor_stall = e_mu, 0
            else:
                floor_stall += 1
            at_floor = feasible_it and e_mu <= ROUNDING_KKT and floor_stall >= FLOOR_STALL
            if drop_from is not None and short >= CRAWL_ITER and drop_from > CRAWL_DROP * mu:
                # the steps after a large decrease crawl (relax_crawl): back to the geometric mean
                mu, drop_from, short = float(np.sqrt(drop_from * mu)), None, 0
            elif (e_mu <= 10.0 * mu or at_floor) and mu > mu_min:
                drop_from, short = (mu if relax_crawl else None), 0
                mu = max(mu_min, min(0.2 * mu, mu ** 1.5))
        # ---------------------------------------------------------- Newton matrix (band)
        # (sig = z / s, zl_dl = zl / dl, zu_du = zu / du: from the convergence test's pass)
        # the lower triangle of hess + J^T diag(sig) J + the bounds' diagonal, in C where the kernels are
        # available (364 -> 142 us on 9,675 samples)
        band, top = (_band_np(lay, jac_s, hess_s, sig, zl_dl, zu_du, L, U) if K is None
                     else K.band(lay.n, lay.p, jac_s, hess_s, sig, zl_dl, zu_du, ml, mu_))
        ctx = (K, lay, jac_s, L, U, ml, mu_)  # of _rhs and _step this iteration
        at = (c, s, z, sig, zl, zu, dl, du, zl_dl, zu_du)
        scale_d = max(1.0, top)
        delta = 0.0
        factor = _shifted_cholesky(band, 0.0)
        if factor is None and feasible_it:  # the rounding try, at feasible iterates only (ROUNDING_SHIFT)
            factor = _shifted_cholesky(band, ROUNDING_SHIFT * np.maximum(np.abs(band[0]), 1.0))
        for _ in range(39):  # then delta I, 40 factorisations in all
            if factor is not None:
                break
            if delta == 0.0:
                delta_min = (DELTA_MIN_FEASIBLE if feasible_it else DELTA_MIN_L1) * scale_d
                delta = max(delta_min, delta_prev / 3.0) if delta_prev > 0 else delta_min
            else:
                delta *= 10.0 if delta_prev == 0 else 8.0
            factor = _shifted_cholesky(band, delta)
        if factor is None:
            status, term = "inertia correction failed", Termination.INERTIA
            break
        delta_prev = delta
        cs, cl, cu = 0.0, 0.0, 0.0  # Mehrotra's second-order correction of s z, (x - lb) zl, (ub - x) zu
        if free_mode:
            # Mehrotra's predictor: the affine-scaling step (mu = 0), with the same factor
            # (where s is c, r_prim = 0: the term is 0)
            rhs_a = -grad if s is c else -grad - lay.scatter_vec(np.einsum("rai,ri->ai", jac_s, sig * r_prim))
            dx_a = _cho_solve(factor, rhs_a)
            _, ds_a, dz_a, dzl_a, dzu_a, m_a = _step(ctx, at, dx_a, None, None, None)[:6]
            ap = min(_to_boundary(m_a[0], 1.0), _to_boundary(m_a[1], 1.0), _to_boundary(m_a[2], 1.0))
            ad = min(_to_boundary(m_a[3], 1.0), _to_boundary(m_a[4], 1.0), _to_boundary(m_a[5], 1.0))
            mu_c = _mean_comp(sz, dlzl, duzu, n_comp)
            # the affine trial point's products and the corrections, in C where the kernels are
            pred = (_predictor_np(ap, ad, s, ds_a, z, dz_a, dl, dx_a, zl, dzl_a, du, zu, dzu_a, L, U) if K is None
                    else K.predictor(lay.n, lay.p, ap, ad, s, ds_a, z, dz_a, dl, dx_a, zl, dzl_a, du, zu, dzu_a,
                                     ml, mu_))
            mu_a = _mean_comp(pred[0], pred[1], pred[2], n_comp)
            # centring sigma = (mu_aff / mu)^3 (Mehrotra's rule)
            sigma = min(1.0, (mu_a / mu_c) ** 3) if mu_c > 0 else 0.0
            mu = float(min(mu_max, max(mu_min, sigma * mu_c, mu / ADAPTIVE_DROP)))
            cs, cl, cu = pred[3:]
        cs, cl, cu = _arr(cs), _arr(cl), _arr(cu)
        rhs, mcs, mcl, mcu = _rhs(ctx, grad, mu, cs, s, sig, None if s is c else r_prim, cl, cu, dl, du)
        dx = _cho_solve(factor, rhs)
        Jdx, ds, dz, dzl, dzu, m_s, q_s, q_l, q_u = _step(ctx, at, dx, mcs, mcl, mcu)
        # ---------------------------------------------------------- step lengths
        a_x = min(_to_boundary(m_s[1]), _to_boundary(m_s[2]))  # the bounds' on x
        a_p = min(_to_boundary(m_s[0]), a_x)
        a_d = min(_to_boundary(m_s[3]), _to_boundary(m_s[4]), _to_boundary(m_s[5]))
        # ---------------------------------------------------------- line search
        # feasible mode (c(x) > 0): s = c(x), merit = the barrier function (no penalty term);
        # infeasible mode: l1 merit on c(x) - s, as in IPOPT's slack formulation.
        feasible = feasible_it
        if sums is None or sums[0] is not x or sums[1] is not s:
            sums = (x, s, _log_sums(x, s, lb, ub, L, U, logf))
        bar0 = _barrier(sums[2], mu)
        # (q_s, q_l, q_u: ds / s, L(dx / dl, 0), U(dx / du, 0), from the step)
        dphi = float(_sum(grad * dx, None)) - mu * float(_sum(q_s, None)) - mu * float(_sum(q_l, None))
        dphi += mu * float(_sum(q_u, None))
        if feasible:
            phi0 = f_s + bar0
            alpha = a_x
            if free_mode and mu <= mu_min and abs(dphi) <= 1e-9 * max(1.0, abs(phi0)) and kkt > tol:
                # the adaptive barrier reached mu_min before the solution: monotone from the
                # current complementarity from the next iteration on
                monotone = True
                mu_next = max(mu_min, MONOTONE_RESTART * _mean_comp(sz, dlzl, duzu, n_comp))
            elif (mu <= mu_min and abs(dphi) <= 1e-9 * max(1.0, abs(phi0))
                  and not (adaptive and kkt0 < 0.5 * kkt_prev)):  # adaptive: while the error halves
                # no progress left to make: the predicted decrease is below rounding; acceptable
                # only if the KKT error is, otherwise say so (not a success)
                if kkt <= ACCEPTABLE_KKT:
                    status, term = "converged (acceptable)", Termination.ACCEPTABLE
                else:
                    status, term = f"no further decrease at KKT error {kkt:.2g}", Termination.NO_DECREASE
                break
        else:
            nu = max(nu, 1.1 * float(np.max(np.abs(z + dz), initial=0.0)))
            l1 = float(_sum(np.abs(r_prim), None))
            phi0 = f_s + bar0 + nu * l1
            dphi -= nu * l1
            alpha = a_p
        accepted = False
        slack_r = 1e-13 * max(1.0, abs(phi0))  # rounding of the merit sums
        if feasible and max_soc > 0:
            # the full step first; where it leaves c > 0 (the linearised constraints held, the
            # curved ones not), second-order corrections (module docstring) before backtracking
            arm = phi0 + 1e-4 * alpha * min(dphi, 0.0) + slack_r
            xt = x + alpha * dx
            ft, ct = _merit_parts(nlp, lay, xt)
            ct_ext = _extent(ct)
            a_c, dx_c, Jdx_c, c_soc = alpha, dx, Jdx, None
            theta_c = np.inf  # the violation of the last trial corrected
            for k in range(max_soc + 1):
                if not _finite(ft, ct_ext):
                    break
                if ct_ext[0] > 0:
                    sums_t = (xt, ct, _log_sums(xt, ct, lb, ub, L, U, logf))
                    if ft + _barrier(sums_t[2], mu) <= arm:
                        accepted, st, alpha = True, ct, a_c
                        if c_soc is not None:  # the corrected step, primal and dual
                            dx, ds = dx_c, Jdx_c + c_soc
                            dz = mcs - z - sig * ds
                            dzl = L(mcl - zl - zl_dl * dx, 0.0)
                            dzu = U(mcu - zu + zu_du * dx, 0.0)
                            a_d = min(_max_step(z, dz), _max_step(zl, dzl, ml), _max_step(zu, dzu, mu_))
                    break  # accepted, or feasible without decrease: backtracking on dx
                theta_t = -ct_ext[0]  # the trial's violation max(0, -min c)
                if k == max_soc or theta_t > KAPPA_SOC * theta_c:
                    break  # IPOPT's abort: a correction that does not reduce the violation
                theta_c = theta_t
                # IPOPT's c_soc <- a c_soc + r(trial) (r = c - s, the trial slacks s + a ds):
                # c(trial) - s - a J dx, the constraints' departure from their linearisation
                c_soc = ct - s - a_c * Jdx_c
                rhs_c = _rhs(ctx, grad, mu, cs, s, sig, c_soc, cl, cu, dl, du)[0]
                dx_c = _cho_solve(factor, rhs_c)
                Jdx_c = np.einsum("rai,ai->ri", jac_s, lay.stencils(dx_c, zeros, zeros))
                a_c = min(_max_step(dl, dx_c, ml), _max_step(du, -dx_c, mu_))
                xt = x + a_c * dx_c
                ft, ct = _merit_parts(nlp, lay, xt)
                ct_ext = _extent(ct)
            if not accepted:
                alpha *= 0.5  # the full step was tried
        for _ in range(0 if accepted else 40):
            xt = x + alpha * dx
            ft, ct = _merit_parts(nlp, lay, xt)
            ct_ext = _extent(ct)
            if _finite(ft, ct_ext):
                if feasible:
                    if ct_ext[0] > 0:
                        sums_t = (xt, ct, _log_sums(xt, ct, lb, ub, L, U, logf))
                        if ft + _barrier(sums_t[2], mu) <= phi0 + 1e-4 * alpha * min(dphi, 0.0) + slack_r:
                            st = ct
                            accepted = True
                            break
                else:
                    st = s + alpha * ds
                    if feasible_trials and ct_ext[0] > 0:
                        # a trial that satisfies every constraint is judged where it will stand,
                        # on the slack reset s = c below (no l1 term; ``feasible_trials``)
                        st = ct
                    elif theta > INFEASIBLE_THETA:
                        # slacks raised onto the constraint values where the trial point
                        # satisfies a constraint better than its slack predicts: the l1 term
                        # |c - s| and the barrier term -mu log s are both smaller, so the merit
                        # is never larger than on the plain step (r9-191 of the random suite: a
                        # window 194 -> 106 iterations, the l1 phase had accepted steps of 1/128
                        # with a_p = 1; r9-130: converged instead of the IPOPT fallback, 12.6 ->
                        # 0.4 s). Not near feasibility: on r9-078 (damping 0, a feasible set
                        # without interior) the raised slacks left the last iterate 3e-10 outside
                        # (30), whose checker tolerance is 0 there
                        st = np.maximum(st, ct)
                    sums_t = (xt, st, _log_sums(xt, st, lb, ub, L, U, logf))
                    if (ft + _barrier(sums_t[2], mu) + nu * _sum(np.abs(ct - st), None)
                            <= phi0 + 1e-4 * alpha * min(dphi, 0.0) + slack_r):
                        accepted = True
                        break
            alpha *= 0.5
        if not accepted:
            n_fail += 1
            if n_fail > 5:
                feasible_now = bool(np.all(c >= -tol))
                if feasible_now and mu <= 10.0 * mu_min and kkt <= ACCEPTABLE_KKT:
                    status, term = "converged (acceptable, no further decrease)", Termination.ACCEPTABLE
                else:
                    status, term = "line search failed", Termination.LINE_SEARCH
                break
            alpha = 0.0
            xt, st, ct, ft = x, s, c, f_s
            ct_ext = c_ext
            sums_t = None
        else:
            n_fail = 0
        if ct_ext[0] > 0:
            st = ct  # slack reset onto the constraint values once feasible
        sums = sums_t  # for (xt, st) only if it is that pair (tested by identity)
        x, s = xt, st
        f_s, c, c_ext = ft, ct, ct_ext
        if mu_next is not None:
            mu, mu_next = mu_next, None
        ad = min(a_d, 1.0) if accepted else 0.0
        if drop_from is not None:
            short = short + 1 if accepted and alpha < CRAWL_ALPHA else 0
        # the dual step, the multipliers kept within kappa_sigma of the primal-dual centre (IPOPT
        # (16)) and the new bound distances, in C where the kernels are available (_update_np)
        z, zl, zu, dl, du = (_update_np(ad, mu, KAPPA_SIGMA, z, dz, s, zl, dzl, zu, dzu, x, lb, ub, L, U)
                             if K is None else
                             K.update(lay.n, lay.p, ad, mu, KAPPA_SIGMA, z, dz, s, zl, dzl, zu, dzu, x, lbc, ubc,
                                      ml, mu_))
    # the best feasible iterate instead of the last one: after a failure, when it meets the
    # acceptable tolerance; after a success, when the last one does not (or after the stop on
    # BEST_STALL). Otherwise an acceptable last iterate stands (it is at the smallest barrier
    # parameter, the least biased, even when its KKT error is a little larger)
    last_ok = term.success and kkt <= ACCEPTABLE_KKT and not use_best
    if term is Termination.STOPPED:  # the caller's iterate stands
        best = None
    f_val = f_s  # f_s, c: those of the last iterate x (or of the best, below)
    if best is not None and not kkt <= best[0] and not last_ok and best[0] <= ACCEPTABLE_KKT:  # NaN kkt too
        kkt, x, s, z, mu, comp, e_dual = best
        f_val, c = _merit_parts(nlp, lay, x)
        if not term.success or kkt > tol:
            status = "converged (acceptable)" if not term.success else status
            term = Termination.ACCEPTABLE
    viol = float(max(0.0, -np.min(c, initial=0.0)))
    if term is Termination.MAX_ITER:  # x is then the step after the last evaluated iterate
        comp, e_dual = np.nan, np.nan
    return SolverResult(x=x, z=z, f=f_val, termination=term, status=status, iterations=it,
                        primal_infeasibility=viol, kkt_error=float(kkt), solver="ipm", mu=float(mu),
                        complementarity=float(comp), dual_residual=float(e_dual))
