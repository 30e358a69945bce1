"""V3's b-free solve where the V4 optimum is a poor start for it (vicopt/designer/axis.py):

- a wide window (1 -> 1e6 -> 1 N/m, the suite's ``edge-huge`` class) normalises b by
  ``window_solve.WIDE_V3_B_REF`` of the window's largest damping: with b / d_max the interior point sat
  at mu = 0.1 to its iteration limit on r9-008 (then the V4 candidate, IPOPT's, ISE 1.4997 s);
- a warm start that fails is tried again with the smaller bound push ``window_solve.V3_WARM_RETRY_PUSH``
  before ipm's default start: on r9-096's free-damping window the default push moved the V4
  optimum's damping off its bound d_min next to the fixed samples, (27) failed there, both
  solves ran to their limits and IPOPT took the window (status ``fallback``).

Each design is judged by the checker, the online filter and the per-window reports.
"""

from __future__ import annotations

import pytest

from vicopt.designer import design, resolve
from vicopt.problem import problem_from_dict
from suite_util import by_id, v3_certified_no_worse


@pytest.fixture(scope="module")
def problems(tmp_path_factory):
    return by_id(tmp_path_factory.mktemp("suite_csv"), 97, ("r9-008", "r9-033", "r9-096"))


def test_wide_window_b_free_solve_succeeds_from_the_v4_optimum(problems):
    problem = problem_from_dict(problems["r9-008"])
    res = design(problem, resolve(problem, {"storage": "v3"}))
    v3_certified_no_worse(problem, res, b_within_d=True)
    (n, rep), = res.axes.items()
    assert rep.note.startswith("V3 result: V3 optimum (b free)"), rep.note  # was the V4 candidate
    assert all(w.solver == "ipm" for w in rep.windows), [(w.solver, w.detail) for w in rep.windows]
    # the b-free optimum tracks the 1 -> 1e6 N/m step; the V4 candidate (IPOPT's) stays near 1.5 s
    assert res.ise < 0.05, res.ise


def test_failed_warm_start_is_retried_with_a_smaller_bound_push_before_ipopt(problems):
    problem = problem_from_dict(problems["r9-096"])
    res = design(problem, resolve(problem, {"storage": "v3"}))
    v3_certified_no_worse(problem, res, b_within_d=True)
    assert res.status.value in ("converged", "acceptable"), (res.status, res.detail)  # was fallback
    for rep in res.axes.values():
        assert all(w.solver == "ipm" for w in rep.windows), [(w.solver, w.detail) for w in rep.windows]


def test_wide_window_is_solved_again_with_b_over_d_max_where_the_scaled_b_fails(problems, monkeypatch):
    """Where the scaled normaliser of b does not succeed, the window is solved again with
    b / d_max before any fallback (window_solve.solve_window). With WIDE_V3_B_REF = 0.1 the b-free solve
    of r9-033 finds no feasible point (docs/designer.md; without the second solve the axis fell
    back to its V4 candidate, ISE 0.94 s); with it the b-free optimum stands."""
    from vicopt.designer import window_solve

    problem = problem_from_dict(problems["r9-033"])
    monkeypatch.setattr(window_solve, "WIDE_V3_B_REF", 0.1)
    scales = []
    solve_window = window_solve.solve_window

    def recorded(*args, **kw):
        scales.append(kw.get("b_scale"))
        return solve_window(*args, **kw)

    monkeypatch.setattr(window_solve, "solve_window", recorded)
    res = design(problem, resolve(problem, {"storage": "v3"}))
    v3_certified_no_worse(problem, res, b_within_d=True)
    assert 1.0 in scales, scales  # the second solve, with b / d_max
    (n, rep), = res.axes.items()
    assert rep.note.startswith("V3 result: V3 optimum (b free)"), rep.note
    assert all(w.solver == "ipm" for w in rep.windows), [(w.solver, w.detail) for w in rep.windows]
    assert res.ise < 0.05, res.ise
