"""The sampled-data (zero-order-hold) certificate, vicopt.sampled.

Independent references: the per-period forms against the brute-force Van Loan exponential of
tests/vanloan_util.py (scipy.linalg.expm of the loop augmented with the held force and the
integral of the state); the dissipation against scipy's adaptive quadrature of a closed-form trajectory; a violation
against scipy's solve_ivp of the held loop over the worst period; the 1-D closed loop of compare
against the predicted storage change of every period.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.linalg import expm

from vicopt.conditions import check
from vicopt.profile import AxisProfile, Profile
from vicopt.sampled import (check_sampled, period_forms, period_margins, storage_matrices)
import vicopt.sampled as sampled
from vanloan_util import van_loan_forms


def _profile(k, d, m, dt):
    t = np.arange(len(k)) * dt
    return Profile(t=t, axes={"x": AxisProfile(k=np.asarray(k, float), d=np.asarray(d, float), mass=m)})


def _normalised_min_eig(M, k, m, dt):
    s = np.array([np.sqrt(2 / k), np.sqrt(2 / m), np.sqrt(2 * m) / dt])
    return np.linalg.eigvalsh(M * s[:, None] * s[None, :])[0]


@pytest.mark.parametrize("dt,kmax", [(0.002, 30.0), (0.002, 1e5), (0.01, 3e4), (0.002, 1e7)])
@pytest.mark.parametrize("storage", ["v4", "v2"])
def test_forms_match_brute_force_exponential(dt, kmax, storage):
    rng = np.random.default_rng(int(kmax) % 97)
    k, d, m = rng.uniform(1, kmax, 8), rng.uniform(0.5, 50, 8), 5.0
    P = storage_matrices(k, d, m, dt, storage, 0.05)
    port = rng.uniform(0.5, 5, 7)
    for pt in (None, port):
        M = period_forms(k, d, m, dt, P, pt)
        Mb = van_loan_forms(k, d, m, dt, P, pt)
        assert np.max(np.abs(M - Mb)) <= 1e-13 * np.max(np.abs(Mb))


def test_quadrature_nodes_are_converged():
    """Every entry (also the dt^5 force entry) agrees with a 12-node rule to 1e-12 relative."""
    rng = np.random.default_rng(3)
    for kmax, dmax in ((30, 5), (4000, 300), (1e5, 1000)):
        k, d, m, dt = np.full(2, rng.uniform(1, kmax)), np.full(2, rng.uniform(0.5, dmax)), 5.0, 0.002
        P = storage_matrices(k, d, m, dt, "v2", 0.05)
        M = period_forms(k, d, m, dt, P)[0]
        auto = sampled.forms._gauss_nodes
        try:
            sampled.forms._gauss_nodes = lambda r: 12
            ref = period_forms(k, d, m, dt, P)[0]
        finally:
            sampled.forms._gauss_nodes = auto
        assert np.all(np.abs(M - ref) <= 1e-12 * np.abs(ref) + 1e-300)


@pytest.mark.parametrize("storage", ["v4", "v2"])
def test_constant_levels_margin_is_the_exact_one_period_dissipation(storage):
    """Held (k, d): M equals the dissipation 1/2 int x^T Q x dt of the exact trajectory."""
    k, d, m, dt, alpha = 22.0, 2.97, 10.0, 0.002, 0.0894
    prof = _profile(np.full(6, k), np.full(6, d), m, dt)
    cert = check_sampled(prof, storage, alpha=alpha)
    assert cert.holds
    P = storage_matrices(prof.axes["x"].k, prof.axes["x"].d, m, dt, storage, alpha)[0]
    b = P[0, 1]
    Q = np.array([[2 * b * k / m, k + b * d / m - P[0, 0]], [k + b * d / m - P[0, 0], 2 * (d - b)]])
    A = np.array([[0.0, 1.0], [-k / m, -d / m]])
    Ainv = np.linalg.inv(A)
    B = np.array([0.0, 1.0 / m])

    def g(s):  # x(s) = g(s) z, closed form: exp(As) x0 + A^{-1}(exp(As) - I) B f
        E = expm(A * s)
        return np.column_stack([E, Ainv @ (E - np.eye(2)) @ B])

    D = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            D[i, j] = 0.5 * quad(lambda s, i=i, j=j: (g(s).T @ Q @ g(s))[i, j], 0, dt,
                                 epsabs=0, epsrel=1e-13)[0]
    M = period_forms(prof.axes["x"].k, prof.axes["x"].d, m, dt,
                     storage_matrices(prof.axes["x"].k, prof.axes["x"].d, m, dt, storage, alpha))[0]
    assert np.allclose(M, D, rtol=1e-9, atol=1e-12 * np.abs(D).max())
    assert np.isclose(cert.axes[0].min_margin, _normalised_min_eig(D, k, m, dt), rtol=1e-6)
    assert cert.axes[0].min_margin > 0
    # V4 dissipates only d k/m e^2: the e-direction margin is about dt d/m
    if storage == "v4":
        assert np.isclose(M[0, 0], d * k / m * dt, rtol=1e-3)


@pytest.mark.parametrize("storage", ["v4", "v2"])
def test_a_jump_within_one_period_fails_with_the_jumps_size(storage):
    m, dt, alpha = 10.0, 0.002, 0.05
    k = np.array([10.0] * 5 + [13.0] * 5)
    d = np.full(10, 2.0)
    cert = check_sampled(_profile(k, d, m, dt), storage, alpha=alpha)
    ax = cert.axes[0]
    assert not cert.holds
    assert ax.n_violations == 1
    assert np.isclose(ax.t_min, 4 * dt)                  # the period that ends at the jump
    # the storage rises by 1/2 (delta k) e^2 against 1/2 k e^2: margin -> -delta k / k
    assert ax.min_margin == pytest.approx(-3.0 / 10.0, rel=2e-2)


def test_damping_jump_fails_v2_by_alpha_delta_d():
    m, dt, alpha = 10.0, 0.002, 0.05
    k = np.full(10, 10.0)
    d = np.array([2.0] * 5 + [6.0] * 5)
    ax = check_sampled(_profile(k, d, m, dt), "v2", alpha=alpha).axes[0]
    assert ax.n_violations == 1
    assert ax.min_margin == pytest.approx(-alpha * 4.0 / 10.0, rel=2e-2)


def _smooth(dt, T=2.0, m=10.0):
    t = np.arange(0, T + dt / 2, dt)
    k = 10 + 2 * np.sin(1.3 * t)
    d = 2.5 + 0.3 * np.sin(0.7 * t + 0.4)
    return _profile(k, d, m, dt), t


def test_dt_to_zero_reduces_to_the_sample_conditions():
    """M/dt -> 1/2 (30) (V4) and 1/2 (13), (12) (V2) in the state directions, error O(dt)."""
    errs = {"v4": [], "v2": []}
    for dt in (2e-3, 1e-3, 5e-4):
        prof, t = _smooth(dt)
        ax = prof.axes["x"]
        alpha = 0.1
        cert4 = check(prof, "v4")
        cert2 = check(prof, "v2", alpha=alpha)
        m30 = next(c for c in cert4.margins if c.condition == "(30)").margin
        m13 = next(c for c in cert2.margins if c.condition == "(13)").margin
        m12 = next(c for c in cert2.margins if c.condition == "(12)").margin
        M4 = period_forms(ax.k, ax.d, ax.mass, dt, storage_matrices(ax.k, ax.d, ax.mass, dt, "v4"))
        M2 = period_forms(ax.k, ax.d, ax.mass, dt, storage_matrices(ax.k, ax.d, ax.mass, dt, "v2", alpha))
        # period n vs sample n, n = 1 .. N-2 (the last period sees the held end of the profile)
        inner = slice(1, -1)
        errs["v4"].append(np.max(np.abs(M4[inner, 0, 0] / dt - 0.5 * m30[:-1])) / np.max(np.abs(m30)))
        errs["v2"].append(max(np.max(np.abs(M2[inner, 0, 0] / dt - 0.5 * m13[:-1])) / np.max(np.abs(m13)),
                              np.max(np.abs(M2[inner, 1, 1] / dt - m12[:-1])) / np.max(np.abs(m12))))
    for e in errs.values():
        assert e[-1] < 1e-2
        assert e[1] < 0.6 * e[0] and e[2] < 0.6 * e[1]      # first order in dt


def test_v2_with_strict_margins_passes_at_fine_rates_and_agrees_with_the_sample_check():
    for dt in (2e-3, 5e-4):
        prof, _ = _smooth(dt)
        alpha = 0.8 * 2.2 / 10.0                 # (12) strict: d >= 2.2 > alpha m
        assert check(prof, "v2", alpha=alpha).holds
        assert check_sampled(prof, "v2", alpha=alpha).holds
        # a violation of (13) by a finite amount fails the sampled check too
        fast = _profile(prof.axes["x"].k * (1 + 0.3 * prof.t), prof.axes["x"].d, 10.0, dt)
        assert not check(fast, "v2", alpha=alpha).holds
        assert not check_sampled(fast, "v2", alpha=alpha).holds


def test_v4_gains_over_every_period_in_which_the_damping_rises():
    """The e' direction of V4 has no dissipation; held damping gives -dt (d_{n+1}-d_n)/2 there."""
    dt, m = 0.002, 10.0
    n = 200
    k = np.full(n, 10.0)
    d = 2.0 + 0.5 * np.arange(n) * dt                      # ramp 0.5 N s/m per s
    ax = check_sampled(_profile(k, d, m, dt), "v4", force="none").axes[0]
    M = period_forms(k, d, m, dt, storage_matrices(k, d, m, dt, "v4"))
    inner = slice(2, n - 3)
    assert np.allclose(M[inner, 1, 1], -0.5 * np.diff(d)[inner] * dt, rtol=5e-3)
    assert ax.n_violations >= n - 3
    # the same ramp downwards passes the free response
    ax_down = check_sampled(_profile(k, d[::-1], m, dt), "v4", force="none").axes[0]
    assert ax_down.n_violations <= 2                       # only the two ends of the ramp


