"""The banded interior point on its own: small NLPs with known solutions, degenerate cases, an
infeasible problem, and the numpy replay of CasADi functions against CasADi's evaluator."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vicopt.designer import ipm, ipopt
from vicopt.designer.nlp import Termination, from_stage_functions, nlpsol_termination, stage_pair
from vicopt.designer import vectorize as ipm_vectorize
from vicopt.designer.vectorize import VectorFunction
from conftest import window_model


def _nlp(f_of, c_of, params, lb, ub, left=(0.0, 0.0), right=(0.0, 0.0), n_par=None):
    """A p = 1 stage NLP: f_of(z, P), c_of(z, P) on the stencil z = (x_{i-1}, x_i, x_{i+1})."""
    z = ca.SX.sym("z", 3)
    P = ca.SX.sym("P", params.shape[0])
    stage, deriv = stage_pair(z, P, f_of(z, P), ca.vertcat(*c_of(z, P)))
    return from_stage_functions(stage, deriv, np.array(left), np.array(right), params, lb, ub)


def _track_with_floor(a, floor, n_bounds=(-10.0, 10.0)):
    """min sum (x_i - a_i)^2 s.t. x_i - floor_i >= 0: x_i = max(a_i, floor_i)."""
    n = len(a)
    params = np.vstack([np.r_[0.0, a, 0.0], np.r_[-1e3, floor, -1e3], np.r_[0.0, np.ones(n), 0.0]])

    def f(z, P):
        return P[2] * (z[1] - P[0]) ** 2

    def c(z, P):
        return [P[2] * (z[1] - P[1]) + (1 - P[2])]  # stages on the fixed neighbours switched off

    return _nlp(f, c, params, np.full(n, n_bounds[0]), np.full(n, n_bounds[1]))


def test_known_solution_with_a_strongly_active_constraint_over_thousands_of_samples():
    n = 5000
    t = np.linspace(0.0, 1.0, n)
    a = np.sin(6 * np.pi * t)
    floor = np.full(n, 0.3)  # active (multiplier > 0) wherever sin < 0.3: ~2,985 samples
    res = ipm.solve(_track_with_floor(a, floor), np.full(n, 1.0))
    assert res.success and res.status == "converged", res.status
    assert np.sum(a < 0.3) > 2900
    assert np.max(np.abs(res.x - np.maximum(a, 0.3))) < 1e-4
    assert res.kkt_error <= 1e-8


def test_degenerate_weakly_active_constraint():
    # the target sits exactly on the constraint over 4,000 samples (zero multiplier, degenerate)
    n = 4000
    a = np.full(n, 0.5)
    res = ipm.solve(_track_with_floor(a, a.copy()), np.full(n, 2.0))
    assert res.success, res.status
    assert np.max(np.abs(res.x - 0.5)) < 1e-4
    assert np.all(res.x >= 0.5 - 1e-12)


def test_coupled_stages_agree_with_ipopt_and_with_the_analytic_rate_limit():
    # track a unit step with |x_{i+1} - x_{i-1}| <= 2 r (central-difference rate limit), x fixed
    # at 0 on the left and at 1 on the right: the optimum ramps through the step at the limit,
    # x_{i+1} - x_{i-1} = 2 r (the even and odd samples are two chains of that slope), over
    # 1 / r samples; IPOPT and the banded IPM must both find it
    n, r = 400, 0.01
    a = np.r_[np.zeros(n // 2), np.ones(n - n // 2)]
    params = np.vstack([np.r_[0.0, a, 1.0], np.r_[0.0, np.ones(n), 0.0]])

    def f(z, P):
        return (z[1] - P[0]) ** 2

    def c(z, P):
        return [2 * r - (z[2] - z[0]), 2 * r + (z[2] - z[0])]

    nlp = _nlp(f, c, params, np.full(n, -1.0), np.full(n, 2.0), left=(0.0, 0.0), right=(1.0, 1.0))
    x0 = np.clip(np.linspace(-0.5, 1.5, n), 0, 1)  # a feasible ramp of slope 1/(n/2) < r
    res = ipm.solve(nlp, x0)
    ref = ipopt.solve(nlp, x0)
    assert res.success and ref.success
    assert np.max(np.abs(res.x - ref.x)) < 1e-5
    ramp = np.flatnonzero((res.x > 1e-3) & (res.x < 1 - 1e-3))
    assert abs(len(ramp) - 1 / r) <= 2  # 100 samples of slope r through the step
    inner = ramp[2:-2]
    assert np.allclose(res.x[inner + 1] - res.x[inner - 1], 2 * r, atol=1e-5)


def test_infeasible_problem_is_detected_and_said():
    # x_i >= 2 but x_i <= 1
    n = 200
    nlp = _track_with_floor(np.zeros(n), np.full(n, 2.0), n_bounds=(0.0, 1.0))
    res = ipm.solve(nlp, np.full(n, 0.5))
    assert not res.success and not res.acceptable
    assert res.termination is Termination.INFEASIBLE, res.status
    assert "infeasible" in res.status  # and the message says so
    assert res.primal_infeasibility > 0.9
    assert res.iterations < 150
    # IPOPT's own verdict on the same problem maps onto the same termination
    ref = ipopt.solve(nlp, np.full(n, 0.5))
    assert ref.termination is Termination.INFEASIBLE and not ref.success, ref.status


@pytest.mark.parametrize("start", [1.0, 0.0])
def test_adaptive_barrier_finds_the_known_solutions(start):
    # Mehrotra's predictor-corrector once feasible (start 1.0: feasible; 0.0: below the floor
    # on half the samples, the l1 phase first): the same solutions as the monotone update, the
    # strongly active floor to the solver's tolerance
    n = 3000
    a = np.sin(6 * np.pi * np.linspace(0.0, 1.0, n))
    mono = ipm.solve(_track_with_floor(a, np.full(n, 0.3)), np.full(n, start))
    res = ipm.solve(_track_with_floor(a, np.full(n, 0.3)), np.full(n, start), barrier="adaptive")
    assert res.success and mono.success, (res.status, mono.status)
    assert np.max(np.abs(res.x - np.maximum(a, 0.3))) < 1e-4 and res.kkt_error <= 1e-8
    assert res.iterations <= mono.iterations
    # the degenerate floor (target on the constraint) and the rate-limited step as well
    deg = ipm.solve(_track_with_floor(np.full(n, 0.5), np.full(n, 0.5)), np.full(n, 2.0), barrier="adaptive")
    assert deg.success and np.max(np.abs(deg.x - 0.5)) < 1e-4 and np.all(deg.x >= 0.5 - 1e-12)


def test_barrier_rule_is_checked():
    with pytest.raises(ValueError, match="barrier"):
        ipm.solve(_track_with_floor(np.zeros(5), np.zeros(5)), np.ones(5), barrier="mehrotra")


def test_terminations_of_nlpsol_statuses():
    assert nlpsol_termination("Solve_Succeeded", True) is Termination.CONVERGED
    assert nlpsol_termination("Solved_To_Acceptable_Level", True) is Termination.ACCEPTABLE
    assert nlpsol_termination("Maximum_Iterations_Exceeded", False) is Termination.MAX_ITER
    assert nlpsol_termination("Invalid_Number_Detected", False) is Termination.ERROR
    # the solver's success flag decides: an unnamed success converged, a named success that the
    # solver flags as failed is an error
    assert nlpsol_termination("", True) is Termination.CONVERGED
    assert nlpsol_termination("Solve_Succeeded", False) is Termination.ERROR
    assert [t for t in Termination if t.success] == [Termination.CONVERGED, Termination.ACCEPTABLE]


# ------------------------------------------------------------------ vectorize vs CasADi
def _casadi_columns(fun, *args):
    """CasADi's own evaluator, column by column."""
    n = args[0].shape[1]
    outs = [[] for _ in range(fun.n_out())]
    for j in range(n):
        res = fun(*[ca.DM(a[:, j]) for a in args])
        res = res if isinstance(res, (list, tuple)) else [res]
        for i, r in enumerate(res):
            outs[i].append(np.asarray(ca.densify(r)).ravel(order="F"))
    return [np.array(o).T for o in outs]


