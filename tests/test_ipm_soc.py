"""Second-order corrections of the interior point's feasible line search (ipm module docstring).

Once the iterate is feasible, the line search keeps c(x) > 0; where the full step leaves it
(the linearised constraints hold at the trial point, the curved ones do not), the step was
halved until c(x) > 0 again: on the V3 b-free window of random-suite problem r9-108 (a
1 -> 1e6 N/m step, a wide window) 5-7 halvings per iteration, steps of 1/128 accepted with a
full fraction-to-the-boundary step. Checked here on that window: with the inertia correction's
former floor (``ipm.DELTA_MIN_FEASIBLE`` = 1e-12 of the largest diagonal entry, whose steps were
short and curved) one correction per iteration (the default) needs clearly fewer iterations than
plain backtracking (``max_soc=0``; 193 against 376); with the floor 1e-20 the plain steps are
longer and the corrections save less (180 against 191 iterations, 546 against 572 trial
points), and they must not cost iterations or trial points. Both runs succeed at the same
objective, and the design is certified and no worse than the smooth filter.
"""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.conditions import check
from vicopt.designer import design, ipm, resolve, window_solve
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from suite_util import by_id


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    return problem_from_dict(by_id(tmp_path_factory.mktemp("suite_csv"), 120, ("r9-108",), seed=9)["r9-108"])


def test_second_order_corrections_cut_the_iterations_of_a_wide_v3_window(problem, monkeypatch):
    windows = []
    real = ipm.solve

    def spy(nlp, x0, **kw):
        res = real(nlp, x0, **kw)
        if nlp.p == 2:  # the b-free window (k and b per sample)
            windows.append((nlp, np.array(x0, float), dict(kw), res))
        return res

    monkeypatch.setattr(ipm, "solve", spy)
    res = design(problem, resolve(problem, {"storage": "v3"}))
    assert check(res.profile, "v3").holds
    assert res.ise <= ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
    assert windows, "the premise: a V3 window solved with b free"
    nlp, x0, kw, with_soc = max(windows, key=lambda w: w[3].iterations)
    kw.pop("progress", None)
    trials = []
    real_parts = ipm._merit_parts

    def counted(*args):  # every objective and constraint evaluation of a trial point (and the start's)
        trials[-1] += 1
        return real_parts(*args)

    def run(floor, max_soc):
        monkeypatch.setattr(ipm, "DELTA_MIN_FEASIBLE", floor)
        monkeypatch.setattr(ipm, "_merit_parts", counted)
        trials.append(0)
        res = real(nlp, x0, **{**kw, "max_soc": max_soc})
        monkeypatch.setattr(ipm, "_merit_parts", real_parts)
        return res, trials[-1]

    assert kw["max_soc"] == 1 and window_solve.V3_MAX_SOC > 1  # a wide V3 window keeps one correction
    (soc, n_soc), (plain, n_plain) = run(ipm.DELTA_MIN_FEASIBLE, kw["max_soc"]), run(ipm.DELTA_MIN_FEASIBLE, 0)
    assert soc.iterations == with_soc.iterations  # the design's own run (its floor, its corrections)
    assert soc.success and plain.success, (soc.status, plain.status)
    assert soc.iterations <= plain.iterations and n_soc <= n_plain, (soc.iterations, plain.iterations, n_soc, n_plain)
    assert soc.f == pytest.approx(plain.f, rel=1e-5, abs=1e-8)
    (soc, _), (plain, _) = run(1e-12, 1), run(1e-12, 0)
    assert soc.success and plain.success, (soc.status, plain.status)
    assert soc.iterations <= 0.75 * plain.iterations, (soc.iterations, plain.iterations)
    assert soc.f == pytest.approx(plain.f, rel=1e-5, abs=1e-8)
