"""Problem files: YAML validated once, on load, into typed objects.

Schema version 1 (later capabilities add optional sections)::

    name: paper-1d
    rate_hz: 500        # controller rate [Hz]; samples t_n = n / rate_hz, n = 0 .. N
    duration_s: 60      # [s]; N = round(duration_s * rate_hz)
    beta: 10            # filter gain beta [1/s], paper (19) and (36)
    axes:
      x:                # axis names among x, y, z, rx, ry, rz
        mass: 10        # m [kg] (kg m^2 for rotations), constant
        stiffness: [[0, 2], [5.001, 22], [40.001, 2]]  # desired k(t): (t [s], k [N/m]) breakpoints
        damping_ratio: 0.1  # d = 2 zeta sqrt(k m) at each level; or damping: [[t, d [N s/m]], ...]

Breakpoints are piecewise constant and right-continuous: the value of breakpoint (t_b, v_b) holds
from the first sample t_n >= t_b until the next breakpoint. The first breakpoint must be at t = 0,
so that the profile starts at the desired values, k(0) = kbar(0) and d(0) = dbar(0).

Every field is checked here and nowhere deeper; a bad value raises :class:`InputError` naming the
field and the value.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List, Literal, Optional, Tuple

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .errors import InputError
from .profile import AXIS_ORDER, AxisProfile, Profile
from .simspec import EnvironmentSpec, RobotSpec, SimulationSpec, TrajectorySpec

Breakpoints = List[Tuple[float, float]]

#: Tolerance [in samples] when deciding on which sample a breakpoint time falls.
_GRID_EPS = 1e-9


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


def _check_breakpoints(value: Breakpoints, what: str) -> Breakpoints:
    if len(value) == 0:
        raise ValueError(f"needs at least one (time, {what}) breakpoint")
    times = [t for t, _ in value]
    if times[0] != 0.0:
        raise ValueError(f"first breakpoint time must be 0 s (got {times[0]!r})")
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            raise ValueError(f"breakpoint times must increase strictly (got {times[i - 1]!r} then {times[i]!r})")
    for t, v in value:
        if v < 0:
            raise ValueError(f"{what} must be >= 0 (got {v!r} at t = {t!r})")
    return value


class AxisSpec(_Strict):
    """One impedance axis: constant mass and desired stiffness/damping levels."""

    mass: float = Field(gt=0, description="m [kg], or [kg m^2] for rotations; constant")
    stiffness: Breakpoints = Field(description="desired kbar(t): (t [s], k [N/m]) breakpoints")
    damping_ratio: Optional[float] = Field(default=None, ge=0, description="zeta [-]: d = 2 zeta sqrt(k m)")
    damping: Optional[Breakpoints] = Field(default=None, description="desired dbar(t): (t [s], d [N s/m])")

    @field_validator("stiffness")
    @classmethod
    def _stiffness(cls, v: Breakpoints) -> Breakpoints:
        return _check_breakpoints(v, "stiffness")

    @field_validator("damping")
    @classmethod
    def _damping(cls, v: Optional[Breakpoints]) -> Optional[Breakpoints]:
        return None if v is None else _check_breakpoints(v, "damping")

    @model_validator(mode="after")
    def _one_damping_rule(self) -> "AxisSpec":
        if (self.damping_ratio is None) == (self.damping is None):
            raise ValueError("give exactly one of damping_ratio and damping")
        return self


class DesignOptions(_Strict):
    """Optional ``design:`` section: options of the offline designer (``vicopt solve``).

    Command-line flags override these values; see ``docs/designer.md``.
    """

    storage: Literal["v2", "v3", "v4"] = Field(default="v4", description="storage function designed for")
    objective: Literal["track", "min-time"] = Field(default="track", description="track: int ((kbar-k)/dk)^2 dt; "
                                                    "min-time: earliest arrival of a single transition")
    causal: bool = Field(default=False, description="no change before each desired switch")
    never_above_desired: bool = Field(default=False, description="k <= kbar at every sample")
    damping: Literal["coupled", "free"] = Field(default="coupled", description="coupled: d follows k; "
                                                "free: d is a decision trajectory, tracked with a weight")
    d_min: Optional[float] = Field(default=None, ge=0, description="lower bound on d in free mode [N s/m]; "
                                   "default: the axis's smallest desired damping")
    damping_weight: float = Field(default=0.1, ge=0, description="weight of the damping tracking term (free mode)")
    regularisation: float = Field(default=1e-6, ge=0, description="rho [s^4] of the curvature term "
                                  "rho int (kddot / dk)^2 dt")
    solver: Literal["ipm", "ipopt", "fatrop"] = Field(default="ipm", description="ipm: banded interior point "
                                                      "(O(N)); ipopt, fatrop: CasADi references")


class Problem(_Strict):
    """A validated problem file (schema version 1)."""

    name: str = Field(min_length=1)
    version: int = Field(default=1, description="schema version; only 1 exists")
    rate_hz: float = Field(gt=0, description="controller rate [Hz]")
    duration_s: float = Field(gt=0, description="profile duration [s]")
    beta: float = Field(gt=0, description="filter gain beta [1/s] of (19) and (36)")
    axes: Dict[str, AxisSpec] = Field(min_length=1)
    design: Optional[DesignOptions] = Field(default=None, description="offline designer options")
    robot: Optional[RobotSpec] = Field(default=None, description="simulated robot (vicopt simulate)")
    environment: Optional[EnvironmentSpec] = Field(default=None, description="simulated environment")
    trajectory: Optional[TrajectorySpec] = Field(default=None, description="simulation reference trajectory")
    simulation: Optional[SimulationSpec] = Field(default=None, description="vicopt simulate settings")

    @field_validator("version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != 1:
            raise ValueError("only schema version 1 is known")
        return v

    @field_validator("axes")
    @classmethod
    def _axis_names(cls, v: Dict[str, AxisSpec]) -> Dict[str, AxisSpec]:
        for name in v:
            if name not in AXIS_ORDER:
                raise ValueError(f"unknown axis {name!r}; axes are {', '.join(AXIS_ORDER)}")
        return {name: v[name] for name in AXIS_ORDER if name in v}

    @model_validator(mode="after")
    def _times_inside(self) -> "Problem":
        if self.beta / self.rate_hz > 1.0:
            raise ValueError(f"beta * dt = {self.beta / self.rate_hz:g} > 1: forward Euler at rate_hz "
                             "would overshoot; lower beta or raise rate_hz")
        for name, ax in self.axes.items():
            for key in ("stiffness", "damping"):
                bps = getattr(ax, key)
                for t, _ in bps or []:
                    if t > self.duration_s:
                        raise ValueError(f"axes.{name}.{key}: breakpoint time {t!r} is after duration_s "
                                         f"= {self.duration_s!r}")
        return self

    # ---------------------------------------------------------------- grid
    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.rate_hz

    @property
    def n_intervals(self) -> int:
        """N: the grid has N + 1 samples t_n = n / rate_hz."""
        return int(round(self.duration_s * self.rate_hz))

    def times(self) -> np.ndarray:
        """Sample times t_n = n / rate_hz [s], n = 0 .. N."""
        return np.arange(self.n_intervals + 1) / self.rate_hz

    @property
    def axis_names(self) -> List[str]:
        return list(self.axes)

    # ---------------------------------------------------------- desired profile
    def sample_breakpoints(self, bps: Breakpoints) -> np.ndarray:
        """Piecewise-constant, right-continuous samples of breakpoints on the grid."""
        out = np.empty(self.n_intervals + 1)
        starts = [int(math.ceil(t * self.rate_hz - _GRID_EPS)) for t, _ in bps]
        for i, (_, v) in enumerate(bps):
            stop = starts[i + 1] if i + 1 < len(bps) else len(out)
            out[starts[i]:stop] = v
        return out

    def desired_axis(self, name: str) -> AxisProfile:
        """Desired kbar [N/m], dbar [N s/m] of one axis on the grid."""
        ax = self.axes[name]
        k = self.sample_breakpoints(ax.stiffness)
        if ax.damping_ratio is not None:
            d = 2.0 * ax.damping_ratio * np.sqrt(k * ax.mass)
        else:
            d = self.sample_breakpoints(ax.damping)
        return AxisProfile(k=k, d=d, mass=ax.mass)

    def desired_profile(self) -> Profile:
        """The raw desired profile (kbar, dbar) on the controller grid."""
        return Profile(t=self.times(), axes={n: self.desired_axis(n) for n in self.axes},
                       meta={"method": "raw", "problem": self.name})

    def alpha(self) -> float:
        """The scalar alpha of V2 [1/s]: min over axes and time of dbar / max over axes of m
        (Kronander and Billard's worst case, paper Section III-A)."""
        dmin = min(float(np.min(self.desired_axis(n).d)) for n in self.axes)
        mmax = max(ax.mass for ax in self.axes.values())
        return dmin / mmax


# ------------------------------------------------------------------ loading
def _field_name(loc: tuple) -> str:
    return ".".join(str(p) for p in loc) if loc else "problem"


def problem_from_dict(data: object, source: str = "problem") -> Problem:
    """Validate a mapping into a :class:`Problem`; raise :class:`InputError` on the first bad field."""
    if not isinstance(data, dict):
        raise InputError(source, type(data).__name__, "a problem file must be a YAML mapping")
    try:
        return Problem.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        msg = err["msg"]
        for prefix in ("Value error, ", "Assertion failed, "):
            if msg.startswith(prefix):
                msg = msg[len(prefix):]
        loc = tuple(err.get("loc", ()))
        value = err.get("input")
        if err.get("type") == "extra_forbidden":
            msg = "unknown key"
        if isinstance(value, dict):
            value = "{...}"
        raise InputError(_field_name(loc), value, msg) from None


def load_problem(path: str | Path) -> Problem:
    """Read and validate a YAML problem file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise InputError("problem file", str(p), f"cannot be read ({exc.strerror or exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise InputError("problem file", str(p), f"is not valid YAML{line}") from None
    return problem_from_dict(data, source=str(p))
