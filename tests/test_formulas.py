"""The condition formulas of vicopt.formulas against the paper's conditions written out here, on
floats, numpy arrays and CasADi SX, and their forward-rate forms (the streaming filters') against
the central-difference forms (the checker's and the designer's)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vicopt import formulas
from vicopt.designer.storages import Stencil
from vicopt.designer.storages import v2 as design_v2
from vicopt.designer.storages import v3 as design_v3
from vicopt.designer.storages import v4 as design_v4

RNG = np.random.default_rng(20261215)


def _samples(n=200):
    """Three consecutive samples (n-1, n, n+1) of k [N/m], d, b [N s/m] per case, and m, dt."""
    k = RNG.uniform(0.5, 500.0, (3, n))
    d = RNG.uniform(0.1, 60.0, (3, n))
    b = d * RNG.uniform(0.2, 1.0, (3, n))
    return k, d, b, 2.5, 2e-3


def _central(x, dt):
    return (x[2] - x[0]) / (2 * dt), (x[2] - 2 * x[1] + x[0]) / dt ** 2


def _by_hand(k, d, b, m, dt, alpha):
    """(5), (13), (25)-(27), (29), (30) at the centre sample, from the paper, with the checker's differences."""
    kd, _ = _central(k, dt)
    dd, ddd = _central(d, dt)
    bd, bdd = _central(b, dt)
    K, D, B = k[1], d[1], b[1]
    c = K + B * (D - B) / m - bd
    cdot = kd + (bd * (D - B) + B * (dd - bd)) / m - bdd
    return {"(5)": -kd, "d>=0": D, "(12)": D - alpha * m, "(13)": 2 * alpha * K - kd - alpha * dd,
            "(25)": c, "(26)": D - B, "(27)": (B / m) * (K - bd) - cdot / 2,
            "(29)": K - dd, "(30)": 2 * (D / m) * (K - dd) - kd + ddd}


def _formulas(k, d, b, m, dt, alpha):
    kd, _ = _central(k, dt)
    dd, ddd = _central(d, dt)
    bd, bdd = _central(b, dt)
    out = {}
    out.update(formulas.v1(k[1], d[1], kd, m))
    out.update(formulas.v2(k[1], d[1], kd, dd, m, alpha))
    out.update(formulas.v3(k[1], d[1], b[1], kd, dd, bd, bdd, m))
    out.update(formulas.v4(k[1], d[1], kd, dd, ddd, m))
    return out


def _close(a, b, scale):
    return np.max(np.abs(np.asarray(a, float) - np.asarray(b, float)) / scale)


def test_every_condition_matches_the_paper_on_arrays_and_floats():
    k, d, b, m, dt = _samples()
    alpha = 0.7
    hand = _by_hand(k, d, b, m, dt, alpha)
    got = _formulas(k, d, b, m, dt, alpha)
    assert set(got) == set(hand) == set(formulas.FORMULAS)
    for name, (margin, scale) in got.items():
        big = np.abs(hand[name]) + 1e3 * np.abs(scale) + 1.0
        assert _close(margin, hand[name], big) < 1e-12, name
        assert np.all(np.asarray(scale) >= 0), name
    # plain floats give the same numbers as the arrays
    j = 17
    one = _formulas(k[:, j], d[:, j], b[:, j], m, dt, alpha)
    for name, (margin, _) in one.items():
        assert isinstance(float(margin), float) and margin == pytest.approx(float(got[name][0][j]), rel=1e-13, abs=1e-9)


def test_casadi_sx_evaluates_the_same_formulas():
    """The designer's constraints are these formulas on SX: the stencil's SX functions, evaluated,
    give the paper's conditions written out here."""
    k, d, b, m, dt = _samples(40)
    alpha = 0.7
    hand = _by_hand(k, d, b, m, dt, alpha)
    zk, zd, zb = ca.SX.sym("k", 3), ca.SX.sym("d", 3), ca.SX.sym("b", 3)
    st = Stencil(k=tuple(zk[i] for i in range(3)), d=tuple(zd[i] for i in range(3)), b=tuple(zb[i] for i in range(3)),
                 mass=m, dt=dt, alpha=alpha, k_max=500.0, d_max=60.0, free_damping=False)
    conds = design_v4(st) + design_v2(st) + design_v3(st)
    fun = ca.Function("c", [zk, zd, zb], [ca.vertcat(*[c.expr for c in conds])])
    names = [c.name for c in conds]
    for j in range(k.shape[1]):
        vals = np.asarray(fun(k[:, j], d[:, j], b[:, j])).ravel()
        for name, v in zip(names, vals, strict=True):
            if name in hand:
                ref = hand[name][j]
                assert v == pytest.approx(ref, rel=1e-11, abs=1e-9 * (1 + abs(ref))), name
    # the per-period (13) of V2: (13) with the forward and the backward difference of the period
    i = names.index("(13) period n")
    for j in range(5):
        v = np.asarray(fun(k[:, j], d[:, j], b[:, j])).ravel()[i]
        kp, dp = (k[2, j] - k[1, j]) / dt, (d[2, j] - d[1, j]) / dt
        assert v == pytest.approx(2 * alpha * k[1, j] - kp - alpha * dp, rel=1e-12)


