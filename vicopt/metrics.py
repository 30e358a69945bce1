"""Tracking metrics of a profile against the desired one.

- ISE: sum over axes of int ((kbar - k) / (max kbar - min kbar))^2 dt [s], the trapezoidal rule
  on the grid. For a two-level profile this is int (gammabar - gamma)^2 dt, the cost of
  docs/conditions-and-filters.md §5.
- Step times: for every change of the desired stiffness of an axis, the time [s] from the switch
  sample until k first covers ``fraction`` of the step (before the next switch); NaN when it
  never does.
- Per-switch figures (step times, the designer's lead and arrival times) are listed one by one up
  to :data:`MAX_LISTED` switches and summarised beyond (:func:`summarise`: count, worst, median,
  not reached), so that reports on continuous profiles (a switch at nearly every sample) stay
  small.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

import numpy as np

from .profile import Profile


@dataclass(frozen=True)
class StepTime:
    axis: str
    t_switch: float
    k_from: float
    k_to: float
    time: float  # [s], NaN if not reached before the next switch


def ise(profile: Profile, desired: Profile) -> float:
    """Normalised integral squared stiffness error [s] (see module docstring)."""
    total = 0.0
    for name, des in desired.axes.items():
        span = float(np.max(des.k) - np.min(des.k))
        if span <= 0:
            continue
        err = ((des.k - profile.axes[name].k) / span) ** 2
        total += float(np.sum(0.5 * (err[1:] + err[:-1]) * np.diff(profile.t)))
    return total


def step_times(profile: Profile, desired: Profile, fraction: float = 0.9) -> List[StepTime]:
    """Time to reach ``fraction`` of each desired stiffness step, per axis.

    Parameters
    ----------
    profile : Profile
        The profile judged (filtered or designed).
    desired : Profile
        The desired profile on the same grid; each change of its k is a step.
    fraction : float, optional
        Fraction of the step to reach, in (0, 1]; 0.9 gives the time to 90 %.

    Returns
    -------
    list of StepTime
        One per step and axis; ``time`` [s] from the step to the first sample at or beyond the
        target before the next step, NaN when not reached.
    """
    out: List[StepTime] = []
    t = profile.t
    for name, des in desired.axes.items():
        kbar, k = des.k, profile.axes[name].k
        switches = np.flatnonzero(np.diff(kbar) != 0) + 1
        bounds = list(switches) + [len(kbar)]
        for j, s in enumerate(switches):
            k_from, k_to = float(kbar[s - 1]), float(kbar[s])
            target = k_from + fraction * (k_to - k_from)
            seg = k[s:bounds[j + 1]]
            hit = np.flatnonzero(seg >= target) if k_to > k_from else np.flatnonzero(seg <= target)
            time = float(t[s + hit[0]] - t[s]) if hit.size else float("nan")
            out.append(StepTime(name, float(t[s]), k_from, k_to, time))
    return out


#: Per-switch figures are listed individually up to this many (per axis), summarised beyond.
MAX_LISTED = 20


def summarise(values: Sequence[float], times: Optional[Sequence[float]] = None) -> Dict[str, object]:
    """Summary of per-switch figures [s]: ``count``, ``worst`` (the largest finite value),
    ``worst_at_s`` (the switch time of the worst, when ``times`` are given), ``median`` (of the
    finite values) and ``not_reached`` (NaN entries). Values are None where undefined."""
    v = np.asarray(values, dtype=float)
    fin = np.isfinite(v)
    out: Dict[str, object] = {"count": int(v.size), "worst": None, "median": None,
                              "not_reached": int(v.size - np.count_nonzero(fin))}
    if times is not None:
        out["worst_at_s"] = None
    if np.any(fin):
        i = int(np.flatnonzero(fin)[np.argmax(v[fin])])
        out["worst"] = float(v[i])
        out["median"] = float(np.median(v[fin]))
        if times is not None:
            out["worst_at_s"] = float(times[i])
    return out


def per_switch_text(values: Sequence[float], times: Sequence[float], label: str = "", limit: int = MAX_LISTED,
                    fmt: str = ".3f") -> str:
    """One axis's per-switch figures as one line of text.

    Parameters
    ----------
    values : sequence of float
        One figure per switch [s] (NaN: not reached).
    times : sequence of float
        Switch times [s], same length.
    label : str, optional
        Prefix naming the figure.
    limit : int, optional
        Up to this many switches each is listed as ``{label}@{t_switch}s: value``; beyond, the
        :func:`summarise` figures in one phrase.
    fmt : str, optional
        Format specification of the values.

    Returns
    -------
    str
    """
    if len(values) <= limit:
        return "; ".join(f"{label}@{t:g}s: " + ("n/a" if not np.isfinite(v) else format(v, fmt))
                         for t, v in zip(times, values, strict=True))
    s = summarise(values, times)
    text = f"{label}: " if label else ""
    text += f"{s['count']} switches"
    if s["worst"] is not None:
        text += (f", worst {format(s['worst'], fmt)} (@{s['worst_at_s']:g}s), "
                 f"median {format(s['median'], fmt)}")
    if s["not_reached"]:
        text += f", {s['not_reached']} not reached"
    return text


def step_time_summary(steps: List[StepTime], limit: int = MAX_LISTED) -> Dict[str, object]:
    """Time-to-fraction figures of all axes: ``text`` (per axis, :func:`per_switch_text`) and
    the numbers over all axes (:func:`summarise`, keys prefixed ``t90_``)."""
    by_axis: Dict[str, List[StepTime]] = {}
    for s in steps:
        by_axis.setdefault(s.axis, []).append(s)
    text = "; ".join(per_switch_text([s.time for s in v], [s.t_switch for s in v], a, limit)
                     for a, v in by_axis.items())
    summ = summarise([s.time for s in steps], [s.t_switch for s in steps])
    return {"text": text, **{f"t90_{k}": v for k, v in summ.items()}}
