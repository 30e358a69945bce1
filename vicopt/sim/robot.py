"""The simulated robot: Pinocchio model, initial configuration, and the closed-loop step.

One control period Delta t (2 ms at 500 Hz) is one call of the step function built by
:func:`build_step`:

1. at t_n: kinematics, H, h, J, drift at (q_n, qd_n); the environment state update and the
   force f(t_n) (this is the "measured" wrench, as a force-torque sensor sampled at t_n);
   the impedance torque (:mod:`.controller`), saturated at the datasheet limits;
2. the torque is held (zero-order hold) over the period, and the robot with the environment is
   integrated with S sub-steps of semi-implicit (symplectic) Euler, h = Delta t / S:
   qdd = H^-1 (tau - h(q, qd) - J^T f_env(q, qd)); qd += h qdd; q += h qd.
   The first sub-step reuses the evaluation of step 1 (kinematics, H, h, J, f; the plant's
   Cholesky factor is taken of H plus the payload term), further sub-steps evaluate the dynamics
   and the environment anew. With ``hold="impedance"`` (:data:`HOLDS`) only (k_n, d_n) are held:
   every sub-step also evaluates the impedance law anew (the loop the sampled certificate covers).

Why symplectic Euler: it conserves the energy of the free undamped robot up to a bounded O(h)
oscillation (no drift; ``tests/test_sim_robot.py``), costs one dynamics evaluation per sub-step,
and is stable for the environment's stiffest modes when omega h < 2 (wall or tissue spring of
stiffness k_w against the tool's apparent mass Lambda: omega = sqrt(k_w / Lambda)) and for the
friction law when (c l / dv) h / Lambda < 2. With the default S = 2 (h = 1 ms): the 4000 N/m
translational impedance (omega = 28 rad/s), tissue springs of a few kN/m and walls up to about
1e5 N/m (omega ~ 300 rad/s for Lambda ~ 1 kg) stay well inside this bound.

Model error (``robot.payload_kg``, parameter ``payload`` [kg]): a point mass at the tool point
that the plant carries and the controller's model does not know. The plant's mass matrix and
bias torques are H + m_p J_v^T J_v and h + m_p J_v^T (Jdot_v qd - g) (J_v the tool point's
linear Jacobian, g the gravity vector); the controller keeps H, h of the URDF. The force sensor
measures the environment's force on the tip only (the payload sits on the robot side of the
sensor), so the payload's weight and inertia act on the impedance as an unmeasured force. It is a
runtime parameter, so one compiled library serves every payload.

Besides the outputs at t_n the step returns the tool point's position and velocity at t_n+1
(``p_next``, ``v_next``, from x_next), so that a state-dependent stepper in the loop (the energy
tank) can read the error at t_n+1 before the next call without any kinematics in Python.

Supply over the period, at the sub-steps (``work_v``, ``work_e``, per translation axis): the
integrator holds the environment force f_i (robot on environment, evaluated at the start of
sub-step i) constant over each sub-step, so the supply of the port is integrated with the same
rule, exactly for the simulated trajectory:

    work_v = int e' f dt = sum_i f_i (e_{i+1} - e_i)              [J]
    work_e = int e f dt  = sum_i f_i h (e_i + e_{i+1}) / 2         [N m s]

with e_i = p_r(t_n + i h) - p(q_i) the tool-point error at the sub-step boundaries (forward
kinematics of the integrated q_i; p_r(t_n + s) = p_r + v_r s + a_r s^2 / 2 from the reference
inputs at t_n). The e' part is exact for a force held on each sub-step (the displacement of the
tool is its kinematics, whatever the velocity did inside the sub-step); the e part is exact for a
tool moving linearly in each sub-step, as symplectic Euler's position update moves it. The supply
of a storage with port r = e' + (b/m) e and b held over the period is work_v + (b_n/m) work_e
(:func:`vicopt.sim.report.storage_series`), so the balance at the samples no longer depends on
how the force varied inside a period (a trapezoidal rule on the samples does).

State, input, parameter and output vectors have the named layouts below (:class:`Layout`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Sequence, Tuple

import numpy as np

from ..simspec import MAX_LAYERS  # tissue layers the compiled step supports (unused ones are never reached)


class Layout:
    """Named slices of a flat vector.

    Parameters
    ----------
    fields : sequence of (name, size)
    """

    def __init__(self, fields: Sequence[Tuple[str, int]]):
        self.slices: Dict[str, slice] = {}
        i = 0
        for name, size in fields:
            self.slices[name] = slice(i, i + size)
            i += size
        self.size = i

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def index(self, name: str) -> int:
        """Index of a size-1 field."""
        return self.slices[name].start


NV = 7
STATE = Layout([("q", NV), ("v", NV), ("s_cut", 1), ("mode", 1), ("layer", 1)])
INPUT = Layout([("p_ref", 3), ("v_ref", 3), ("a_ref", 3), ("k", 3), ("d", 3)])
PARAM = Layout([("gravity", 3), ("m", 3), ("R_ref", 9), ("ko", 1), ("do", 1), ("mo", 1), ("dn", 1), ("kn", 1),
                ("q_post", NV), ("tau_max", NV), ("ctrl_on", 1), ("sel_wall", 1), ("sel_needle", 1),
                ("surface", 3), ("direction", 3), ("wall_k", 1), ("wall_b", 1), ("dv", 1),
                ("top", MAX_LAYERS), ("bot", MAX_LAYERS), ("kt", MAX_LAYERS), ("fp", MAX_LAYERS),
                ("fc", MAX_LAYERS), ("c", MAX_LAYERS), ("payload", 1)])
OUTPUT = Layout([("p", 3), ("v", 3), ("f", 6), ("tau", NV), ("n_sat", 1), ("depth", 1), ("e_rot", 3),
                 ("p_next", 3), ("v_next", 3), ("work_v", 3), ("work_e", 3)])


@dataclass
class RobotModel:
    """A Pinocchio model with its tool frame (model/data split as in Pinocchio).

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    frame_id : int
        Tool frame id (with the tool point offset added as frame ``vicopt_tool``).
    tau_max : ndarray (7,)
        Torque limits [N m] (URDF ``effort``, KUKA datasheet).
    """

    model: object
    data: object
    frame_id: int
    tool_offset: np.ndarray
    tau_max: np.ndarray

    def chain(self):
        """The :class:`~vicopt.sim.dynamics.ChainModel` of this robot for code generation."""
        from .dynamics import chain_from_pinocchio

        return chain_from_pinocchio(self.model, self.frame_id)

    def tool_pose(self, q: np.ndarray):
        """World pose (pinocchio.SE3) of the tool point at q."""
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.frame_id]

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic plus gravitational potential energy [J] (Pinocchio)."""
        import pinocchio as pin

        return float(pin.computeKineticEnergy(self.model, self.data, q, v)
                     + pin.computePotentialEnergy(self.model, self.data, q))


