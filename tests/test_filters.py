"""The online filters against the paper (docs/conditions-and-filters.md §3): coefficients, closed forms, an independent
implementation, streaming = batch, the paper's Fig. 1 claim and the section 4 fact."""

from __future__ import annotations


import numpy as np
import pytest
from hypothesis import given

from conftest import make_problem, random_problems
from vicopt.conditions import check
from vicopt.filters import TwoLevelFilter, filter_problem, make_stepper, run, run_two_level
from vicopt.filters.segment import Segment
from vicopt.metrics import step_times


# ------------------------------------------------------------------ coefficients
def test_coefficients_match_theory():
    m, k0, d0, k1, d1, alpha = 10.0, 2.0, 0.9, 22.0, 3.0, 0.09
    s = Segment(k0, d0, k1, d1, m, alpha)
    dk, dd = k1 - k0, d1 - d0
    assert s.a1 == pytest.approx(dd)
    assert s.a2 == pytest.approx(dk + 2 * d0 * dd / m)
    assert s.a3 == pytest.approx(2 * dd**2 / m)
    assert s.a4 == pytest.approx(2 * (d0 * dk + k0 * dd) / m)
    assert s.a5 == pytest.approx(2 * dk * dd / m)
    assert s.a6 == pytest.approx(2 * k0 * d0 / m)
    assert s.v2a == pytest.approx(2 * alpha * dk / (alpha * dd + dk))
    assert s.v2b == pytest.approx(2 * alpha * k0 / (alpha * dd + dk))
    # below (35) the paper prints a2 a4 - a3 a6 = (4/m^2) dk (m/2 d0 + dd k0 + d0^2 dd); expanding
    # the coefficients gives (4/m^2) dk (m/2 d0 dk + m/2 k0 dd + d0^2 dd) (a typo in the paper:
    # the sign argument, >= 0 when dk, dd >= 0, is unchanged)
    assert s.a2 * s.a4 - s.a3 * s.a6 == pytest.approx(
        4 / m**2 * dk * (m / 2 * d0 * dk + m / 2 * k0 * dd + d0**2 * dd))
    for g in (0.0, 0.3, 1.0):
        k, d, sl = k0 + g * dk, d0 + g * dd, dd / dk
        # intrinsic form (docs/conditions-and-filters.md §3): h3 is kdot <= (2/m) k d / (1 + (2/m) s d), h2 is ddot <= k
        assert s.h3(g) * dk == pytest.approx((2 / m) * k * d / (1 + (2 / m) * sl * d))
        assert s.h2(g) * dd == pytest.approx(k)
        assert s.v2_bound(g) == pytest.approx(s.v2a * g + s.v2b)
        # (31) with gammaddot = 0 (its -a1 gammaddot term vanishes) is an equality on h3
        assert (s.a2 + s.a3 * g) * s.h3(g) - (s.a4 * g + s.a5 * g**2 + s.a6) == pytest.approx(0, abs=1e-12)


def test_h3_rise_closed_form_when_damping_constant():
    """dd = 0: h3 = (2 d0/m)(gamma + k0/dk), so on the h3 branch k = k0 e^(2 d0 t / m);
    forward Euler gives exactly k0 (1 + 2 d0 dt / m)^n."""
    m, k0, k1, d0, beta, dt = 4.0, 10.0, 500.0, 3.0, 50.0, 1e-3
    f = TwoLevelFilter("v4", k0, d0, k1, d0, m, beta, dt)
    n = 400
    gam = run_two_level(f, np.ones(n))
    k = k0 + gam * (k1 - k0)
    nn = np.arange(n)
    discrete = k0 * (1 + 2 * d0 * dt / m) ** nn
    below_target = k < k1 - 1e-9
    beta_rate = beta * (k1 - k)
    h3_rate = 2 * d0 / m * k
    on_h3 = h3_rate < beta_rate
    assert on_h3[:50].all()
    np.testing.assert_allclose(k[on_h3 & below_target], discrete[on_h3 & below_target], rtol=1e-12)
    cont = k0 * np.exp(2 * d0 * nn * dt / m)
    assert np.max(np.abs(k[on_h3] - cont[on_h3]) / cont[on_h3]) < 2 * d0 / m * dt * (2 * d0 / m * n * dt)


