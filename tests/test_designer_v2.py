"""V2 designs never track worse than filter (19) (issue 9, deliverable 4), and the feasible point
they start from (docs/designer.md, "What never worse means for V2").

The two random-suite problems on which the V2 design tracked worse than filter (19) before
(r9-074, r9-174: continuous profiles with damping-ratio axes, where the coupled design's d is
tied to k and filter (19)'s d is not) are designed, certified (the sample certificate and the
sampled-data check with the design's alpha) and no worse. The start filter's per-period
conditions are checked on random profiles against (13) written out here.
"""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.conditions import check
from vicopt.designer import design, resolve
from vicopt.designer.certify import single, v2_best_lead, v2_start_axis, v2_start_profile
from vicopt.designer.storages import SAMPLED_ALPHA, SAMPLED_MARGIN
from vicopt.filters import filter_problem
from vicopt.filters.paper import MultiLevelFilter, run
from vicopt.metrics import ise
from vicopt.problem import Problem, problem_from_dict
from vicopt.profile import Profile
from vicopt.sampled import check_sampled
from suite_util import by_id


WORSE_BEFORE = ("r9-074", "r9-174")  # ISE 0.617 s against 0.554 s, 0.739 s against 0.727 s before


@pytest.fixture(scope="module")
def suite_problems(tmp_path_factory):
    return by_id(tmp_path_factory.mktemp("suite_csv"), 175, WORSE_BEFORE)


@pytest.mark.parametrize("name", WORSE_BEFORE)
def test_v2_design_is_certified_and_no_worse_than_filter_19(suite_problems, name):
    problem = problem_from_dict(suite_problems[name])
    res = design(problem, resolve(problem, {"storage": "v2"}))
    assert res.success, res.detail
    assert res.alpha == pytest.approx(problem.alpha() * (1 - SAMPLED_ALPHA), rel=1e-12)
    assert check(res.profile, "v2", alpha=res.alpha).holds
    assert check_sampled(res.profile, "v2", alpha=res.alpha).holds
    desired = problem.desired_profile()
    e_filter = ise(filter_problem(problem, "v2"), desired)
    assert res.ise == pytest.approx(ise(res.profile, desired), rel=1e-12)
    assert res.ise <= e_filter, (res.ise, e_filter)
    # the axis that tracked worse is designed (with free damping), not a copy of a filter's output
    assert res.status.value in ("converged", "acceptable")
    assert any("free damping" in a.note for a in res.axes.values())


def _random_problem(seed: int) -> Problem:
    rng = np.random.default_rng(seed)
    rate, n = 500.0, 1500
    t = np.arange(n + 1) / rate
    k = 50 + 40 * np.sin(2 * np.pi * t / rng.uniform(0.5, 2.0)) + 20 * rng.uniform(-1, 1) * np.cos(7 * t)
    k[rng.integers(100, n, 4)] += rng.uniform(-30, 80, 4)  # a few jumps
    k = np.maximum(k, 5.0)
    # damping moving against the stiffness in places (not a function of k)
    d = 8 + 3 * np.cos(2 * np.pi * t / rng.uniform(0.3, 1.0)) + 0.05 * k
    return Problem.from_arrays("rand", rate, float(rng.uniform(5, 50)),
                               {"x": {"mass": float(rng.uniform(1, 5)), "stiffness": k, "damping": d}})


@pytest.mark.parametrize("seed, lead", [(0, 0), (1, 0), (2, 7), (3, 64)])
def test_start_filter_holds_the_per_period_conditions_of_the_v2_design(seed, lead):
    """Every period n -> n+1 of the start (its input ``lead`` samples ahead): (13) with forward
    differences at both of its samples, 2 alpha (1 - mu) k_j >= dk/dt + alpha dd/dt (j = n, n+1),
    and dd/dt <= 2 (1 - mu) min(k_n, k_n+1), with the design's alpha and mu = SAMPLED_MARGIN;
    hence the checker's V2 with that alpha."""
    problem = _random_problem(seed)
    alpha = problem.alpha() * (1 - SAMPLED_ALPHA)
    if lead == 0:
        prof = v2_start_profile(problem, alpha)
    else:
        prof = Profile(t=problem.times(), axes={"x": v2_start_axis(problem, "x", alpha, lead)})
    a = prof.axes["x"]
    assert a.k[0] == problem.desired_axis("x").k[0]
    dt, q = problem.dt, 1 - SAMPLED_MARGIN
    r = np.diff(a.k) / dt + alpha * np.diff(a.d) / dt
    lo = np.minimum(a.k[:-1], a.k[1:])
    assert np.all(r <= 2 * alpha * q * lo + 1e-9 * np.max(a.k))
    assert np.all(np.diff(a.d) / dt <= 2 * q * lo + 1e-9 * np.max(a.k))
    assert np.min(a.d) >= alpha * a.mass
    assert check(prof, "v2", alpha=alpha).holds
    # it moves: not a constant profile that holds trivially
    assert np.ptp(a.k) > 0.5 * np.ptp(problem.desired_axis("x").k)


