"""Coupled damping whose start is infeasible (issue 9, deliverable 3: the solver starts from a
feasible point, no fallback where the interior point can solve).

With coupled damping the window's variable is k alone and d follows the rule; the start is the
online filter's k with the rule's d, which is not the filter's output (the smooth V4 filter keeps
its own d, on straight lines in (k, d)) and can fail (30). On r31-159 of the random suite (seed
31, never tuned on: a 2 kHz continuous profile whose axis x has a damping ratio) (30) fails on
118 samples of that start, the interior point found no feasible point from it and the IPOPT
fallback took 16 s (status "fallback"). The window is now solved with free damping from the
filter's (k, d), a feasible point of that problem; the result is certified, tracks no worse than
the filter and the axis says why its damping is free.
"""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.conditions import check
from vicopt.designer import design, resolve
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from vicopt.profile import Profile
from suite_util import by_id


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    data = by_id(tmp_path_factory.mktemp("suite_csv"), 160, ("r31-159",), seed=31)["r31-159"]
    data["axes"] = {"x": data["axes"]["x"]}  # the axis with the damping ratio
    return problem_from_dict(data)


def test_infeasible_coupled_start_is_solved_with_free_damping_not_by_fallback(problem):
    res = design(problem, resolve(problem, {"storage": "v4"}))
    assert res.status.value in ("converged", "acceptable"), res.detail
    assert "ipopt" not in res.detail, res.detail
    assert check(res.profile, "v4").holds
    damping = res.axes["x"].damping
    assert "free on this window" in damping and "coupled start" in damping, damping
    desired = problem.desired_profile()
    filt = filter_problem(problem, "v4-smooth")
    assert check(filt, "v4").holds  # the filter's own (k, d): the feasible point started from
    assert res.ise <= ise(filt, desired), (res.ise, ise(filt, desired))
    # the failed coupled attempt's iterations are counted: more than the free solve's alone
    free = design(problem, resolve(problem, {"storage": "v4", "damping": "free"}))
    assert res.iterations > free.iterations, (res.iterations, free.iterations)


def test_the_coupled_start_of_that_problem_fails_30(problem):
    """The premise: the filter's k with d = 2 zeta sqrt(m k) fails (30) somewhere."""
    filt = filter_problem(problem, "v4-smooth")
    spec = problem.axes["x"]
    k = filt.axes["x"].k
    d_rule = 2.0 * spec.damping_ratio * np.sqrt(spec.mass * k)
    coupled = Profile(t=problem.times(), axes={"x": filt.axes["x"].__class__(k=k, d=d_rule, mass=spec.mass)})
    assert not check(coupled, "v4").holds
