"""The bounds V3 compares with a value answer without iterating where an earlier answer decides
(vicopt/designer/bounds.py; run._v3_candidates).

- bounds.objective_floor with a ``bracket`` (run._v3_candidates asks twice per axis, before and
  after the b-free solve): the bracket holds a lower bound and the objective of a point in the
  box (checked against the dense box minimum); the answer (bound >= enough or not) is the one
  without a bracket for every ``enough`` around the minimum, and where the bracket decides it
  no box iteration runs.
- bounds._pivot_minimum with ``enough`` (one rising switch of a step schedule): a bound >=
  enough where the full one is, the full bound where it is below, with fewer evaluations of
  the error parts where it stops early.
"""

from __future__ import annotations

import numpy as np

import vicopt.designer.bounds as bounds
from vicopt.designer import resolve
from vicopt.problem import problem_from_dict
from test_designer_v3_skips import _dense_minimum


def _step_problem():
    return problem_from_dict({"name": "rise", "rate_hz": 200, "duration_s": 3.0, "beta": 10,
                              "axes": {"x": {"mass": 2.0, "stiffness": [[0, 5.0], [1.0, 60.0], [2.0, 20.0]],
                                             "damping_ratio": 0.3}}})


def test_box_bracket_holds_the_dense_box_minimum():
    rng = np.random.default_rng(3)
    N, dt, rho = 60, 1e-2, 1e-5
    n = np.arange(N + 1)
    for target in (np.where(n >= 20, 1.0, 0.2), np.where((n >= 15) & (n < 40), 1.0, 0.0),
                   np.cumsum(rng.normal(size=N + 1))):
        lo, hi = float(target.min()), float(target.max())
        exact = _dense_minimum(target, dt, rho, (lo, hi))
        for enough in (np.inf, 0.5 * exact, 0.99 * exact, 1.01 * exact, 2.0 * exact):
            lower, upper = bounds._box_smoothing_bracket(target, dt, rho, lo, hi, enough)
            assert lower <= exact * (1 + 1e-9) + 1e-15
            assert upper >= exact * (1 - 1e-9) - 1e-15


def test_objective_floor_bracket_gives_the_same_answers(monkeypatch):
    problem = _step_problem()
    opts = resolve(problem, {"storage": "v3"})
    des = problem.desired_profile().axes["x"]
    tight = bounds.objective_floor(problem, "x", opts, des)
    assert tight > 0
    for first in (0.9, 1.05, 1.5):
        bracket = [0.0, np.inf]
        e1 = first * tight
        assert (bounds.objective_floor(problem, "x", opts, des, e1, bracket) >= e1) == (tight >= e1 * (1 - 1e-9))
        assert bracket[0] <= tight * (1 + 1e-9) and bracket[1] >= tight * (1 - 1e-9)
        for rel in (0.5, 0.95, 0.999, 1.001, 1.02, 1.3, 3.0):
            e2 = rel * tight
            plain = bounds.objective_floor(problem, "x", opts, des, e2) >= e2
            assert (bounds.objective_floor(problem, "x", opts, des, e2, list(bracket)) >= e2) == plain
    # where the bracket decides, no box iteration runs
    bracket = [0.0, np.inf]
    bounds.objective_floor(problem, "x", opts, des, 1.5 * tight, bracket)
    assert bracket[1] < 1.5 * tight

    def no_call(*a, **k):
        raise AssertionError("the bracket decides")

    monkeypatch.setattr(bounds, "_box_smoothing_bracket", no_call)
    assert bounds.objective_floor(problem, "x", opts, des, 1.4 * tight, bracket) < 1.4 * tight
    assert bounds.objective_floor(problem, "x", opts, des, 0.5 * bracket[0], bracket) >= 0.5 * bracket[0]


def test_pivot_minimum_stops_at_enough_with_the_same_answer():
    lam, g = 1.01, 0.5
    c, a = 50.0, 5.0
    ga = lam ** np.arange(1.0, 400.0)
    gb = lam ** -np.arange(0.0, 100.0)[::-1]

    def k_of(u):
        r = 0.5 * (np.sqrt(g * g + 4.0 * np.maximum(u, 0.0)) - g)
        return r * r

    calls = []
    inner = bounds._error_parts(c, ga, a, gb, k_of)

    def parts(v):
        calls.append(1)
        return inner(v)

    hi = c + g * np.sqrt(c)
    full = bounds._pivot_minimum(parts, hi)
    n_full = len(calls)
    assert full > 0
    for rel in (0.3, 0.9, 0.999, 1.001, 1.5):
        calls.clear()
        got = bounds._pivot_minimum(parts, hi, enough=rel * full)
        if got >= rel * full:
            assert rel <= 1.0 + 1e-12 and got <= full * (1 + 1e-12)
        else:
            assert got == full
        if rel <= 0.3:
            assert len(calls) < n_full, (len(calls), n_full)
