"""V3 designs passive as the controller applies them: the held V3 storage with the design's own b
(``check_sampled(profile, "v3")``, docs/sampled.md "A V3 profile's own b").

The design conditions of storages.v3 with a held plan (formulas.v3_held_b, v3_held_b_end,
v3_held_b_state) against the storage the check builds (vicopt.sampled.held_storage_b) and
against the V4 form (formulas.v3_held, b = beta d); then V3 designs of random-suite problems of
every class: each axis passes the held check with its own b (on main before these conditions
all of these failed it: worst periods -1.3e-4 .. -2.4e-2), V3's sample certificate, (26) at
every sample (r9-187 had b > d at its last sample) and ISE at most the smooth V4 filter's.
"""

from __future__ import annotations

import numpy as np
import pytest

from vicopt import formulas
from vicopt.conditions import check
from vicopt.designer import design, resolve
from vicopt.designer.certify import held_applies
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from vicopt.sampled import check_sampled, held_storage_b
from suite_util import rp

RNG = np.random.default_rng(20261215)


def _axis(n=60):
    m, dt = 3.0, 2e-3
    k = 50.0 + np.cumsum(RNG.uniform(-1.0, 2.0, n))
    d = 2 * 0.7 * np.sqrt(m * k) * (1 + 0.05 * RNG.uniform(-1, 1, n))
    b = d * RNG.uniform(0.3, 0.95, n)  # a b of its own, not tied to d
    return k, d, b, m, dt


def test_held_b_forms_are_those_of_the_storage_the_check_builds():
    """2 X_n = 2 b_bar k_n/m - (p_{n+1} - p_n)/dt with P of held_storage_b (p_N = b_N^2/m at the
    last period), and the storage condition p_n - b_n^2/m."""
    k, d, b, m, dt = _axis()
    P = held_storage_b(k, d, b, m, dt)
    p = P[:, 0, 0]
    two_x = (b[:-1] + b[1:]) * k[:-1] / m - (p[1:] - p[:-1]) / dt
    got, scale = formulas.v3_held_b(k[:-2], k[1:-1], d[:-2], d[1:-1], b[:-2], b[1:-1], b[2:], m, dt)
    np.testing.assert_allclose(got, two_x[:-1], rtol=1e-9, atol=1e-9 * np.max(scale))
    np.testing.assert_allclose(scale, (b[:-2] + b[1:-1]) * k[:-2] / m, rtol=1e-15)
    end, s_end = formulas.v3_held_b_end(k[-2], d[-2], b[-2], b[-1], m, dt)
    assert end == pytest.approx(two_x[-1], rel=1e-9, abs=1e-9 * s_end)
    st = formulas.v3_held_b_state(k[:-1], d[:-1], b[:-1], b[1:], m, dt)
    np.testing.assert_allclose(st["storage"][0], p[:-1] - b[:-1] ** 2 / m, rtol=1e-9, atol=1e-9 * np.max(k))
    np.testing.assert_allclose(st["b_n"][0], d[:-1] - b[:-1], rtol=1e-15)
    np.testing.assert_allclose(st["b_n+1"][0], d[:-1] - b[1:], rtol=1e-15)


def test_held_b_forms_with_b_proportional_to_d_are_the_v4_forms():
    k, d, _, m, dt = _axis()
    beta = 1.0 - 3e-3
    b = beta * d
    got, s = formulas.v3_held_b(k[:-2], k[1:-1], d[:-2], d[1:-1], b[:-2], b[1:-1], b[2:], m, dt)
    want, s4 = formulas.v3_held(k[:-2], k[1:-1], d[:-2], d[1:-1], d[2:], m, dt, beta)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.max(s))
    np.testing.assert_allclose(s, s4, rtol=1e-14)
    got, _ = formulas.v3_held_b_end(k[-2], d[-2], b[-2], b[-1], m, dt)
    want, _ = formulas.v3_held_end(k[-2], d[-2], d[-1], m, dt, beta)
    assert got == pytest.approx(want, rel=1e-9, abs=1e-9 * s[-1])


