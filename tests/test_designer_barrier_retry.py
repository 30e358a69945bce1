"""The adaptive barrier update's failures are retried with the monotone update before IPOPT.

The designer uses ipm.solve's adaptive barrier (Mehrotra predictor-corrector once feasible) on
V4 windows with coupled damping. On random-suite problem r9-162-end (seed 9), axis x's first
window ended "no further decrease at KKT error 0.017" with it, and the IPOPT fallback took
10 s; the monotone update converges there to the acceptable tolerance (0.4 s). The design must
end without IPOPT, certified, and track no worse than the smooth filter. Since V4 windows leave
out the rows that "held rise" implies (storages.rise_implies), the adaptive run converges on that
window itself; the test then makes its first adaptive run end as it did ("no further decrease"),
so that the retry is still what it exercises.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from vicopt.conditions import check
from vicopt.designer import design, resolve
from vicopt.designer import ipm
from vicopt.designer.nlp import Termination
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from suite_util import by_id


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    data = by_id(tmp_path_factory.mktemp("suite_csv"), 163, ("r9-162",))["r9-162"]
    data["axes"] = {"x": data["axes"]["x"]}
    return problem_from_dict(data)


def test_adaptive_failure_is_solved_by_the_monotone_update_not_ipopt(problem, monkeypatch):
    barriers = []
    real = ipm.solve

    def spy(nlp, x0, **kw):
        res = real(nlp, x0, **kw)
        barrier = kw.get("barrier", "monotone")
        if barrier == "adaptive" and not any(b == "adaptive" for b, _ in barriers) and res.success:
            # the failure of the adaptive run on this window before the implied rows were left out
            res = replace(res, termination=Termination.NO_DECREASE, status="no further decrease at KKT error 0.017",
                          kkt_error=0.017)
        barriers.append((barrier, res.success))
        return res

    monkeypatch.setattr(ipm, "solve", spy)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    assert res.status.value in ("converged", "acceptable"), res.detail
    assert "ipopt" not in res.detail, res.detail
    assert ("adaptive", False) in barriers, "the premise: an adaptive run fails on this problem"
    i = barriers.index(("adaptive", False))
    assert barriers[i + 1] == ("monotone", True), barriers
    assert check(res.profile, "v4").holds
    desired = problem.desired_profile()
    assert res.ise <= ise(filter_problem(problem, "v4-smooth"), desired)
