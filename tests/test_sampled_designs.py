"""Profiles that pass the sampled-data check, and closed loops that agree (issue 13).

The offline V2 design imposes (13) over each period with a margin and keeps its alpha a
fraction below min d / max m (vicopt.designer.storages.SAMPLED_MARGIN, SAMPLED_ALPHA); its
profile passes ``check_sampled`` at the controller rate, costs <= 5 % ISE against the design
without those conditions, and its V2 never rises in the 1-D closed loop (to integration error,
measured with 4x more RK4 sub-steps). The design without them fails the check and its V2 rises.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from vicopt.designer import design, resolve, storages
from vicopt.problem import problem_from_dict
from vicopt.sampled import check_sampled
from vicopt.sim.loop1d import paper_reference, simulate_1d

_design_mod = importlib.import_module("vicopt.designer.run")  # the module of design()


def _v2_design(problem):
    return design(problem, resolve(problem, {"storage": "v2"}))


def _v2_drawdown(problem, profile, alpha, substeps):
    run = simulate_1d(problem, problem.axis_names[0], profile=profile, reference=paper_reference(),
                      substeps=substeps, alpha=alpha)
    s = run.storages["v2"]
    return s.max_drawdown, float(np.max(s.value)), s.value


def test_offline_v2_passes_the_sampled_check_at_500_hz(paper_problem, monkeypatch):
    res = _v2_design(paper_problem)
    assert res.success and res.certificate.holds
    cert = check_sampled(res.profile, "v2", alpha=res.alpha)
    assert cert.holds, cert.rows()
    drawdown, vmax, v4sub = _v2_drawdown(paper_problem, res.profile, res.alpha, 4)
    _, _, v16sub = _v2_drawdown(paper_problem, res.profile, res.alpha, 16)
    integration = float(np.max(np.abs(v4sub - v16sub)))
    assert integration <= 1e-9 * vmax
    assert drawdown <= 1e-6 * vmax + integration

    # the same design without the per-period conditions and the alpha margin: fails, V2 rises
    orig = storages.STRATEGIES["v2"]
    monkeypatch.setitem(storages.STRATEGIES, "v2",
                        lambda st: [c for c in orig(st) if "period" not in c.name])
    monkeypatch.setattr(_design_mod, "SAMPLED_ALPHA", 0.0)
    base = _v2_design(paper_problem)
    assert base.success and base.certificate.holds
    assert not check_sampled(base.profile, "v2", alpha=base.alpha).holds
    base_drawdown, base_vmax, _ = _v2_drawdown(paper_problem, base.profile, base.alpha, 4)
    assert base_drawdown > 1e-5 * base_vmax
    # what the sampled condition costs in tracking
    assert res.ise <= 1.05 * base.ise


@pytest.mark.parametrize("seed", range(4))
def test_offline_v2_on_unseen_problems_passes_and_the_closed_loop_agrees(seed):
    rng = np.random.default_rng(100 + seed)
    m = float(np.round(rng.uniform(1, 20), 2))
    k0, k1, k2 = (float(np.round(x, 2)) for x in np.exp(rng.uniform(0, np.log(500), 3)))
    prob = problem_from_dict({
        "name": f"random-{seed}", "rate_hz": float(rng.choice([250, 500, 1000])), "duration_s": 12,
        "beta": 10, "axes": {"x": {"mass": m, "stiffness": [[0, k0], [2.0, k1], [7.0, k2]],
                                   "damping_ratio": float(np.round(rng.uniform(0.05, 1), 2))}}})
    res = _v2_design(prob)
    assert res.success
    assert check_sampled(res.profile, "v2", alpha=res.alpha).holds
    drawdown, vmax, _ = _v2_drawdown(prob, res.profile, res.alpha, 4)
    assert drawdown <= 1e-6 * vmax