def _simulate_period(k, d, m, dt, z, port):
    """solve_ivp of the held loop from z = (e, e', f): x_{n+1} and int r f."""
    def rhs(_, y):
        e, v, w = y
        a = (z[2] - d * v - k * e) / m
        return [v, a, (v + port / m * e) * z[2]]
    sol = solve_ivp(rhs, (0, dt), [z[0], z[1], 0.0], rtol=1e-12, atol=1e-15, method="DOP853")
    return sol.y[:2, -1], sol.y[2, -1]


@pytest.mark.parametrize("seed", range(6))
def test_random_violation_is_an_energy_gain_of_the_simulated_loop(seed):
    rng = np.random.default_rng(seed)
    dt, m = 0.002, float(rng.uniform(1, 20))
    n = 40
    k = np.exp(rng.normal(np.log(50), 0.3, n)).cumsum() / np.arange(1, n + 1)   # wandering levels
    d = np.exp(rng.normal(np.log(5), 0.3, n))
    storage = ["v4", "v2"][seed % 2]
    alpha = 0.5 * float(np.min(d)) / m
    prof = _profile(k, d, m, dt)
    cert = check_sampled(prof, storage, alpha=alpha)
    ax = cert.axes[0]
    assert not cert.holds
    i = ax.index_min
    P = storage_matrices(k, d, m, dt, storage, alpha)
    M = period_forms(k, d, m, dt, P)[i]
    s = np.array([np.sqrt(2 / k[i]), np.sqrt(2 / m), np.sqrt(2 * m) / dt])
    w, V = np.linalg.eigh(M * s[:, None] * s[None, :])
    z = V[:, 0] * s                                         # worst state and held force
    x1, supply = _simulate_period(k[i], d[i], m, dt, z, P[i, 0, 1])
    gain = 0.5 * x1 @ P[i + 1] @ x1 - 0.5 * z[:2] @ P[i] @ z[:2] - supply
    assert gain > 0
    assert gain == pytest.approx(-z @ M @ z, rel=1e-6)
    scale = 0.5 * k[i] * z[0] ** 2 + 0.5 * m * z[1] ** 2 + dt ** 2 * z[2] ** 2 / (2 * m)
    assert -gain / scale == pytest.approx(ax.min_margin, rel=1e-6)


