"""The 500 Hz closed loop: a time-scheduled profile, or an online filter in the loop.

Two ways to feed the impedance of the translation axes to the compiled step
(:mod:`.compiled`):

- **time-scheduled** (a :class:`~vicopt.profile.Profile` on the problem grid: a CSV, the raw
  desired profile, a filter run over the scheduled desired profile, the offline designer): the
  whole input array is known in advance, so the loop runs in C in chunks of
  :data:`~vicopt.sim.compiled.CHUNK` periods;
- **depth-triggered** (an online filter, or the raw desired level, in the loop): at every t_n
  Python reads the phantom state of the simulated needle, picks the desired level of the layer
  the tip is in (:func:`~vicopt.sim.scenario.depth_level`), steps the filter
  (``vicopt.filters.make_stepper(problem, axis, method).step(k_des, d_des)``) and calls the
  compiled step once. Axes with the same mass and damping ratio see the same desired levels, so
  they share one filter (the outputs are identical by construction).

In both, sample n of the result holds the state at t_n, the outputs evaluated at t_n (tool
pose, the wrench used by the controller, torque) and the impedance (k_n, d_n) applied over
[t_n, t_n+1).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from ..errors import InputError
from ..profile import AxisProfile, Profile
from ..baselines.tank import TankParams
from .compiled import CompiledStep
from .robot import INPUT, OUTPUT, STATE, build_step
from .scenario import TRANSLATION, Scenario, depth_level


@dataclass
class SimResult:
    """One closed-loop run.

    Attributes
    ----------
    t : ndarray (N + 1,)
        Control grid [s].
    X : ndarray (N + 1, STATE.size)
        State at t_n: q [rad], qd [rad/s], phantom (s_cut [m], mode, layer).
    Y : ndarray (N + 1, OUTPUT.size)
        Outputs at t_n: tool position p [m], velocity [m/s], wrench f (robot on environment)
        [N, N m], saturated torque [N m], number of saturated joints, depth [m], orientation
        error [rad].
    k, d : ndarray (N + 1, 3)
        Stiffness [N/m] and damping [N s/m] applied on x, y, z.
    wall_time_s : float
        Wall-clock time of the loop (filter included when it runs in the loop) [s].
    hold : str
        What the controller held over each period (:data:`~vicopt.sim.robot.HOLDS`).
    """

    method: str
    trigger: str
    t: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    k: np.ndarray
    d: np.ndarray
    p_ref: np.ndarray
    v_ref: np.ndarray
    masses: np.ndarray
    wall_time_s: float
    backend: str
    substeps: int
    meta: Dict[str, object] = field(default_factory=dict)
    hold: str = "torque"

    def out(self, name: str) -> np.ndarray:
        """Output column(s) by :data:`~vicopt.sim.robot.OUTPUT` name."""
        return self.Y[:, OUTPUT[name]]

    def state(self, name: str) -> np.ndarray:
        """State column(s) by :data:`~vicopt.sim.robot.STATE` name, one row per sample."""
        return self.X[:, STATE[name]]

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def real_time_factor(self) -> float:
        return self.duration_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def profile(self) -> Profile:
        """The impedance that was applied, as a Profile (x, y, z)."""
        axes = {a: AxisProfile(k=self.k[:, i].copy(), d=self.d[:, i].copy(), mass=float(self.masses[i]))
                for i, a in enumerate(TRANSLATION)}
        return Profile(t=self.t, axes=axes, meta={"method": self.method, "trigger": self.trigger})


class Simulator:
    """Compiled closed-loop steps of one scenario (one per sub-step count and hold), reused across runs.

    Parameters
    ----------
    scenario : Scenario
    compile : bool
        Generate and compile C (default); False uses CasADi's virtual machine.
    """

    def __init__(self, scenario: Scenario, compile: bool = True):
        self.scenario = scenario
        self._compile = compile
        self._steps: Dict[tuple, CompiledStep] = {}
        self.setup_time_s = 0.0

    def compiled(self, substeps: int, hold: str = "torque") -> CompiledStep:
        """The compiled step with ``substeps`` sub-steps per period and ``hold`` (torque or impedance,
        :func:`~vicopt.sim.robot.build_step`), built on first use and kept (its build time is added to
        ``setup_time_s``)."""
        key = (substeps, hold)
        if key not in self._steps:
            t0 = time.perf_counter()
            step = build_step(self.scenario.robot.chain(), substeps, hold)
            self._steps[key] = CompiledStep(step, compile=self._compile)
            self.setup_time_s += time.perf_counter() - t0
        return self._steps[key]

    def _hold(self, hold: Optional[str]) -> str:
        """The hold of a run: the argument, else the problem's ``simulation.hold``."""
        return hold or self.scenario.sim.hold

    # ------------------------------------------------------------------ inputs
    def _inputs(self) -> np.ndarray:
        sc = self.scenario
        U = np.zeros((len(sc.t), INPUT.size))
        U[:, INPUT["p_ref"]] = sc.p_ref
        U[:, INPUT["v_ref"]] = sc.v_ref
        U[:, INPUT["a_ref"]] = sc.a_ref
        return U

    def _result(self, method, trigger, X, Y, U, wall, cs, substeps, meta, hold) -> SimResult:
        sc = self.scenario
        n = len(sc.t)
        return SimResult(method=method, trigger=trigger, t=sc.t, X=X[:n].copy(), Y=Y.copy(),
                         k=U[:, INPUT["k"]].copy(), d=U[:, INPUT["d"]].copy(), p_ref=sc.p_ref, v_ref=sc.v_ref,
                         masses=sc.masses, wall_time_s=wall, backend=cs.backend, substeps=substeps, meta=meta,
                         hold=hold)

    def _bound_buffers(self, substeps: Optional[int], hold: str):
        """Buffers of a per-period loop, bound to the compiled step (no allocation per step).

        Returns (substeps, step, U, X, Y, keep): ``keep`` holds the parameter and dt arrays the
        step points into; the caller keeps it alive for the loop.
        """
        sc = self.scenario
        S = substeps or sc.sim.substeps
        cs = self.compiled(S, hold)
        U = self._inputs()
        n = len(sc.t)
        X = np.zeros((n + 1, STATE.size))
        X[0] = sc.x0
        Y = np.zeros((n, OUTPUT.size))
        keep = (sc.params.copy(), np.array([sc.dt]))
        cs.bind(X, U, Y, keep[0], keep[1])
        return S, cs, U, X, Y, keep

    # ------------------------------------------------------------------ time-scheduled
    def run_profile(self, profile: Profile, method: str, substeps: Optional[int] = None,
                    params: Optional[np.ndarray] = None, x0: Optional[np.ndarray] = None,
                    hold: Optional[str] = None) -> SimResult:
        """Run a profile on the problem grid (x, y, z axes) in compiled chunks.

        Parameters
        ----------
        profile : Profile
            The impedance k [N/m], d [N s/m] held over each period; the problem's grid and axes.
        method : str
            Label of the run (``raw``, ``v4``, ``offline``, ...).
        substeps : int, optional
            Sub-steps per control period; default the scenario's.
        params : ndarray, shape (PARAM.size,), optional
            Replaces the scenario's parameter vector (tests use it, e.g. ``ctrl_on = 0`` for the free
            robot).
        x0 : ndarray, shape (STATE.size,), optional
            Replaces the scenario's initial state.
        hold : {"torque", "impedance"}, optional
            What the controller holds over a period; default the problem's ``simulation.hold``.

        Returns
        -------
        SimResult

        Raises
        ------
        InputError
            A profile whose grid or axes differ from the problem's.
        """
        sc = self.scenario
        S = substeps or sc.sim.substeps
        if len(profile.t) != len(sc.t):
            raise InputError("profile", f"{len(profile.t)} samples", f"the problem grid has {len(sc.t)}")
        for a in TRANSLATION:
            if a not in profile.axes:
                raise InputError("profile", a, "missing translation axis")
        hold = self._hold(hold)
        cs = self.compiled(S, hold)
        U = self._inputs()
        U[:, INPUT["k"]] = np.column_stack([profile.axes[a].k for a in TRANSLATION])
        U[:, INPUT["d"]] = np.column_stack([profile.axes[a].d for a in TRANSLATION])
        n = len(sc.t)
        X = np.zeros((n + 1, STATE.size))
        Y = np.zeros((n, OUTPUT.size))
        p = sc.params if params is None else params
        t0 = time.perf_counter()
        cs.run(sc.x0 if x0 is None else x0, p, sc.dt, U, X, Y)
        wall = time.perf_counter() - t0
        return self._result(method, "time", X, Y, U, wall, cs, S, {}, hold)

    # ------------------------------------------------------------------ depth-triggered
    def run_depth_triggered(self, method: str, substeps: Optional[int] = None,
                            hold: Optional[str] = None) -> SimResult:
        """Run with the desired level chosen from the simulated needle's layer at every t_n and
        ``method`` (``raw`` or a filter of :data:`vicopt.filters.METHODS`) in the loop.

        Parameters
        ----------
        method : str
            ``raw`` or a filter method.
        substeps : int, optional
            Sub-steps per control period; default the scenario's.
        hold : {"torque", "impedance"}, optional
            As in :meth:`run_profile`.

        Raises
        ------
        InputError
            Not a needle problem; an axis without ``damping_ratio``; a first desired level that
            differs from ``environment.desired_outside_n_per_m``.
        """
        from ..filters import make_stepper

        sc = self.scenario
        pb = sc.problem
        if not sc.depth_triggered_possible:
            raise InputError("simulation.trigger", "depth", "needs environment.type: needle")
        levels = sc.levels()
        self._check_depth_axes(levels)
        groups: Dict[tuple, List[int]] = {}
        for i, a in enumerate(TRANSLATION):
            ax = pb.axes[a]
            groups.setdefault((ax.mass, ax.damping_ratio), []).append(i)
        plan = []
        for (mass, zeta), idx in groups.items():
            stepper = None if method == "raw" else make_stepper(pb, TRANSLATION[idx[0]], method)
            plan.append((stepper, 2.0 * zeta * math.sqrt(mass), np.array(idx) + INPUT["k"].start,
                         np.array(idx) + INPUT["d"].start))
        hold = self._hold(hold)
        S, cs, U, X, Y, _bound = self._bound_buffers(substeps, hold)
        n_total = len(sc.t)
        i_mode, i_layer = STATE.index("mode"), STATE.index("layer")
        times = sc.t.tolist()
        advance = cs.advance
        Xmode = X[:, i_mode]
        Xlayer = X[:, i_layer]
        last_level, dbar_of = None, {}
        k_des = np.zeros(n_total)
        t0 = time.perf_counter()
        for n in range(n_total):
            kbar = depth_level(sc, Xmode[n], Xlayer[n], times[n], levels)
            k_des[n] = kbar
            if kbar != last_level:
                dbar_of = {c: c * math.sqrt(kbar) for _, c, _, _ in plan}
                last_level = kbar
            row = U[n]
            for stepper, c, kcols, dcols in plan:
                if stepper is None:
                    k, d = kbar, dbar_of[c]
                else:
                    k, d = stepper.step(kbar, dbar_of[c])
                row[kcols] = k
                row[dcols] = d
            advance(n)
        wall = time.perf_counter() - t0
        return self._result(method, "depth", X, Y, U, wall, cs, S, {"filters": len(plan), "k_des": k_des}, hold)

    def _check_depth_axes(self, levels) -> None:
        """The depth trigger needs damping ratios and axes that start at the outside level."""
        pb = self.scenario.problem
        for a in TRANSLATION:
            ax = pb.axes[a]
            if ax.damping_ratio is None:
                raise InputError(f"axes.{a}.damping", "breakpoints", "the depth trigger needs damping_ratio")
            if abs(pb.desired_axis(a).k[0] - levels[0]) > 1e-9 * max(1.0, levels[0]):
                raise InputError(f"axes.{a}.stiffness", float(pb.desired_axis(a).k[0]),
                                 f"must start at environment.desired_outside_n_per_m = {levels[0]!r}")

    def _tool_state(self, x: np.ndarray):
        """Tool point position [m] and velocity [m/s] of a state (Pinocchio), as lists."""
        import pinocchio as pin

        rob = self.scenario.robot
        q, v = x[STATE["q"]], x[STATE["v"]]
        p = rob.tool_pose(q).translation.tolist()
        J = pin.computeFrameJacobian(rob.model, rob.data, q, rob.frame_id, pin.LOCAL_WORLD_ALIGNED)
        return p, (J[0:3] @ v).tolist()

    # ------------------------------------------------------------------ energy tank in the loop
    def run_tank(self, params: TankParams, trigger: str = "depth", substeps: Optional[int] = None,
                 hold: Optional[str] = None) -> SimResult:
        """Run the energy-tank baseline (:class:`vicopt.baselines.tank.TankVIC`, one tank per x, y, z) in the loop.

        The desired level is the raw one: from the needle's layer (``trigger="depth"``, as
        :meth:`run_depth_triggered`) or from the problem's axes (``"time"``). At every t_n each
        tank gets (kbar_n, dbar_n) and the error e_n = p_r - p, edot_n = pdot_r - pdot of its
        axis at t_n (the tool state at t_n is the ``p_next``/``v_next`` output of the previous
        period, or the start pose), and returns the (k_n, d_n) held over [t_n, t_n+1).

        Parameters
        ----------
        params : TankParams
            Tank settings: T(0), threshold epsilon and T_max [J], hard cap.
        trigger : {"depth", "time"}, optional
            Where the desired level comes from.
        substeps : int, optional
            Sub-steps per control period; default the scenario's.
        hold : {"torque", "impedance"}, optional
            As in :meth:`run_profile`.

        Returns
        -------
        SimResult
            ``meta`` holds the tank energies ``tank_T`` (N + 1, 3) [J] (T(t_n) after the booking of
            the period that ended at t_n), the counters of each tank (``tank_counters``), k_min per
            axis and the desired levels ``k_des`` (N + 1, 3).

        Raises
        ------
        InputError
            ``trigger="depth"`` without a needle environment.
        """
        from ..baselines.tank import TankVIC

        sc = self.scenario
        pb = sc.problem
        if trigger == "depth" and not sc.depth_triggered_possible:
            raise InputError("simulation.trigger", "depth", "needs environment.type: needle")
        desired = pb.desired_profile()
        kd_sched = [(desired.axes[a].k.tolist(), desired.axes[a].d.tolist()) for a in TRANSLATION]
        levels = sc.levels() if trigger == "depth" else None
        if trigger == "depth":
            self._check_depth_axes(levels)
            # dbar = 2 zeta sqrt(kbar m) = coef sqrt(kbar)
            coef = [2.0 * pb.axes[a].damping_ratio * math.sqrt(pb.axes[a].mass) for a in TRANSLATION]
            out, per, ext = levels
            k_min = [min([out, ext] + list(per))] * 3
        else:
            k_min = [float(min(kd_sched[i][0])) for i in range(3)]
        tanks = [TankVIC(float(sc.masses[i]), sc.dt, k_min[i], params) for i in range(3)]
        hold = self._hold(hold)
        S, cs, U, X, Y, _bound = self._bound_buffers(substeps, hold)
        n_total = len(sc.t)
        i_mode, i_layer = STATE.index("mode"), STATE.index("layer")
        times = sc.t.tolist()
        pr, vr = sc.p_ref.tolist(), sc.v_ref.tolist()
        p_now, v_now = self._tool_state(sc.x0)
        ip, iv = OUTPUT["p_next"], OUTPUT["v_next"]
        k0c, d0c = INPUT["k"].start, INPUT["d"].start
        T = np.zeros((n_total, 3))
        k_des = np.zeros((n_total, 3))
        advance = cs.advance
        Xmode, Xlayer = X[:, i_mode], X[:, i_layer]
        steps = [tk.step for tk in tanks]
        t0 = time.perf_counter()
        for n in range(n_total):
            if trigger == "depth":
                kbar = depth_level(sc, Xmode[n], Xlayer[n], times[n], levels)
                sq = math.sqrt(kbar)
            row = U[n]
            prn, vrn = pr[n], vr[n]
            for i in range(3):
                if trigger == "depth":
                    kb, db = kbar, coef[i] * sq
                else:
                    kb, db = kd_sched[i][0][n], kd_sched[i][1][n]
                k, d = steps[i](kb, db, prn[i] - p_now[i], vrn[i] - v_now[i])
                row[k0c + i] = k
                row[d0c + i] = d
                k_des[n, i] = kb
                T[n, i] = tanks[i].energy
            advance(n)
            yn = Y[n]
            p_now = yn[ip].tolist()
            v_now = yn[iv].tolist()
        wall = time.perf_counter() - t0
        meta = {"tank_T": T, "k_des": k_des, "tank_k_min": k_min,
                "tank_counters": [tk.counters() for tk in tanks], "tank_params": params}
        return self._result("tank", trigger, X, Y, U, wall, cs, S, meta, hold)
