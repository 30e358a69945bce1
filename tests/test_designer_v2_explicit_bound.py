"""V3's V2-candidate bound with explicit damping (vicopt/designer/bounds.py, v2_objective_bound).

- bounds._cumulative_rate_minimum against an independent solution of the same quadratic program:
  with the slacks e_n = h + c sum_{j<n} x_j - x_n >= 0, x is affine in e (x_n = h + c sum_{j<n}
  x_j - e_n, solved forward), a bounded-variable least-squares problem in e (scipy's BVLS); the
  box is left wide (it does not bind), as in tests/test_designer_v2_rate_bound.py.
- On explicit-damping problems of the random suite: the bound is below the objective of the V2
  candidate as V3 runs it (solved here on every axis, as main did before this bound) on every
  axis; on r9-111 (a 5 x V3 / V4 problem) it is above the best other candidate's objective, so
  V3 runs no V2 solve (this fails on main 797511b, whose bound is 0 with explicit damping), and
  the V3 result is the same as with the V2 candidate solved, certified and no worse than the
  filter.
"""

from __future__ import annotations

import numpy as np
import pytest

import vicopt.designer.bounds as bounds
import vicopt.designer.run as run
from vicopt.designer import design, resolve
from vicopt.designer.axis import objective_value
from vicopt.problem import problem_from_dict
from vicopt.profile import Profile
from smoothing_util import bvls_smoothing_minimum
from suite_util import by_id, v3_certified_no_worse


def _cumulative_minimum(target, dt, rho, c, h):
    """min over x (x_0 = target_0) of dt sum_{n=1}^{N-1} [(target_n - x_n)^2 + rho (second
    difference / dt^2)^2] subject to x_n <= h + c sum_{1 <= j < n} x_j only, by BVLS in the
    slacks e >= 0 (x = x0 - G e)."""
    N = len(target) - 1
    x0 = np.zeros(N + 1)
    G = np.zeros((N + 1, N))  # x_n = x0_n - G[n] e, n = 1 .. N (e_n at column n - 1)
    x0[0] = target[0]
    for n in range(1, N + 1):
        x0[n] = h + c * np.sum(x0[1:n])
        G[n] = c * np.sum(G[1:n], axis=0)
        G[n, n - 1] += 1.0
    return bvls_smoothing_minimum(target, dt, rho, x0, G)


@pytest.mark.parametrize("N, dt, rho, rate", [(40, 1e-2, 1e-6, 2.0), (80, 1e-3, 1e-6, 30.0),
                                              (70, 2.5e-4, 1e-6, 150.0), (80, 1e-2, 1e-3, 2.0)])
