"""Optional problem-file sections for the closed-loop simulation (``vicopt simulate``).

This module is part of the problem model (``vicopt.problem`` validates these sections), so it
holds validated data only and imports nothing from ``vicopt.sim``: the simulation depends on the
problem model, never the reverse.

Schema (all sections optional; SI units)::

    robot:
      urdf: robots/iiwa14.urdf           # relative to the working directory or the repository
      tool_frame: iiwa_link_ee_kuka
      tool_offset_m: [0, 0, 0.10]        # tool point (needle tip) in the tool frame [m]
      q_seed_rad: [0, 0.6, 0, -1.5, 0, 1.0, 0]   # IK seed and null-space posture [rad]
      armature_kg_m2: [3.38, 3.38, 3.38, 3.38, 1.32, 1.16, 1.16]  # optional rotor inertia [kg m^2]
      payload_kg: 0.0                    # model error: point mass at the tool point, unknown to the controller [kg]
    environment:
      type: needle                       # none | wall | needle
      surface_point_m: [0.55, 0, 0.25]   # a point of the phantom surface / wall [m]
      direction: [0, 0, -1]              # insertion direction / wall inward normal (unit)
      layers: [{name, thickness_m, stiffness_n_per_m, puncture_force_n, cutting_force_n,
                friction_n_per_m, desired_stiffness_n_per_m}, ...]
      desired_outside_n_per_m: 1000      # depth-triggered desired stiffness before the phantom
      desired_extraction_n_per_m: 3000   # ... once the reference starts extracting
    trajectory:
      waypoints: [[0, -0.03], [1, -0.03], [21, 0.05], ...]  # (t [s], depth [m]), min-jerk between
      initial_error_m: [0, 0, 0]         # start offset of the tool point from the reference [m]
    simulation:
      method: v4-smooth                  # default profile method (raw | v2 | v4 | v4-smooth | offline)
      trigger: depth                     # depth | time: desired level from the tip's layer or from `axes`
      storage: v4                        # v1 | v2 | v4: storage function of the balance
      substeps: 2                        # integration sub-steps per control period
      hold: torque                       # torque | impedance: what the controller holds over a period
      tank:                              # energy-tank baseline (method tank), one tank per x, y, z
        initial_energy_j: 0.05           # T(0) [J]
        threshold_j: 0.001               # epsilon [J]: below it the stiffness variation is blocked
        max_energy_j: 0.5                # T_max [J]: above it dissipated energy is not stored
        hard_cap: false                  # true: T is also clipped to T_max (excess discarded)
      ...

Every key is validated on load (``extra="forbid"``); :class:`~vicopt.errors.InputError` names a
bad key and value like any other problem field.
"""

from __future__ import annotations

from typing import List, Literal, Optional, Tuple

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

#: Largest number of tissue layers (the compiled step's capacity).
MAX_LAYERS = 6

