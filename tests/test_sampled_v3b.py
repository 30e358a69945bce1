"""The held V3 storage with a profile's own b (``check_sampled(profile, "v3")``, docs/sampled.md
"A V3 profile's own b").

Independent references: the per-period forms against the brute-force Van Loan exponential of
tests/vanloan_util.py for a b that is not tied to d; the storage against its documented formula;
the same margins as ``v3-held`` where b = (1 - epsilon) d; the refusals where b is no storage of
the family (23); the CLI's verdicts and exit codes.
"""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.errors import InputError
from vicopt.profile import AxisProfile, Profile
from vicopt.profile_io import profile_to_csv_text
from vicopt.sampled import (check_sampled, held_epsilon, held_port, held_storage, held_storage_b, period_forms,
                            sampled_summary)
from vanloan_util import van_loan_forms


def _profile(k, d, m, dt, b=None):
    t = np.arange(len(k)) * dt
    extra = {} if b is None else {"b": np.asarray(b, float)}
    return Profile(t=t, axes={"x": AxisProfile(k=np.asarray(k, float), d=np.asarray(d, float), mass=m,
                                               extra=extra)})


def _free_b(n, dt, m, seed):
    """A stiffness ramp, damping by ratio, and a b that moves on its own between 0.2 d and 0.9 d."""
    rng = np.random.default_rng(seed)
    g = 0.5 - 0.5 * np.cos(np.pi * np.linspace(0.0, 1.0, n))
    k = 20.0 + 300.0 * g
    d = 2.0 * 0.6 * np.sqrt(k * m)
    frac = 0.55 + 0.35 * np.sin(np.linspace(0.0, 3.0, n) + rng.uniform(0, 6))
    return k, d, frac * d


@pytest.mark.parametrize("seed,dt", [(0, 0.002), (1, 0.001), (2, 0.004)])
def test_forms_with_own_b_match_brute_force_exponential(seed, dt):
    m = 2.5
    k, d, b = _free_b(14, dt, m, seed)
    P = held_storage_b(k, d, b, m, dt)
    bdot = np.diff(b) / dt
    p = k[:-1] + b[:-1] * d[:-1] / m - bdot * (1 - dt * d[:-1] / (2 * m)) - dt * b[:-1] * k[:-1] / m
    assert np.allclose(P[:-1, 0, 0], p, rtol=1e-14) and P[-1, 0, 0] == pytest.approx(b[-1] ** 2 / m, rel=1e-15)
    assert np.all(P[:, 0, 1] == b) and np.all(P[:, 1, 1] == m)
    port = held_port(k, d, m, dt, P)
    M = period_forms(k, d, m, dt, P, port)
    Mb = van_loan_forms(k, d, m, dt, P, port)
    assert np.max(np.abs(M - Mb)) <= 1e-12 * np.max(np.abs(Mb))
    # the check uses exactly these forms: a margin < 0 is a negative eigenvalue of the Van Loan form
    cert = check_sampled(_profile(k, d, m, dt, b), "v3")
    a = cert.axes[0]
    assert a.reason is None and a.epsilon is None
    worst = int(np.argmin(a.margin))
    assert np.sign(a.margin[worst]) == np.sign(np.linalg.eigvalsh(Mb[worst])[0])


def test_own_b_equal_to_the_held_rule_gives_the_v3_held_margins():
    dt, m = 0.002, 3.0
    n = 40
    k = 30.0 + 20.0 * np.sin(np.linspace(0, 2, n)) ** 2
    d = 2 * 0.3 * np.sqrt(k * m)
    eps = held_epsilon(k, d, m, dt)
    P, _ = held_storage(k, d, m, dt)
    assert np.array_equal(P, held_storage_b(k, d, (1 - eps) * d, m, dt))
    a = check_sampled(_profile(k, d, m, dt, (1 - eps) * d), "v3").axes[0]
    h = check_sampled(_profile(k, d, m, dt), "v3-held").axes[0]
    assert np.array_equal(a.margin, h.margin) and np.array_equal(a.storage_margin, h.storage_margin)
    assert a.holds == h.holds


def test_own_b_verdicts():
    dt, m = 0.002, 2.0
    n = 200
    # constant level, b = d / 2: dissipates in both directions, holds
    k, d = np.full(n, 50.0), np.full(n, 4.0)
    assert check_sampled(_profile(k, d, m, dt, 0.5 * d), "v3").holds
    # a damping rise with b = d at every sample (what V4 and V3's b ~ d candidates carry): the held
    # damping d_n is below the mean of b over each rising period, and the velocity direction gains
    d = 4.0 + 2.0 * (0.5 - 0.5 * np.cos(np.pi * np.linspace(0, 1, n)))
    fail = check_sampled(_profile(k, d, m, dt, d), "v3").axes[0]
    assert fail.reason is None and not fail.holds and fail.n_violations > 0
    # the same rise with b kept a little below the held damping holds
    assert check_sampled(_profile(k, d, m, dt, 0.9 * d), "v3").holds
    # b <= 0 somewhere, or b above d: no storage of the family (23), the axis fails with the reason
    b = 0.5 * d
    b[7] = 0.0
    r = check_sampled(_profile(k, d, m, dt, b), "v3").axes[0]
    assert not r.holds and "b > 0" in r.reason
    b = 0.5 * d
    b[9] = 1.01 * d[9]
    r = check_sampled(_profile(k, d, m, dt, b), "v3").axes[0]
    assert not r.holds and "(26)" in r.reason
    # no b column: refused (a V4-type profile is certified by v3-held); the summary is n/a
    with pytest.raises(InputError, match="b_x"):
        check_sampled(_profile(k, d, m, dt), "v3")
    assert sampled_summary(_profile(k, d, m, dt), "v3") is None
    assert sampled_summary(_profile(k, d, m, dt, 0.9 * d), "v3")["holds"]


def test_cli_check_v3_sampled(tmp_path, capsys):
    from conftest import PROBLEMS, run_cli
    prob = PROBLEMS / "paper_1d.yaml"   # m = 10 kg, 500 Hz, 30001 samples
    n, m = 30001, 10.0
    k = np.full(n, 2.0)
    d = np.full(n, 2 * 0.1 * np.sqrt(2.0 * m))
    good, bad, nob = tmp_path / "g.csv", tmp_path / "b.csv", tmp_path / "n.csv"
    good.write_text(profile_to_csv_text(_profile(k, d, m, 0.002, 0.5 * d)))
    d2 = d * (1 + 0.5 * (0.5 - 0.5 * np.cos(np.pi * np.clip(np.linspace(-1, 2, n), 0, 1))))
    bad.write_text(profile_to_csv_text(_profile(k, d2, m, 0.002, d2)))
    nob.write_text(profile_to_csv_text(_profile(k, d, m, 0.002)))
    rc, out, err = run_cli(capsys, ["check", prob, good, "--storage", "v3", "--sampled"])
    assert rc == 0 and "profile's own b" in out and "sampled (zero-order hold" in out, out + err
    rc, out, err = run_cli(capsys, ["check", prob, bad, "--storage", "v3", "--sampled"])
    assert rc == 1 and "sampled (zero-order hold, dt 0.002 s, force held): FAILS" in out, out + err
    rc, out, err = run_cli(capsys, ["check", prob, nob, "--storage", "v3", "--sampled"])
    assert rc == 2 and "b_x" in err and "Traceback" not in err and out == "", out + err
