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
        damping_ratio: 0.1  # d = 2 zeta sqrt(k m) at each sample; or damping: (same forms as stiffness)

Desired stiffness and damping (``stiffness``, ``damping``) take one of four forms; see
:mod:`vicopt.desired` for the resampling onto the grid:

- a list ``[[t, v], ...]``: breakpoints, piecewise constant and right-continuous (the value of
  breakpoint (t_b, v_b) holds from the first sample t_n >= t_b until the next breakpoint);
- ``{breakpoints: [[t, v], ...], interpolation: previous | linear}``: ``previous`` is the list
  form, ``linear`` joins the breakpoints by straight lines (the last value held after the last);
- ``{csv: FILE, column: NAME, interpolation: previous | linear}``: FILE relative to the problem
  file, a header row, a time column ``t`` [s] strictly increasing and covering [0, duration_s],
  values in column NAME; resampled onto the controller grid;
- ``{samples: [v_0, ..., v_N]}``: the values on the grid itself (what :meth:`Problem.from_arrays`
  builds from numpy arrays).

Breakpoint lists start at t = 0, so that the profile starts at the desired values,
k(0) = kbar(0) and d(0) = dbar(0). With ``damping_ratio`` the desired damping is
dbar[n] = 2 zeta sqrt(kbar[n] m) at every sample, whatever the form of the stiffness (for a
continuous stiffness the damping is continuous too, and on a step schedule it is the classical
per-level rule).

Every field is checked here and nowhere deeper; a bad value raises :class:`InputError` naming the
field and the value.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, Dict, List, Literal, Mapping, Optional, Tuple, Union

import numpy as np
from pydantic import (BaseModel, ConfigDict, Discriminator, Field, PlainSerializer, PlainValidator, PrivateAttr,
                      Strict, Tag, ValidationError, ValidationInfo, field_validator, model_validator)
from typing_extensions import Annotated

from . import desired as _desired
from .conditions import profile_alpha
from .desired import Signal, SignalError
from .errors import InputError
from .limits import derived_overflow, max_samples
from .profile import AXIS_ORDER, AxisProfile, Profile
from .simspec import EnvironmentSpec, RobotSpec, SimulationSpec, TrajectorySpec

#: A number of a problem file: an int or a float, never a bool (``beta: true``) or a string.
Real = Annotated[float, Strict()]
Breakpoints = List[Tuple[Real, Real]]
Interpolation = Literal["previous", "linear"]

#: Marker of the union members in pydantic's error locations (dropped from field names).
_FORM = "form:"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class BreakpointSignal(_Strict):
    """``{breakpoints: [[t, v], ...], interpolation: previous | linear}``."""

    breakpoints: Breakpoints = Field(description="(t [s], value) pairs, the first at t = 0")
    interpolation: Interpolation = Field(description="previous: piecewise constant, right-continuous; "
                                         "linear: straight lines between breakpoints")


class CsvSignal(_Strict):
    """``{csv: FILE, column: NAME, interpolation: previous | linear}``."""

    csv: str = Field(min_length=1, description="CSV file, relative to the problem file")
    column: str = Field(min_length=1, description="column holding the values")
    interpolation: Interpolation = Field(description="previous | linear, between the CSV's times")


def _grid_array(value: Any) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("must be a list or array of numbers") from None
    if arr.ndim != 1:
        raise ValueError(f"must be one-dimensional (got shape {arr.shape})")
    arr.setflags(write=False)
    return arr


GridArray = Annotated[Any, PlainValidator(_grid_array), PlainSerializer(lambda a: a.tolist(), return_type=list)]


class GridSignal(_Strict):
    """``{samples: [v_0, ..., v_N]}``: one value per grid sample."""

    samples: GridArray = Field(description="values at t_n = n / rate_hz, n = 0 .. N")


def _signal_form(value: Any) -> Optional[str]:
    if isinstance(value, (list, tuple)):
        return _FORM + "list"
    if isinstance(value, BreakpointSignal):
        return _FORM + "breakpoints"
    if isinstance(value, CsvSignal):
        return _FORM + "csv"
    if isinstance(value, GridSignal):
        return _FORM + "samples"
    if isinstance(value, dict):
        for key in ("breakpoints", "csv", "samples"):
            if key in value:
                return _FORM + key
    return None


