"""The rows of ``vicopt compare`` (vicopt.reports.compare) against their definitions: the tank's
blocked fraction is the share of samples where it applied k_min instead of a higher desired
stiffness, its ISE is the integral of the normalised squared error of what it applied, and a tank
that can pay for everything applies the desired profile exactly."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_problem, run_cli

from vicopt.baselines.tank import TankParams
from vicopt.reports.compare import closed_loop, table_row

STEP = {"name": "step", "rate_hz": 200, "duration_s": 5, "beta": 10,
        "axes": {"x": {"mass": 10, "stiffness": [[0, 2], [1.5, 22], [3.5, 2]], "damping_ratio": 0.1}}}


def _ise_by_hand(k, kbar, t):
    span = kbar.max() - kbar.min()
    f = ((kbar - k) / span) ** 2
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))


@pytest.mark.parametrize("t0", [0.0, 0.05])
def test_small_tank_blocks_and_its_row_says_how_much(t0):
    problem = make_problem(STEP)
    desired = problem.desired_profile()
    applied, figures = closed_loop(problem, tank_params=TankParams(initial_energy=t0, threshold=0.01))
    k, kbar = applied.axes["x"].k, desired.axes["x"].k
    blocked = (k == 2.0) & (kbar > 2.0)  # k_min = 2 N/m, the lowest desired level
    assert np.all((k == kbar) | blocked)  # the tank applies the desired level or k_min, nothing else
    assert blocked.sum() > 0
    assert figures["tank_blocked_fraction"] == pytest.approx(blocked.sum() / len(k), abs=1e-12)
    row = table_row("energy tank", applied, desired, 0.0)
    assert row["ise_s"] == pytest.approx(_ise_by_hand(k, kbar, desired.t), rel=1e-12)
    # robot + tank is passive: H + T never rises, up to the integration error (its start value is
    # m e'(0)^2 / 2 = 5 J: the paper's reference 10 sin(0.1 t) from rest gives e'(0) = 1 m/s)
    assert figures["cl_tank_storage_drawdown_J"] <= 1e-7 * 5.0


def test_large_tank_applies_the_desired_profile():
    problem = make_problem(STEP)
    desired = problem.desired_profile()
    applied, figures = closed_loop(problem, tank_params=TankParams(initial_energy=1e3, threshold=0.01))
    assert applied.axes["x"].k.tolist() == desired.axes["x"].k.tolist()
    assert figures["tank_blocked_fraction"] == 0.0
    assert table_row("energy tank", applied, desired, 0.0)["ise_s"] == 0.0


# ------------------------------------------------------------------ the loop1d section
import math  # noqa: E402

from vicopt.errors import InputError  # noqa: E402
from vicopt.problem import problem_from_dict  # noqa: E402
from vicopt.reports.compare import tank_settings  # noqa: E402
from vicopt.sim.loop1d import SineReference, loop_inputs, simulate_1d  # noqa: E402

M, K, ZETA = 2.0, 50.0, 0.5
CONSTANT = {"name": "constant", "rate_hz": 500, "duration_s": 6, "beta": 10,
            "axes": {"x": {"mass": M, "stiffness": [[0, K]], "damping_ratio": ZETA}}}


def _loop(**loop1d):
    return make_problem({**CONSTANT, "loop1d": loop1d})


def _step_response(t, stiffness, force):
    """e(t) of m e'' + d e' + K e = F from rest at e = 0 (closed form, underdamped)."""
    d = 2.0 * ZETA * math.sqrt(K * M)  # the damping the problem's ratio gives for the controller's k
    wn = math.sqrt(stiffness / M)
    z = d / (2.0 * math.sqrt(stiffness * M))
    wd = wn * math.sqrt(1.0 - z * z)
    decay = np.exp(-z * wn * t) * (np.cos(wd * t) + z / math.sqrt(1.0 - z * z) * np.sin(wd * t))
    return force / stiffness * (1.0 - decay)


def _run(problem):
    return simulate_1d(problem, **loop_inputs(problem).kwargs())


