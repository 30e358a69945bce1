"""Windows of damping-only switches: long enough for the filter's damping transition.

At a switch where only the desired damping changes, the window spans the samples until the
initial damping (the online filter's output) settles within MOVE_TOL of the damping step, at
least a quarter of the samples to the next switch (``windows.settle_samples``; the quarter alone
before). Random-suite problem r31-166 (seed 31, explicit damping): axis x's damping falls from
36.0 to 0.98 N s/m at a constant 5.9 N/m; with the quarter its window was grown twice (a
4,996-sample window solved to the interior point's iteration limit on the way), with the
filter's settling time it is grown once, to the whole axis.
"""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.conditions import check
from vicopt.designer import axis as designer_axis
from vicopt.designer import design, ipm, resolve, window_solve, windows
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from suite_util import by_id


def test_damping_only_switch_spans_the_filters_damping_transition():
    N, s, s_next = 20_000, 5_000, 18_000
    kbar = np.full(N + 1, 4.0)
    kbar[s_next:] = 8.0
    dbar = np.full(N + 1, 2.0)
    dbar[s:] = 30.0
    k_f = kbar.copy()
    d_f = dbar.copy()
    ramp = 7_000  # the filter's damping rises over 7,000 samples, more than a quarter to the next switch
    d_f[s:s + ramp] = 2.0 + 28.0 * np.arange(1, ramp + 1) / ramp * (1 - 1e-6)
    sw = windows.switch_samples(kbar, dbar)
    assert list(sw) == [s, s_next]
    quarter = windows.settle_samples(k_f, kbar, sw)
    T = windows.settle_samples(k_f, kbar, sw, d_f, dbar)
    assert quarter[0] == (s_next - s) // 4
    assert 0.99 * ramp <= T[0] <= ramp + 1  # the first sample within MOVE_TOL of the damping step
    assert T[1] == quarter[1]  # a stiffness switch: the stiffness's settling time as before
    # a damping-only switch whose filter settles sooner keeps the quarter
    d_fast = dbar.copy()
    assert windows.settle_samples(k_f, kbar, sw, d_fast, dbar)[0] == quarter[0]
    w = windows.initial_windows(kbar, dbar, k_f, 1000.0, False, d_filter=d_f)
    assert w[0].lo == max(1, s - T[0] - 200) and w[0].hi >= s + 1.5 * T[0]


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    return problem_from_dict(by_id(tmp_path_factory.mktemp("suite_csv"), 200, ("r31-166",), seed=31)["r31-166"])


def _design_counting(problem, monkeypatch, damping_settle, as_measured=True):
    """The V4 design and the sum of (samples x iterations) of its interior-point solves;
    ``as_measured``: with the damping-only window's stiffness box of 1e-12 and coupled windows
    beside the free ones, the designer this rule was measured on (since ``window_solve.K_FIXED_BOX`` =
    1e-6 and ``coupling.explicit_free_reason`` the quarter windows of r31-166 cost 0.56M against
    1.10M with the damping's settling time: docs/designer.md)."""
    work = []
    real_solve, real_settle = ipm.solve, windows.settle_samples

    def spy(nlp, x0, **kw):
        res = real_solve(nlp, x0, **kw)
        work.append(nlp.n * res.iterations)
        return res

    def quarter_only(k_filter, kbar, sw, d_filter=None, dbar=None):
        return real_settle(k_filter, kbar, sw)

    monkeypatch.setattr(ipm, "solve", spy)
    if as_measured:
        monkeypatch.setattr(window_solve, "K_FIXED_BOX", 1e-12)
        monkeypatch.setattr(designer_axis, "explicit_free_reason", lambda *a: None)
    if not damping_settle:
        monkeypatch.setattr(windows, "settle_samples", quarter_only)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    monkeypatch.undo()
    return res, sum(work)


def test_r31_166_windows_from_the_damping_settling_time(problem, monkeypatch):
    new, new_work = _design_counting(problem, monkeypatch, True)
    old, old_work = _design_counting(problem, monkeypatch, False)
    assert new_work < 0.5 * old_work, (new_work, old_work)
    floor = ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
    for res in (new, old):
        assert check(res.profile, "v4").holds
        assert res.ise <= floor
    assert new.ise == pytest.approx(old.ise, rel=1e-4)
    # today's designer: both certified and no worse than the filter
    for settle in (True, False):
        res, _ = _design_counting(problem, monkeypatch, settle, as_measured=False)
        assert check(res.profile, "v4").holds
        assert res.ise <= floor