DesiredSignal = Annotated[
    Union[Annotated[Breakpoints, Tag(_FORM + "list")],
          Annotated[BreakpointSignal, Tag(_FORM + "breakpoints")],
          Annotated[CsvSignal, Tag(_FORM + "csv")],
          Annotated[GridSignal, Tag(_FORM + "samples")]],
    Discriminator(_signal_form, custom_error_type="signal_form",
                  custom_error_message="must be a list of [t, value] breakpoints or a mapping with "
                  "'breakpoints', 'csv' or 'samples'")]


class AxisSpec(_Strict):
    """One impedance axis: constant mass and desired stiffness/damping."""

    mass: Real = Field(gt=0, description="m [kg], or [kg m^2] for rotations; constant")
    stiffness: DesiredSignal = Field(description="desired kbar(t) [N/m]")
    damping_ratio: Optional[Real] = Field(default=None, ge=0, description="zeta [-]: d = 2 zeta sqrt(k m)")
    damping: Optional[DesiredSignal] = Field(default=None, description="desired dbar(t) [N s/m]")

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
    d_min: Optional[Real] = Field(default=None, ge=0, description="lower bound on d in free mode [N s/m]; "
                                   "default: the axis's smallest desired damping")
    damping_weight: Real = Field(default=0.1, ge=0, description="weight of the damping tracking term (free mode)")
    regularisation: Real = Field(default=1e-6, ge=0, description="rho [s^4] of the curvature term "
                                  "rho int (kddot / dk)^2 dt")
    solver: Literal["ipm", "ipopt", "fatrop"] = Field(default="ipm", description="ipm: banded interior point "
                                                      "(O(N)); ipopt, fatrop: CasADi references")


class SineReferenceSpec(_Strict):
    """``sine: {amplitude_m, omega_rad_s, offset_m}``: p_r(t) = amplitude sin(omega t) + offset."""

    amplitude_m: Real = Field(description="amplitude [m] (rad on a rotation axis)")
    omega_rad_s: Real = Field(ge=0, description="angular frequency omega [rad/s]")
    offset_m: Real = Field(default=0.0, description="offset [m] (rad on a rotation axis)")


class SineReferenceForm(_Strict):
    """``{sine: {...}}``: the sinusoidal reference form of ``loop1d.reference``."""

    sine: SineReferenceSpec


def _reference_form(value: Any) -> Optional[str]:
    if isinstance(value, SineReferenceForm) or (isinstance(value, dict) and "sine" in value):
        return _FORM + "sine"
    if isinstance(value, (list, tuple)):
        return _FORM + "list"
    return _signal_form(value)


ReferenceSignal = Annotated[
    Union[Annotated[SineReferenceForm, Tag(_FORM + "sine")],
          Annotated[Breakpoints, Tag(_FORM + "list")],
          Annotated[BreakpointSignal, Tag(_FORM + "breakpoints")],
          Annotated[CsvSignal, Tag(_FORM + "csv")],
          Annotated[GridSignal, Tag(_FORM + "samples")]],
    Discriminator(_reference_form, custom_error_type="reference_form",
                  custom_error_message="must be a mapping with 'sine', 'breakpoints', 'csv' or 'samples'")]


class EnvironmentSpring(_Strict):
    """``loop1d.environment``: a spring of stiffness k_e [N/m] that the end effector contacts.

    The end effector pushes on it with f = k_e (p - position_m) (the f_ext of paper (2)): while
    p > position_m only (``unilateral``, a wall on the +p side), or always (``bilateral``, a
    spring attached to the end effector whose rest position is ``position_m``)."""

    stiffness_n_per_m: Real = Field(ge=0, description="k_e [N/m] (N m/rad on a rotation axis)")
    position_m: Real = Field(default=0.0, description="contact surface / rest position [m]")
    contact: Literal["unilateral", "bilateral"] = Field(default="unilateral",
                                                        description="unilateral: only while p > position_m")


