"""The solves V3 leaves out (vicopt/designer/run.py).

- V3 keeps its V4 candidate without the b-free and V2 solves where that candidate's objective is
  within run.V3_FLOOR_RTOL of run.objective_floor, the objective's minimum with no condition at
  all. Checked here: the floor against an independent dense least-squares solution, the floor
  below every design the designer returns (V4, V2, V3, V4 with free damping, and the filters'
  outputs) on random-suite problems, and on a continuous problem that V4 follows (r9-014) that
  V3 then runs no b-free or V2 solve there and returns the V4 design, certified, held with its b
  and no worse than the filter.
- run.v2_objective_bound on continuous profiles with damping by ratio: below the objective of
  the V2 candidate as V3 runs it, and V3's result the same with the V2 solve skipped where it
  excludes it as with every candidate solved."""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.conditions import check
from vicopt.designer import design, resolve
from vicopt.designer.axis import objective_value
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from vicopt.profile import Profile
from vicopt.sampled import check_sampled
from suite_util import by_id
from vicopt.conditions import profile_alpha

import vicopt.designer.run as run


def _dense_minimum(target, dt, rho):
    """The same minimum as run._smoothing_minimum, by a dense least-squares solve (x_0 fixed)."""
    N = len(target) - 1
    s = np.sqrt(rho) / dt ** 2
    A, b = np.zeros((2 * (N - 1), N)), np.zeros(2 * (N - 1))  # unknowns x_1 .. x_N
    for i in range(1, N):
        A[i - 1, i - 1], b[i - 1] = 1.0, target[i]
        r = N - 1 + i - 1
        if i >= 2:
            A[r, i - 2] = s
        else:
            b[r] -= s * target[0]
        A[r, i - 1], A[r, i] = -2.0 * s, s
    y = np.linalg.lstsq(A, b, rcond=None)[0]
    x = np.concatenate(([target[0]], y))
    return dt * (np.sum((target[1:N] - x[1:N]) ** 2) + rho * np.sum(((x[2:] - 2 * x[1:-1] + x[:-2]) / dt ** 2) ** 2))