def test_no_section_and_the_spelled_out_defaults_are_the_paper_loop():
    """Without a loop1d section (or with its defaults written out) the loop is the paper's
    Section IV-A case: p_r = 10 sin(0.1 t) from rest at 0, no force, tank T(0) = 1 J, 0.01 J."""
    spelled = {"reference": {"sine": {"amplitude_m": 10, "omega_rad_s": 0.1, "offset_m": 0}},
               "initial_position_m": 0, "initial_velocity_m_s": 0, "substeps": 4,
               "tank": {"initial_energy_j": 1.0, "threshold_j": 0.01, "hard_cap": False}}
    plain, empty, full = (make_problem({**STEP, **extra}) for extra in ({}, {"loop1d": {}}, {"loop1d": spelled}))
    direct = simulate_1d(plain, reference=SineReference(10.0, 0.1))
    for pb in (plain, empty, full):
        run = _run(pb)
        assert run.e.tolist() == direct.e.tolist() and not run.f_ext.any()
        assert tank_settings(pb) == TankParams(initial_energy=1.0, threshold=0.01)
        assert loop_inputs(pb).description == "no external force, p_r = 10 sin(0.1 t) m"


def test_a_constant_force_settles_at_f_over_k():
    f = 2.0
    run = _run(_loop(reference={"breakpoints": [[0, 0.3]], "interpolation": "linear"}, force=[[0, f]],
                     initial_position_m=0.3))
    np.testing.assert_allclose(run.e, _step_response(run.t, K, f), atol=1e-10)
    assert run.e[-1] == pytest.approx(f / K, rel=1e-6)
    assert run.p[-1] == pytest.approx(0.3 - f / K, rel=1e-6)  # f pushes the end effector back by f/k
    assert np.all(run.f_ext == f)


def test_an_environment_spring_adds_in_parallel_against_a_force():
    """A spring attached at the reference: the force meets k + k_e (parallel springs)."""
    f, ke = 2.0, 30.0
    run = _run(_loop(reference={"breakpoints": [[0, 0.3]], "interpolation": "linear"}, force=[[0, f]],
                     initial_position_m=0.3,
                     environment={"stiffness_n_per_m": ke, "position_m": 0.3, "contact": "bilateral"}))
    np.testing.assert_allclose(run.e, _step_response(run.t, K + ke, f), atol=1e-10)
    assert run.e[-1] == pytest.approx(f / (K + ke), rel=1e-6)


@pytest.mark.parametrize("contact", ["bilateral", "unilateral"])
def test_an_environment_spring_in_series_with_the_controller(contact):
    """The reference 0.1 m behind the spring's rest position: the end effector presses on it with
    the series stiffness k k_e / (k + k_e) times that distance. A unilateral wall that stays in
    contact (the overshoot does not leave it) behaves as the attached spring."""
    ke, gap = 30.0, 0.1
    run = _run(_loop(reference={"breakpoints": [[0, 0.3]], "interpolation": "linear"}, initial_position_m=0.3,
                     environment={"stiffness_n_per_m": ke, "position_m": 0.3 - gap, "contact": contact}))
    # m e'' + d e' + (k + k_e) e = k_e gap
    np.testing.assert_allclose(run.e, _step_response(run.t, K + ke, ke * gap), atol=1e-10)
    assert run.f_ext[-1] == pytest.approx(K * ke / (K + ke) * gap, rel=1e-6)
    assert run.p.min() > 0.3 - gap  # in contact all along


def test_a_wall_out_of_reach_changes_nothing():
    free = _run(_loop(force=[[0, 1.0]]))
    walled = _run(_loop(force=[[0, 1.0]], environment={"stiffness_n_per_m": 1e4, "position_m": 50.0}))
    assert walled.e.tolist() == free.e.tolist() and walled.f_ext.tolist() == free.f_ext.tolist()


def test_a_linear_force_ramp_is_integrated_exactly():
    """f = c t (linear interpolation): e = (c/k)(t - d/k) + transient; compared with solve_ivp."""
    from scipy.integrate import solve_ivp

    c = 0.5
    run = _run(_loop(reference={"breakpoints": [[0, 0.0]], "interpolation": "linear"},
                     force={"breakpoints": [[0, 0.0], [6, 6 * c]], "interpolation": "linear"}))
    d = 2.0 * ZETA * math.sqrt(K * M)
    sol = solve_ivp(lambda t, y: [y[1], (c * t - d * y[1] - K * y[0]) / M], (0, 6), [0.0, 0.0], t_eval=run.t,
                    rtol=1e-12, atol=1e-14, method="DOP853")
    np.testing.assert_allclose(run.e, sol.y[0], atol=1e-10)


