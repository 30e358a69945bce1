"""A problem turned into what the 500 Hz loop needs: reference, parameters, initial state,
and the desired level seen by an online filter (depth-triggered) or by the designer (scheduled).

Reference (``trajectory.waypoints``): the depth s_r(t) [m] along the environment direction u,
from the surface point, is a minimum-jerk (quintic, rest-to-rest) interpolation between
consecutive waypoints and held outside them; p_r = p_surface + s_r u, with a constant
orientation whose tool z axis is u (the needle points along the insertion direction).

Depth-triggered desired stiffness (what an online filter sees at t_n, :meth:`Scenario.level`):
``desired_outside`` until the skin is punctured; once layer i is punctured, layer i's
``desired_stiffness``; from the start of the first extracting segment of the reference on,
``desired_extraction``. The damping follows each axis's ``damping_ratio``:
d = 2 zeta sqrt(k m).

Time-scheduled version (:func:`scheduled_breakpoints`, what the offline designer needs and what
the problem's ``axes`` hold): the same levels at the times the reference is predicted to puncture
each layer (a quasi-static series-spring estimate, see the function), and at the extraction start.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np

from ..errors import InputError
from ..problem import Problem
from ..simspec import EnvironmentSpec, RobotSpec, SimulationSpec, TrajectorySpec
from .reference import extraction_start, min_jerk, reference_orientation, reference_path
from .robot import MAX_LAYERS, PARAM, STATE, RobotModel, load_robot, solve_ik
from .tissue import LAST_BOTTOM, LayerParams, layer_bounds

TRANSLATION = ("x", "y", "z")


def resolve_urdf(path: str) -> Path:
    """A URDF path relative to the working directory, else to the repository root."""
    p = Path(path)
    if p.is_file():
        return p
    repo = Path(__file__).resolve().parents[2] / path
    if repo.is_file():
        return repo
    raise InputError("robot.urdf", path, "file not found (relative to the working directory or the repository)")


@dataclass
class Scenario:
    """Everything constant of one simulation run.

    Attributes
    ----------
    t : ndarray (N + 1,)
        Control grid [s].
    p_ref, v_ref, a_ref : ndarray (N + 1, 3)
        Reference [m, m/s, m/s^2].
    x0 : ndarray (STATE.size,)
        Initial state (q [rad], qd = 0, phantom state (0, 0, 0)).
    params : ndarray (PARAM.size,)
    masses : ndarray (3,)
        Translation masses m_x, m_y, m_z [kg].
    """

    problem: Problem
    robot: RobotModel
    env: EnvironmentSpec
    sim: SimulationSpec
    t: np.ndarray
    depth_ref: np.ndarray
    p_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    R_ref: np.ndarray
    x0: np.ndarray
    params: np.ndarray
    masses: np.ndarray
    layers: List[LayerParams]
    t_extract: Optional[float]

    @property
    def dt(self) -> float:
        return self.problem.dt

    @property
    def depth_triggered_possible(self) -> bool:
        return self.env.type == "needle"

    def levels(self) -> Tuple[float, List[float], float]:
        """(outside, per-layer, extraction) desired stiffness [N/m] of the depth trigger."""
        k0 = float(self.problem.desired_axis("z").k[0])
        out = self.env.desired_outside_n_per_m if self.env.desired_outside_n_per_m is not None else k0
        per = [lay.desired_stiffness_n_per_m if lay.desired_stiffness_n_per_m is not None else out
               for lay in self.env.layers]
        ext = self.env.desired_extraction_n_per_m if self.env.desired_extraction_n_per_m is not None else out
        return out, per, ext


def _load_robot(rob: RobotSpec) -> RobotModel:
    urdf = resolve_urdf(rob.urdf)
    try:
        return load_robot(urdf, rob.tool_frame, rob.tool_offset_m)
    except ValueError as exc:
        raise InputError("robot", str(urdf), str(exc)) from None


def reference_rotation(problem: Problem, robot: Optional[RobotModel] = None) -> np.ndarray:
    """The constant reference orientation R_ref, shape (3, 3), of a problem.

    Tool z axis along ``environment.direction``; x axis the tool x axis of the robot's seed
    pose ``robot.q_seed_rad`` made orthogonal to it (:func:`~vicopt.sim.reference.reference_orientation`).
    Needs one forward-kinematics call: ``robot`` (a loaded model) or the problem's robot section
    loaded here (Pinocchio). No inverse kinematics, so the start need not be reachable.
    """
    rob = problem.robot or RobotSpec()
    env = problem.environment or EnvironmentSpec()
    robot = robot if robot is not None else _load_robot(rob)
    q_seed = np.asarray(rob.q_seed_rad, float)
    return reference_orientation(np.asarray(env.direction, float), robot.tool_pose(q_seed).rotation[:, 0])


def build_scenario(problem: Problem, substeps: Optional[int] = None) -> Scenario:
    """Validate the problem for simulation and build its :class:`Scenario`.

    Raises
    ------
    InputError
        Missing translation axes, rotation axes, unreachable start, too many layers.
    """
    names = problem.axis_names
    if any(a not in TRANSLATION for a in names) or len(names) != 3:
        raise InputError("axes", ",".join(names), "vicopt simulate needs exactly the translational axes "
                         "x, y, z (rotation has the constant impedance of the simulation section)")
    rob = problem.robot or RobotSpec()
    env = problem.environment or EnvironmentSpec()
    traj = problem.trajectory or TrajectorySpec()
    sim = problem.simulation or SimulationSpec()
    if len(env.layers) > MAX_LAYERS:
        raise InputError("environment.layers", len(env.layers), f"at most {MAX_LAYERS} layers")
    robot = _load_robot(rob)
    if not sim.gravity:
        robot.model.gravity.linear = np.zeros(3)
    if rob.armature_kg_m2 is not None:
        robot.model.armature = np.asarray(rob.armature_kg_m2, float)
        robot.data = robot.model.createData()
    t = problem.times()
    u = np.asarray(env.direction, float)
    surface = np.asarray(env.surface_point_m, float)
    s, p_ref, v_ref, a_ref = reference_path(problem)
    q_seed = np.asarray(rob.q_seed_rad, float)
    R_ref = reference_rotation(problem, robot)
    start = p_ref[0] + np.asarray(traj.initial_error_m, float)
    try:
        q0 = solve_ik(robot, start, R_ref, q_seed)
    except ValueError as exc:
        raise InputError("trajectory", start.round(4).tolist(), str(exc)) from None
    x0 = np.zeros(STATE.size)
    x0[STATE["q"]] = q0
    masses = np.array([problem.axes[a].mass for a in TRANSLATION])
    layers = [LayerParams(lay.name, lay.thickness_m, lay.stiffness_n_per_m, lay.puncture_force_n, lay.cutting_force_n,
                          lay.friction_n_per_m) for lay in env.layers]
    P = np.zeros(PARAM.size)
    P[PARAM["gravity"]] = robot.model.gravity.linear
    P[PARAM["m"]] = masses
    P[PARAM["R_ref"]] = R_ref.ravel(order="F")  # column-major, as casadi reshape reads it
    ko, mo = sim.rotation_stiffness_n_m_per_rad, sim.rotation_inertia_kg_m2
    P[PARAM.index("ko")] = ko
    P[PARAM.index("mo")] = mo
    P[PARAM.index("do")] = 2.0 * sim.rotation_damping_ratio * np.sqrt(ko * mo)
    P[PARAM.index("dn")] = sim.null_damping_n_m_s_per_rad
    P[PARAM.index("kn")] = sim.null_stiffness_n_m_per_rad
    P[PARAM["q_post"]] = q0
    P[PARAM["tau_max"]] = robot.tau_max
    P[PARAM.index("ctrl_on")] = 1.0
    P[PARAM.index("sel_wall")] = 1.0 if env.type == "wall" else 0.0
    P[PARAM.index("sel_needle")] = 1.0 if env.type == "needle" else 0.0
    P[PARAM["surface"]] = surface
    P[PARAM["direction"]] = u
    P[PARAM.index("wall_k")] = env.wall_stiffness_n_per_m
    P[PARAM.index("wall_b")] = env.wall_damping_n_s_per_m
    P[PARAM.index("dv")] = env.velocity_scale_m_s
    P[PARAM.index("payload")] = rob.payload_kg
    top = np.full(MAX_LAYERS, LAST_BOTTOM + 1.0)
    bot = np.full(MAX_LAYERS, LAST_BOTTOM + 1.0)
    for i, (a, b) in enumerate(layer_bounds(layers)):
        top[i], bot[i] = a, b
    P[PARAM["top"]], P[PARAM["bot"]] = top, bot
    for key, attr in (("kt", "stiffness"), ("fp", "puncture_force"), ("fc", "cutting_force"), ("c", "friction")):
        vals = np.zeros(MAX_LAYERS)
        vals[:len(layers)] = [getattr(lay, attr) for lay in layers]
        P[PARAM[key]] = vals
    if substeps is not None:
        sim = sim.model_copy(update={"substeps": int(substeps)})
    return Scenario(problem, robot, env, sim, t, s, p_ref, v_ref, a_ref, R_ref, x0, P, masses, layers,
                    extraction_start(traj.waypoints))


def depth_level(sc: Scenario, mode: float, layer: float, t: float, levels) -> float:
    """Depth-triggered desired stiffness [N/m] at one sample (see the module docstring).

    Parameters
    ----------
    sc : Scenario
        Its extraction start [s] is read.
    mode : float
        Needle mode of the state: > 0.5 while cutting a layer.
    layer : float
        Index of the current layer (state value).
    t : float
        Time [s].
    levels : tuple
        (outside, per-layer list, extraction) stiffness [N/m], as :meth:`Scenario.levels`.

    Returns
    -------
    float
    """
    out, per, ext = levels
    if sc.t_extract is not None and t >= sc.t_extract:
        return ext
    if mode > 0.5:
        return per[int(layer)]
    if layer > 0.5:
        return per[int(layer) - 1]
    return out


def scheduled_breakpoints(problem: Problem) -> List[Tuple[float, float]]:
    """Predicted time-scheduled stiffness breakpoints (t [s], k [N/m]) of a needle problem.

    Puncture of layer i is predicted, on a 1 ms grid, at the first time the quasi-static force of
    the robot (impedance k_r, d_r of the level before the puncture, z axis) in series with the
    layer's spring k_i reaches Fp_i plus the shaft friction of the layers above:

        F = [k_r (s_r - top_i) + d_r sdot_r k_i / (k_r + k_i) - F_fric] k_i / (k_r + k_i)

    (the tip advances at sdot_r k_r / (k_r + k_i) while the surface is pushed in, so the
    impedance's damper carries d_r times the rest of the reference speed). The extraction level
    starts at the extraction start.
    """
    env = problem.environment
    traj = problem.trajectory
    if env is None or env.type != "needle" or traj is None:
        raise InputError("environment.type", None if env is None else env.type, "needs a needle problem")
    t = np.arange(0.0, problem.duration_s + 1e-12, 1e-3)
    s, sd, _ = min_jerk(traj.waypoints, t)
    t_ext = extraction_start(traj.waypoints)
    ax = problem.axes["z"]
    k_prev = float(env.desired_outside_n_per_m if env.desired_outside_n_per_m is not None
                   else problem.desired_axis("z").k[0])
    bps = [(0.0, k_prev)]
    top, fric = 0.0, 0.0
    for lay in env.layers:
        d_prev = 2.0 * (ax.damping_ratio or 0.0) * np.sqrt(k_prev * ax.mass)
        ki = lay.stiffness_n_per_m
        ratio = ki / (k_prev + ki)
        force = (k_prev * (s - top) + d_prev * sd * ratio - fric) * ratio
        ok = (s > top) & (force >= lay.puncture_force_n)
        if t_ext is not None:
            ok &= t < t_ext
        hit = np.nonzero(ok)[0]
        if len(hit) == 0:
            break
        k_new = lay.desired_stiffness_n_per_m if lay.desired_stiffness_n_per_m is not None else k_prev
        bps.append((round(float(t[hit[0]]), 3), float(k_new)))
        k_prev = float(k_new)
        fric += lay.friction_n_per_m * lay.thickness_m
        top += lay.thickness_m
    if t_ext is not None:
        ext = env.desired_extraction_n_per_m if env.desired_extraction_n_per_m is not None else k_prev
        bps.append((round(t_ext, 3), float(ext)))
    return bps
