"""The held V3 storage that certifies V4-type profiles under a zero-order hold (docs/sampled.md).

Independent references: the per-period forms of the held storage (with its per-period port)
against the brute-force Van Loan exponential of tests/vanloan_util.py (scipy.linalg.expm of the
loop augmented with the held force and the integral of the state); a violation against scipy's solve_ivp of the held
loop over the worst period; the e-direction entry against its leading-order formula
(formulas.v3_held) as dt -> 0. The smooth V4 filter's output is checked on the shipped problems
and on seeded random continuous problems it was not tuned on.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import PROBLEMS
from vicopt.conditions import check
from vicopt.filters import filter_problem
from vicopt.formulas import v3_held
from vicopt.problem import Problem, load_problem
from vicopt.profile import AxisProfile, Profile
from vicopt.sampled import (check_sampled, held_bounds, held_epsilon, held_port, held_rise, held_storage,
                            period_forms, period_margins)
from vanloan_util import van_loan_forms


def _profile(k, d, m, dt):
    t = np.arange(len(k)) * dt
    return Profile(t=t, axes={"x": AxisProfile(k=np.asarray(k, float), d=np.asarray(d, float), mass=m)})


def _ramp(n, dt, m, k0, k1, zeta):
    """A cosine ramp of k (damping by ratio) over n samples."""
    g = 0.5 - 0.5 * np.cos(np.pi * np.linspace(0.0, 1.0, n))
    k = k0 + (k1 - k0) * g
    return k, 2.0 * zeta * np.sqrt(k * m)


@pytest.mark.parametrize("dt,k1,zeta", [(0.002, 30.0, 0.1), (0.001, 4000.0, 0.7), (0.004, 200.0, 1.0)])
def test_held_forms_match_brute_force_exponential(dt, k1, zeta):
    m = 3.0
    k, d = _ramp(12, dt, m, 0.3 * k1, k1, zeta)
    P, eps = held_storage(k, d, m, dt)
    assert eps == pytest.approx(2 * np.max(held_rise(d)) + 2 * dt * dt * k.max() / m)
    port = held_port(k, d, m, dt, P)
    M = period_forms(k, d, m, dt, P, port)
    Mb = van_loan_forms(k, d, m, dt, P, port)
    assert np.max(np.abs(M - Mb)) <= 1e-12 * np.max(np.abs(Mb))
    # where the free response holds, the chosen port does at least as well as port b and as the
    # mean of b over the period (it maximises the force direction's Schur complement)
    best = period_margins(k, d, m, dt, P, port)
    free = period_margins(k, d, m, dt, P, port, force="none") > 0
    assert np.any(free)
    for other in (P[:-1, 0, 1], 0.5 * (P[:-1, 0, 1] + P[1:, 0, 1])):
        worse = period_margins(k, d, m, dt, P, other)
        assert np.all((best >= worse - 1e-12)[free & (worse > 0)])


def test_held_storage_definition():
    """b = (1 - eps) d; p from the documented formula; the last storage is the family's smallest."""
    dt, m = 0.002, 2.0
    k, d = _ramp(9, dt, m, 10.0, 40.0, 0.3)
    P, eps = held_storage(k, d, m, dt)
    b = (1 - eps) * d
    bdot = np.diff(b) / dt
    p = k[:-1] + b[:-1] * d[:-1] / m - bdot * (1 - dt * d[:-1] / (2 * m)) - dt * b[:-1] * k[:-1] / m
    assert np.allclose(P[:, 0, 1], b, rtol=1e-15) and np.all(P[:, 1, 1] == m)
    assert np.allclose(P[:-1, 0, 0], p, rtol=1e-14)
    assert P[-1, 0, 0] == pytest.approx(b[-1] ** 2 / m, rel=1e-15)
    # epsilon: twice the largest rise ratio plus 2 (omega dt)^2; a falling damping adds nothing
    assert held_epsilon(k, d[::-1], m, dt) == pytest.approx(2 * dt * dt * k.max() / m)