def test_vectorize_matches_casadi_including_nan_operands():
    x = ca.SX.sym("x", 3)
    exprs = [ca.fmin(x[0], x[1]), ca.fmax(x[0], x[1]), ca.fmin(x[1], x[0]), ca.fmax(x[2], x[0]),
             ca.sqrt(ca.fabs(x[0])) + x[1] ** 2, x[0] / (1 + x[2] ** 2), ca.exp(-x[2]) * ca.sin(x[1]),
             ca.tanh(x[0]) - ca.log(1 + x[2] ** 2), x[0] * 2, ca.atan2(x[0], x[1]), -x[1], 1 / (1 + x[0] ** 2),
             x[0] ** 3]
    fun = ca.Function("f", [x], [ca.vertcat(*exprs)])
    rng = np.random.default_rng(3)
    X = rng.normal(size=(3, 50))
    X[0, :8] = np.nan  # NaN in one operand of fmin/fmax
    X[1, 8:12] = np.nan
    got = VectorFunction(fun)(X)[0]
    want = _casadi_columns(fun, X)[0]
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    ok = ~np.isnan(want)
    np.testing.assert_allclose(got[ok], want[ok], rtol=1e-14, atol=1e-15)
    # fmin/fmax ignore the NaN operand, as CasADi does
    assert np.all(np.isfinite(got[0, :12])) and np.all(np.isfinite(got[1, :12]))


