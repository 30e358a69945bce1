"""The held-torque forms of the 1-D loop (vicopt.sampled.torque) against a brute-force simulation,
their closed-form entries, and the verdicts they give (docs/sampled.md "A held torque")."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vicopt.profile import AxisProfile, Profile
from vicopt.sampled import check_sampled, storage_matrices
from vicopt.sampled.torque import check_held_torque, held_torque_forms


def _profile(k, d, m, dt):
    k, d = np.asarray(k, float), np.asarray(d, float)
    return Profile(t=dt * np.arange(len(k)), axes={"x": AxisProfile(k=k, d=d, mass=m)})


def _simulate_period(k, d, m, dt, c, z):
    """One period of the held-torque loop, integrated numerically: e'' = (f - k e - d e')/m held
    from t_n, with the supply int (e' + c e) f dt as a third state. Returns (e, e', supply)."""
    e0, v0, f = z
    a = (f - k * e0 - d * v0) / m
    sol = solve_ivp(lambda t, y: [y[1], a, (y[1] + c * y[0]) * f], (0.0, dt), [e0, v0, 0.0],
                    rtol=1e-12, atol=1e-18, method="DOP853")
    return sol.y[:, -1]


@pytest.mark.parametrize("storage", ["v2", "v4"])
def test_forms_equal_a_brute_force_period(storage):
    """z^T M_n z equals the simulated supply minus the storage change, period by period, for a
    random profile (varying k and d) and random states and held forces."""
    rng = np.random.default_rng(7)
    m, dt = 3.0, 0.004
    k = rng.uniform(50.0, 3000.0, 9)
    d = rng.uniform(5.0, 120.0, 9)
    alpha = 0.8 * d.min() / m
    P = storage_matrices(k, d, m, dt, storage, alpha)
    M = held_torque_forms(k, d, m, dt, P)
    for n in range(len(k) - 1):
        for _ in range(3):
            z = rng.normal(size=3) * np.array([0.01, 0.1, 5.0])
            e1, v1, supply = _simulate_period(k[n], d[n], m, dt, P[n, 0, 1] / m, z)
            x0, x1 = z[:2], np.array([e1, v1])
            sim = supply - (0.5 * x1 @ P[n + 1] @ x1 - 0.5 * x0 @ P[n] @ x0)
            scale = 0.5 * k[n] * z[0] ** 2 + 0.5 * m * z[1] ** 2 + dt**2 * z[2] ** 2 / (2 * m)
            assert abs(z @ M[n] @ z - sim) < 1e-9 * scale


def test_closed_form_entries_of_a_constant_level():
    """Constant level: the force direction M[f, f] = -b h^3/(3 m^2) - p h^4/(8 m^2) (never >= 0
    for b >= 0), and without the cross term (V1, b = 0) M[e, e] = -k^3 h^4/(8 m^2) for every d."""
    m, h, k, d = 5.0, 0.002, 1000.0, 141.42135623730951
    for alpha in (d / m, 0.0):
        P = storage_matrices(np.full(3, k), np.full(3, d), m, h, "v2", alpha)
        M = held_torque_forms(np.full(3, k), np.full(3, d), m, h, P)
        b, p = alpha * m, k + alpha * d
        assert M[0, 2, 2] == pytest.approx(-b * h**3 / (3 * m**2) - p * h**4 / (8 * m**2), rel=1e-9)
    assert M[0, 0, 0] == pytest.approx(-k**3 * h**4 / (8 * m**2), rel=1e-6)


def test_verdicts_and_a_simulated_gain():
    """Held torque, constant level, V2 at alpha = d/m: the free response passes for a damping ratio
    above 1/2 and fails below (to second order the velocity entry is h^2 (d^2/m - k)/2); the
    failing level's worst state gains V2 over a simulated period. With a held force it fails for
    every level (the force direction), where the held impedance passes."""
    m, dt, k = 5.0, 0.002, 1000.0
    for zeta, passes in ((1.0, True), (0.3, False)):
        d = 2 * zeta * np.sqrt(k * m)
        prof = _profile(np.full(50, k), np.full(50, d), m, dt)
        free = check_held_torque(prof, "v2", alpha=d / m, force="none")
        assert free.holds is passes
        assert check_held_torque(prof, "v2", alpha=d / m).holds is False
        assert check_sampled(prof, "v2", alpha=d / m).holds is True
        if not passes:
            P = storage_matrices(np.full(2, k), np.full(2, d), m, dt, "v2", d / m)
            M = held_torque_forms(np.full(2, k), np.full(2, d), m, dt, P)[0]
            w, V = np.linalg.eigh(M[:2, :2])
            x0 = V[:, 0] * 0.01 / abs(V[0, 0])
            e1, v1, _ = _simulate_period(k, d, m, dt, d / m, [x0[0], x0[1], 0.0])
            gain = 0.5 * np.array([e1, v1]) @ P[1] @ np.array([e1, v1]) - 0.5 * x0 @ P[0] @ x0
            assert w[0] < 0 and gain > 0 and gain == pytest.approx(-w[0] * (x0 @ x0), rel=1e-6)


def test_check_cli_hold_torque(tmp_path, capsys):
    """``vicopt check ... --sampled --hold torque``: the held-torque verdict and exit status; the
    JSON names the hold; --hold without --sampled is refused with one line (exit 2)."""
    import json

    from conftest import run_cli

    prob = tmp_path / "p.yaml"
    prob.write_text("name: c\nrate_hz: 500\nduration_s: 0.2\nbeta: 10\n"
                    "axes:\n  x: {mass: 5, stiffness: [[0, 1000]], damping_ratio: 1.0}\n")
    csv = tmp_path / "c.csv"
    assert run_cli(capsys, ["filter", prob, "--method", "v2", "-o", csv])[0] == 0
    base = ["check", prob, csv, "--storage", "v2", "--alpha", str(2 * 1.0 * (1000 * 5) ** 0.5 / 5), "--sampled"]
    assert run_cli(capsys, base)[0] == 0                                   # held impedance
    rc, out, _ = run_cli(capsys, base + ["--hold", "torque", "--json", tmp_path / "t.json"])
    assert rc == 1 and "held torque" in out and "FAIL" in out              # held force: never passive
    assert json.loads((tmp_path / "t.json").read_text())["sampled"]["hold"] == "torque"
    assert run_cli(capsys, base + ["--hold", "torque", "--force", "none"])[0] == 0  # zeta = 1 > 1/2
    rc, _, err = run_cli(capsys, base[:-1] + ["--hold", "torque"])
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--hold" in err


def test_held_torque_shares_the_checks_of_the_held_impedance():
    """The held-torque check runs the same argument checks and held-V3 refusal as check_sampled
    (vicopt.sampled.check_with): a damping of 0 fails v3-held with the reason, no NaN; a bad
    rtol is refused."""
    from vicopt.errors import InputError
    dt, m = 2e-3, 1.0
    prof = _profile(np.linspace(5.0, 50.0, 401), np.zeros(401), m, dt)
    cert = check_held_torque(prof, "v3-held")
    ax = cert.axes[0]
    assert cert.holds is False and ax.reason is not None and "d = 0" in ax.reason
    assert np.all(np.isfinite(ax.margin))
    with pytest.raises(InputError) as err:
        check_held_torque(prof, "v2", rtol=-1.0)
    assert err.value.field == "rtol"