def test_design_conditions_carry_the_held_forms_and_26_at_the_last_sample():
    """storages.v3: without a held plan (25)-(27) with (26) also on the stage centred at N; with
    one, "held b" in place of (26) (b_n <= (1 - eps) smin(d_{n-1}, d_n), which implies d_n - b_n
    and d_{n-1} - b_n >= eps d) and the two other held conditions, each also for the grid's last
    period."""
    import casadi as ca

    from vicopt.designer.storages import Stencil, v3

    z = ca.SX.sym("z", 9)
    tri = lambda i: (z[i], z[i + 3], z[i + 6])  # noqa: E731
    base = dict(k=tri(0), d=tri(1), b=tri(2), mass=3.0, dt=2e-3, alpha=1.0, k_max=100.0, d_max=30.0,
                free_damping=True)
    plain = v3(Stencil(**base))
    assert [c.name for c in plain] == ["(25)", "(26)", "(27)"]
    assert plain[1].end is not None and plain[0].end is None and plain[2].end is None
    eps = 2e-4
    held = v3(Stencil(**base, held_b_margin=eps))
    names = [c.name for c in held]
    assert names == ["(25)", "held b", "(27)", "(27) held b", "held storage b"]
    assert all(held[i].end is not None for i in (1, 3, 4))
    f = ca.Function("f", [z], [ca.vertcat(*[held[i].expr for i in (1, 3, 4)]),
                               ca.vertcat(*[held[i].end[0] for i in (1, 3, 4)])])
    k, d, b, m, dt = _axis(3)
    vals, ends = (np.asarray(x).ravel() for x in f(np.r_[k[0], d[0], b[0], k[1], d[1], b[1], k[2], d[2], b[2]]))
    assert vals[1] == pytest.approx(formulas.v3_held_b(k[0], k[1], d[0], d[1], b[0], b[1], b[2], m, dt)[0])
    assert ends[1] == pytest.approx(formulas.v3_held_b_end(k[0], d[0], b[0], b[1], m, dt)[0])
    st = formulas.v3_held_b_state(k[0], d[0], b[0], b[1], m, dt)
    assert vals[2] == pytest.approx(st["storage"][0])
    # "held b" >= 0 implies d_n - b_n and d_{n-1} - b_n >= eps d (hence (26)); at equal dampings it
    # is b_n <= (1 - eps)^2 d
    ok = RNG.uniform(0.5, 2.0, (2, 2000))
    for a_, c_ in ok.T:
        bb = RNG.uniform(0.9, 1.0) * min(a_, c_)
        v = np.asarray(f(np.r_[1.0, a_, 0.0, 1.0, c_, bb, 1.0, 1.0, 1.0])[0]).ravel()[0]
        if v >= 0:
            assert c_ - bb >= eps * c_ * (1 - 1e-12) and a_ - bb >= eps * a_ * (1 - 1e-12)
    v = np.asarray(f(np.r_[1.0, 2.0, 0.0, 1.0, 2.0, 2.0 * (1 - eps) ** 2, 1.0, 1.0, 1.0])[0]).ravel()[0]
    assert v == pytest.approx(0.0, abs=1e-12)


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    return rp.suite(tmp_path_factory.mktemp("suite_csv"), count=188)


# one or two of each class: edge-first-last, continuous, end (r9-187: b > d at its last sample
# before (26) was a condition there), explicit damping (r9-156: the force direction needs
# d_n - b_{n+1} >= 0, not only the mean of b below d), steps
@pytest.mark.parametrize("i", [18, 49, 12, 187, 106, 156, 0])
def test_v3_design_passes_the_held_check_with_its_own_b(suite, i):
    problem = problem_from_dict(suite[i][1])
    res = design(problem, resolve(problem, {"storage": "v3"}))
    assert res.success, res.detail
    prof = res.profile
    assert check(prof, "v3", alpha=res.alpha).holds
    t = prof.t
    for n, ax in prof.axes.items():
        b = np.asarray(ax.extra["b"], float)
        assert np.all(b > 0) and np.all(b <= ax.d), n  # (26) at every sample, the ends included
        assert held_applies(t, problem.desired_axis(n), ax), n
    held = check_sampled(prof, "v3")
    assert held.holds, [(a.axis, a.min_margin, a.t_min, a.n_violations, a.reason) for a in held.axes]
    assert res.ise <= ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
    assert all("held certificate" not in (r.note or "") for r in res.axes.values())


def test_compare_reports_the_v3_design_held_with_its_own_b(suite):
    """compare's column "sampled V3 (own b)": the held check on the row's own b column, the V3
    design's verdict; n/a for a profile without b (the smooth filter)."""
    from vicopt.reports.compare import markdown, table_row

    problem = problem_from_dict(suite[18][1])
    res = design(problem, resolve(problem, {"storage": "v3"}))
    desired = problem.desired_profile()
    rows = [table_row("offline V3", res.profile, desired, 0.0),
            table_row("smooth V4 filter", filter_problem(problem, "v4-smooth"), desired, 0.0)]
    for r in rows:
        r.update(cl_v4_balance_min_J=0.0, cl_v4_drawdown_J=0.0, tank_blocked_fraction="",
                 cl_tank_storage_drawdown_J="")
    held = check_sampled(res.profile, "v3")
    assert rows[0]["sampled_holds_v3"] is True and rows[0]["sampled_min_v3"] == held.min_margin
    assert rows[1]["sampled_holds_v3"] == "" and np.isnan(rows[1]["sampled_min_v3"])
    lines = markdown(rows, "t").splitlines()
    col = lines[2].split(" | ").index("sampled V3 (own b)")
    assert lines[4].split(" | ")[col].endswith("ok") and lines[5].split(" | ")[col] == "n/a"
