"""V4's rows that "held rise" implies on a window ("(29)", "held storage"; storages.rise_implies,
WindowModel.implied) are left out of its NLP: the proof checked on the rows themselves, random
stencils that keep the rise cap satisfy the rows left out, and windows where the bound fails
keep them."""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.designer import storages
from vicopt.designer.transcription import DampingRule, WindowModel, stage_nlp


def _model(**kw):
    # paper_1d's constants (one axis, 500 Hz, d = 2 zeta sqrt(m k), 2 -> 22 N/m)
    base = dict(storage="v4", mass=10.0, dt=2e-3, alpha=0.0894, k_lo=2.0, dk=20.0,
                damping=DampingRule(free=False, c=0.632455532033676), d_lo=0.0, dd=1.0, b_ref=2.966,
                k_max=22.0, d_max=2.966, rho=1e-6, w_d=0.1, held_cap=0.0017798876369029594,
                held_eps=0.0035773752738059187)
    base.update(kw)
    return WindowModel(**base)


def _window(n=40):
    return np.zeros(2), np.ones(2), np.zeros(n), np.ones(n)


def test_paper_1d_window_omits_29_and_held_storage_and_the_nlp_has_fewer_rows():
    model = _model()
    left, right, lb, ub = _window()
    assert model.implied(left, right, lb, ub) == frozenset({"(29)", "held storage"})
    n = lb.size
    P = np.vstack([np.linspace(0, 1, n + 2), np.ones(n + 2), np.zeros(n + 2), np.zeros(n + 2),
                   np.ones(n + 2), np.zeros(n + 2)])
    assert stage_nlp(model, left, right, P, lb, ub).ms == 3  # (30), (27) held, held rise


@pytest.mark.parametrize("kw", [dict(k_lo=0.0), dict(held_cap=0.01), dict(held_cap=float("inf")),
                                dict(held_eps=None), dict(storage="v2"),
                                dict(damping=DampingRule(free=True), d_lo=0.5, dd=30.0)])
def test_rows_stay_where_the_bound_does_not_prove_them(kw):
    left, right, lb, ub = _window()
    # k can reach 0; a cap 5.6 x larger (2 cap d/(k dt) = 4.5 > 1 at k_lo); no rise cap; no held
    # conditions; V2; free damping up to 30.5 N s/m at k = 2 N/m
    assert _model(**kw).implied(left, right, lb, ub) == frozenset()


def test_a_fixed_pair_that_breaks_the_cap_keeps_29():
    left, right, lb, ub = _window()
    # the right pair rises from gamma 0.5 to 1 in one period: the last stage's (29) has no bound
    assert _model().implied(left, np.array([0.5, 1.0]), lb, ub) == frozenset({"held storage"})
    assert _model().implied(np.array([0.0, 0.5]), right, lb, ub) == frozenset({"held storage"})


def test_random_stencils_within_the_rise_cap_satisfy_the_rows_left_out():
    """The full stage function (no row left out) on stencils whose two periods keep the rise cap:
    "(29)" and "held storage" (with the designer's margin) hold on every one, and the cap is
    nearly reached on some (the bound is exercised)."""
    model = _model()
    stage, _, names = model.stage_functions(end=False)
    rng = np.random.default_rng(7)
    m = 200_000
    g0 = rng.uniform(0, 1, m) ** 3  # many near k_lo, where the bound is tightest
    g1 = np.clip(g0 + rng.uniform(-2e-3, 1.5e-3, m) * (1 + 10 * g0), 0, 1)
    g2 = np.clip(g1 + rng.uniform(-2e-3, 1.5e-3, m) * (1 + 10 * g1), 0, 1)
    Z = np.vstack([g0, g1, g2])
    d = [model.physical(g[:, None])[1] for g in Z]
    cap = model.held_cap
    keep = (d[1] - d[0] <= cap * (d[0] + d[1])) & (d[2] - d[1] <= cap * (d[1] + d[2]))
    Z = Z[:, keep]
    ratio = (d[1] - d[0])[keep] / (cap * (d[0] + d[1])[keep])
    assert Z.shape[1] > 10_000 and ratio.max() > 0.99
    # the stage at n (periods n-1 -> n) and at n+1 (n -> n+1): (29) is the centre's, held storage
    # the first period's
    P = np.vstack([np.zeros(Z.shape[1]), np.ones(Z.shape[1]), np.zeros(Z.shape[1]), np.zeros(Z.shape[1]),
                   np.ones(Z.shape[1]), np.zeros(Z.shape[1])])
    from vicopt.designer.vectorize import VectorFunction

    _, c = VectorFunction(stage)(Z, P)
    for name in ("(29)", "held storage"):
        assert np.min(c[names.index(name)]) >= 0.0, name
    # and the bound is what holds them: with a cap 5.6 x larger, (29) fails somewhere
    assert storages.rise_implies(0.01, model.dt, model.mass, model.margin, 3.0, 0.45) == frozenset()


