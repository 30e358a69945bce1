"""The sampled check for a held TORQUE: the 1-D loop when the controller holds its whole output.

:mod:`vicopt.sampled` certifies a held impedance: over [t_n, t_n+1) the loop is
m e'' + d_n e' + k_n e = f with the feedback acting continuously. A sampled-data controller
that computes its command at t_n and holds it (the iiwa loop of :mod:`vicopt.sim` with
``--hold torque``: computed torque with the measured force, docs/simulation.md) gives instead,
with the force held as well (f(t) = f_n),

    e''(t) = a_n = (f_n - k_n e_n - d_n e'_n) / m      (constant over the period),

so with h = dt and x = (e, e') [m, m/s], z = (e_n, e'_n, f_n) [m, m/s, N] the exact map of the
period is x_n+1 = G_n z,

    G_n = [[1 - k h^2/(2m), h - d h^2/(2m), h^2/(2m)],
           [  - k h / m   , 1 - d h / m   , h / m   ]].

The supply over the period with the port r = e' + (c/m) e and f held is f_n (w_n . z), with
w_n = (e_n+1 - e_n row) + (c/m) (int e dt row):

    e_n+1 - e_n = -k h^2/(2m) e + (h - d h^2/(2m)) e' + h^2/(2m) f,
    int e dt    = (h - k h^3/(6m)) e + (h^2/2 - d h^3/(6m)) e' + h^3/(6m) f.

For storages V_n = 1/2 x^T P_n x of :func:`vicopt.sampled.storage_matrices` (V2, V4) or
:func:`vicopt.sampled.held_storage` (v3-held), M_n = sym(e_f w_n^T) - (1/2) G_n^T P_n+1 G_n +
(1/2) E^T P_n E (E = [I | 0]) is the exact quadratic form z^T M_n z = int r f - (V_n+1 - V_n)
[J]. It is evaluated with G_n = E + Delta_n as sym(E^T P_n Delta_n) + (1/2) Delta_n^T P_n
Delta_n + (1/2) G_n^T (P_n+1 - P_n) G_n, which keeps the O(h) cancellation out of the float
arithmetic. Margins are scaled as in :func:`vicopt.sampled.period_margins` (same N_n(z)).

What it shows (docs/sampled.md "A held torque"): the force direction is never dissipative,
M_n[f, f] = -b h^3/(3 m^2) - p h^4/(8 m^2) < 0 for every storage of the family (P = [[p, b],
[b, m]], b >= 0, p > 0) and port c = b, so no margin on (k, d) certifies a held torque against a
held force; without a force (``force="none"``) a constant level passes V2 at alpha = d/m where
the damping ratio exceeds 1/2 (to second order in h), and V1 (b = 0) never passes (M[e, e] =
-k^3 h^4 / (8 m^2)).
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from ..conditions import DEFAULT_RTOL
from ..profile import Profile
from .certificate import SampledCertificate, check_with
from .forms import energy_scale


def held_torque_forms(k: np.ndarray, d: np.ndarray, m: float, dt: float, P: np.ndarray) -> np.ndarray:
    """The exact per-period forms M_n of the held-torque loop (module docstring), shape (N, 3, 3).

    Parameters
    ----------
    k, d : ndarray, shape (N + 1,)
        Stiffness [N/m] and damping [N s/m] of the command computed at each t_n.
    m : float
        Mass [kg].
    dt : float
        Period [s].
    P : ndarray, shape (N + 1, 2, 2)
        Storage matrices at the samples ([[p, b], [b, m]]); the port of period n is r = e' + (b_n/m) e.

    Returns
    -------
    ndarray
        z^T M_n z = int r f dt - (V_n+1(x_n+1) - V_n(x_n)) [J] for z = (e_n, e'_n, f_n), f held.
    """
    k = np.asarray(k, float)[:-1]
    d = np.asarray(d, float)[:-1]
    h = float(dt)
    N = k.shape[0]
    Pn, P1 = P[:-1], P[1:]
    D = np.zeros((N, 2, 3))
    D[:, 0, 0] = -k * h * h / (2 * m)
    D[:, 0, 1] = h - d * h * h / (2 * m)
    D[:, 0, 2] = h * h / (2 * m)
    D[:, 1, 0] = -k * h / m
    D[:, 1, 1] = -d * h / m
    D[:, 1, 2] = h / m
    E = np.zeros((2, 3))
    E[0, 0] = E[1, 1] = 1.0
    G = E + D
    c = Pn[:, 0, 1] / m                                   # port r = e' + c e, c = b_n / m [1/s]
    w = D[:, 0, :].copy()                                 # e_n+1 - e_n
    w[:, 0] += c * (h - k * h**3 / (6 * m))               # + c int e dt
    w[:, 1] += c * (h * h / 2 - d * h**3 / (6 * m))
    w[:, 2] += c * h**3 / (6 * m)
    M = np.zeros((N, 3, 3))
    M[:, 2, :] += 0.5 * w
    M[:, :, 2] += 0.5 * w
    EPD = np.einsum("ij,njk->nik", E.T, np.einsum("nij,njk->nik", Pn, D))
    M -= 0.5 * (EPD + np.transpose(EPD, (0, 2, 1)))
    M -= 0.5 * np.einsum("nji,njk,nkl->nil", D, Pn, D)
    M -= 0.5 * np.einsum("nji,njk,nkl->nil", G, P1 - Pn, G)
    return 0.5 * (M + np.transpose(M, (0, 2, 1)))


def check_held_torque(profile: Profile, storage: str, rtol: float = DEFAULT_RTOL,
                      alpha: Optional[float] = None, force: str = "held") -> SampledCertificate:
    """:func:`vicopt.sampled.check_sampled` for a held torque instead of a held impedance.

    Same storages, margins, scale, tolerance and result type; only the period's map differs
    (module docstring). The port of each period is the storage's own b_n (no "best" port).

    Parameters
    ----------
    profile : Profile
        Samples on the controller grid (at least 2).
    storage : {"v4", "v2", "v3-held"}
        Storage at the samples, as :func:`vicopt.sampled.check_sampled`.
    rtol : float
        A period holds when its margin >= -rtol * max(dt * max(d)/m, 1e-6)
        (:func:`vicopt.sampled.period_tolerance`).
    alpha : float, optional
        alpha of V2 [1/s]; default :func:`vicopt.conditions.profile_alpha`.
    force : {"held", "none"}
        Held external force, or none (the free response).

    Returns
    -------
    SampledCertificate
    """
    def margins(k: np.ndarray, d: np.ndarray, m: float, dt: float, P: np.ndarray,
                port: Optional[str]) -> np.ndarray:
        M = held_torque_forms(k, d, m, dt, P)  # its port is the storage's own b_n, whatever ``port``
        # the scale N_n(z) = k_n e^2/2 + m e'^2/2 + dt^2 f^2/(2m) of vicopt.sampled (k_n floored alike)
        ks = energy_scale(k[:-1], m, d, dt)
        sc = np.stack(np.broadcast_arrays(np.sqrt(2.0 / ks), np.sqrt(2.0 / m), np.sqrt(2.0 * m) / dt), axis=-1)
        Ms = M * sc[:, :, None] * sc[:, None, :]
        return np.linalg.eigvalsh(Ms[:, :2, :2] if force == "none" else Ms)[:, 0]

    return check_with(profile, storage, margins, rtol, alpha, force)
