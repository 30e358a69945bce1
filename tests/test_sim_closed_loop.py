"""Closed loop on the simulated iiwa 14: free-robot energy, the impedance ODE, storage balances."""

import numpy as np
import pytest


from scipy.integrate import solve_ivp

from vicopt.filters import filter_problem
from vicopt.problem import load_problem, problem_from_dict
from vicopt.sim.report import storage_series, summarize
from vicopt.sim.robot import PARAM
from vicopt.sim.run import Simulator
from vicopt.sim.scenario import build_scenario, scheduled_breakpoints

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _problem(duration, zeta=1.0, k=1000.0, **sections):
    d = {"name": "t", "rate_hz": 500, "duration_s": duration, "beta": 10,
         "axes": {a: {"mass": 5, "stiffness": [[0, k]], "damping_ratio": zeta} for a in "xyz"}}
    d.update(sections)
    return problem_from_dict(d)


# ------------------------------------------------------------------ free robot energy
@pytest.mark.parametrize("gravity, duration, v0", [(False, 5.0, 0.5), (True, 0.4, 0.0)])
def test_free_undamped_robot_conserves_energy_to_first_order(gravity, duration, v0):
    """Zero torque, no joint damping: kinetic + potential energy (Pinocchio) is conserved up to the
    O(h) error of semi-implicit Euler, which halves when the sub-step halves."""
    pb = _problem(duration, simulation={"gravity": gravity})
    sc = build_scenario(pb)
    sim = Simulator(sc)
    P = sc.params.copy()
    P[PARAM.index("ctrl_on")] = 0.0
    x0 = sc.x0.copy()
    x0[7:14] = v0 * np.array([1, -1, 1, -1, 1, -1, 1])
    dev = {}
    for S in (2, 8):
        r = sim.run_profile(pb.desired_profile(), "free", substeps=S, params=P, x0=x0)
        E = np.array([sc.robot.energy(x[:7], x[7:14]) for x in r.X])
        kinetic = np.array([sc.robot.energy(x[:7], x[7:14]) - sc.robot.energy(x[:7], 0 * x[7:14]) for x in r.X])
        assert np.abs(r.X[:, 7:14]).max() > 2.0  # the arm really moves (falls or spins)
        dev[S] = np.abs(E - E[0]).max() / kinetic.max()
    assert dev[2] < 0.015  # measured 0.6 % (no gravity, 5 s) and 1.0 % (falling, 0.4 s)
    assert 3.0 < dev[2] / dev[8] < 5.0  # first order: 4x smaller for a 4x smaller step


# ------------------------------------------------------------------ impedance ODE
@pytest.mark.parametrize("zeta", [1.0, 0.2])
def test_free_space_error_follows_the_impedance_ode(zeta):
    """No environment, constant impedance: each axis follows m edd + d edot + k e = 0.

    Against the continuous ODE (scipy) within 2 % of the initial error: the 500 Hz zero-order
    hold of the torque is the deviation (measured 0.7 % for zeta = 1, 1.1 % for 0.2). Against the
    sampled-data model of the same ODE (acceleration held over each 2 ms period, positions
    advanced as the S = 2 semi-implicit sub-steps do) within 0.2 % (measured 0.01-0.07 %): what
    remains is the variation of the robot's dynamics inside a period."""
    e0 = np.array([0.004, -0.003, 0.005])
    pb = _problem(2.0, zeta=zeta, trajectory={"waypoints": [[0, 0.0]], "initial_error_m": e0.tolist()})
    sc = build_scenario(pb)
    r = Simulator(sc).run_profile(pb.desired_profile(), "const", substeps=2)
    e = r.p_ref - r.out("p")
    m, k = 5.0, 1000.0
    d = 2 * zeta * np.sqrt(k * m)
    h, S = 0.002, 2
    for i in range(3):
        sol = solve_ivp(lambda t, y: [y[1], -(d * y[1] + k * y[0]) / m], (0, 2.0), [-e0[i], 0.0],
                        t_eval=r.t, rtol=1e-10, atol=1e-14)
        assert np.abs(e[:, i] - sol.y[0]).max() < 0.02 * abs(e0[i])
        x = np.array([-e0[i], 0.0])
        disc = [x[0]]
        for _ in range(len(r.t) - 1):
            a = -(d * x[1] + k * x[0]) / m
            x = np.array([x[0] + h * x[1] + a * h * h * (S + 1) / (2 * S), x[1] + h * a])
            disc.append(x[0])
        assert np.abs(e[:, i] - np.array(disc)).max() < 2e-3 * abs(e0[i])
    assert np.abs(r.out("e_rot")).max() < 1e-4  # rotation held (measured 6e-6 rad)