def test_a_reference_from_csv_is_the_same_as_its_breakpoints(tmp_path):
    rows = [(0.0, 0.0), (2.0, 0.4), (4.0, -0.2), (6.0, -0.2)]
    (tmp_path / "ref.csv").write_text("t,p,f\n" + "".join(f"{t},{p},{-p}\n" for t, p in rows))
    env = {"stiffness_n_per_m": 80.0, "position_m": 0.1}
    from_csv = problem_from_dict({**CONSTANT, "loop1d": {
        "reference": {"csv": "ref.csv", "column": "p", "interpolation": "linear"},
        "force": {"csv": "ref.csv", "column": "f", "interpolation": "linear"}, "environment": env}},
        base_dir=tmp_path)
    from_bps = _loop(reference={"breakpoints": [list(r) for r in rows], "interpolation": "linear"},
                     force={"breakpoints": [[t, -p] for t, p in rows], "interpolation": "linear"}, environment=env)
    a, b = _run(from_csv), _run(from_bps)
    assert a.e.tolist() == b.e.tolist() and a.p_ref.tolist() == b.p_ref.tolist()
    assert a.p_ref.min() == pytest.approx(-0.2) and a.f_ext.min() < 0  # negative values are allowed here
    assert (tmp_path / "ref.csv").resolve() in from_csv.input_files()


def test_the_hard_capped_tank_never_exceeds_its_maximum_and_the_soft_one_can():
    """On the step problem (paper reference) the variable spring gives energy back into the tank:
    with T_max only stopping the storing, T rises far above T_max; clipped, it never does, and
    the clipped energy is what the cap discarded."""
    figures = {}
    for cap in (False, True):
        pb = make_problem({**STEP, "loop1d": {"tank": {"initial_energy_j": 1.0, "max_energy_j": 1.2,
                                                       "hard_cap": cap}}})
        params = tank_settings(pb)
        assert params == TankParams(1.0, 0.01, 1.2, cap)
        figures[cap] = closed_loop(pb, tank_params=params)[1]
    assert figures[False]["tank_energy_max_J"] > 1.5 * 1.2 and figures[False]["tank_clipped_J"] == 0.0
    assert figures[True]["tank_energy_max_J"] <= 1.2 * (1 + 1e-12) and figures[True]["tank_clipped_J"] > 0.5
    # robot + tank stays passive either way (H + T never rises)
    assert max(figures[c]["cl_tank_storage_drawdown_J"] for c in figures) <= 1e-7 * 5.0


@pytest.mark.parametrize("loop1d, field", [
    ({"reference": {"sine": {"amplitude_m": 1, "omega_rad_s": -1}}}, "loop1d.reference.sine.omega_rad_s"),
    ({"reference": [[0, 1.0]]}, "loop1d.reference"),
    ({"reference": {"breakpoints": [[0, 1.0]], "interpolation": "previous"}}, "loop1d.reference.interpolation"),
    ({"reference": {"breakpoints": [[1, 1.0]], "interpolation": "linear"}}, "loop1d.reference.breakpoints"),
    ({"reference": {"csv": "missing.csv", "column": "p", "interpolation": "linear"}}, "loop1d.reference.csv"),
    ({"reference": 3}, "loop1d.reference"),
    ({"force": [[0, 1.0], [7, 2.0]]}, "loop1d.force"),
    ({"force": {"breakpoints": [[0, "x"]], "interpolation": "linear"}}, "loop1d.force.breakpoints.0.1"),
    ({"environment": {"stiffness_n_per_m": -1}}, "loop1d.environment.stiffness_n_per_m"),
    ({"environment": {"stiffness_n_per_m": 1, "contact": "glued"}}, "loop1d.environment.contact"),
    ({"environment": {"position_m": 1}}, "loop1d.environment.stiffness_n_per_m"),
    ({"tank": {"initial_energy_j": -1}}, "loop1d.tank.initial_energy_j"),
    ({"tank": {"threshold_j": 0}}, "loop1d.tank.threshold_j"),
    ({"tank": {"max_energy_j": 0.001}}, "loop1d.tank.max_energy_j"),
    ({"tank": {"hard_cap": True}}, "loop1d.tank.max_energy_j"),
    ({"tank": {"hard_cap": True, "max_energy_j": 0.5}}, "loop1d.tank.initial_energy_j"),
    ({"tank": {"hard_cap": "yes", "max_energy_j": 2}}, "loop1d.tank.hard_cap"),
    ({"substeps": 0}, "loop1d.substeps"),
    ({"substeps": 2.5}, "loop1d.substeps"),
    ({"initial_velocity_m_s": float("inf")}, "loop1d.initial_velocity_m_s"),
    ({"wind": 1}, "loop1d.wind"),
])
def test_every_loop1d_field_is_checked(loop1d, field):
    with pytest.raises(InputError) as err:
        _loop(**loop1d)
    assert err.value.field == field


