"""The generated dynamics against Pinocchio, the compiled step against CasADi's VM, and the
phantom force law against its definition."""

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from vicopt.sim.compiled import CompiledStep
from vicopt.sim.dynamics import chain, cholesky_solve
from vicopt.sim.robot import INPUT, OUTPUT, PARAM, STATE, build_step, load_robot
from vicopt.sim.tissue import needle, wall

URDF = Path(__file__).resolve().parents[1] / "robots" / "iiwa14.urdf"


@pytest.fixture(scope="module")
def robot():
    return load_robot(URDF, "iiwa_link_ee_kuka", (0.0, 0.0, 0.1))


def test_chain_matches_pinocchio(robot):
    cm = robot.chain()
    q, v = ca.SX.sym("q", 7), ca.SX.sym("v", 7)
    st = chain(cm, q, v)
    f = ca.Function("f", [q, v], [st.H, st.h, st.J, st.drift, st.tool_p, st.tool_R, cholesky_solve(st.H, st.h)])
    m, d = robot.model, robot.data
    rng = np.random.default_rng(1)
    for _ in range(5):
        qn, vn = rng.uniform(-2, 2, 7), rng.uniform(-1.5, 1.5, 7)
        H, h, J, drift, p, R, sol = (np.array(o) for o in f(qn, vn))
        Hp = pin.crba(m, d, qn)
        Hp = np.triu(Hp) + np.triu(Hp, 1).T
        np.testing.assert_allclose(H, Hp, atol=1e-12)
        np.testing.assert_allclose(h.ravel(), pin.rnea(m, d, qn, vn, np.zeros(7)), atol=1e-11)
        pin.forwardKinematics(m, d, qn, vn, np.zeros(7))
        pin.updateFramePlacements(m, d)
        Jp = pin.computeFrameJacobian(m, d, qn, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J, Jp, atol=1e-12)
        np.testing.assert_allclose(p.ravel(), d.oMf[robot.frame_id].translation, atol=1e-12)
        np.testing.assert_allclose(R, d.oMf[robot.frame_id].rotation, atol=1e-12)
        acc = pin.getFrameClassicalAcceleration(m, d, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(drift.ravel(), np.r_[acc.linear, acc.angular], atol=1e-11)
        np.testing.assert_allclose(sol.ravel(), np.linalg.solve(Hp, h.ravel()), atol=1e-9)


def test_chain_with_armature_matches_pinocchio():
    rb = load_robot(URDF, "iiwa_link_ee_kuka", (0.0, 0.0, 0.1))
    rb.model.armature = np.array([3.3818, 3.3818, 3.3818, 3.3818, 1.321, 1.1622, 1.1622])  # section 4
    rb.data = rb.model.createData()
    q, v = ca.SX.sym("q", 7), ca.SX.sym("v", 7)
    st = chain(rb.chain(), q, v)
    f = ca.Function("f", [q, v], [st.H])
    qn = np.array([0.2, 0.7, -0.3, -1.1, 0.4, 0.9, 0.1])
    Hp = pin.crba(rb.model, rb.data, qn)
    np.testing.assert_allclose(np.array(f(qn, np.zeros(7))), np.triu(Hp) + np.triu(Hp, 1).T, atol=1e-12)


def _params(robot):
    P = np.zeros(PARAM.size)
    P[PARAM["gravity"]] = robot.model.gravity.linear
    P[PARAM["m"]] = 5.0
    P[PARAM["R_ref"]] = np.diag([1.0, -1.0, -1.0]).ravel(order="F")
    P[PARAM.index("ko")], P[PARAM.index("do")], P[PARAM.index("mo")] = 150.0, 17.0, 0.5
    P[PARAM.index("dn")] = 2.0
    P[PARAM["tau_max"]] = robot.tau_max
    P[PARAM.index("ctrl_on")] = 1.0
    P[PARAM["direction"]] = (0, 0, -1)
    P[PARAM.index("dv")] = 1e-3
    P[PARAM["top"]] = 11.0
    P[PARAM["bot"]] = 11.0
    return P


def test_one_step_is_semi_implicit_euler_with_pinocchio_aba(robot):
    step = build_step(robot.chain(), 1)
    P = _params(robot)
    P[PARAM.index("ctrl_on")] = 0.0  # zero torque: the free robot
    x = np.zeros(STATE.size)
    x[STATE["q"]] = (0.1, 0.5, -0.2, -1.2, 0.3, 0.8, 0.1)
    x[STATE["v"]] = (0.2, -0.1, 0.3, 0.1, -0.2, 0.4, 0.5)
    x_next, _ = step(x, np.zeros(INPUT.size), P, 0.002)
    q, v = x[STATE["q"]], x[STATE["v"]]
    a = pin.aba(robot.model, robot.data, q, v, np.zeros(7))
    v1 = v + 0.002 * a
    np.testing.assert_allclose(np.array(x_next).ravel()[:14], np.r_[q + 0.002 * v1, v1], atol=1e-13)


def test_controller_realises_the_commanded_task_acceleration(robot):
    """Computed torque: J qdd + Jdot qd equals a* = pdd_r + M^-1 (D edot + K e - f) exactly."""
    step = build_step(robot.chain(), 1)
    P = _params(robot)
    x = np.zeros(STATE.size)
    x[STATE["q"]] = (0.0, 0.6, 0.0, -1.6, 0.0, 0.9, 0.0)
    x[STATE["v"]] = (0.05, -0.02, 0.03, 0.01, -0.02, 0.04, 0.05)
    u = np.zeros(INPUT.size)
    pose = robot.tool_pose(x[STATE["q"]])
    u[INPUT["p_ref"]] = pose.translation + (0.002, -0.001, 0.003)
    u[INPUT["k"]] = (1000.0, 2000.0, 3000.0)
    u[INPUT["d"]] = (100.0, 150.0, 200.0)
    _, y = step(x, u, P, 0.002)
    tau = np.array(y).ravel()[OUTPUT["tau"]]
    m, d = robot.model, robot.data
    q, v = x[STATE["q"]], x[STATE["v"]]
    qdd = pin.aba(m, d, q, v, tau)
    pin.forwardKinematics(m, d, q, v, qdd)
    pin.updateFramePlacements(m, d)
    acc = pin.getFrameClassicalAcceleration(m, d, robot.frame_id, pin.LOCAL_WORLD_ALIGNED).linear
    vel = pin.getFrameVelocity(m, d, robot.frame_id, pin.LOCAL_WORLD_ALIGNED).linear
    e = u[INPUT["p_ref"]] - pose.translation
    expected = (u[INPUT["d"]] * (0 - vel) + u[INPUT["k"]] * e) / 5.0
    np.testing.assert_allclose(acc, expected, rtol=1e-9, atol=1e-9)


def test_compiled_step_equals_casadi_vm(robot):
    step = build_step(robot.chain(), 2)
    c_step, vm_step = CompiledStep(step, compile=True), CompiledStep(step, compile=False)
    if c_step.backend != "c":
        pytest.skip("no C compiler")
    P = _params(robot)
    N = 300
    U = np.zeros((N, INPUT.size))
    x0 = np.zeros(STATE.size)
    x0[STATE["q"]] = (0.0, 0.6, 0.0, -1.6, 0.0, 0.9, 0.0)
    U[:, INPUT["p_ref"]] = robot.tool_pose(x0[STATE["q"]]).translation + (0.0, 0.0, 0.01)
    U[:, INPUT["k"]] = 1000.0
    U[:, INPUT["d"]] = 2 * np.sqrt(5000.0)
    out = []
    for cs in (c_step, vm_step):
        X, Y = np.zeros((N + 1, STATE.size)), np.zeros((N, OUTPUT.size))
        cs.run(x0, P, 0.002, U, X, Y)
        out.append((X, Y))
    np.testing.assert_allclose(out[0][0], out[1][0], atol=1e-12)
    np.testing.assert_allclose(out[0][1], out[1][1], atol=1e-9)
    # per-period calls give the chunked result, on both backends
    for cs in (c_step, vm_step):
        X2, Y2 = np.zeros((N + 1, STATE.size)), np.zeros((N, OUTPUT.size))
        X2[0] = x0
        cs.bind(X2, U, Y2, P, np.array([0.002]))
        for n in range(N):
            cs.advance(n)
        np.testing.assert_allclose(X2, out[0][0], atol=1e-12)
        np.testing.assert_allclose(Y2, out[0][1], atol=1e-9)


# ------------------------------------------------------------------- phantom
LAY = {"top": [0.0, 0.004], "bot": [0.004, 10.0], "k": [2500.0, 800.0], "fp": [3.0, 1.0],
       "fc": [0.8, 0.3], "c": [30.0, 10.0]}


@pytest.fixture(scope="module")
def needle_fn():
    s, sd = ca.SX.sym("s"), ca.SX.sym("sd")
    st = ca.SX.sym("st", 3)
    lay = {k: [float(v) for v in vals] for k, vals in LAY.items()}
    F, nxt = needle(s, sd, st, lay, 1e-3)
    return ca.Function("needle", [s, sd, st], [F, nxt])


def _ev(fn, s, sd, st):
    F, nxt = fn(s, sd, st)
    return float(F), np.array(nxt).ravel()


def test_needle_elastic_then_puncture_then_cutting(needle_fn):
    # outside: no force
    assert _ev(needle_fn, -0.001, 0.005, [0, 0, 0])[0] == 0.0
    # pushing the skin: elastic k (s - 0), no friction (nothing inserted)
    F, st = _ev(needle_fn, 0.001, 0.005, [0, 0, 0])
    assert F == pytest.approx(2.5) and st.tolist() == [0, 0, 0]
    # past the threshold (2500 N/m x 1.21 mm > 3 N): punctured, the force drops to cutting
    # (+ friction of the 1.2 mm inserted)
    F, st = _ev(needle_fn, 0.00121, 0.005, [0, 0, 0])
    assert st.tolist() == pytest.approx([0.00121, 1, 0])
    fric = 30.0 * 0.00121 * 0.005 / np.hypot(0.005, 1e-3)
    assert F == pytest.approx(0.8 + fric)
    # cutting stops when retracting; friction opposes the motion
    F, st = _ev(needle_fn, 0.0011, -0.005, [0.0012, 1, 0])
    assert F == pytest.approx(-30.0 * 0.0011 * 0.005 / np.hypot(0.005, 1e-3))
    # reaching the bottom of the skin loads the fat's surface (elastic again)
    F, st = _ev(needle_fn, 0.0041, 0.005, [0.0039, 1, 0])
    assert st.tolist() == pytest.approx([0.004, 0, 1])
    assert F == pytest.approx(800.0 * 0.0001 + 30.0 * 0.004 * 0.005 / np.hypot(0.005, 1e-3))


def test_needle_force_is_dissipative_except_the_elastic_part(needle_fn):
    rng = np.random.default_rng(3)
    for _ in range(200):
        s = rng.uniform(-0.002, 0.03)
        sd = rng.uniform(-0.01, 0.01)
        mode = float(rng.integers(0, 2))
        layer = float(rng.integers(0, 2))
        s_cut = s + rng.uniform(0, 0.002) if mode else (0.0 if layer == 0 else 0.004)
        F, st = _ev(needle_fn, s, sd, [s_cut, mode, layer])
        if st[1] > 0.5:  # cutting/friction only: F sd >= 0
            assert F * sd >= -1e-15


def test_wall_is_unilateral():
    s, sd = ca.SX.sym("s"), ca.SX.sym("sd")
    f = ca.Function("w", [s, sd], [wall(s, sd, 1e4, 50.0)])
    assert float(f(-0.001, -0.1)) == 0.0
    assert float(f(0.001, 0.0)) == pytest.approx(10.0)
    assert float(f(0.001, -1.0)) == 0.0  # the damper never pulls
