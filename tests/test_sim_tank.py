"""The energy-tank baseline (vicopt.baselines.tank) in the iiwa 14 loop: against the 1-D simulation, the
limits (never / always blocked), its own storage balance H + T, and the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest


from vicopt.cli import main
from vicopt.problem import load_problem, problem_from_dict
from vicopt.sim.report import summarize, tank_storage_series
from vicopt.sim.run import Simulator
from vicopt.sim.scenario import build_scenario
from vicopt.sim.loop1d import simulate_1d
from vicopt.baselines.tank import TankParams, make_tank

ROOT = Path(__file__).resolve().parents[1]
INJECTION = ROOT / "problems" / "energy_injection.yaml"
SHORT = ROOT / "problems" / "needle_short.yaml"


@pytest.fixture(scope="module")
def injection():
    pb = load_problem(INJECTION)
    sc = build_scenario(pb)
    return pb, sc, Simulator(sc)


@pytest.mark.parametrize("T0", [0.0, 1e-2])
def test_tank_in_the_loop_blocks_like_the_1d_simulation(injection, T0):
    """The pumping profile (energy_injection.yaml): the tank blocks it as often on the robot's z
    axis as in the independent 1-D simulation of that axis (RK4, impedance held per period), and
    keeps the oscillation the raw profile grows to 57 mm near its start."""
    pb, sc, sim = injection
    params = TankParams(T0, 1e-5, 1.0)
    r = sim.run_tank(params, trigger="time")
    s = summarize(r, sc, "v4")
    tk = make_tank(pb, "z", params)
    simulate_1d(pb, axis="z", p0=-0.002, stepper=tk)
    z = s["tank_per_axis"]["z"]
    assert z["tank_blocked_fraction"] > 0.1
    assert z["tank_blocked_fraction"] == pytest.approx(tk.counters()["tank_blocked_fraction"], abs=0.01)
    assert s["tank_per_axis"]["x"]["tank_blocked_fraction"] == 0.0  # constant x stiffness: nothing to block
    assert s["max_tracking_error_m"] < 0.0065  # measured 2.0 mm (T0 = 0) and 5.6 mm (T0 = 10 mJ)
    raw = summarize(sim.run_profile(pb.desired_profile(), "raw"), sc, "v4")
    assert raw["max_tracking_error_m"] > 0.05
    assert s["tank_energy_min_j"] >= 0.0
    # the tank does not certify V4: its applied profile is not V4-certified
    assert not s["profile_certificate_holds"]


def test_a_tank_that_never_empties_applies_the_raw_profile(injection):
    pb, sc, sim = injection
    r = sim.run_tank(TankParams(1e3, 1e-5, 1e4), trigger="time")
    raw = sim.run_profile(pb.desired_profile(), "raw")
    assert r.meta["tank_counters"][2]["tank_blocked_fraction"] == 0.0
    np.testing.assert_array_equal(r.k, raw.k)
    np.testing.assert_allclose(r.X, raw.X, rtol=0, atol=1e-12)  # per-period C calls vs chunked C calls


def test_sampling_makes_the_tank_over_credit_dissipation_to_first_order():
    """Always blocked (k = k_min, constant): the tank only books the dissipation
    d (e'_0^2 + e'_0 e'_1 + e'_1^2) dt / 3 per period, so H + T's balance measures the difference
    between booked and actual dissipation. With the torque held over each period the plant
    dissipates less than d e'^2 (the zero-order hold acts as a negative damping of order k dt / 2),
    so the balance goes negative, and it shrinks linearly with the control period."""
    worst = {}
    for rate in (500, 2000):
        d = load_problem(INJECTION).model_dump()
        d["rate_hz"] = rate
        pb = problem_from_dict(d)
        sc = build_scenario(pb)
        r = Simulator(sc).run_tank(TankParams(0.0, 1e3, 1e4), trigger="time")
        assert np.ptp(r.k[:, 2]) == 0.0 and r.k[0, 2] == r.meta["tank_k_min"][2] == 700.0
        ser = tank_storage_series(r)
        assert ser["T"][-1, 2] > 1e-3  # about 1.2 mJ booked
        worst[rate] = ser["balance"].min()
    assert worst[500] < 0 and worst[2000] < 0
    assert 3.0 < worst[500] / worst[2000] < 5.5  # measured 4.2: first order in dt


def test_depth_triggered_tank_on_the_needle(tmp_path):
    """Default settings (T(0) = 50 mJ): the tank never blocks on the needle, so it applies the
    raw depth-triggered levels and shares the raw profile's negative V4 balance; its own H + T
    balance is reported next to it."""
    out = tmp_path / "o"
    assert main(["simulate", str(SHORT), "--method", "tank", "-o", str(out)]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["method"] == "tank" and rep["trigger"] == "depth"
    for key in ("tank_blocked_fraction", "tank_block_events", "tank_energy_min_j", "tank_storage_balance_min",
                "tank_storage_max", "storage_balance_min", "max_tracking_error_m"):
        assert key in rep
    pb = load_problem(SHORT)
    sc = build_scenario(pb)
    raw = summarize(Simulator(sc).run_depth_triggered("raw"), sc, "v4")
    assert rep["tank_block_events"] == 0
    assert rep["storage_balance_min"] == pytest.approx(raw["storage_balance_min"], rel=1e-9)
    assert rep["storage_balance_min"] < -0.1 * rep["storage_max"]
    assert abs(rep["tank_storage_balance_min"]) < 1e-3 * rep["tank_storage_max"]


def test_bad_tank_settings_exit_2(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text(SHORT.read_text().replace("  substeps: 2", "  substeps: 2\n  tank: {threshold_j: 0}"))
    out = tmp_path / "bad"
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(["simulate", str(p), "--method", "tank", "-o", str(out)]))
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "simulation.tank.threshold_j" in err
    assert not out.exists()
