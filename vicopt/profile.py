"""The one value that flows through vicopt: a sampled impedance profile.

A :class:`Profile` holds the controller grid t_n = n dt [s] and, per axis, the stiffness k_n
[N/m] (N m/rad for rotations), damping d_n [N s/m] and the constant mass m [kg]. Filters and the
designer make profiles, :mod:`vicopt.conditions` judges them, the simulation runs them and the
exporters write them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Dict, Mapping, Optional

import numpy as np

from .errors import InputError

#: Axis names in the order used everywhere (and in 6x6 matrices of the exporters).
AXIS_ORDER = ("x", "y", "z", "rx", "ry", "rz")


@dataclass(frozen=True)
class AxisProfile:
    """One axis of a profile.

    Attributes
    ----------
    k : ndarray, shape (N + 1,)
        Stiffness samples [N/m].
    d : ndarray, shape (N + 1,)
        Damping samples [N s/m].
    mass : float
        Constant virtual mass m [kg].
    extra : dict of ndarray, shape (N + 1,) each
        Further per-sample series, e.g. ``gamma`` (switching variable, -) or ``b`` (the V3
        storage parameter b(t) [N s/m], paper (20)).
    """

    k: np.ndarray
    d: np.ndarray
    mass: float
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class Profile:
    """Sample times and per-axis impedance.

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        Sample times [s], uniform grid starting at 0.
    axes : dict of AxisProfile
        Keyed by axis name (``x``, ``y``, ``z``, ``rx``, ``ry``, ``rz``), in :data:`AXIS_ORDER`.
    meta : dict
        Free-form provenance (method, storage, problem name, ...).
    """

    t: np.ndarray
    axes: Dict[str, AxisProfile]
    meta: Dict[str, object] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """Sample period [s].

        Raises
        ------
        InputError
            A profile of fewer than two samples has no sample period.
        """
        if len(self.t) < 2:
            raise InputError("profile", f"{len(self.t)} sample(s)", "has no sample period (needs at least 2 samples)")
        return float(self.t[1] - self.t[0])

    @property
    def n_samples(self) -> int:
        return len(self.t)

    def axis(self, name: str) -> AxisProfile:
        """The :class:`AxisProfile` of axis ``name`` (KeyError if the profile has no such axis)."""
        return self.axes[name]

    def with_meta(self, **meta: object) -> "Profile":
        """A copy of the profile with ``meta`` updated by the keyword arguments (arrays shared)."""
        return replace(self, meta={**self.meta, **meta})

    def gamma(self, name: str, k_lo: Optional[float] = None, k_hi: Optional[float] = None) -> np.ndarray:
        """The paper's switching variable of one axis, gamma = (k - k_lo) / (k_hi - k_lo).

        With the default bounds (min and max of this axis's k) this is the two-level gamma of
        paper (15) for a profile between two levels.

        Parameters
        ----------
        name : str
            Axis name.
        k_lo, k_hi : float, optional
            Stiffness of gamma = 0 and gamma = 1 [N/m]; default the axis's min and max.

        Returns
        -------
        ndarray, shape (N + 1,)
            gamma [-]; zeros where k_hi <= k_lo (constant stiffness).
        """
        k = self.axes[name].k
        lo = float(np.min(k)) if k_lo is None else k_lo
        hi = float(np.max(k)) if k_hi is None else k_hi
        if hi - lo <= 0:
            return np.zeros_like(k)
        return (k - lo) / (hi - lo)
