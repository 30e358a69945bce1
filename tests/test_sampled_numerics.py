"""Numerics of the sampled-data check at the edges: k = 0, d = 0, both zero; the eigenvalue
closed form on degenerate matrices.

Independent values: closed forms of the free mass and of the undamped spring (their one-period
storage change is known exactly), the Van Loan exponential of tests/vanloan_util.py (scipy's
expm of the loop augmented with the held force and the integral of the state), numpy's eigvalsh.
"""

import math
import warnings

import numpy as np
import pytest

import vicopt.sampled as sampled
from vicopt.profile import AxisProfile, Profile
from vicopt.sampled import check_sampled, period_forms, period_margins, storage_matrices
from vanloan_util import van_loan_forms


def _profile(k, d, m, dt):
    t = np.arange(len(k)) * dt
    return Profile(t=t, axes={"x": AxisProfile(k=np.asarray(k, float), d=np.asarray(d, float), mass=m)})


CASES = {
    "free mass": (0.0, 0.0),
    "pure spring": (400.0, 0.0),
    "pure damper": (0.0, 30.0),
}


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("storage", ["v4", "v2"])
def test_lossless_constant_cases_have_zero_forms_and_margin(name, storage):
    """Free mass (V = m e'^2/2), undamped spring (the mechanical energy) and a pure damper with
    V4 = m (e' + d e/m)^2/2 (m r' = f exactly): the storage changes by exactly the supply, so
    M_n = 0, the margin is 0 (finite) and the check holds."""
    k0, d0 = CASES[name]
    m, dt, n = 3.0, 0.002, 500
    k, d = np.full(n + 1, k0), np.full(n + 1, d0)
    alpha = d0 / m
    with warnings.catch_warnings():
        warnings.simplefilter("error")                    # no overflow, no invalid value
        P = storage_matrices(k, d, m, dt, storage, alpha)
        M = period_forms(k, d, m, dt, P)
        mu = period_margins(k, d, m, dt, P)
        mu_free = period_margins(k, d, m, dt, P, force="none")
        cert = check_sampled(_profile(k, d, m, dt), storage, alpha=alpha if storage == "v2" else None)
    scale = max(k0, d0 * d0 / m, m / dt**2)
    assert np.max(np.abs(M)) <= 1e-13 * scale
    assert np.all(np.isfinite(mu)) and np.all(np.isfinite(mu_free))
    assert np.max(np.abs(mu)) <= 1e-9 and np.max(np.abs(mu_free)) <= 1e-9
    assert cert.holds, cert.rows()


def test_spring_step_without_damping_matches_the_closed_form():
    """d = 0, k steps k1 -> k2 at sample n0: over period n0 - 1 the loop is the undamped spring
    k1, whose energy changes by exactly the supply, and V jumps by (k2 - k1) e(t_n0)^2 / 2 at the
    sample, with e(dt) = e cos(w dt) + e' sin(w dt)/w + f (1 - cos(w dt))/k1 (w^2 = k1/m):
    M = -(k2 - k1)/2 h h^T. Every other period has M = 0."""
    m, dt, n, n0 = 2.0, 0.002, 40, 20
    k1, k2 = 800.0, 1300.0
    k = np.where(np.arange(n + 1) < n0, k1, k2)
    d = np.zeros(n + 1)
    P = storage_matrices(k, d, m, dt, "v4")
    M = period_forms(k, d, m, dt, P)
    w = math.sqrt(k1 / m)
    h = np.array([math.cos(w * dt), math.sin(w * dt) / w, (1.0 - math.cos(w * dt)) / k1])
    expect = -0.5 * (k2 - k1) * np.outer(h, h)
    np.testing.assert_allclose(M[n0 - 1], expect, rtol=0, atol=1e-12 * np.max(np.abs(expect)))
    others = np.delete(M, n0 - 1, axis=0)
    assert np.max(np.abs(others)) <= 1e-12 * k2
    cert = check_sampled(_profile(k, d, m, dt), "v4")
    assert not cert.holds and cert.axes[0].n_violations == 1
    assert cert.axes[0].t_min == pytest.approx((n0 - 1) * dt)
    # the margin is the smallest eigenvalue of the scaled closed form (numpy, independently)
    s = np.array([math.sqrt(2 / k1), math.sqrt(2 / m), math.sqrt(2 * m) / dt])
    lam = np.linalg.eigvalsh(expect * s[:, None] * s[None, :])[0]
    assert cert.axes[0].min_margin == pytest.approx(lam, rel=1e-9)


