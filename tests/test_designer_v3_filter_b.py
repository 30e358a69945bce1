"""The smooth filter's b in a V3 design (vicopt/designer/certify.py, filter_profile's ``with_b``,
filter_axis_b): derived only on the axes where the filter's output is used as a V3 profile (a
candidate where no design holds the held certificate, or never_worse's fallback), no longer on
every axis. The design is the same bit for bit as with the b derived on every axis, and where
the filter's output is the fallback it carries the b that filter_profile gives it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import vicopt.designer.certify as certify
import vicopt.designer.run as run
from vicopt.conditions import profile_alpha
from vicopt.designer import design, resolve
from vicopt.designer.result import SolveStatus
from vicopt.problem import problem_from_dict
from suite_util import by_id, v3_certified_no_worse


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    return problem_from_dict(by_id(tmp_path_factory.mktemp("v3_filter_b_csv"), 200, ("r9-142",))["r9-142"])


def test_v3_derives_no_filter_b_where_no_axis_uses_the_filter(problem, monkeypatch):
    opts = resolve(problem, {"storage": "v3"})
    calls = []
    held_b = certify.v3_held_b

    def counted(*a, **k):
        calls.append(a[1])
        return held_b(*a, **k)

    monkeypatch.setattr(certify, "v3_held_b", counted)
    lazy = design(problem, opts)
    n_lazy = len(calls)
    calls.clear()
    eager = certify.filter_profile
    monkeypatch.setattr(run, "filter_profile", lambda p, s, with_b=True: eager(p, s))  # b on every axis
    full = design(problem, opts)
    assert n_lazy == 0 and sorted(calls) == sorted(problem.axis_names)
    v3_certified_no_worse(problem, lazy)
    for n in problem.axis_names:
        assert lazy.axes[n].status is not SolveStatus.FILTER
        a, b = lazy.profile.axes[n], full.profile.axes[n]
        assert np.array_equal(a.k, b.k) and np.array_equal(a.d, b.d) and np.array_equal(a.extra["b"], b.extra["b"])
        assert (lazy.axes[n].note, lazy.axes[n].status) == (full.axes[n].note, full.axes[n].status)
    assert lazy.objective_value == full.objective_value


def test_the_fallback_to_the_filter_carries_its_b(problem):
    # never_worse given a failed axis and the filter's output without b: the axis becomes the
    # filter's output with the b filter_profile derives (and its V3 certificate is checked with it)
    opts = resolve(problem, {"storage": "v3"})
    desired = problem.desired_profile()
    alpha = profile_alpha(desired)
    filt = certify.filter_profile(problem, "v3", with_b=False)
    with_b = certify.filter_profile(problem, "v3")
    assert all("b" not in a.extra for a in filt.axes.values())
    res = design(problem, opts)
    n = problem.axis_names[0]
    reports = {m: replace(r, status=SolveStatus.FAILED, detail="test") if m == n else r for m, r in res.axes.items()}
    prof, out = certify.never_worse(problem, "v3", opts, alpha, res.profile, reports, filt, desired,
                                    frozenset(problem.axis_names) - {n})
    assert out[n].status is SolveStatus.FILTER, out[n].detail
    assert np.array_equal(prof.axes[n].k, with_b.axes[n].k)
    assert np.array_equal(prof.axes[n].extra["b"], with_b.axes[n].extra["b"])