class Loop1DTank(_Strict):
    """``loop1d.tank``: the energy-tank baseline in the 1-D loop (:mod:`vicopt.baselines.tank`).

    The defaults are the values ``vicopt compare`` has always used: T(0) = 1 J, epsilon = 0.01 J,
    no T_max."""

    initial_energy_j: Real = Field(default=1.0, ge=0, description="T(0) [J]")
    threshold_j: Real = Field(default=0.01, gt=0, description="epsilon [J]: the variation is blocked below it")
    max_energy_j: Optional[Real] = Field(default=None, gt=0, description="T_max [J]; none: no maximum")
    hard_cap: Annotated[bool, Strict()] = Field(default=False, description="false: above T_max dissipated "
                                                "energy is no longer stored; true: T is also clipped to T_max")

    def check(self, where: str = "loop1d.tank") -> None:
        """The checks across fields (T_max >= epsilon; a hard cap needs T_max >= T(0)); raises
        :class:`InputError` naming the field under ``where``."""
        if self.max_energy_j is not None and self.max_energy_j < self.threshold_j:
            raise InputError(f"{where}.max_energy_j", self.max_energy_j,
                             f"must be >= threshold_j = {self.threshold_j!r} [J]")
        if self.hard_cap and self.max_energy_j is None:
            raise InputError(f"{where}.max_energy_j", None, "must be given with hard_cap: true "
                             "(the tank energy is clipped at T_max)")
        if self.hard_cap and self.max_energy_j is not None and self.initial_energy_j > self.max_energy_j:
            raise InputError(f"{where}.initial_energy_j", self.initial_energy_j,
                             f"must be <= max_energy_j = {self.max_energy_j!r} [J] with hard_cap: true")


class Loop1DSpec(_Strict):
    """Optional ``loop1d:`` section: the 1-D closed loop of ``vicopt compare`` (paper (2), every
    axis on its own). The defaults are the paper's Section IV-A case: p_r = 10 sin(0.1 t) m, the
    mass at rest at the origin, no external force, no environment, a tank of T(0) = 1 J."""

    reference: ReferenceSignal = Field(default_factory=lambda: SineReferenceForm(
        sine=SineReferenceSpec(amplitude_m=10.0, omega_rad_s=0.1)),
        description="p_r(t) [m]: {sine: ...}, or breakpoints / csv / samples with linear interpolation")
    initial_position_m: Real = Field(default=0.0, description="p(0) [m]")
    initial_velocity_m_s: Real = Field(default=0.0, description="p'(0) [m/s]")
    force: Optional[DesiredSignal] = Field(default=None, description="f_ext(t) [N] of (2): the force the end "
                                           "effector applies on its environment (any form of a desired signal)")
    environment: Optional[EnvironmentSpring] = Field(default=None, description="a spring the end effector contacts")
    tank: Loop1DTank = Field(default_factory=Loop1DTank, description="energy-tank settings")
    substeps: Annotated[int, Strict()] = Field(default=4, ge=1, le=64, description="RK4 steps per control period")


