"""The held V3 storage of a V4 profile and of a V3 profile with its own b (docs/sampled.md).

b_n = (1 - eps) d_n with eps planned from the damping's rise per period and omega dt
(:func:`held_epsilon`, :func:`held_bounds`), the refusals where no such storage exists, and
the port of the held storage.
"""

from __future__ import annotations

import math
from typing import Dict, Optional, Tuple

import numpy as np

from ..conditions import DEFAULT_RTOL
from ..profile import Profile
from .forms import _form_entries

#: lambda and c of the held storage's epsilon = lambda max_n r_n + c (omega dt)^2 (held_epsilon).
HELD_RISE_FACTOR = 2.0
HELD_OMEGA_FACTOR = 2.0
#: Largest rise ratio r_n per period the smooth V4 filter and the offline V4 design allow
#: (held_bounds; r = 0.01 is a 2 % rise of the damping over one period).
HELD_RISE_CAP = 0.01
#: Largest epsilon the smooth V4 filter and the offline V4 design plan for (held_bounds).
HELD_EPS_LIMIT = 0.5
#: Relative margin on (27) over each period (formulas.v3_held) that the smooth V4 filter and the
#: offline V4 design keep, covering the O(dt) remainder of the exact per-period form.
HELD_MARGIN = 1e-3


def held_rise(d: np.ndarray) -> np.ndarray:
    """Rise ratio of the damping over each period, r_n = (d_{n+1} - d_n) / (d_n + d_{n+1}) [-]
    (0 where both are 0), shape (N,)."""
    d = np.asarray(d, float)
    s = d[1:] + d[:-1]
    return np.where(s > 0, (d[1:] - d[:-1]) / np.where(s > 0, s, 1.0), 0.0)


def held_epsilon(k: np.ndarray, d: np.ndarray, m: float, dt: float) -> float:
    """epsilon of the held storage b = (1 - epsilon) d of one axis [-] (docs/sampled.md).

    epsilon = HELD_RISE_FACTOR max(0, max_n r_n) + HELD_OMEGA_FACTOR (omega dt)^2, with r_n the
    damping's rise ratio per period (:func:`held_rise`) and omega^2 = max k / m [1/s^2], clipped
    to [0, 1]. The first term keeps b below the held damping over every period,
    d_n - (b_n + b_{n+1})/2 >= (d_{n+1} - d_n)/2 where d rises (the velocity direction); the
    second covers the O(dt^2) couplings of that direction with e and f.

    Parameters
    ----------
    k, d : ndarray, shape (N + 1,)
        Held stiffness [N/m] and damping [N s/m] of one axis.
    m : float
        Mass [kg].
    dt : float
        Period [s].
    """
    k = np.asarray(k, float)
    d = np.asarray(d, float)
    rise = float(np.max(held_rise(d))) if d.size > 1 else 0.0
    w2 = max(float(np.max(k)), 0.0) / m if k.size else 0.0
    eps = HELD_RISE_FACTOR * max(rise, 0.0) + HELD_OMEGA_FACTOR * w2 * dt * dt
    return float(min(max(eps, 0.0), 1.0)) if np.isfinite(eps) else 1.0


def held_bounds(k_max: float, d_max: float, m: float, dt: float) -> Tuple[float, Optional[float]]:
    """(rise_cap, eps_max) [-] that the smooth V4 filter and the offline V4 design keep to.

    A profile whose damping rises by at most rise_cap per period (r_n <= rise_cap,
    :func:`held_rise`) and whose stiffness stays <= k_max [N/m] gets an epsilon
    (:func:`held_epsilon`) of at most eps_max = HELD_RISE_FACTOR rise_cap + HELD_OMEGA_FACTOR
    (omega dt)^2, omega^2 = k_max/m. rise_cap = min(dt (omega + d_max/m) / 2, HELD_RISE_CAP):
    the damping may rise at a relative rate up to omega + d_max/m [1/s], the loop's own time
    scales, and by at most 2 % per period (planning for a larger epsilon costs the stiffness
    rises epsilon kdot in (27), see docs/sampled.md). eps_max is kept
    <= HELD_EPS_LIMIT by lowering rise_cap; where the stiffness alone needs more
    (2 (omega dt)^2 > 1/2, a rate far too slow for the loop) there is no bound: (inf, None).

    Parameters
    ----------
    k_max, d_max : float
        Largest stiffness [N/m] and damping [N s/m] of the run.
    m : float
        Mass [kg].
    dt : float
        Period [s].
    """
    w = math.sqrt(max(k_max, 0.0) / m)
    floor = HELD_OMEGA_FACTOR * w * w * dt * dt
    cap = min(0.5 * dt * (w + max(d_max, 0.0) / m), HELD_RISE_CAP)
    if HELD_RISE_FACTOR * cap + floor > HELD_EPS_LIMIT:
        cap = (HELD_EPS_LIMIT - floor) / HELD_RISE_FACTOR
        if cap <= 0.0:
            return math.inf, None
    return cap, HELD_RISE_FACTOR * cap + floor


