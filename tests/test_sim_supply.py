"""The supply int r f dt of the iiwa storage balance, integrated at the integrator's sub-steps.

- one period against a passive wall, recomputed independently with Pinocchio (crba, rnea, the
  frame Jacobian, forward kinematics) and the wall law, sub-step by sub-step, gives the step's
  ``work_v`` and ``work_e`` outputs to rounding;
- at a force jump inside a period (the skin puncture of the needle), the sub-step supply of that
  period changes by < 1 % from 2 to 8 sub-steps, while the trapezoidal rule on the samples
  misses a third of it: the difference simulate reports as the samples' balance.
"""

from pathlib import Path

import numpy as np
import pytest

from vicopt.problem import load_problem, problem_from_dict
from vicopt.sim.report import punctures, storage_series, summarize
from vicopt.sim.robot import INPUT, PARAM, STATE
from vicopt.sim.run import Simulator
from vicopt.sim.scenario import build_scenario

ROOT = Path(__file__).resolve().parents[1]


def _wall_problem():
    d = {"name": "wall", "rate_hz": 500, "duration_s": 2.0, "beta": 10,
         "axes": {a: {"mass": 5, "stiffness": [[0, 1000.0]], "damping_ratio": 0.3} for a in "xyz"},
         "environment": {"type": "wall", "wall_stiffness_n_per_m": 2e4, "wall_damping_n_s_per_m": 30.0},
         "trajectory": {"waypoints": [[0, -0.005], [0.3, -0.005], [1.2, 0.01], [2.0, 0.01]]}}
    return problem_from_dict(d)


def _pinocchio_period(sc, x, u, tau, substeps):
    """Sub-steps of one period (symplectic Euler, force held on each sub-step) with Pinocchio."""
    import pinocchio as pin

    rob = sc.robot
    model, data, fid = rob.model, rob.data, rob.frame_id
    P = sc.params
    surf, udir = P[PARAM["surface"]], P[PARAM["direction"]]
    kw, bw = float(P[PARAM.index("wall_k")]), float(P[PARAM.index("wall_b")])
    dt = sc.dt
    h = dt / substeps
    pr, vr, ar = u[INPUT["p_ref"]], u[INPUT["v_ref"]], u[INPUT["a_ref"]]
    q, v = x[STATE["q"]].copy(), x[STATE["v"]].copy()

    def tool(q, v):
        pin.framesForwardKinematics(model, data, q)
        p = data.oMf[fid].translation.copy()
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        return p, J

    wv, we = np.zeros(3), np.zeros(3)
    p, J = tool(q, v)
    e0 = pr - p
    for i in range(substeps):
        s, sd = float((p - surf) @ udir), float((J[:3] @ v) @ udir)
        F = max(0.0, kw * s + bw * sd) if s > 0 else 0.0
        f6 = np.concatenate([F * udir, np.zeros(3)])
        H = pin.crba(model, data, q)
        H = np.triu(H) + np.triu(H, 1).T
        bias = pin.rnea(model, data, q, v, np.zeros(model.nv))
        v = v + h * np.linalg.solve(H, tau - bias - J.T @ f6)
        q = q + h * v
        p, J = tool(q, v)
        s_t = (i + 1) * h
        e1 = pr + vr * s_t + 0.5 * ar * s_t**2 - p
        wv += f6[:3] * (e1 - e0)
        we += f6[:3] * 0.5 * h * (e0 + e1)
        e0 = e1
    return wv, we, q


def test_substep_supply_equals_an_independent_pinocchio_recomputation():
    pb = _wall_problem()
    sc = build_scenario(pb)
    res = Simulator(sc).run_profile(pb.desired_profile(), "const")
    f = np.linalg.norm(res.out("f")[:, :3], axis=1)
    df = np.where(f[:-1] > 1.0, np.abs(np.diff(f)), 0.0)
    n = int(np.argmax(df))                     # in contact, where the wall force changes most
    assert f[n] > 1.0 and df[n] > 0.05 * f[n]  # in contact, force changing inside the period
    U = np.zeros(INPUT.size)
    U[INPUT["p_ref"]], U[INPUT["v_ref"]], U[INPUT["a_ref"]] = sc.p_ref[n], sc.v_ref[n], sc.a_ref[n]
    U[INPUT["k"]], U[INPUT["d"]] = res.k[n], res.d[n]
    wv, we, q_end = _pinocchio_period(sc, res.X[n], U, res.out("tau")[n], res.substeps)
    np.testing.assert_allclose(q_end, res.X[n + 1][STATE["q"]], rtol=0, atol=1e-12)
    got_v, got_e = res.out("work_v")[n], res.out("work_e")[n]
    assert np.max(np.abs(wv)) > 1e-6                               # a real supply in that period
    np.testing.assert_allclose(got_v, wv, rtol=0, atol=1e-9 * np.max(np.abs(wv)))
    np.testing.assert_allclose(got_e, we, rtol=0, atol=1e-9 * np.max(np.abs(we)))
    # the balance of this run is the supply at the sub-steps minus the storage change
    s = summarize(res, sc, "v2")
    ser = storage_series(res, "v2", pb.alpha())
    assert s["storage_balance_min"] == pytest.approx(float(ser["balance"].min()), rel=0, abs=0)
    assert s["storage_balance_samples_min"] == pytest.approx(float(ser["balance_samples"].min()), rel=0, abs=0)


@pytest.fixture(scope="module")
def needle_runs():
    pb = load_problem(ROOT / "problems" / "needle_short.yaml")
    sc = build_scenario(pb)
    sim = Simulator(sc)
    prof = pb.desired_profile()
    return pb, sc, {S: sim.run_profile(prof, "raw", substeps=S) for S in (2, 8)}


def test_supply_over_the_puncture_period_converges_with_substeps_trapezoid_does_not(needle_runs):
    pb, sc, runs = needle_runs
    res = runs[2]
    t_p = punctures(res, sc)[0]["t_s"]
    f = res.out("f")[:, 2]
    n = int(np.argmax(np.abs(np.diff(f))[: int(round(t_p / sc.dt)) + 2]))   # period of the puncture
    assert abs(f[n + 1] - f[n]) > 1.0                                        # the force jumps (N)
    sup = {}
    for S, r in runs.items():
        ser = storage_series(r, "v2", pb.alpha())
        dV = ser["V"][n + 1] - ser["V"][n]
        sup[S] = ser["balance"][n + 1] - ser["balance"][n] + dV
        trap = ser["balance_samples"][n + 1] - ser["balance_samples"][n] + dV
        assert trap == pytest.approx(0.5 * (ser["power"][n] + ser["power"][n + 1]) * sc.dt, rel=1e-12)
    assert abs(sup[2] - sup[8]) <= 0.01 * abs(sup[8]), sup
    assert abs(trap - sup[8]) >= 0.2 * abs(sup[8]), (trap, sup)