def test_closed_loop_storage_change_is_predicted_period_by_period(paper_problem):
    """The 1-D loop of compare (no external force): V4(t_{n+1}) - V4(t_n) = -x_n^T M_n x_n."""
    from vicopt.filters import filter_problem
    from vicopt.sim.loop1d import paper_reference, simulate_1d
    prof = filter_problem(paper_problem, "v4-smooth")
    run = simulate_1d(paper_problem, "x", profile=prof, reference=paper_reference(), substeps=8)
    ax = prof.axes["x"]
    P = storage_matrices(ax.k, ax.d, ax.mass, prof.dt, "v4")
    M = period_forms(ax.k, ax.d, ax.mass, prof.dt, P)
    x = np.column_stack([run.e, run.edot])
    predicted = -np.einsum("ni,nij,nj->n", x[:-1], M[:, :2, :2], x[:-1])
    V = run.storages["v4"].value
    assert np.max(np.abs(np.diff(V) - predicted)) <= 1e-9 * V[0]
    # and the sampled check's worst free-response margin bounds every period's gain
    mu = period_margins(ax.k, ax.d, ax.mass, prof.dt, P, force="none")
    energy = 0.5 * ax.k[:-1] * x[:-1, 0] ** 2 + 0.5 * ax.mass * x[:-1, 1] ** 2
    bound = -mu * energy
    assert np.all(predicted <= bound + 1e-9 * np.abs(bound) + 1e-18)
    assert np.max(predicted) > 0            # the smooth V4 filter's profile lets V4 rise (issue 13)