def held_storage(k: np.ndarray, d: np.ndarray, m: float, dt: float,
                 eps: Optional[float] = None) -> Tuple[np.ndarray, float]:
    """The held V3 storage of a V4-type profile: (P, epsilon) (docs/sampled.md).

    b_n = (1 - epsilon) d_n [N s/m] with epsilon = :func:`held_epsilon` unless given;
    p_n = k_n + b_n d_n/m - bdot_n (1 - dt d_n/(2m)) - dt b_n k_n/m [N/m] with
    bdot_n = (b_{n+1} - b_n)/dt (the two dt terms cancel the O(dt^2) e-e' coupling), and
    at the last sample p_N = b_N^2/m (the smallest storage of the family: the run ends there).
    The port over period n is :func:`held_port` (``port="best"`` of :func:`period_forms`).

    Parameters
    ----------
    k, d : ndarray, shape (N + 1,)
        Held stiffness [N/m] and damping [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    eps : float, optional
        epsilon [-]; default :func:`held_epsilon`.

    Returns
    -------
    P : ndarray, shape (N + 1, 2, 2)
        Storage matrices in the (e, e') basis.
    eps : float
        epsilon [-].
    """
    k = np.asarray(k, float)
    d = np.asarray(d, float)
    if eps is None:
        eps = held_epsilon(k, d, m, dt)
    return held_storage_b(k, d, (1.0 - eps) * d, m, dt), float(eps)


def held_storage_b(k: np.ndarray, d: np.ndarray, b: np.ndarray, m: float, dt: float) -> np.ndarray:
    """The held V3 storage with a given b (a V3 profile's own b column): P, shape (N + 1, 2, 2).

    p_n = k_n + b_n d_n/m - bdot_n (1 - dt d_n/(2m)) - dt b_n k_n/m [N/m], bdot_n = (b_{n+1} -
    b_n)/dt, p_N = b_N^2/m: the construction of :func:`held_storage` with b not tied to d
    (docs/sampled.md, "A V3 profile's own b"; the expansion there holds for any b, and the family
    needs 0 < b_n <= d_n, :func:`held_b_refusal`).

    Parameters
    ----------
    k, d, b : ndarray, shape (N + 1,)
        Held stiffness [N/m], damping [N s/m] and the storage's b [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    """
    k = np.asarray(k, float)
    d = np.asarray(d, float)
    b = np.asarray(b, float)
    bdot = np.append(np.diff(b) / dt, 0.0)
    P = np.empty(k.shape + (2, 2))
    P[:, 1, 1] = m
    P[:, 0, 1] = P[:, 1, 0] = b
    P[:, 0, 0] = k + b * d / m - bdot * (1.0 - 0.5 * dt * d / m) - dt * b * k / m
    # the run ends at t_N: its storage need only be >= 0, and the smallest one of the family
    # (V_N = 1/2 m r^2, r = e' + (b_N/m) e) lets the last period hold whatever d did next
    P[-1, 0, 0] = b[-1] * b[-1] / m
    return P


def held_b_refusal(d: np.ndarray, b: np.ndarray, t: np.ndarray, rtol: float = DEFAULT_RTOL) -> Optional[str]:
    """Why the held V3 storage with a profile's own b is not a storage of the family (23) (one line),
    or None: it needs b_n > 0 and (26) d_n - b_n >= 0 (to rtol of the axis's largest damping) at
    every sample.

    Parameters
    ----------
    d, b : ndarray, shape (N + 1,)
        Held damping and the storage's b [N s/m].
    t : ndarray, shape (N + 1,)
        Sample times [s].
    rtol : float
        Tolerance of (26), relative to max d.
    """
    d = np.asarray(d, float)
    b = np.asarray(b, float)
    bad = np.flatnonzero(~(b > 0))
    if bad.size:
        return (f"b = {b[bad[0]]:g} N s/m at {bad.size} of {b.size} samples (first t = {t[bad[0]]:.6g} s), "
                "and the V3 family (23) needs b > 0")
    over = np.flatnonzero(~(d - b >= -rtol * max(float(np.max(d)), 0.0)))
    if over.size:
        i = over[int(np.argmax((b - d)[over]))]
        return (f"b > d at {over.size} of {b.size} samples (largest b - d = {b[i] - d[i]:.3g} N s/m at "
                f"t = {t[i]:.6g} s), and the V3 family (23) needs (26) d - b >= 0")
    return None