def load_robot(urdf: str | Path, frame: str, tool_offset: Sequence[float]) -> RobotModel:
    """Load a URDF with Pinocchio and add the tool point frame ``vicopt_tool``.

    Parameters
    ----------
    urdf : str or Path
        The robot description.
    frame : str
        The frame the tool is attached to (e.g. the flange).
    tool_offset : sequence of 3 float
        Tool point in that frame [m].

    Returns
    -------
    RobotModel

    Raises
    ------
    ValueError
        Unknown frame, or a model that is not a fixed-base chain of 7 revolute joints.
    """
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    if model.nv != NV:
        raise ValueError(f"the robot has {model.nv} joints; the simulation needs {NV}")
    if not model.existFrame(frame):
        raise ValueError(f"no frame {frame!r} in {urdf}")
    fid = model.getFrameId(frame)
    parent = model.frames[fid]
    offset = np.asarray(tool_offset, float)
    placement = parent.placement * pin.SE3(np.eye(3), offset)
    tool = pin.Frame("vicopt_tool", parent.parentJoint, fid, placement, pin.FrameType.OP_FRAME)
    tid = model.addFrame(tool)
    data = model.createData()
    return RobotModel(model, data, tid, offset, np.array(model.effortLimit, dtype=float))


def solve_ik(robot: RobotModel, p_target: np.ndarray, R_target: np.ndarray, q_seed: np.ndarray,
             iters: int = 400, tol: float = 1e-10) -> np.ndarray:
    """Joint positions placing the tool point at ``p_target`` with orientation ``R_target``.

    Damped least squares on the SE(3) log error (Pinocchio), within the joint limits.

    Parameters
    ----------
    robot : RobotModel
        The model with its tool frame.
    p_target : ndarray, shape (3,)
        Tool point position [m], base frame.
    R_target : ndarray, shape (3, 3)
        Tool orientation, base frame.
    q_seed : ndarray, shape (7,)
        Initial joint positions [rad].
    iters : int, optional
        Maximum iterations.
    tol : float, optional
        Norm of the SE(3) log error [m, rad] at which it stops.

    Returns
    -------
    ndarray, shape (7,)
        Joint positions [rad].

    Raises
    ------
    ValueError
        No convergence (target out of reach).
    """
    import pinocchio as pin

    m, d = robot.model, robot.data
    target = pin.SE3(R_target, p_target)
    q = np.array(q_seed, dtype=float)
    for _ in range(iters):
        pin.framesForwardKinematics(m, d, q)
        err = pin.log6(d.oMf[robot.frame_id].actInv(target)).vector
        if np.linalg.norm(err) < tol:
            return q
        J = pin.computeFrameJacobian(m, d, q, robot.frame_id, pin.LOCAL)
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-8 * np.eye(6), err)
        q = np.clip(pin.integrate(m, q, dq), m.lowerPositionLimit, m.upperPositionLimit)
    raise ValueError(f"inverse kinematics did not converge for the tool at {np.round(p_target, 4).tolist()} m")