def test_vectorize_folds_constants_as_casadi_evaluates_them():
    # constants enter the ufuncs as scalars and operations on constants only are folded when the
    # replay is built: constant outputs, NaN and inf constants, fmin/fmax of a NaN constant
    x = ca.SX.sym("x", 2)
    c2, nan = ca.SX(2.0), ca.SX(np.nan)
    exprs = [ca.sqrt(c2) * x[0], c2 ** 3 + x[1], ca.fmin(nan, x[0]), ca.fmax(x[1], nan), ca.SX(7.5),
             ca.exp(c2) - c2 / x[0], 1.0 / ca.SX(0.0) + x[0] * 0, x[0] - 3.0, ca.fmin(nan, c2) * x[1]]
    fun = ca.Function("f", [x], [ca.vertcat(*exprs)])
    X = np.random.default_rng(5).normal(size=(2, 30))
    X[0, :3] = np.nan
    got = VectorFunction(fun)(X)[0]
    want = _casadi_columns(fun, X)[0]
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    ok = ~np.isnan(want)
    np.testing.assert_allclose(got[ok], want[ok], rtol=1e-14, atol=1e-15)
    assert not any(ins[0] == "const" for ins in VectorFunction(fun).prog)


def test_vectorize_matches_casadi_on_the_designer_stage_derivatives():
    from vicopt.designer.transcription import DampingRule

    for storage, free, held in (("v4", False, False), ("v4", False, True), ("v2", True, False), ("v3", False, False)):
        model = window_model(held, storage=storage, damping=DampingRule(free=free, c=0.0 if free else 1.3))
        stage, deriv, names = model.stage_functions()
        rng = np.random.default_rng(4)
        m = 20
        Z = rng.uniform(0.0, 1.0, size=(3 * model.p, m))
        # stage switches: interior stages, then the last sample's stage (its end conditions), then off
        on, end = np.ones(m), np.zeros(m)
        on[-4:], end[-4:-2] = 0.0, 1.0
        P = np.vstack([rng.uniform(0, 1, m), np.ones(m), rng.uniform(0, 1, m), np.ones(m), on, end])
        lam = rng.uniform(0, 1, size=(len(names), m))
        for fn, args in ((stage, (Z, P)), (deriv, (Z, P, lam))):
            got = VectorFunction(fn)(*args)
            want = _casadi_columns(fn, *args)
            for g, w in zip(got, want, strict=True):
                np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-9 * max(1.0, float(np.max(np.abs(w)))))


def test_vectorize_reads_inputs_in_place_and_never_writes_them():
    # the compiled replay reads input rows where they are (no copy) until their work slot is
    # reused: outputs that are inputs, an input used after its slot's reuse, and the same
    # program with other constants (a cached replay); the input arrays are left as they were
    x = ca.SX.sym("x", 3)
    outs = []
    for c in (2.0, -0.5):
        y = x[0] * c + x[1]
        fun = ca.Function("f", [x], [ca.vertcat(x[2], y, y * x[0] - x[1], x[0], ca.sqrt(ca.fabs(y)) * x[2])])
        X = np.random.default_rng(6).normal(size=(3, 17))
        X0 = X.copy()
        got = VectorFunction(fun)(X)[0]
        np.testing.assert_array_equal(X, X0)
        np.testing.assert_allclose(got, _casadi_columns(fun, X)[0], rtol=1e-14, atol=1e-15)
        np.testing.assert_array_equal(got[0], X0[2])
        outs.append(got)
    assert not np.array_equal(outs[0], outs[1])