@pytest.mark.parametrize("extra, flags, says", [
    ("loop1d: {tank: {hard_cap: true}}\n", [], "loop1d.tank.max_energy_j: must be given"),
    ("loop1d: {environment: {stiffness_n_per_m: .nan}}\n", [], "loop1d.environment.stiffness_n_per_m"),
    ("", ["--tank-energy", "-1"], "--tank-energy: must be finite and >= 0"),
    ("loop1d: {tank: {max_energy_j: 2}}\n", ["--tank-threshold", "5"], "--tank-threshold: must be >= loop1d.tank"),
    ("loop1d: {tank: {max_energy_j: 2, hard_cap: true}}\n", ["--tank-energy", "3"], "--tank-energy: must be <="),
])
def test_compare_refuses_a_bad_loop_in_one_line_and_writes_nothing(tmp_path, capsys, extra, flags, says):
    import yaml

    prob = tmp_path / "p.yaml"
    prob.write_text(yaml.safe_dump(STEP) + extra)
    rc, out, err = run_cli(capsys, ["compare", prob, "-o", tmp_path / "out", "--no-v3", *flags])
    assert rc == 2 and says in err and len(err.strip().splitlines()) == 1 and out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.yaml"]


def test_the_supply_is_integrated_inside_the_periods():
    """Balance (14) of V1 under a constant impedance is the energy dissipated, int d e'^2 dt (the
    energy law m e'' e' + k e e' = f e' - d e'^2): checked against solve_ivp with that integral as
    a state, for a force that jumps every 0.25 s and an attached environment spring. The
    trapezoidal rule on the samples (vicopt.storage.storage_balance) misses the jumps by
    |jump| |e'| dt / 2 each and shows a false injection; the sub-step supply does not."""
    from scipy.integrate import solve_ivp

    from vicopt.storage import storage_balance

    jumps = [[0.25 * i, 3.0 * (-1) ** i] for i in range(24)]
    pb = _loop(force=jumps, environment={"stiffness_n_per_m": 30.0, "position_m": 0.05, "contact": "bilateral"},
               reference={"breakpoints": [[0, 0.0]], "interpolation": "linear"}, initial_velocity_m_s=-0.4)
    run = _run(pb)
    d, ke = 2.0 * ZETA * math.sqrt(K * M), 30.0
    y, diss = [0.0, 0.4], [0.0]  # e(0) = 0, e'(0) = p_r'(0) - p'(0) = 0.4
    for n in range(len(run.t) - 1):  # the force is held over each period, the spring follows p = -e
        fn = pb.loop1d_signal("force").v[min(int(run.t[n] / 0.25 + 1e-9), 23)]

        def rhs(_, s, fn=fn):
            f = fn + ke * (-s[0] - 0.05)
            return [s[1], (f - d * s[1] - K * s[0]) / M, d * s[1] ** 2]

        sol = solve_ivp(rhs, (run.t[n], run.t[n + 1]), [*y, diss[-1]], rtol=1e-11, atol=1e-14, method="DOP853")
        y = sol.y[:2, -1]
        diss.append(sol.y[2, -1])
    v1 = run.storages["v1"]
    np.testing.assert_allclose(v1.balance, diss, rtol=1e-6, atol=1e-9)
    assert v1.max_drawdown < 1e-9 and run.storages["v4"].max_drawdown < 1e-9
    trapezoid = storage_balance(run.t, v1.port, run.f_ext, v1.value)
    assert np.max(np.maximum.accumulate(trapezoid) - trapezoid) > 1e-4  # what the old rule reported
