"""The designer's filter runs in C (vicopt.filters.native) against the Python steppers: the same
doubles on the shipped problems and on problems of every class of the random suite, the same
design, and the Python filter where the C one is unavailable or refuses its input."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import PROBLEMS
from suite_util import rp
import vicopt.filters as filters
from vicopt.designer import design, resolve
from vicopt.filters import filter_problem, native
from vicopt.compile_cache import _compiler
from vicopt.problem import load_problem, problem_from_dict

pytestmark = pytest.mark.skipif(_compiler() is None, reason="no C compiler")


def _same(a, b):
    assert list(a.axes) == list(b.axes)
    for n in a.axes:
        assert np.array_equal(a.axes[n].k, b.axes[n].k) and np.array_equal(a.axes[n].d, b.axes[n].d), n


def _c_used(problem, method):
    """Every axis of ``problem`` filtered by the C library (not the Python fallback)."""
    for n in problem.axes:
        des = problem.desired_axis(n)
        out = native.run_c(method, des.mass, problem.beta, problem.dt, des.k, des.d,
                           problem.alpha() if method == "v2" else 0.0)
        assert out is not None, (problem.name, n, method)


@pytest.mark.parametrize("method", ["v4-smooth", "v2"])
def test_native_filter_bit_identical_on_shipped_problems(method):
    assert native.library() is not None
    for name in ("paper_1d", "three_axis", "sine_24s"):
        problem = load_problem(PROBLEMS / f"{name}.yaml")
        _c_used(problem, method)
        _same(filter_problem(problem, method, native=True), filter_problem(problem, method))


def test_native_filter_bit_identical_on_suite_problems(tmp_path):
    """Every class of the random suite (seeds 9 and 31, the first 20 problems each; all 1,399 axes
    of seeds 9, 31, 73 and 137 agree, docs/designer.md)."""
    for seed in (9, 31):
        for _, data in rp.suite(tmp_path, seed=seed, count=20):
            problem = problem_from_dict(data)
            for method in ("v4-smooth", "v2"):
                _c_used(problem, method)
                _same(filter_problem(problem, method, native=True), filter_problem(problem, method))


def test_python_filter_where_c_is_off_or_refuses(monkeypatch):
    problem = load_problem(PROBLEMS / "paper_1d.yaml")
    des = problem.desired_axis("x")
    assert native.run_c("v4", des.mass, problem.beta, problem.dt, des.k, des.d) is None  # not a C law here
    assert native.run_c("v4-smooth", des.mass, problem.beta, -problem.dt, des.k, des.d) is None  # refused
    k_nan = des.k.copy()
    k_nan[100] = np.nan
    assert native.run_c("v4-smooth", des.mass, problem.beta, problem.dt, k_nan, des.d) is None
    monkeypatch.setenv("VICOPT_FILTER", "python")
    assert native.run_c("v4-smooth", des.mass, problem.beta, problem.dt, des.k, des.d) is None
    _same(filter_problem(problem, "v4-smooth", native=True), filter_problem(problem, "v4-smooth"))


def test_design_with_c_filter_is_the_python_filter_design(monkeypatch):
    """paper_1d's V4 design from the C filter's start: the Python filter is not run, and the design
    is that of the Python filter's start bit for bit."""
    problem = load_problem(PROBLEMS / "paper_1d.yaml")
    calls = []
    make = filters.make_stepper
    monkeypatch.setattr(filters, "make_stepper", lambda *a: calls.append(a) or make(*a))
    fast = design(problem, resolve(problem, {"storage": "v4"}))
    assert calls == []
    monkeypatch.setenv("VICOPT_FILTER", "python")
    plain = design(problem, resolve(problem, {"storage": "v4"}))
    assert len(calls) == 1
    assert fast.iterations == plain.iterations and fast.status == plain.status and fast.ise == plain.ise
    _same(fast.profile, plain.profile)