def held_refusal(k: np.ndarray, d: np.ndarray, m: float, dt: float, eps: float,
                 t: Optional[np.ndarray] = None) -> Optional[str]:
    """Why the held V3 storage does not exist on an axis (one line), or None where it does.

    The family (23) needs 0 < b_n <= d_n at every sample ((26) and b > 0 of the V3 sample
    check). With b = (1 - epsilon) d that fails where d_n = 0 (there is no b at all, at any
    epsilon: with a damping ratio of 0 everywhere the V3 storage does not exist) and, on the
    whole axis, where epsilon reaches 1 (b = 0: the damping rises by a ratio r_n of 1/2 or more
    in one period, e.g. from 0, or 2 (omega dt)^2 >= 1). The per-period margins are still
    computed (finite; with b = 0 they are those of the mechanical energy ½ k e² + ½ m e'²), but
    they do not certify anything in (23), so the axis fails with this reason.

    Parameters
    ----------
    k, d, m, dt
        The axis's held stiffness and damping, mass and period, as :func:`held_epsilon`.
    eps : float
        epsilon of the storage [-] (:func:`held_epsilon`).
    t : ndarray, shape (N + 1,), optional
        Sample times [s] (default n dt), for the first time named.
    """
    d = np.asarray(d, float)
    t = np.arange(d.size) * dt if t is None else np.asarray(t, float)
    zero = np.flatnonzero(~(d > 0))
    if zero.size:
        return (f"d = {d[zero[0]]:g} N s/m at {zero.size} of {d.size} samples (first t = {t[zero[0]]:.6g} s), "
                "and the V3 family (23) has no storage with 0 < b <= d there")
    if not eps < 1.0:
        rise = held_rise(d)
        i = int(np.argmax(rise)) if rise.size else 0
        w2 = max(float(np.max(np.asarray(k, float))), 0.0) / m
        r = float(rise[i]) if rise.size else 0.0
        return (f"epsilon = 1, so b = (1 - epsilon) d = 0 (largest damping rise ratio r_n = {r:.3g} "
                f"at t = {t[i]:.6g} s, {HELD_OMEGA_FACTOR:g} (omega dt)^2 = {HELD_OMEGA_FACTOR * w2 * dt * dt:.3g}); "
                "the V3 family (23) needs b > 0")
    return None


def held_plan_note(k: np.ndarray, d: np.ndarray, m: float, dt: float) -> Optional[str]:
    """One line saying that the held plan does not exist on an axis, or None where it does.

    The smooth V4 filter (and the offline V4 design) plan for the largest epsilon their output
    can get (:func:`held_bounds`); where HELD_OMEGA_FACTOR (omega dt)^2 > HELD_EPS_LIMIT
    (omega^2 = max k / m) no rise cap keeps epsilon within the limit, and they run without these
    bounds: a profile may still pass the check, but nothing made it do so.

    Parameters
    ----------
    k, d, m, dt
        The axis's held stiffness and damping, mass and period, as :func:`held_epsilon`.
    """
    k_max = max(float(np.max(np.asarray(k, float))), 0.0) if np.size(k) else 0.0
    d_max = max(float(np.max(np.asarray(d, float))), 0.0) if np.size(d) else 0.0
    if held_bounds(k_max, d_max, m, dt)[1] is not None:
        return None
    x = HELD_OMEGA_FACTOR * k_max / m * dt * dt
    return (f"no held plan: {HELD_OMEGA_FACTOR:g} (omega dt)^2 = {x:.3g} > {HELD_EPS_LIMIT:g} "
            f"(omega^2 = max k / m = {k_max / m:.4g} 1/s^2, dt = {dt:g} s): the rate is too slow for this "
            "stiffness, the smooth V4 filter keeps no held bounds here (docs/sampled.md)")


def held_port(k: np.ndarray, d: np.ndarray, m: float, dt: float, P: np.ndarray) -> np.ndarray:
    """Port parameter of each period [N s/m], shape (N,): r = e' + (port_n/m) e over period n.

    The value that maximises the f-direction Schur complement of the period's form
    (:func:`_best_port`): to leading order (b_n + b_{n+1})/2, the mean of the storage's b over
    the period.

    Parameters
    ----------
    k, d : ndarray, shape (N + 1,)
        Held stiffness [N/m] and damping [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    P : ndarray, shape (N + 1, 2, 2)
        Storage matrices (:func:`held_storage`).
    """
    _, port = _form_entries(k, d, m, dt, P, "best")
    return np.asarray(port, float)


def held_b_profile(profile: Profile) -> Tuple[Profile, Dict[str, float]]:
    """The profile with each axis's held-storage b = (1 - epsilon) d as its ``b`` column (for
    the V3 sample checker), and epsilon per axis."""
    from dataclasses import replace
    axes, eps = {}, {}
    for name, ax in profile.axes.items():
        e = held_epsilon(ax.k, ax.d, float(ax.mass), profile.dt)
        axes[name] = replace(ax, extra={**ax.extra, "b": (1.0 - e) * np.asarray(ax.d, float)})
        eps[name] = e
    return Profile(t=profile.t, axes=axes, meta=profile.meta), eps