#: What the controller holds over a control period (``vicopt simulate --hold``): ``torque``, the
#: joint torque computed at t_n (a real sampled-data controller); ``impedance``, only the gains
#: (k_n, d_n), with the whole impedance law re-evaluated at every integration sub-step (the model
#: the sampled certificate covers, docs/simulation.md "Held torque, held impedance").
HOLDS = ("torque", "impedance")


def build_step(chain_model, substeps: int, hold: str = "torque"):
    """The closed-loop step as a CasADi Function ``vic_step(x, u, p) -> (x_next, y)``.

    Parameters
    ----------
    chain_model : ChainModel
    substeps : int
        S >= 1 semi-implicit Euler sub-steps per control period.
    hold : {"torque", "impedance"}
        ``torque``: the torque of t_n is held over the period (zero-order hold). ``impedance``:
        the impedance law (:func:`~vicopt.sim.controller.impedance_torque`: the feedback
        k_n e + d_n edot with the period's k_n, d_n, the measured force f, the model terms and
        the null space) is evaluated again at the start of every sub-step, at the integrated
        state, the sub-step's force f_i and the reference p_r(t_n + s h) of the period's
        second-order Taylor form; saturated like the first. The outputs (torque, ``n_sat``)
        stay those of t_n.

    Returns
    -------
    casadi.Function
        Inputs ``x`` (STATE at t_n), ``u`` (INPUT: reference and impedance k_n, d_n), ``p``
        (PARAM), ``dt`` (the control period Delta t [s]); outputs ``x_next`` (STATE at t_n+1),
        ``y`` (OUTPUT, evaluated at t_n).
    """
    import casadi as ca

    from .controller import impedance_torque
    from .dynamics import chain, cholesky_apply, cholesky_factor

    if hold not in HOLDS:
        raise ValueError(f"hold must be one of {', '.join(HOLDS)}, not {hold!r}")

    if hold == "impedance":
        return _build_step_held_impedance(chain_model, substeps)
    x = ca.SX.sym("x", STATE.size)
    u = ca.SX.sym("u", INPUT.size)
    p = ca.SX.sym("p", PARAM.size)
    dt = ca.SX.sym("dt")
    P = {name: p[sl] for name, sl in PARAM.slices.items()}
    environment = _environment(P)

    q, v, env = x[STATE["q"]], x[STATE["v"]], x[STATE.index("s_cut"):STATE.size]
    st = chain(chain_model, q, v, P["gravity"])
    L_H = cholesky_factor(st.H)
    f6, depth, env = environment(st, env)
    ref, gains = _ref_and_gains(u, P)
    tau_cmd, e_rot = impedance_torque(st, q, v, ref, gains, f6, L_H)
    tau_cmd = P["ctrl_on"] * tau_cmd
    tau = ca.fmin(ca.fmax(tau_cmd, -P["tau_max"]), P["tau_max"])
    n_sat = 0
    for i in range(NV):
        n_sat = n_sat + ca.if_else(ca.fabs(tau_cmd[i]) > P["tau_max"][i], 1, 0)

    h = dt / substeps

    def p_ref_at(s_time):
        """Reference position at t_n + s_time (second-order Taylor from the inputs at t_n)."""
        return ref["p"] + ref["v"] * s_time + 0.5 * ref["a"] * s_time**2

    qi, vi, sti, fi, envi = q, v, st, f6, env
    e_i = ref["p"] - st.tool_p
    work_v = ca.SX.zeros(3)
    work_e = ca.SX.zeros(3)
    st_next = None
    for s in range(substeps):
        if s > 0:
            sti = st_next
            fi, _, envi = environment(sti, envi)
        Li, hi = _plant(sti, P)
        qdd = cholesky_apply(Li, tau - hi - ca.mtimes(sti.J.T, fi))
        vi = vi + h * qdd
        qi = qi + h * vi
        st_next = chain(chain_model, qi, vi, P["gravity"])
        e_next = p_ref_at((s + 1) * h) - st_next.tool_p
        work_v = work_v + fi[0:3] * (e_next - e_i)
        work_e = work_e + fi[0:3] * (0.5 * h) * (e_i + e_next)
        e_i = e_next
    x_next = ca.vertcat(qi, vi, envi)
    y = ca.vertcat(st.tool_p, st.tool_v[0:3], f6, tau, n_sat, depth, e_rot, st_next.tool_p, st_next.tool_v[0:3],
                   work_v, work_e)
    return ca.Function("vic_step", [x, u, p, dt], [x_next, y], ["x", "u", "p", "dt"], ["x_next", "y"])