class Problem(_Strict):
    """A validated problem file (schema version 1)."""

    name: str = Field(min_length=1)
    version: Annotated[int, Strict()] = Field(default=1, description="schema version; only 1 exists")
    rate_hz: Real = Field(gt=0, description="controller rate [Hz]")
    duration_s: Real = Field(gt=0, description="profile duration [s]")
    beta: Real = Field(gt=0, description="filter gain beta [1/s] of (19) and (36)")
    axes: Dict[str, AxisSpec] = Field(min_length=1)
    design: Optional[DesignOptions] = Field(default=None, description="offline designer options")
    robot: Optional[RobotSpec] = Field(default=None, description="simulated robot (vicopt simulate)")
    environment: Optional[EnvironmentSpec] = Field(default=None, description="simulated environment")
    trajectory: Optional[TrajectorySpec] = Field(default=None, description="simulation reference trajectory")
    simulation: Optional[SimulationSpec] = Field(default=None, description="vicopt simulate settings")
    loop1d: Optional[Loop1DSpec] = Field(default=None, description="the 1-D closed loop of vicopt compare")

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

    #: Desired signals, one per (axis, "stiffness" | "damping"), read and checked on validation.
    _signals: Dict[Tuple[str, str], Signal] = PrivateAttr(default_factory=dict)
    #: Desired (kbar, dbar) on the grid per axis, keyed with the grid they were sampled on.
    _grid_cache: Dict[str, Tuple[float, int, np.ndarray, np.ndarray]] = PrivateAttr(default_factory=dict)
    #: Resolved CSV files read by the desired signals (and the ``loop1d`` reference and force).
    _csv_paths: List[Path] = PrivateAttr(default_factory=list)
    #: Signals of the ``loop1d`` section by key (``reference`` unless a sine, ``force``).
    _loop_signals: Dict[str, Signal] = PrivateAttr(default_factory=dict)

    @model_validator(mode="after")
    def _times_inside(self, info: ValidationInfo) -> "Problem":
        n = self.duration_s * self.rate_hz  # intervals of the grid
        limit = max_samples()
        if not math.isfinite(n) or n + 1 > limit:
            raise ValueError(f"duration_s * rate_hz = {n:.6g} intervals: the grid would exceed {limit:,} samples "
                             "(raise the limit with --max-samples or VICOPT_MAX_SAMPLES)")
        if round(n) < 2:
            raise ValueError(f"duration_s * rate_hz = {n:.6g}: the grid needs at least 3 samples (derivatives "
                             "of the conditions are taken at interior samples)")
        if self.beta / self.rate_hz > 1.0:
            raise ValueError(f"beta * dt = {self.beta / self.rate_hz:g} > 1: forward Euler at rate_hz "
                             "would overshoot; lower beta or raise rate_hz")
        ctx = info.context if isinstance(info.context, dict) else {}
        base = Path(ctx.get("base_dir") or ".")
        cache: Dict[Tuple[str, str], Tuple[np.ndarray, np.ndarray]] = {}
        signals: Dict[Tuple[str, str], Signal] = {}
        self._csv_paths = [_resolve(spec.csv, base) for ax in self.axes.values()
                           for spec in (ax.stiffness, ax.damping) if isinstance(spec, CsvSignal)]
        if self.loop1d is not None:
            self._csv_paths += [_resolve(spec.csv, base) for spec in (self.loop1d.reference, self.loop1d.force)
                                if isinstance(spec, CsvSignal)]
            self._csv_paths = list(dict.fromkeys(self._csv_paths))
        for name, ax in self.axes.items():
            for key in ("stiffness", "damping"):
                spec = getattr(ax, key)
                if spec is None:
                    continue
                field = f"axes.{name}.{key}"
                try:
                    signals[(name, key)] = self._signal(spec, base, cache)
                except SignalError as exc:
                    sub = "" if isinstance(spec, list) else f".{exc.where}"
                    raise _FieldError(field + sub, exc.value, exc.reason) from None
                sig = signals[(name, key)]
                # breakpoints written by hand (not CSV rows, which may be denser than the grid:
                # resampling takes the last row at or before each sample)
                if (sig.interpolation == "previous" and isinstance(spec, (list, BreakpointSignal)) and sig.t is not None
                        and len(sig.t) > 1):
                    starts = np.ceil(np.asarray(sig.t) * self.rate_hz - 1e-9).astype(np.int64)
                    same = np.flatnonzero(starts[1:] == starts[:-1])
                    if same.size:
                        i = int(same[0])
                        raise _FieldError(field, [float(sig.t[i]), float(sig.t[i + 1])],
                                          f"two breakpoints fall on the same sample n = {int(starts[i])} at "
                                          f"{self.rate_hz:g} Hz (the level of the first would never apply)")
            ks = np.asarray(signals[(name, "stiffness")].v, float)
            ds = (2.0 * ax.damping_ratio * np.sqrt(ks) * math.sqrt(ax.mass) if ax.damping_ratio is not None
                  else np.asarray(signals[(name, "damping")].v, float))
            why = derived_overflow(ks, ds, ax.mass, 1.0 / self.rate_hz)
            if why:
                raise _FieldError(f"axes.{name}", "{...}", why)
        self._signals = signals
        self._loop_signals = self._loop1d_signals(base, cache)
        return self

    def _loop1d_signals(self, base: Path, cache: dict) -> Dict[str, Signal]:
        """The reference and force signals of the ``loop1d`` section (any sign; the reference
        continuous, so only linear interpolation)."""
        out: Dict[str, Signal] = {}
        if self.loop1d is None:
            return out
        try:
            self.loop1d.tank.check()
        except InputError as exc:
            raise _FieldError(exc.field, exc.value, exc.reason) from None
        for key in ("reference", "force"):
            spec = getattr(self.loop1d, key)
            if spec is None or isinstance(spec, SineReferenceForm):
                continue
            field = f"loop1d.{key}"
            stepped = isinstance(spec, list) or getattr(spec, "interpolation", "linear") == "previous"
            if key == "reference" and stepped:
                raise _FieldError(field if isinstance(spec, list) else field + ".interpolation", "previous",
                                  "the reference must be continuous: give {breakpoints: ..., interpolation: linear} "
                                  "(a step of p_r would move the mass in no time)")
            try:
                out[key] = self._signal(spec, base, cache, nonnegative=False)
            except SignalError as exc:
                sub = "" if isinstance(spec, list) else f".{exc.where}"
                raise _FieldError(field + sub, exc.value, exc.reason) from None
        return out

    def _signal(self, spec: Any, base: Path, cache: dict, nonnegative: bool = True) -> Signal:
        if isinstance(spec, list):
            return _desired.from_breakpoints(spec, "previous", self.duration_s, nonnegative=nonnegative)
        if isinstance(spec, BreakpointSignal):
            return _desired.from_breakpoints(spec.breakpoints, spec.interpolation, self.duration_s,
                                             nonnegative=nonnegative)
        if isinstance(spec, CsvSignal):
            path = _resolve(spec.csv, base)
            return _desired.from_csv(path, spec.column, spec.interpolation, self.duration_s, self.dt, cache,
                                     nonnegative=nonnegative)
        return _desired.from_grid(spec.samples, self.n_intervals, nonnegative=nonnegative)

    def input_files(self) -> List[Path]:
        """The files the problem reads besides itself: the CSV files of its desired signals
        (resolved, each once), for provenance hashes and for refusing to overwrite inputs."""
        return list(dict.fromkeys(self._csv_paths))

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
        """Piecewise-constant, right-continuous samples of a breakpoint list on the grid."""
        sig = _desired.from_breakpoints(bps, "previous", self.duration_s)
        return _desired.resample(sig, self.rate_hz, self.n_intervals)

    def _desired_arrays(self, name: str) -> Tuple[np.ndarray, np.ndarray]:
        hit = self._grid_cache.get(name)
        if hit is not None and hit[0] == self.rate_hz and hit[1] == self.n_intervals:
            return hit[2], hit[3]
        ax = self.axes[name]
        k = _desired.resample(self._signals[(name, "stiffness")], self.rate_hz, self.n_intervals)
        if ax.damping_ratio is not None:
            d = 2.0 * ax.damping_ratio * np.sqrt(k * ax.mass)
        else:
            d = _desired.resample(self._signals[(name, "damping")], self.rate_hz, self.n_intervals)
        k.setflags(write=False)
        d.setflags(write=False)
        self._grid_cache[name] = (self.rate_hz, self.n_intervals, k, d)
        return k, d

    def desired_axis(self, name: str) -> AxisProfile:
        """Desired kbar [N/m], dbar [N s/m] of one axis on the grid (fresh, writable arrays).

        With ``damping_ratio``, dbar[n] = 2 zeta sqrt(kbar[n] m) at every sample."""
        k, d = self._desired_arrays(name)
        return AxisProfile(k=k.copy(), d=d.copy(), mass=self.axes[name].mass)

    def desired_profile(self) -> Profile:
        """The raw desired profile (kbar, dbar) on the controller grid."""
        return Profile(t=self.times(), axes={n: self.desired_axis(n) for n in self.axes},
                       meta={"method": "raw", "problem": self.name})

    def desired_switches(self, name: str) -> np.ndarray:
        """Samples n >= 1 where the desired level (kbar, dbar) of an axis differs from sample n - 1
        (exact comparison: a held value is the same float). A step schedule has a few; a
        continuous profile has about one per sample."""
        k, d = self._desired_arrays(name)
        return np.flatnonzero((k[1:] != k[:-1]) | (d[1:] != d[:-1])) + 1

    def desired_is_steps(self, name: str) -> bool:
        """True when every desired signal of the axis is piecewise constant by its form (the list
        form, or ``previous`` interpolation of breakpoints or CSV): between two entries of
        :meth:`desired_switches` the level is constant. False for ``linear`` and ``samples``."""
        keys = ("stiffness",) if self.axes[name].damping_ratio is not None else ("stiffness", "damping")
        return all(self._signals[(name, key)].piecewise_constant for key in keys)

    # ---------------------------------------------------------- 1-D closed loop
    @property
    def loop1d_spec(self) -> "Loop1DSpec":
        """The ``loop1d`` section, or its defaults (the paper's Section IV-A loop) without one."""
        return self.loop1d if self.loop1d is not None else Loop1DSpec()

    def loop1d_signal(self, key: str) -> Optional[Signal]:
        """The checked ``loop1d`` signal ``reference`` or ``force`` (None for a sine reference or no
        force); :func:`vicopt.desired.resample` puts it on the grid."""
        return self._loop_signals.get(key)

    def alpha(self) -> float:
        """The scalar alpha of V2 [1/s]: min over axes and time of dbar / max over axes of m
        (Kronander and Billard's worst case, paper Section III-A), i.e.
        :func:`vicopt.conditions.profile_alpha` of the desired profile."""
        return profile_alpha(self.desired_profile())

    # ---------------------------------------------------------- from Python
    @classmethod
    def from_arrays(cls, name: str, rate_hz: float, beta: float, axes: Mapping[str, Mapping[str, Any]],
                    **sections: Any) -> "Problem":
        """A problem whose desired profiles are numpy arrays on the grid, no files.

        ``axes`` maps an axis name to ``{"mass": m, "stiffness": k, "damping": d}`` (or
        ``"damping_ratio": zeta`` instead of ``"damping"``); ``k`` and ``d`` are arrays of N + 1
        samples at t_n = n / rate_hz, and duration_s = N / rate_hz. Any other form of a desired
        signal (a breakpoint list, a mapping) is accepted too. ``sections`` are further top-level
        fields (``design``, ``simulation``, ...). Bad values raise :class:`InputError`.
        """
        data: Dict[str, Any] = {"name": name, "rate_hz": rate_hz, "beta": beta, "axes": {}, **sections}
        n_samples = None
        for axis, spec in axes.items():
            if not isinstance(spec, Mapping):
                raise InputError(f"axes.{axis}", type(spec).__name__, "must be a mapping")
            entry = dict(spec)
            for key in ("stiffness", "damping"):
                val = entry.get(key)
                if isinstance(val, np.ndarray):
                    if val.ndim != 1 or val.size < 2:
                        raise InputError(f"axes.{axis}.{key}", f"shape {val.shape}",
                                         "must be a one-dimensional array of at least 2 samples")
                    if n_samples is None:
                        n_samples = val.size
                    elif val.size != n_samples:
                        raise InputError(f"axes.{axis}.{key}", f"{val.size} samples",
                                         f"every array must have the same length ({n_samples})")
                    entry[key] = {"samples": val}
            data["axes"][axis] = entry
        if "duration_s" not in data:
            if n_samples is None:
                raise InputError("duration_s", None, "needed when no desired signal is an array")
            data["duration_s"] = (n_samples - 1) / float(rate_hz) if float(rate_hz) > 0 else 0.0
        return problem_from_dict(data, source=name)