def test_paper_1d_design_leaves_the_rows_out_and_is_certified():
    """Both windows of paper_1d's design leave "(29)" and "held storage" out, and the design
    passes its certificate (the checker's (29) among its conditions) and the held check."""
    from vicopt.designer import design, resolve, transcription
    from vicopt.problem import load_problem

    import vicopt.designer.window_solve as window_solve

    p = load_problem("problems/paper_1d.yaml")
    seen = []
    orig = transcription.stage_nlp

    def spy(model, left, right, params, lb, ub):
        seen.append(model.implied(left, right, lb, ub))
        return orig(model, left, right, params, lb, ub)

    mp = pytest.MonkeyPatch()
    mp.setattr(window_solve, "stage_nlp", spy)
    try:
        res = design(p, resolve(p, {}))
    finally:
        mp.undo()
    assert res.certificate.holds and res.success
    assert len(seen) == 2 and all(s == frozenset({"(29)", "held storage"}) for s in seen)


def test_the_constant_smoothing_width_admits_what_the_per_stage_width_admits():
    """paper_1d's window: the held (27) row with the window's constant width (storages.held_delta,
    HELD_SMOOTH times a lower bound of its scale) is >= the row with the per-stage width on random
    stencils within the bounds, and the width is the bound's (a looser bound would fail this)."""
    from vicopt.designer.vectorize import VectorFunction

    model = _model()
    left, right, lb, ub = _window()
    delta = model.held_delta(left, right, lb, ub)
    s_lo = 2 * model.damping.of(model.k_lo) * model.k_lo / model.mass
    assert delta == pytest.approx(storages.HELD_SMOOTH * s_lo, rel=1e-12)
    rng = np.random.default_rng(11)
    m = 100_000
    g0 = rng.uniform(0, 1, m)
    step = rng.normal(0, 1, (2, m)) * 10.0 ** rng.uniform(-7, -2, (2, m))  # kdot from ~1e-3 to 1e2 N/(m s)
    g1 = np.clip(g0 + step[0], 0, 1)
    Z = np.vstack([g0, g1, np.clip(g1 + step[1], 0, 1)])
    P = np.vstack([np.zeros(m), np.ones(m), np.zeros(m), np.zeros(m), np.ones(m), np.zeros(m)])
    rows = {}
    for width in (None, delta):
        stage, _, names = model.stage_functions(end=False, delta=width)
        rows[width] = VectorFunction(stage)(Z, P)[1][names.index("(27) held")]
    assert np.all(rows[delta] >= rows[None] - 1e-12 * np.abs(rows[None]))
    assert np.mean(rows[delta] > rows[None]) > 0.1  # a larger feasible set, not the same rows
    # a width above the bound's would not be admitted everywhere (the bound is what holds it)
    width = storages.HELD_SMOOTH * 2 * model.damping.of(model.k_lo) * model.k_lo / model.mass * 50
    stage, _, names = model.stage_functions(end=False, delta=width)
    assert np.any(VectorFunction(stage)(Z, P)[1][names.index("(27) held")] < rows[None] - 1e-9)


def test_no_constant_width_where_the_scale_spans_too_much():
    left, right, lb, ub = _window()
    assert _model(k_lo=0.0).held_delta(left, right, lb, ub) is None
    assert _model(k_lo=0.01, dk=100.0).held_delta(left, right, lb, ub) is None  # s spans 1e5
    assert storages.held_delta(1.0, 99.0) == pytest.approx(storages.HELD_SMOOTH)
    assert storages.held_delta(1.0, 101.0) is None


@pytest.mark.parametrize("kw", [{}, {"k_lo": 0.0}, {"k_lo": 0.01, "dk": 100.0}, {"held_cap": np.inf},
                                {"storage": "v3"}, {"held_eps": None}])
def test_row_plan_is_implied_and_held_delta_from_one_pass_over_the_bounds(monkeypatch, kw):
    """stage_nlp's rows (WindowModel.row_plan) are what implied and held_delta give, with the
    window's bounds scanned once (they were scanned twice)."""
    model = _model(**kw)
    calls = []
    orig = WindowModel._ranges
    monkeypatch.setattr(WindowModel, "_ranges", lambda self, *a: calls.append(1) or orig(self, *a))
    for left, right, lb, ub in (_window(), (np.array([0.0, 0.5]), np.ones(2), np.zeros(30), np.ones(30)),
                                (np.zeros(2), np.ones(2), np.zeros(30), np.full(30, np.inf))):
        want = (model.implied(left, right, lb, ub), model.held_delta(left, right, lb, ub))
        calls.clear()
        assert model.row_plan(left, right, lb, ub) == want
        assert len(calls) <= 1
