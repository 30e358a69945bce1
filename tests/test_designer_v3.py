"""V3's candidate orchestration (vicopt/designer/run.py): the V3 design keeps, per axis, the best
of its V4 candidate (b = (1 - eps) d, or d), its V2 candidate (b = alpha m), its b-free solve
(with the held conditions on its own b) and the smooth filter's output, those that hold the
held certificate with their own b first. Checked here on random-suite problems against designs
computed independently in the test: the V4 design (with its held conditions: with
b = (1 - eps) d it is the start of V3's b-free solve), the V2 design, and the checker, the held
check and the smooth V4 filter."""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.conditions import check, profile_alpha
from vicopt.designer import design, resolve
from vicopt.designer.axis import objective_value
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from vicopt.profile import Profile
from vicopt.sampled import check_sampled, held_epsilon
from suite_util import rp



@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    return rp.suite(tmp_path_factory.mktemp("suite_csv"), count=188)


def _holds_v3(t, n, ax, b, alpha):
    """The axis with b holds V3's sample certificate and the held certificate with its own b."""
    one = Profile(t=t, axes={n: type(ax)(k=ax.k, d=ax.d, mass=ax.mass, extra={"b": b})})
    return check(one, "v3", alpha=alpha).holds and check_sampled(one, "v3").holds


# r9-012 (end) and r9-141 (explicit damping): V3's result on some axis was its V4 candidate (b = d)
# before V3's held conditions
@pytest.mark.parametrize("i", [12, 141])
def test_v3_is_certified_held_and_no_worse_than_its_candidates_that_hold_both(suite, i):
    problem = problem_from_dict(suite[i][1])
    v3 = design(problem, resolve(problem, {"storage": "v3"}))
    assert v3.success, v3.detail
    assert check(v3.profile, "v3", alpha=v3.alpha).holds
    held = check_sampled(v3.profile, "v3")
    assert held.holds, [(a.axis, a.min_margin, a.n_violations, a.reason) for a in held.axes]
    desired = problem.desired_profile()
    assert v3.ise <= ise(filter_problem(problem, "v4-smooth"), desired)
    opts = resolve(problem, {"storage": "v3"})
    t = problem.times()
    v4 = design(problem, resolve(problem, {"storage": "v4"})).profile
    v2 = design(problem, resolve(problem, {"storage": "v2"}))
    for n in problem.axis_names:
        mine = objective_value(problem, Profile(t=t, axes={n: v3.profile.axes[n]}), opts)
        a4, a2 = v4.axes[n], v2.profile.axes[n]
        # per axis: at most the V4 design, with the held storage's b = (1 - eps) d, and the V2
        # design, with b = alpha m, where these hold both certificates (V3's candidates then
        # contain the first and V3's feasible set the second)
        b4 = (1.0 - held_epsilon(a4.k, a4.d, a4.mass, problem.dt)) * a4.d
        if _holds_v3(t, n, a4, b4, v3.alpha):
            assert mine <= objective_value(problem, Profile(t=t, axes={n: a4}), opts) * (1 + 1e-9) + 1e-15
        if _holds_v3(t, n, a2, np.full_like(a2.d, v2.alpha * a2.mass), v3.alpha):
            assert mine <= objective_value(problem, Profile(t=t, axes={n: a2}), opts) * (1 + 1e-6)
        assert np.all(v3.profile.axes[n].extra["b"] > 0)
        assert np.all(v3.profile.axes[n].extra["b"] <= v3.profile.axes[n].d)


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
    monkeypatch.setattr(run, "v2_objective_bound", lambda *a, **k: 0.0)  # every candidate solved
    full = design(problem, opts)
    assert any("V2" not in r.note for r in full.axes.values())
    for n in problem.axis_names:
        a = objective_value(problem, Profile(t=t, axes={n: skipped.profile.axes[n]}), opts)
        b = objective_value(problem, Profile(t=t, axes={n: full.profile.axes[n]}), opts)
        assert a == pytest.approx(b, rel=1e-12), (n, skipped.axes[n].note, full.axes[n].note)
    assert skipped.iterations < full.iterations


# r9-087 (end, three axes, damping by ratio): the b-free solve from the V4 optimum with the small
# initial barrier parameter against ipm's default 0.1; r9-067 (end): on one window the warm solve
# does not succeed within window_solve.V3_WARM_MAX_ITER and is solved again from the default
@pytest.mark.parametrize("i", [87, 67])
def test_warm_b_free_solve_on_a_step_schedule_takes_fewer_iterations_for_the_same_result(suite, monkeypatch, i):
    import vicopt.designer.window_solve as window_solve
    from vicopt.designer import ipm

    # the iterations of the b-free solves (V3's windows have the variable b: p = 2 with coupled
    # damping), apart from the V4 and V2 candidates', which are the same in both designs
    solve, b_free = ipm.solve, []

    def counting(nlp, x0, **kw):
        res = solve(nlp, x0, **kw)
        if nlp.p == 2:
            b_free.append(res.iterations)
        return res

    monkeypatch.setattr(ipm, "solve", counting)
    problem = problem_from_dict(suite[i][1])
    opts = resolve(problem, {"storage": "v3"})
    warm = design(problem, opts)
    warm_b, b_free[:] = sum(b_free), []
    monkeypatch.setattr(window_solve, "V3_WARM_MU0", 0.1)
    cold = design(problem, opts)
    cold_b = sum(b_free)
    t = problem.times()
    assert check(warm.profile, "v3", alpha=warm.alpha).holds
    for n in problem.axis_names:
        a = objective_value(problem, Profile(t=t, axes={n: warm.profile.axes[n]}), opts)
        b = objective_value(problem, Profile(t=t, axes={n: cold.profile.axes[n]}), opts)
        if i == 87:
            assert a == pytest.approx(b, rel=1e-6)
        else:  # on one window neither the warm nor the default solve succeeds (iteration limits at
            # mu 1.5e-4): the better feasible iterate is kept, here the warm one's
            assert a <= b * (1 + 1e-6)
    if i == 87:
        # 113 against 135 since V3 imposes the held conditions on its b (119 against 237 before)
        assert warm_b < 0.9 * cold_b, (warm_b, cold_b)
    else:  # the cold solve of that window plus at most V3_WARM_MAX_ITER warm iterations per window
        assert warm.iterations < cold.iterations + 2 * window_solve.V3_WARM_MAX_ITER


def test_b_is_at_most_d_at_every_sample_the_last_included(suite):
    """r9-187 (end): a window runs into the last sample N, where V3's (26) was no design
    condition and the check of the interior samples did not see b_N - d_N = 0.0155 N s/m; (26)
    is now checked at every sample and imposed at N."""
    problem = problem_from_dict(suite[187][1])
    v3 = design(problem, resolve(problem, {"storage": "v3"}))
    assert v3.success, v3.detail
    cert = check(v3.profile, "v3", alpha=v3.alpha)
    assert cert.holds
    assert all(len(m.t) == len(v3.profile.t) for m in cert.margins if m.condition in ("(26)", "b>0"))
    for ax in v3.profile.axes.values():
        assert np.all(ax.extra["b"] <= ax.d)
