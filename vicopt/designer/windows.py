"""Where the optimal profile can differ from the desired one: windows around the switches.

Outside the transitions the desired profile is a constant level, and a constant level is the
best profile there (zero tracking cost, every condition strictly satisfied). The designer
therefore optimises only windows of samples around each desired switch, the samples just
outside each window being held at the desired levels. A window spans the switch's settling
time in the online smooth V4 (or V2) filter, before the switch (non-causal design) and after it
(x 1.5 plus 0.2 s); at a damping-only switch the settling time of the filter's damping, at least a
quarter of the samples to the next switch; windows that overlap are merged. After the solve, a window whose solution
has not settled onto the fixed level near an edge is grown (by its length) and solved again
from its previous solution (:func:`grow`; warm, ``window_solve.GROWN_MU0``), so the window never binds.

The first sample is the desired value (the profile starts there), so a window starts at
sample 1 at the earliest. The end of the horizon is free: a window that would come within two
samples of the last sample N runs to N, and no sample is pinned to the desired level there
(a passive profile need not reach a level that changes just before the end).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional

import numpy as np

from .options import MOVE_TOL

#: Largest normalised deviation from the fixed level tolerated near a window edge.
EDGE_TOL = 1e-4


@dataclass(frozen=True)
class Window:
    """Free samples lo .. hi (inclusive), 1 <= lo <= hi <= N, and the switches inside."""

    lo: int
    hi: int
    switches: tuple

    @property
    def n(self) -> int:
        return self.hi - self.lo + 1


def switch_samples(kbar: np.ndarray, dbar: np.ndarray) -> np.ndarray:
    """Samples s where the desired stiffness or damping changes (kbar[s] != kbar[s-1])."""
    return np.flatnonzero((np.diff(kbar) != 0) | (np.diff(dbar) != 0)) + 1


def settle_samples(k_filter: np.ndarray, kbar: np.ndarray, sw: np.ndarray,
                   d_filter: Optional[np.ndarray] = None, dbar: Optional[np.ndarray] = None) -> np.ndarray:
    """Per switch s (of the sorted ``sw``): samples from s until the initial profile first comes within MOVE_TOL of
    the step of kbar.

    Before the next switch (the filters approach their level monotonically); all of them if it
    does not. At a damping-only switch (no step of kbar) the samples until the initial damping
    ``d_filter`` comes within MOVE_TOL of the step of ``dbar``, at least a quarter of the samples to
    the next switch (a quarter alone without ``d_filter``). At constant stiffness k the damping
    can rise by at most k per second ((29): k - d-dot >= 0), so a damping change at a low
    stiffness takes long: the quarter had given the random suite's explicit-damping problems
    windows that were grown over several rounds (r31-166: axis x's damping-only window of 1,866
    samples, then 4,996 samples solved to the iteration limit, then the whole axis). Vectorised
    over the switches (continuous profiles switch at every sample).

    Parameters
    ----------
    k_filter : ndarray, shape (N + 1,)
        Initial stiffness [N/m] (the filter's output).
    kbar : ndarray, shape (N + 1,)
        Desired stiffness [N/m].
    sw : ndarray of int
        Sorted switch samples (:func:`switch_samples`).
    d_filter, dbar : ndarray, shape (N + 1,), optional
        Initial damping [N s/m] (the filter's output) and desired damping [N s/m].

    Returns
    -------
    ndarray of int, shape like ``sw``
    """
    N = len(kbar) - 1
    stops = np.r_[sw[1:], N + 1]
    steps, T = _settle(k_filter, kbar, sw, stops)
    quarter = np.maximum(1, (stops - sw) // 4)
    if d_filter is not None and dbar is not None:
        d_steps, Td = _settle(d_filter, dbar, sw, stops)
        quarter = np.where(d_steps > 0.0, np.maximum(quarter, Td), quarter)
    return np.where(steps == 0.0, quarter, T)


def samples_at(x: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """x[lo:hi] with indices clamped into the grid (placeholders beyond either end).

    Parameters
    ----------
    x : ndarray, shape (N + 1,)
        Samples on the grid.
    lo, hi : int
        First and one past the last index; either may lie outside 0 .. N.

    Returns
    -------
    ndarray, shape (hi - lo,)
    """
    return x[np.clip(np.arange(lo, hi), 0, len(x) - 1)]


def _settle(x_filter: np.ndarray, xbar: np.ndarray, sw: np.ndarray, stops: np.ndarray) -> tuple:
    """The steps |xbar[s] - xbar[s - 1]| of the switches s and, per switch, the samples from s until
    x_filter first comes within MOVE_TOL of that step of xbar before the next switch (``stops``),
    all of them if it does not."""
    N = len(xbar) - 1
    steps = np.abs(xbar[sw] - xbar[sw - 1])
    n = np.arange(sw[0], N + 1)
    tol = np.repeat(MOVE_TOL * steps, stops - sw)
    ok = np.abs(x_filter[sw[0]:] - xbar[sw[0]:]) <= tol
    big = N + 10
    first = np.minimum.reduceat(np.where(ok, n, big), sw - sw[0])
    return steps, np.where(first < big, first - sw + 1, stops - sw)


def initial_windows(kbar: np.ndarray, dbar: np.ndarray, k_filter: np.ndarray, rate_hz: float,
                    causal: bool, d_filter: Optional[np.ndarray] = None) -> List[Window]:
    """Windows around every switch (see module docstring), merged where they overlap.

    Parameters
    ----------
    kbar, dbar : ndarray, shape (N + 1,)
        Desired stiffness [N/m] and damping [N s/m].
    k_filter : ndarray, shape (N + 1,)
        Initial stiffness [N/m] (the filter's output).
    rate_hz : float
        Controller rate [Hz] (0.2 s of padding on each side).
    causal : bool
        A window may not start before its switch.
    d_filter : ndarray, shape (N + 1,), optional
        Initial damping [N s/m] (the filter's output): the settling time of a damping-only switch
        (:func:`settle_samples`).

    Returns
    -------
    list of Window
    """
    N = len(kbar) - 1
    sw = switch_samples(kbar, dbar)
    if sw.size == 0:
        return []
    T = settle_samples(k_filter, kbar, sw, d_filter, dbar)
    pad = int(math.ceil(0.2 * rate_hz))
    lo = sw if causal else sw - T - pad
    hi = sw + np.ceil(1.5 * T).astype(int) + pad
    out = [_clamped(int(a), int(b), N, (int(s),)) for a, b, s in zip(lo, hi, sw, strict=True)]
    return merge(out, causal)


def _clamped(lo: int, hi: int, N: int, switches: tuple) -> Window:
    """Window lo .. hi kept inside [1, N]; within two samples of N it runs to N (free end)."""
    hi = N if hi >= N - 2 else hi
    return Window(max(1, min(lo, hi)), min(N, hi), switches)


def merge(windows: List[Window], causal: bool = False) -> List[Window]:
    """Merge windows that overlap or touch (their fixed neighbours would conflict)."""
    groups: List[list] = []  # [lo, hi, switch lists]: linear in the number of windows
    for w in sorted(windows, key=lambda w: w.lo):
        if groups and w.lo <= groups[-1][1] + 2:
            groups[-1][1] = max(groups[-1][1], w.hi)
            groups[-1][2].append(w.switches)
        else:
            groups.append([w.lo, w.hi, [w.switches]])
    out = [Window(lo, hi, tuple(s for sw in parts for s in sw)) for lo, hi, parts in groups]
    if causal:  # a causal window may not start before its first switch
        out = [Window(max(w.lo, w.switches[0]), w.hi, w.switches) for w in out]
    return out


def unsettled_edges(gamma: np.ndarray, left: float, right: float, bias: float = 0.0) -> tuple:
    """Does the normalised solution differ from the fixed level by more than EDGE_TOL + 2 bias within the outer 5 %
    (at least 3 samples) of the window?

    Parameters
    ----------
    gamma : ndarray, shape (n,)
        Normalised stiffness of the window's solution.
    left, right : float
        The fixed levels on each side.
    bias : float
        The barrier's offset of a solution whose target is also a bound: a plateau at the lowest
        or highest level of the window sits about sqrt(mu / (2 w)) inside it for the interior
        point's final barrier parameter mu, at most sqrt(e / (2 w)) for an iterate accepted at KKT
        error e (w the weight of the tracking term). An edge off by that much is settled; growing
        the window would not move it.

    Returns
    -------
    left_moves, right_moves : bool
    """
    tol = EDGE_TOL + 2.0 * bias
    e = max(3, len(gamma) // 20)
    return (bool(np.any(np.abs(gamma[:e] - left) > tol)),
            bool(np.any(np.abs(gamma[-e:] - right) > tol)))


def grow(w: Window, left: bool, right: bool, N: int, causal: bool) -> Window:
    """The window enlarged by its length (at least 10 samples) on each unsettled side.

    Parameters
    ----------
    w : Window
        The window.
    left, right : bool
        Which sides to grow (left is ignored when ``causal``).
    N : int
        Last sample of the grid.
    causal : bool
        A causal window does not grow to the left.

    Returns
    -------
    Window
    """
    ext = max(w.n, 10)
    lo = w.lo - ext if (left and not causal) else w.lo
    hi = w.hi + ext if right else w.hi
    return _clamped(lo, hi, N, w.switches)
