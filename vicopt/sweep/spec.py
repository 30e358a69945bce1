"""Sweep files (YAML)::

    name: beta-damping
    base: ../problems/paper_1d.yaml   # problem file the cases vary (relative to this file)
    task: filter                      # filter | solve | simulate | loop1d (compare's 1-D loop)
    methods: [v2, v4, v4-smooth]      # methods run on every case (task-specific names)
    mode: grid                        # grid: every combination; random: `samples` draws
    samples: 200                      # random mode only
    seed: 0                           # random mode only
    parameters:                       # dotted paths into the problem (list indexes allowed)
      beta: [5, 10, 20]                         # grid: list of values
      axes.x.damping_ratio: {low: 0.05, high: 1.0}          # random: uniform
      axes.x.stiffness.1.1: {low: 5, high: 200, log: true}  # random: log-uniform
    workers: 2                        # local processes (default: cores)

In grid mode every parameter is a list; in random mode a parameter is either a list (drawn
uniformly among its values) or a {low, high, log} range.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import InputError
from ..yamlsafe import load_yaml


class Range(BaseModel):
    """A parameter range of a random sweep: ``low`` < ``high``, drawn uniformly, or log-uniformly with ``log`` (then
    ``low`` > 0)."""
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)
    low: float
    high: float
    log: bool = False

    @model_validator(mode="after")
    def _order(self) -> "Range":
        if not self.high > self.low:
            raise ValueError(f"high must exceed low (got low {self.low!r}, high {self.high!r})")
        if self.log and self.low <= 0:
            raise ValueError(f"log range needs low > 0 (got {self.low!r})")
        return self


Value = Union[float, int, str, bool]


class SweepSpec(BaseModel):
    """A validated sweep file."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)
    name: str = Field(min_length=1)
    base: str = Field(description="problem file, relative to the sweep file")
    task: Literal["filter", "solve", "simulate", "loop1d"] = "filter"
    methods: List[str] = Field(min_length=1)
    mode: Literal["grid", "random"] = "grid"
    samples: int = Field(default=100, ge=1)
    seed: int = 0
    parameters: Dict[str, Union[List[Value], Range]] = Field(min_length=1)
    workers: Optional[int] = Field(default=None, ge=1)
    source_dir: str = Field(default=".", exclude=True)

    @model_validator(mode="after")
    def _shape(self) -> "SweepSpec":
        for key, val in self.parameters.items():
            if isinstance(val, list) and not val:
                raise ValueError(f"parameters.{key}: needs at least one value")
            if self.mode == "grid" and isinstance(val, Range):
                raise ValueError(f"parameters.{key}: grid mode needs a list of values, not a range")
        return self

    @property
    def base_path(self) -> Path:
        return (Path(self.source_dir) / self.base).resolve()


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file.

    Raises
    ------
    InputError
        Not a YAML mapping, or the first bad field (named, with its value).
    """
    p = Path(path)
    data = load_yaml(p, "sweep file")
    if not isinstance(data, dict):
        raise InputError("sweep file", str(p), "must be a YAML mapping")
    try:
        return SweepSpec.model_validate({**data, "source_dir": str(p.resolve().parent)})
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err.get("loc", ())) or "sweep"
        msg = err["msg"].removeprefix("Value error, ")
        if err.get("type") == "extra_forbidden":
            msg = "unknown key"
        value = err.get("input")
        raise InputError(loc, "{...}" if isinstance(value, dict) else value, msg) from None