def _environment(P):
    """The environment law on the parameters P: (state, phantom state) -> (wrench f6 of the robot on
    the environment [N, N m], depth [m], next phantom state)."""
    import casadi as ca

    from .tissue import needle, wall

    # phantom layers as the tissue module names them (k: pre-puncture stiffness "kt" here)
    lay = {name: [P[key][i] for i in range(MAX_LAYERS)]
           for name, key in (("top", "top"), ("bot", "bot"), ("k", "kt"), ("fp", "fp"), ("fc", "fc"), ("c", "c"))}
    udir = P["direction"]

    def environment(st, env):
        depth = ca.dot(st.tool_p - P["surface"], udir)
        rate = ca.dot(st.tool_v[0:3], udir)
        f_needle, env_next = needle(depth, rate, env, lay, P["dv"])
        force = P["sel_wall"] * wall(depth, rate, P["wall_k"], P["wall_b"]) + P["sel_needle"] * f_needle
        f6 = ca.vertcat(force * udir, ca.SX.zeros(3))
        return f6, depth, env_next

    return environment


def _ref_and_gains(u, P):
    """The reference (position, velocity, acceleration at t_n, orientation) and the gains of a period."""
    import casadi as ca

    ref = {"p": u[INPUT["p_ref"]], "v": u[INPUT["v_ref"]], "a": u[INPUT["a_ref"]],
           "R": ca.reshape(P["R_ref"], 3, 3)}
    gains = {"m": P["m"], "k": u[INPUT["k"]], "d": u[INPUT["d"]], "ko": P["ko"], "do": P["do"],
             "mo": P["mo"], "dn": P["dn"], "kn": P["kn"], "q_post": P["q_post"]}
    return ref, gains


def _plant(sti, P):
    """Plant mass matrix factor and bias torques: the model's plus the payload point mass."""
    import casadi as ca

    from .dynamics import cholesky_factor

    mp = P["payload"]
    Jv = sti.J[0:3, :]
    H_p = sti.H + mp * ca.mtimes(Jv.T, Jv)
    h_p = sti.h + mp * ca.mtimes(Jv.T, sti.drift[0:3] - P["gravity"])
    return cholesky_factor(H_p), h_p


