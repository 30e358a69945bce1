"""Held torque against held impedance on the iiwa 14 (``simulate --hold``), and simulate's sampled verdict.

The runs use CasADi's evaluator (``Simulator(compile=False)``, the same numbers as the compiled
step) so that no library is compiled for the sub-step counts used here (about 10 s in all).
"""

import numpy as np
import pytest

from vicopt.errors import InputError
from vicopt.problem import problem_from_dict
from vicopt.sim.report import storage_series
from vicopt.sim.run import Simulator
from vicopt.sim.scenario import build_scenario

M, K = 5.0, 1000.0


def _problem(rate, duration, zeta, **sections):
    d = {"name": "hold", "rate_hz": rate, "duration_s": duration, "beta": 10,
         "axes": {a: {"mass": M, "stiffness": [[0, K]], "damping_ratio": zeta} for a in "xyz"}}
    d.update(sections)
    return problem_from_dict(d)


def _energy(r):
    """V1 = m edot^2 / 2 + k e^2 / 2 summed over x, y, z [J], and e [m], edot [m/s]."""
    e, ed = r.p_ref - r.out("p"), r.v_ref - r.out("v")
    return (0.5 * M * ed**2 + 0.5 * K * e**2).sum(axis=1), e, ed


@pytest.fixture(scope="module")
def free_undamped():
    """Free space, k = 1000 N/m, d = 0, m = 5 kg, 500 Hz, 0.5 s from an initial error."""
    e0 = [0.004, -0.003, 0.005]
    pb = _problem(500, 0.5, 0.0, trajectory={"waypoints": [[0, 0.0]], "initial_error_m": e0})
    sim = Simulator(build_scenario(pb), compile=False)
    runs = {(hold, S): sim.run_profile(pb.desired_profile(), hold, substeps=S, hold=hold)
            for hold in ("torque", "impedance") for S in (1, 2, 4)}
    return pb, runs


def test_one_substep_holds_the_same_either_way(free_undamped):
    """With one sub-step there is nothing to re-evaluate: the two holds are the same run."""
    _, runs = free_undamped
    assert np.array_equal(runs[("torque", 1)].X, runs[("impedance", 1)].X)
    assert runs[("impedance", 2)].hold == "impedance" and runs[("torque", 2)].hold == "torque"


def test_held_impedance_converges_to_the_continuous_loop(free_undamped):
    """Held impedance: each axis follows m edd + k e = 0 (the continuous loop, solved exactly),
    with a first-order integration error (halves from S = 2 to 4), and the energy is conserved to
    that error. Held torque does not converge to it: its deviation does not shrink with S."""
    _, runs = free_undamped
    w = np.sqrt(K / M)
    dev = {}
    for key, r in runs.items():
        _, e, ed = _energy(r)
        exact = e[0] * np.cos(w * r.t)[:, None] + (ed[0] / w) * np.sin(w * r.t)[:, None]
        dev[key] = float((np.abs(e - exact).max(axis=0) / np.abs(e[0])).max())
    assert dev[("impedance", 2)] < 0.01            # measured 7.2e-3
    assert 1.8 < dev[("impedance", 2)] / dev[("impedance", 4)] < 2.2   # measured 2.0
    assert dev[("torque", 4)] > dev[("torque", 2)] > 2 * dev[("impedance", 2)]  # 3.6e-2, 2.5e-2
    E = {key: _energy(r)[0] for key, r in runs.items()}
    for S in (2, 4):
        assert np.abs(E[("impedance", S)] / E[("impedance", S)][0] - 1).max() < 0.01 / (S / 2)  # 7.1e-3, 3.6e-3


