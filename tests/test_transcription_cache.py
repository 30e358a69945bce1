"""The stage functions that :func:`vicopt.designer.transcription.stage_nlp` builds once per
(model, end) and reuses: the same functions for equal models, a fresh build for a model that
differs in any constant, and the same values as a build of their own."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from vicopt.designer.transcription import DampingRule, WindowModel, stage_nlp


def _model(**kw):
    base = dict(storage="v4", mass=2.0, dt=2e-3, alpha=0.5, k_lo=10.0, dk=90.0,
                damping=DampingRule(free=False, c=1.3), d_lo=1.0, dd=20.0, b_ref=20.0, k_max=100.0,
                d_max=21.0, rho=1e-6, w_d=0.1, held_cap=0.01, held_eps=0.05)
    base.update(kw)
    return WindowModel(**base)


def _nlp(model, n=40, end=False, seed=3):
    rng = np.random.default_rng(seed)
    P = np.vstack([rng.uniform(0, 1, n + 2), np.ones(n + 2), np.zeros(n + 2), np.zeros(n + 2),
                   np.ones(n + 2), np.zeros(n + 2)])
    if end:  # a window that runs to the last sample: the stage centred at N has end = 1
        P[4, -2:], P[5, -2] = 0.0, 1.0
    return stage_nlp(model, np.zeros(2), np.ones(2), P, np.zeros(n), np.ones(n))


def _values(nlp, seed=5):
    rng = np.random.default_rng(seed)
    m = nlp.n + 2
    Z = rng.uniform(0, 1, size=(3 * nlp.p, m))
    lam = rng.uniform(0, 1, size=nlp.ms * m)
    return [*nlp.evaluate(Z, nlp.params), *nlp.derivatives(Z, nlp.params, lam)]


def test_equal_models_share_their_stage_functions_and_other_models_do_not():
    a, b = _nlp(_model()), _nlp(_model(), n=25)  # equal constants, other window data
    assert a.stage_function is b.stage_function
    others = [_nlp(_model(mass=2.5)), _nlp(_model(held_eps=0.04)), _nlp(_model(damping=DampingRule(free=False, c=1.2))),
              _nlp(_model(), end=True)]
    for nlp in others:
        assert nlp.stage_function is not a.stage_function
    assert len({id(nlp.stage_function) for nlp in others}) == len(others)


def test_shared_stage_functions_evaluate_as_a_build_of_their_own():
    from vicopt.designer.nlp import from_stage_functions

    for model, end in ((_model(), False), (_model(mass=3.0), False), (_model(), True)):
        cached = _nlp(model, end=end)
        again = _nlp(replace(model), end=end)
        assert again.stage_function is cached.stage_function
        stage, deriv, _ = model.stage_functions(end=end)
        own = from_stage_functions(stage, deriv, cached.left, cached.right, cached.params, cached.lb, cached.ub)
        for got, want in zip(_values(again), _values(own), strict=True):
            np.testing.assert_array_equal(got, want)
    # the constraints of a model with another mass have other values
    heavy, light = _values(_nlp(_model(mass=3.0))), _values(_nlp(_model()))
    assert not np.array_equal(heavy[1], light[1])
