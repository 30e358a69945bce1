"""Storage functions and port variables on state trajectories (for simulations).

Per axis, with the impedance error e = p_r - p [m] and its rate edot [m/s] (paper (2)), mass m
[kg], stiffness k [N/m], damping d [N s/m]. All functions are vectorised over samples; values are
energies [J].

- V1 (3):  1/2 m edot^2 + 1/2 k e^2, port variable r = edot
- V2 (10): 1/2 m r^2 + 1/2 c e^2, r = edot + alpha e, c = k + alpha d - alpha^2 m
- V3 (23): 1/2 [edot e] [[m, b], [b, c + b^2/m]] [edot e]^T, c = k + b (d - b)/m - bdot,
  r = edot + (b/m) e
- V4 (28): V3 with b = d: 1/2 [edot e] [[m, d], [d, k + d^2/m - ddot]] [edot e]^T, r = edot + (d/m) e

Passivity (14): V(t) - V(0) <= int_0^t r f_ext dtau. :func:`storage_balance` returns
int_0^t r f_ext dtau - (V(t) - V(0)), which must stay >= 0 up to integration error.
"""

from __future__ import annotations

import numpy as np

from .formulas import v3_c

#: Allowance of a storage balance for integration and zero-order-hold error, relative to the
#: largest storage value: a balance holds when B_min >= -BALANCE_RTOL max V (``vicopt simulate``
#: and ``vicopt audit``; the shipped problems' certified runs measure -1.4e-8 of V_max at 2
#: sub-steps and -1.2e-5 converged (docs/simulation.md), a constant
#: impedance against a 10 kN/m wall -5e-5).
BALANCE_RTOL = 1e-4

#: Storages with a port variable that the closed loops evaluate along a trajectory.
PORT_STORAGES = ("v1", "v2", "v4")


def v1(e, edot, k, m):
    """V1 (3) [J]: 1/2 m edot^2 + 1/2 k e^2.

    Parameters
    ----------
    e, edot : array_like, shape (n,)
        Error e = p_r - p [m] and its rate [m/s].
    k : array_like, shape (n,)
        Stiffness [N/m].
    m : float
        Mass [kg].
    """
    return 0.5 * m * edot**2 + 0.5 * k * e**2


def v3(e, edot, k, d, m, b, bdot):
    """V3 (23) [J] for a storage parameter b(t).

    Parameters
    ----------
    e, edot : array_like, shape (n,)
        Error [m] and its rate [m/s].
    k, d : array_like, shape (n,)
        Stiffness [N/m] and damping [N s/m].
    m : float
        Mass [kg].
    b, bdot : array_like, shape (n,)
        Storage parameter b(t) [N s/m] and its rate [N/m].
    """
    c = v3_c(k, d, b, bdot, m)
    return 0.5 * m * edot**2 + b * e * edot + 0.5 * (c + b**2 / m) * e**2


def v2(e, edot, k, d, m, alpha):
    """V2 (10) [J] of Kronander and Billard.

    Parameters
    ----------
    e, edot : array_like, shape (n,)
        Error [m] and its rate [m/s].
    k, d : array_like, shape (n,)
        Stiffness [N/m] and damping [N s/m].
    m : float
        Mass [kg].
    alpha : float
        The constant alpha [1/s].
    """
    r = edot + alpha * e
    c = k + alpha * d - alpha**2 * m
    return 0.5 * m * r**2 + 0.5 * c * e**2


def v4(e, edot, k, d, m, ddot):
    """V4 (28) [J] (V3 with b = d).

    Parameters
    ----------
    e, edot : array_like, shape (n,)
        Error [m] and its rate [m/s].
    k, d : array_like, shape (n,)
        Stiffness [N/m] and damping [N s/m].
    m : float
        Mass [kg].
    ddot : array_like, shape (n,)
        Damping rate [N/m].
    """
    return 0.5 * m * edot**2 + d * e * edot + 0.5 * (k + d**2 / m - ddot) * e**2


def port_variable(e, edot, b, m):
    """r = edot + (b/m) e [m/s] (paper (20)), paired with f_ext in (14).

    Parameters
    ----------
    e, edot : array_like, shape (n,)
        Error [m] and its rate [m/s].
    b : array_like or float
        Storage parameter [N s/m]: alpha m for V2, d for V4, 0 for V1 (:func:`port_b`).
    m : float
        Mass [kg].
    """
    return edot + (b / m) * e


def port_b(storage: str, d, m: float, alpha: float) -> np.ndarray:
    """The storage parameter b [N s/m] of a storage's port variable r = edot + (b/m) e.

    Parameters
    ----------
    storage : {"v1", "v2", "v4"}
        V1: b = 0; V2: b = alpha m (constant); V4: b = d (V3 with b = d).
    d : array_like, shape (n,)
        Damping [N s/m] at the samples.
    m : float
        Mass [kg].
    alpha : float
        alpha of V2 [1/s] (ignored by V1 and V4).

    Returns
    -------
    ndarray, shape (n,)
    """
    d = np.asarray(d, float)
    if storage == "v1":
        return np.zeros_like(d)
    if storage == "v2":
        return np.full_like(d, alpha * m)
    if storage == "v4":
        return d
    raise ValueError(f"storage {storage!r} has no port variable here (one of {', '.join(PORT_STORAGES)})")


def storage_value(storage: str, e, edot, k, d, m: float, alpha: float, ddot) -> np.ndarray:
    """V(t_n) [J] of one of :data:`PORT_STORAGES` along a trajectory.

    Parameters
    ----------
    storage : {"v1", "v2", "v4"}
    e, edot : array_like, shape (n,)
        Error [m] and error rate [m/s].
    k, d : array_like, shape (n,)
        Stiffness [N/m] and damping [N s/m].
    m : float
        Mass [kg].
    alpha : float
        alpha of V2 [1/s] (used by V2 only).
    ddot : array_like, shape (n,)
        Damping rate [N/m] (used by V4 only).

    Returns
    -------
    ndarray, shape (n,)
    """
    if storage == "v1":
        return v1(e, edot, k, m)
    if storage == "v2":
        return v2(e, edot, k, d, m, alpha)
    if storage == "v4":
        return v4(e, edot, k, d, m, ddot)
    raise ValueError(f"storage {storage!r} has no port variable here (one of {', '.join(PORT_STORAGES)})")


def storage_balance(t, r, f_ext, V):
    """int_0^t r f_ext dtau - (V(t) - V(0)) at every sample [J] (trapezoidal rule).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    r : array_like, shape (n,) or (n, axes)
        Port variable [m/s].
    f_ext : array_like, same shape as ``r``
        External force [N]; the supplied power r f_ext is summed over axes.
    V : array_like, shape (n,)
        Storage value [J].

    Returns
    -------
    ndarray, shape (n,)
        The balance; >= 0 for a passive run up to integration error.
    """
    t = np.asarray(t, float)
    p = np.asarray(r, float) * np.asarray(f_ext, float)
    if p.ndim == 2:
        p = p.sum(axis=1)
    work = np.concatenate(([0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(t))))
    V = np.asarray(V, float)
    return work - (V - V[0])