def test_e_direction_tends_to_the_leading_order_formula():
    """M_n[e, e] / dt -> X_n (formulas.v3_held / 2) with an error second order in dt (the dt
    terms of p and the mean b in X cancel the first-order one)."""
    T, m = 0.2, 4.0
    errs = []
    for dt in (2e-3, 1e-3, 5e-4):
        n = int(round(T / dt)) + 1
        k, d = _ramp(n, dt, m, 20.0, 60.0, 0.5)
        P, eps = held_storage(k, d, m, dt)
        M = period_forms(k, d, m, dt, P, held_port(k, d, m, dt, P))
        X, _ = v3_held(k[:-2], k[1:-1], d[:-2], d[1:-1], d[2:], m, dt, 1 - eps)
        i = n // 3
        errs.append(abs(M[i, 0, 0] / dt - 0.5 * X[i]) / abs(0.5 * X[i]))
    assert errs[0] < 1e-2
    assert errs[1] == pytest.approx(errs[0] / 4, rel=0.2) and errs[2] == pytest.approx(errs[1] / 4, rel=0.2)


def _simulate_period(k, d, m, dt, z, port):
    """solve_ivp of the held loop from z = (e, e', f): x_{n+1} and int r f."""
    def rhs(_, y):
        e, v, _w = y
        return [v, (z[2] - d * v - k * e) / m, (v + port / m * e) * z[2]]
    sol = solve_ivp(rhs, (0, dt), [z[0], z[1], 0.0], rtol=1e-12, atol=1e-15, method="DOP853")
    return sol.y[:2, -1], sol.y[2, -1]


@pytest.mark.parametrize("seed", range(3))
def test_violation_is_an_energy_gain_of_the_simulated_loop(seed):
    """A profile failing the held check (damping decelerating too fast: (27) fails) gains the
    predicted energy over its worst period in an independent simulation of the held loop."""
    rng = np.random.default_rng(100 + seed)
    dt, m, n = 0.002, float(rng.uniform(1, 10)), 60
    k = np.full(n, float(rng.uniform(20, 200)))
    d = 2 * 0.3 * np.sqrt(k * m) * (1 + 0.4 * np.clip(np.arange(n) - 20, 0, None) / n)
    d[40:] = d[39]                                   # the damping rise stops within one period
    prof = _profile(k, d, m, dt)
    cert = check_sampled(prof, "v3-held")
    ax = cert.axes[0]
    assert not cert.holds and 38 <= ax.index_min <= 40
    i = ax.index_min
    P, _ = held_storage(k, d, m, dt)
    port = held_port(k, d, m, dt, P)
    M = period_forms(k, d, m, dt, P, port)[i]
    s = np.array([np.sqrt(2 / k[i]), np.sqrt(2 / m), np.sqrt(2 * m) / dt])
    _, V = np.linalg.eigh(M * s[:, None] * s[None, :])
    z = V[:, 0] * s
    x1, supply = _simulate_period(k[i], d[i], m, dt, z, port[i])
    gain = 0.5 * x1 @ P[i + 1] @ x1 - 0.5 * z[:2] @ P[i] @ z[:2] - supply
    assert gain > 0
    assert gain == pytest.approx(-z @ M @ z, rel=1e-6)