@pytest.mark.parametrize("N, dt, rho", [(5, 0.1, 1e-3), (40, 1e-2, 1e-6), (300, 1e-3, 1e-6), (300, 2.5e-4, 1e-6)])
def test_smoothing_minimum_is_the_least_squares_minimum(N, dt, rho):
    rng = np.random.default_rng(N)
    for target in (rng.normal(size=N + 1), np.where(np.arange(N + 1) > N // 2, 1.0, 0.2)):
        got = run._smoothing_minimum(target, dt, rho)
        assert got == pytest.approx(_dense_minimum(target, dt, rho), rel=1e-9, abs=1e-15)
    assert run._smoothing_minimum(target, dt, 0.0) == 0.0


@pytest.fixture(scope="module")
def problems(tmp_path_factory):
    return by_id(tmp_path_factory.mktemp("floor_csv"), 175,
                 ("r9-002", "r9-011", "r9-014", "r9-018", "r9-054", "r9-074", "r9-174"))


# an end switch, explicit damping, a continuous profile, switches at the first and last samples
@pytest.mark.parametrize("pid", ["r9-002", "r9-011", "r9-014", "r9-018"])
def test_objective_floor_is_below_every_design(problems, pid):
    problem = problem_from_dict(problems[pid])
    t = problem.times()
    desired = problem.desired_profile()
    for extra in ({"storage": "v4"}, {"storage": "v2"}, {"storage": "v3"}, {"storage": "v4", "damping": "free"}):
        opts = resolve(problem, extra)
        res = design(problem, opts)
        for n in problem.axis_names:
            floor = run.objective_floor(problem, n, opts, desired.axes[n])
            assert floor > 0
            for prof in (res.profile, filter_problem(problem, "v4-smooth"), filter_problem(problem, "v2")):
                value = objective_value(problem, Profile(t=t, axes={n: prof.axes[n]}), opts, desired)
                assert floor <= value * (1.0 + 1e-12), (extra, n, floor, value)


def test_v3_keeps_the_v4_candidate_at_the_floor_without_its_other_solves(problems, monkeypatch):
    """r9-014 (continuous, damping by ratio, two axes): V4 follows axis x to 1.2e-5 above the
    floor, axis y 1.2e-2 above it; before the floor, V3 ran the b-free solve on both axes and the
    V2 solve on both. Now both only on y."""
    problem = problem_from_dict(problems["r9-014"])
    opts = resolve(problem, {"storage": "v3"})
    desired = problem.desired_profile()
    runs = []
    inner = run._run

    def spy(problem, storage, *a, **k):
        runs.append((storage, tuple(k.get("only") or problem.axis_names)))
        return inner(problem, storage, *a, **k)

    monkeypatch.setattr(run, "_run", spy)
    v3 = design(problem, opts)
    assert runs == [("v4", ("x", "y")), ("v3", ("y",)), ("v2", ("y",))]
    monkeypatch.undo()
    assert v3.success, v3.detail
    assert check(v3.profile, "v3", alpha=v3.alpha).holds
    assert check_sampled(v3.profile, "v3").holds
    assert v3.ise <= ise(filter_problem(problem, "v4-smooth"), desired)
    v4 = design(problem, resolve(problem, {"storage": "v4"}))
    t = problem.times()
    assert "unconstrained minimum" not in v3.axes["y"].note
    for n in ("x",):
        assert "unconstrained minimum" in v3.axes[n].note
        np.testing.assert_array_equal(v3.profile.axes[n].k, v4.profile.axes[n].k)
        np.testing.assert_array_equal(v3.profile.axes[n].d, v4.profile.axes[n].d)
        value = objective_value(problem, Profile(t=t, axes={n: v3.profile.axes[n]}), opts, desired)
        assert value <= run.objective_floor(problem, n, opts, desired.axes[n]) * (1.0 + run.V3_FLOOR_RTOL)


# r9-054 (x: damping ratio 0.993), r9-074 (y), r9-174 (x; y has explicit damping, bound 0): the
# desired stiffness rises faster than V2's u_{n+1} <= (1 + 2 alpha dt) u_n allows
@pytest.mark.parametrize("pid", ["r9-054", "r9-074", "r9-174"])
def test_v2_bound_on_a_continuous_profile_is_below_the_v2_candidate(problems, pid):
    problem = problem_from_dict(problems[pid])
    opts = resolve(problem, {"storage": "v3"})
    desired = problem.desired_profile()
    alpha = profile_alpha(desired)
    t = problem.times()
    v2, rep2, *_ = run._run(problem, "v2", opts, alpha, run._filter_inits(problem, "v2", False), None, desired)
    ratios = []
    for n in problem.axis_names:
        bound = run.v2_objective_bound(problem, n, opts, alpha, desired.axes[n])
        value = objective_value(problem, Profile(t=t, axes={n: v2.axes[n]}), opts, desired)
        assert 0.0 <= bound <= value, (n, bound, value)
        if problem.axes[n].damping_ratio is None:
            assert bound == 0.0
        ratios.append(bound / value)
    assert max(ratios) > 0.15  # not a trivial bound (0.20, 0.39, 0.84)


def test_skipping_v2_on_a_continuous_profile_keeps_the_v3_result(problems, monkeypatch):
    """r9-174: the bound (0.62) excludes the V2 candidate (objective 0.74) on axis x, whose best
    candidate is the b-free optimum; before the bound, V2 was solved on both axes."""
    problem = problem_from_dict(problems["r9-174"])
    opts = resolve(problem, {"storage": "v3"})
    t = problem.times()
    skipped = design(problem, opts)
    monkeypatch.setattr(run, "v2_objective_bound", lambda *a: 0.0)  # the V2 candidate solved
    full = design(problem, opts)
    for n in problem.axis_names:
        a = objective_value(problem, Profile(t=t, axes={n: skipped.profile.axes[n]}), opts)
        b = objective_value(problem, Profile(t=t, axes={n: full.profile.axes[n]}), opts)
        assert a == pytest.approx(b, rel=1e-12), (n, skipped.axes[n].note, full.axes[n].note)
    assert skipped.iterations < full.iterations
    assert check(skipped.profile, "v3", alpha=skipped.alpha).holds
