"""Two ways a long V4 window sat at one point until the interior point's iteration limit (300),
both ended by ipm's tests now; checked on the random-suite problems where they occurred.

- r9-154 (seed 9, a 12,000-sample window at 4 kHz): after the adaptive barrier handed over, the
  barrier error stayed at 3e-6 at mu = 1.5e-7 (the rounding floor of the dual residual, rho /
  dt^4 in the Hessian; above 10 mu, so the barrier test never passed, and mu above
  ACCEPTABLE_MU, so the acceptable test never applied) for 250 iterations. The monotone update
  now lowers mu there (ipm.FLOOR_STALL).
- r31-084 (seed 31, a 4,744-sample window): the adaptive barrier reached a KKT error of 1.4e-8
  at mu_min, then 3e-3 with steps of 2^-15, an error creeping down by 0.01 % an iteration,
  which the adaptive barrier's progress test passes. The earlier iterate is now returned
  (ipm.BEST_KKT, BEST_STALL, with either barrier update).

For each: no window of the design reaches its iteration limit or even 40 % of it, and the
design is certified and no worse than the smooth filter.
"""

from __future__ import annotations

import pytest

from vicopt.conditions import check
from vicopt.designer import design, ipm, resolve
from vicopt.designer.nlp import Termination
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from suite_util import by_id


@pytest.mark.parametrize("pid, seed, count", [("r9-154", 9, 160), ("r31-084", 31, 90)])
def test_no_long_window_sits_until_the_iteration_limit(pid, seed, count, tmp_path, monkeypatch):
    problem = problem_from_dict(by_id(tmp_path, count, (pid,), seed=seed)[pid])
    runs = []
    real = ipm.solve

    def spy(nlp, x0, **kw):
        res = real(nlp, x0, **kw)
        runs.append((nlp.n, kw.get("max_iter"), res))
        return res

    monkeypatch.setattr(ipm, "solve", spy)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    assert runs and max(n for n, _, _ in runs) >= 4_000, "the premise: a long window"
    for _, max_iter, r in runs:
        assert r.termination is not Termination.MAX_ITER
        assert r.iterations < 0.4 * max_iter, (r.iterations, max_iter, r.status)
    assert check(res.profile, "v4").holds
    assert res.ise <= ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
