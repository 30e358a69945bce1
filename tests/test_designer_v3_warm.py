"""V3's warm b-free solve when its first attempt does not succeed (vicopt/designer/window_solve.py):

- ``ipm.solve``'s ``stop`` ends a run where the caller says, with termination ``STOPPED`` (not a
  success) and the iterate and KKT error it was called with;
- a warm attempt at its iteration limit on a feasible iterate is continued from that iterate at
  its barrier parameter (``window_solve.V3_WARM_CONTINUE``) before any new start: r9-067's
  62-sample window at the end of the horizon crawled at mu 1.5e-4 through both warm attempts (150
  iterations each), then took 156 from ipm's default start; continued, 27;
- a warm attempt still infeasible after ``window_solve.V3_WARM_INFEASIBLE_ITER`` iterations is
  stopped and tried with the smaller bound push: on r9-096's free-damping window it ran 150
  iterations infeasible, then 28 with the smaller push; that retry is watched alike;
- up to ``window_solve.V3_MAX_SOC`` second-order corrections an iteration end the crawl of
  r9-067's warm attempt (61 iterations, no continuation), and trial points that satisfy every
  condition, judged on s = c while infeasible (``ipm.solve``'s ``feasible_trials``), the
  infeasible phase of r9-015's (29 iterations instead of 31 stopped + 47);
- a warm attempt that stalls under inertia corrections (``window_solve.V3_WARM_STALL_ITER``) is
  stopped and the window solved from ipm's default start at once: r73-055's 582-sample window
  (axis x, damping ratio 0.069) sat at mu0 for 150 iterations with a correction in 136, then
  its continuation took 49 (199 in all); now 13 + 44. Where the warm start is the better one
  (r9-009, a continuous profile) no attempt is stopped so and the design is the same;
- a warm attempt whose steps crawl after a large barrier decrease gets the barrier parameter
  raised to the geometric mean of the two (``ipm.solve``'s ``relax_crawl``): r73-071's 8,495-sample
  window 92 -> 57 iterations.

Each design is judged by the checker and the online filter (every axis no worse).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vicopt.designer import design, ipm, resolve
from vicopt.designer import window_solve
from vicopt.designer.nlp import Termination, from_stage_functions, stage_pair
from vicopt.problem import problem_from_dict
from suite_util import by_id, v3_certified_no_worse


@pytest.fixture(scope="module")
def problems(tmp_path_factory):
    return by_id(tmp_path_factory.mktemp("suite_csv"), 97, ("r9-067", "r9-096"))


def _floor_nlp(a, floor):
    """min sum (x_i - a_i)^2 s.t. x_i - floor_i >= 0 (p = 1; the fixed neighbours' stages off)."""
    n = len(a)
    params = np.vstack([np.r_[0.0, a, 0.0], np.r_[-1e3, floor, -1e3], np.r_[0.0, np.ones(n), 0.0]])
    z = ca.SX.sym("z", 3)
    P = ca.SX.sym("P", 3)
    stage, deriv = stage_pair(z, P, P[2] * (z[1] - P[0]) ** 2, ca.vertcat(P[2] * (z[1] - P[1]) + (1 - P[2])))
    return from_stage_functions(stage, deriv, np.zeros(2), np.zeros(2), params, np.full(n, -10.0),
                                np.full(n, 10.0))


def test_stop_ends_the_run_at_the_callers_iterate_and_says_so():
    n = 300
    a = np.sin(np.linspace(0.0, 6.0, n))
    nlp = _floor_nlp(a, np.full(n, 0.2))
    seen = []

    def stop(it, kkt, f, mu, delta):
        seen.append((it, kkt, f))
        assert mu > 0.0 and delta >= 0.0
        return f is not None and sum(s[2] is not None for s in seen) == 3

    res = ipm.solve(nlp, np.zeros(n), stop=stop)  # x = 0 violates x >= 0.2: infeasible iterates first
    assert seen[0][2] is None  # called at infeasible iterates too, without an objective
    assert res.termination is Termination.STOPPED and not res.success and not res.acceptable
    assert "stopped by the caller" in res.status
    it, kkt, f = seen[-1]
    assert res.iterations == it and res.kkt_error == kkt and res.f == pytest.approx(f, rel=1e-12)
    assert res.primal_infeasibility == 0.0 and np.all(res.x > 0.2)  # the feasible iterate itself
    full = ipm.solve(nlp, np.zeros(n))
    assert full.success and full.iterations > res.iterations


def _recorded(monkeypatch):
    """The ipm runs of the V3 windows (window_solve.solve_window with storage v3), as (kwargs, result)."""
    solve, solve_window, runs, storage = ipm.solve, window_solve.solve_window, [], []

    def recording(nlp, x0, **kw):
        res = solve(nlp, x0, **kw)
        if storage[-1] == "v3":
            runs.append((kw, res))
        return res

    def window(problem, axis, w, st, *a, **kw):
        storage.append(st)
        try:
            return solve_window(problem, axis, w, st, *a, **kw)
        finally:
            storage.pop()

    monkeypatch.setattr(ipm, "solve", recording)
    monkeypatch.setattr(window_solve, "solve_window", window)
    return runs


def _v3_design(monkeypatch, data, settled=True):
    """The V3 design of the problem ``data`` with every ipm.solve call recorded (``_recorded``),
    certified and no worse than the filter, and (``settled``) converged or acceptable."""
    runs = _recorded(monkeypatch)
    problem = problem_from_dict(data)
    res = design(problem, resolve(problem, {"storage": "v3"}))
    v3_certified_no_worse(problem, res)
    if settled:
        assert res.status.value in ("converged", "acceptable"), (res.status, res.detail)
    return runs, res


def test_warm_attempt_at_its_iteration_limit_is_continued_not_restarted(problems, monkeypatch):
    # the crawl to the limit needs one second-order correction per iteration (V3_MAX_SOC: with
    # four the warm attempt succeeds, test_second_order_corrections_end_the_crawl_of_a_warm_attempt)
    monkeypatch.setattr(window_solve, "V3_MAX_SOC", 1)
    runs, res = _v3_design(monkeypatch, problems["r9-067"])
    # no V3 window solved from ipm's default start (mu0 = 0.1): before, r9-067's window 1279-1340
    # (axis y) was, after both warm attempts ran to V3_WARM_MAX_ITER
    assert all("mu0" in kw for kw, _ in runs), [kw for kw, _ in runs]
    limit = [r for kw, r in runs if r.termination is Termination.MAX_ITER]
    cont = [(kw, r) for kw, r in runs if kw["mu0"] < window_solve.V3_WARM_MU0]
    assert limit and cont and all(r.success for _, r in cont)
    assert cont[0][0]["mu0"] == pytest.approx(max(limit[0].mu, window_solve.IPM_MU_MIN_V3_FREE))
    # the same V3 result as with the default start (ISE 0.0622637 s; objective to 1e-6)
    assert res.ise == pytest.approx(0.0622636946, rel=1e-6)


def test_second_order_corrections_end_the_crawl_of_a_warm_attempt(problems, monkeypatch):
    # r9-067's window 1279-1340 (axis y): with one correction per iteration the full step left
    # the curved (27) and "(27) held b" negative on ~100 stages, halved 6-10 times, and the warm
    # attempt crawled to its limit (150 iterations, then 27 continued); with V3_MAX_SOC (4) 61
    runs, res = _v3_design(monkeypatch, problems["r9-067"])
    assert all(kw.get("max_soc") == window_solve.V3_MAX_SOC for kw, _ in runs)
    assert all(r.success for _, r in runs), [(kw, r.status) for kw, r in runs]  # no limit, no retry
    window = [r for _, r in runs if r.x.size == 2 * 62]  # k and b on the 62 samples 1279-1340
    assert len(window) == 1 and window[0].iterations < 100, [r.iterations for r in window]
    # the same V3 result as the continued crawl's (test above)
    assert res.ise == pytest.approx(0.0622636946, rel=1e-6)


def test_warm_attempt_still_infeasible_is_stopped_and_retried_with_the_smaller_push(problems, monkeypatch):
    runs, res = _v3_design(monkeypatch, problems["r9-096"])
    stopped = [(i, r) for i, (_, r) in enumerate(runs) if r.termination is Termination.STOPPED]
    assert stopped, [(kw, r.status) for kw, r in runs]
    for i, r in stopped:
        assert r.iterations == window_solve.V3_WARM_INFEASIBLE_ITER + 1 and r.primal_infeasibility > 0
        kw, nxt = runs[i + 1]  # the same window with the smaller push, from the same warm mu0
        assert kw["bound_push"] == window_solve.V3_WARM_RETRY_PUSH and kw["mu0"] == window_solve.V3_WARM_MU0
        assert nxt.success
        # the retry is watched as the first attempt is (r257-000's 7,601-sample window: the retry
        # ran 150 iterations to its limit, stalled at mu0 with corrections; now stopped after 27)
        assert isinstance(kw.get("stop"), window_solve._WarmWatch)
    # the free-damping window took 150 infeasible warm iterations, then 28: now 31 + 28
    assert sum(r.iterations for _, r in runs) < 150, [(kw.get("bound_push"), r.iterations) for kw, r in runs]


@pytest.fixture(scope="module")
def r9_015(tmp_path_factory):
    return problem_from_dict(by_id(tmp_path_factory.mktemp("suite_csv_015"), 16, ("r9-015",))["r9-015"])


def test_feasible_trials_end_the_infeasible_phase_of_a_warm_attempt(r9_015, monkeypatch):
    # r9-015's 1326-sample window (axis y): the pushed start violates (27); the l1 phase rejected
    # trial points that satisfy every condition (their slacks s + a ds above the curved (27)), the
    # warm attempt was stopped infeasible after 31 iterations and the smaller push took 47; judged
    # on s = c (ipm.solve's feasible_trials) the first warm attempt succeeds in 29
    runs = _recorded(monkeypatch)
    res = design(r9_015, resolve(r9_015, {"storage": "v3"}))
    v3_certified_no_worse(r9_015, res)
    assert all(kw.get("feasible_trials") for kw, _ in runs)
    window = [r for _, r in runs if r.x.size == 2 * 1326]
    assert len(window) == 1 and window[0].success and window[0].iterations < 40, [r.status for r in window]
    assert res.ise == pytest.approx(0.0418476073, rel=1e-6)  # as with the smaller push's solve


@pytest.fixture(scope="module")
def stall_problems(tmp_path_factory):
    out = by_id(tmp_path_factory.mktemp("suite_csv_73"), 56, ("r73-055",), seed=73)
    out.update(by_id(tmp_path_factory.mktemp("suite_csv_9"), 10, ("r9-009",)))
    return out


def test_warm_attempt_stalled_under_inertia_corrections_goes_to_the_default_start(stall_problems, monkeypatch):
    runs, res = _v3_design(monkeypatch, stall_problems["r73-055"])
    stalled = [(i, r) for i, (_, r) in enumerate(runs)
               if r.termination is Termination.STOPPED and r.primal_infeasibility == 0.0]
    assert len(stalled) == 1, [(kw, r.status) for kw, r in runs]
    i, r = stalled[0]
    assert window_solve.V3_WARM_STALL_ITER < r.iterations < window_solve.V3_WARM_MAX_ITER
    kw, nxt = runs[i + 1]  # the same window from ipm's default start: no continuation, no smaller push
    assert "mu0" not in kw and kw["bound_push"] == 1e-2 and nxt.success
    # that window's runs took 150 + 49 iterations (warm attempt at its limit, continued); now 13 + 44
    assert r.iterations + nxt.iterations < 100
    # the same V3 result as before (ISE 0.0936932 s against V4's 0.817 s)
    assert res.ise == pytest.approx(0.0936931977, rel=1e-6)


def test_warm_attempt_that_converges_is_not_stopped(stall_problems, monkeypatch):
    runs, res = _v3_design(monkeypatch, stall_problems["r9-009"], settled=False)
    assert runs and all("mu0" in kw and r.success for kw, r in runs), [(kw, r.status) for kw, r in runs]
    assert res.ise == pytest.approx(2.64033064e-07, rel=1e-6)


@pytest.fixture(scope="module")
def crawl_problem(tmp_path_factory):
    return by_id(tmp_path_factory.mktemp("suite_csv_73c"), 72, ("r73-071",), seed=73)["r73-071"]


def test_barrier_raised_where_the_steps_after_a_decrease_crawl(crawl_problem, monkeypatch):
    # r73-071's 8,495-sample b-free window (explicit damping, free there: k, d, b): after the
    # decreases 1.5e-4 -> 1.8e-6 -> 1e-8 a block of b samples going to b's lower bound moved a
    # sample every two iterations under the fraction to the boundary (steps 0.004-0.1), 26 + 54 of the
    # warm attempt's 92 iterations; raised to the geometric mean after three steps shorter than
    # ipm.CRAWL_ALPHA (ipm.solve's relax_crawl, V3's warm attempts only), 57
    runs, res = _v3_design(monkeypatch, crawl_problem)
    warm = [(kw, r) for kw, r in runs if kw.get("mu0") == window_solve.V3_WARM_MU0]
    window = [r for _, r in warm if r.x.size == 3 * 8495]
    assert len(window) == 1 and window[0].success and window[0].iterations < 70, [r.iterations for r in window]
    assert all(kw.get("relax_crawl") for kw, _ in warm)
    assert not any(kw.get("relax_crawl") for kw, _ in runs if kw.get("mu0") != window_solve.V3_WARM_MU0)
    # V3's ISE 0.0104513255 s before (+3.8e-5 relative now; V4 0.0135 s)
    assert res.ise == pytest.approx(0.0104517192, rel=1e-6)