def test_vectorize_writes_outputs_in_place_where_their_values_are_computed():
    # an instruction whose value is output writes the output row itself: outputs read again by
    # later instructions (before and after their slot is reused), a value output twice (the
    # symmetric Hessian's pattern), an input and a constant output, and the designer's stage
    # derivatives; the same values as CasADi and no copy of a computed value into its output
    x = ca.SX.sym("x", 3)
    a = x[0] * x[1] + 1.0
    b = ca.sin(a) * x[2]
    fun = ca.Function("f", [x], [ca.vertcat(a, b, a * b - x[0], b, x[1], ca.SX(2.5)), ca.vertcat(b * b, a / b)])
    X = np.random.default_rng(9).normal(size=(3, 19))
    got = VectorFunction(fun)(X)
    for g, w in zip(got, _casadi_columns(fun, X), strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-14, atol=1e-15)
    # the designer's stage derivatives (their values against CasADi: the test above): of the 27
    # outputs only the repeated ones (the Hessian's upper triangle), inputs and constants are copied
    _, deriv, _ = window_model().stage_functions()
    prog = VectorFunction(deriv).prog
    direct = set(ipm_vectorize._direct_outputs(prog).values())
    copied = [ins for k, ins in enumerate(prog) if ins[0] == "out" and k not in direct]
    # (hess_l is output 2, its entry k at (k % 3, k // 3): the upper triangle k = 3, 6, 7)
    assert all(type(ins[1]) is float or (ins[2] == 2 and ins[3] in (3, 6, 7)) for ins in copied), copied
    assert len(direct) >= 20


def test_vectorize_in_chunks_matches_casadi(monkeypatch):
    # inputs longer than CHUNK columns are evaluated in equal chunks (uneven last chunk here), by
    # the numpy replay (the C replay, vicopt.designer.native, takes the whole length at once)
    import vicopt.designer.vectorize as vz

    monkeypatch.setenv("VICOPT_REPLAY", "numpy")
    monkeypatch.setattr(vz, "_PROGRAMS", {})
    stage, deriv, names = window_model().stage_functions()
    rng = np.random.default_rng(8)
    m = 23
    Z = rng.uniform(0.0, 1.0, size=(3, m))
    P = np.vstack([rng.uniform(0, 1, m), np.ones(m), rng.uniform(0, 1, m), np.ones(m), np.ones(m), np.zeros(m)])
    P[4, -1], P[5, -1] = 0.0, 1.0
    lam = rng.uniform(0, 1, size=(len(names), m))
    whole = VectorFunction(deriv)(Z, P, lam)
    monkeypatch.setattr(vz, "CHUNK", 5)
    got = VectorFunction(deriv)(Z, P, lam)
    want = _casadi_columns(deriv, Z, P, lam)
    for g, w, h in zip(got, want, whole, strict=True):
        np.testing.assert_array_equal(g, h)
        np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-9 * max(1.0, float(np.max(np.abs(w)))))


def test_stage_functions_without_the_end_conditions_agree_where_no_stage_is_at_the_end():
    # end=False drops the last period's conditions: the same values and derivatives on every
    # stage whose end parameter is 0, with fewer instructions
    model = window_model()
    full, full_d, names = model.stage_functions()
    short, short_d, names2 = model.stage_functions(end=False)
    assert names2 == names and short_d.n_instructions() < full_d.n_instructions()
    rng = np.random.default_rng(9)
    m = 30
    Z = rng.uniform(0.0, 1.0, size=(3, m))
    on = (rng.uniform(size=m) < 0.8).astype(float)
    P = np.vstack([rng.uniform(0, 1, m), np.ones(m), rng.uniform(0, 1, m), np.ones(m), on, np.zeros(m)])
    lam = rng.uniform(0, 1, size=(len(names), m))
    for a, b, args in ((full, short, (Z, P)), (full_d, short_d, (Z, P, lam))):
        for g, w in zip(VectorFunction(b)(*args), VectorFunction(a)(*args), strict=True):
            np.testing.assert_allclose(g, w, rtol=1e-13, atol=1e-12 * max(1.0, float(np.max(np.abs(w)))))


@pytest.mark.parametrize("mu_min", [1e-9, 1e-8])
def test_converged_result_types_and_kkt(mu_min):
    n = 50
    res = ipm.solve(_track_with_floor(np.linspace(-1, 1, n), np.zeros(n)), np.full(n, 0.5), mu_min=mu_min)
    assert res.solver == "ipm" and res.success and np.isfinite(res.kkt_error)
    assert res.acceptable == (res.status != "converged")