def _resolve(csv: str, base: Path) -> Path:
    path = Path(csv)
    return (path if path.is_absolute() else base / path).resolve()


class _FieldError(Exception):
    """Raised inside validation for errors found after pydantic's own checks (file contents);
    not a ValueError, so pydantic passes it through; :func:`problem_from_dict` reports it."""

    def __init__(self, field: str, value: object, reason: str):
        super().__init__(reason)
        self.field, self.value, self.reason = field, value, reason


# ------------------------------------------------------------------ loading
def _field_name(loc: tuple) -> str:
    parts = [str(p) for p in loc if not str(p).startswith(_FORM)]
    return ".".join(parts) if parts else "problem"


def _short_value(value: object) -> object:
    """The offending value as it goes into a one-line message (long sequences summarised)."""
    if isinstance(value, dict):
        return "{...}"
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape}"
    if isinstance(value, (list, tuple)) and len(repr(value)) > 120:
        return f"a sequence of {len(value)} items"
    return value


def problem_from_dict(data: object, source: str = "problem", base_dir: str | Path | None = None) -> Problem:
    """Validate a mapping into a :class:`Problem`.

    Parameters
    ----------
    data : object
        The parsed problem file (must be a mapping).
    source : str, optional
        Field name used when ``data`` is not a mapping.
    base_dir : str or Path, optional
        Directory CSV files of desired signals are relative to (default: the working directory;
        :func:`load_problem` passes the problem file's directory).

    Returns
    -------
    Problem

    Raises
    ------
    InputError
        On the first bad field, naming the field and the value.
    """
    if not isinstance(data, dict):
        raise InputError(source, type(data).__name__, "a problem file must be a YAML mapping")
    try:
        return Problem.model_validate(data, context={"base_dir": str(base_dir) if base_dir else None})
    except _FieldError as exc:
        raise InputError(exc.field, _short_value(exc.value), exc.reason) from None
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
        raise InputError(_field_name(loc), _short_value(value), msg) from None