# ------------------------------------------------------------- independent reference
def reference_filter(law, kbar, dbar, m, beta, dt, alpha=0.0):
    """Independent re-implementation in the intrinsic (k, d) form of docs/conditions-and-filters.md §3.

    On each segment (re-anchored at each level change) d moves along the line of slope
    s = dd/dk and k moves towards its target with direction sigma = sign(dk) at a speed r >= 0;
    kdot = sigma r. The first-order conditions, written on kdot:
    V4 (30) without d-double-dot: kdot (1 + (2/m) s d) <= (2/m) k d; (29): s kdot <= k;
    V2 (13): kdot (1 + alpha s) <= 2 alpha k. Each one bounds r where its left-hand side grows
    with r; the beta branch gives r <= beta |k1 - k|. Forward Euler at dt, never past the target.
    """
    n = len(kbar)
    k = np.empty(n)
    d = np.empty(n)
    kc, dc = float(kbar[0]), float(dbar[0])
    tk, td = kc, dc
    k0 = kc
    d0 = dc
    for i in range(n):
        k[i], d[i] = kc, dc
        if kbar[i] != tk or dbar[i] != td:
            tk, td, k0, d0 = float(kbar[i]), float(dbar[i]), kc, dc
        dk = tk - k0
        if dk == 0:
            continue
        s = (td - d0) / dk
        sigma = 1.0 if dk > 0 else -1.0
        r = beta * abs(tk - kc)
        if law == "v4":
            lhs = sigma * (1 + (2 / m) * s * dc)
            if lhs > 0:
                r = min(r, (2 / m) * kc * dc / lhs)
            if sigma * s > 0:
                r = min(r, kc / abs(s))
        else:
            lhs = sigma * (1 + alpha * s)
            if lhs > 0:
                r = min(r, 2 * alpha * kc / lhs)
        kn = kc + dt * sigma * r
        kn = min(kn, tk) if dk > 0 else max(kn, tk)
        kc = kn
        dc = d0 + s * (kc - k0)
    return k, d


@given(random_problems(explicit_damping=False))
def test_paper_filters_match_independent_reference(data):
    problem = make_problem(data)
    for law in ("v2", "v4"):
        prof = filter_problem(problem, law)
        alpha = problem.alpha() if law == "v2" else 0.0
        for name in problem.axes:
            des = problem.desired_axis(name)
            kr, dr = reference_filter(law, des.k, des.d, des.mass, problem.beta, problem.dt, alpha)
            span = des.k.max() - des.k.min()
            err = np.max(np.abs(prof.axes[name].k - kr)) / span
            assert err < 1e-4, (law, name, err)
            dspan = max(des.d.max() - des.d.min(), 1e-12)
            assert np.max(np.abs(prof.axes[name].d - dr)) / dspan < 1e-4


def test_two_level_equals_multi_level(paper_problem):
    des = paper_problem.desired_axis("x")
    lo, hi = des.k.min(), des.k.max()
    d_lo, d_hi = des.d.min(), des.d.max()
    gbar = (des.k - lo) / (hi - lo)
    for law in ("v2", "v4"):
        alpha = paper_problem.alpha()
        two = TwoLevelFilter(law, lo, d_lo, hi, d_hi, des.mass, paper_problem.beta, paper_problem.dt, alpha)
        g2 = run_two_level(two, gbar)
        multi = filter_problem(paper_problem, law)
        np.testing.assert_allclose(multi.gamma("x", lo, hi), g2, rtol=0, atol=1e-9)


# ------------------------------------------------------------- streaming = batch
@pytest.mark.parametrize("method", ["v2", "v4", "v4-smooth"])
def test_streaming_equals_batch_exactly(method):
    from vicopt.problem import load_problem
    from conftest import PROBLEMS

    problem = load_problem(PROBLEMS / "three_axis.yaml")
    batch = filter_problem(problem, method)
    for name in problem.axes:
        des = problem.desired_axis(name)
        st = make_stepper(problem, name, method)
        ks, ds = [], []
        for kb, db in zip(des.k, des.d, strict=True):  # numpy scalars, one at a time, like a controller loop
            k, d = st.step(float(kb), float(db))
            ks.append(k)
            ds.append(d)
        assert np.array_equal(np.array(ks), batch.axes[name].k)
        assert np.array_equal(np.array(ds), batch.axes[name].d)
        st2 = make_stepper(problem, name, method)
        k2, d2 = run(st2, des.k, des.d)
        assert np.array_equal(k2, batch.axes[name].k)