def test_bad_input_is_refused():
    prof = _profile(np.full(4, 1.0), np.full(4, 1.0), 1.0, 0.01)
    from vicopt.errors import InputError
    with pytest.raises(InputError, match="storage"):
        check_sampled(prof, "v1")
    with pytest.raises(InputError, match="force"):
        check_sampled(prof, "v4", force="arbitrary")
    with pytest.raises(InputError, match="rtol"):
        check_sampled(prof, "v4", rtol=-1)


def test_v4_leading_terms_of_the_damping_jump():
    """M[e', e'] = -dd dt/2, M[e, f] = -dd dt/(4m), M[f, f] = -3 dd dt^3/(8 m^2) (docs/sampled.md)."""
    dt, m, n = 0.002, 10.0, 200
    k = np.full(n, 10.0)
    for slope in (0.5, -0.5):
        d = 2.0 + slope * np.arange(n) * dt
        M = period_forms(k, d, m, dt, storage_matrices(k, d, m, dt, "v4"))
        dd = np.diff(d)[2:n - 3]
        inner = slice(2, n - 3)
        assert np.allclose(M[inner, 1, 1], -dd * dt / 2, rtol=5e-3)
        assert np.allclose(M[inner, 0, 2], -dd * dt / (4 * m), rtol=5e-3)
        assert np.allclose(M[inner, 2, 2], -3 * dd * dt ** 3 / (8 * m * m), rtol=5e-2)


def test_cli_check_sampled_exit_codes_and_json(tmp_path):
    import json
    import subprocess
    import sys
    prob = tmp_path / "const.yaml"
    prob.write_text("name: const\nrate_hz: 500\nduration_s: 1\nbeta: 10\naxes:\n  x:\n    mass: 10\n"
                    "    stiffness: [[0, 22]]\n    damping_ratio: 0.1\n")

    def run(*args):
        return subprocess.run([sys.executable, "-m", "vicopt", *map(str, args)], capture_output=True, text=True)

    csv = tmp_path / "c.csv"
    assert run("filter", prob, "--method", "v4-smooth", "-o", csv).returncode == 0
    r = run("check", prob, csv, "--storage", "v4", "--sampled", "--json", tmp_path / "c.json")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "sampled" in r.stdout and "HOLDS" in r.stdout
    doc = json.loads((tmp_path / "c.json").read_text())
    assert doc["sampled"]["holds"] and doc["sampled"]["axes"][0]["min_margin"] > 0
    ramp = tmp_path / "ramp.yaml"
    ramp.write_text(prob.read_text().replace("[[0, 22]]", "[[0, 2], [0.3, 22]]"))
    csv2 = tmp_path / "r.csv"
    assert run("filter", ramp, "--method", "v4-smooth", "-o", csv2).returncode == 0
    assert run("check", ramp, csv2, "--storage", "v4").returncode == 0
    r = run("check", ramp, csv2, "--storage", "v4", "--sampled", "--force", "none")
    assert r.returncode == 1 and "FAIL" in r.stdout
    r = run("check", ramp, csv2, "--storage", "v3", "--sampled", "--json", tmp_path / "x.json")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--storage" in r.stderr
    assert not (tmp_path / "x.json").exists()


