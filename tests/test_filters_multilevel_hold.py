"""The paper's filters (19) and (36) as steppers (``MultiLevelFilter``) have a fixed-point
shortcut (``hold``) that :func:`vicopt.filters.run` uses on long runs of constant desired input:
its outputs and final state are those of the sample-by-sample loop bit for bit, and on step
schedules it leaves most samples unstepped (the V2 design's start, V3's V2 candidate's start)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from conftest import make_problem, random_problems
from vicopt.designer.storages import SAMPLED_MARGIN
from vicopt.filters import MultiLevelFilter, run


def _state(st):
    """The stepper's state: its attributes and its segment's (Segment has slots, no __eq__)."""
    out = {k: v for k, v in vars(st).items() if k != "seg"}
    out["seg"] = {a: getattr(st.seg, a) for a in type(st.seg).__slots__}
    return out


def _pair(problem, name, law, margin):
    des = problem.desired_axis(name)
    alpha = problem.alpha() if law == "v2" else 0.0

    def make():
        return MultiLevelFilter(law, des.mass, problem.beta, problem.dt, float(des.k[0]), float(des.d[0]),
                                alpha=alpha, margin=margin)
    return des, make(), make()


@pytest.mark.parametrize("law, margin", [("v2", 0.0), ("v2", SAMPLED_MARGIN), ("v4", 0.0)])
@given(data=random_problems())
def test_run_with_hold_is_the_sample_by_sample_loop(law, margin, data):
    problem = make_problem(data)
    for name in problem.axes:
        des, fast, slow = _pair(problem, name, law, margin)
        kf, df = run(fast, des.k, des.d)
        out = np.array([slow.step(kb, db) for kb, db in zip(des.k.tolist(), des.d.tolist(), strict=True)])
        assert np.array_equal(kf, out[:, 0]) and np.array_equal(df, out[:, 1])
        assert _state(fast) == _state(slow)


@pytest.mark.parametrize("law, margin", [("v2", 0.0), ("v2", SAMPLED_MARGIN), ("v4", 0.0)])
def test_run_holds_the_paper_problems_plateaus(paper_problem, law, margin):
    # paper_1d's long plateaus after its transitions are fixed points of the filter: run()
    # steps few of its samples (before the shortcut it stepped every one), same outputs
    des, fast, slow = _pair(paper_problem, "x", law, margin)
    calls = []
    step = fast.step
    fast.step = lambda kb, db: calls.append(kb) or step(kb, db)
    kf, df = run(fast, des.k, des.d)
    out = np.array([slow.step(kb, db) for kb, db in zip(des.k.tolist(), des.d.tolist(), strict=True)])
    assert np.array_equal(kf, out[:, 0]) and np.array_equal(df, out[:, 1])
    assert fast.n == len(des.k) and 0 < len(calls) < len(des.k) // 2


def test_hold_refuses_a_state_that_still_moves():
    # mid-transition the state changes every step: no shortcut; nor for another target
    st = MultiLevelFilter("v2", 2.0, 5.0, 1e-3, 10.0, 2.0, alpha=0.5)
    for _ in range(10):
        st.step(100.0, 8.0)
    assert st.hold(100.0, 8.0, 50) is None
    for _ in range(20000):
        st.step(100.0, 8.0)
    n = st.n
    assert st.hold(100.0, 8.0, 50) == st.step(100.0, 8.0)
    assert st.n == n + 51
    assert st.hold(50.0, 8.0, 50) is None