def test_margin_zero_is_filter_19_bit_for_bit():
    problem = _random_problem(7)
    des = problem.desired_axis("x")
    a = MultiLevelFilter("v2", des.mass, problem.beta, problem.dt, des.k[0], des.d[0], alpha=problem.alpha())
    b = MultiLevelFilter("v2", des.mass, problem.beta, problem.dt, des.k[0], des.d[0], alpha=problem.alpha(),
                         margin=0.0)
    ka, da = run(a, des.k, des.d)
    kb, db = run(b, des.k, des.d)
    f = filter_problem(problem, "v2").axes["x"]
    assert np.array_equal(ka, kb) and np.array_equal(da, db) and np.array_equal(ka, f.k)


def test_start_tracks_within_two_percent_of_filter_19(suite_problems):
    """The price of the margin: filter (19) with the design's alpha and per-period margin tracks
    about 1 % worse than filter (19) on the problems above (the design then improves on it)."""
    for name in WORSE_BEFORE:
        problem = problem_from_dict(suite_problems[name])
        alpha = problem.alpha() * (1 - SAMPLED_ALPHA)
        desired = problem.desired_profile()
        e19 = ise(filter_problem(problem, "v2"), desired)
        e_start = ise(v2_start_profile(problem, alpha), desired)
        assert e19 < e_start <= 1.02 * e19, (name, e19, e_start)
        # with its input a few samples ahead it tracks better than filter (19) on every axis
        t = problem.times()
        for n in problem.axis_names:
            des = single(t, n, desired.axes[n])
            ax, lead = v2_best_lead(problem, n, alpha)
            e19_axis = ise(single(t, n, filter_problem(problem, "v2").axes[n]), des)
            assert lead > 0 and ise(single(t, n, ax), des) < e19_axis, (name, n, lead)


SAMPLED_BEFORE = ("r9-013", "r9-018")  # edge-ulp at 100 Hz, edge-first-last: failed the sampled check before


@pytest.fixture(scope="module")
def sampled_problems(tmp_path_factory):
    return by_id(tmp_path_factory.mktemp("suite_csv_sampled"), 19, SAMPLED_BEFORE)


@pytest.mark.parametrize("name", SAMPLED_BEFORE)
def test_v2_design_that_failed_the_sampled_check_is_redesigned_with_a_smaller_alpha(sampled_problems, name):
    """With alpha SAMPLED_ALPHA below min d / max m these designs fail the sampled V2 check in the
    first periods of a rise from the lowest level; the retry designs with alpha 1e-2 below and
    passes it, certified and no worse than filter (19)."""
    problem = problem_from_dict(sampled_problems[name])
    alpha0 = problem.alpha() * (1 - SAMPLED_ALPHA)
    res = design(problem, resolve(problem, {"storage": "v2"}))
    assert res.success, res.detail
    assert res.alpha < alpha0
    assert check(res.profile, "v2", alpha=res.alpha).holds
    assert check_sampled(res.profile, "v2", alpha=res.alpha).holds
    assert res.ise <= ise(filter_problem(problem, "v2"), problem.desired_profile())
    assert all("sampled V2 check failed" in a.note for a in res.axes.values())


ZERO_ALPHA = ("r9-023", "r9-078")  # edge-damping-only, edge-zeta0: alpha = 0, status filter before


@pytest.fixture(scope="module")
def zero_alpha_problems(tmp_path_factory):
    return by_id(tmp_path_factory.mktemp("suite_csv_alpha0"), 79, ZERO_ALPHA)