def test_converged_at_the_tolerance_before_mu_reaches_mu_min():
    # the KKT error includes the complementarity max(s z), so kkt <= tol is a solution to the
    # tolerance whatever the barrier parameter: the method stops there, above a tiny mu_min
    n = 2000
    t = np.linspace(0.0, 1.0, n)
    a = np.sin(4 * np.pi * t)
    mus = []
    res = ipm.solve(_track_with_floor(a, np.full(n, -0.2)), np.full(n, 1.0), mu_min=1e-14,
                    progress=lambda it, mu, kkt: mus.append(mu))
    assert res.status == "converged" and res.kkt_error <= 1e-8
    assert mus[-1] > 1e-14
    assert np.max(np.abs(res.x - np.maximum(a, -0.2))) < 1e-4


def nan_derivatives_after(nlp, kkt):
    """``nlp`` whose derivatives turn to NaN once ``seen["kkt"]`` (the smallest KKT error the
    caller's progress callback has recorded) is below ``kkt``; returns (that nlp, seen)."""
    from dataclasses import replace

    seen = {"kkt": np.inf}

    def derivatives(Z, P, lam):
        g, J, H = nlp.derivatives(Z, P, lam)
        if seen["kkt"] < kkt:
            g, J, H = g * np.nan, J * np.nan, H * np.nan
        return g, J, H

    return replace(nlp, derivatives=derivatives), seen


def test_failure_after_an_acceptable_iterate_returns_that_iterate():
    # the derivatives turn to NaN once an iterate has a KKT error below 1e-6 (standing in for a
    # Newton system that rounding ruins near mu_min): the method fails from then on, and must
    # return the best feasible iterate, acceptable, with that iterate's KKT error
    n = 1000
    a = np.linspace(-1.0, 1.0, n)
    nlp = _track_with_floor(a, np.zeros(n))
    broken, seen = nan_derivatives_after(nlp, 1e-6)
    res = ipm.solve(broken, np.full(n, 0.5), mu_min=1e-12,
                    progress=lambda it, mu, kkt: seen.__setitem__("kkt", min(seen["kkt"], kkt)))
    assert res.success and res.acceptable, res.status
    assert res.kkt_error == seen["kkt"] and res.kkt_error < 1e-6
    assert res.primal_infeasibility == 0.0
    assert np.max(np.abs(res.x - np.maximum(a, 0.0))) < 1e-3
    # the same without the NaNs converges (the fault, not the problem, stopped it)
    assert ipm.solve(nlp, np.full(n, 0.5), mu_min=1e-12).status == "converged"


def test_reported_mu_gives_the_barrier_bias_at_a_bound_that_is_the_target():
    # min (x - 1)^2 with x <= 1: the target is the bound (degenerate, zero multiplier). On the
    # central path x = 1 - sqrt(mu / 2) (stationarity of (x - 1)^2 - mu log(1 - x)); an iterate
    # accepted at KKT error e has complementarity 2 (1 - x)^2 <= e: 1 - x lies between the two
    n = 300
    res = ipm.solve(_track_with_floor(np.ones(n), np.full(n, -5.0), n_bounds=(-10.0, 1.0)), np.zeros(n))
    assert res.success and res.mu > 0.0
    gap = 1.0 - res.x
    assert np.all(gap >= 0.7 * np.sqrt(res.mu / 2.0))
    assert np.all(gap <= 1.01 * np.sqrt(max(res.mu, res.kkt_error) / 2.0))


def test_an_edge_off_by_the_barrier_bias_is_settled():
    from vicopt.designer.windows import unsettled_edges

    g = np.r_[np.zeros(100), np.linspace(0.0, 1.0, 100), np.full(800, 1.0 - 5e-4)]  # plateau 5e-4 low
    assert unsettled_edges(g, 0.0, 1.0) == (False, True)
    assert unsettled_edges(g, 0.0, 1.0, bias=3e-4) == (False, False)
    moving = np.r_[g[:-50], np.linspace(1.0 - 5e-4, 1.0 - 5e-3, 50)]  # still moving at the edge
    assert unsettled_edges(moving, 0.0, 1.0, bias=3e-4) == (False, True)


