"""A nearly feasible start from which the interior point's default finds no feasible point
(issue 9: the solver starts from a feasible point, every valid problem is solved).

r73-099 of the random suite (seed 73, never tuned on: a 4 kHz continuous profile, axis x with a
damping ratio, one window of 12,000 samples). Its coupled start fails (30) by 0.5 and the window
is solved with free damping from the online filter's (k, d), which meets the checker but misses
the design's rows (30) and "(27) held" by their 1e-6 margins (up to 6.1e-6 on 94 stages). From
there ipm's default start (bound push 1e-2, mu0 = 0.1) diverged in its l1 phase and the axis kept
the filter's output (status ``filter``, ISE 0.96 s). The window is now solved once more from
that start, nearly unpushed, at a smaller barrier parameter
(``window_solve.NEAR_START_VIOLATION``): an optimised design, certified, far below the filter.
"""

from __future__ import annotations

import pytest

from vicopt.conditions import check
from vicopt.designer import design, resolve
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from suite_util import by_id


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    data = by_id(tmp_path_factory.mktemp("suite_csv"), 200, ("r73-099",), seed=73)["r73-099"]
    data["axes"] = {"x": data["axes"]["x"]}  # the axis that kept the filter's output
    return problem_from_dict(data)


def test_nearly_feasible_start_gets_an_optimised_design(problem):
    res = design(problem, resolve(problem, {"storage": "v4"}))
    assert res.status.value in ("converged", "acceptable"), res.detail
    assert res.axes["x"].status.value in ("converged", "acceptable"), res.detail
    assert "nearly feasible start" in res.detail and "first: infeasible" in res.detail, res.detail
    assert check(res.profile, "v4").holds
    desired = problem.desired_profile()
    filt = filter_problem(problem, "v4-smooth")
    assert check(filt, "v4").holds  # the start: the filter's output meets the checker
    # the filter's output tracked with ISE 0.96 s; the design 0.0134 s
    assert res.ise < 0.1 * ise(filt, desired), (res.ise, ise(filt, desired))

