"""Stage functions from a template per structure (transcription._template): the conditions'
expressions are built once per structure and process, not once per window model, and the
functions evaluated on a model's constants are those built with the constants as numbers
(WindowModel.baked_stage_functions): the same values and derivatives, bit for bit, and the
same instruction counts."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from vicopt.designer import storages, transcription
from vicopt.designer.nlp import from_stage_functions
from vicopt.designer.transcription import DampingRule, WindowModel
from conftest import window_model

sys.path.insert(0, str(Path(__file__).resolve().parent))
from suite_util import by_id

INF = float("inf")


#: one model of each structure the designer builds: V4 with and without the held bounds, V3
#: with and without its held plan, V2 (alpha > 0 and alpha = 0), free damping, the affine rule
#: (no sqrt(k) term), wide windows
MODELS = [
    dict(),
    dict(held_cap=INF),
    dict(held_cap=INF, held_eps=None),
    dict(damping=DampingRule(free=False, a=1.0, s=0.1)),
    dict(damping=DampingRule(free=True)),
    dict(wide=True, k_lo=1.0, dk=1e6, held_cap=INF, held_eps=None),
    dict(storage="v3", held_cap=INF, held_eps=None, held_b_margin=1e-3),
    dict(storage="v3", held_cap=INF, held_eps=None),
    dict(storage="v3", held_cap=INF, held_eps=None, damping=DampingRule(free=True), held_b_margin=2e-3),
    dict(storage="v3", wide=True, k_lo=1.0, dk=1e6, held_cap=INF, held_eps=None,
         damping=DampingRule(free=False, a=2.0, s=1e-4, c=0.3)),
    dict(storage="v2", held_cap=INF, held_eps=None),
    dict(storage="v2", alpha=0.0, held_cap=INF, held_eps=None, damping=DampingRule(free=True)),
]


def _values(stage, deriv, p, end, seed):
    rng = np.random.default_rng(seed)
    n = 30
    P = np.vstack([rng.uniform(0, 1, n + 2), rng.uniform(0.5, 2, n + 2), rng.uniform(0, 1, n + 2),
                   rng.uniform(0.5, 2, n + 2), np.ones(n + 2), np.zeros(n + 2)])
    if end:
        P[4, -2:], P[5, -2] = 0.0, 1.0
    nlp = from_stage_functions(stage, deriv, np.zeros(2 * p), np.ones(2 * p), P, np.zeros(n * p), np.ones(n * p))
    Z = rng.uniform(0.05, 1.2, size=(3 * p, n + 2))
    lam = rng.uniform(0, 1, size=nlp.ms * (n + 2))
    return [*nlp.evaluate(Z, P), *nlp.derivatives(Z, P, lam)]


@pytest.mark.parametrize("kw", MODELS)
@pytest.mark.parametrize("end", [False, True])
def test_template_functions_are_the_baked_functions(kw, end):
    model = window_model(**kw)
    deltas = (None, 0.7) if model.storage == "v4" and model.held_eps is not None else (None,)
    omits = (frozenset(), frozenset({"(29)", "held storage"})) if model.storage == "v4" else (frozenset(),)
    for delta in deltas:
        for omit in omits:
            stage, deriv, names = model.stage_functions(end, omit, delta)
            b_stage, b_deriv, b_names = model.baked_stage_functions(end, omit, delta)
            assert names == b_names
            assert stage.n_instructions() == b_stage.n_instructions()
            assert deriv.n_instructions() == b_deriv.n_instructions()
            for seed in (1, 2):
                got = _values(stage, deriv, model.p, end, seed)
                want = _values(b_stage, b_deriv, model.p, end, seed)
                for g, w in zip(got, want, strict=True):
                    np.testing.assert_array_equal(g, w)


def _counting(monkeypatch):
    calls = []
    for name, fn in list(storages.STRATEGIES.items()):
        def counted(st, fn=fn, name=name):
            calls.append(name)
            return fn(st)
        monkeypatch.setitem(storages.STRATEGIES, name, counted)
    transcription._build_template.cache_clear()
    transcription._cached_stage_functions.cache_clear()
    return calls


def test_models_of_one_structure_build_their_expressions_once(monkeypatch):
    calls = _counting(monkeypatch)
    base = window_model(storage="v3", held_cap=INF, held_eps=None, held_b_margin=1e-3)
    # the constants that differ between the windows of one axis (levels, normalisers, b_ref,
    # the held plan's margin, the coupled rule)
    others = [replace(base, k_lo=12.0, dk=70.0, k_max=82.0), replace(base, d_max=30.0, b_ref=30.0),
              replace(base, held_b_margin=4e-3), replace(base, damping=DampingRule(free=False, c=1.1))]
    funcs = [m.stage_functions(end=False)[0] for m in [base, *others]]
    assert calls == ["v3"]
    # ... and they are functions of their own constants
    vals = [_values(f, m.stage_functions(end=False)[1], m.p, False, 3)[1] for f, m in zip(funcs, [base, *others],
                                                                                            strict=True)]
    for v in vals[1:]:
        assert not np.array_equal(v, vals[0])
    # another structure (the last period's conditions) is a template of its own
    base.stage_functions(end=True)
    assert calls == ["v3", "v3"]


def test_a_two_window_v3_axis_builds_the_v3_expressions_once(monkeypatch, tmp_path):
    # r9-045 of the random suite: one axis whose two V3 windows have models that differ in
    # k_lo, dk, k_max, d_max and b_ref (two stage-function builds before the templates)
    from vicopt.designer import design, resolve
    from vicopt.problem import problem_from_dict

    problem = problem_from_dict(by_id(tmp_path, 46, ("r9-045",))["r9-045"])
    models = []
    build = WindowModel.stage_functions

    def seen(self, *a, **k):
        models.append(self)
        return build(self, *a, **k)

    monkeypatch.setattr(WindowModel, "stage_functions", seen)
    calls = _counting(monkeypatch)
    design(problem, resolve(problem, {"storage": "v3"}))
    v3_models = {m for m in models if m.storage == "v3"}
    assert len(problem.axis_names) == 1 and len(v3_models) >= 2
    assert calls.count("v3") == 1
