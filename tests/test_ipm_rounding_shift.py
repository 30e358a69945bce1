"""The Newton matrix's factorisation rounding near an active held condition (ipm.ROUNDING_SHIFT).

r31-154 of the random suite (seed 31, continuous, one 16,000-sample V3 window): the held (27) on
b is active near sample 1,070 and puts sig J^T J ~ 1.6e16 into the condensed Newton matrix; the
Cholesky factorisation failed there from rounding, and the global inertia correction (1e-12 of
the largest diagonal entry, 1.6e4, on every entry) made every step of the b-free solve a short
proximal step: its four attempts each ended at their iteration limit (150, 150, 150, 300) at mu
= 1.8e-6 with a KKT error of 2e-3..5e-3, and the design was reported "feasible". With the
rounding try first, the first attempt is acceptable after under 60 iterations. Independently
of the solver: the design is certified (V3 and its held certificate) and tracks no worse than
the online filter on every axis.
"""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.designer import design, ipm, resolve
from vicopt.designer.nlp import Termination
from vicopt.problem import problem_from_dict
from suite_util import by_id, v3_certified_no_worse


def test_rounding_shift_does_not_hide_negative_curvature():
    """The rounding try is a relative 1e-16 of each diagonal entry: a matrix with real negative
    curvature still fails it (then the global correction delta I follows, as before)."""
    band = np.zeros((2, 6))
    band[0] = [4.0, -1e-3, 4.0, 4.0, 4.0, 4.0]
    band[1, :5] = 1.0
    shifted = band.copy()
    shifted[0] += ipm.ROUNDING_SHIFT * np.maximum(np.abs(band[0]), 1.0)
    assert ipm._cholesky(shifted) is None
    shifted = band.copy()
    shifted[0] += 2.0
    assert ipm._cholesky(shifted) is not None


@pytest.mark.parametrize("pid, seed, count", [("r31-154", 31, 155)])
def test_v3_b_free_solve_is_not_held_at_the_iteration_limit(pid, seed, count, tmp_path, monkeypatch):
    data = by_id(tmp_path, count, (pid,), seed=seed)[pid]
    problem = problem_from_dict(data)
    runs = []
    real = ipm.solve

    def spy(nlp, x0, **kw):
        res = real(nlp, x0, **kw)
        runs.append((nlp.n, nlp.p, kw.get("max_iter"), res))
        return res

    monkeypatch.setattr(ipm, "solve", spy)
    res = design(problem, resolve(problem, {"storage": "v3"}))
    free = [r for n, p, _, r in runs if p == 2 and n >= 10_000 and r.f < 500.0]  # the b-free solve (f ~ 131.7)
    assert free, "the premise: a long b-free window"
    for r in free:
        assert r.termination is not Termination.MAX_ITER, r.status
        assert r.success and r.kkt_error <= ipm.ACCEPTABLE_KKT
    assert len(free) == 1, "no further attempts"
    assert res.status.value in ("converged", "acceptable"), res.status
    v3_certified_no_worse(problem, res)


def test_rounding_try_stays_out_of_the_infeasible_phase(tmp_path, monkeypatch):
    """Only at feasible iterates: in the l1 phase the try let r9-008's wide V4 window (a 1 -> 1e6
    -> 1 N/m step, 1,725 samples) become feasible and run to its iteration limit on a design
    worse than the filter, whose output the axis then kept; with the try at feasible iterates
    only, the interior point says "infeasible" and IPOPT's fallback designs a profile below the
    filter's ISE. From the filter's output (window_solve.COARSE_STEP = 0: from the coarse grid's
    start the interior point converges on that window, the same ISE to 1e-11)."""
    from vicopt.conditions import check
    from vicopt.designer import window_solve
    from vicopt.filters import filter_problem
    from vicopt.metrics import ise

    problem = problem_from_dict(by_id(tmp_path, 9, ("r9-008",), seed=9)["r9-008"])
    monkeypatch.setattr(window_solve, "COARSE_STEP", 0)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    assert res.status.value == "fallback", res.status
    assert check(res.profile, "v4").holds
    desired = problem.desired_profile()
    e_design, e_filter = ise(res.profile, desired), ise(filter_problem(problem, "v4-smooth"), desired)
    assert e_design < e_filter * (1.0 - 1e-4), (e_design, e_filter)