class _NoFixedPoint:
    """The smooth filter without its fixed-point shortcuts: every step computed (no ``hold``,
    so :func:`run` steps every sample)."""

    _fixed = property(lambda self: False, lambda self, value: None)
    _shortcut = False
    hold = None


@given(random_problems())
def test_smooth_filter_fixed_point_shortcut_changes_no_output(data):
    # a state that a step leaves exactly as it found it (settled one rounding short of the
    # target) is returned without computing the step again: the outputs are bit-identical
    from vicopt.filters import SmoothV4Filter

    problem = make_problem(data)
    for name in problem.axes:
        des = problem.desired_axis(name)
        fast = make_stepper(problem, name, "v4-smooth")
        slow = make_stepper(problem, name, "v4-smooth")
        slow.__class__ = type("Slow", (_NoFixedPoint, SmoothV4Filter), {})
        kf, df = run(fast, des.k, des.d)
        ks, ds = run(slow, des.k, des.d)
        assert np.array_equal(kf, ks) and np.array_equal(df, ds)
        assert (fast.n, fast.conflicts) == (slow.n, slow.conflicts)


@given(random_problems())
def test_run_with_hold_is_the_sample_by_sample_loop(data):
    # run() fills the samples after a fixed point of a long constant input with the held
    # output: outputs, sample counter and final state as the plain loop over step(), bit for bit
    problem = make_problem(data)
    for name in problem.axes:
        des = problem.desired_axis(name)
        fast = make_stepper(problem, name, "v4-smooth")
        slow = make_stepper(problem, name, "v4-smooth")
        kf, df = run(fast, des.k, des.d)
        out = np.array([slow.step(kb, db) for kb, db in zip(des.k.tolist(), des.d.tolist(), strict=True)])
        assert np.array_equal(kf, out[:, 0]) and np.array_equal(df, out[:, 1])
        assert fast.__dict__ == slow.__dict__


def test_run_holds_the_paper_problems_plateaus(paper_problem):
    # most of paper_1d's samples are fixed points of the smooth filter: run() steps few of them
    des = paper_problem.desired_axis("x")
    st = make_stepper(paper_problem, "x", "v4-smooth")
    calls = []
    steps = st.steps
    st.steps = lambda kb, db: calls.extend(kb) or steps(kb, db)
    k, _ = run(st, des.k, des.d)
    assert st.n == len(des.k) and 0 < len(calls) < len(des.k) // 2
    assert np.all(k[-100:] == k[-1])


def test_smooth_filter_reaches_fixed_points_on_the_paper_problem(paper_problem):
    des = paper_problem.desired_axis("x")
    st = make_stepper(paper_problem, "x", "v4-smooth")
    fixed = 0
    for kb, db in zip(des.k.tolist(), des.d.tolist(), strict=True):
        st.step(kb, db)
        fixed += st._fixed
    assert fixed > len(des.k) // 2  # both long plateaus after the transitions


# ------------------------------------------------------------- the paper's claims
def test_fig1_v4_reaches_90_percent_sooner_than_v2(paper_problem, capsys):
    des = paper_problem.desired_profile()
    t90 = {m: step_times(filter_problem(paper_problem, m), des)[0].time for m in ("v2", "v4", "v4-smooth")}
    with capsys.disabled():
        print(f"\n  paper_1d time to 90 % of the 2 -> 22 N/m step: V2 (19) {t90['v2']:.3f} s, "
              f"V4 (36) {t90['v4']:.3f} s, v4-smooth {t90['v4-smooth']:.3f} s")
    assert t90["v4"] < t90["v2"]
    assert t90["v4-smooth"] < t90["v2"]
    assert t90["v4-smooth"] < 1.05 * t90["v4"]  # the smooth filter costs little on the rise


