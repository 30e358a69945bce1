"""The stiffness box of a damping-only window (``window_solve.K_FIXED_BOX``).

Where the desired stiffness is constant on a window (explicit damping that changes at a constant
stiffness: the window's damping is free), the normalised stiffness g is held at its level by a
box 0 <= g <= K_FIXED_BOX. With a box of 1e-12 the barrier's curvature of g, about 8 mu / W^2,
reached 1e21, the Newton matrix did not factorise without the inertia correction's smallest shift
(then 1e-12 of its largest diagonal entry, ~1e9 on every variable), and the damping's steps became
gradient steps: random-suite problem r53-046 (seed 53, explicit damping), axis x, a 6,871-sample
window solved to the interior point's iteration limit (300). With 1e-6 it converges in about 40
iterations. With the smallest shift 1e-20 of that entry (``ipm.DELTA_MIN_FEASIBLE``) the box of
1e-12 converges too, but in 274 iterations: the box 1e-6 stands on its own.
"""

from __future__ import annotations

import numpy as np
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
    return problem_from_dict(by_id(tmp_path_factory.mktemp("suite_csv"), 200, ("r53-046",), seed=53)["r53-046"])


def _design(problem, monkeypatch, box):
    """The V4 design and, per interior-point solve of a window with a constant desired stiffness,
    (samples, iterations, success)."""
    fixed = []
    real_solve = ipm.solve

    def spy(nlp, x0, **kw):
        res = real_solve(nlp, x0, **kw)
        if nlp.p == 2 and np.all(nlp.ub[0::2] <= box):  # free damping, stiffness in its box
            fixed.append((nlp.n, res.iterations, res.success))
        return res

    monkeypatch.setattr(ipm, "solve", spy)
    monkeypatch.setattr(window_solve, "K_FIXED_BOX", box)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    monkeypatch.undo()
    return res, fixed


def test_damping_only_window_converges(problem, monkeypatch):
    assert window_solve.K_FIXED_BOX == 1e-6
    new, new_fixed = _design(problem, monkeypatch, 1e-6)
    old, old_fixed = _design(problem, monkeypatch, 1e-12)
    # the first window of axis x (6,871 samples): with the box 1e-12 several times the iterations
    # (274 at the floor 1e-20; the iteration limit, 300, at the former floor 1e-12), converged with 1e-6
    assert old_fixed and old_fixed[0][0] > 5000 and old_fixed[0][1] >= 200, old_fixed
    assert new_fixed and new_fixed[0][0] == old_fixed[0][0] and new_fixed[0][1] < 100 and new_fixed[0][2], new_fixed
    assert new_fixed[0][1] < 0.4 * old_fixed[0][1], (new_fixed, old_fixed)
    floor = ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
    for res in (new, old):
        assert res.success
        assert check(res.profile, "v4").holds
        assert res.ise <= floor
    # the stiffness of the damping-only window stays at its level to the box
    k, kbar = new.profile.axes["x"].k, problem.desired_axis("x").k
    w = new.axes["x"].windows[0]
    seg = slice(w.lo, w.hi + 1)
    if np.ptp(kbar[w.lo - 2:w.hi + 3]) == 0.0:
        assert np.max(np.abs(k[seg] - kbar[seg])) <= 1e-6 * max(float(kbar[seg][0]), 1.0)
