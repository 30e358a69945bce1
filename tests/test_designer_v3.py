"""V3's candidate orchestration (vicopt/designer/run.py): the V3 design keeps, per axis, the best
of its V4 candidate (b = d), its V2 candidate (b = alpha m) and its b-free solve. Checked here
on random-suite problems against designs computed independently in the test: the V4 design
without the held conditions (V3 is certified by its own sample conditions, so its V4 candidate
need not carry them), the V2 design, and the checker and the smooth V4 filter."""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.conditions import check, profile_alpha
from vicopt.designer import design, resolve
from vicopt.designer.axis import design_axis, objective_value
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from vicopt.profile import Profile
from suite_util import rp



@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    return rp.suite(tmp_path_factory.mktemp("suite_csv"), count=150)


def _v4_without_held(problem, opts):
    """The V4 design of every axis from the smooth V4 filter, without the held conditions."""
    filt = filter_problem(problem, "v4-smooth")
    desired = problem.desired_profile()
    alpha = profile_alpha(desired)
    axes = {}
    for n, a in filt.axes.items():
        out = design_axis(problem, n, "v4", opts, alpha, (a.k, a.d, None), None, desired=desired.axes[n],
                          held=False)
        axes[n] = type(a)(k=out.k, d=out.d, mass=a.mass)
    return Profile(t=problem.times(), axes=axes)


# r9-012 (end) and r9-141 (explicit damping): V3's result on some axis is its V4 candidate
@pytest.mark.parametrize("i", [12, 141])
def test_v3_is_certified_and_no_worse_than_v4_without_held_conditions_nor_v2(suite, i):
    problem = problem_from_dict(suite[i][1])
    v3 = design(problem, resolve(problem, {"storage": "v3"}))
    assert v3.success, v3.detail
    assert check(v3.profile, "v3", alpha=v3.alpha).holds
    desired = problem.desired_profile()
    assert v3.ise <= ise(filter_problem(problem, "v4-smooth"), desired)
    opts = resolve(problem, {"storage": "v3"})
    t = problem.times()
    v4 = _v4_without_held(problem, opts)
    v2 = design(problem, resolve(problem, {"storage": "v2"}))
    for n in problem.axis_names:
        mine = objective_value(problem, Profile(t=t, axes={n: v3.profile.axes[n]}), opts)
        # per axis: at most the V4 optimum without the held conditions (fails when the V4
        # candidate carries them: its optimum is then a point of a smaller set); the V2 design
        # runs with a smaller alpha and the sampled-data conditions, a point of V3's V2 candidate's set
        assert mine <= objective_value(problem, Profile(t=t, axes={n: v4.axes[n]}), opts) * (1 + 1e-9) + 1e-15
        assert mine <= objective_value(problem, Profile(t=t, axes={n: v2.profile.axes[n]}), opts) * (1 + 1e-6)
        assert np.all(v3.profile.axes[n].extra["b"] > 0)


# r9-000 and r9-010 (steps, damping by ratio): V2 is skipped on some axes, not on all
@pytest.mark.parametrize("i", [0, 10])
def test_v2_bound_is_a_lower_bound_and_skipping_v2_keeps_the_v3_result(suite, i, monkeypatch):
    import vicopt.designer.run as run

    problem = problem_from_dict(suite[i][1])
    opts = resolve(problem, {"storage": "v3"})
    desired = problem.desired_profile()
    alpha = profile_alpha(desired)
    t = problem.times()
    # the V2 candidate as V3 runs it, on every axis
    v2, rep2, *_ = run._run(problem, "v2", opts, alpha, run._filter_inits(problem, "v2", False), None, desired)
    bounds = {n: run.v2_objective_bound(problem, n, opts, alpha, desired.axes[n]) for n in problem.axis_names}
    for n in problem.axis_names:
        value = objective_value(problem, Profile(t=t, axes={n: v2.axes[n]}), opts)
        assert 0.0 <= bounds[n] <= value, (n, bounds[n], value)
    assert max(bounds[n] / objective_value(problem, Profile(t=t, axes={n: v2.axes[n]}), opts)
               for n in problem.axis_names) > 0.5  # not a trivial bound
    skipped = design(problem, opts)
    monkeypatch.setattr(run, "v2_objective_bound", lambda *a: 0.0)  # every candidate solved
    full = design(problem, opts)
    assert any("V2" not in r.note for r in full.axes.values())
    for n in problem.axis_names:
        a = objective_value(problem, Profile(t=t, axes={n: skipped.profile.axes[n]}), opts)
        b = objective_value(problem, Profile(t=t, axes={n: full.profile.axes[n]}), opts)
        assert a == pytest.approx(b, rel=1e-12), (n, skipped.axes[n].note, full.axes[n].note)
    assert skipped.iterations < full.iterations


# r9-087 (end, three axes, damping by ratio): the b-free solve from the V4 optimum with the small
# initial barrier parameter against ipm's default 0.1; r9-067 (end): on one window the warm solve
# does not succeed within axis.V3_WARM_MAX_ITER and is solved again from the default
@pytest.mark.parametrize("i", [87, 67])
def test_warm_b_free_solve_on_a_step_schedule_takes_fewer_iterations_for_the_same_result(suite, monkeypatch, i):
    import vicopt.designer.axis as axis

    problem = problem_from_dict(suite[i][1])
    opts = resolve(problem, {"storage": "v3"})
    warm = design(problem, opts)
    monkeypatch.setattr(axis, "V3_WARM_MU0", 0.1)
    cold = design(problem, opts)
    t = problem.times()
    assert check(warm.profile, "v3", alpha=warm.alpha).holds
    for n in problem.axis_names:
        a = objective_value(problem, Profile(t=t, axes={n: warm.profile.axes[n]}), opts)
        b = objective_value(problem, Profile(t=t, axes={n: cold.profile.axes[n]}), opts)
        assert a == pytest.approx(b, rel=1e-6)
    if i == 87:
        assert warm.iterations < 0.8 * cold.iterations, (warm.iterations, cold.iterations)
    else:  # the cold solve of that window plus at most V3_WARM_MAX_ITER warm iterations per window
        assert warm.iterations < cold.iterations + 2 * axis.V3_WARM_MAX_ITER