def _random_continuous(rng) -> Problem:
    """A seeded random continuous problem (piecewise-linear or sinusoidal log-stiffness, damping by
    ratio or affine in k), not among those the filter and the rule were tuned on."""
    rate = float(rng.choice([250, 500, 1000]))
    dur = float(rng.uniform(1, 3))
    t = np.arange(int(round(dur * rate)) + 1) / rate
    m = float(np.exp(rng.uniform(np.log(0.5), np.log(20))))
    if rng.integers(2):
        knots = np.r_[0.0, np.sort(rng.uniform(0, dur, 5)), dur]
        k = np.interp(t, knots, np.exp(rng.uniform(0, np.log(3000), knots.size)))
    else:
        k = rng.uniform(5, 500) * np.exp(rng.uniform(0.2, 1.5) * np.sin(2 * np.pi * rng.uniform(0.1, 2) * t))
    spec = {"mass": m, "stiffness": k}
    if rng.integers(2):
        spec["damping_ratio"] = float(rng.uniform(0.05, 1.5))
    else:
        spec["damping"] = rng.uniform(0.1, 5) + rng.uniform(0, 0.5) * k
    return Problem.from_arrays("random-held", rate, float(rng.uniform(2, min(100, rate / 4))), {"x": spec})


@pytest.mark.parametrize("name", ["paper_1d", "sine_24s", "three_axis", "needle_insertion", "energy_injection"])
def test_smooth_filter_passes_held_check_on_shipped_problems(name):
    prof = filter_problem(load_problem(PROBLEMS / f"{name}.yaml"), "v4-smooth")
    assert check(prof, "v4").holds
    for force in ("held", "none"):
        assert check_sampled(prof, "v3-held", force=force).holds, force


@pytest.mark.parametrize("seed", range(8))
def test_smooth_filter_passes_held_check_on_random_problems(seed):
    prob = _random_continuous(np.random.default_rng(5000 + seed))
    prof = filter_problem(prob, "v4-smooth")
    assert check(prof, "v4").holds
    cert = check_sampled(prof, "v3-held")
    ax = prof.axes["x"]
    cap, eps_max = held_bounds(float(np.max(ax.k)), float(np.max(ax.d)), ax.mass, prof.dt)
    assert np.max(held_rise(ax.d)) <= cap * (1 + 1e-9)
    assert cert.axes[0].epsilon <= eps_max * (1 + 1e-9)
    assert cert.holds, cert.rows()


def test_cli_check_v3_held(tmp_path):
    from vicopt.cli import main
    prob = PROBLEMS / "paper_1d.yaml"
    s, f = tmp_path / "s.csv", tmp_path / "f.csv"
    assert main(["filter", str(prob), "--method", "v4-smooth", "-o", str(s)]) == 0
    assert main(["filter", str(prob), "--method", "v4", "-o", str(f)]) == 0
    assert main(["check", str(prob), str(s), "--storage", "v3-held", "--sampled"]) == 0
    assert main(["check", str(prob), str(s), "--storage", "v4", "--sampled"]) == 1   # V4's own storage
    assert main(["check", str(prob), str(f), "--storage", "v3-held", "--sampled"]) == 1
    assert main(["check", str(prob), str(s), "--storage", "v3-held"]) == 0            # V3 with that b


def _design(problem, monkeypatch=None, held=True, certify=True):
    """The V4 design; held=False: without the held conditions; certify=False: without the held
    certificate either (the design as it was before them)."""
    from vicopt.designer import design
    from vicopt.problem import DesignOptions
    if not held:
        import vicopt.designer.v3_plan as v3_plan_mod
        import vicopt.designer.window_solve as window_solve_mod
        for mod in (window_solve_mod, v3_plan_mod):
            monkeypatch.setattr(mod, "held_bounds", lambda *a: (float("inf"), None))
    if not certify:
        import types
        import vicopt.designer.certify as certify_mod
        import vicopt.sampled as sampled_mod
        monkeypatch.setattr(certify_mod, "held_failure", lambda *a: "")
        monkeypatch.setattr(sampled_mod, "check_sampled", lambda *a, **k: types.SimpleNamespace(holds=True))
    return design(problem, DesignOptions(storage="v4"))


