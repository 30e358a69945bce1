"""ipm.solve's ``stop``: it ends a run where the caller says, with termination ``STOPPED`` (not
a success) and the iterate and KKT error it was called with.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vicopt.designer import ipm
from vicopt.designer.nlp import Termination, from_stage_functions, stage_pair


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

    def stop(it, kkt, f):
        seen.append((it, kkt, f))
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