def test_section4_fact_v4_check_fails_on_filter36_and_passes_on_smooth(paper_problem):
    p36 = filter_problem(paper_problem, "v4")
    cert = check(p36, "v4")
    assert not cert.holds
    c30 = next(m for m in cert.margins if m.condition == "(30)")
    # worst sample is the decrease at t = 40 s, an impulse of about -beta dd / dt in d-double-dot
    des = paper_problem.desired_axis("x")
    dd = des.d.max() - des.d.min()
    assert c30.t_min == pytest.approx(40.002, abs=2e-3)
    assert c30.min_margin == pytest.approx(-paper_problem.beta * dd / paper_problem.dt, rel=0.05)
    # the h3 -> beta handover of the rise fails too (measured, docs/conditions-and-filters.md §4)
    rise = c30.t < 39
    assert np.min(c30.relative[rise]) < -0.5
    smooth = filter_problem(paper_problem, "v4-smooth")
    assert check(smooth, "v4").holds
    # V2 has no d-double-dot term: filter (19) passes V2 through the decrease
    assert check(filter_problem(paper_problem, "v2"), "v2").holds


# ------------------------------------------------------------- property tests
@given(random_problems(damping_follows_stiffness=True))
def test_v2_filter_output_passes_v2_check(data):
    """In the paper's setting (damping does not move against stiffness); outside it see
    test_desired_profiles.py (the stepper's central-difference guard)."""
    problem = make_problem(data)
    prof = filter_problem(problem, "v2")
    cert = check(prof, "v2", alpha=problem.alpha())
    assert cert.holds, cert.rows()
    _v2_own_alpha_fails_only_where_d_rises_fast(prof, problem.alpha())


def _v2_own_alpha_fails_only_where_d_rises_fast(prof, alpha):
    """The checker's default alpha is the profile's own min d / max m, never below the problem's
    (the filter's damping stays within the desired levels), so (12) holds with it; (13),
    alpha (2 k - ddot) - kdot >= 0, is affine in alpha and can only fail with the larger alpha
    where ddot > 2 k (where 2 k - ddot >= 0 a larger alpha adds to a margin that holds). The
    filter's output need not hold V2 with its own alpha (a Hypothesis example: 200 Hz, m 7 kg,
    damping ratio 2, levels 7.389 / 20.086 / 1 / 2.718 N/m at 0 / 0.9375 / 1 / 1.125 s: (13)
    -0.336 at t = 1.13 s with alpha 2.36 1/s, holds with the problem's 1.51); `vicopt check`
    then tries the problem's alpha (tests/test_cli_core.py)."""
    from vicopt.conditions import central_first, profile_alpha

    own = profile_alpha(prof)
    assert own >= alpha * (1.0 - 1e-12)
    for m in check(prof, "v2").margins:
        bad = m.margin < -m.rtol * m._floored_scale  # the samples ConditionMargin.holds refuses
        if not np.any(bad):
            continue
        assert m.condition == "(13)", m.condition
        ax = prof.axes[m.axis]
        ddot = central_first(ax.d, prof.dt)
        assert np.all(ddot[bad] > 2.0 * ax.k[1:-1][bad]), m.t[bad]


def test_v2_filter_output_with_its_own_alpha_on_the_known_example():
    """The example above: V2 with the problem's alpha, (13) fails with the profile's own alpha
    only where d rises faster than 2 k."""
    problem = make_problem({"name": "cex", "rate_hz": 200, "duration_s": 2.0, "beta": 9.0,
                            "axes": {"x": {"mass": 7.0, "damping_ratio": 2.0,
                                           "stiffness": [[0, 7.389], [0.9375, 20.086], [1.0, 1.0], [1.125, 2.718]]}}})
    prof = filter_problem(problem, "v2")
    assert check(prof, "v2", alpha=problem.alpha()).holds
    assert not check(prof, "v2").holds
    _v2_own_alpha_fails_only_where_d_rises_fast(prof, problem.alpha())


