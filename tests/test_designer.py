"""Offline designer: certificates, optimality against the filters, solver agreement, options."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vicopt.conditions import check
from vicopt.designer import SolveStatus, design, objective_value, resolve
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict


def _problem(levels, times, mass=10.0, zeta=0.1, rate=200.0, duration=6.0, damping=None, beta=10.0, design=None):
    ax = {"mass": mass, "stiffness": [[t, k] for t, k in zip(times, levels, strict=True)]}
    if damping is None:
        ax["damping_ratio"] = zeta
    else:
        ax["damping"] = [[t, d] for t, d in zip(times, damping, strict=True)]
    data = {"name": "t", "rate_hz": rate, "duration_s": duration, "beta": beta, "axes": {"x": ax}}
    if design is not None:
        data["design"] = design
    return problem_from_dict(data)


STEP = _problem([2.0, 22.0, 2.0], [0.0, 1.5, 4.0])


def _solve(problem, **opts):
    res = design(problem, resolve(problem, opts))
    assert res.success, res.status
    return res


# ------------------------------------------------------------------ certificate (property)
@st.composite
def random_problems(draw):
    n_sw = draw(st.integers(1, 3))
    duration = 6.0
    gaps = draw(st.lists(st.floats(0.8, 1.6), min_size=n_sw, max_size=n_sw))
    times = [0.0]
    for g in gaps:
        times.append(round(times[-1] + g, 3))
    levels = draw(st.lists(st.floats(5.0, 500.0), min_size=n_sw + 1, max_size=n_sw + 1))
    for i in range(1, len(levels)):  # every switch changes the level by at least 20 %
        if abs(levels[i] - levels[i - 1]) < 0.2 * levels[i - 1]:
            levels[i] = levels[i - 1] * 1.5
    mass = draw(st.floats(1.0, 20.0))
    zeta = draw(st.floats(0.1, 1.0))
    return _problem(levels, times, mass=mass, zeta=zeta, rate=200.0, duration=duration)


@settings(max_examples=24, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(random_problems(), st.sampled_from(["v4", "v4", "v2"]))
def test_random_problems_hold_their_certificate(problem, storage):
    res = _solve(problem, storage=storage)
    cert = check(res.profile, storage)  # V2 with the profile's own alpha
    assert cert.holds
    # the online filter for the same storage is never better on tracking
    filt = filter_problem(problem, "v4-smooth" if storage == "v4" else "v2")
    assert res.ise <= ise(filt, problem.desired_profile()) + 1e-6
    # between the levels
    k = res.profile.axes["x"].k
    kbar = problem.desired_axis("x").k
    span = kbar.max() - kbar.min()
    assert k.min() >= kbar.min() - 1e-9 * span and k.max() <= kbar.max() + 1e-9 * span


# ------------------------------------------------------------------ quality on the paper case
def test_paper_case_beats_filter_36_by_far():
    from vicopt.problem import load_problem
    from pathlib import Path

    problem = load_problem(Path(__file__).resolve().parents[1] / "problems" / "paper_1d.yaml")
    from test_filters import reference_filter

    res = _solve(problem)
    # filter (36)'s ISE from the independent filter of test_filters, integrated here (trapezoid)
    des = problem.desired_axis("x")
    k, _ = reference_filter("v4", des.k, des.d, des.mass, problem.beta, problem.dt)
    err = ((des.k - k) / (des.k.max() - des.k.min())) ** 2
    ref = float(np.sum(0.5 * (err[1:] + err[:-1])) * problem.dt)
    assert ise(filter_problem(problem, "v4"), problem.desired_profile()) == pytest.approx(ref, rel=1e-9)
    assert res.ise <= 0.3 * ref
    assert check(res.profile, "v4").holds


def test_paper_case_v3_is_certified_and_says_which_candidate_it_is():
    # V3 contains V4 (b = d) and V2 (b = alpha m); the b-free solve on the 9,674-sample rise
    # window stalls in the banded interior point (KKT error ~0.03), so the result is the best
    # certified candidate and the status says how each window ended
    from vicopt.problem import load_problem
    from pathlib import Path

    problem = load_problem(Path(__file__).resolve().parents[1] / "problems" / "paper_1d.yaml")
    v3 = _solve(problem, storage="v3")
    assert v3.axes["x"].note in ("V3 result: V3 optimum (b free)", "V3 result: V4 optimum (b = d)",
                                 "V3 result: V2 optimum (b = alpha m)")
    assert check(v3.profile, "v3").holds
    v4 = _solve(problem)
    assert v3.objective_value <= v4.objective_value * (1 + 1e-9)
    if v3.status is SolveStatus.CONVERGED:
        assert all(w.status is SolveStatus.CONVERGED for w in v3.axes["x"].windows)


# ------------------------------------------------------------------ solvers agree
def test_ipopt_and_banded_ipm_agree():
    a = _solve(STEP, solver="ipm")
    b = _solve(STEP, solver="ipopt")
    assert a.objective_value == pytest.approx(b.objective_value, rel=1e-4)
    ka, kb = a.profile.axes["x"].k, b.profile.axes["x"].k
    assert np.max(np.abs(ka - kb)) <= 2e-3 * 20.0
    assert check(b.profile, "v4").holds


def test_fatrop_agrees_with_ipopt_and_ipm():
    a = _solve(STEP, solver="ipm")
    f = _solve(STEP, solver="fatrop")
    i = _solve(STEP, solver="ipopt")
    assert f.objective_value == pytest.approx(i.objective_value, rel=1e-6)
    assert f.objective_value == pytest.approx(a.objective_value, rel=1e-4)
    assert np.max(np.abs(f.profile.axes["x"].k - i.profile.axes["x"].k)) <= 1e-3 * 20.0
    assert check(f.profile, "v4").holds


# ------------------------------------------------------------------ V3 contains V2 and V4
@pytest.mark.parametrize("problem", [STEP, _problem([100.0, 600.0], [0.0, 2.0], mass=5.0, zeta=0.7, duration=5.0)])
def test_v3_optimum_uses_its_own_b_and_beats_v4_and_v2(problem):
    # the result is the minimum over the V4, V2 and b-free candidates, so "no worse" would hold by
    # construction; V3's own optimum is tested instead: it is the b-free solution, its b is neither
    # d (V4) nor alpha m (V2), it holds V3 with that b, and it is clearly better than both optima
    v3 = _solve(problem, storage="v3")
    v4 = _solve(problem, storage="v4")
    v2 = _solve(problem, storage="v2")
    ax = v3.profile.axes["x"]
    assert v3.axes["x"].note == "V3 result: V3 optimum (b free)"
    b, alpha_m = ax.extra["b"], problem.alpha() * ax.mass
    assert np.max(np.abs(b - ax.d)) > 0.05 * ax.d.max() and np.max(np.abs(b - alpha_m)) > 0.05 * ax.d.max()
    assert check(v3.profile, "v3").holds
    assert v3.objective_value < 0.9 * min(v4.objective_value, v2.objective_value)


# ------------------------------------------------------------------ trivial and option cases
def test_constant_desired_gives_constant_solution():
    problem = _problem([50.0], [0.0], mass=3.0, zeta=0.5, duration=2.0)
    res = _solve(problem)
    ax = res.profile.axes["x"]
    assert np.all(ax.k == 50.0)
    assert np.allclose(ax.d, 2 * 0.5 * np.sqrt(50.0 * 3.0))
    assert res.ise == 0.0


def test_causal_never_moves_before_the_switch():
    res = _solve(STEP, causal=True)
    k = res.profile.axes["x"].k
    kbar = STEP.desired_axis("x").k
    s_up, s_down = 300, 800  # switches at 1.5 s and 4 s, 200 Hz
    assert kbar[s_up - 1] == 2.0 and kbar[s_up] == 22.0
    assert np.all(k[:s_up] == 2.0)
    assert np.all(k[s_up - 1:s_down] >= 2.0)
    assert np.all(np.diff(k[:s_down]) >= -1e-12)  # no early fall either: rises until the switch
    assert res.axes["x"].lead_s[0] == 0.0
    noncausal = _solve(STEP)
    assert noncausal.axes["x"].lead_s[0] > 0.1
    assert noncausal.ise < res.ise


def test_never_above_desired():
    res = _solve(STEP, never_above_desired=True)
    k = res.profile.axes["x"].k
    kbar = STEP.desired_axis("x").k
    assert np.all(k <= kbar + 1e-9 * 20.0)
    assert check(res.profile, "v4").holds


def test_free_damping_respects_d_min_and_beats_coupled():
    coupled = _solve(STEP)
    free = _solve(STEP, damping="free", d_min=0.5)
    d = free.profile.axes["x"].d
    assert d.min() >= 0.5 - 1e-9
    assert check(free.profile, "v4").holds
    assert free.ise < coupled.ise
    assert "free" in free.axes["x"].damping


def test_affine_coupled_damping_with_damping_breakpoints():
    problem = _problem([200.0, 1200.0], [0.0, 2.0], mass=5.0, damping=[40.0, 90.0], duration=5.0)
    res = _solve(problem)
    ax = res.profile.axes["x"]
    slope = (90.0 - 40.0) / (1200.0 - 200.0)
    assert np.allclose(ax.d, 40.0 + slope * (ax.k - 200.0), rtol=0, atol=1e-9)
    assert check(res.profile, "v4").holds
    assert "affine" in res.axes["x"].damping


def test_objective_value_matches_ise_plus_regularisation():
    res = _solve(STEP, regularisation=0.0)
    assert res.objective_value == pytest.approx(res.ise, rel=2e-3)
    assert objective_value(STEP, STEP.desired_profile(), resolve(STEP, {"regularisation": 0.0})) == 0.0


def test_min_time_arrives_before_the_smooth_filter_and_holds():
    problem = _problem([2.0, 22.0], [0.0, 1.0], rate=100.0, duration=12.0)
    mt = _solve(problem, objective="min-time")
    k = mt.profile.axes["x"].k
    assert np.all(k[:100] == 2.0)  # causal: held until the switch at 1 s
    assert check(mt.profile, "v4").holds
    # no later than an independent certified causal profile: the smooth V4 filter's arrival in
    # the same band (the bisection starts from the track design's arrival, so comparing with it
    # could not fail)
    ks = filter_problem(problem, "v4-smooth").axes["x"].k
    assert check(filter_problem(problem, "v4-smooth"), "v4").holds
    late = np.flatnonzero(np.abs(ks - 22.0) > 1e-3 * 20.0 * (1 + 1e-6))
    assert mt.objective_value < problem.times()[late[-1] + 1] - 1.0
    after = np.flatnonzero(np.abs(k - 22.0) > 1e-3 * 20.0 * (1 + 1e-6))
    assert problem.times()[after[-1] + 1] - 1.0 == pytest.approx(mt.objective_value, abs=1e-9)


# ------------------------------------------------------------------ issue 9 edge cases
EDGE_CASES = {
    # a 1-ulp damping difference at a recurring level (coupled damping stays affine)
    "ulp": ([10.0, 20.0, 10.0], [0.0, 0.05, 0.1], dict(rate=100.0, duration=3.0, mass=1.0,
                                                        damping=[1.0, 2.0, 1.0000000000000002])),
    # damping changes where the stiffness does not: that window's damping is free
    "damping-only": ([40.0, 40.0, 120.0], [0.0, 1.0, 2.0], dict(rate=200.0, duration=4.0, mass=2.0,
                                                                 damping=[5.0, 12.0, 12.0])),
    # a transition at the first sample and one at the last sample (free end)
    "first-last": ([20.0, 80.0, 30.0, 90.0], [0.0, 0.005, 1.5, 3.0], dict(rate=200.0, duration=3.0, mass=3.0,
                                                                         zeta=0.4)),
    # damping ratio 0: d = 0, (30) allows no rise of k; falls only
    "zeta0": ([10.0, 50.0, 5.0], [0.0, 1.0, 2.5], dict(rate=200.0, duration=4.0, mass=2.0, zeta=0.0)),
}


@pytest.mark.parametrize("case", sorted(EDGE_CASES))
@pytest.mark.parametrize("storage", ["v4", "v2"])
def test_edge_cases_are_certified_and_never_worse_than_the_filter(case, storage):
    levels, times, kw = EDGE_CASES[case]
    problem = _problem(levels, times, **kw)
    res = design(problem, resolve(problem, {"storage": storage}))
    assert res.success, res.summary
    assert check(res.profile, storage).holds
    filt = filter_problem(problem, "v4-smooth" if storage == "v4" else "v2")
    assert res.ise <= ise(filt, problem.desired_profile())
    if res.status is not SolveStatus.CONVERGED:
        assert res.detail  # says why
    if case == "damping-only" and res.status is not SolveStatus.FILTER:
        assert "free on this window" in res.axes["x"].damping


def test_end_of_horizon_is_free():
    # a causal rise 0.1 s before the end cannot reach the level: nothing pins the last samples
    problem = _problem([2.0, 22.0], [0.0, 5.9], duration=6.0, rate=200.0)
    res = _solve(problem, causal=True)
    k = res.profile.axes["x"].k
    assert res.status in (SolveStatus.CONVERGED, SolveStatus.ACCEPTABLE)
    assert k[-1] < 21.0 and check(res.profile, "v4").holds
    assert res.axes["x"].windows[-1].hi == len(k) - 1


# ------------------------------------------------------------------ zero stiffness (issue 9)
def test_zero_stiffness_is_solved_fast_and_the_filter_is_optimal():
    """k = d = 0 at the start, coupled damping d = 2 zeta sqrt(k m): the sqrt(k) variable keeps the
    designed constraints and their derivatives finite at k = 0 (was: NaN in IPOPT, 377 s). From
    k = d = 0, (29) forbids any rise (analytic: the feasible set is k = 0), so the optimum is the
    filter's output, a KKT point with zero multipliers; any rise of k fails the checker."""
    import time
    from pathlib import Path

    from vicopt.problem import load_problem

    problem = load_problem(Path(__file__).resolve().parents[1] / "problems" / "zero_stiffness.yaml")
    desired = problem.desired_profile()
    for storage in ("v4", "v2"):
        t0 = time.process_time()
        res = design(problem, resolve(problem, {"storage": storage}))
        assert time.process_time() - t0 < 30.0, storage  # CPU seconds (was 377 s wall)
        assert res.success and check(res.profile, storage, alpha=res.alpha).holds, res.summary
        filt = filter_problem(problem, "v4-smooth" if storage == "v4" else "v2")
        assert np.all(res.profile.axes["x"].k == 0.0) and np.all(filt.axes["x"].k == 0.0)
        assert res.ise == pytest.approx(ise(filt, desired))
        assert np.isfinite(res.objective_value)
    assert res.status is not SolveStatus.FAILED
    v4 = design(problem, resolve(problem, {"storage": "v4"}))
    assert v4.status is SolveStatus.CONVERGED and v4.kkt_error == 0.0 and "KKT error 0" in v4.detail
    # independent: the smallest rise from the zero start, with coupled damping, fails (29)
    prof = v4.profile
    k = np.zeros_like(prof.axes["x"].k)
    k[2500:] = 1e-6
    ax = prof.axes["x"]
    rise = type(prof)(t=prof.t, axes={"x": type(ax)(k=k, d=2 * 0.1 * np.sqrt(k * 10.0), mass=10.0)})
    cert = check(rise, "v4")
    assert not cert.holds and any(r["condition"] == "(29)" and not r["holds"] for r in cert.rows())


