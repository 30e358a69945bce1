"""The passivity checker: margins of the V1, V2, V3 and V4 conditions on a sampled profile.

Conditions (scalar form per axis, paper numbering; a margin is the left-hand side, >= 0 holds;
the formulas are those of :mod:`vicopt.formulas`, shared with the filters and the designer):

======== ===================================================== ===============================
storage  condition                                             scale (tolerance reference)
======== ===================================================== ===============================
V1 (3)   ``(5)``  -kdot >= 0   (only non-increasing stiffness)  2 d k / m   [N/(m s)]
         ``d>=0`` d >= 0                                         d           [N s/m]
V2 (10)  ``(12)`` d - alpha m >= 0                               d           [N s/m]
         ``(13)`` 2 alpha k - kdot - alpha ddot >= 0             2 alpha k   [N/(m s)]
V4 (28)  ``(29)`` k - ddot >= 0                                  k           [N/m]
         ``(30)`` 2 (d/m)(k - ddot) - kdot + dddot >= 0          2 d k / m   [N/(m s)]
V3 (23)  ``(25)`` c = k + b (d - b)/m - bdot >= 0                k           [N/m]
         ``(26)`` d - b >= 0  (every sample, the ends included)  d           [N s/m]
         ``(27)`` (b/m)(k - bdot) - cdot/2 >= 0                  b k / m     [N/(m s)]
         ``b>0``  b > 0 (Lemma 1 needs b >= b_min > 0; every     d           [N s/m]
                  sample)
======== ===================================================== ===============================

What a controller replays is the samples, so derivatives are taken on the controller grid:
first derivatives by central differences (x_{n+1} - x_{n-1}) / (2 dt), second derivatives by the
three-point difference (x_{n+1} - 2 x_n + x_{n-1}) / dt^2, both at the interior samples
n = 1 .. N-1, the only ones where central differences exist; V3's (26) and b > 0 need no
difference and are checked at every sample n = 0 .. N (a storage whose b exceeds d at t_0 or
t_N is no member of the family (23) there either). cdot in (27) is formed from these
(cdot = kdot + [bdot (d - b) + b (ddot - bdot)]/m - bddot), so that V3 with b = d gives exactly
half of (30) and V3 with b = alpha m gives half of (13). The d-double-dot term of (30) is kept:
this is what catches the paper's filter (36) on stiffness decreases (docs/conditions-and-filters.md §4).

Tolerance: a condition holds at sample n when ``margin_n >= -rtol * s_n``, with s_n the scale in
the table above floored at 1e-6 of its largest value on the axis (so that a zero scale, e.g.
d = 0, does not make the test exact to the last bit). The default ``rtol = 1e-6`` absorbs
floating-point rounding of the differences and nothing else: a profile built on the grid to
satisfy the conditions passes, a discretisation error of an ODE-based design does not.

Where a condition's scale is 0 at every sample of an axis (alpha = 0 in (13), d = 0 throughout
in (5) and (30), k = 0 throughout), the floor is 1e-300 and the condition must hold exactly
(that verdict is the same as without a tolerance: nothing is allowed for). The relative margin
reported there (``ConditionMargin.relative``, the ``relative`` column of ``vicopt check``) is not
margin / 1e-300 (values like -1e288) but the margin over the *reference scale*: the same scale
formula with the quantities that are 0 replaced by their one-sample values (:func:`_references`):
alpha by 1/(2 dt), d and b by m/(2 dt) at the samples where they are 0, k by m/(2 dt^2) there.
For (13) with alpha = 0, and for (5) and (30) with d = 0, that is 2 alpha k -> k/dt and
2 d k/m -> k/dt, so the relative margin is -kdot dt / k = -(k_{n+1} - k_{n-1}) / (2 k_n): the rise
per sample relative to k (about 1e-12 for a rounding residual, 1e-9 for a rise of 1e-9 k per
sample). Only the reported number and the ranking of the worst sample use it.

alpha (V2) is one scalar for all axes: min over axes and samples of d / max over axes of m
(Kronander and Billard, paper Section III-A), unless given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import Dict, List, Optional

import numpy as np

from . import formulas
from .errors import InputError
from .profile import AxisProfile, Profile

STORAGES = ("v1", "v2", "v3", "v4")
DEFAULT_RTOL = 1e-6


# ----------------------------------------------------------------- derivatives
def central_first(x: np.ndarray, dt: float) -> np.ndarray:
    """(x_{n+1} - x_{n-1}) / (2 dt) at n = 1 .. N-1."""
    return (x[2:] - x[:-2]) / (2.0 * dt)


def central_second(x: np.ndarray, dt: float) -> np.ndarray:
    """(x_{n+1} - 2 x_n + x_{n-1}) / dt^2 at n = 1 .. N-1."""
    return (x[2:] - 2.0 * x[1:-1] + x[:-2]) / (dt * dt)


def held_rate(x: np.ndarray, dt: float) -> np.ndarray:
    """Central-difference rate at every sample, the profile held constant outside [t_0, t_N].

    Used where a derivative is needed at all samples (storage values on state trajectories).
    """
    padded = np.concatenate(([x[0]], x, [x[-1]]))
    return (padded[2:] - padded[:-2]) / (2.0 * dt)


# ----------------------------------------------------------------- results
class BSource(str, Enum):
    """Where the V3 storage parameter b(t) of a margin came from (empty for V1, V2, V4).

    A ``str`` enum: it compares equal to, and serialises to JSON as, its text.
    """

    NONE = ""
    PROFILE = "b from profile"
    DAMPING = "b = d"
    ALPHA_M = "b = alpha m"


class WorstSample:
    """The worst entry of a margin series: ``margin`` at times ``t`` [s] (per sample, or per
    period with ``t`` its start), ranked by :meth:`_ranking` (the margin itself unless a
    subclass ranks by a scaled one). Shared by :class:`ConditionMargin` and
    :class:`vicopt.sampled.SampledAxis`."""

    t: np.ndarray
    margin: np.ndarray

    def _ranking(self) -> np.ndarray:
        return self.margin

    @cached_property
    def index_min(self) -> int:
        """Index of the worst entry (smallest ranking)."""
        return int(np.argmin(self._ranking()))

    @property
    def min_margin(self) -> float:
        """The margin of the worst entry (the series' unit)."""
        return float(self.margin[self.index_min])

    @property
    def t_min(self) -> float:
        """Time of the worst entry [s]."""
        return float(self.t[self.index_min])


@dataclass(frozen=True)
class ConditionMargin(WorstSample):
    """Margin of one condition on one axis, at the interior samples (V3's (26) and b > 0: at
    every sample).

    ``margin`` and ``scale`` have shape (N - 1,) ((N + 1,) for those two) and the unit given in
    the module table;
    ``t`` are their sample times [s].
    """

    axis: str
    storage: str
    condition: str
    formula: str
    t: np.ndarray
    margin: np.ndarray
    scale: np.ndarray
    rtol: float
    note: BSource = BSource.NONE
    #: the reference scale of the relative margin where ``scale`` is 0 at every sample (module
    #: docstring); None: the scale itself
    reference: Optional[np.ndarray] = None

    @staticmethod
    def _floor(scale: np.ndarray) -> np.ndarray:
        top = float(np.max(np.abs(scale))) if scale.size else 0.0
        return np.maximum(np.abs(scale), max(1e-6 * top, 1e-300))

    @cached_property
    def _floored_scale(self) -> np.ndarray:
        return self._floor(self.scale)

    @property
    def zero_scale(self) -> bool:
        """The scale is 0 at every sample: the tolerance is 0 and :attr:`relative` refers to
        the reference scale."""
        return self.reference is not None and not np.any(self.scale)

    @cached_property
    def relative(self) -> np.ndarray:
        """margin / scale (dimensionless); margin / reference scale where the scale is 0 at
        every sample (module docstring)."""
        if self.reference is not None and self.zero_scale:
            return self.margin / self._floor(self.reference)
        return self.margin / self._floored_scale

    def _ranking(self) -> np.ndarray:
        return self.relative  # the worst sample is the one of smallest relative margin

    @property
    def min_relative(self) -> float:
        return float(self.relative[self.index_min])

    @property
    def holds(self) -> bool:
        if self.condition == "b>0":
            return bool(np.all(self.margin > 0))
        return bool(np.all(self.margin >= -self.rtol * self._floored_scale))

    @property
    def n_violations(self) -> int:
        if self.condition == "b>0":
            return int(np.sum(self.margin <= 0))
        return int(np.sum(self.margin < -self.rtol * self._floored_scale))


@dataclass(frozen=True)
class Certificate:
    """The checker's verdict on a profile for one storage function."""

    storage: str
    rtol: float
    alpha: Optional[float]
    margins: List[ConditionMargin] = field(default_factory=list)

    @property
    def holds(self) -> bool:
        return all(m.holds for m in self.margins)

    def min_relative(self) -> Dict[str, float]:
        """Worst relative margin per condition over all axes."""
        out: Dict[str, float] = {}
        for m in self.margins:
            out[m.condition] = min(out.get(m.condition, np.inf), m.min_relative)
        return out

    def rows(self) -> List[Dict[str, object]]:
        """One summary row per axis and condition (for printing and JSON reports); ``relative_to``
        says what ``min_relative`` is relative to: ``"scale"``, or ``"reference"`` where the
        scale is 0 at every sample of the axis (module docstring)."""
        return [{"axis": m.axis, "condition": m.condition, "formula": m.formula,
                 "min_margin": m.min_margin, "t_min_s": m.t_min, "min_relative": m.min_relative,
                 "violations": m.n_violations, "holds": m.holds, "note": m.note.value,
                 "relative_to": "reference" if m.zero_scale else "scale"}
                for m in self.margins]


# ----------------------------------------------------------------- conditions
def profile_alpha(profile: Profile) -> float:
    """alpha [1/s] of V2 for this profile: min over axes, samples of d / max over axes of m."""
    dmin = min(float(np.min(a.d)) for a in profile.axes.values())
    mmax = max(a.mass for a in profile.axes.values())
    return dmin / mmax


def _rows(terms):
    return [(name, formulas.FORMULAS[name], margin, scale) for name, (margin, scale) in terms.items()]


def _v1(k, d, m, dt):
    return _rows(formulas.v1(k[1:-1], d[1:-1], central_first(k, dt), m))


def _v2(k, d, m, dt, alpha):
    return _rows(formulas.v2(k[1:-1], d[1:-1], central_first(k, dt), central_first(d, dt), m, alpha))


def _v4(k, d, m, dt):
    return _rows(formulas.v4(k[1:-1], d[1:-1], central_first(k, dt), central_first(d, dt), central_second(d, dt), m))


def _v3(k, d, b, m, dt):
    rows = _rows(formulas.v3(k[1:-1], d[1:-1], b[1:-1], central_first(k, dt), central_first(d, dt),
                             central_first(b, dt), central_second(b, dt), m))
    # (26) and b > 0 at every sample n = 0 .. N (rows of N + 1 entries; the others N - 1)
    rows = [r if r[0] != "(26)" else (r[0], r[1], d - b, d) for r in rows]
    return rows + [("b>0", "b > 0", b, d)]


def _references(k: np.ndarray, d: np.ndarray, b: Optional[np.ndarray], m: float, dt: float, alpha: float):
    """The inputs of the reference scales (module docstring): alpha = 0 replaced by 1/(2 dt) [1/s],
    d and b by m/(2 dt) [N s/m] and k by m/(2 dt^2) [N/m] at the samples where they are 0."""
    d_ref, k_ref = m / (2.0 * dt), m / (2.0 * dt * dt)
    k2, d2 = np.where(k == 0.0, k_ref, k), np.where(d == 0.0, d_ref, d)
    b2 = None if b is None else np.where(b == 0.0, d_ref, b)
    return k2, d2, b2, (alpha if alpha != 0.0 else 1.0 / (2.0 * dt))


def _axis_margins(name: str, ax: AxisProfile, t: np.ndarray, dt: float, storage: str,
                  alpha: float, rtol: float) -> List[ConditionMargin]:
    k, d, m = ax.k, ax.d, ax.mass
    ti = t[1:-1]

    def rows_of(k, d, b, alpha):
        if storage == "v1":
            return _v1(k, d, m, dt)
        if storage == "v2":
            return _v2(k, d, m, dt, alpha)
        if storage == "v4":
            return _v4(k, d, m, dt)
        return _v3(k, d, b, m, dt)

    def wrap(b, note=BSource.NONE):
        items = rows_of(k, d, b, alpha)
        refs = [None] * len(items)
        if any(not np.any(sc) for _, _, _, sc in items):  # a scale 0 at every sample: reference scales
            refs = [sc for _, _, _, sc in rows_of(*_references(k, d, b, m, dt, alpha))]
        # V3's (26) and b > 0 rows have every sample (N + 1 entries), the others the interior ones
        return [ConditionMargin(name, storage, c, f, t if len(mg) == len(t) else ti, mg, sc, rtol, note, ref)
                for (c, f, mg, sc), ref in zip(items, refs, strict=True)]

    if storage != "v3":
        return wrap(None)
    # V3: b(t) from the profile if it carries one, else the better of b = d (V4) and b = alpha m (V2)
    if "b" in ax.extra:
        return wrap(np.asarray(ax.extra["b"], float), BSource.PROFILE)
    candidates = [wrap(d, BSource.DAMPING), wrap(np.full_like(d, alpha * m), BSource.ALPHA_M)]
    for margins in candidates:
        if all(x.holds for x in margins):
            return margins
    return max(candidates, key=lambda c: min(x.min_relative for x in c))


def check(profile: Profile, storage: str, rtol: float = DEFAULT_RTOL,
          alpha: Optional[float] = None) -> Certificate:
    """Evaluate the conditions of one storage function on every axis of a profile.

    Parameters
    ----------
    profile : Profile
        Samples on a uniform grid (at least 3 samples).
    storage : {"v1", "v2", "v3", "v4"}
        Storage function whose conditions are checked (paper (3), (10), (23), (28)).
    rtol : float
        Relative tolerance (see module docstring).
    alpha : float, optional
        alpha of V2 (and of the b = alpha m candidate of V3) [1/s]; default
        :func:`profile_alpha`.

    Returns
    -------
    Certificate
        Per axis and condition margins; ``holds`` when every condition holds everywhere.
    """
    if storage not in STORAGES:
        raise InputError("storage", storage, f"must be one of {', '.join(STORAGES)}")
    if profile.n_samples < 3:
        raise InputError("profile", profile.n_samples, "needs at least 3 samples for central differences")
    a = profile_alpha(profile) if alpha is None else float(alpha)
    dt = profile.dt
    margins: List[ConditionMargin] = []
    for name, ax in profile.axes.items():
        margins.extend(_axis_margins(name, ax, profile.t, dt, storage, a, rtol))
    return Certificate(storage=storage, rtol=rtol, alpha=a if storage in ("v2", "v3") else None,
                       margins=margins)