@pytest.mark.parametrize("name", ZERO_ALPHA)
def test_v2_design_with_alpha_zero_is_a_design_not_the_filter(zero_alpha_problems, name):
    """A desired damping of 0 makes alpha = 0 and (13) -kdot >= 0 with a zero scale, so the
    checker is exact there; the designed k rose by the solver's residual (1e-12 .. 1.4e-8 N/m)
    and the axis ended as filter (19)'s output (status filter). Now: designed, certified exactly,
    k non-increasing, and no worse than filter (19)."""
    problem = problem_from_dict(zero_alpha_problems[name])
    assert problem.alpha() == 0.0
    res = design(problem, resolve(problem, {"storage": "v2"}))
    assert res.success, res.detail
    assert res.status.value in ("converged", "acceptable"), res.detail
    assert res.alpha == 0.0
    assert check(res.profile, "v2", alpha=0.0).holds
    assert check_sampled(res.profile, "v2", alpha=0.0).holds
    k = res.profile.axes["x"].k
    assert np.all(np.diff(k) <= 0.0)
    assert res.ise <= ise(filter_problem(problem, "v2"), problem.desired_profile())


def test_no_rise_removes_a_residual_only():
    from vicopt.designer.axis import NO_RISE_RTOL, no_rise

    k = np.array([40.0, 40.0 + 3e-12, 40.0 + 1e-12, 30.0, 30.0 + 2e-9, 10.0])
    out = no_rise(k)
    assert np.all(np.diff(out) <= 0.0) and out[0] == 40.0
    assert np.max(np.abs(out - k)) <= 2.1e-9  # the largest rise removed (30 + 2e-9 -> 30)
    rise = np.array([40.0, 40.0, 40.0 * (1 + 10 * NO_RISE_RTOL), 30.0])  # a real rise stays
    assert np.array_equal(no_rise(rise), rise)


@pytest.mark.parametrize("seed, lead", [(0, 0), (2, 7)])
def test_start_without_the_monotone_cap_holds_v2_with_the_design_alpha(seed, lead):
    """``monotone=False`` keeps the two (13) caps of every period (with the design's alpha and
    margin) and drops only the alpha-monotone one: the checker's V2 with that alpha still holds."""
    problem = _random_problem(seed)
    alpha = problem.alpha() * (1 - SAMPLED_ALPHA)
    a = v2_start_axis(problem, "x", alpha, lead, monotone=False)
    dt, q = problem.dt, 1 - SAMPLED_MARGIN
    r = np.diff(a.k) / dt + alpha * np.diff(a.d) / dt
    assert np.all(r <= 2 * alpha * q * np.minimum(a.k[:-1], a.k[1:]) + 1e-9 * np.max(a.k))
    assert np.min(a.d) >= alpha * a.mass
    assert check(Profile(t=problem.times(), axes={"x": a}), "v2", alpha=alpha).holds
    assert np.ptp(a.k) > 0.5 * np.ptp(problem.desired_axis("x").k)


@pytest.fixture(scope="module")
def monotone_problem(tmp_path_factory):
    return by_id(tmp_path_factory.mktemp("suite_csv_s211"), 102, ("r211-101",), seed=211)["r211-101"]


def test_v2_design_no_worse_than_filter_19_where_the_monotone_cap_slowed_the_start(monotone_problem):
    """r211-101 (explicit damping, 250 Hz): k falls 312 -> 2.6 N/m while d rises 1.7 -> 43.6 N s/m.
    The free-damping start's alpha-monotone cap dd/dt <= 2 (1 - mu) k slowed that fall (ISE
    0.0101 s at its best lead against filter (19)'s 0.00796 s), and the coupled design (0.00858 s)
    and the free one (0.00837 s) tracked worse than filter (19), whose output fails (13) with the
    design's alpha. The coupled design has no such condition: the start without it tracks
    better than filter (19) and stands (status filter), certified."""
    problem = problem_from_dict(monotone_problem)
    alpha = problem.alpha() * (1 - SAMPLED_ALPHA)
    desired = problem.desired_profile()
    e_filter = ise(filter_problem(problem, "v2"), desired)
    t = problem.times()
    des = single(t, "x", desired.axes["x"])
    capped, _ = v2_best_lead(problem, "x", alpha)
    free, _ = v2_best_lead(problem, "x", alpha, monotone=False)
    assert ise(single(t, "x", capped), des) > e_filter > ise(single(t, "x", free), des)
    res = design(problem, resolve(problem, {"storage": "v2"}))
    assert res.success, res.detail
    assert check(res.profile, "v2", alpha=res.alpha).holds
    assert check_sampled(res.profile, "v2", alpha=res.alpha).holds
    assert res.ise == pytest.approx(ise(res.profile, desired), rel=1e-12)
    assert res.ise <= e_filter, (res.ise, e_filter)
    assert "no alpha-monotone cap" in res.axes["x"].detail