def test_v3_refuses_a_zero_desired_damping_with_the_checkers_reason():
    """V3 needs 0 < b <= d ((26) and b > 0 of the checker) at every sample: with a desired damping
    of 0, which the design keeps on its levels, no b exists. The refusal names the checker's
    conditions, the axis and the time; the checker itself fails V3 there for any b."""
    from vicopt.errors import InputError
    from vicopt.profile import AxisProfile, Profile

    levels, times, kw = EDGE_CASES["zeta0"]
    problem = _problem(levels, times, **kw)
    with pytest.raises(InputError) as info:
        design(problem, resolve(problem, {"storage": "v3"}))
    msg = str(info.value)
    assert "(26) d - b >= 0 and b > 0" in msg and "axis x" in msg and "t = 0.005 s" in msg
    desired = problem.desired_profile()
    ax = desired.axes["x"]
    assert np.all(ax.d == 0.0)
    for b in (np.zeros_like(ax.d), np.full_like(ax.d, 1e-3), np.full_like(ax.d, 1e-9)):
        cert = check(Profile(t=desired.t, axes={"x": AxisProfile(k=ax.k, d=ax.d, mass=ax.mass, extra={"b": b})}), "v3")
        failing = {r["condition"] for r in cert.rows() if not r["holds"]}
        assert failing & {"(26)", "b>0"}, failing
    # a damping that drops to 0 on the last level only: refused too, naming where
    problem2 = _problem([40.0, 40.0, 120.0], [0.0, 1.0, 2.0], rate=200.0, duration=4.0, mass=2.0,
                        damping=[5.0, 12.0, 0.0])
    with pytest.raises(InputError, match=r"axis x has a desired damping of 0 from t = 2\.000 s"):
        design(problem2, resolve(problem2, {"storage": "v3"}))


