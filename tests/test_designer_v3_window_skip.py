"""V3's b-free solve keeps the V4 optimum on the windows where it is at the window's floor
(vicopt/designer/run.py ``_windows_at_floor``, bounds.window_floor).

- bounds.window_floor is a lower bound of the window's part of the objective (the terms centred
  at lo - 1 .. hi + 1, axis.objective_value with ``window``) over every profile that keeps the
  desired samples outside the window and the window's stiffness box inside it: checked against
  an independent dense bounded least-squares solve of exactly that minimum (scipy's BVLS), and
  below the window part of the V4 design and of the b-free V3 solve of every window on
  random-suite problems.
- On r9-137 and r9-022 (step schedules whose axes have a window that V4 takes to its floor and
  one it does not) V3 now solves fewer windows b-free, keeps V4's there, and its objective per
  axis is within run.V3_FLOOR_RTOL of that with every window solved; the result is certified,
  held with its own b and no worse than the filter."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from vicopt.conditions import check
from vicopt.designer import design, resolve
from vicopt.designer.axis import objective_span, objective_value
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import problem_from_dict
from vicopt.profile import AxisProfile, Profile
from vicopt.sampled import check_sampled
from suite_util import by_id

import vicopt.designer.bounds as bounds
import vicopt.designer.run as run


def _dense_window_minimum(kbar, dt, rho, lo, hi):
    """min over k_lo .. k_hi in [min, max] of kbar over lo - 2 .. hi + 2 (k = kbar elsewhere) of
    dt sum over the centres c = lo - 1 .. hi + 1 (within 1 .. N - 1) of ((kbar_c - k_c) / S)^2 +
    rho ((k_{c+1} - 2 k_c + k_{c-1}) / (dt^2 S))^2, S the span of kbar: a dense least squares in
    the window's samples, solved by scipy's bounded-variable least squares. Returns (minimum,
    minimiser k over the whole grid)."""
    N = len(kbar) - 1
    S = objective_span(kbar)
    x = kbar / S
    m = hi - lo + 1
    centres = [c for c in range(lo - 1, hi + 2) if 1 <= c <= N - 1]
    s = np.sqrt(rho) / dt ** 2
    A, b = [], []
    for c in centres:
        if lo <= c <= hi:
            row = np.zeros(m)
            row[c - lo] = 1.0
            A.append(row)
            b.append(x[c])
        row, rhs = np.zeros(m), 0.0
        for j, w in ((c - 1, s), (c, -2.0 * s), (c + 1, s)):
            if lo <= j <= hi:
                row[j - lo] = w
            else:
                rhs -= w * x[j]
        A.append(row)
        b.append(rhs)
    box = x[np.clip(np.arange(lo - 2, hi + 3), 0, N)]
    y = lsq_linear(np.array(A), np.array(b), bounds=(float(np.min(box)), float(np.max(box))), method="bvls",
                   tol=1e-15).x
    k = kbar.astype(float).copy()
    k[lo:hi + 1] = y * S
    acc = (k[2:] - 2.0 * k[1:-1] + k[:-2]) / dt ** 2
    value = dt * sum(((kbar[c] - k[c]) / S) ** 2 + rho * (acc[c - 1] / S) ** 2 for c in centres)
    return value, k


def _targets(N, rng):
    """A fall, a rise, a pulse, a staircase, a random walk: desired stiffness [N/m]."""
    n = np.arange(N + 1)
    s1, s2 = sorted(rng.choice(np.arange(N // 4, 3 * N // 4), size=2, replace=False))
    lv = rng.uniform(10.0, 500.0, size=3)
    return [np.where(n >= s1, 50.0, 400.0), np.where(n >= s1, 300.0, 20.0),
            np.where((n >= s1) & (n < s2), 200.0, 30.0), np.select([n < s1, n < s2], lv[:2], lv[2]),
            100.0 + np.cumsum(rng.normal(size=N + 1))]


@pytest.mark.parametrize("N, dt, rho", [(40, 1e-2, 1e-6), (80, 5e-3, 1e-6), (80, 1e-3, 1e-8), (60, 1e-2, 1e-5)])
def test_window_floor_is_below_the_dense_window_minimum(N, dt, rho):
    """Against the exact window minimum (dense BVLS) on windows inside the grid, from its first
    sample, to its last and to the one before: never above it (a lower bound) and within 1e-6 of
    it (the box's widening, 1e-7 of its range); the window part of the dense minimiser is that
    minimum (axis.objective_value with ``window`` sums the same terms)."""
    rng = np.random.default_rng(N)
    opts = SimpleNamespace(regularisation=rho, damping="coupled", damping_weight=0.1)
    problem = SimpleNamespace(dt=dt)
    for kbar in _targets(N, rng):
        des = AxisProfile(k=kbar, d=np.full(N + 1, 5.0), mass=1.0)
        for lo, hi in ((5, N - 5), (1, N - 3), (3, N), (2, N - 1)):
            exact, k = _dense_window_minimum(kbar, dt, rho, lo, hi)
            got = bounds.window_floor(problem, "x", opts, des, lo, hi)
            assert got <= exact * (1.0 + 1e-10) + 1e-15, (lo, hi, got, exact)
            assert got >= exact * (1.0 - 1e-6) - 1e-15, (lo, hi, got, exact)
            part = objective_value(problem, Profile(t=dt * np.arange(N + 1), axes={"x": AxisProfile(
                k=k, d=des.d, mass=1.0)}), opts, Profile(t=dt * np.arange(N + 1), axes={"x": des}), window=(lo, hi))
            assert part == pytest.approx(exact, rel=1e-9, abs=1e-15)


@pytest.fixture(scope="module")
def problems(tmp_path_factory):
    return by_id(tmp_path_factory.mktemp("wfloor_csv"), 200, ("r9-022", "r9-137", "r9-096"))


def _spy(monkeypatch):
    runs = []
    inner = run._run

    def spy(problem, storage, *a, **k):
        out = inner(problem, storage, *a, **k)
        runs.append((storage, out[0], dict(out[1])))  # the reports as _run returned them
        return out

    monkeypatch.setattr(run, "_run", spy)
    return runs


@pytest.mark.parametrize("pid", ["r9-022", "r9-137", "r9-096"])
def test_window_floor_is_below_the_v4_and_b_free_windows(problems, monkeypatch, pid):
    """Every window of the V4 design (with the window skip off, every window solved b-free): the
    window floor is below the window part of the V4 optimum and of the b-free V3 optimum; on
    each problem V4 is within 1e-6 of it on one window at least (the windows the skip keeps)."""
    problem = problem_from_dict(problems[pid])
    opts = resolve(problem, {"storage": "v3"})
    desired = problem.desired_profile()
    t = problem.times()
    runs = _spy(monkeypatch)
    monkeypatch.setattr(run, "window_floor", lambda *a, **k: 0.0)
    design(problem, opts)
    (_, v4, rep4), (storage, v3, _) = runs[:2]
    assert storage == "v3"
    at = 0
    for n, rep in rep4.items():
        for w in rep.windows:
            floor = bounds.window_floor(problem, n, opts, desired.axes[n], w.lo, w.hi)
            assert floor > 0
            for prof in (v4, v3):
                if n not in prof.axes:
                    continue
                part = objective_value(problem, Profile(t=t, axes={n: prof.axes[n]}), opts, desired,
                                       window=(w.lo, w.hi))
                assert floor <= part * (1.0 + 1e-12), (n, w.lo, w.hi, floor, part)
            part4 = objective_value(problem, Profile(t=t, axes={n: v4.axes[n]}), opts, desired, window=(w.lo, w.hi))
            at += part4 <= floor * (1.0 + 1e-6)
    assert at >= 1


@pytest.mark.parametrize("pid", ["r9-022", "r9-137"])
def test_v3_keeps_the_v4_windows_at_their_floor(problems, monkeypatch, pid):
    """r9-022 (axis x: a window V4 takes to its floor, one it does not), r9-137 (two axes, each
    with one such window): V3's b-free solve runs on fewer windows than the V4 design has, the
    V4 optimum stands on the others, and each axis's objective is within V3_FLOOR_RTOL of that
    with every window solved (window_floor 0); certified, held with its b, no worse."""
    problem = problem_from_dict(problems[pid])
    opts = resolve(problem, {"storage": "v3"})
    desired = problem.desired_profile()
    t = problem.times()
    runs = _spy(monkeypatch)
    v3 = design(problem, opts)
    (_, v4, rep4), (storage, _, rep3) = runs[:2]
    assert storage == "v3"
    n4 = sum(len(r.windows) for r in rep4.values())
    kept = [n for n in rep4 if "V4 optimum kept" in v3.axes[n].note]
    assert kept
    for n in kept:  # the kept windows carry V4's samples
        keep = run._windows_at_floor(problem, opts, v4, rep4[n], desired, n)
        assert keep
        for lo, hi in keep:
            np.testing.assert_array_equal(v3.profile.axes[n].k[lo:hi + 1], v4.axes[n].k[lo:hi + 1])
    solved = sum(len(r.windows) for r in rep3.values())
    assert solved < n4, (solved, n4)
    assert v3.success, v3.detail
    assert check(v3.profile, "v3", alpha=v3.alpha).holds
    assert check_sampled(v3.profile, "v3").holds
    assert v3.ise <= ise(filter_problem(problem, "v4-smooth"), desired)
    runs.clear()
    monkeypatch.setattr(run, "window_floor", lambda *a, **k: 0.0)
    full = design(problem, opts)
    assert sum(len(r.windows) for r in runs[1][2].values()) == n4
    for n in problem.axis_names:
        a = objective_value(problem, Profile(t=t, axes={n: v3.profile.axes[n]}), opts, desired)
        b = objective_value(problem, Profile(t=t, axes={n: full.profile.axes[n]}), opts, desired)
        assert a <= b * (1.0 + run.V3_FLOOR_RTOL), (n, a, b)
    assert v3.iterations < full.iterations
