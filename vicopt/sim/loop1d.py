"""One-axis impedance simulation: paper (2) at the controller rate, with storage functions.

The closed loop of one impedance axis is the error dynamics of paper (2),

    m e'' + d(t) e' + k(t) e = f_ext,        e = p_r - p,

with mass m [kg], damping d [N s/m], stiffness k [N/m], reference p_r [m], position p [m] and
external force f_ext [N]. (For a rotation axis read kg m^2, N m s/rad, N m/rad, rad, N m.)

Time discretisation, as a controller applies the impedance
-----------------------------------------------------------
The controller runs at rate_hz: at each sample t_n = n dt it obtains (k_n, d_n) -- from a
:class:`~vicopt.profile.Profile`, or from an online stepper that it calls in the loop -- and
holds them constant over [t_n, t_{n+1}) (zero-order hold). Inside each period the continuous
dynamics are integrated with ``substeps`` classical fourth-order Runge-Kutta steps (default 4,
i.e. h = dt / 4 = 0.5 ms at 500 Hz). For the paper's 1-D case (omega_n <= 1.5 rad/s) the local
error per sub-step is of order (omega_n h)^5 / 120 ~ 2e-18 relative; tests compare against the
closed-form free response and against scipy's solve_ivp (rtol 1e-10).

The reference enters (2) only through the initial error e(0) = p_r(0) - p(0),
e'(0) = p_r'(0) - p'(0) and through an external force model that depends on the position; the
reported position is p = p_r - e.

Steppers
--------
A stepper has ``step(k_des, d_des) -> (k_n, d_n)`` (the filters of :mod:`vicopt.filters`: the
output applied at t_n, then the state advances to t_{n+1}). A state-dependent stepper (the energy
tank of :mod:`vicopt.baselines.tank`) sets the attribute ``state_dependent = True`` and is called as
``step(k_des, d_des, e_n, edot_n)`` with the measured error at t_n. A stepper that has a
``storage(e, edot)`` method (its own storage function, e.g. the tank's H + T) gets it recorded
along the trajectory under the name ``stepper.storage_name``.

Storage functions
-----------------
Along the trajectory, at the samples: V1 (3), V2 (10) with the problem's alpha, V4 (28) with
ddot = :func:`vicopt.conditions.held_rate` of d (the impedance is held constant outside the
run), their rates by central differences of the sampled values (second-order one-sided at both
ends, ``numpy.gradient``), the port variables r = e' + (b/m) e (b = 0, alpha m, d) and the storage
balance (14), int_0^t r f_ext dtau - (V(t) - V(0)), which must stay >= 0 up to integration
error. The supply int r f_ext dt = int e' f dt + (b/m) int e f dt is integrated per period by the
RK4 stages themselves (:func:`supplied_balance`), not by the trapezoidal rule on the samples
(:func:`vicopt.storage.storage_balance`), which errs by about |jump of f| |r| dt / 2 at each
jump of a held force and near the kink of a unilateral contact. ``max_drawdown`` is the largest decrease of the
balance between any two times t1 <= t2, i.e. the worst violation of (14) started at t1 instead of
0 (zero for a passive run; the balance from 0 alone can hide a late energy injection behind
early dissipation).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Callable, Dict, Mapping, Optional, Tuple

import numpy as np

from ..baselines.tank import TankParams, make_tank
from ..conditions import held_rate
from ..sampled import HELD_STORAGE, held_port, held_storage
from ..errors import InputError
from ..problem import Problem
from ..profile import AxisProfile, Profile
from ..storage import PORT_STORAGES, port_b, port_variable, storage_balance, storage_value

#: External force model: f_ext [N] as a function of (t [s], p [m], p' [m/s]).
ExternalForce = Callable[[float, float, float], float]


# ---------------------------------------------------------------------- references
@dataclass(frozen=True)
class SineReference:
    """p_r(t) = amplitude sin(omega t) + offset (the paper's 10 sin(0.1 t), Section IV-A).

    Attributes
    ----------
    amplitude : float
        [m].
    omega : float
        Angular frequency [rad/s].
    offset : float
        [m].
    """

    amplitude: float
    omega: float
    offset: float = 0.0

    def position(self, t: float) -> float:
        """p_r(t) [m]."""
        return self.amplitude * math.sin(self.omega * t) + self.offset

    def velocity(self, t: float) -> float:
        """p_r'(t) [m/s]."""
        return self.amplitude * self.omega * math.cos(self.omega * t)


@dataclass(frozen=True)
class ConstantReference:
    """p_r(t) = value [m] (default 0: the error is minus the position)."""

    value: float = 0.0

    def position(self, t: float) -> float:
        """p_r(t) [m]."""
        return self.value

    def velocity(self, t: float) -> float:
        """p_r'(t) = 0 [m/s]."""
        return 0.0


@dataclass(frozen=True)
class PiecewiseLinearReference:
    """p_r(t) through the points (t_i, p_i), straight lines between them, the first value held
    before t_0 and the last after t_-1 (a ``loop1d.reference`` given as breakpoints, a CSV column
    or grid samples, all with linear interpolation).

    Attributes
    ----------
    t : tuple of float
        Strictly increasing times [s].
    p : tuple of float
        Positions [m] at those times.
    """

    t: Tuple[float, ...]
    p: Tuple[float, ...]

    def _segment(self, t: float) -> int:
        """Index i of the segment [t_i, t_{i+1}) holding t (right-continuous), -1 before t_0."""
        return bisect.bisect_right(self.t, t) - 1

    def position(self, t: float) -> float:
        """p_r(t) [m]."""
        i = self._segment(t)
        if i < 0:
            return self.p[0]
        if i >= len(self.t) - 1:
            return self.p[-1]
        t0, t1 = self.t[i], self.t[i + 1]
        return self.p[i] + (self.p[i + 1] - self.p[i]) * ((t - t0) / (t1 - t0))

    def velocity(self, t: float) -> float:
        """p_r'(t) [m/s]: the slope of the segment that starts at or before t (0 outside)."""
        i = self._segment(t)
        if i < 0 or i >= len(self.t) - 1:
            return 0.0
        return (self.p[i + 1] - self.p[i]) / (self.t[i + 1] - self.t[i])


@dataclass(frozen=True)
class ContactSpring:
    """A spring of the environment that the end effector pushes on.

    The force the end effector applies on it (a part of f_ext in paper (2)) is
    f = stiffness (p - position) while p > position (``bilateral`` False: a wall on the +p side
    that only pushes back), or at every p (``bilateral`` True: a spring attached to the end
    effector, at rest at ``position``).

    Attributes
    ----------
    stiffness : float
        k_e [N/m] (N m/rad on a rotation axis), >= 0.
    position : float
        Contact surface or rest position [m].
    bilateral : bool
        Whether the spring also pulls (p < position).
    """

    stiffness: float
    position: float = 0.0
    bilateral: bool = False

    def force(self, p: float) -> float:
        """f [N] the end effector applies on the spring at position p [m]."""
        x = p - self.position
        if not self.bilateral and x <= 0.0:
            return 0.0
        return self.stiffness * x


@dataclass(frozen=True)
class ForceProfile:
    """An external force given on the controller grid, f_ext [N] of paper (2).

    Attributes
    ----------
    values : ndarray, shape (N + 1,)
        f_n [N] at t_n.
    hold : bool
        True (``previous`` interpolation): f_n is held over [t_n, t_{n+1}); False (``linear``):
        f goes linearly from f_n to f_{n+1} over the period.
    """

    values: np.ndarray
    hold: bool = True

    def period(self, n: int, dt: float) -> Tuple[float, float]:
        """(f_n [N], slope [N/s]) over [t_n, t_{n+1})."""
        f0 = float(self.values[n])
        if self.hold or n + 1 >= len(self.values):
            return f0, 0.0
        return f0, (float(self.values[n + 1]) - f0) / dt


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class StorageSeries:
    """One storage function along a simulated trajectory (arrays of shape (N + 1,)).

    Attributes
    ----------
    name : str
        ``v1``, ``v2``, ``v4`` or a stepper's own storage name (``tank``).
    value : ndarray
        V(t_n) [J].
    rate : ndarray
        dV/dt [W] by central differences of ``value``.
    port : ndarray
        Port variable r [m/s] paired with f_ext in (14).
    balance : ndarray
        int_0^t r f_ext dtau - (V(t) - V(0)) [J]; >= 0 for a passive run.
    """

    name: str
    value: np.ndarray
    rate: np.ndarray
    port: np.ndarray
    balance: np.ndarray

    @property
    def min_balance(self) -> float:
        """Worst storage balance from t = 0 [J]."""
        return float(np.min(self.balance))

    @property
    def max_drawdown(self) -> float:
        """max over t1 <= t2 of balance(t1) - balance(t2) [J] (>= 0; 0 for a passive run)."""
        return float(np.max(np.maximum.accumulate(self.balance) - self.balance))

    @property
    def max_rate(self) -> float:
        """Largest dV/dt [W]."""
        return float(np.max(self.rate))


@dataclass(frozen=True)
class Sim1DResult:
    """Time series of a 1-D run (all arrays of shape (N + 1,), on the controller grid).

    Attributes
    ----------
    t : ndarray
        t_n [s].
    e, edot : ndarray
        Error e = p_r - p [m] and its rate [m/s] at t_n.
    p, p_ref : ndarray
        Position and reference [m].
    k, d : ndarray
        Impedance applied over [t_n, t_{n+1}) [N/m], [N s/m].
    k_des, d_des : ndarray
        Desired impedance given to the stepper (the applied one for a profile run).
    f_ext : ndarray
        External force at t_n [N].
    mass : float
        m [kg].
    alpha : float
        alpha of V2 [1/s].
    storages : dict of StorageSeries
        ``v1``, ``v2``, ``v4`` and, for a stepper with its own storage, its name.
    extra : dict of ndarray
        Stepper state recorded per sample (``tank_energy`` [J] for a tank).
    meta : dict
        Provenance (problem, axis, driver, substeps).
    """

    t: np.ndarray
    e: np.ndarray
    edot: np.ndarray
    p: np.ndarray
    p_ref: np.ndarray
    k: np.ndarray
    d: np.ndarray
    k_des: np.ndarray
    d_des: np.ndarray
    f_ext: np.ndarray
    mass: float
    alpha: float
    storages: Dict[str, StorageSeries]
    extra: Dict[str, np.ndarray] = field(default_factory=dict)
    meta: Dict[str, object] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def profile(self, axis: Optional[str] = None) -> Profile:
        """The applied impedance as a one-axis :class:`Profile` (for the checker); the axis is
        named as in the simulated problem unless given."""
        name = str(self.meta.get("axis", "x")) if axis is None else axis
        return Profile(t=self.t, axes={name: AxisProfile(k=self.k, d=self.d, mass=self.mass)},
                       meta=dict(self.meta))


# ---------------------------------------------------------------------- storages
def storages_along(t: np.ndarray, e: np.ndarray, edot: np.ndarray, k: np.ndarray, d: np.ndarray,
                   mass: float, alpha: float, f_ext: np.ndarray,
                   work: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> Dict[str, StorageSeries]:
    """V1, V2, V4, their rates, port variables and balances along one axis's trajectory.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Uniform sample times [s].
    e, edot : ndarray, shape (n,)
        Error [m] and error rate [m/s].
    k, d : ndarray, shape (n,)
        Applied stiffness [N/m] and damping [N s/m].
    mass : float
        m [kg].
    alpha : float
        alpha of V2 [1/s].
    f_ext : ndarray, shape (n,)
        External force [N].
    work : (ndarray, ndarray), each of shape (n - 1,), optional
        Per control period, int e' f_ext dt [J] and int e f_ext dt [J s] integrated at the
        integrator's sub-steps; then the supply of port b over period n is
        int e' f dt + (b_n / m) int e f dt (b held with d), exact to the integrator's order also
        when f_ext jumps or kinks inside a period. Default: the trapezoidal rule on the samples.

    Returns
    -------
    dict of StorageSeries
        Keys ``v1``, ``v2``, ``v4`` and ``v3-held``: the held V3 storage that certifies V4-type
        profiles as the controller applies them (:func:`vicopt.sampled.held_storage`, its port
        per period from :func:`vicopt.sampled.held_port`; docs/sampled.md).
    """
    dt = float(t[1] - t[0])
    ddot = held_rate(d, dt)
    out: Dict[str, StorageSeries] = {}
    for name in PORT_STORAGES:
        V = storage_value(name, e, edot, k, d, mass, alpha, ddot)
        b = port_b(name, d, mass, alpha)
        r = port_variable(e, edot, b, mass)
        if work is None:
            balance = storage_balance(t, r, f_ext, V)
        else:
            balance = supplied_balance(work[0] + b[:-1] / mass * work[1], V)
        out[name] = StorageSeries(name, V, np.gradient(V, dt), r, balance)
    if len(t) > 2:
        P, _ = held_storage(k, d, mass, dt)
        V = 0.5 * (P[:, 0, 0] * e * e + 2.0 * P[:, 0, 1] * e * edot + mass * edot * edot)
        try:
            c = held_port(k, d, mass, dt, P)
        except InputError:  # a rate too slow for the forms (|lambda| dt > 50): the storage's own b
            c = P[:-1, 0, 1]
        r = port_variable(e, edot, np.append(c, c[-1]), mass)
        if work is None:
            balance = storage_balance(t, r, f_ext, V)
        else:
            balance = supplied_balance(work[0] + c / mass * work[1], V)
        out[HELD_STORAGE] = StorageSeries(HELD_STORAGE, V, np.gradient(V, dt), r, balance)
    return out


def supplied_balance(supply: np.ndarray, V: np.ndarray) -> np.ndarray:
    """int_0^t r f_ext dtau - (V(t) - V(0)) from the supply of each period [J].

    Parameters
    ----------
    supply : ndarray, shape (n - 1,)
        int r f_ext dt over [t_n, t_{n+1}) [J].
    V : ndarray, shape (n,)
        Storage value at the samples [J].

    Returns
    -------
    ndarray, shape (n,)
        The balance (14) at the samples; >= 0 for a passive run.
    """
    V = np.asarray(V, float)
    return np.concatenate(([0.0], np.cumsum(np.asarray(supply, float)))) - (V - V[0])


# ---------------------------------------------------------------------- integrator
def _rk4_period(e: float, v: float, t0: float, dt: float, substeps: int, k: float, d: float,
                m: float, ref, force: Optional[ExternalForce], f0: float = 0.0, f1: float = 0.0,
                spring: Optional[ContactSpring] = None) -> Tuple[float, float, float, float]:
    """Integrate m e'' + d e' + k e = f_ext over [t0, t0 + dt] with k, d held.

    f_ext(t0 + tau) = f0 + f1 tau (a grid force profile) + ``spring.force(p)`` + ``force(t, p, p')``
    with p = p_r - e, p' = p_r' - e'. Returns (e, e', int e' f_ext dt [J], int e f_ext dt [J s]);
    the two integrals are the supply of (14) (r = e' + (b/m) e), taken by the same RK4 stages as
    the state, so a force that jumps at a sample or kinks inside the period costs no accuracy."""
    h = dt / substeps
    inv_m = 1.0 / m
    if force is None and spring is None and f0 == 0.0 and f1 == 0.0:
        for _ in range(substeps):
            a1 = -(d * v + k * e) * inv_m
            e2, v2_ = e + 0.5 * h * v, v + 0.5 * h * a1
            a2 = -(d * v2_ + k * e2) * inv_m
            e3, v3 = e + 0.5 * h * v2_, v + 0.5 * h * a2
            a3 = -(d * v3 + k * e3) * inv_m
            e4, v4_ = e + h * v3, v + h * a3
            a4 = -(d * v4_ + k * e4) * inv_m
            e += h / 6.0 * (v + 2.0 * v2_ + 2.0 * v3 + v4_)
            v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return e, v, 0.0, 0.0
    pos, vel = ref.position, ref.velocity

    def fext(tt: float, ee: float, vv: float) -> float:
        f = f0 + f1 * (tt - t0)
        if spring is not None:
            f += spring.force(pos(tt) - ee)
        if force is not None:
            f += force(tt, pos(tt) - ee, vel(tt) - vv)
        return f

    tt = t0
    wv = we = 0.0
    for _ in range(substeps):
        f1_ = fext(tt, e, v)
        a1 = (f1_ - d * v - k * e) * inv_m
        e2, v2_ = e + 0.5 * h * v, v + 0.5 * h * a1
        f2 = fext(tt + 0.5 * h, e2, v2_)
        a2 = (f2 - d * v2_ - k * e2) * inv_m
        e3, v3 = e + 0.5 * h * v2_, v + 0.5 * h * a2
        f3 = fext(tt + 0.5 * h, e3, v3)
        a3 = (f3 - d * v3 - k * e3) * inv_m
        e4, v4_ = e + h * v3, v + h * a3
        f4 = fext(tt + h, e4, v4_)
        a4 = (f4 - d * v4_ - k * e4) * inv_m
        wv += h / 6.0 * (v * f1_ + 2.0 * v2_ * f2 + 2.0 * v3 * f3 + v4_ * f4)
        we += h / 6.0 * (e * f1_ + 2.0 * e2 * f2 + 2.0 * e3 * f3 + e4 * f4)
        e += h / 6.0 * (v + 2.0 * v2_ + 2.0 * v3 + v4_)
        v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        tt += h
    return e, v, wv, we


# ---------------------------------------------------------------------- simulation
def simulate_1d(problem: Problem, axis: Optional[str] = None, *, profile: Optional[Profile] = None,
                stepper=None, reference=None, external_force: Optional[ExternalForce] = None,
                p0: float = 0.0, v0: float = 0.0, substeps: int = 4,
                alpha: Optional[float] = None, force_profile: Optional[ForceProfile] = None,
                spring: Optional[ContactSpring] = None) -> Sim1DResult:
    """Simulate one impedance axis of a problem (paper (2)) at the controller rate.

    Parameters
    ----------
    problem : Problem
        Rate, duration, mass and desired profile.
    axis : str, optional
        Axis to simulate; default the problem's first axis.
    profile : Profile, optional
        Impedance to apply (its ``axis`` samples, on the problem's grid).
    stepper : object, optional
        Online stepper called in the loop with the desired (kbar_n, dbar_n) (and (e_n, e'_n)
        when ``stepper.state_dependent``); see the module docstring. Give at most one of
        ``profile`` and ``stepper``; with neither, the raw desired profile is applied.
    reference : object, optional
        p_r with ``position(t)`` [m] and ``velocity(t)`` [m/s] (:class:`SineReference`,
        :class:`ConstantReference`); default p_r = 0.
    external_force : callable, optional
        f_ext(t [s], p [m], p' [m/s]) -> [N]; default no external force.
    force_profile : ForceProfile, optional
        An external force on the grid (held or linear over each period), added to f_ext.
    spring : ContactSpring, optional
        A spring of the environment the end effector pushes on; its force is added to f_ext.
    p0, v0 : float
        Initial position [m] and velocity [m/s] of the mass (the paper: at rest at the origin).
    substeps : int
        RK4 sub-steps per control period.
    alpha : float, optional
        alpha of V2 [1/s]; default ``problem.alpha()``.

    Returns
    -------
    Sim1DResult
    """
    if axis is None:
        axis = problem.axis_names[0]
    if axis not in problem.axes:
        raise InputError("axis", axis, f"is not an axis of the problem ({', '.join(problem.axis_names)})")
    if profile is not None and stepper is not None:
        raise InputError("driver", "profile and stepper", "give at most one of profile and stepper")
    if int(substeps) < 1:
        raise InputError("substeps", substeps, "must be >= 1")
    if force_profile is not None and len(force_profile.values) != len(problem.times()):
        raise InputError("force_profile", f"{len(force_profile.values)} samples",
                         f"must be on the problem's grid of {len(problem.times())} samples")
    substeps = int(substeps)
    t = problem.times()
    n = len(t)
    des = problem.desired_axis(axis)
    m = float(des.mass)
    dt = problem.dt
    ref = ConstantReference() if reference is None else reference
    a = problem.alpha() if alpha is None else float(alpha)

    if profile is not None:
        if axis not in profile.axes or len(profile.t) != n:
            raise InputError("profile", f"{len(profile.t)} samples",
                             f"must have axis {axis!r} on the problem's grid of {n} samples")
        k_des, d_des = np.asarray(profile.axes[axis].k, float), np.asarray(profile.axes[axis].d, float)
        driver = str(profile.meta.get("method", "profile"))
    else:
        k_des, d_des = des.k, des.d
        driver = "raw" if stepper is None else type(stepper).__name__

    state_dep = bool(getattr(stepper, "state_dependent", False))
    own_storage = getattr(stepper, "storage", None) if stepper is not None else None
    own_name = str(getattr(stepper, "storage_name", "own"))
    has_energy = stepper is not None and hasattr(stepper, "energy")

    e_arr, v_arr = np.empty(n), np.empty(n)
    wv_arr, we_arr = np.zeros(max(n - 1, 0)), np.zeros(max(n - 1, 0))  # supply per period (14)
    k_arr, d_arr, f_arr = np.empty(n), np.empty(n), np.empty(n)
    own = np.empty(n) if own_storage is not None else None
    tank = np.empty(n) if has_energy else None

    e = ref.position(0.0) - p0
    v = ref.velocity(0.0) - v0
    kd_list, dd_list = k_des.tolist(), d_des.tolist()
    step = stepper.step if stepper is not None else None
    for i in range(n):
        ti = i * dt
        if step is None:
            k, d = kd_list[i], dd_list[i]
        elif state_dep:
            k, d = step(kd_list[i], dd_list[i], e, v)
        else:
            k, d = step(kd_list[i], dd_list[i])
        e_arr[i], v_arr[i], k_arr[i], d_arr[i] = e, v, k, d
        f0, f1 = force_profile.period(i, dt) if force_profile is not None else (0.0, 0.0)
        fi = f0
        if spring is not None:
            fi += spring.force(ref.position(ti) - e)
        if external_force is not None:
            fi += external_force(ti, ref.position(ti) - e, ref.velocity(ti) - v)
        f_arr[i] = fi
        if own is not None:
            own[i] = own_storage(e, v)
        if tank is not None:
            tank[i] = float(stepper.energy)
        if i + 1 < n:
            e, v, wv_arr[i], we_arr[i] = _rk4_period(e, v, ti, dt, substeps, float(k), float(d), m, ref,
                                                     external_force, f0, f1, spring)

    p_ref = np.array([ref.position(x) for x in t.tolist()])
    storages = storages_along(t, e_arr, v_arr, k_arr, d_arr, m, a, f_arr, work=(wv_arr, we_arr))
    if own is not None:
        storages[own_name] = StorageSeries(own_name, own, np.gradient(own, dt), v_arr,
                                           supplied_balance(wv_arr, own))
    extra: Dict[str, np.ndarray] = {}
    if tank is not None:
        extra["tank_energy"] = tank
    return Sim1DResult(t=t, e=e_arr, edot=v_arr, p=p_ref - e_arr, p_ref=p_ref, k=k_arr, d=d_arr,
                       k_des=np.asarray(k_des, float), d_des=np.asarray(d_des, float), f_ext=f_arr,
                       mass=m, alpha=a, storages=storages, extra=extra,
                       meta={"problem": problem.name, "axis": axis, "driver": driver,
                             "substeps": substeps})


def paper_reference() -> SineReference:
    """The reference of the paper's Section IV-A: p_r = 10 sin(0.1 t) [m]."""
    return SineReference(amplitude=10.0, omega=0.1)


@dataclass(frozen=True)
class LoopInputs:
    """What drives the 1-D loop of a problem (its ``loop1d`` section, or the paper's defaults).

    Attributes
    ----------
    reference : SineReference or PiecewiseLinearReference
        p_r(t) [m].
    p0, v0 : float
        Initial position [m] and velocity [m/s] of the mass.
    force_profile : ForceProfile or None
        External force on the grid [N].
    spring : ContactSpring or None
        Environment spring.
    substeps : int
        RK4 steps per control period.
    description : str
        One line for reports (``p_r = 10 sin(0.1 t) m, no external force`` ...).
    """

    reference: object
    p0: float
    v0: float
    force_profile: Optional[ForceProfile]
    spring: Optional[ContactSpring]
    substeps: int
    description: str

    def kwargs(self) -> Dict[str, object]:
        """Keyword arguments of :func:`simulate_1d` for this loop."""
        return {"reference": self.reference, "p0": self.p0, "v0": self.v0, "force_profile": self.force_profile,
                "spring": self.spring, "substeps": self.substeps}


def loop_inputs(problem: Problem) -> LoopInputs:
    """The reference, initial state, force and environment of ``problem.loop1d_spec``.

    Without a ``loop1d`` section this is the paper's Section IV-A loop, exactly what
    ``vicopt compare`` has always run: p_r = 10 sin(0.1 t) m, the mass at rest at the origin,
    no external force, no environment, 4 RK4 steps per period.
    """
    from ..desired import resample

    spec = problem.loop1d_spec
    parts = []
    ref_sig = problem.loop1d_signal("reference")
    if ref_sig is None:
        sine = spec.reference.sine  # type: ignore[union-attr]
        reference: object = SineReference(amplitude=float(sine.amplitude_m), omega=float(sine.omega_rad_s),
                                          offset=float(sine.offset_m))
        ref_text = f"p_r = {sine.amplitude_m:g} sin({sine.omega_rad_s:g} t)"
        ref_text += f" + {sine.offset_m:g} m" if sine.offset_m else " m"
    else:
        if ref_sig.t is None:  # samples on the grid
            t, p = problem.times(), np.asarray(ref_sig.v, float)
        else:
            t, p = np.asarray(ref_sig.t, float), np.asarray(ref_sig.v, float)
        reference = PiecewiseLinearReference(t=tuple(t.tolist()), p=tuple(p.tolist()))
        ref_text = "p_r from loop1d.reference"
    force_sig = problem.loop1d_signal("force")
    force = None
    if force_sig is not None:
        values = resample(force_sig, problem.rate_hz, problem.n_intervals)
        values.setflags(write=False)
        force = ForceProfile(values=values, hold=force_sig.interpolation != "linear")
    parts.append("no external force" if force is None else "f_ext from loop1d.force")
    parts.append(ref_text)
    env = spec.environment
    spring = None
    if env is not None:
        spring = ContactSpring(stiffness=float(env.stiffness_n_per_m), position=float(env.position_m),
                               bilateral=env.contact == "bilateral")
        parts.append(f"{env.contact} environment spring k_e = {env.stiffness_n_per_m:g} N/m at "
                     f"p = {env.position_m:g} m")
    p0, v0 = float(spec.initial_position_m), float(spec.initial_velocity_m_s)
    if p0 or v0:
        parts.append(f"p(0) = {p0:g} m, p'(0) = {v0:g} m/s")
    return LoopInputs(reference=reference, p0=p0, v0=v0, force_profile=force, spring=spring,
                      substeps=int(spec.substeps), description=", ".join(parts))


def summary(result: Sim1DResult, names: Optional[Mapping[str, str]] = None) -> Dict[str, float]:
    """Scalar figures of a run: per storage max dV/dt [W], min balance [J], max drawdown [J]."""
    out: Dict[str, float] = {}
    for key, s in result.storages.items():
        label = names.get(key, key) if names else key
        out[f"{label}_max_rate_W"] = s.max_rate
        out[f"{label}_min_balance_J"] = s.min_balance
        out[f"{label}_max_drawdown_J"] = s.max_drawdown
    return out


def tank_settings(problem: Problem, initial_energy: Optional[float] = None,
                threshold: Optional[float] = None) -> TankParams:
    """The tank settings of the problem's ``loop1d.tank``.

    Parameters
    ----------
    problem : Problem
        The problem; without a ``loop1d`` section the defaults T(0) = 1 J, epsilon = 0.01 J, no
        T_max, no hard cap.
    initial_energy, threshold : float, optional
        T(0) [J] and epsilon [J] overriding the file's (``vicopt compare --tank-energy``,
        ``--tank-threshold``).

    Returns
    -------
    TankParams

    Raises
    ------
    InputError
        An override out of range or inconsistent with the file's T_max and hard cap (field
        ``tank.initial_energy`` or ``tank.threshold``, ``tank.max_energy`` for a threshold above T_max).
    """
    spec = problem.loop1d_spec.tank
    return TankParams(initial_energy=float(spec.initial_energy_j if initial_energy is None else initial_energy),
                      threshold=float(spec.threshold_j if threshold is None else threshold),
                      max_energy=math.inf if spec.max_energy_j is None else float(spec.max_energy_j),
                      hard_cap=bool(spec.hard_cap))


def closed_loop(problem: Problem, profile: Optional[Profile] = None,
                tank_params: Optional[TankParams] = None) -> Tuple[Profile, Dict[str, object]]:
    """Replay a profile (or run the tank) per axis in the 1-D simulation.

    Parameters
    ----------
    problem : Problem
        Grid, masses and desired profile; each axis is simulated on its own, driven as the
        problem's ``loop1d`` section says (:func:`vicopt.sim.loop1d.loop_inputs`: reference,
        initial state, external force, environment spring).
    profile : Profile, optional
        The profile to replay (ignored when ``tank_params`` is given).
    tank_params : TankParams, optional
        Run the energy tank instead (state dependent, so only in closed loop).

    Returns
    -------
    applied : Profile
        The impedance applied in the runs.
    figures : dict
        ``cl_v4_balance_min_J``, ``cl_v4_drawdown_J``, ``cl_held_drawdown_J`` (the held V3
        storage, docs/sampled.md) [J]; for the tank also
        ``tank_blocked_fraction``, ``cl_tank_storage_drawdown_J`` (H + T), ``tank_energy_max_J``
        (largest T over the run) and ``tank_clipped_J`` (energy the hard cap discarded) [J],
        worst over the axes; empty strings for a replayed profile.
    """
    inputs = loop_inputs(problem).kwargs()
    axes: Dict[str, AxisProfile] = {}
    bal, draw, blocked, own, tmax, clipped, held_draw = [], [], [], [], [], [], []
    for name in problem.axes:
        if tank_params is None:
            run = simulate_1d(problem, name, profile=profile, **inputs)
        else:
            tank = make_tank(problem, name, tank_params)
            run = simulate_1d(problem, name, stepper=tank, **inputs)
            counters = tank.counters()
            blocked.append(counters["tank_blocked_fraction"])
            own.append(run.storages["tank"].max_drawdown)  # robot + tank, H + T: what the tank certifies
            tmax.append(float(run.extra["tank_energy"].max()))
            clipped.append(counters["tank_clipped_J"])
        axes[name] = AxisProfile(k=run.k, d=run.d, mass=run.mass)
        bal.append(run.storages["v4"].min_balance)
        draw.append(run.storages["v4"].max_drawdown)
        if HELD_STORAGE in run.storages:
            held_draw.append(run.storages[HELD_STORAGE].max_drawdown)
    applied = Profile(t=problem.times(), axes=axes, meta={"method": "tank" if tank_params else "replay"})
    figures = {"cl_v4_balance_min_J": min(bal), "cl_v4_drawdown_J": max(draw),
               "cl_held_drawdown_J": max(held_draw) if held_draw else "",
               "tank_blocked_fraction": max(blocked) if blocked else "",
               "cl_tank_storage_drawdown_J": max(own) if own else "",
               "tank_energy_max_J": max(tmax) if tmax else "",
               "tank_clipped_J": max(clipped) if clipped else ""}
    return applied, figures