@pytest.mark.parametrize("storage", ["v4", "v2"])
def test_zero_stiffness_and_zero_damping_stretches_match_van_loan(storage):
    """A random profile with k = 0 and d = 0 on stretches (and both zero together): the forms
    agree with the Van Loan exponential and the margins are finite."""
    rng = np.random.default_rng(7)
    m, dt, n = 4.0, 0.002, 60
    k = rng.uniform(50, 900, n + 1)
    d = rng.uniform(5, 60, n + 1)
    k[10:25] = 0.0
    d[20:35] = 0.0                                        # 20..24: both zero
    d[45:] = np.linspace(10.0, 0.0, n + 1 - 45)
    P = storage_matrices(k, d, m, dt, storage, 0.0 if storage == "v2" else None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        M = period_forms(k, d, m, dt, P)
        mu = period_margins(k, d, m, dt, P)
    Mb = van_loan_forms(k, d, m, dt, P)
    assert np.max(np.abs(M - Mb)) <= 1e-12 * np.max(np.abs(Mb))
    assert np.all(np.isfinite(mu))
    # margins: smallest eigenvalue of M scaled by the documented N_n (k floored at 1e-6 of the
    # largest max(k, d^2/m)), computed with numpy
    floor = 1e-6 * max(k.max(), (d**2).max() / m)
    ks = np.maximum(k[:-1], floor)
    s = np.stack([np.sqrt(2 / ks), np.full(n, math.sqrt(2 / m)), np.full(n, math.sqrt(2 * m) / dt)], axis=1)
    scaled = M * s[:, :, None] * s[:, None, :]
    lam = np.linalg.eigvalsh(scaled)[:, 0]
    big = np.maximum(np.max(np.abs(scaled), axis=(1, 2)), 1e-300)
    assert np.max(np.abs(mu - lam) / big) <= 1e-12


def test_min_eig_of_degenerate_matrices():
    """Zero, multiples of the identity, tiny and huge entries, rank one, close pairs: the closed
    form gives numpy's smallest eigenvalue without overflow, to 1e-12 of the matrix's size or
    1e-12 absolute (the accuracy the margins need, docstring of _min_eig_sym3)."""
    rng = np.random.default_rng(3)
    mats = [np.zeros((3, 3)), 2.5 * np.eye(3), 1e-200 * np.eye(3), -7.0 * np.eye(3)]
    v = rng.normal(size=3)
    mats += [np.outer(v, v), -1e-150 * np.outer(v, v), 1e50 * np.outer(v, v)]
    for _ in range(20):
        a = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-100, 50)
        mats.append(a + a.T)
    for _ in range(20):                                   # a close pair at the bottom or the top
        Qm, _r = np.linalg.qr(rng.normal(size=(3, 3)))
        lam = np.array([1.0, 1.0 + 10.0 ** rng.uniform(-12, -1), 3.0]) * rng.choice([-1.0, 1.0])
        mats.append(Qm @ np.diag(lam) @ Qm.T * 10.0 ** rng.uniform(-20, 20))
    A = np.array(mats)
    E = {(i, j): A[:, i, j] for i in range(3) for j in range(i, 3)}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = sampled.margins._min_eig_sym3(E)
    want = np.array([np.linalg.eigvalsh(a)[0] for a in A])
    scale = np.array([max(np.max(np.abs(a)), 1e-300) for a in A])
    assert np.all(np.abs(got - want) <= np.maximum(1e-12 * scale, 1e-12)), np.abs(got - want) / scale


# ------------------------------------------------------------------ v3-held at d = 0
def _paper_like(zeta, n=2000, dt=0.002, m=10.0):
    """paper_1d's step 2 -> 22 N/m through a cosine ramp, damping by ratio zeta."""
    g = np.clip((np.arange(n + 1) * dt - 1.0) / 1.0, 0.0, 1.0)
    k = 2.0 + 20.0 * (0.5 - 0.5 * np.cos(np.pi * g))
    return k, 2.0 * zeta * np.sqrt(k * m), m, dt


@pytest.mark.parametrize("force", ["held", "none"])
def test_v3_held_at_damping_ratio_zero_fails_with_the_reason_not_nan(force):
    """d = 0 everywhere: b = (1 - eps) d = 0, outside the V3 family (23) (0 < b <= d), for any
    eps. The margins are finite (those of b = 0, the mechanical energy) and the axis fails with
    the reason, as the V3 sample check (b > 0) does."""
    k, d, m, dt = _paper_like(0.0)
    prof = _profile(k, d, m, dt)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cert = check_sampled(prof, "v3-held", force=force)
    ax = cert.axes[0]
    assert np.all(np.isfinite(ax.margin)) and np.all(np.isfinite(ax.storage_margin))
    assert not cert.holds and not ax.holds
    assert ax.reason is not None and "d = 0" in ax.reason and f"{d.size} of {d.size} samples" in ax.reason
    assert ax.row()["reason"] == ax.reason and ax.row()["holds"] is False
    text = sampled.format_sampled(cert)
    assert "x: v3-held does not apply: d = 0" in text and "nan" not in text.lower()
    summ = sampled.sampled_summary(prof, "v3-held")
    assert summ["holds"] is False and summ["reason"].startswith("x: d = 0")
    assert "does not apply on x: d = 0" in sampled.summary_text(summ)
    from vicopt.conditions import check
    assert not check(sampled.held_b_profile(prof)[0], "v3").holds       # the sample check agrees


