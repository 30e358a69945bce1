"""The rate floor of V3's V2 candidate (vicopt/designer/bounds.py, v2_objective_bound).

- bounds._rate_box_smoothing_minimum against an independent solution of the same quadratic
  program: with w_n = x_n / lam^n the rate conditions x_{n+1} <= lam x_n are w non-increasing,
  w_n = x_0 - sum_{j<n} e_j with e >= 0, a bounded-variable least-squares problem in e (scipy's
  BVLS); and, with lam so large that no rate binds, against the box minimum.
- On r9-195 of the random suite (two step axes with damping by ratio), the bound is below the V2
  candidate's objective and above the b-free optimum's (the V3 result) on both axes, so V3 runs no V2 solve (the
  pivot bound alone, 1.8e-6 and 1.5e-6, did not exclude it; this fails on main 7f5f9bd), and
  the V3 result is the one with the V2 candidate solved, certified, held with its b and no worse
  than the filter.
"""

from __future__ import annotations

import numpy as np
import pytest

import vicopt.designer.bounds as bounds
import vicopt.designer.run as run
from vicopt.conditions import profile_alpha
from vicopt.designer import design, resolve
from vicopt.designer.axis import objective_value
from vicopt.problem import problem_from_dict
from vicopt.profile import Profile
from vicopt.sampled import check_sampled
from smoothing_util import bvls_smoothing_minimum
from suite_util import by_id, v3_certified_no_worse


def _rate_minimum(target, dt, rho, lam):
    """min over x (x_0 = target_0) of dt sum_{n=1}^{N-1} [(target_n - x_n)^2 + rho (second
    difference / dt^2)^2] subject to x_{n+1} <= lam x_n only, by BVLS in the increments e >= 0."""
    N = len(target) - 1
    n = np.arange(N + 1)
    x0 = lam ** n * target[0]
    L = np.where(np.arange(N)[None, :] < n[:, None], lam ** n[:, None], 0.0)  # x = x0 - L e
    return bvls_smoothing_minimum(target, dt, rho, x0, L)


@pytest.mark.parametrize("N, dt, rho, rate", [(40, 1e-2, 1e-6, 2.0), (80, 1e-3, 1e-6, 30.0),
                                              (70, 2.5e-4, 1e-6, 150.0), (80, 1e-2, 1e-3, 2.0)])
def test_rate_box_minimum_is_the_quadratic_programs_minimum(N, dt, rho, rate):
    rng = np.random.default_rng(N)
    lam = 1.0 + rate * dt
    i = np.arange(N + 1)
    walk = np.abs(0.5 + 0.05 * np.cumsum(rng.normal(size=N + 1))) + 0.1
    for target, binds in ((np.where(i > N // 3, 1.0, 0.2), True), (walk, False),
                          (np.where((i > N // 4) & (i < 3 * N // 4), 1.0, 0.3), False)):
        ref = _rate_minimum(target, dt, rho, lam)
        # a box that does not bind: the rate conditions alone
        got = bounds._rate_box_smoothing_minimum(target, dt, rho, float(target.min()) - 10.0,
                                                 float(target.max()) + 10.0, lam)
        assert got <= ref * (1.0 + 1e-10)
        assert got >= ref * (1.0 - 1e-4)
        if binds:  # a rise faster than the rates allow
            assert got > bounds._smoothing_minimum(target, dt, rho) * (1.0 + 1e-3)
        # rates that do not bind: the box minimum
        lo, hi = float(np.quantile(target, 0.2)), float(np.quantile(target, 0.8))
        target = np.clip(target, lo, hi)
        target[1:] = np.where(i[1:] % 7 == 0, hi + 0.3, target[1:])
        box = bounds._box_smoothing_minimum(target, dt, rho, lo, hi)
        assert bounds._rate_box_smoothing_minimum(target, dt, rho, lo, hi, 1e6) == pytest.approx(box, rel=1e-6)


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    return problem_from_dict(by_id(tmp_path_factory.mktemp("v2_rate_csv"), 200, ("r9-195",))["r9-195"])


def test_the_rate_floor_excludes_the_v2_candidate(problem, monkeypatch):
    opts = resolve(problem, {"storage": "v3"})
    desired = problem.desired_profile()
    alpha = profile_alpha(desired)
    t = problem.times()
    runs = []
    inner = run._run

    def spy(problem, storage, *a, **k):
        out = inner(problem, storage, *a, **k)
        runs.append((storage, out[0]))
        return out

    monkeypatch.setattr(run, "_run", spy)
    skipped = design(problem, opts)
    assert [s for s, _ in runs] == ["v4", "v3"]  # no V2 solve
    v3_certified_no_worse(problem, skipped)
    assert check_sampled(skipped.profile, "v3").holds
    runs.clear()
    monkeypatch.setattr(run, "v2_objective_bound", lambda *a, **k: 0.0)  # the V2 candidate solved
    full = design(problem, opts)
    assert [s for s, _ in runs] == ["v4", "v3", "v2"]
    v2 = runs[2][1]
    for n in problem.axis_names:
        bound = bounds.v2_objective_bound(problem, n, opts, alpha, desired.axes[n])
        value2 = objective_value(problem, Profile(t=t, axes={n: v2.axes[n]}), opts, desired)
        a = objective_value(problem, Profile(t=t, axes={n: skipped.profile.axes[n]}), opts, desired)
        b = objective_value(problem, Profile(t=t, axes={n: full.profile.axes[n]}), opts, desired)
        assert a < bound <= value2, (n, a, bound, value2)
        assert "V3 optimum (b free" in skipped.axes[n].note
        assert a == pytest.approx(b, rel=1e-12), (n, skipped.axes[n].note, full.axes[n].note)
    assert skipped.iterations < full.iterations
