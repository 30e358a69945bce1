"""The stage functions that :func:`vicopt.designer.transcription.stage_nlp` builds once per
(model, end) and reuses: the same functions for equal models, a fresh build for a model that
differs in any constant, and the same values as a build of their own."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from vicopt.designer.transcription import DampingRule, stage_nlp
from conftest import window_model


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
    a, b = _nlp(window_model()), _nlp(window_model(), n=25)  # equal constants, other window data
    assert a.stage_function is b.stage_function
    others = [_nlp(window_model(mass=2.5)), _nlp(window_model(held_eps=0.04)),
              _nlp(window_model(damping=DampingRule(free=False, c=1.2))), _nlp(window_model(), end=True)]
    for nlp in others:
        assert nlp.stage_function is not a.stage_function
    assert len({id(nlp.stage_function) for nlp in others}) == len(others)


def test_shared_stage_functions_evaluate_as_a_build_of_their_own():
    from vicopt.designer.nlp import from_stage_functions

    for model, end in ((window_model(), False), (window_model(mass=3.0), False), (window_model(), True)):
        cached = _nlp(model, end=end)
        again = _nlp(replace(model), end=end)
        assert again.stage_function is cached.stage_function
        stage, deriv, _ = model.stage_functions(end=end)
        own = from_stage_functions(stage, deriv, cached.left, cached.right, cached.params, cached.lb, cached.ub)
        for got, want in zip(_values(again), _values(own), strict=True):
            np.testing.assert_array_equal(got, want)
    # the constraints of a model with another mass have other values
    heavy, light = _values(_nlp(window_model(mass=3.0))), _values(_nlp(window_model()))
    assert not np.array_equal(heavy[1], light[1])