Vec3 = Tuple[float, float, float]
Vec7 = Tuple[float, float, float, float, float, float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class RobotSpec(_Strict):
    """The simulated robot."""

    urdf: str = Field(default="robots/iiwa14.urdf", description="URDF path (working directory, then repository)")
    tool_frame: str = Field(default="iiwa_link_ee_kuka", description="frame the tool is attached to")
    tool_offset_m: Vec3 = Field(default=(0.0, 0.0, 0.10), description="tool point in the tool frame [m]")
    q_seed_rad: Vec7 = Field(default=(0.0, 0.6, 0.0, -1.5, 0.0, 1.0, 0.0),
                             description="IK seed and null-space posture [rad]")
    armature_kg_m2: Optional[Vec7] = Field(default=None, description="reflected rotor inertia per joint "
                                           "(Pinocchio model.armature) [kg m^2]; default none, as the URDF")

    payload_kg: float = Field(default=0.0, ge=0, le=50, description="point mass at the tool point carried by "
                              "the simulated robot but not in the controller's model (model error) [kg]")

    @field_validator("armature_kg_m2")
    @classmethod
    def _armature(cls, v):
        if v is not None and any(a < 0 for a in v):
            raise ValueError("armature must be >= 0")
        return v


class LayerSpec(_Strict):
    """One tissue layer of the needle phantom (Okamura et al. 2004 style, see vicopt.sim.tissue)."""

    name: str = Field(min_length=1)
    thickness_m: float = Field(gt=0, description="layer thickness [m] (the last layer extends further)")
    stiffness_n_per_m: float = Field(gt=0, description="pre-puncture stiffness [N/m]")
    puncture_force_n: float = Field(gt=0, description="puncture threshold force [N]")
    cutting_force_n: float = Field(ge=0, description="cutting force while advancing [N]")
    friction_n_per_m: float = Field(ge=0, description="shaft friction per inserted length [N/m]")
    desired_stiffness_n_per_m: Optional[float] = Field(default=None, ge=0,
                                                       description="depth-triggered desired stiffness [N/m]")


class EnvironmentSpec(_Strict):
    """What the tool point touches."""

    type: Literal["none", "wall", "needle"] = "none"
    surface_point_m: Vec3 = Field(default=(0.55, 0.0, 0.25), description="point of the surface [m]")
    direction: Vec3 = Field(default=(0.0, 0.0, -1.0), description="insertion direction / wall inward normal")
    layers: List[LayerSpec] = Field(default_factory=list, max_length=MAX_LAYERS)
    velocity_scale_m_s: float = Field(default=1e-3, gt=0, description="dv of the cutting/friction laws [m/s]")
    wall_stiffness_n_per_m: float = Field(default=1e4, ge=0, description="wall spring [N/m]")
    wall_damping_n_s_per_m: float = Field(default=0.0, ge=0, description="wall damper [N s/m]")
    desired_outside_n_per_m: Optional[float] = Field(default=None, ge=0,
                                                     description="depth-triggered desired k before the phantom [N/m]")
    desired_extraction_n_per_m: Optional[float] = Field(default=None, ge=0,
                                                        description="depth-triggered desired k while extracting [N/m]")

    @field_validator("direction")
    @classmethod
    def _unit(cls, v: Vec3) -> Vec3:
        n = sum(c * c for c in v) ** 0.5
        if n < 1e-9:
            raise ValueError("direction must be a non-zero vector")
        return tuple(c / n for c in v)

    @model_validator(mode="after")
    def _layers(self) -> "EnvironmentSpec":
        if self.type == "needle" and not self.layers:
            raise ValueError("a needle environment needs at least one layer")
        return self


class TrajectorySpec(_Strict):
    """Reference of the tool point along the environment direction."""

    waypoints: List[Tuple[float, float]] = Field(default_factory=lambda: [(0.0, 0.0)], min_length=1,
                                                 description="(t [s], depth [m]) points; min-jerk between")
    initial_error_m: Vec3 = Field(default=(0.0, 0.0, 0.0), description="tool start minus reference [m]")

    @field_validator("waypoints")
    @classmethod
    def _times(cls, v):
        if v[0][0] != 0.0:
            raise ValueError(f"first waypoint time must be 0 s (got {v[0][0]!r})")
        for i in range(1, len(v)):
            if not v[i][0] > v[i - 1][0]:
                raise ValueError(f"waypoint times must increase strictly (got {v[i - 1][0]!r} then {v[i][0]!r})")
        return v


class TankSpec(_Strict):
    """Energy-tank baseline settings (``--method tank``; :mod:`vicopt.tank`), per translation axis.

    Defaults: for the needle scenario the stiffness step at the skin puncture (1000 -> 3500 N/m at
    an error of about 3 mm) costs the tank about 1/2 dk e^2 = 11 mJ; T(0) = 50 mJ pays for it and
    for the later changes, epsilon = 1 mJ is the reserve, T_max = 0.5 J bounds what the tank can
    later give back (Ferraguti et al. 2013 leave these to the designer).
    """

    initial_energy_j: float = Field(default=0.05, ge=0, description="T(0) [J]")
    threshold_j: float = Field(default=1e-3, gt=0, description="epsilon [J]: blocked below it")
    max_energy_j: float = Field(default=0.5, gt=0, description="T_max [J]: no storing above it")
    hard_cap: bool = Field(default=False, description="also clip T to T_max after every period")

    @model_validator(mode="after")
    def _order(self) -> "TankSpec":
        if self.max_energy_j < self.threshold_j:
            raise ValueError(f"max_energy_j must be >= threshold_j (got {self.max_energy_j!r} < {self.threshold_j!r})")
        return self


class SimulationSpec(_Strict):
    """Controller and integration settings of ``vicopt simulate``."""

    method: Literal["raw", "v2", "v4", "v4-smooth", "offline", "tank"] = Field(
        default="v4-smooth", description="default profile method")
    trigger: Literal["depth", "time"] = Field(default="depth", description="depth- or time-triggered desired profile")
    storage: Literal["v1", "v2", "v4"] = Field(default="v4", description="storage function of the balance")
    substeps: int = Field(default=2, ge=1, le=64, description="semi-implicit Euler sub-steps per control period")
    hold: Literal["torque", "impedance"] = Field(
        default="torque", description="held over a period: the joint torque of t_n, or only the impedance "
                                      "(k_n, d_n) with the law re-evaluated at every sub-step")
    rotation_stiffness_n_m_per_rad: float = Field(default=150.0, gt=0, description="K_o [N m/rad]")
    rotation_damping_ratio: float = Field(default=1.0, ge=0, description="zeta_o: D_o = 2 zeta_o sqrt(K_o M_o)")
    rotation_inertia_kg_m2: float = Field(default=0.5, gt=0, description="M_o [kg m^2]")
    null_damping_n_m_s_per_rad: float = Field(default=2.0, ge=0, description="null-space joint damping [N m s/rad]")
    null_stiffness_n_m_per_rad: float = Field(default=5.0, ge=0, description="null-space posture stiffness [N m/rad]")
    gravity: bool = Field(default=True, description="gravity on (9.81 m/s^2 along -z)")
    tank: TankSpec = Field(default_factory=TankSpec, description="energy-tank baseline settings")
