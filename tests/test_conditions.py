"""The checker against analytic margins, and the storage functions against each other."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vicopt import storage
from vicopt.conditions import check, profile_alpha
from vicopt.profile import AxisProfile, Profile


def quadratic_profile(k_coef, d_coef, m=2.0, dt=0.01, n=201, b_coef=None):
    """k(t), d(t) (and b(t)) quadratic in t: central differences are exact for quadratics."""
    t = np.arange(n) * dt
    k = k_coef[0] + k_coef[1] * t + k_coef[2] * t**2
    d = d_coef[0] + d_coef[1] * t + d_coef[2] * t**2
    extra = {}
    if b_coef is not None:
        extra["b"] = b_coef[0] + b_coef[1] * t + b_coef[2] * t**2
    return Profile(t=t, axes={"x": AxisProfile(k=k, d=d, mass=m, extra=extra)})


K, D = (10.0, 3.0, -0.5), (2.0, 0.4, 0.05)


def analytic(t, m):
    k = K[0] + K[1] * t + K[2] * t**2
    kd = K[1] + 2 * K[2] * t
    d = D[0] + D[1] * t + D[2] * t**2
    dd = D[1] + 2 * D[2] * t
    ddd = 2 * D[2]
    return k, kd, d, dd, ddd


@pytest.mark.parametrize("storage_name", ["v1", "v2", "v4"])
def test_margins_equal_analytic_expressions(storage_name):
    m = 2.0
    prof = quadratic_profile(K, D, m=m)
    t = prof.t[1:-1]
    k, kd, d, dd, ddd = analytic(t, m)
    cert = check(prof, storage_name)
    got = {c.condition: c.margin for c in cert.margins}
    alpha = profile_alpha(prof)
    assert alpha == pytest.approx(prof.axes["x"].d.min() / m)
    want = {
        "v1": {"(5)": -kd, "d>=0": d},
        "v2": {"(12)": d - alpha * m, "(13)": 2 * alpha * k - kd - alpha * dd},
        "v4": {"(29)": k - dd, "(30)": 2 * d / m * (k - dd) - kd + ddd},
    }[storage_name]
    for cond, w in want.items():
        np.testing.assert_allclose(got[cond], w, rtol=1e-9, atol=1e-9)


def test_v3_with_b_equal_d_is_half_v4_and_with_alpha_m_is_half_v2():
    m = 2.0
    base = quadratic_profile(K, D, m=m)
    alpha = profile_alpha(base)
    as_v4 = quadratic_profile(K, D, m=m, b_coef=D)
    c3 = {c.condition: c.margin for c in check(as_v4, "v3").margins}
    c4 = {c.condition: c.margin for c in check(base, "v4").margins}
    np.testing.assert_allclose(c3["(27)"], 0.5 * c4["(30)"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c3["(25)"], c4["(29)"], rtol=1e-12, atol=1e-12)
    as_v2 = quadratic_profile(K, D, m=m, b_coef=(alpha * m, 0.0, 0.0))
    c3 = {c.condition: c.margin for c in check(as_v2, "v3", alpha=alpha).margins}
    c2 = {c.condition: c.margin for c in check(base, "v2", alpha=alpha).margins}
    np.testing.assert_allclose(c3["(27)"], 0.5 * c2["(13)"], rtol=1e-12, atol=1e-12)
    # (26) is evaluated at every sample, (12) at the interior ones
    np.testing.assert_allclose(c3["(26)"][1:-1], c2["(12)"], rtol=1e-12, atol=1e-12)


def test_v3_b_above_d_at_an_end_sample_fails_26():
    """(26) d - b >= 0 and b > 0 are checked at every sample, t_0 and t_N included: a b above d
    at the last sample only (r9-187-end of the random suite: 0.0155 N s/m, which the interior
    check did not see) fails (26), at t_N, with one violation; at the first sample the same."""
    prof = quadratic_profile((10.0, 0.0, 0.0), (2.0, 0.0, 0.0), b_coef=(1.9, 0.0, 0.0))
    assert check(prof, "v3").holds
    for i in (-1, 0):
        ax = prof.axes["x"]
        b = np.array(ax.extra["b"], float)
        b[i] = ax.d[i] + 0.0155
        bad = Profile(t=prof.t, axes={"x": replace(ax, extra={"b": b})})
        cert = check(bad, "v3")
        assert not cert.holds
        row = next(r for r in cert.rows() if r["condition"] == "(26)")
        assert not row["holds"] and row["violations"] == 1
        assert row["t_min_s"] == pytest.approx(prof.t[i])
        assert row["min_margin"] == pytest.approx(-0.0155)
        assert all(r["holds"] for r in cert.rows() if r["condition"] != "(26)")
    b = np.array(prof.axes["x"].extra["b"], float)
    b[-1] = 0.0
    cert = check(Profile(t=prof.t, axes={"x": replace(prof.axes["x"], extra={"b": b})}), "v3")
    assert not next(r for r in cert.rows() if r["condition"] == "b>0")["holds"]


def test_v3_without_b_column_tries_b_equal_d_and_alpha_m():
    # decreasing stiffness, constant damping: V4 holds (kdot <= 0), so V3 holds with b = d
    prof = quadratic_profile((10.0, -1.0, 0.0), (2.0, 0.0, 0.0))
    cert = check(prof, "v3")
    assert cert.holds
    assert cert.margins[0].note in ("b = d", "b = alpha m")


def test_constant_impedance_passes_every_storage():
    prof = quadratic_profile((10.0, 0.0, 0.0), (3.0, 0.0, 0.0))
    for s in ("v1", "v2", "v3", "v4"):
        assert check(prof, s).holds, s


def test_tells_passive_from_non_passive():
    """A linear stiffness ramp k = k0 + c t with constant damping: (30) reads 2 d k / m - c >= 0,
    tightest at the first interior sample (t = dt, the smallest k), so the largest passing slope
    is c* = (2 d k0 / m) / (1 - 2 d dt / m): 1 % under passes V4, 1 % over fails."""
    m, d, k0, dt, n = 4.0, 3.0, 20.0, 0.002, 500
    limit = (2 * d * k0 / m) / (1 - 2 * d * dt / m)
    for c, holds in ((0.99 * limit, True), (1.01 * limit, False)):
        t = np.arange(n) * dt
        prof = Profile(t=t, axes={"x": AxisProfile(k=k0 + c * t, d=np.full(n, d), mass=m)})
        cert = check(prof, "v4")
        assert cert.holds is holds
        c30 = next(x for x in cert.margins if x.condition == "(30)")
        assert c30.t_min == pytest.approx(dt)
        assert c30.min_margin == pytest.approx(2 * d * (k0 + c * dt) / m - c, rel=1e-9)
        # V1 never holds on a rise
        assert not check(prof, "v1").holds


def test_tolerance_is_relative_to_scale():
    """A ramp k = ka + c (t - dt) whose (30) margin at the first interior sample is -1e-7 of the
    scale 2 d ka / m: inside rtol = 1e-6, outside rtol = 0."""
    m, d, ka, dt, n = 4.0, 3.0, 20.0, 0.002, 50
    t = np.arange(n) * dt
    c = 2 * d * ka / m * (1 + 1e-7)
    prof = Profile(t=t, axes={"x": AxisProfile(k=ka + c * (t - dt), d=np.full(n, d), mass=m)})
    c30 = next(x for x in check(prof, "v4").margins if x.condition == "(30)")
    assert c30.min_relative == pytest.approx(-1e-7, rel=1e-3)
    assert check(prof, "v4", rtol=1e-6).holds
    assert not check(prof, "v4", rtol=0.0).holds


def _zero_damping_rise(rel_rise, n=400, dt=0.002, k0=40.0, m=2.0):
    """k rising by ``rel_rise`` of k per sample from the fifth sample on, d = 0 throughout: the
    scale of (13) (alpha = 0), (5) and (30) is 0 at every sample."""
    t = np.arange(n) * dt
    k = k0 * (1.0 + rel_rise) ** np.maximum(np.arange(n) - 4, 0)
    return Profile(t=t, axes={"x": AxisProfile(k=k, d=np.zeros(n), mass=m)})


@pytest.mark.parametrize("storage_name, cond", [("v2", "(13)"), ("v1", "(5)"), ("v4", "(30)")])
@pytest.mark.parametrize("rel_rise", [1e-12, 1e-9, 1e-3])
def test_zero_scale_relative_margin_is_the_rise_per_sample_and_still_fails(storage_name, cond, rel_rise):
    """Where the scale is 0 on the whole axis the relative margin is -kdot dt / k (the reference
    scale k/dt; the floor 1e-300 gave values like -1e288); the verdict is the exact one: any rise
    fails, also one of 1e-12 per sample, with rtol 0 and 1e-6 alike."""
    prof = _zero_damping_rise(rel_rise)
    for rtol in (1e-6, 0.0):
        cert = check(prof, storage_name, rtol=rtol, alpha=0.0 if storage_name == "v2" else None)
        c = next(x for x in cert.margins if x.condition == cond)
        assert not c.holds and not cert.holds
        assert c.zero_scale and c.n_violations == prof.n_samples - 2 - 3  # kdot > 0 at n = 4 .. N - 1
        k = prof.axes["x"].k[1:-1]
        np.testing.assert_allclose(c.relative, c.margin * prof.dt / k, rtol=1e-12)
        # (k_{n+1} - k_{n-1}) / (2 k_n) = ((1 + r) - 1/(1 + r)) / 2 on the geometric rise
        r = rel_rise
        assert c.min_relative == pytest.approx(-((1 + r) - 1 / (1 + r)) / 2, rel=1e-3)
        row = next(x for x in cert.rows() if x["condition"] == cond)
        assert row["relative_to"] == "reference" and row["min_relative"] == c.min_relative


def test_zero_scale_constant_and_falling_profiles_hold_exactly():
    for prof in (_zero_damping_rise(0.0), _zero_damping_rise(-1e-3)):
        cert = check(prof, "v2", alpha=0.0)
        c13 = next(x for x in cert.margins if x.condition == "(13)")
        assert cert.holds and c13.zero_scale and c13.min_relative >= 0.0


def test_relative_margin_where_the_scale_is_not_zero_is_unchanged():
    prof = quadratic_profile(K, D)
    for s in ("v1", "v2", "v3", "v4"):
        for c in check(prof, s).margins:
            assert not c.zero_scale
            top = np.max(np.abs(c.scale))
            np.testing.assert_array_equal(c.relative, c.margin / np.maximum(np.abs(c.scale), 1e-6 * top))
            assert next(r for r in check(prof, s).rows() if r["condition"] == c.condition)["relative_to"] == "scale"


def test_storage_functions_are_special_cases_of_v3():
    rng = np.random.default_rng(0)
    e, ed = rng.normal(size=50), rng.normal(size=50)
    k, d, m, ddot = rng.uniform(1, 10, 50), rng.uniform(1, 5, 50), 3.0, rng.normal(size=50)
    np.testing.assert_allclose(storage.v3(e, ed, k, d, m, d, ddot), storage.v4(e, ed, k, d, m, ddot))
    alpha = 0.2
    np.testing.assert_allclose(storage.v3(e, ed, k, d, m, alpha * m, 0.0), storage.v2(e, ed, k, d, m, alpha))
    np.testing.assert_allclose(storage.port_variable(e, ed, alpha * m, m), ed + alpha * e)


def test_storage_balance_of_a_constant_impedance_free_response_is_non_negative():
    """m e'' + d e' + k e = 0 from rest offset: no port power, every storage decreases."""
    from scipy.integrate import solve_ivp

    m, d, k = 2.0, 1.5, 30.0
    t = np.linspace(0, 10, 5001)
    sol = solve_ivp(lambda _t, x: [x[1], -(d * x[1] + k * x[0]) / m], (0, 10), [0.1, 0.0], t_eval=t,
                    rtol=1e-10, atol=1e-12)
    e, ed = sol.y
    zero = np.zeros_like(t)
    for V in (storage.v1(e, ed, k, m), storage.v2(e, ed, k, d, m, d / m), storage.v4(e, ed, k, d, m, 0.0)):
        bal = storage.storage_balance(t, ed, zero, V)
        assert bal.min() >= -1e-9
        assert bal[-1] > 0
