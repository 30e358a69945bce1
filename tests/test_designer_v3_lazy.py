"""V3's fixed costs that do not change its design (vicopt/designer/run.py, bounds.py).

- run._best_candidate: the held verdict (``certify.held_verdict``, a ``check_sampled`` of the
  axis) only for the candidates that can be chosen, in ascending objective up to the first that
  holds; the choice that of ``min`` over (fails held, objective) with every verdict. On r9-182
  of the random suite the V4 and V2 candidates' objectives are above the b-free optimum's,
  which holds: their verdicts (the V4 candidate's with its b = (1 - eps) d,
  ``certify.v3_held_b_checked``) were computed before and are not now; the V3 design is the
  same bit for bit.
- bounds._box_smoothing_bracket with ``state``: a second call with another ``enough`` resumes
  the iterations where the first stopped (objective_floor's bracket, V3 asks before and after
  the b-free solve), with the answers of fresh calls; no iteration where the unconstrained
  minimum clipped into the box is below ``enough``.
"""

from __future__ import annotations

import numpy as np

import vicopt.designer.bounds as bounds
from vicopt.designer import design, resolve, run
from vicopt.problem import problem_from_dict
from suite_util import by_id
from test_designer_v3_bound_answers import _step_problem


def _eager(cands, verdict):
    for c in cands:
        if c[3] is None:
            c[3] = verdict(c)
    return min(cands, key=lambda c: (bool(c[3]), c[0])) if cands else None


def test_best_candidate_is_min_with_fewer_verdicts():
    rng = np.random.default_rng(5)
    saved = 0
    for _ in range(400):
        m = int(rng.integers(0, 6))
        values = rng.choice([1.0, 2.0, 3.0, 4.0], size=m)  # ties: the first added wins
        fails = [str(rng.integers(0, 2)) if rng.random() < 0.7 else "" for _ in range(m)]
        fails = ["" if f == "0" else ("held fails" if f else f) for f in fails]
        known = rng.random(m) < 0.3
        lazy = [[values[i], i, f"rep{i}", (fails[i] if known[i] else None)] for i in range(m)]
        eager = [list(c) for c in lazy]
        asked = []

        def verdict(c, asked=asked, fails=fails):
            asked.append(c[1])
            return fails[c[1]]

        got = run._best_candidate(lazy, verdict)
        want = _eager(eager, lambda c, fails=fails: fails[c[1]])
        assert (got is None) == (want is None)
        if got is None:
            continue
        assert got[1] == want[1] and got[3] == want[3]
        # every verdict asked is of a candidate not above the one chosen where that holds
        if not got[3]:
            assert all(values[i] <= got[0] for i in asked)
        saved += sum(1 for c in eager if c[3] is not None) - sum(1 for c in lazy if c[3] is not None)
    assert saved > 0


def test_v3_asks_no_held_verdict_of_a_candidate_that_cannot_win(tmp_path, monkeypatch):
    data = by_id(str(tmp_path), 183, {"r9-182"})["r9-182"]
    problem = problem_from_dict(data)
    opts = resolve(problem, {"storage": "v3", "damping": "coupled"})
    values, asked = {}, []
    real_value, real_verdict = run.objective_value, run.held_verdict

    def value(problem_, prof, opts_, desired=None, window=None):
        v = real_value(problem_, prof, opts_, desired, window=window)
        if window is None and len(prof.axes) == 1:
            (ax,) = prof.axes.values()
            values[id(ax)] = (ax, v)  # the axis kept alive: no id reused
        return v

    def verdict(t, n, ax, storage, des):
        asked.append(id(ax))
        return real_verdict(t, n, ax, storage, des)

    v4_b = []
    real_b = run.v3_held_b_checked

    def held_b(*a, **k):
        v4_b.append(1)
        return real_b(*a, **k)

    monkeypatch.setattr(run, "objective_value", value)
    monkeypatch.setattr(run, "held_verdict", verdict)
    monkeypatch.setattr(run, "v3_held_b_checked", held_b)
    res = design(problem, opts)
    monkeypatch.undo()
    assert not v4_b, "the V4 candidate's b and verdict, though the b-free optimum below it holds"
    assert res.success and res.certificate.holds, res.detail
    (rep,) = res.axes.values()
    assert "V3 optimum (b free)" in rep.note and "held certificate" not in rep.note
    chosen = real_value(problem, res.profile, opts, problem.desired_profile())
    assert len(values) >= 3  # the V4, b-free and V2 candidates
    assert asked and all(values[i][1] <= chosen for i in asked), "a verdict of a candidate above the one chosen"
    # the same design as with every verdict computed (the choice before)
    monkeypatch.setattr(run, "_best_candidate", _eager)
    eager = design(problem, opts)
    monkeypatch.undo()
    assert eager.ise == res.ise and eager.objective_value == res.objective_value
    for n, a in res.profile.axes.items():
        b = eager.profile.axes[n]
        assert np.array_equal(a.k, b.k) and np.array_equal(a.d, b.d) and np.array_equal(a.extra["b"], b.extra["b"])
        assert res.axes[n].note == eager.axes[n].note and res.axes[n].status is eager.axes[n].status