# ------------------------------------------------------------------ 1 -> 1e6 -> 1 N/m (issue 9)
def _v4_margins_written_out(k, d, m, dt):
    """(29) k - ddot and (30) 2 (d/m)(k - ddot) - kdot + dddot at the interior samples, relative to
    k and 2 d k / m, with the central and three-point differences written out here."""
    kd = (k[2:] - k[:-2]) / (2 * dt)
    dd = (d[2:] - d[:-2]) / (2 * dt)
    ddd = (d[2:] - 2 * d[1:-1] + d[:-2]) / dt ** 2
    kc, dc = k[1:-1], d[1:-1]
    return (kc - dd) / kc, (2 * dc / m * (kc - dd) - kd + ddd) / (2 * dc * kc / m)


def test_huge_step_is_solved_certified_and_beats_the_filters():
    """problems/huge_step.yaml: six decades of stiffness in one window (log-k variable, conditions
    relative to their own scale). Was: the interior point stopped "infeasible" from the filter's
    output, IPOPT at its iteration limit, and the axis was the filter's output."""
    import time
    from pathlib import Path

    from vicopt.problem import load_problem

    problem = load_problem(Path(__file__).resolve().parents[1] / "problems" / "huge_step.yaml")
    desired = problem.desired_profile()
    ok = (SolveStatus.CONVERGED, SolveStatus.ACCEPTABLE)
    t0 = time.process_time()
    v4 = design(problem, resolve(problem, {"storage": "v4"}))
    v2 = design(problem, resolve(problem, {"storage": "v2"}))
    assert time.process_time() - t0 < 20.0  # CPU seconds (was 7 s, ending as the filter's output)
    assert v4.status in ok and v2.status in ok, (v4.summary, v2.summary)
    assert check(v4.profile, "v4").holds and check(v2.profile, "v2", alpha=v2.alpha).holds
    smooth = ise(filter_problem(problem, "v4-smooth"), desired)
    assert v4.ise <= 0.5 * smooth  # measured 0.695 s against 1.500 s
    assert v2.ise <= ise(filter_problem(problem, "v2"), desired)
    ax = v4.profile.axes["x"]
    assert float(np.max(ax.k)) > 0.9e6  # the design reaches the high level, the filter 6 N/m
    r29, r30 = _v4_margins_written_out(ax.k, ax.d, ax.mass, problem.dt)
    assert np.min(r29) >= -1e-6 and np.min(r30) >= -1e-6
