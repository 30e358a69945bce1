"""The exact quadratic form of one held period (:mod:`vicopt.sampled`, M_n = D_n - J_n).

exp(A_n s) and its integral by Cayley-Hamilton, the Gauss-Legendre rule of the dissipation
D_n, the change of storage J_n at the sample, the port of the held storage, and the scale
N_n(z) of the margins (:func:`energy_scale`).
"""

from __future__ import annotations

import math
from typing import Optional, Union

import numpy as np

from ..errors import InputError

# ----------------------------------------------------------------- exponentials
def _exp_and_integral(kappa: np.ndarray, delta: np.ndarray, s: np.ndarray, rho_s: float):
    """Coefficients of exp(A s) = c0 I + c1 A and int_0^s exp(A u) du = q0 I + q1 A.

    A = [[0, 1], [-kappa, -delta]] (kappa = k/m [1/s^2], delta = d/m [1/s], arrays of shape
    (N,)), at the times s (shape (S,)); results have shape (S, N). A^j = a_j I + b_j A with
    a_{j+1} = -kappa b_j, b_{j+1} = a_j - delta b_j (Cayley-Hamilton), so each series is a
    polynomial in s with per-sample coefficients: one small matrix product per series. The
    series is truncated where (rho s)^j / j! < 1e-18, rho >= |lambda(A)| (``rho_s`` = rho max s).
    """
    n_terms = 2
    while rho_s ** n_terms / math.factorial(n_terms) >= 1e-18 and n_terms < 200:
        n_terms += 1
    n_terms += 1
    a = np.empty((n_terms, kappa.size))
    b = np.empty_like(a)
    a[0], b[0] = 1.0, 0.0
    for j in range(n_terms - 1):
        a[j + 1] = -kappa * b[j]
        b[j + 1] = a[j] - delta * b[j]
    fact = np.array([math.factorial(j) for j in range(n_terms + 1)], float)
    powers = s[:, None] ** np.arange(n_terms + 1)[None, :] / fact[None, :]   # s^j / j!
    # einsum's own loops, not BLAS: a threaded BLAS on these thin products only adds overhead
    c0, c1 = _dot(powers[:, :-1], a), _dot(powers[:, :-1], b)
    q0, q1 = _dot(powers[:, 1:], a), _dot(powers[:, 1:], b)
    return c0, c1, q0, q1


def _dot(w: np.ndarray, x: np.ndarray) -> np.ndarray:
    """w @ x over the first axis of x (w of shape (S, J) or (J,)), without BLAS."""
    return np.einsum("...j,jn->...n", w, x)


def _g_rows(kappa, delta, m, s, rho_s):
    """Rows of g(s) = [exp(A s) | int_0^s exp(A u) du B] (2 x 3): e-row and e'-row, each 3 arrays."""
    c0, c1, q0, q1 = _exp_and_integral(kappa, delta, s, rho_s)
    ge = (c0, c1, q1 / m)
    gv = (-kappa * c1, c0 - delta * c1, (q0 - delta * q1) / m)
    return ge, gv


def _outer_sym(u, v):
    """Symmetrised outer product (u v^T + v u^T)/2 of two 3-vectors of arrays, as a (..., 3, 3) array."""
    out = np.empty(np.shape(u[0]) + (3, 3))
    for i in range(3):
        for j in range(i, 3):
            out[..., i, j] = out[..., j, i] = 0.5 * (u[i] * v[j] + v[i] * u[j])
    return out


def _gauss_nodes(rho_dt: float) -> int:
    """Gauss-Legendre nodes for the dissipation integral of one period.

    The integrand is a polynomial of degree <= 4 in s (the force row of e(s) starts as
    s^2/(2m)) times a power series in rho s; with these node counts every entry of D_n agrees
    with a 12-node rule to <= 1e-12 relative (tests/test_sampled.py measures it).
    """
    if rho_dt <= 0.01:
        return 4
    if rho_dt <= 0.2:
        return 6
    return 8


