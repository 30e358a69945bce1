"""A grown window is solved warm: from the solution of the window it grew from, at the barrier
parameter window_solve.GROWN_MU0 instead of ipm's default 0.1.

Random-suite problem r9-191 (seed 9, explicit damping): axis x's free-damping windows bind and
are grown twice; the first growth merges them with a window on which no solution was found (its
start is partly the filter's output, solved from ipm's default), the second (6,289 -> 6,396
samples) starts from that solution: about 100 iterations from ipm's default mu0, 23 from
GROWN_MU0, to the same design. The test compares the
grown windows' iterations with the warm start against mu0 = 0.1 (everything else the same), and
checks that both designs hold their certificate, track no worse than the smooth filter and agree
in ISE.
"""

from __future__ import annotations

import pytest

from vicopt.conditions import check
from vicopt.designer import window_solve
from vicopt.designer import design, ipm, resolve
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from suite_util import by_id


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    return problem_from_dict(by_id(tmp_path_factory.mktemp("suite_csv"), 192, ("r9-191",))["r9-191"])


def _design_counting_grown(problem, monkeypatch, mu0):
    """The design with GROWN_MU0 = mu0, and the iterations of the solves of grown windows."""
    monkeypatch.setattr(window_solve, "GROWN_MU0", mu0)
    grown_iterations = []
    real = ipm.solve

    def spy(nlp, x0, **kw):
        res = real(nlp, x0, **kw)
        if kw.get("mu0") == mu0:  # the first solve of a grown window (the V4 design has no V3 warm solves)
            grown_iterations.append((res.iterations, res.success))
        return res

    monkeypatch.setattr(ipm, "solve", spy)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    monkeypatch.undo()
    return res, grown_iterations


def test_grown_windows_solved_warm_take_fewer_iterations_to_the_same_design(problem, monkeypatch):
    warm, warm_its = _design_counting_grown(problem, monkeypatch, window_solve.GROWN_MU0)
    cold, cold_its = _design_counting_grown(problem, monkeypatch, 0.1)
    assert warm_its and all(ok for _, ok in warm_its), warm_its  # the premise: a window grows
    assert len(cold_its) == len(warm_its), (warm_its, cold_its)
    assert sum(i for i, _ in warm_its) < 0.5 * sum(i for i, _ in cold_its), (warm_its, cold_its)
    floor = ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
    for res in (warm, cold):
        assert res.status.value in ("converged", "acceptable"), res.detail
        assert check(res.profile, "v4").holds
        assert res.ise <= floor
    assert warm.ise == pytest.approx(cold.ise, rel=1e-6)
