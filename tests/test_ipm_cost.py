"""What the interior point's cheaper iterations must keep: the barrier's log sums (taken of
products) equal the sums of the logarithms, also where a product would under- or overflow or a
factor is not positive; the reported objective and violation are those of the returned iterate
(no longer evaluated again at the end); outputs the replay does not zero-fill are all written."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vicopt.designer import ipm
from vicopt.designer.vectorize import VectorFunction

from test_ipm import _casadi_columns, _track_with_floor, nan_derivatives_after


def _plain(xx, ss, lb, ub):
    hl, hu = np.isfinite(lb), np.isfinite(ub)
    return (np.sum(np.log(ss)) + np.sum(np.log(np.where(hl, xx - lb, 1.0)))
            + np.sum(np.log(np.where(hu, ub - xx, 1.0))))


@pytest.mark.parametrize("case", ["typical", "underflow", "overflow", "zero", "negative", "infinite bounds"])
def test_log_sums_are_the_sums_of_the_logarithms(case):
    rng = np.random.default_rng(11)
    n, ms = 400, 5
    ss = 10.0 ** rng.uniform(-6, 4, size=(ms, n + 2))
    lb, ub = np.zeros(n), np.ones(n)
    xx = rng.uniform(1e-9, 1.0 - 1e-9, n)
    if case == "underflow":  # 5 slacks of 1e-60 .. 1e-70: a product below 1e-300
        ss[:, 7] = 1e-60
        ss[2, 7] = 1e-70
    elif case == "overflow":
        ss[:, 9] = 1e70
    elif case == "zero":
        ss[3, 4] = 0.0
    elif case == "negative":
        xx[5] = -0.5
    elif case == "infinite bounds":
        lb[::3], ub[1::4] = -np.inf, np.inf
        xx[::3] = -1e3
    L, U = ipm._selector(np.isfinite(lb)), ipm._selector(np.isfinite(ub))
    with np.errstate(all="ignore"):  # as in ipm.solve
        sums = ipm._log_sums(xx, ss, lb, ub, L, U)
        got, want = float(sum(sums)), float(_plain(xx, ss, lb, ub))
        b = ipm._barrier(sums, 1e-3)
    if case == "zero":
        assert got == want == -np.inf
    elif case == "negative":
        assert np.isnan(got) and np.isnan(want)
    else:
        assert abs(got - want) <= 1e-13 * max(1.0, abs(want)), (got, want)
    assert (np.isnan(b) and np.isnan(want)) or b == pytest.approx(-1e-3 * want, rel=1e-13, abs=1e-300)


def test_the_reported_objective_and_violation_are_those_of_the_returned_iterate():
    # the objective of the last iterate is kept from its line search, not evaluated again: it
    # must be the objective at the returned x, exactly; also for the best earlier iterate that a
    # failure returns (there it is evaluated)
    n = 600
    a = np.sin(np.linspace(0.0, 9.0, n))
    nlp = _track_with_floor(a, np.full(n, 0.2))
    broken, seen = nan_derivatives_after(nlp, 1e-6)
    for problem, kw in ((nlp, {}), (nlp, {"barrier": "adaptive"}), (nlp, {"max_iter": 4}),
                        (broken, {"progress": lambda it, mu, kkt: seen.__setitem__("kkt", min(seen["kkt"], kkt))})):
        res = ipm.solve(problem, np.full(n, 0.9), mu_min=1e-12, **kw)
        f, c = nlp.evaluate(ipm._Layout(n, 1).stencils(res.x, nlp.left, nlp.right), nlp.params)
        assert res.f == float(np.sum(f)), kw
        assert res.primal_infeasibility == float(max(0.0, -np.min(c)))
    assert res.acceptable and res.kkt_error == seen["kkt"]  # the broken run returned its best iterate


def test_vectorize_writes_every_output_nonzero_without_zero_filling():
    # dense outputs with structural and constant zeros, an input passed through, a sparse output:
    # every nonzero is written by the program (the outputs are allocated uninitialised), so the
    # values match CasADi's after the memory held other numbers
    x = ca.SX.sym("x", 3)
    dense = ca.densify(ca.vertcat(x[0] * x[1], ca.SX(1, 1), ca.SX(0.0), x[2], ca.SX(2.5)))
    sparse = ca.SX(4, 1)
    sparse[1] = ca.sin(x[0])
    sparse[3] = x[1] - x[2]
    fun = ca.Function("f", [x], [dense, sparse])
    vf = VectorFunction(fun)
    assert vf._fill is np.empty
    rng = np.random.default_rng(2)
    for m in (31, 31, 7):
        junk = np.full((64, 64), 1e300)  # leave numbers in freed memory
        del junk
        X = rng.normal(size=(3, m))
        got = vf(X)
        want = _casadi_columns(fun, X)
        np.testing.assert_array_equal(got[0][[1, 2]], 0.0)
        np.testing.assert_allclose(got[0], want[0], rtol=1e-14, atol=0.0)
        assert got[1].shape == (2, m)
        np.testing.assert_allclose(got[1], np.vstack([np.sin(X[0]), X[1] - X[2]]), rtol=1e-14, atol=0.0)


@pytest.mark.parametrize("replay", ["numpy", "c"])
def test_vectorize_shares_a_functions_program_but_not_its_work_arrays(monkeypatch, replay):
    # the same CasADi function object gives the same program (read from CasADi once), each
    # VectorFunction its own work arrays; another function object of the same expression is read
    # anew (and agrees); with the numpy replay and with the C interpreter (vicopt.designer.native)
    import vicopt.designer.vectorize as vz

    monkeypatch.setenv("VICOPT_REPLAY", replay)
    monkeypatch.setattr(vz, "_PROGRAMS", {})
    x = ca.SX.sym("x", 2)
    expr = ca.vertcat(x[0] * x[1] + 1.0, ca.fmin(x[0], 0.5) - ca.sqrt(ca.fabs(x[1])))
    fun = ca.Function("f", [x], [expr])
    a, b = VectorFunction(fun), VectorFunction(fun)
    assert a.prog is b.prog and a._replay is b._replay
    other = VectorFunction(ca.Function("f", [x], [expr]))
    assert other.prog is not a.prog
    rng = np.random.default_rng(4)
    X, Y = rng.normal(size=(2, 40)), rng.normal(size=(2, 40))
    ra, rb = a(X)[0], b(Y)[0]
    key = 40 if a._native is None else -1  # -1: the C interpreter's chunk of work rows
    assert (a._native is None) == (replay == "numpy" or vz.native.library(vz.native._VM_SRC) is None)
    assert a._work[key] is not b._work[key]
    np.testing.assert_array_equal(ra, a(X)[0])
    np.testing.assert_array_equal(rb, other(Y)[0])
    np.testing.assert_allclose(ra, _casadi_columns(fun, X)[0], rtol=1e-14, atol=1e-15)