def _axis_rho(kn: np.ndarray, dn: np.ndarray, m: float, dt: float) -> float:
    """rho >= |lambda(A_n)| of every period of an axis [1/s]: sqrt(max k/m) + max d/m.

    It sets the series' length and the quadrature (the same for every period of the axis, so a
    period's form does not depend on which other periods are computed with it).

    Raises
    ------
    InputError
        A rate too slow for the stiffest axis (rho dt > 50) or a non-finite profile.
    """
    rho = float(np.sqrt(np.max(np.abs(kn / m))) + np.max(np.abs(dn / m))) if kn.size else 0.0
    if not np.isfinite(rho) or rho * dt > 50.0:
        raise InputError("rate_hz", 1.0 / dt,
                         f"too slow for the stiffest axis (|lambda| dt = {rho * dt:.3g} > 50)")
    return rho


def _form_entries(k, d, m, dt, P, port=None):
    """Entries (i, j), i <= j, of the per-period forms M_n (see :func:`period_forms`): arrays (N,),
    and the port of each period."""
    k = np.asarray(k, float)
    d = np.asarray(d, float)
    kn, dn = k[:-1], d[:-1]
    rho = _axis_rho(kn, dn, m, dt)
    ks = energy_scale(kn, m, d, dt)
    return _period_entries(kn, dn, m, dt, P[:-1], P[1:], rho, ks, port)


def _period_entries(kn, dn, m, dt, P0, P1, rho, ks, port=None):
    """The forms of independent periods: held (kn, dn) [N/m, N s/m], storages P0 at the start and
    P1 at the end (each (N, 2, 2)), the axis's rho [1/s] (:func:`_axis_rho`) and the scale's
    stiffness ks [N/m] (:func:`energy_scale`, for the "best" port). Each period's entries depend
    only on its own inputs and on rho, so a subset of periods gives the same values."""
    kappa, delta = kn / m, dn / m
    pn, bn = P0[:, 0, 0], P0[:, 0, 1]
    Q11 = 2.0 * bn * kn / m
    Q12 = kn + bn * dn / m - pn
    Q22 = 2.0 * (dn - bn)
    if rho * dt <= 1.0:
        q = _gauss_nodes(rho * dt)
        x, w = np.polynomial.legendre.leggauss(q)
        s = np.concatenate((0.5 * dt * (1.0 + x), [dt]))       # nodes, then the period end
        ge, gv = _g_rows(kappa, delta, m, s, rho * dt)
        wq = 0.5 * dt * w
        he = tuple(g[-1] for g in ge)
        hv = tuple(g[-1] for g in gv)
        # D = 1/2 [Q11 int e e + 2 Q12 int e e' + Q22 int e' e'], with int e e' = [e^2]/2 exact
        D = {}
        for i in range(3):
            for j in range(i, 3):
                v = Q11 * _dot(wq, ge[i][:-1] * ge[j][:-1])
                if np.any(Q22 != 0):
                    v = v + Q22 * _dot(wq, gv[i][:-1] * gv[j][:-1])
                if np.any(Q12 != 0):
                    v = v + Q12 * (he[i] * he[j] - (1.0 if i == j == 0 else 0.0))
                D[i, j] = 0.5 * v
        Ie = [_dot(wq, g[:-1]) for g in ge]               # int_0^dt e ds, as a row in z
    else:
        Dm, he, hv, Ie = _split_forms(kappa, delta, m, dt, Q11, Q12, Q22, int(np.ceil(rho * dt)), rho)
        D = {(i, j): Dm[:, i, j] for i in range(3) for j in range(i, 3)}
    dp11, dp12, dp22 = P1[:, 0, 0] - P0[:, 0, 0], P1[:, 0, 1] - P0[:, 0, 1], P1[:, 1, 1] - P0[:, 1, 1]
    out = {}
    for i in range(3):
        for j in range(i, 3):
            jump = dp11 * (he[i] * he[j]) + dp12 * (he[i] * hv[j] + hv[i] * he[j])
            if np.any(dp22 != 0):
                jump = jump + dp22 * (hv[i] * hv[j])
            out[i, j] = D[i, j] - 0.5 * jump
    if isinstance(port, str):  # "best": the port of each period that maximises its f-direction
        port = bn + m * _best_port(out, Ie, ks, m, dt)
    if port is not None:
        # port r = e' + (port_n/m) e over period n instead of P_n's b_n: the supply differs from
        # x^T P_n B f by ((port_n - b_n)/m) e f, integrated exactly (f held)
        c = (np.asarray(port, float) - bn) / m
        if np.any(c != 0):
            out[0, 2] = out[0, 2] + 0.5 * c * Ie[0]
            out[1, 2] = out[1, 2] + 0.5 * c * Ie[1]
            out[2, 2] = out[2, 2] + c * Ie[2]
    return out, port