def test_held_torque_gains_the_energy_of_the_held_acceleration_map(free_undamped):
    """Held torque: the energy grows as the held-acceleration map predicts (docs/simulation.md
    "Held torque, held impedance": e_n+1 = e_n + dt edot_n + c dt^2 a_n, edot_n+1 = edot_n + dt a_n
    with a_n = -k e_n / m and c = (S + 1) / (2 S) for S semi-implicit sub-steps), within 10 % of
    the gain (measured 5 %); to first order the energy grows at k dt (1 - c) / m per second."""
    pb, runs = free_undamped
    dt = 1.0 / pb.rate_hz
    for S in (2, 4):
        E, e, ed = _energy(runs[("torque", S)])
        c = (S + 1) / (2 * S)
        x, v = e[0].copy(), ed[0].copy()
        pred = [E[0]]
        for _ in range(len(E) - 1):
            a = -K * x / M
            x, v = x + dt * v + c * dt * dt * a, v + dt * a
            pred.append((0.5 * M * v**2 + 0.5 * K * x**2).sum())
        gain, gain_pred = E[-1] / E[0] - 1, pred[-1] / pred[0] - 1
        assert gain > 0.03                       # measured 3.8 % (S = 2), 6.6 % (S = 4)
        assert abs(gain - gain_pred) < 0.1 * gain_pred


def test_contact_onset_balance_held_impedance_against_held_torque():
    """Constant impedance with V2 at alpha = d/m (no velocity dissipation left, as at the needle's
    contact onset), the tool driven slowly into a 3 kN/m wall, 100 Hz (a long period to make the
    hold visible): held torque loses about 5 % of V_max in the V2 balance; held impedance loses
    < 2e-4 of it, and that is integration error (4x smaller with twice the sub-steps)."""
    pb = _problem(100, 0.6, 1.0, environment={"type": "wall", "wall_stiffness_n_per_m": 3e3},
                  trajectory={"waypoints": [[0, -0.0005], [2, 0.0035]]})
    sim = Simulator(build_scenario(pb), compile=False)
    out = {}
    for hold, S in (("torque", 4), ("impedance", 4), ("impedance", 8)):
        r = sim.run_profile(pb.desired_profile(), hold, substeps=S, hold=hold)
        ser = storage_series(r, "v2", pb.alpha())
        assert np.abs(r.out("f")).max() > 0.3   # in contact (measured 0.35 N)
        out[(hold, S)] = (float(ser["balance"].min()), float(ser["V"].max()))
    b, vmax = out[("torque", 4)]
    assert b < -0.02 * vmax                              # measured -7.8e-7 J of 1.5e-5 J
    b4, vmax4 = out[("impedance", 4)]
    assert -2e-4 * vmax4 < b4 <= 0                       # measured -1.5e-9 J
    assert abs(out[("impedance", 8)][0]) < 0.5 * abs(b4)  # measured -3.8e-10 J


def test_hold_option_errors():
    from vicopt.sim.robot import build_step
    from vicopt.sim.session import simulate_problem

    pb = _problem(500, 0.1, 1.0)
    with pytest.raises(InputError, match="--hold"):
        simulate_problem(pb, method="raw", hold="force")
    with pytest.raises(ValueError, match="hold"):
        build_step(None, 2, hold="force")
    with pytest.raises(Exception, match="hold"):
        _problem(500, 0.1, 1.0, simulation={"hold": "force"})


def test_simulate_reports_the_held_v3_verdict_for_v4_profiles(paper_problem):
    """simulate's ``profile_sampled`` of a V4 run is the held V3 storage's verdict (as in compare
    and solve), not V4's own storage's, which fails held wherever the damping varies."""
    from vicopt.filters import filter_problem
    from vicopt.sampled import check_sampled, sampled_summary
    from vicopt.sim.report import profile_sampled

    prof = filter_problem(paper_problem, "v4-smooth")
    alpha = paper_problem.alpha()
    s4 = profile_sampled(prof, "v4", alpha)
    held = check_sampled(prof, "v3-held")
    assert s4["storage"] == "v3-held" and s4["holds"] is True and held.holds
    assert s4["min_margin"] == min(a.min_margin for a in held.axes)
    assert sampled_summary(prof, "v4")["holds"] is False   # what the row said before
    s2 = profile_sampled(prof, "v2", alpha)
    assert s2["storage"] == "v2" and s2["min_margin"] == check_sampled(prof, "v2", alpha=alpha).min_margin
    assert profile_sampled(prof, "v1", alpha) is None
