"""The V4 design's held-profile certificate (docs/sampled.md) is judged once per axis.

``certify.never_worse`` checks it on every axis it keeps (the design or the filter's output);
``run._design`` checks only what never_worse did not: the axes that failed, and the filter's
output where it replaces the whole profile (a path that needs a whole-profile certificate that
fails while every axis holds on its own, reached here by a stand-in checker).
"""

from __future__ import annotations

import pytest

from vicopt.conditions import check
from vicopt.designer import certify, design, resolve
from vicopt.designer import run as run_mod
from vicopt.designer.result import SolveStatus
from vicopt.problem import problem_from_dict

PROBLEM = {"name": "held-once", "rate_hz": 500.0, "duration_s": 3.0, "beta": 10.0,
           "axes": {"x": {"mass": 2.0, "stiffness": [[0, 20.0], [1.0, 80.0], [2.0, 30.0]], "damping_ratio": 0.3},
                    "y": {"mass": 1.0, "stiffness": [[0, 50.0], [1.5, 10.0]], "damping_ratio": 0.5}}}


@pytest.fixture()
def problem():
    return problem_from_dict(PROBLEM)


def _counting(monkeypatch, calls, answer=None):
    real = certify.held_failure

    def held_failure(t, name, ax, storage, des):
        calls.append((name, ax))
        return real(t, name, ax, storage, des) if answer is None else answer(name, ax)

    monkeypatch.setattr(certify, "held_failure", held_failure)  # never_worse's
    monkeypatch.setattr(run_mod, "held_failure", held_failure)  # _design's


def test_held_certificate_is_judged_once_per_axis(problem, monkeypatch):
    t, desired = problem.times(), problem.desired_profile()
    calls = []
    _counting(monkeypatch, calls)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    assert res.status.value in ("converged", "acceptable"), res.detail
    assert sorted(n for n, _ in calls) == ["x", "y"], [n for n, _ in calls]  # was x, y, x, y
    assert all(ax is res.profile.axes[n] for n, ax in calls)
    for n, a in res.profile.axes.items():
        assert certify.held_applies(t, desired.axes[n], a)  # the check is planned on both axes
        assert certify.held_failure(t, n, a, "v4", desired.axes[n]) == ""  # and holds


def test_whole_profile_fallback_is_judged_on_the_filters_output(problem, monkeypatch):
    """Where the whole profile falls back to the filter's output after never_worse, that output's
    held verdict is the axis's: a failure there makes the axis failed with its text."""
    filt = certify.filter_profile(problem, "v4")
    designed = []
    real_check = run_mod.check

    def check_stand_in(prof, storage, **kw):  # the first whole-profile certificate fails
        if not designed:
            designed.append(prof)
            bad = prof.axes["x"]
            k = bad.k.copy()
            k[len(k) // 2] *= 2.0  # a spike: fails (29)/(30)
            from vicopt.profile import AxisProfile, Profile
            return real_check(Profile(t=prof.t, axes={"x": AxisProfile(k=k, d=bad.d, mass=bad.mass)}), storage, **kw)
        return real_check(prof, storage, **kw)

    monkeypatch.setattr(run_mod, "check", check_stand_in)
    calls = []
    text = "held certificate (v3-held) fails: stand-in"
    _counting(monkeypatch, calls, answer=lambda name, ax: text if name == "y" and designed else "")
    res = design(problem, resolve(problem, {"storage": "v4"}))
    for n in ("x", "y"):
        assert (res.profile.axes[n].k == filt.axes[n].k).all()  # the filter's output
    assert res.axes["x"].status is SolveStatus.FILTER and res.axes["x"].detail.startswith("certificate fails:")
    assert res.axes["y"].status is SolveStatus.FAILED and res.axes["y"].detail == text
    assert not res.success and res.status is SolveStatus.FAILED
    judged = [(n, ax) for n, ax in calls if ax is res.profile.axes[n]]
    assert sorted(n for n, _ in judged) == ["x", "y"]  # _design judged the filter's axes
    assert check(res.profile, "v4").holds