def _signal_holders(data: object) -> List[Tuple[dict, str]]:
    """(mapping, key) of every place a problem mapping may hold a signal with a ``csv`` file: the
    axes' stiffness and damping, the ``loop1d`` reference and force."""
    out: List[Tuple[dict, str]] = []
    if not isinstance(data, dict):
        return out
    axes = data.get("axes")
    for ax in (axes.values() if isinstance(axes, dict) else []):
        if isinstance(ax, dict):
            out += [(ax, "stiffness"), (ax, "damping")]
    loop = data.get("loop1d")
    if isinstance(loop, dict):
        out += [(loop, "reference"), (loop, "force")]
    return out


def csv_files(data: object) -> List[Path]:
    """The CSV paths of the signals of a problem mapping (desired profiles, ``loop1d`` reference
    and force; as written, each once)."""
    out: List[Path] = []
    for holder, key in _signal_holders(data):
        sig = holder.get(key)
        if isinstance(sig, dict) and isinstance(sig.get("csv"), str) and sig["csv"]:
            out.append(Path(sig["csv"]))
    return list(dict.fromkeys(out))


def absolute_csv_paths(data: dict, base_dir: str | Path) -> dict:
    """A deep copy of a problem mapping whose ``csv`` paths of desired signals are absolute
    (relative ones taken from ``base_dir``): for code that validates the mapping elsewhere, such
    as the sweep's worker processes."""
    out = copy.deepcopy(data)
    for holder, key in _signal_holders(out):
        sig = holder.get(key)
        if isinstance(sig, dict) and isinstance(sig.get("csv"), str) and sig["csv"]:
            path = Path(sig["csv"])
            if not path.is_absolute():
                sig["csv"] = str((Path(base_dir) / path).resolve())
    return out


def load_problem(path: str | Path) -> Problem:
    """Read and validate a YAML problem file (strict, bounded loader: :mod:`vicopt.yamlsafe`)."""
    from .yamlsafe import load_yaml

    p = Path(path)
    return problem_from_dict(load_yaml(p, "problem file"), source=str(p), base_dir=p.resolve().parent)