def _counting_cholesky(monkeypatch):
    calls = []
    real = bounds.cholesky_banded

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(bounds, "cholesky_banded", counted)
    return calls


def test_box_bracket_resumed_gives_the_fresh_answers(monkeypatch):
    problem = _step_problem()
    des = problem.desired_profile().axes["x"]
    sk = bounds.objective_span(des.k)
    target, dt, rho = des.k / sk, problem.dt, float(resolve(problem, {"storage": "v3"}).regularisation)
    lo, hi = float(target.min()), float(target.max())
    tight, _ = bounds._box_smoothing_bracket(target, dt, rho, lo, hi)
    assert tight > 0
    calls = _counting_cholesky(monkeypatch)
    fresh_calls = resumed_calls = 0
    rels = (0.5, 0.999, 1.0001, 1.02, 1.3, 3.0)
    for r1 in rels:
        for r2 in rels:
            state = {}
            first = bounds._box_smoothing_bracket(target, dt, rho, lo, hi, r1 * tight, state=state)
            assert (first[0] >= r1 * tight) == (bounds._box_smoothing_bracket(target, dt, rho, lo, hi, r1 * tight)[0]
                                                >= r1 * tight)
            calls.clear()
            fresh = bounds._box_smoothing_bracket(target, dt, rho, lo, hi, r2 * tight)
            fresh_calls += len(calls)
            calls.clear()
            resumed = bounds._box_smoothing_bracket(target, dt, rho, lo, hi, r2 * tight, state=state)
            resumed_calls += len(calls)
            assert (resumed[0] >= r2 * tight) == (fresh[0] >= r2 * tight), (r1, r2)
            assert (resumed[1] < r2 * tight) <= (resumed[0] < r2 * tight)
            assert resumed[0] <= tight * (1 + 1e-9) and resumed[1] >= tight * (1 - 1e-9)
    assert resumed_calls < fresh_calls, (resumed_calls, fresh_calls)


def test_box_bracket_no_iteration_where_the_clipped_minimum_answers(monkeypatch):
    n = np.arange(201)
    target = np.where(n >= 100, 1.0, 0.2)  # a step: the unconstrained minimum rings out of the box
    dt, rho = 1e-2, 1e-6
    lower, upper = bounds._box_smoothing_bracket(target, dt, rho, 0.2, 1.0)
    calls = _counting_cholesky(monkeypatch)
    values = []
    real = bounds._smoothing_value

    def value(*a, **k):
        values.append(1)
        return real(*a, **k)

    monkeypatch.setattr(bounds, "_smoothing_value", value)
    got = bounds._box_smoothing_bracket(target, dt, rho, 0.2, 1.0, 2.0 * upper)
    # H's factor; the values at the unconstrained minimum (its dual value) and the clipped point: no iteration
    assert len(calls) == 1 and len(values) == 2
    assert got[0] < 2.0 * upper and got[1] < 2.0 * upper
    assert got[0] <= lower * (1 + 1e-12) and got[1] >= lower