@pytest.mark.parametrize("k_lo, k_hi, target", [(1.0, 9.0, 1.0), (0.0, 4.0, 0.0), (4.0, 9.0, 0.0)])
def test_barrier_bias_in_k_when_the_variable_is_the_normalised_sqrt_k(k_lo, k_hi, target):
    # the designer's damping-ratio variable: s in [0, 1], k = (r_lo + dr s)^2, tracked in
    # g = (k - k_lo) / dk. At a target on a bound, g's offset from it is sqrt(mu / 2w) to first
    # order (between sqrt(mu / 4w) and sqrt(mu / 2w) at k_lo = 0), at most ~sqrt(max(mu, c) / 2w)
    # + r / 2w, c and r the returned iterate's largest complementarity product and dual residual
    # (window_solve._barrier_bias); w = 1 here
    from vicopt.designer.window_solve import _barrier_bias

    n = 300
    r_lo, dr, dk = np.sqrt(k_lo), np.sqrt(k_hi) - np.sqrt(k_lo), k_hi - k_lo
    params = np.vstack([np.r_[0.0, np.full(n, target), 0.0], np.r_[0.0, np.ones(n), 0.0]])

    def f(z, P):
        g = ((r_lo + dr * z[1]) ** 2 - k_lo) / dk
        return P[1] * (g - P[0]) ** 2

    def c(z, P):
        return [1.0 + 0 * z[1]]

    res = ipm.solve(_nlp(f, c, params, np.zeros(n), np.ones(n)), np.full(n, 0.5))
    assert res.success and res.mu > 0.0
    g = ((r_lo + dr * res.x) ** 2 - k_lo) / dk
    gap = np.abs(g - target)
    assert np.all(gap >= 0.5 * np.sqrt(res.mu / 2.0))
    bias = _barrier_bias(res, 1.0)
    assert np.isfinite(res.complementarity) and np.isfinite(res.dual_residual)
    assert bias == pytest.approx(np.sqrt(max(res.mu, res.complementarity) / 2.0) + res.dual_residual / 2.0)
    assert np.all(gap <= 1.05 * bias)


@pytest.mark.parametrize("n, p", [(1, 1), (2, 1), (7, 2), (1, 3), (4, 3), (30, 2)])
def test_layout_scatter_matches_the_dense_assembly(n, p):
    # the strided-slice scatter against a dense matrix assembled entry by entry: stage i is
    # centred on block sample i - 1, its stencil entry a is the variable (i - 2) p + a
    lay = ipm._Layout(n, p)
    rng = np.random.default_rng(n * 10 + p)
    w = 3 * p
    v = rng.normal(size=(w, n + 2))
    H = rng.normal(size=(w, w, n + 2))
    H = H + H.transpose(1, 0, 2)
    vec, A = np.zeros(n * p), np.zeros((n * p, n * p))
    for i in range(n + 2):
        for a in range(w):
            r = (i - 2) * p + a
            if 0 <= r < n * p:
                vec[r] += v[a, i]
                for b in range(w):
                    c = (i - 2) * p + b
                    if 0 <= c < n * p:
                        A[r, c] += H[a, b, i]
    band = lay.scatter_band(H)
    # the lower triangle's rows alone (what the interior point passes) assemble the same band
    np.testing.assert_array_equal(lay.scatter_band([H[a, :a + 1] for a in range(w)]), band)
    ref = np.zeros_like(band)
    for k in range(band.shape[0]):
        ref[k, :max(0, n * p - k)] = np.diagonal(A, -k)
    assert np.allclose(lay.scatter_vec(v), vec, rtol=1e-13, atol=1e-13)
    assert np.allclose(band, ref, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("vals", [[1.0, 2.0], [1.0, 0.0], [-1.0, 3.0], [np.nan, 1.0], [1.0, np.inf], [-np.inf, 1.0],
                                  [np.inf, np.nan], []])
def test_extent_gives_the_positivity_and_finiteness_tests_of_the_constraint_values(vals):
    # the interior point tests c > 0 and c finite from min and max once per point: the same
    # answers as np.all(c > 0) and np.all(np.isfinite(c)) with NaN, infinities and no entries
    c = np.array(vals, float).reshape(1, -1) * np.ones((2, 1))
    ext = ipm._extent(c)
    assert (ext[0] > 0) == bool(np.all(c > 0))
    for f in (1.0, np.nan, np.inf):
        assert ipm._finite(f, ext) == bool(np.isfinite(f) and np.all(np.isfinite(c)))