def test_forward_rate_forms_equal_the_central_difference_forms():
    """The streaming filters' (29), (30) and (13) at sample n, written in the next period's
    forward rates, are the checker's conditions at n (formulas.v4_forward, v2_forward_cap)."""
    k, d, b, m, dt = _samples()
    alpha = 0.7
    hand = _by_hand(k, d, b, m, dt, alpha)
    for j in range(k.shape[1]):
        v_p, v = (k[1, j] - k[0, j]) / dt, (k[2, j] - k[1, j]) / dt
        w_p, w = (d[1, j] - d[0, j]) / dt, (d[2, j] - d[1, j]) / dt
        w29, c_d, c_k, c0 = formulas.v4_forward(k[1, j], d[1, j], v_p, w_p, m, dt)
        s30 = abs(c_d * w) + abs(c_k * v) + abs(c0)
        assert c_d * w + c_k * v + c0 == pytest.approx(hand["(30)"][j], abs=1e-12 * s30)
        assert (w29 - w) / 2 == pytest.approx(hand["(29)"][j], abs=1e-12 * (abs(w29) + abs(w)))
        r_p, r = v_p + alpha * w_p, v + alpha * w
        cap = formulas.v2_forward_cap(k[1, j], r_p, alpha)
        assert (cap - r) / 2 == pytest.approx(hand["(13)"][j], abs=1e-12 * (abs(cap) + abs(r)))


def test_held_forward_form_equals_v3_held():
    k, d, _, m, dt = _samples()
    for j in range(k.shape[1]):
        v_p, w_p, w = (k[1, j] - k[0, j]) / dt, (d[1, j] - d[0, j]) / dt, (d[2, j] - d[1, j]) / dt
        s, a0, c_w = formulas.v3_held_forward(k[1, j], d[1, j], v_p, w_p, m, dt)
        for beta in (1.0, 0.97):
            margin, scale = formulas.v3_held(k[1, j] - dt * v_p, k[1, j], d[1, j] - dt * w_p, d[1, j],
                                             d[1, j] + dt * w, m, dt, beta)
            size = abs(beta * a0) + abs(beta * c_w * w) + abs(v_p)
            assert beta * (a0 + c_w * w) - v_p == pytest.approx(margin, abs=1e-11 * size)
            assert beta * s == pytest.approx(scale, rel=1e-13)


def test_v4_coefficients_are_30_along_a_straight_transition():
    """(31): along k = k0 + g dk, d = d0 + g dd, -(30) = -a1 gddot + (a2 + a3 g) gdot - (a4 g + a5 g^2 + a6)."""
    for _ in range(50):
        k0, d0, dk, dd, m = RNG.uniform(0.5, 50), RNG.uniform(0.1, 10), RNG.uniform(-40, 40), RNG.uniform(-8, 8), 3.0
        g, gd, gdd = RNG.uniform(0, 1), RNG.uniform(-5, 5), RNG.uniform(-50, 50)
        a1, a2, a3, a4, a5, a6 = formulas.v4_coefficients(k0, d0, dk, dd, m)
        k, d = k0 + g * dk, d0 + g * dd
        v30 = 2 * (d / m) * (k - gd * dd) - gd * dk + gdd * dd
        lhs = -a1 * gdd + (a2 + a3 * g) * gd - (a4 * g + a5 * g * g + a6)
        assert lhs == pytest.approx(-v30, abs=1e-10 * (1 + abs(v30)))


def test_v3_held_end_is_the_e_direction_of_the_last_period_of_the_held_storage():
    """formulas.v3_held_end against the held V3 storage built by vicopt.sampled.held_storage
    (P_n = [[p_n, b_n], [b_n, m]], the last one p_N = b_N^2/m): 2 X_{N-1} =
    2 b_bar k_{N-1}/m - (p_N - p_{N-1})/dt, and the interior formula v3_held at every other period."""
    from vicopt.formulas import v3_held, v3_held_end
    from vicopt.sampled import held_storage
    rng = np.random.default_rng(5)
    m, dt = 3.0, 2e-3
    k = 50.0 + np.cumsum(rng.uniform(0.0, 2.0, 40))
    d = 2 * 0.7 * np.sqrt(m * k)
    P, eps = held_storage(k, d, m, dt)
    p, b = P[:, 0, 0], P[:, 0, 1]
    assert np.isclose(p[-1], b[-1] ** 2 / m, rtol=1e-12)
    two_x = (b[:-1] + b[1:]) * k[:-1] / m - (p[1:] - p[:-1]) / dt
    got_end, scale_end = v3_held_end(k[-2], d[-2], d[-1], m, dt, 1.0 - eps)
    assert np.isclose(got_end, two_x[-1], rtol=1e-9, atol=1e-9 * abs(scale_end))
    got, _ = v3_held(k[:-2], k[1:-1], d[:-2], d[1:-1], d[2:], m, dt, 1.0 - eps)
    assert np.allclose(got, two_x[:-1], rtol=1e-9, atol=1e-9 * abs(scale_end))


def test_the_smooth_filter_takes_its_conditions_from_formulas(monkeypatch):
    """The smooth V4 filter's step evaluates (29)-(31) and the held storage's (27) through
    vicopt.formulas, the module the checker and the designer use, not a copy of them: each
    formula it needs is called during a rise (a step that wrote them out would leave the
    counters at 0)."""
    from vicopt.filters import smooth

    calls = {}
    for name in ("v4_coefficients", "v4_forward", "v3_held_forward"):
        real = getattr(formulas, name)

        def counted(*args, _real=real, _name=name):
            calls[_name] = calls.get(_name, 0) + 1
            return _real(*args)

        monkeypatch.setattr(smooth, name, counted)
    f = smooth.SmoothV4Filter(mass=1.0, beta=10.0, dt=0.002, k_init=10.0, d_init=2.0, k_max=200.0, d_max=20.0)
    for _ in range(50):
        f.step(200.0, 20.0)
    assert set(calls) == {"v4_coefficients", "v4_forward", "v3_held_forward"} and min(calls.values()) > 0