def test_reports_carry_the_sampled_verdict(paper_problem):
    """compare's row, solve's summary and simulate's row report the held-profile verdict."""
    from vicopt.filters import filter_problem
    from vicopt.problem import load_problem
    from vicopt.reports.compare import table_row
    from vicopt.sampled import sampled_summary, summary_text
    from vicopt.sim.report import table
    from vicopt.sim.session import simulate_problem
    prof = filter_problem(paper_problem, "v4-smooth")
    row = table_row("smooth", prof, paper_problem.desired_profile(), 0.0)
    direct = check_sampled(prof, "v4")
    assert row["sampled_min_v4"] == direct.min_margin and row["sampled_holds_v4"] is False
    assert sampled_summary(prof, "v3") is None and summary_text(None) == "n/a"
    assert row["sampled_holds_v3"] == "" and np.isnan(row["sampled_min_v3"])  # no b column: n/a
    assert "FAILS" in summary_text(sampled_summary(prof, "v4"))
    from conftest import PROBLEMS
    out = simulate_problem(load_problem(PROBLEMS / "needle_short.yaml"), method="v4-smooth")
    run = next(iter(out.runs.values()))
    expect = check_sampled(run.profile(), "v3-held")  # a V4 run's held verdict: the held V3 storage
    assert out.rows[0]["profile_sampled"]["storage"] == "v3-held"
    assert out.rows[0]["profile_sampled"]["holds"] == expect.holds
    assert out.rows[0]["profile_sampled"]["min_margin"] == expect.min_margin
    assert "sampled" in table(out.rows)


def test_an_undamped_axis_is_judged_to_the_margins_accuracy():
    """d = 0 everywhere: dt max(d)/m is 0, the tolerance is the floor rtol MARGIN_FLOOR (1e-12,
    the margins' own accuracy). Rounding-level jitter of a held level passes (with a tolerance
    of 0 it failed on its -5e-14 margins); a rise of 1e-9 of k per period, a real gain of 1e-9
    of the storage per period (-delta k / k as in the jump test), still fails on every period."""
    m, dt, n = 2.0, 0.002, 2001
    jitter = 50.0 * (1.0 + 1e-14 * np.random.default_rng(3).standard_normal(n))
    rise = 50.0 * (1.0 + 1e-9) ** np.arange(n)
    for storage in ("v2", "v4"):
        held = check_sampled(_profile(jitter, np.zeros(n), m, dt), storage, alpha=0.0)
        assert held.axes[0].tolerance == pytest.approx(1e-6 * sampled.MARGIN_FLOOR)
        assert -held.axes[0].tolerance < held.axes[0].min_margin < 0.0  # a tolerance of 0 fails it
        assert held.holds
        gain = check_sampled(_profile(rise, np.zeros(n), m, dt), storage, alpha=0.0)
        assert not gain.holds and gain.axes[0].n_violations == n - 1
        assert gain.axes[0].min_margin == pytest.approx(-1e-9, rel=1e-3)
    # a damped axis keeps rtol dt max(d)/m where that is above the floor
    assert sampled.period_tolerance(np.array([0.0, 4.0]), 2.0, 0.002, 1e-6) == pytest.approx(4e-9)
    assert sampled.period_tolerance(np.array([0.0, 4.0]), 2.0, 0.002, 0.0) == 0.0
