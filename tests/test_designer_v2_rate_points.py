"""The V2 candidate's rate floor answered from V3's other candidates (vicopt/designer/bounds.py,
v2_objective_bound's ``points``): where a candidate's stiffness is a feasible point of the rate
floor's quadratic program (k_0 = kbar_0, the box, k_{n+1} <= lam k_n) with an objective below
the comparison value, that program's minimum, hence the floor, is below it, so the floor is not
computed and the answer (bound < best, the V2 solve runs) is the same.

- bounds._rate_feasible_below against the program's minimum (the rate floor run to the end, and
  an independent BVLS solution): wherever it says "below", the minimum is below.
- r9-092 of the random suite (one step axis with damping by ratio, a fall at the end): its V4 and
  b-free candidates are such points, so V3 computes no rate floor (it did before), and
  the design is the one with the floor computed, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

import vicopt.designer.bounds as bounds
import vicopt.designer.run as run
from vicopt.designer import design, resolve
from vicopt.problem import problem_from_dict
from suite_util import by_id, v3_certified_no_worse
from test_designer_v2_rate_bound import _rate_minimum


class _Opts:
    def __init__(self, rho):
        self.regularisation = rho


@pytest.mark.parametrize("seed", range(6))
def test_a_feasible_point_below_means_the_minimum_is_below(seed):
    rng = np.random.default_rng(seed)
    N, dt, rho = 60, 1e-2, 1e-6 * 10 ** rng.uniform(0, 3)
    lam = 1.0 + 2.0 * rng.uniform(0.5, 5.0) * dt
    levels = rng.uniform(1.0, 20.0, size=4)
    kbar = np.repeat(levels, [10, 15, 20, N + 1 - 45])
    sk = float(np.max(kbar) - np.min(kbar))
    # a feasible point: the desired series with every rise slowed to just below the rate limit
    k = kbar.copy()
    for n in range(N):
        k[n + 1] = min(kbar[n + 1], (1.0 - 1e-9) * lam * k[n])
    assert bounds._rate_feasible_below(kbar, k, dt, _Opts(rho), lam, sk, np.inf)
    target = kbar / sk
    value = dt * bounds._smoothing_value(target, rho / dt ** 4, k[1:] / sk)[0]
    enough = value * (1.0 + 1e-6)
    assert bounds._rate_feasible_below(kbar, k, dt, _Opts(rho), lam, sk, enough)
    assert not bounds._rate_feasible_below(kbar, k, dt, _Opts(rho), lam, sk, value)
    target, lo, hi = bounds._rate_box(kbar, sk)
    assert bounds._rate_box_smoothing_minimum(target, dt, rho, lo, hi, lam) < enough
    assert _rate_minimum(target, dt, rho, lam) <= value * (1.0 + 1e-9)
    # not feasible: a rise faster than lam, a sample outside the box, another first sample
    fast = k.copy()
    n = int(np.flatnonzero(np.diff(kbar) > 0)[0]) if np.any(np.diff(kbar) > 0) else 20
    fast[n + 1] = lam * fast[n] * 1.01
    out = k.copy()
    out[30] = np.max(kbar) * 1.01
    first = k.copy()
    first[0] *= 1.0 + 1e-12
    for bad in (fast, out, first):
        assert not bounds._rate_feasible_below(kbar, bad, dt, _Opts(rho), lam, sk, np.inf)


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    return problem_from_dict(by_id(tmp_path_factory.mktemp("v2_points_csv"), 200, ("r9-092",))["r9-092"])


def test_v3_answers_the_rate_floor_from_its_candidates(problem, monkeypatch):
    opts = resolve(problem, {"storage": "v3"})
    calls = []
    floor = bounds._rate_box_smoothing_minimum

    def counted(*a, **k):
        calls.append(1)
        return floor(*a, **k)

    monkeypatch.setattr(bounds, "_rate_box_smoothing_minimum", counted)
    fast = design(problem, opts)
    n_fast = len(calls)
    calls.clear()
    bound = run.v2_objective_bound
    monkeypatch.setattr(run, "v2_objective_bound", lambda *a, points=(), **k: bound(*a, **k))  # no points
    full = design(problem, opts)
    assert n_fast == 0 and len(calls) >= 1
    v3_certified_no_worse(problem, fast)
    for n in problem.axis_names:
        a, b = fast.profile.axes[n], full.profile.axes[n]
        assert np.array_equal(a.k, b.k) and np.array_equal(a.d, b.d) and np.array_equal(a.extra["b"], b.extra["b"])
        assert fast.axes[n].note == full.axes[n].note
    assert fast.objective_value == full.objective_value
