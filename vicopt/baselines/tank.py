"""Energy-tank baseline for variable stiffness (Ferraguti, Secchi, Fantuzzi, ICRA 2013).

The other common answer to the problem of the paper: instead of shaping the profile so that a
storage function decreases, power the *variable part* of the stiffness from a virtual energy
tank that is filled by the energy the impedance dissipates, and block the variation when the tank
is (nearly) empty. It is online and state dependent: it needs the measured error (e, e').

Formulation implemented (per axis, scalar; the paper writes it with a tank state x_t and
T = x_t^2 / 2, here directly in the tank energy T [J], which is equivalent and avoids dividing
by x_t):

- Split the desired stiffness kbar(t) = k_min + k'(t): k_min [N/m] is a constant stiffness
  rendered by the controller as usual, k'(t) the variable part.
- The impedance is m e'' + d e' + k_min e + w e = f_ext with w = k'(t) when the tank is active
  and w = 0 when it is blocked ("the variation is blocked": the stiffness falls back to k_min).
- Tank: T' = sigma d e'^2 + w e e'. The variable spring's power -w e e' delivered to the robot
  is taken from the tank (and given back when the spring absorbs). sigma = 1 while T < T_max
  (store dissipated energy) and 0 above (Ferraguti's upper bound, so that the tank cannot store
  an arbitrarily large amount of energy that would later allow an unsafe behaviour).
- Active iff T >= epsilon (threshold).

With H = m e'^2 / 2 + k_min e^2 / 2, d/dt (H + T) = e' f_ext - (1 - sigma) d e'^2 <= e' f_ext:
the robot plus the tank is passive from f_ext to e' with storage H + T (>= 0 while T >= 0),
whatever k'(t) does. The damping d(t) >= 0 is dissipative and follows its desired value freely.
(The tank does not certify V1, V2 or V4 of the applied profile: its storage is H + T.)

Discrete time (what this module adds, as a 500 Hz controller runs it)
-----------------------------------------------------------------------
:meth:`TankVIC.step` is called at t_n with (kbar_n, dbar_n, e_n, e'_n) and returns the
(k_n, d_n) that the controller holds over [t_n, t_{n+1}). It first books the last period: with
w and d held over the period, the spring exchange is exact, int w e e' dt = w (e_n^2 - e_{n-1}^2)/2;
the dissipation int d e'^2 dt is estimated as d (e'_{n-1}^2 + e'_{n-1} e'_n + e'_n^2) dt / 3,
exact when e' is linear over the period (error O(dt^4) per period for smooth motion; the
trapezoidal rule would over-credit the tank when e' crosses zero inside a period). It then
decides the next period: active iff
T_n - drain >= epsilon, where drain = max(0, -k' (e_n e'_n dt + e'_n^2 dt^2 / 2)) is the predicted
energy the variable spring takes from the tank over the coming period (Ferraguti's rule is
T >= epsilon; the one-period prediction keeps T from overshooting below epsilon by a whole
period's drain). A tank therefore never goes below zero as long as epsilon covers the prediction
error (second order in dt). ``min_energy`` reports the lowest energy reached.

Parameters and their tuning (the paper's difficulty, which the comparison shows): the initial
energy T(0) [J] is what the tank can spend before anything has been dissipated; the threshold
epsilon [J] (> 0) is the reserve at which it blocks; T_max [J] bounds the stored energy. For a
stiffness step dk at an error e the tank must be able to pay about dk e^2 / 2 when the error
returns to zero.

References
----------
F. Ferraguti, C. Secchi, C. Fantuzzi, "A tank-based approach to impedance control with variable
stiffness", IEEE ICRA 2013, pp. 4948-4953 (reference [15] of the paper this project starts from).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Optional, Tuple

from ..errors import InputError
from ..problem import Problem


@dataclass(frozen=True)
class TankParams:
    """Tank settings, validated once.

    Attributes
    ----------
    initial_energy : float
        T(0) [J], >= 0.
    threshold : float
        epsilon [J], > 0: below it the stiffness variation is blocked.
    max_energy : float
        T_max [J] >= threshold (may be inf): above it dissipated energy is no longer stored.
    hard_cap : bool
        False (Ferraguti's rule): T_max only stops the storing of dissipated energy, and the
        variable spring may still give energy back into the tank, so T can exceed T_max.
        True: in addition T is clipped to T_max after every period (the excess is discarded,
        which only removes energy, so robot plus tank stays passive), as implementations with an
        ``enable_clipping`` option do. The discarded energy is counted (``tank_clipped_J``).
    """

    initial_energy: float
    threshold: float
    max_energy: float = math.inf
    hard_cap: bool = False

    def __post_init__(self) -> None:
        for name in ("initial_energy", "threshold", "max_energy"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or math.isnan(v):
                raise InputError(f"tank.{name}", v, "must be a number")
        if not math.isfinite(self.initial_energy) or self.initial_energy < 0:
            raise InputError("tank.initial_energy", self.initial_energy, "must be finite and >= 0 [J]")
        if not math.isfinite(self.threshold) or self.threshold <= 0:
            raise InputError("tank.threshold", self.threshold, "must be finite and > 0 [J]")
        if self.max_energy < self.threshold:
            raise InputError("tank.max_energy", self.max_energy, "must be >= tank.threshold [J]")
        if not isinstance(self.hard_cap, bool):
            raise InputError("tank.hard_cap", self.hard_cap, "must be true or false")
        if self.hard_cap and not math.isfinite(self.max_energy):
            raise InputError("tank.max_energy", self.max_energy, "must be finite with tank.hard_cap")
        if self.hard_cap and self.initial_energy > self.max_energy:
            raise InputError("tank.initial_energy", self.initial_energy,
                             "must be <= tank.max_energy with tank.hard_cap")

    def describe(self) -> str:
        """The settings in one line: ``T(0) = 1 J, epsilon = 0.01 J, no T_max``."""
        text = f"T(0) = {self.initial_energy:g} J, epsilon = {self.threshold:g} J, "
        if not math.isfinite(self.max_energy):
            return text + "no T_max"
        how = "clipped at it (hard cap)" if self.hard_cap else "no storing above it"
        return text + f"T_max = {self.max_energy:g} J, {how}"


class TankVIC:
    """Online tank-based variable stiffness for one axis (state-dependent stepper).

    Parameters
    ----------
    mass : float
        m [kg] (only used by :meth:`storage`).
    dt : float
        Control period [s].
    k_min : float
        Constant part of the stiffness [N/m], rendered without the tank (typically the lowest
        desired level).
    params : TankParams
        Initial energy, threshold, maximum energy [J].

    Attributes
    ----------
    state_dependent : bool
        True: :func:`vicopt.sim.loop1d.simulate_1d` calls ``step(k_des, d_des, e, edot)``.
    energy : float
        Tank energy T(t_n) [J] after the last ``step``.
    min_energy : float
        Lowest tank energy so far [J].
    n_steps, blocked_steps, block_events, saturated_steps : int
        Samples seen; samples where a non-zero variable part was blocked; number of blocked
        intervals; samples with the tank full (sigma = 0).
    longest_block : int
        Longest blocked interval [samples].
    stored, spent, clipped : float
        Dissipated energy stored [J]; energy given by the tank to the variable spring, net of
        what it got back [J]; energy discarded by the hard cap [J]. T = T(0) + stored - spent -
        clipped at every sample.
    """

    state_dependent = True
    storage_name = "tank"

    def __init__(self, mass: float, dt: float, k_min: float, params: TankParams):
        self.m, self.dt, self.k_min, self.params = float(mass), float(dt), float(k_min), params
        self.energy = float(params.initial_energy)
        self.min_energy = self.energy
        self.n_steps = self.blocked_steps = self.block_events = self.saturated_steps = 0
        self.longest_block = 0
        self.stored = self.spent = self.clipped = 0.0
        self._run = 0
        self._prev: Optional[Tuple[float, float, float, float]] = None  # (w, d, e, edot) held

    # ------------------------------------------------------------ storage
    def storage(self, e: float, edot: float) -> float:
        """H + T = m e'^2/2 + k_min e^2/2 + T [J]: the storage the tank makes passive."""
        return 0.5 * self.m * edot * edot + 0.5 * self.k_min * e * e + self.energy

    # ------------------------------------------------------------ stepping
    def _book(self, e: float, edot: float) -> None:
        """Account the period that just ended: dissipation in, spring exchange out/in."""
        w, d, e0, v0 = self._prev
        exchange = 0.5 * w * (e * e - e0 * e0)  # int w e e' dt over the period [J], exact
        sigma = 1.0 if self.energy < self.params.max_energy else 0.0
        if sigma == 0.0:
            self.saturated_steps += 1
        dissipated = sigma * d * (v0 * v0 + v0 * edot + edot * edot) * self.dt / 3.0
        self.energy += dissipated + exchange
        self.stored += dissipated
        self.spent -= exchange
        if self.params.hard_cap and self.energy > self.params.max_energy:
            self.clipped += self.energy - self.params.max_energy
            self.energy = self.params.max_energy
        if self.energy < self.min_energy:
            self.min_energy = self.energy

    def step(self, k_des: float, d_des: float, e: float, edot: float) -> Tuple[float, float]:
        """Return (k_n, d_n) to hold over [t_n, t_{n+1}) given the desired level and the error.

        Parameters
        ----------
        k_des, d_des : float
            Desired stiffness kbar_n [N/m] and damping dbar_n [N s/m] at t_n.
        e, edot : float
            Measured error e_n = p_r - p [m] and its rate [m/s] at t_n.
        """
        if self._prev is not None:
            self._book(e, edot)
        self.n_steps += 1
        w = float(k_des) - self.k_min
        active = True
        if w != 0.0:
            drain = -w * (e * edot * self.dt + 0.5 * edot * edot * self.dt * self.dt)
            active = self.energy - max(drain, 0.0) >= self.params.threshold
        if active:
            if self._run:
                self._run = 0
        else:
            w = 0.0
            self.blocked_steps += 1
            if self._run == 0:
                self.block_events += 1
            self._run += 1
            self.longest_block = max(self.longest_block, self._run)
        d = float(d_des)
        self._prev = (w, d, float(e), float(edot))
        return self.k_min + w, d

    # ------------------------------------------------------------ report
    def counters(self) -> Dict[str, float]:
        """How often and how long the tank blocked, and its energy, for comparison tables."""
        n = max(self.n_steps, 1)
        return {"tank_blocked_fraction": self.blocked_steps / n,
                "tank_blocked_time_s": self.blocked_steps * self.dt,
                "tank_block_events": float(self.block_events),
                "tank_longest_block_s": self.longest_block * self.dt,
                "tank_saturated_time_s": self.saturated_steps * self.dt,
                "tank_energy_final_J": self.energy,
                "tank_energy_min_J": self.min_energy,
                "tank_stored_J": self.stored,
                "tank_spent_J": self.spent,
                "tank_clipped_J": self.clipped}


def make_tank(problem: Problem, axis: str, params: TankParams, k_min: Optional[float] = None) -> TankVIC:
    """A :class:`TankVIC` for one axis of a problem.

    Parameters
    ----------
    problem : Problem
        Mass, control period and desired stiffness of the axis.
    axis : str
        The axis.
    params : TankParams
        T(0), threshold, T_max, hard cap.
    k_min : float, optional
        Constant part of the stiffness [N/m]; default the lowest desired stiffness of the axis.
    """
    if axis not in problem.axes:
        raise InputError("axis", axis, f"is not an axis of the problem ({', '.join(problem.axis_names)})")
    des = problem.desired_axis(axis)
    kmin = float(des.k.min()) if k_min is None else float(k_min)
    if not math.isfinite(kmin) or kmin < 0:
        raise InputError("tank.k_min", k_min, "must be finite and >= 0 [N/m]")
    return TankVIC(des.mass, problem.dt, kmin, params)