@given(random_problems())
def test_v4_smooth_output_passes_v4_check(data):
    problem = make_problem(data)
    prof = filter_problem(problem, "v4-smooth")
    cert = check(prof, "v4")
    assert cert.holds, [r for r in cert.rows() if not r["holds"]]
    for name in problem.axes:
        des = problem.desired_axis(name)
        k = prof.axes[name].k
        span = des.k.max() - des.k.min()
        # between the desired levels (overshoot below 0.1 % of the stiffness range)
        assert k.min() >= des.k.min() - 1e-3 * span and k.max() <= des.k.max() + 1e-3 * span


@given(random_problems())
def test_smooth_filter_settles_on_the_last_level(data):
    """After the last switch, wherever filter (36) settles (within 0.1 % of the step) in the first
    half of the hold and its output holds V4 on that axis, the smooth filter is within 1 % by its
    end: it neither stalls nor oscillates (it may be slower: braking costs time on long h3-limited
    rises). Where (36) leaves V4 it is no reference: on a fall of k while d rises far (the case
    below) it rides (29) k - ddot >= 0 just past its limit, while the smooth filter, on the line
    to the target, lets k fall only as fast as (29) lets d rise (docs/conditions-and-filters.md,
    limitations)."""
    last = max(ax["stiffness"][-1][0] for ax in data["axes"].values())
    hold = 30.0 + 5.0 / data["beta"]
    data = {**data, "duration_s": float(np.round(last + hold, 3))}
    problem = make_problem(data)
    prof = filter_problem(problem, "v4-smooth")
    ref = filter_problem(problem, "v4")
    ref_fails = {r["axis"] for r in check(ref, "v4").rows() if not r["holds"]}
    half = problem.times() <= last + 0.5 * hold
    for name in problem.axes:
        if name in ref_fails:
            continue
        des = problem.desired_axis(name)
        steps = np.flatnonzero(np.diff(des.k))
        size = abs(des.k[-1] - des.k[steps[-1]]) if steps.size else 1.0
        if abs(ref.axes[name].k[half][-1] - des.k[-1]) <= 1e-3 * size:
            assert abs(prof.axes[name].k[-1] - des.k[-1]) <= 0.01 * size


def test_smooth_filter_is_slower_than_36_where_36_leaves_v4():
    """The limitation the settling property excludes, pinned (Hypothesis found it): a fall of k
    (54.598 -> 1 -> 2.718 N/m) while the damping rises 1 -> 148.413 N s/m. Filter (36) reaches
    the last level within 0.1 % in the hold's first half but fails (29) and (30) (by < 1e-3
    relative); the smooth filter holds V4 and is still 13 N/m above the level after 35 s."""
    problem = make_problem({"name": "random", "rate_hz": 200, "duration_s": 36.0, "beta": 1.0,
                            "axes": {"x": {"mass": 1.0, "stiffness": [[0.0, 54.598], [0.5, 1.0], [1.0, 2.718]],
                                           "damping": [[0.0, 1.0], [0.5, 2.718], [1.0, 148.413]]}}})
    prof, ref = filter_problem(problem, "v4-smooth"), filter_problem(problem, "v4")
    assert check(prof, "v4").holds
    failing = {r["condition"] for r in check(ref, "v4").rows() if not r["holds"]}
    assert {"(29)", "(30)"} <= failing
    assert abs(ref.axes["x"].k[problem.times() <= 18.5][-1] - 2.718) <= 1e-3 * 1.718
    assert prof.axes["x"].k[-1] - 2.718 > 10.0


@pytest.mark.parametrize("method", ["v2", "v4-smooth"])
def test_filter_problem_on_some_axes_is_the_same_filter(method):
    """``only`` filters just those axes, each as in the full call (the axes are independent)."""
    from vicopt.problem import load_problem

    from pathlib import Path

    problem = load_problem(Path(__file__).resolve().parents[1] / "problems" / "three_axis.yaml")
    full = filter_problem(problem, method)
    names = list(full.axes)
    some = filter_problem(problem, method, only=names[1:])
    assert list(some.axes) == names[1:]
    for n in names[1:]:
        assert np.array_equal(some.axes[n].k, full.axes[n].k)
        assert np.array_equal(some.axes[n].d, full.axes[n].d)