# ------------------------------------------------------------------ storage balance, constant impedance
@pytest.mark.parametrize("storage", ["v1", "v2", "v4"])
def test_constant_impedance_against_a_wall_keeps_the_balance(storage):
    """Constant impedance pressing into a passive spring-damper wall (10 kN/m, 20 N s/m) and
    leaving it: the storage balance stays >= 0 up to integration error (1e-3 of max V)."""
    pb = _problem(6.0, environment={"type": "wall", "wall_stiffness_n_per_m": 1e4, "wall_damping_n_s_per_m": 20.0},
                  trajectory={"waypoints": [[0, -0.01], [0.5, -0.01], [2.5, 0.01], [3.5, 0.01], [5.5, -0.01]]})
    sc = build_scenario(pb)
    r = Simulator(sc).run_profile(pb.desired_profile(), "const")
    s = summarize(r, sc, storage)
    assert s["max_force_n"] > 5.0  # there was contact
    assert s["storage_balance_min"] >= -1e-3 * s["storage_max"]
    assert s["torque_saturation_count"] == 0


# ------------------------------------------------------------------ the needle scenario
@pytest.fixture(scope="module")
def needle():
    pb = load_problem(ROOT / "problems" / "needle_insertion.yaml")
    sc = build_scenario(pb)
    return pb, sc, Simulator(sc)


def test_needle_time_schedule_matches_the_reference_and_layers(needle):
    pb, _, _ = needle
    assert [list(b) for b in pb.axes["z"].stiffness] == [list(b) for b in scheduled_breakpoints(pb)]
    assert [k for _, k in pb.axes["z"].stiffness] == [1000, 3500, 3000, 4000, 3000, 3000]


def test_needle_certified_filter_in_the_loop_is_passive(needle):
    pb, sc, sim = needle
    r = sim.run_depth_triggered("v4-smooth")
    s = summarize(r, sc, "v4")
    assert [p["layer"] for p in s["punctures"]] == ["skin", "fat", "muscle", "liver"]
    assert 9.0 < s["punctures"][0]["t_s"] < 10.5  # the paper: skin punctured at 9.35 s
    assert s["profile_certificate_holds"]
    assert s["storage_balance_min"] >= -1e-4 * s["storage_max"]
    assert s["max_depth_m"] == pytest.approx(0.055, abs=1e-3)
    assert s["torque_saturation_count"] == 0
    # the level followed the needle: k reached 4000 N/m only once the muscle was punctured
    t_muscle = s["punctures"][2]["t_s"]
    assert r.k[r.t < t_muscle, 2].max() < 3500 + 1e-9
    assert r.k[:, 2].max() == pytest.approx(4000, rel=1e-3)


def test_needle_raw_depth_triggered_profile_injects_energy(needle):
    pb, sc, sim = needle
    s = summarize(sim.run_depth_triggered("raw"), sc, "v4")
    assert not s["profile_certificate_holds"]
    assert s["storage_balance_min"] < -0.1 * s["storage_max"]