def test_offline_v4_design_passes_held_check_and_closed_loop(paper_problem, monkeypatch):
    """paper_1d at 500 Hz: the V4 design passes the held check, costs <= 5 % ISE against the same
    design without the held conditions, and in the 1-D loop of compare the held storage never
    rises (<= 1e-6 V(0)), while the design without them fails the check and lets it rise."""
    from vicopt.sim.loop1d import simulate_1d, loop_inputs
    res = _design(paper_problem)
    assert res.success and check(res.profile, "v4").holds
    assert check_sampled(res.profile, "v3-held").holds
    inputs = loop_inputs(paper_problem).kwargs()
    run = simulate_1d(paper_problem, "x", profile=res.profile, **inputs)
    held = run.storages["v3-held"]
    assert held.max_drawdown <= 1e-6 * held.value[0]
    assert run.storages["v4"].max_drawdown > 1e-6 * run.storages["v4"].value[0]   # V4 itself still rises
    # the designer certifies its output: without the held conditions its optimum fails the held
    # certificate and the axis falls back to the smooth filter's output, which passes it
    fell = _design(paper_problem, monkeypatch, held=False)
    assert fell.success and fell.axes["x"].status.value == "filter" and "held certificate" in fell.axes["x"].detail
    assert check_sampled(fell.profile, "v3-held").holds
    base = _design(paper_problem, monkeypatch, held=False, certify=False)
    assert res.ise <= 1.05 * base.ise
    assert not check_sampled(base.profile, "v3-held").holds
    run0 = simulate_1d(paper_problem, "x", profile=base.profile, **inputs)
    assert run0.storages["v3-held"].max_drawdown > 1e-5 * run0.storages["v3-held"].value[0]


@pytest.mark.parametrize("seed", range(3))
def test_offline_v4_design_passes_held_check_on_random_problems(seed):
    rng = np.random.default_rng(700 + seed)
    rate = float(rng.choice([250, 500, 1000]))
    m = float(rng.uniform(1, 10))
    levels = np.exp(rng.uniform(np.log(5), np.log(2000), 3))
    data = {"name": "random-held-design", "rate_hz": rate, "duration_s": 6.0, "beta": float(rng.uniform(5, 30)),
            "axes": {"x": {"mass": m, "stiffness": [[0, float(levels[0])], [1.5, float(levels[1])],
                                                    [4.0, float(levels[2])]],
                           "damping_ratio": float(rng.uniform(0.1, 1.0))}}}
    from vicopt.problem import problem_from_dict
    res = _design(problem_from_dict(data))
    assert res.success
    assert check_sampled(res.profile, "v3-held").holds


def test_a_rise_into_the_end_of_the_horizon_is_designed_and_passes_the_held_check():
    """The last period N-1 -> N, where the held V3 storage ends at p_N = b_N^2/m, is a design
    condition too (Condition.end on the stage centred at N): a rise that runs into the end of
    the horizon is designed, not replaced by the filter's output (which it was: the design
    failed v3-held at exactly that period), holds both certificates and tracks better than
    the smooth V4 filter."""
    from vicopt.designer.result import SolveStatus
    from vicopt.metrics import ise
    from vicopt.problem import problem_from_dict
    # r9-107 of the random suite (benchmarks/random_problems.py, class "end"): a rise 20 ms
    # before the end, whose design was the filter's output
    data = {"name": "rise-into-the-end", "rate_hz": 500.0, "duration_s": 12.996, "beta": 30.557,
            "axes": {"x": {"mass": 11.146, "damping_ratio": 0.788,
                           "stiffness": [[0, 444.38], [1.67, 25.57], [4.442, 3.2], [12.976, 25.055]]}}}
    problem = problem_from_dict(data)
    res = _design(problem)
    assert res.status in (SolveStatus.CONVERGED, SolveStatus.ACCEPTABLE), res.detail
    held = check_sampled(res.profile, "v3-held")
    assert held.holds and held.axes[0].margin[-1] >= 0.0, held.axes[0].min_margin
    assert check(res.profile, "v4").holds
    desired = problem.desired_profile()
    assert ise(res.profile, desired) < ise(filter_problem(problem, "v4-smooth"), desired)
