"""The seeded random-problem suite of benchmarks/random_problems.py, loaded once for the tests
that draw problems from it (benchmarks/ is not a package)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

from vicopt.conditions import check
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.profile import Profile

if "random_problems" in sys.modules:
    rp = sys.modules["random_problems"]
else:
    _spec = importlib.util.spec_from_file_location(
        "random_problems", Path(__file__).resolve().parents[1] / "benchmarks" / "random_problems.py")
    rp = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(rp)
    sys.modules["random_problems"] = rp


def by_id(csv_dir, count, ids, seed=9):
    """The suite's problems (of the first ``count`` of seed ``seed``) whose id (``r9-074``, the
    name up to its second dash) is in ``ids``, as {id: problem dict}; their CSV files are
    written into csv_dir."""
    out = {}
    for _, d in rp.suite(csv_dir, seed=seed, count=count):
        pid = "-".join(d["name"].split("-")[:2])
        if pid in ids:
            out[pid] = d
    return out


def v3_certified_no_worse(problem, res, b_within_d=False):
    """A V3 design ``res`` of ``problem`` succeeded, passes the V3 checker with its alpha, and
    tracks each axis at least as well as the online smooth V4 filter (ISE per axis); with
    ``b_within_d`` also 0 < b <= d on every sample."""
    assert res.success, res.detail
    assert check(res.profile, "v3", alpha=res.alpha).holds
    t, desired = problem.times(), problem.desired_profile()
    filt = filter_problem(problem, "v4-smooth")
    for n, a in res.profile.axes.items():
        if b_within_d:
            assert np.all(a.extra["b"] > 0) and np.all(a.extra["b"] <= a.d)
        one = Profile(t=t, axes={n: desired.axes[n]})
        assert ise(Profile(t=t, axes={n: a}), one) <= ise(Profile(t=t, axes={n: filt.axes[n]}), one)