def _scales(ks: np.ndarray, m: float, dt: float):
    """Scale of z = (e, e', f) per period: M_n scaled by these is relative to N_n(z) (module docstring).

    ``ks`` is the periods' k_n floored by :func:`energy_scale` [N/m].
    """
    return np.sqrt(2.0 / ks), np.sqrt(2.0 / m), np.sqrt(2.0 * m) / dt


def _best_port(E, Ie, ks, m, dt) -> np.ndarray:
    """c_n = (port_n - b_n)/m [1/s] that maximises the Schur complement of M_n's f-direction.

    A port parameter c adds c (Ie_e/2, Ie_v/2, Ie_f) to row f of M_n (Ie: int_0^dt e ds as a
    row in z). With the state block A (2 x 2), u = M_n[x, f], w = M_n[f, f] and that row
    (g, gamma), the complement s(c) = w + c gamma - (u + c g)^T A^-1 (u + c g) is a concave
    quadratic, largest at c = (gamma - 2 g^T A^-1 u) / (2 g^T A^-1 g). Where A is not positive
    definite no port helps (the free response fails) and c = 0 (port b_n). Computed in the
    scaled variables of the margin.
    """
    s0, s1, s2 = _scales(ks, m, dt)
    a, bb, cc = E[0, 0] * s0 * s0, E[0, 1] * s0 * s1, E[1, 1] * s1 * s1
    u0, u1 = E[0, 2] * s0 * s2, E[1, 2] * s1 * s2
    g0, g1, gam = 0.5 * Ie[0] * s0 * s2, 0.5 * Ie[1] * s1 * s2, Ie[2] * s2 * s2
    det = a * cc - bb * bb
    ok = (a > 0) & (det > 0)
    det = np.where(ok, det, 1.0)
    # A^-1 = [[cc, -bb], [-bb, a]] / det
    ag0, ag1 = (cc * g0 - bb * g1) / det, (a * g1 - bb * g0) / det
    gAg = g0 * ag0 + g1 * ag1
    gAu = ag0 * u0 + ag1 * u1
    ok &= gAg > 0
    return np.where(ok, (gam - 2.0 * gAu) / (2.0 * np.where(ok, gAg, 1.0)), 0.0)


def period_forms(k: np.ndarray, d: np.ndarray, m: float, dt: float, P: np.ndarray,
                 port: Union[np.ndarray, str, None] = None) -> np.ndarray:
    """The exact per-period quadratic forms M_n (n = 0 .. N-1), shape (N, 3, 3).

    Parameters
    ----------
    k, d : ndarray, shape (N + 1,)
        Held stiffness [N/m] and damping [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    P : ndarray, shape (N + 1, 2, 2)
        Storage matrices at the samples in the (e, e') basis; P[:, 1, 1] must be m and the port
        parameter of period n is b_n = P[n, 0, 1] (see module docstring).
    port : ndarray of shape (N,), "best" or None
        Port parameter c_n of each period (r = e' + (c_n/m) e) [N s/m]; ``"best"`` the one that
        maximises the force direction (:func:`held_port`); None: b_n.

    Returns
    -------
    ndarray
        z^T M_n z = int r f dt - (V_{n+1}(x_{n+1}) - V_n(x_n)) [J] for z = (e_n, e'_n, f_n)
        in [m, m/s, N].
    """
    E, _ = _form_entries(k, d, m, dt, P, port)
    M = np.empty(E[0, 0].shape + (3, 3))
    for (i, j), v in E.items():
        M[:, i, j] = M[:, j, i] = v
    return M