def test_cumulative_rate_minimum_is_the_quadratic_programs_minimum(N, dt, rho, rate):
    rng = np.random.default_rng(N)
    c = rate * dt
    i = np.arange(N + 1)
    walk = np.abs(0.5 + 0.05 * np.cumsum(rng.normal(size=N + 1))) + 0.1
    for target, h, binds in ((np.where(i > N // 3, 1.0, 0.2), 0.2 * (1 + c), True), (walk, 2.0, False),
                             (np.where((i > N // 4) & (i < 3 * N // 4), 1.0, 0.3), 0.3 * (1 + c) + 0.05, False)):
        ref = _cumulative_minimum(target, dt, rho, c, h)
        got = bounds._cumulative_rate_minimum(target, dt, rho, float(target.min()) - 10.0,
                                              float(target.max()) + 10.0, c, h)
        assert got <= ref * (1.0 + 1e-10) + 1e-300
        assert got >= ref * (1.0 - 1e-4)
        if binds:  # a rise faster than the cumulative rate allows
            assert got > bounds._smoothing_minimum(target, dt, rho) * (1.0 + 1e-3)
        # stopping at ``enough``: a bound below it is still a bound, one at it answers the question
        part = bounds._cumulative_rate_minimum(target, dt, rho, float(target.min()) - 10.0,
                                               float(target.max()) + 10.0, c, h, enough=0.5 * ref)
        assert part <= ref * (1.0 + 1e-10) + 1e-300
        if ref > 0:
            assert part >= 0.5 * ref or not binds


def _v2_objectives(problem, opts, monkeypatch):
    """The V3 design with the V2 candidate solved on every axis that asks for it (the bound
    replaced by 0), the V2 candidate's objective per axis and the best other candidate's
    ``enough`` per axis (what run compares the bound with)."""
    t, desired = problem.times(), problem.desired_profile()
    runs, asked = [], {}
    inner_run = run._run

    def spy(problem, storage, *a, **k):
        out = inner_run(problem, storage, *a, **k)
        runs.append((storage, out[0]))
        return out

    def zero(problem, name, opts, alpha, des, enough=np.inf, points=()):
        asked[name] = (enough, alpha)
        return 0.0

    with monkeypatch.context() as m:
        m.setattr(run, "_run", spy)
        m.setattr(run, "v2_objective_bound", zero)
        full = design(problem, opts)
    v2 = [p for s, p in runs if s == "v2"]
    values = {}
    if v2:
        for n in asked:
            values[n] = objective_value(problem, Profile(t=t, axes={n: v2[0].axes[n]}), opts, desired)
    return full, values, asked


@pytest.mark.parametrize("seed, pid", [(9, "r9-086"), (73, "r73-196"), (31, "r31-181")])
def test_the_explicit_bound_is_below_the_v2_candidate(seed, pid, tmp_path, monkeypatch):
    # axes whose V2 candidate is within 0.2-2 % of the best other candidate (r9-086 z, r73-196
    # x, r31-181 z): where the bound is tight, below the V2 objective all the same
    problem = problem_from_dict(by_id(tmp_path, 200, (pid,), seed=seed)[pid])
    assert any(a.damping_ratio is None for a in problem.axes.values())
    opts = resolve(problem, {"storage": "v3"})
    desired = problem.desired_profile()
    _, values, asked = _v2_objectives(problem, opts, monkeypatch)
    assert values
    for n, value in values.items():
        alpha = asked[n][1]
        bound = bounds.v2_objective_bound(problem, n, opts, alpha, desired.axes[n])
        assert 0.0 < bound <= value, (n, bound, value)
        # the bound is not a trivial one: above the objective's floor with no condition
        assert bound >= bounds.objective_floor(problem, n, opts, desired.axes[n]) * (1.0 - 1e-6)


def test_the_explicit_bound_excludes_the_v2_candidate(tmp_path, monkeypatch):
    problem = problem_from_dict(by_id(tmp_path, 200, ("r9-111",))["r9-111"])
    opts = resolve(problem, {"storage": "v3"})
    t, desired = problem.times(), problem.desired_profile()
    full, values, asked = _v2_objectives(problem, opts, monkeypatch)
    assert values
    for n, value in values.items():
        enough, alpha = asked[n]
        bound = bounds.v2_objective_bound(problem, n, opts, alpha, desired.axes[n])
        assert enough <= bound <= value, (n, enough, bound, value)  # 0 on main: never above enough
    runs = []
    inner = run._run

    def spy(problem, storage, *a, **k):
        out = inner(problem, storage, *a, **k)
        runs.append(storage)
        return out

    monkeypatch.setattr(run, "_run", spy)
    skipped = design(problem, opts)
    assert "v2" not in runs
    v3_certified_no_worse(problem, skipped)
    for n in problem.axis_names:
        a = objective_value(problem, Profile(t=t, axes={n: skipped.profile.axes[n]}), opts, desired)
        b = objective_value(problem, Profile(t=t, axes={n: full.profile.axes[n]}), opts, desired)
        assert a == b, (n, skipped.axes[n].note, full.axes[n].note)
        assert np.array_equal(skipped.profile.axes[n].k, full.profile.axes[n].k)
    assert skipped.iterations < full.iterations


def test_a_feasible_candidate_answers_without_the_program():
    # a point of the program below ``enough`` means the bound cannot reach it (weak duality the
    # other way round): _cumulative_feasible_below accepts it, and rejects a point that breaks
    # the cumulative rate
    class _Opts:
        regularisation = 1e-6
        d_min = None

    N, dt, alpha, m = 400, 1e-3, 5.0, 2.0
    i = np.arange(N + 1)
    kbar = np.where(i > N // 2, 400.0, 100.0)
    dbar = np.where(i > N // 2, 30.0, 15.0)
    sk = bounds.objective_span(kbar)
    slow = np.minimum(kbar, 100.0 + np.maximum(i - N // 4, 0) * 1.0)  # a slow ramp, within the rate
    assert bounds._cumulative_feasible_below(kbar, dbar, slow, dt, _Opts, alpha, m, sk, np.inf)
    assert not bounds._cumulative_feasible_below(kbar, dbar, kbar, dt, _Opts, alpha, m, sk, np.inf)  # the step
    target, lo, hi = bounds._rate_box(kbar, sk)
    h = (kbar[0] * (1 + 2 * alpha * dt) + alpha * dbar[0]
         - alpha * bounds._explicit_damping_floor(dbar, _Opts, alpha, m)) / sk
    floor = bounds._cumulative_rate_minimum(target, dt, _Opts.regularisation, lo, hi, 2 * alpha * dt, h)
    value = dt * bounds._smoothing_value(target, _Opts.regularisation / dt ** 4, slow[1:] / sk)[0]
    assert floor <= value
    assert not bounds._cumulative_feasible_below(kbar, dbar, slow, dt, _Opts, alpha, m, sk, value)