def test_needle_filters_time_scheduled_and_the_balance(needle):
    pb, sc, sim = needle
    r = sim.run_profile(filter_problem(pb, "v4-smooth"), "v4-smooth")
    s = summarize(r, sc, "v4")
    assert s["storage_balance_min"] >= -1e-4 * s["storage_max"]
    assert len(s["punctures"]) == 4


# ------------------------------------------------------------------ energy injection
def test_energy_injection_raw_grows_filtered_do_not():
    pb = load_problem(ROOT / "problems" / "energy_injection.yaml")
    sc = build_scenario(pb)
    sim = Simulator(sc)
    raw = sim.run_profile(pb.desired_profile(), "raw")
    ser = storage_series(raw, "v4", pb.alpha())
    s = summarize(raw, sc, "v4")
    e0 = 0.002
    assert s["max_tracking_error_m"] > 10 * e0  # a growing oscillation
    assert s["storage_balance_min"] < -0.5 * s["storage_max"]  # energy came from the profile
    assert ser["balance"][-1] < ser["balance"][len(ser["balance"]) // 2] < 0
    for method in ("v2", "v4", "v4-smooth"):
        r = sim.run_profile(filter_problem(pb, method), method)
        sm = summarize(r, sc, "v4" if method != "v2" else "v2")
        assert sm["storage_balance_min"] >= -1e-6 * sm["storage_max"]
        assert sm["max_tracking_error_m"] <= 1.3 * e0


def test_predicted_schedule_matches_the_simulated_punctures(needle):
    """The time-scheduled breakpoints (problem axes) fall within 20 ms of the punctures of the
    simulated needle (measured: within 8 ms)."""
    pb, sc, sim = needle
    s = summarize(sim.run_depth_triggered("raw"), sc, "v4")
    predicted = [t for t, _ in pb.axes["z"].stiffness[1:5]]
    actual = [p["t_s"] for p in s["punctures"]]
    np.testing.assert_allclose(predicted, actual, atol=0.02)


def test_torque_saturation_is_counted_and_applied():
    """A 15 cm initial error at 4000 N/m asks for about 600 N: the joint torques saturate at the
    datasheet limits, the count says so, and the loop stays finite."""
    pb = _problem(1.0, k=4000.0, trajectory={"waypoints": [[0, 0.0]], "initial_error_m": [0.0, 0.0, 0.15]})
    sc = build_scenario(pb)
    r = Simulator(sc).run_profile(pb.desired_profile(), "const")
    s = summarize(r, sc, "v4")
    assert s["torque_saturation_count"] > 0 and s["finite"]
    tau = np.abs(r.out("tau"))
    assert np.all(tau <= sc.robot.tau_max + 1e-9)
    assert np.any(np.isclose(tau, sc.robot.tau_max))


def test_null_space_motion_is_damped_without_moving_the_tool():
    """A self-motion of the elbow (joint velocity in the null space of J) decays under the
    null-space posture damping while the tool point stays put."""
    import pinocchio as pin

    pb = _problem(3.0)
    sc = build_scenario(pb)
    m, d = sc.robot.model, sc.robot.data
    q0 = sc.x0[:7]
    J = pin.computeFrameJacobian(m, d, q0, sc.robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
    null = np.linalg.svd(J)[2][-1]
    x0 = sc.x0.copy()
    x0[7:14] = 0.3 * null / np.linalg.norm(null)
    r = Simulator(sc).run_profile(pb.desired_profile(), "const", x0=x0)
    e = np.linalg.norm(r.p_ref - r.out("p"), axis=1)
    assert e.max() < 1e-4  # the task does not see the self-motion (ZOH residue only)
    assert np.linalg.norm(r.X[-1, 7:14]) < 0.05 * np.linalg.norm(x0[7:14])


def test_simulation_package_does_not_import_the_designer():
    import subprocess
    import sys

    code = ("import sys, vicopt.sim.run, vicopt.sim.report, vicopt.sim.scenario; "
            "print(any(m.startswith('vicopt.designer') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