def _split_forms(kappa, delta, m, dt, Q11, Q12, Q22, parts, rho):
    """D_n and g(dt) for periods split into ``parts`` equal pieces (stiff axes)."""
    h = dt / parts
    _GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
    nodes = 0.5 * h * (1.0 + _GL_X)[:, None]
    weights = 0.5 * h * _GL_W[:, None, None, None]

    def mat(ge, gv):
        G = np.empty(np.shape(ge[0]) + (2, 3))
        for i in range(3):
            G[..., 0, i], G[..., 1, i] = ge[i], gv[i]
        return G

    Gq = mat(*_g_rows(kappa, delta, m, nodes[:, 0], rho * h))                       # (8, N, 2, 3)
    Gh = mat(*_g_rows(kappa, delta, m, np.full(1, h), rho * h))[0]   # (N, 2, 3)
    Q = np.empty(kappa.shape + (2, 2))
    Q[:, 0, 0], Q[:, 0, 1], Q[:, 1, 0], Q[:, 1, 1] = Q11, Q12, Q12, Q22
    G0 = np.zeros(kappa.shape + (3, 3))
    G0[:, 0, 0] = G0[:, 1, 1] = G0[:, 2, 2] = 1.0        # z -> (x, f) at the start of a piece
    D = np.zeros(kappa.shape + (3, 3))
    Ie = np.zeros(kappa.shape + (3,))
    for _ in range(parts):
        Gz = np.einsum("qnij,njk->qnik", Gq, G0)             # x(t) over the piece, as rows in z
        QG = np.einsum("nij,qnjk->qnik", Q, Gz)
        D += 0.5 * np.sum(weights * np.einsum("qnji,qnjk->qnik", Gz, QG), axis=0)
        Ie += np.sum(weights[..., 0] * Gz[:, :, 0, :], axis=0)
        x_end = np.einsum("nij,njk->nik", Gh, G0)
        G0 = np.concatenate([x_end, G0[:, 2:3, :]], axis=1)
    he = tuple(G0[:, 0, i] for i in range(3))
    hv = tuple(G0[:, 1, i] for i in range(3))
    return D, he, hv, tuple(Ie[:, i] for i in range(3))


def energy_scale(k: np.ndarray, m: float, d: Optional[np.ndarray] = None, dt: Optional[float] = None) -> np.ndarray:
    """Stiffness of the e-direction of the margins' scale N_n [N/m]: k_n, floored.

    The floor is 1e-6 of the profile's largest max(k, d^2/m) (d^2/m is the e-coefficient of
    V4's storage, the only one left where k = 0); for a profile with k = d = 0 everywhere (a
    free mass, whose forms vanish identically) it is m/dt^2, the stiffness that relates e to the
    velocity e/dt of one period.

    Parameters
    ----------
    k : ndarray, shape (N,)
        Stiffness of the periods [N/m].
    m : float
        Mass [kg].
    d : ndarray, shape (N,) or (N + 1,), optional
        Damping [N s/m] (its d^2/m enters the floor).
    dt : float, optional
        Sample period [s] (the floor of a profile without stiffness or damping).

    Returns
    -------
    ndarray, shape (N,)
        max(k_n, floor) [N/m].
    """
    k = np.asarray(k, float)
    top = float(np.max(np.abs(k))) if k.size else 0.0
    if d is not None and np.size(d):
        top = max(top, float(np.max(np.asarray(d, float) ** 2)) / m)
    if top > 0 and np.isfinite(top):
        floor = 1e-6 * top
    elif dt is not None and dt > 0:
        floor = m / dt**2
    else:
        floor = 1.0
    return np.maximum(k, floor)
