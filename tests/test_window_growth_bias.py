"""The window growth test's allowance for the barrier's offset (``window_solve._barrier_bias``).

A window's edge counts as settled when the solution is within EDGE_TOL + 2 bias of the fixed
level there (``windows.unsettled_edges``). The bias is how far the interior point leaves a plateau
inside a bound that is also its target: sqrt(mu / 2w) on the central path; for an iterate that is
not centred, 2 w h^2 <= c + r h at the plateau (c its largest complementarity product, r its dual
residual), so h <= sqrt(max(mu, c) / 2w) + r / 2w. The former allowance sqrt(max(mu, e) / 2w) from
the KKT error e hung on whether the run stopped converged or acceptable: random-suite problem
r31-055-steps, V4, axis z, a window (samples 1,533-4,426) stopped acceptable at KKT error 3.3e-6
(all of it dual residual, c = mu = 1e-9), so the allowance was 2.2e-3 and its left edge, 2.5e-3
off, counted as settled: not grown, ISE 0.316 against 0.096 with the window grown.
"""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.designer import design, resolve, window_solve
from vicopt.designer.nlp import SolverResult, Termination
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from suite_util import by_id


def _result(mu, kkt, comp, resid, termination=Termination.ACCEPTABLE, solver="ipm"):
    return SolverResult(x=np.zeros(3), z=np.zeros(0), f=0.0, termination=termination, status="", iterations=1,
                        primal_infeasibility=0.0, kkt_error=kkt, solver=solver, mu=mu, complementarity=comp,
                        dual_residual=resid)


@pytest.mark.parametrize("seed", range(5))
def test_the_allowance_bounds_a_plateaus_offset_from_its_complementarity_and_dual_residual(seed):
    # a plateau at its bound with 2 w h^2 = c + r h (stationarity 2 w h - z_b = r, z_b h = c):
    # h = (r + sqrt(r^2 + 8 w c)) / 4w, which the allowance bounds, whatever the KKT error
    rng = np.random.default_rng(seed)
    w = 10.0 ** rng.uniform(-2, 2)
    c, r, mu = 10.0 ** rng.uniform(-12, -4), 10.0 ** rng.uniform(-12, -4), 10.0 ** rng.uniform(-12, -4)
    h = (r + np.sqrt(r * r + 8.0 * w * c)) / (4.0 * w)
    bias = window_solve._barrier_bias(_result(mu, 1.0, c, r), w)
    assert h <= bias * (1.0 + 1e-12)
    assert bias == pytest.approx(np.sqrt(max(mu, c) / (2.0 * w)) + r / (2.0 * w))
    assert bias <= 2.0 * max(h, np.sqrt(mu / (2.0 * w)))  # not much more than either offset


def test_the_allowance_of_r31_055s_window_and_where_it_is_not_given():
    # r31-055's window above (w = 0.353): 4.3e-5, the barrier offset sqrt(mu / 2w) = 3.8e-5 and the
    # dual residual's share, against the KKT error's 2.2e-3
    w, mu, kkt = 0.353, 1.0e-9, 3.32e-6
    bias = window_solve._barrier_bias(_result(mu, kkt, 1.01e-9, 3.32e-6), w)
    assert np.sqrt(mu / (2.0 * w)) < bias < 2.0 * np.sqrt(mu / (2.0 * w)) < 1e-4 < np.sqrt(kkt / (2.0 * w))
    # complementarity and dual residual not reported (NaN, the defaults): from the KKT error
    assert window_solve._barrier_bias(_result(mu, kkt, float("nan"), float("nan")), w) == pytest.approx(
        np.sqrt(kkt / (2.0 * w)))
    # a failed window (grown as before) and the other solvers: 0
    for res in (_result(mu, kkt, 1e-9, 1e-6, termination=Termination.MAX_ITER),
                _result(mu, kkt, 1e-9, 1e-6, solver="ipopt")):
        assert window_solve._barrier_bias(res, w) == 0.0


def test_a_window_stopped_acceptable_is_grown_where_its_edge_is_off_by_more_than_the_barrier(tmp_path,
                                                                                          monkeypatch):
    problem = problem_from_dict(by_id(tmp_path, 60, ("r31-055",), seed=31)["r31-055"])
    seen = []
    real = window_solve._barrier_bias

    def spy(res, w):
        out = real(res, w)
        seen.append((res.termination, res.kkt_error, res.mu, w, out))
        return out

    monkeypatch.setattr(window_solve, "_barrier_bias", spy)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    # the premise: a window stopped acceptable whose KKT error would have allowed > 1e-3
    assert any(t is Termination.ACCEPTABLE and np.sqrt(max(mu, e) / (2.0 * w)) > 1e-3 and out < 1e-4
               for t, e, mu, w, out in seen), seen
    assert res.success and res.certificate.holds
    assert res.ise <= ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
    # axis z's window of samples 1,533-4,426 grown to the left (a window of 4,426 samples at main)
    assert any(w.lo < 1533 and w.hi >= 4426 for w in res.axes["z"].windows), res.axes["z"].windows
