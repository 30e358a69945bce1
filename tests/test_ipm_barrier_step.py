"""The monotone barrier update lowers mu by one step per iteration at most (ipm module docstring).

From a start that is already centred and nearly stationary, repeating the barrier test after
each decrease (as IPOPT does) dropped mu from 0.1 to 1.8e-6 within one iteration, and the
iterate then sat at that mu until the iteration limit: random-suite problem r31-031 (seed 31,
explicit damping, free-damping windows), 298 of 300 iterations on one window. Checked here on
that problem's design: every monotone run's barrier sequence takes one step of
mu <- max(mu_min, min(0.2 mu, mu^1.5)) at a time, no window ends at its iteration limit, and
the design is certified and no worse than the smooth filter.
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


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    return problem_from_dict(by_id(tmp_path_factory.mktemp("suite_csv"), 40, ("r31-031",), seed=31)["r31-031"])


def test_monotone_barrier_takes_one_step_per_iteration(problem, monkeypatch):
    runs = []
    real = ipm.solve

    def spy(nlp, x0, **kw):
        trace = []
        kw["progress"] = lambda it, mu, err: trace.append(mu)
        res = real(nlp, x0, **kw)
        runs.append((kw.get("barrier", "monotone"), kw.get("mu_min"), trace, res.termination))
        return res

    monkeypatch.setattr(ipm, "solve", spy)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    monotone = [r for r in runs if r[0] == "monotone"]
    assert monotone, "the premise: free-damping windows run the monotone update"
    for _, mu_min, trace, term in monotone:
        for a, b in zip(trace[:-1], trace[1:], strict=True):
            assert b == a or b == pytest.approx(max(mu_min, min(0.2 * a, a ** 1.5)), rel=1e-12), (a, b)
        assert term is not Termination.MAX_ITER
    assert check(res.profile, "v4").holds
    assert res.ise <= ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
