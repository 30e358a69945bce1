"""The solves V3 leaves out (vicopt/designer/run.py).

- V3 keeps its V4 candidate without the b-free and V2 solves where that candidate's objective is
  within run.V3_FLOOR_RTOL of bounds.objective_floor, the objective's minimum with no condition but
  the stiffness box [min kbar, max kbar]. Checked here: the floor without and with the box
  against independent dense (bounded) least-squares solutions, the floor
  below every design the designer returns (V4, V2, V3, V4 with free damping, and the filters'
  outputs) on random-suite problems, and on a continuous problem that V4 follows (r9-014) that
  V3 then runs no b-free or V2 solve there and returns the V4 design, certified, held with its b
  and no worse than the filter; the same on a single step (r9-075), where only the box floor is
  close enough.
- bounds.v2_objective_bound on continuous profiles with damping by ratio: below the objective of
  the V2 candidate as V3 runs it, and V3's result the same with the V2 solve skipped where it
  excludes it as with every candidate solved."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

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

import vicopt.designer.bounds as bounds
import vicopt.designer.run as run


def _dense_minimum(target, dt, rho, box=None):
    """The same minimum as bounds._smoothing_minimum, by a dense least-squares solve (x_0 fixed);
    with ``box`` = (lo, hi) over lo <= x_n <= hi, n >= 1 (scipy's bounded-variable least squares)."""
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
    y = np.linalg.lstsq(A, b, rcond=None)[0] if box is None else lsq_linear(A, b, bounds=box, method="bvls",
                                                                           tol=1e-15).x
    x = np.concatenate(([target[0]], y))
    return dt * (np.sum((target[1:N] - x[1:N]) ** 2) + rho * np.sum(((x[2:] - 2 * x[1:-1] + x[:-2]) / dt ** 2) ** 2))


@pytest.mark.parametrize("N, dt, rho", [(5, 0.1, 1e-3), (40, 1e-2, 1e-6), (300, 1e-3, 1e-6), (300, 2.5e-4, 1e-6)])
def test_smoothing_minimum_is_the_least_squares_minimum(N, dt, rho):
    rng = np.random.default_rng(N)
    for target in (rng.normal(size=N + 1), np.where(np.arange(N + 1) > N // 2, 1.0, 0.2)):
        got = bounds._smoothing_minimum(target, dt, rho)
        assert got == pytest.approx(_dense_minimum(target, dt, rho), rel=1e-9, abs=1e-15)
    assert bounds._smoothing_minimum(target, dt, 0.0) == 0.0


def _box_targets(N, seed):
    """Targets whose box minimum is above the unconstrained one (a rise, a fall, a rise then a
    fall to the bottom, steps at random places and levels), and a random walk and noise (the box
    [min, max] binds or not)."""
    rng = np.random.default_rng(seed)
    n = np.arange(N + 1)
    s1, s2 = sorted(rng.choice(np.arange(3, N - 2), size=2, replace=False))
    levels = rng.uniform(0.0, 1.0, size=3)
    walk = np.cumsum(rng.normal(size=N + 1))
    return [np.where(n >= s1, 1.0, 0.2), np.where(n >= s1, 0.3, 1.3), np.where((n >= s1) & (n < s2), 1.0, 0.0),
            np.select([n < s1, n < s2], levels[:2], levels[2]), walk, rng.normal(size=N + 1)]


@pytest.mark.parametrize("N, dt, rho", [(8, 0.1, 1e-3), (40, 1e-2, 1e-6), (60, 5e-3, 1e-6), (60, 1e-2, 1e-5)])
def test_box_minimum_is_a_tight_lower_bound_of_the_dense_box_minimum(N, dt, rho):
    """bounds._box_smoothing_minimum against scipy's bounded least squares over [min, max] of the
    target and a box narrower than that (the first sample inside): never above it, within 1e-8 of
    it; on the steps the unconstrained minimum (the floor before the box) is 0.5-8 % lower."""
    above = 0
    for seed in range(2):
        for target in _box_targets(N, 100 * N + seed):
            boxes = [(float(np.min(target)), float(np.max(target)))]
            lo, hi = boxes[0]
            boxes.append((min(lo + 0.2 * (hi - lo), target[0]), max(hi - 0.2 * (hi - lo), target[0])))
            for box in boxes:
                exact = _dense_minimum(target, dt, rho, box)
                got = bounds._box_smoothing_minimum(target, dt, rho, *box)
                assert got <= exact * (1.0 + 1e-12) + 1e-15, (box, got, exact)
                assert got >= exact * (1.0 - 1e-8) - 1e-15, (box, got, exact)
                free = bounds._smoothing_minimum(target, dt, rho)
                assert free <= got * (1.0 + 1e-12) + 1e-15
                above += free < exact * (1.0 - 1e-3)
    assert above >= 8, above
    assert bounds._box_smoothing_minimum(np.ones(N + 1), dt, rho, 1.0, 1.0) == pytest.approx(0.0, abs=1e-15)


@pytest.fixture(scope="module")
def problems(tmp_path_factory):
    return by_id(tmp_path_factory.mktemp("floor_csv"), 175,
                 ("r9-002", "r9-011", "r9-014", "r9-018", "r9-054", "r9-074", "r9-075", "r9-174"))


# an end switch, explicit damping, a continuous profile, switches at the first and last samples, a
# single step (where the floor's box binds)
@pytest.mark.parametrize("pid", ["r9-002", "r9-011", "r9-014", "r9-018", "r9-075"])
def test_objective_floor_is_below_every_design(problems, pid):
    problem = problem_from_dict(problems[pid])
    t = problem.times()
    desired = problem.desired_profile()
    for extra in ({"storage": "v4"}, {"storage": "v2"}, {"storage": "v3"}, {"storage": "v4", "damping": "free"}):
        opts = resolve(problem, extra)
        res = design(problem, opts)
        for n in problem.axis_names:
            floor = bounds.objective_floor(problem, n, opts, desired.axes[n])
            assert floor > 0
            for prof in (res.profile, filter_problem(problem, "v4-smooth"), filter_problem(problem, "v2")):
                value = objective_value(problem, Profile(t=t, axes={n: prof.axes[n]}), opts, desired)
                assert floor <= value * (1.0 + 1e-12), (extra, n, floor, value)


def test_v3_keeps_the_v4_candidate_at_the_floor_without_its_other_solves(problems, monkeypatch):
    """r9-014 (continuous, damping by ratio, two axes): V4 follows axis x to 1.2e-5 above the
    floor; axis y is 1.2e-2 above the floor without the stiffness box, within 1e-4 of the floor
    with it. Before the floor, V3 ran the b-free solve on both axes and the V2 solve on both;
    with the floor without the box both only on y; now on neither. With the floor at 0 (every
    candidate solved) the objective is the same to 1e-4 on both axes."""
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
    assert runs == [("v4", ("x", "y"))]
    monkeypatch.setattr(run, "objective_floor", lambda *a: 0.0)
    monkeypatch.setattr(run, "window_floor", lambda *a: 0.0)  # every window solved b-free too
    full = design(problem, opts)
    assert runs[1:] == [("v4", ("x", "y")), ("v3", ("x", "y")), ("v2", ("x", "y"))]
    monkeypatch.undo()
    assert v3.success, v3.detail
    assert check(v3.profile, "v3", alpha=v3.alpha).holds
    assert check_sampled(v3.profile, "v3").holds
    assert v3.ise <= ise(filter_problem(problem, "v4-smooth"), desired)
    v4 = design(problem, resolve(problem, {"storage": "v4"}))
    t = problem.times()
    for n in ("x", "y"):
        assert "no b-free or V2 solve" in v3.axes[n].note
        np.testing.assert_array_equal(v3.profile.axes[n].k, v4.profile.axes[n].k)
        np.testing.assert_array_equal(v3.profile.axes[n].d, v4.profile.axes[n].d)
        value = objective_value(problem, Profile(t=t, axes={n: v3.profile.axes[n]}), opts, desired)
        assert value <= bounds.objective_floor(problem, n, opts, desired.axes[n]) * (1.0 + run.V3_FLOOR_RTOL)
        best = objective_value(problem, Profile(t=t, axes={n: full.profile.axes[n]}), opts, desired)
        assert value <= best * (1.0 + run.V3_FLOOR_RTOL)


def test_v3_keeps_the_v4_candidate_of_a_single_step_at_the_box_floor(problems, monkeypatch):
    """r9-075 (one step, damping by ratio): V4, the b-free V3 optimum and the V2 optimum are the
    same design, 1.8 % above the floor without the box [min kbar, max kbar] (the step's ringing
    leaves it), within 1e-4 of the floor with it: V3 now runs the V4 design only. With the floor
    at 0 (every candidate solved) the result's objective is the same to 1e-4, and the box floor is
    below every candidate solved."""
    problem = problem_from_dict(problems["r9-075"])
    opts = resolve(problem, {"storage": "v3"})
    desired = problem.desired_profile()
    (n,) = problem.axis_names
    floor = bounds.objective_floor(problem, n, opts, desired.axes[n])
    free = bounds._smoothing_minimum(desired.axes[n].k / (np.max(desired.axes[n].k) - np.min(desired.axes[n].k)),
                                  problem.dt, opts.regularisation)
    assert floor > free * 1.01
    runs = []
    inner = run._run

    def spy(problem, storage, *a, **k):
        out = inner(problem, storage, *a, **k)
        runs.append((storage, tuple(k.get("only") or problem.axis_names), out[0]))
        return out

    monkeypatch.setattr(run, "_run", spy)
    v3 = design(problem, opts)
    assert [r[:2] for r in runs] == [("v4", ("x",))]
    assert "no b-free or V2 solve" in v3.axes[n].note
    assert v3.success, v3.detail
    assert check(v3.profile, "v3", alpha=v3.alpha).holds
    assert check_sampled(v3.profile, "v3").holds
    assert v3.ise <= ise(filter_problem(problem, "v4-smooth"), desired)
    value = objective_value(problem, v3.profile, opts, desired)
    assert value <= floor * (1.0 + run.V3_FLOOR_RTOL)
    runs.clear()
    monkeypatch.setattr(run, "objective_floor", lambda *a: 0.0)
    monkeypatch.setattr(run, "window_floor", lambda *a: 0.0)  # every window solved b-free too
    full = design(problem, opts)
    assert [r[:2] for r in runs] == [("v4", ("x",)), ("v3", ("x",)), ("v2", ("x",))]
    for _, _, prof in runs:
        assert floor <= objective_value(problem, prof, opts, desired) * (1.0 + 1e-12)
    assert value == pytest.approx(objective_value(problem, full.profile, opts, desired), rel=run.V3_FLOOR_RTOL)


# r9-054 (x: damping ratio 0.993), r9-074 (y), r9-174 (x; y has explicit damping, whose
# cumulative rate floor is small, 1.2e-7): the desired stiffness rises faster than V2's
# u_{n+1} <= (1 + 2 alpha dt) u_n allows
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
        bound = bounds.v2_objective_bound(problem, n, opts, alpha, desired.axes[n])
        value = objective_value(problem, Profile(t=t, axes={n: v2.axes[n]}), opts, desired)
        assert 0.0 <= bound <= value, (n, bound, value)
        if problem.axes[n].damping_ratio is None:  # the explicit bound (test_designer_v2_explicit_bound.py)
            assert bound > 0.0
        ratios.append(bound / value)
    assert max(ratios) > 0.15  # not a trivial bound (0.20, 0.39, 0.84)


def test_skipping_v2_on_a_continuous_profile_keeps_the_v3_result(problems, monkeypatch):
    """r9-174: the bound (0.62) excludes the V2 candidate (objective 0.74) on axis x, whose best
    candidate is the b-free optimum; before the bound, V2 was solved on both axes."""
    problem = problem_from_dict(problems["r9-174"])
    opts = resolve(problem, {"storage": "v3"})
    t = problem.times()
    skipped = design(problem, opts)
    monkeypatch.setattr(run, "v2_objective_bound", lambda *a, **k: 0.0)  # the V2 candidate solved
    full = design(problem, opts)
    for n in problem.axis_names:
        a = objective_value(problem, Profile(t=t, axes={n: skipped.profile.axes[n]}), opts)
        b = objective_value(problem, Profile(t=t, axes={n: full.profile.axes[n]}), opts)
        assert a == pytest.approx(b, rel=1e-12), (n, skipped.axes[n].note, full.axes[n].note)
    assert skipped.iterations < full.iterations
    assert check(skipped.profile, "v3", alpha=skipped.alpha).holds
