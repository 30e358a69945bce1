"""The 1-D impedance simulation against closed forms, scipy's solve_ivp, and the checker."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import make_problem
from scipy.integrate import solve_ivp

from vicopt.conditions import check
from vicopt.errors import InputError
from vicopt.filters import filter_problem, make_stepper
from vicopt.profile import AxisProfile, Profile
from vicopt.sim.loop1d import SineReference, paper_reference, simulate_1d


def _constant(m=10.0, k=2.0, d=0.9, duration=20.0, rate=500):
    return make_problem({"name": "const", "rate_hz": rate, "duration_s": duration, "beta": 10,
                         "axes": {"x": {"mass": m, "stiffness": [[0, k]], "damping": [[0, d]]}}})


# ------------------------------------------------------------------ analytic truth
def test_free_response_matches_closed_form():
    m, k, d = 10.0, 2.0, 0.9
    pb = _constant(m, k, d)
    # mass at rest at the origin, p_r = 10 sin(0.1 t): e(0) = 0, e'(0) = 1 m/s
    r = simulate_1d(pb, reference=paper_reference())
    wn = math.sqrt(k / m)
    zeta = d / (2 * math.sqrt(k * m))
    wd = wn * math.sqrt(1 - zeta**2)
    e0, v0 = 0.0, 1.0
    t = r.t
    env = np.exp(-zeta * wn * t)
    e = env * (e0 * np.cos(wd * t) + (v0 + zeta * wn * e0) / wd * np.sin(wd * t))
    assert r.e[0] == 0.0 and r.edot[0] == pytest.approx(1.0)
    np.testing.assert_allclose(r.e, e, atol=1e-10)
    # position is p_r - e
    np.testing.assert_allclose(r.p, 10 * np.sin(0.1 * t) - e, atol=1e-9)


def test_forced_state_dependent_matches_solve_ivp():
    """Constant impedance (so the zero-order hold is exact), a reference and a force that
    depends on time, position and velocity: agree with an adaptive integrator."""
    m, k, d = 2.0, 50.0, 3.0
    pb = _constant(m, k, d, duration=4.0)
    ref = SineReference(0.3, 2.0, offset=0.1)

    def force(t, p, v):
        return -20.0 * max(p - 0.15, 0.0) - 0.5 * v + 1.5 * math.sin(3.0 * t)

    r = simulate_1d(pb, reference=ref, external_force=force, p0=0.05, v0=-0.2)

    def rhs(t, y):
        e, v = y
        p, pv = ref.position(t) - e, ref.velocity(t) - v
        return [v, (force(t, p, pv) - d * v - k * e) / m]

    sol = solve_ivp(rhs, (0, pb.duration_s), [ref.position(0) - 0.05, ref.velocity(0) + 0.2],
                    t_eval=r.t, rtol=1e-11, atol=1e-13, method="DOP853")
    # the kink of max(.) limits RK4's order locally; still far below any physical scale
    np.testing.assert_allclose(r.e, sol.y[0], atol=1e-7)
    np.testing.assert_allclose(r.edot, sol.y[1], atol=1e-6)
    f = np.array([force(ti, pi, ref.velocity(ti) - vi) for ti, pi, vi in zip(r.t, r.p, r.edot, strict=True)])
    np.testing.assert_allclose(r.f_ext, f, atol=1e-12)


def test_zero_order_hold_of_a_varying_profile():
    """A varying profile is held per control period: compare with solve_ivp per period."""
    pb = _constant(1.0, 4.0, 0.3, duration=0.5, rate=100)
    t = pb.times()
    k = 4.0 + 3.0 * np.sin(7.0 * t)
    d = 0.3 + 0.2 * np.cos(5.0 * t)
    prof = Profile(t=t, axes={"x": AxisProfile(k=k, d=d, mass=1.0)})
    r = simulate_1d(pb, profile=prof, p0=-0.4)
    y = np.array([0.4, 0.0])
    for n in range(len(t) - 1):
        np.testing.assert_allclose([r.e[n], r.edot[n]], y, atol=1e-9)
        sol = solve_ivp(lambda _, s, kn=k[n], dn=d[n]: [s[1], -dn * s[1] - kn * s[0]], (t[n], t[n + 1]), y,
                        rtol=1e-12, atol=1e-14)
        y = sol.y[:, -1]
    np.testing.assert_array_equal(r.k, k)


# ------------------------------------------------------------------ storage balance
@pytest.mark.parametrize("storage", ["v1", "v2", "v4"])
def test_constant_impedance_is_passive(storage):
    """Constant impedance with d >= alpha m: the balance (14) of every storage stays >= 0 under
    an arbitrary force, and the storages are positive."""
    m, k, d = 3.0, 40.0, 4.0
    pb = _constant(m, k, d, duration=6.0)

    def force(t, p, v):
        return 5.0 * math.sin(1.3 * t) + 3.0 * math.sin(7.1 * t + 0.4) - 2.0 * math.tanh(5.0 * (p - 0.05))

    # alpha below d/m, so that V2 differs from V4 (with alpha = d/m, b = alpha m = d)
    r = simulate_1d(pb, external_force=force, p0=0.1, v0=0.3, alpha=0.5)
    assert not np.allclose(r.storages["v2"].value, r.storages["v4"].value)
    s = r.storages[storage]
    scale = float(np.max(np.abs(s.value)))
    assert np.all(s.value >= 0)
    assert s.min_balance >= -1e-6 * scale
    assert s.max_drawdown <= 1e-6 * scale
    # the force does work: a balance of zero everywhere would prove nothing
    assert np.max(s.balance) > 1e-2 * scale


def test_balance_detects_energy_injection():
    """An increasing stiffness at a large error is not passive for V1: the balance goes negative."""
    pb = _constant(1.0, 1.0, 0.01, duration=2.0)
    t = pb.times()
    k = np.where(t < 1.0, 1.0, 10.0)
    prof = Profile(t=t, axes={"x": AxisProfile(k=k, d=np.full_like(t, 0.01), mass=1.0)})
    r = simulate_1d(pb, profile=prof, p0=-0.5)
    e1 = r.e[np.searchsorted(t, 1.0)]
    # the jump of V1 = (10 - 1) e^2 / 2 at t = 1 s
    assert r.storages["v1"].min_balance == pytest.approx(-4.5 * e1**2, rel=0.05)


# ------------------------------------------------------------------ drivers
def test_stepper_in_loop_equals_profile(paper_problem):
    for method in ("v2", "v4"):
        a = simulate_1d(paper_problem, stepper=make_stepper(paper_problem, "x", method), reference=paper_reference())
        b = simulate_1d(paper_problem, profile=filter_problem(paper_problem, method), reference=paper_reference())
        np.testing.assert_array_equal(a.k, b.k)
        np.testing.assert_array_equal(a.e, b.e)


def test_bad_input(paper_problem):
    with pytest.raises(InputError, match="axis"):
        simulate_1d(paper_problem, axis="z")
    with pytest.raises(InputError, match="driver"):
        simulate_1d(paper_problem, profile=paper_problem.desired_profile(),
                    stepper=make_stepper(paper_problem, "x", "v2"))
    with pytest.raises(InputError, match="substeps"):
        simulate_1d(paper_problem, substeps=0)
    short = Profile(t=np.arange(3) * 0.002, axes={"x": AxisProfile(np.ones(3), np.ones(3), 10.0)})
    with pytest.raises(InputError, match="profile"):
        simulate_1d(paper_problem, profile=short)


# ------------------------------------------------------------------ paper Section IV-A
def _paper_run(problem, method):
    return simulate_1d(problem, stepper=make_stepper(problem, "x", method), reference=paper_reference())


def test_paper_claims_filter_19(paper_problem):
    """gamma from (19): V1 gains energy, V2 never does (up to the discretisation)."""
    r = _paper_run(paper_problem, "v2")
    assert r.storages["v1"].max_drawdown > 0.1
    assert r.storages["v2"].max_drawdown < 1e-6
    assert r.storages["v2"].max_rate < 1e-5


def test_v4_rate_positive_only_where_30_fails(paper_problem):
    """With filter (36), V4 increases along the trajectory exactly where the checker finds the
    exact condition (30) violated (h3 -> beta handover near 13.88 s, decrease at 40 s), and the
    smooth filter, which passes (30), keeps V4 non-increasing."""
    r = _paper_run(paper_problem, "v4")
    margins = [m for m in check(r.profile(), "v4").margins if m.condition == "(30)"][0]
    bad_t = margins.t[margins.relative < -1e-6]
    assert bad_t.size > 0
    rising = r.t[r.storages["v4"].rate > 1e-3]
    assert rising.size > 0
    dist = np.min(np.abs(rising[:, None] - bad_t[None, :]), axis=1)
    assert np.all(dist <= 0.1)  # V4 rises only within 0.1 s of a violated sample
    assert np.any(np.abs(rising - 13.9) < 0.1) and np.any(np.abs(rising - 40.0) < 0.01)
    assert r.storages["v4"].max_drawdown > 1e-3
    # V1 and V2 gain energy under (36), as the paper says
    assert r.storages["v1"].max_drawdown > 0.1 and r.storages["v2"].max_drawdown > 0.1

    s = _paper_run(paper_problem, "v4-smooth")
    assert check(s.profile(), "v4").holds
    assert s.storages["v4"].max_rate < 1e-3
    assert s.storages["v4"].max_drawdown < 1e-4