def test_v3_held_where_the_damping_leaves_zero_names_the_first_zero_sample():
    """d = 0 on a stretch only, then positive: still no member of (23) at those samples (and the
    rise from 0 is a ratio r_n = 1, eps = 1); the reason names the first zero sample."""
    k, d, m, dt = _paper_like(0.3)
    d[300:400] = 0.0
    cert = check_sampled(_profile(k, d, m, dt), "v3-held")
    ax = cert.axes[0]
    assert not cert.holds and np.all(np.isfinite(ax.margin))
    assert "at 100 of 2001 samples (first t = 0.6 s)" in ax.reason


def test_v3_held_with_epsilon_one_fails_with_the_reason():
    """d > 0 everywhere but a damping jump of ratio >= 1/2 in one period: eps = 1, b = 0."""
    k, d, m, dt = _paper_like(0.3)
    d[1000:] *= 4.0                                          # r = 3/5 at t = 1.998 s
    ax = check_sampled(_profile(k, d, m, dt), "v3-held").axes[0]
    assert ax.epsilon == 1.0 and not ax.holds
    assert "epsilon = 1" in ax.reason and "r_n = 0.6 at t = 1.998 s" in ax.reason
    # below the limit the storage exists and no reason is given
    k, d, m, dt = _paper_like(0.3)
    ok = check_sampled(_profile(k, d, m, dt), "v3-held").axes[0]
    assert ok.reason is None and ok.note is None and ok.epsilon < 1.0


def test_v3_held_without_a_held_plan_says_so_in_one_line():
    """2 (omega dt)^2 > 1/2 (held_bounds has no plan): the check says so, naming the axis and the
    value, and the note alone does not change the verdict."""
    m, dt, n = 1.0, 0.002, 200
    k = np.full(n + 1, 80_000.0)                             # omega dt = 0.566, 2 (omega dt)^2 = 0.64
    d = np.full(n + 1, 40.0)
    assert sampled.held_bounds(k.max(), d.max(), m, dt)[1] is None
    cert = check_sampled(_profile(k, d, m, dt), "v3-held")
    ax = cert.axes[0]
    assert ax.note is not None and "2 (omega dt)^2 = 0.64 > 0.5" in ax.note
    assert ax.reason is None and ax.holds == (ax.n_violations == 0 and ax.n_storage_violations == 0)
    lines = [ln for ln in sampled.format_sampled(cert).splitlines() if "no held plan" in ln]
    assert len(lines) == 1 and lines[0].startswith("x: no held plan: 2 (omega dt)^2 = 0.64")
    # at a faster rate the plan exists and there is no note
    assert check_sampled(_profile(k, d, m, dt / 4), "v3-held").axes[0].note is None


def test_cli_check_v3_held_at_damping_ratio_zero(tmp_path, capsys):
    """The problem's damping_ratio 0: check --storage v3-held --sampled exits 1 (a result, not bad
    input), with one line naming the axis and why, and no NaN in the table or the JSON."""
    import json

    from conftest import run_cli
    prob = tmp_path / "z.yaml"
    prob.write_text("name: z\nrate_hz: 500\nduration_s: 2\nbeta: 10\naxes:\n  x:\n    mass: 10\n"
                    "    stiffness: [[0, 2], [1.0, 22]]\n    damping_ratio: 0\n")
    prof = tmp_path / "s.csv"
    assert run_cli(capsys, ["filter", prob, "--method", "v4-smooth", "-o", prof])[0] == 0
    rc, out, err = run_cli(capsys, ["check", prob, prof, "--storage", "v3-held", "--sampled",
                                    "--json", tmp_path / "c.json"])
    assert rc == 1, out + err
    lines = [ln for ln in out.splitlines() if "does not apply" in ln]
    assert len(lines) == 1 and lines[0].startswith("x: v3-held does not apply: d = 0") and "nan" not in out.lower()
    rep = json.loads((tmp_path / "c.json").read_text())
    assert "NaN" not in (tmp_path / "c.json").read_text()
    rows = rep["sampled"]["axes"]
    assert rows[0]["holds"] is False and rows[0]["reason"].startswith("d = 0")