def _build_step_held_impedance(chain_model, substeps: int):
    """:func:`build_step` with ``hold="impedance"``: the same period, with the sub-steps as one SX
    Function (``vic_substep``) applied ``substeps`` times by CasADi ``mapaccum`` inside an MX
    Function, so that the generated C has a loop over the sub-steps and its size (and compile time)
    does not grow with S. Each sub-step evaluates, at its start: the kinematics and dynamics, the
    environment (force f_i and the phantom state), the impedance law with the period's k_n, d_n at
    the reference p_r(t_n + s) and f_i, saturated; then one semi-implicit Euler step and the
    supply (``work_v``, ``work_e``) exactly as the torque-hold step does. The first sub-step's
    torque is the one of t_n, so with one sub-step the two holds are the same period.
    """
    import casadi as ca

    from .controller import impedance_torque
    from .dynamics import chain, cholesky_apply, cholesky_factor

    nq, nenv = NV, STATE.size - 2 * NV
    nz = 2 * nq + nenv + 3 + 3 + 3 + 1       # q, v, env, e_i, work_v, work_e, s (time into the period)
    nc = INPUT.size + PARAM.size + 1          # u, p, dt
    z = ca.SX.sym("z", nz)
    c = ca.SX.sym("c", nc)
    u, p, dt = c[0:INPUT.size], c[INPUT.size:INPUT.size + PARAM.size], c[nc - 1]
    P = {name: p[sl] for name, sl in PARAM.slices.items()}
    environment = _environment(P)
    ref, gains = _ref_and_gains(u, P)
    h = dt / substeps
    o = 0
    qi, vi = z[o:o + nq], z[o + nq:o + 2 * nq]
    o = 2 * nq
    envi = z[o:o + nenv]
    o += nenv
    e_i, work_v, work_e, s_time = z[o:o + 3], z[o + 3:o + 6], z[o + 6:o + 9], z[o + 9]

    def p_ref_at(s):
        return ref["p"] + ref["v"] * s + 0.5 * ref["a"] * s**2

    sti = chain(chain_model, qi, vi, P["gravity"])
    fi, _, env_next = environment(sti, envi)
    ref_i = {"p": p_ref_at(s_time), "v": ref["v"] + ref["a"] * s_time, "a": ref["a"], "R": ref["R"]}
    tau_i, _ = impedance_torque(sti, qi, vi, ref_i, gains, fi, cholesky_factor(sti.H))
    tau_i = ca.fmin(ca.fmax(P["ctrl_on"] * tau_i, -P["tau_max"]), P["tau_max"])
    Li, hi = _plant(sti, P)
    qdd = cholesky_apply(Li, tau_i - hi - ca.mtimes(sti.J.T, fi))
    v_next = vi + h * qdd
    q_next = qi + h * v_next
    st_next = chain(chain_model, q_next, v_next, P["gravity"])
    e_next = p_ref_at(s_time + h) - st_next.tool_p
    z_next = ca.vertcat(q_next, v_next, env_next, e_next, work_v + fi[0:3] * (e_next - e_i),
                        work_e + fi[0:3] * (0.5 * h) * (e_next + e_i), s_time + h)
    sub = ca.Function("vic_substep", [z, c], [z_next])
    loop = sub.mapaccum("vic_substeps", substeps)

    # t_n (sensor, controller, outputs) and the end of the period (tool state at t_n+1), as SX Functions
    x = ca.SX.sym("x", STATE.size)
    q, v, env = x[STATE["q"]], x[STATE["v"]], x[STATE.index("s_cut"):STATE.size]
    st = chain(chain_model, q, v, P["gravity"])
    f6, depth, _ = environment(st, env)
    tau_cmd, e_rot = impedance_torque(st, q, v, ref, gains, f6, cholesky_factor(st.H))
    tau_cmd = P["ctrl_on"] * tau_cmd
    tau = ca.fmin(ca.fmax(tau_cmd, -P["tau_max"]), P["tau_max"])
    n_sat = 0
    for i in range(NV):
        n_sat = n_sat + ca.if_else(ca.fabs(tau_cmd[i]) > P["tau_max"][i], 1, 0)
    z0 = ca.vertcat(q, v, env, ref["p"] - st.tool_p, ca.SX.zeros(6), 0)
    head = ca.Function("vic_head", [x, c], [ca.vertcat(st.tool_p, st.tool_v[0:3], f6, tau, n_sat, depth, e_rot), z0])
    zS = ca.SX.sym("zS", nz)
    st_end = chain(chain_model, zS[0:nq], zS[nq:2 * nq], P["gravity"])
    o = 2 * nq + nenv
    tail = ca.Function("vic_tail", [zS, c], [zS[0:2 * nq + nenv], ca.vertcat(st_end.tool_p, st_end.tool_v[0:3],
                                                                             zS[o + 3:o + 6], zS[o + 6:o + 9])])

    xm, um = ca.MX.sym("x", STATE.size), ca.MX.sym("u", INPUT.size)
    pm, dtm = ca.MX.sym("p", PARAM.size), ca.MX.sym("dt")
    cm = ca.vertcat(um, pm, dtm)
    y0, z0m = head(xm, cm)
    Z = loop(z0m, ca.repmat(cm, 1, substeps))
    x_next, y1 = tail(Z[:, substeps - 1], cm)
    return ca.Function("vic_step", [xm, um, pm, dtm], [x_next, ca.vertcat(y0, y1)], ["x", "u", "p", "dt"],
                       ["x_next", "y"])
