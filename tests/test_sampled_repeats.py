"""The sampled check computes each run of identical consecutive periods once (docs/sampled.md
"Speed"). Reference: the same check computing every period (``reuse_repeats=False``); the
margins must agree to 1e-13 (they are bit-identical by construction: a period's form depends
only on its own inputs and on the axis's rho and scale floor), on paper_1d's profiles (the smooth
V4 filter, filter (19), the offline V4 design) and on random profiles with held stretches,
k = 0 and d = 0 runs and explicit ports.
"""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.designer import design, resolve
from vicopt.filters import filter_problem
from vicopt.profile import AxisProfile, Profile
from vicopt.sampled import check_sampled, held_storage, period_margins, storage_matrices
from vicopt.sampled.margins import _run_starts

STORAGES = ("v4", "v2", "v3-held")


@pytest.fixture(scope="module")
def paper_profiles(paper_problem):
    out = {m: filter_problem(paper_problem, m) for m in ("v4-smooth", "v2")}
    res = design(paper_problem, resolve(paper_problem, {"storage": "v4"}))
    assert res.success
    out["offline-v4"] = res.profile
    return out


def _agree(profile, storage, force):
    new = check_sampled(profile, storage, force=force)
    ref = check_sampled(profile, storage, force=force, reuse_repeats=False)
    for a, b in zip(new.axes, ref.axes, strict=True):
        np.testing.assert_allclose(a.margin, b.margin, rtol=0, atol=1e-13)
        assert np.array_equal(np.isnan(a.margin), np.isnan(b.margin))
        assert a.row() == b.row()
    assert new.holds == ref.holds
    return new


@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize("method", ["v4-smooth", "v2", "offline-v4"])
def test_reused_repeats_match_every_period_on_paper_profiles(paper_profiles, method, storage):
    prof = paper_profiles[method]
    for force in ("held", "none"):
        _agree(prof, storage, force)
    # the shortcut is exercised: most periods of these profiles repeat the previous one
    ax = prof.axes["x"]
    k, d, m = ax.k, ax.d, ax.mass
    P = held_storage(k, d, m, prof.dt)[0] if storage == "v3-held" else storage_matrices(k, d, m, prof.dt, storage, 0.05)
    starts = _run_starts(k[:-1], d[:-1], P[:-1], P[1:], None)
    assert starts is not None and starts.size < 0.5 * (k.size - 1)


def _random_steps(rng, n):
    """Piecewise-constant levels held over random stretches, some k = 0 and d = 0 runs."""
    cuts = np.sort(rng.choice(np.arange(1, n), size=rng.integers(3, 12), replace=False))
    k = np.repeat(rng.uniform(0, 400, cuts.size + 1), np.diff(np.r_[0, cuts, n + 1]))
    d = np.repeat(rng.uniform(0, 30, cuts.size + 1), np.diff(np.r_[0, cuts, n + 1]))
    if rng.integers(2):
        k[rng.integers(n // 2): rng.integers(n // 2, n)] = 0.0
    if rng.integers(2):
        d[rng.integers(n // 2): rng.integers(n // 2, n)] = 0.0
    if rng.integers(2):                       # a ramp between levels (no repeats there)
        i = rng.integers(1, n - 20)
        k[i:i + 15] = np.linspace(k[i - 1], k[i + 15], 15)
    return k, d


@pytest.mark.parametrize("seed", range(12))
def test_reused_repeats_match_every_period_on_random_profiles(seed):
    rng = np.random.default_rng(900 + seed)
    n, m, dt = 400, float(rng.uniform(0.5, 20)), float(rng.choice([0.0005, 0.002, 0.01]))
    k, d = _random_steps(rng, n)
    prof = Profile(t=np.arange(n + 1) * dt, axes={"x": AxisProfile(k=k, d=d, mass=m)})
    for storage in STORAGES:
        for force in ("held", "none"):
            _agree(prof, storage, force)
    # an explicit port that repeats in runs of its own (a new run wherever it changes)
    P = storage_matrices(k, d, m, dt, "v4")
    port = np.repeat(rng.uniform(0, 20, 8), n // 8)
    for force in ("held", "none"):
        new = period_margins(k, d, m, dt, P, port, force)
        ref = period_margins(k, d, m, dt, P, port, force, reuse_repeats=False)
        np.testing.assert_allclose(new, ref, rtol=0, atol=1e-13)


def test_a_period_differing_only_in_the_next_storage_is_computed():
    """k and d held across a damping step one sample later: V4's P_{n+1} (its central-difference
    ddot) differs while (k_n, d_n, P_n) repeat, so those periods are not reused."""
    m, dt, n = 2.0, 0.002, 20
    k = np.full(n + 1, 50.0)
    d = np.where(np.arange(n + 1) < 10, 3.0, 6.0)
    P = storage_matrices(k, d, m, dt, "v4")
    starts = _run_starts(k[:-1], d[:-1], P[:-1], P[1:], None)
    assert set([8, 9, 10, 11]) <= set(starts.tolist())
    np.testing.assert_array_equal(period_margins(k, d, m, dt, P),
                                  period_margins(k, d, m, dt, P, reuse_repeats=False))
