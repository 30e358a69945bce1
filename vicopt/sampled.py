"""The sampled-data (zero-order-hold) certificate: passivity of the profile the controller applies.

A controller holds (k_n, d_n) over each period [t_n, t_{n+1}), so per axis the loop of paper (2),
m e'' + d e' + k e = f, is linear time-invariant inside every period. With x = (e, e') [m, m/s]:

    x' = A_n x + B f,   A_n = [[0, 1], [-k_n/m, -d_n/m]],   B = [0, 1/m]^T.

Storages at the samples are V_n(x) = 1/2 x^T P_n x [J] with P_n = [[p_n, b_n], [b_n, m]], the
storage family of paper (23) (V3); its port variable over period n is r = e' + (b_n/m) e [m/s]
(paper (20)):

- ``v4`` (28): b_n = d_n, p_n = k_n + d_n^2/m - ddot_n, ddot_n the central difference of d
  (held constant outside the run: :func:`vicopt.conditions.held_rate`), the storage that
  :mod:`vicopt.sim1d` records along its trajectories;
- ``v2`` (10): b_n = alpha m, p_n = k_n + alpha d_n.

Condition of period n (the force f held over the period, like the impedance):

    V_{n+1}(x_{n+1}) - V_n(x_n) <= int_{t_n}^{t_{n+1}} r f dt   for every x_n and f_n.

Both sides are exact quadratic forms in z = (e_n, e'_n, f_n); their difference is
z^T M_n z >= 0 with M_n = D_n - J_n (3 x 3), where

- D_n = 1/2 int_0^dt g(s)^T Q_n g(s) ds is the dissipation of V_n inside the period, with
  x(t_n + s) = g(s) z, g(s) = [exp(A_n s) | int_0^s exp(A_n u) du B], and
  Q_n = -(A_n^T P_n + P_n A_n) = [[2 b k/m, k + b d/m - p], [., 2 (d - b)]] (held values);
  because P_n B equals the port's row (b/m, 1), V_n changes inside the period by exactly
  int r f - 1/2 int x^T Q_n x, with no force term left over;
- J_n = 1/2 g(dt)^T (P_{n+1} - P_n) g(dt) is the change of storage at the sample.

Evaluating D_n and J_n separately (instead of subtracting storages of order m e'^2) keeps the
quadratic form accurate to rounding where it is of order dt^3 (the velocity direction) or
dt^5 (the force direction). exp(A_n s) and its integral are power series in A_n reduced to
span{I, A_n} by Cayley-Hamilton (A^2 = -(d/m) A - (k/m) I), summed to rounding (no scipy), and
the integral of D_n is an 8-node Gauss-Legendre rule (exact for the polynomial part up to degree
15; the remainder is below 1e-20 relative for |lambda| dt <= 1). A run of consecutive periods
with identical inputs (held levels) is computed once and its margin repeated
(:func:`period_margins`, bit-identical to computing every period).

Reported margin of period n: the smallest value of z^T M_n z / N_n(z) [-], with the scale
N_n(z) = 1/2 k_n e^2 + 1/2 m e'^2 + dt^2 f^2 / (2 m), i.e. the mechanical energy of the held loop
plus the kinetic energy of the velocity step dt f/m that the held force gives the mass in one
period (k_n floored at 1e-6 of the axis's largest max(k, d^2/m), or at m/dt^2 where k = d = 0
everywhere: :func:`energy_scale`). So the margin is the worst fraction of the
storage's scale that one period gains (< 0) or loses (> 0). A period holds when its margin is
>= -rtol * max(dt * max(d)/m, 1e-6): dt d/m is the order of the fraction a damped loop dissipates
per period, and 1e-6 rtol (1e-12 at the default rtol) the margins' own accuracy, which decides
where the damping is 0 (:func:`period_tolerance`). The storage itself must be positive
semi-definite: P_n >= 0 is V4's (29), k - ddot >= 0, and V2's c = k + alpha d - alpha^2 m >= 0
(implied by (12)); its margin is the smallest eigenvalue of P_n relative to diag(k_n, m), with the
tolerance rtol.

Limit dt -> 0 (docs/sampled.md): M_n / dt -> 1/2 Q_n(0) evaluated with the sample's rates, which
for V4 is 1/2 diag((30), 0) in x and for V2 is diag((13)/2, (12)) -- the sample certificate --
and the force row vanishes. Where V4 has no dissipation (the e' direction: d - b = 0) the sign is
decided by the next order, -dt (d_{n+1} - d_n)/2: V4 gains energy over every period in which
the damping rises. That is a property of V4 under a zero-order hold, measured in closed loop by
:mod:`vicopt.sim1d`, not an artefact of the check.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Callable, Dict, List, Optional, Tuple, Union

import numpy as np

from .conditions import DEFAULT_RTOL, WorstSample, held_rate, profile_alpha
from .errors import InputError
from .profile import Profile

#: ``v3-held``: the storage of the V3 family (23) that certifies a V4-type profile as held
#: (:func:`held_storage`, docs/sampled.md "The held V3 storage of a V4 profile").
HELD_STORAGE = "v3-held"
#: The storages whose held form is built from the profile's k and d alone (the report columns).
SAMPLED_STORAGES = ("v2", "v4", HELD_STORAGE)
#: ``v3``: the held V3 storage (the same p_n as :func:`held_storage`) with the profile's own b, the
#: ``b`` column a V3 design writes (:func:`held_storage_b`, docs/sampled.md "A V3 profile's own b").
PROFILE_B_STORAGE = "v3"
#: Every storage ``check --sampled`` (:func:`check_sampled`) accepts.
SAMPLED_CHECKS = SAMPLED_STORAGES + (PROFILE_B_STORAGE,)
#: The storage whose sampled check certifies a design (or filter output) made for a storage:
#: V2 profiles are certified held by V2 itself, V4 profiles by the held V3 storage, V3 profiles
#: by the held V3 storage with their own b.
HELD_CERTIFICATE = {"v2": "v2", "v4": HELD_STORAGE, "v3": PROFILE_B_STORAGE}
#: lambda and c of the held storage's epsilon = lambda max_n r_n + c (omega dt)^2 (held_epsilon).
HELD_RISE_FACTOR = 2.0
HELD_OMEGA_FACTOR = 2.0
#: Largest rise ratio r_n per period the smooth V4 filter and the offline V4 design allow
#: (held_bounds; r = 0.01 is a 2 % rise of the damping over one period).
HELD_RISE_CAP = 0.01
#: Largest epsilon the smooth V4 filter and the offline V4 design plan for (held_bounds).
HELD_EPS_LIMIT = 0.5
#: Floor of a period's tolerance relative to rtol [-]: the margins are computed to about 1e-12
#: absolute (:func:`_min_eig_sym3`), i.e. 1e-6 rtol at the default rtol 1e-6, so a margin
#: above -rtol * MARGIN_FLOOR is zero to the check's own accuracy (it decides where the loop
#: dissipates less than that per period, e.g. d = 0 everywhere, where dt max(d)/m is 0).
MARGIN_FLOOR = 1e-6
#: Relative margin on (27) over each period (formulas.v3_held) that the smooth V4 filter and the
#: offline V4 design keep, covering the O(dt) remainder of the exact per-period form.
HELD_MARGIN = 1e-3
#: ``held``: the external force is held over each period, like the impedance (the certificate);
#: ``none``: no external force (the free response, what the 1-D closed loop of compare runs).
FORCES = ("held", "none")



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


# ----------------------------------------------------------------- eigenvalues
def _min_eig_sym3(E) -> np.ndarray:
    """Smallest eigenvalue of symmetric 3 x 3 matrices given by their entries E[(i, j)], i <= j.

    Closed form (trigonometric, on the deviatoric part (M - q I)/p scaled to unit size, so no
    power of 1/p can overflow; a multiple of the identity, p = 0, gives q exactly). Where the
    smallest eigenvalue is the better separated one, one Newton step on det(M - lam I) refines
    it (its error is then about eps p^2 / gap, gap = distance to the next eigenvalue). Where that
    estimate exceeds 1e-12 (a near-double root, where the closed form loses up to half the
    digits), the well separated largest eigenvalue's eigenvector is deflated and the smallest
    eigenvalue is that of the 2 x 2 projection onto its orthogonal complement, accurate to
    rounding of the matrix. The margins this serves are O(1) or smaller (fractions of the
    storage's scale), so the result is within about 1e-12 absolute.
    """
    a, b, c = E[0, 0], E[1, 1], E[2, 2]
    d, e, f = E[0, 1], E[1, 2], E[0, 2]
    q = (a + b + c) / 3.0
    aq, bq, cq = a - q, b - q, c - q
    p = np.sqrt((aq * aq + bq * bq + cq * cq + 2.0 * (d * d + e * e + f * f)) / 6.0)
    ok = p > 1e-280
    inv = np.where(ok, 1.0 / np.where(ok, p, 1.0), 0.0)
    A, B, C, Dd, Ee, F = aq * inv, bq * inv, cq * inv, d * inv, e * inv, f * inv
    detB = A * (B * C - Ee * Ee) - Dd * (Dd * C - Ee * F) + F * (Dd * Ee - B * F)
    phi = np.arccos(np.clip(0.5 * detB, -1.0, 1.0)) / 3.0
    lam = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    top = q + 2.0 * p * np.cos(phi)
    mid = 3.0 * q - lam - top
    x, y, z = a - lam, b - lam, c - lam
    yz, xz, xy = y * z - e * e, x * z - f * f, x * y - d * d
    det = x * yz - d * (d * z - e * f) + f * (d * e - y * f)
    ddet = -(yz + xz + xy)
    step = det / np.where(ddet != 0, ddet, 1.0)
    out = np.where(np.abs(step) < 1e-3 * (np.abs(lam) + p + 1e-300), lam - step, lam)
    # error of the refined root about eps p^2 / gap: deflate where it could exceed 1e-12 (margins
    # are fractions of the storage's scale; a period's tolerance rtol dt d/m is ~1e-10 or more)
    gap = mid - lam
    close = np.nonzero(ok & (gap < top - mid) & (1e-12 * gap < 10.0 * np.finfo(float).eps * p * p))[0]
    if close.size:
        out[close] = _deflated_min(a[close], b[close], c[close], d[close], e[close], f[close], top[close])
    return out


def _deflated_min(a, b, c, d, e, f, top):
    """Smallest eigenvalue of [[a, d, f], [d, b, e], [f, e, c]] whose largest eigenvalue ``top``
    is well separated from the other two.

    v, the eigenvector of ``top``, is the longest cross product of two rows of M - top I (its
    error is rounding of M over the gap to ``top``); the other two eigenvalues are those of the
    2 x 2 projection U^T M U onto an orthonormal basis U of the complement of v, whose smaller
    eigenvalue (a - c)^2/4 + b^2 form, no cancellation) is accurate to rounding of M.
    """
    r0, r1, r2 = (a - top, d, f), (d, b - top, e), (f, e, c - top)

    def cross(u, w):
        return (u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0])

    def norm2(w):
        return w[0] * w[0] + w[1] * w[1] + w[2] * w[2]

    v = cross(r0, r1)
    nv = norm2(v)
    for w in (cross(r0, r2), cross(r1, r2)):
        nw = norm2(w)
        better = nw > nv
        v = tuple(np.where(better, wi, vi) for wi, vi in zip(w, v, strict=True))
        nv = np.where(better, nw, nv)
    scale = 1.0 / np.sqrt(np.where(nv > 0, nv, 1.0))
    v0, v1, v2 = v[0] * scale, v[1] * scale, v[2] * scale
    # orthonormal basis (u1, u2) of the complement of v, branch-free (Duff et al., JCGT 6(1), 2017)
    sg = np.where(v2 >= 0, 1.0, -1.0)
    aa = -1.0 / (sg + v2)
    bb = v0 * v1 * aa
    u1 = (1.0 + sg * v0 * v0 * aa, sg * bb, -sg * v0)
    u2 = (bb, sg + v1 * v1 * aa, -v1)

    def mul(u):
        return (a * u[0] + d * u[1] + f * u[2], d * u[0] + b * u[1] + e * u[2], f * u[0] + e * u[1] + c * u[2])

    m1, m2 = mul(u1), mul(u2)
    a11 = u1[0] * m1[0] + u1[1] * m1[1] + u1[2] * m1[2]
    a22 = u2[0] * m2[0] + u2[1] * m2[1] + u2[2] * m2[2]
    a12 = u1[0] * m2[0] + u1[1] * m2[1] + u1[2] * m2[2]
    return 0.5 * (a11 + a22) - np.sqrt(0.25 * (a11 - a22) ** 2 + a12 * a12)


# ----------------------------------------------------------------- storages
def storage_matrices(k: np.ndarray, d: np.ndarray, m: float, dt: float, storage: str,
                     alpha: Optional[float] = None) -> np.ndarray:
    """P_n of V4 (28) or V2 (10) at every sample, in the basis (e, e') (module docstring).

    Parameters
    ----------
    k, d : ndarray, shape (N + 1,)
        Held stiffness [N/m] and damping [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s]; V4's ddot is :func:`vicopt.conditions.held_rate` on it.
    storage : {"v4", "v2"}
        V4: [[k + d^2/m - ddot, d], [d, m]]; V2: [[k + alpha d, alpha m], [alpha m, m]].
    alpha : float, optional
        alpha of V2 [1/s]; required for ``v2``.

    Returns
    -------
    ndarray, shape (N + 1, 2, 2)
        [N/m, N s/m; N s/m, kg].

    Raises
    ------
    InputError
        ``v2`` without alpha, or a storage other than V2 and V4.
    """
    k = np.asarray(k, float)
    d = np.asarray(d, float)
    P = np.empty(k.shape + (2, 2))
    P[:, 1, 1] = m
    if storage == "v4":
        P[:, 0, 0] = k + d * d / m - held_rate(d, dt)
        P[:, 0, 1] = P[:, 1, 0] = d
    elif storage == "v2":
        if alpha is None:
            raise InputError("alpha", alpha, "V2 needs alpha")
        P[:, 0, 0] = k + alpha * d
        P[:, 0, 1] = P[:, 1, 0] = alpha * m
    else:
        raise InputError("storage", storage, f"the sampled check supports {', '.join(SAMPLED_STORAGES)}")
    return P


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


def period_margins(k: np.ndarray, d: np.ndarray, m: float, dt: float, P: np.ndarray,
                   port: Union[np.ndarray, str, None] = None, force: str = "held",
                   reuse_repeats: bool = True) -> np.ndarray:
    """Relative margin of every period: min over z of z^T M_n z / N_n(z) [-] (module docstring).

    A period's margin depends only on its own inputs (k_n, d_n, P_n, P_{n+1} and its port) and
    on two numbers of the whole axis (rho of :func:`_axis_rho`, the floor of the scale), so a
    period whose inputs all equal the previous period's has the previous margin: with
    ``reuse_repeats`` each run of identical consecutive periods is computed once and its margin
    repeated (docs/sampled.md "Speed"; bit-identical to computing every period).

    Parameters
    ----------
    k, d : ndarray, shape (N + 1,)
        Held stiffness [N/m] and damping [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    P : ndarray, shape (N + 1, 2, 2)
        Storage matrices (:func:`storage_matrices`).
    port : ndarray of shape (N,), "best" or None, optional
        Port parameter of each period, as :func:`period_forms` (None: P_n's b_n); ``"best"`` is
        ignored with ``force="none"`` (no force, no supply).
    force : {"held", "none"}, optional
        ``held``: over states and held forces (3 x 3); ``none``: over states with no external
        force (the 2 x 2 state block of M_n, the free response).
    reuse_repeats : bool, optional
        Compute a run of identical consecutive periods once (default); False computes every
        period (the reference the tests compare with).

    Returns
    -------
    ndarray, shape (N,)
        The margin of each period [-]: the worst fraction of the storage's scale N_n it loses
        (> 0) or gains (< 0). Finite for every finite profile, k = 0 and d = 0 included.

    Raises
    ------
    InputError
        An unknown ``force``, or a rate too slow for the stiffest axis (|lambda| dt > 50).
    """
    if force not in FORCES:
        raise InputError("force", force, f"must be one of {', '.join(FORCES)}")
    k = np.asarray(k, float)
    d = np.asarray(d, float)
    P = np.asarray(P, float)
    if force == "none" and isinstance(port, str):
        port = None
    elif port is not None and not isinstance(port, str):
        port = np.asarray(port, float)
    kn, dn, P0, P1 = k[:-1], d[:-1], P[:-1], P[1:]
    rho = _axis_rho(kn, dn, m, dt)
    ks = energy_scale(kn, m, d, dt)
    starts = _run_starts(kn, dn, P0, P1, port) if reuse_repeats else None
    if starts is not None:
        kn, dn, P0, P1, ks = kn[starts], dn[starts], P0[starts], P1[starts], ks[starts]
        if isinstance(port, np.ndarray):
            port = port[starts]
    E, _ = _period_entries(kn, dn, m, dt, P0, P1, rho, ks, port)
    sc = _scales(ks, m, dt)
    En = {(i, j): v * sc[i] * sc[j] for (i, j), v in E.items()}
    if force == "none":
        a, b, c = En[0, 0], En[0, 1], En[1, 1]
        mu = 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)
    else:
        mu = _min_eig_sym3(En)
    if starts is None:
        return mu
    return np.repeat(mu, np.diff(np.append(starts, k.size - 1)))


def _run_starts(kn, dn, P0, P1, port) -> Optional[np.ndarray]:
    """First period of each run of consecutive periods with equal inputs (k_n, d_n, P_n,
    P_{n+1} and an explicit port), or None where no period repeats the previous one.

    Equality is ``==`` of the floats (a NaN equals nothing, so a NaN period is computed alone).
    """
    n = kn.size
    if n < 2:
        return None
    cols = [kn, dn, P0[:, 0, 0], P0[:, 0, 1], P0[:, 1, 1], P1[:, 0, 0], P1[:, 0, 1], P1[:, 1, 1]]
    if isinstance(port, np.ndarray):
        cols.append(port)
    same = cols[0][1:] == cols[0][:-1]
    for c in cols[1:]:
        same &= c[1:] == c[:-1]
    if not same.any():
        return None
    new = np.empty(n, bool)
    new[0] = True
    np.logical_not(same, out=new[1:])
    return np.flatnonzero(new)


def storage_margins(P: np.ndarray, k: np.ndarray, m: float, d: Optional[np.ndarray] = None,
                    dt: Optional[float] = None) -> np.ndarray:
    """Smallest eigenvalue of P_n relative to diag(k_n, m) [-] (P_n >= 0: V4's (29), V2's c >= 0).

    Parameters
    ----------
    P : ndarray, shape (N + 1, 2, 2)
        Storage matrices (:func:`storage_matrices`).
    k : ndarray, shape (N + 1,)
        Stiffness [N/m], floored for the scale as in the per-period margins
        (:func:`energy_scale`, with ``d`` and ``dt``).
    m : float
        Mass [kg].
    d : ndarray, shape (N + 1,), optional
        Damping [N s/m] (its d^2/m enters the floor).
    dt : float, optional
        Period [s] (the floor m/dt^2 of an axis with k = d = 0).

    Returns
    -------
    ndarray, shape (N + 1,)
    """
    ks = energy_scale(np.asarray(k, float), m, d, dt)
    a = P[:, 0, 0] / ks
    c = P[:, 1, 1] / m
    b = P[:, 0, 1] / np.sqrt(ks * m)
    return 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)


# ----------------------------------------------------------------- results
@dataclass(frozen=True)
class SampledAxis(WorstSample):
    """Sampled-data margins of one axis.

    ``margin[n]`` [-] belongs to period [t_n, t_{n+1}) (``t`` are the period starts [s]);
    ``storage_margin[n]`` [-] to the storage at sample n. ``min_margin`` and ``t_min``
    (:class:`~vicopt.conditions.WorstSample`) are the worst period's margin, a fraction of the
    storage's scale [-], and its start [s].
    """

    axis: str
    storage: str
    force: str
    t: np.ndarray
    margin: np.ndarray
    tolerance: float
    t_samples: np.ndarray
    storage_margin: np.ndarray
    rtol: float
    #: epsilon of the held V3 storage (``v3-held``: b = (1 - epsilon) d) [-]; None otherwise
    epsilon: Optional[float] = None
    #: why the storage does not exist on this axis (``v3-held`` where b = 0: :func:`held_refusal`);
    #: the axis then fails whatever its margins. None: it exists.
    reason: Optional[str] = None
    #: a remark that does not change the verdict (``v3-held`` without a held plan:
    #: :func:`held_plan_note`); None otherwise
    note: Optional[str] = None

    @property
    def n_violations(self) -> int:
        """Periods whose margin is below -tolerance or not finite (a NaN margin never passes)."""
        return int(np.sum(~(np.isfinite(self.margin) & (self.margin >= -self.tolerance))))

    @property
    def min_storage_margin(self) -> float:
        return float(np.min(self.storage_margin))

    @property
    def n_storage_violations(self) -> int:
        return int(np.sum(~(np.isfinite(self.storage_margin) & (self.storage_margin >= -self.rtol))))

    @property
    def holds(self) -> bool:
        return self.reason is None and self.n_violations == 0 and self.n_storage_violations == 0

    def row(self) -> Dict[str, object]:
        """The axis's verdict as a report row: worst period margin [-] and its time [s], tolerance, violations, the
        storage's own margin, ``holds``, epsilon, ``reason`` and ``note``."""
        i = int(np.argmin(self.storage_margin))
        return {"axis": self.axis, "min_margin": self.min_margin, "t_min_s": self.t_min,
                "tolerance": self.tolerance, "violations": self.n_violations,
                "storage_min_margin": self.min_storage_margin,
                "storage_t_min_s": float(self.t_samples[i]),
                "storage_violations": self.n_storage_violations, "holds": self.holds,
                "epsilon": self.epsilon, "reason": self.reason, "note": self.note}


@dataclass(frozen=True)
class SampledCertificate:
    """Verdict of the sampled-data check for one storage (all axes)."""

    storage: str
    force: str
    rtol: float
    alpha: Optional[float]
    dt: float
    axes: List[SampledAxis] = field(default_factory=list)

    @property
    def holds(self) -> bool:
        return all(a.holds for a in self.axes)

    @property
    def min_margin(self) -> float:
        return min(a.min_margin for a in self.axes)

    def rows(self) -> List[Dict[str, object]]:
        """:meth:`SampledAxis.row` of every axis."""
        return [a.row() for a in self.axes]

    def to_dict(self) -> Dict[str, object]:
        """The certificate as a JSON-ready dict (storage, force model, rtol, alpha [1/s], dt [s], the rows)."""
        return {"storage": self.storage, "sampled": True, "force": self.force, "holds": self.holds,
                "rtol": self.rtol,
                "alpha": self.alpha, "dt_s": self.dt, "axes": self.rows()}


def period_tolerance(d: np.ndarray, m: float, dt: float, rtol: float) -> float:
    """The tolerance of one axis's period margins [-]: rtol max(dt max(d)/m, MARGIN_FLOOR).

    dt d/m is the order of the fraction of the storage's scale that a damped loop dissipates per
    period; MARGIN_FLOOR is the margins' own accuracy (relative to rtol), which decides where
    the damping is 0 or so light that dt max(d)/m falls below it.

    Parameters
    ----------
    d : ndarray, shape (N + 1,)
        Held damping [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    rtol : float
        The check's relative tolerance (>= 0).
    """
    return rtol * max(dt * max(float(np.max(d)), 0.0) / m, MARGIN_FLOOR)


def require_b_column(profile: Profile, field: str = "storage") -> None:
    """Refuse (:class:`InputError` on ``field``) a profile without the ``b`` column on every axis,
    which the held V3 storage with the profile's own b (``v3``, :func:`held_storage_b`) needs.

    Parameters
    ----------
    profile : Profile
        The profile to be checked.
    field : str
        The name the error gives (``--storage`` from the CLI).
    """
    no_b = [n for n, ax in profile.axes.items() if "b" not in ax.extra]
    if no_b:
        raise InputError(field, PROFILE_B_STORAGE, f"the sampled V3 check uses the profile's own b (column "
                         f"b_{no_b[0]}), which axis {no_b[0]} does not have; a V4-type profile is certified "
                         f"held by {HELD_STORAGE}")


def check_sampled(profile: Profile, storage: str, rtol: float = DEFAULT_RTOL,
                  alpha: Optional[float] = None, force: str = "held",
                  reuse_repeats: bool = True) -> SampledCertificate:
    """The sampled-data certificate of a profile held over each period (module docstring).

    Parameters
    ----------
    profile : Profile
        Samples on the controller grid (at least 2).
    storage : {"v4", "v2", "v3-held", "v3"}
        Storage at the samples: V4 (28) with the central-difference damping rate, V2 (10), the
        held V3 storage of a V4-type profile (:func:`held_storage`), or the held V3 storage with
        the profile's own b column (a V3 design; :func:`held_storage_b`).
    rtol : float
        A period holds when its margin >= -rtol * max(dt * max(d)/m, 1e-6)
        (:func:`period_tolerance`); the storage when its margin >= -rtol.
    alpha : float, optional
        alpha of V2 [1/s]; default :func:`vicopt.conditions.profile_alpha`.
    force : {"held", "none"}
        Held external force (the certificate) or none (the free response).
    reuse_repeats : bool
        Compute each run of identical consecutive periods once (:func:`period_margins`; the
        same margins, bit for bit); False computes every period.
    """
    def margins(k: np.ndarray, d: np.ndarray, m: float, dt: float, P: np.ndarray,
                port: Union[str, None]) -> np.ndarray:
        return period_margins(k, d, m, dt, P, port=port, force=force, reuse_repeats=reuse_repeats)

    return check_with(profile, storage, margins, rtol, alpha, force)


#: margins(k, d, m, dt, P, port) -> the relative margin of every period, shape (N,) [-]
MarginsFunction = Callable[[np.ndarray, np.ndarray, float, float, np.ndarray, Union[str, None]], np.ndarray]


def check_with(profile: Profile, storage: str, margins: MarginsFunction, rtol: float = DEFAULT_RTOL,
               alpha: Optional[float] = None, force: str = "held") -> SampledCertificate:
    """The per-axis certificate of :func:`check_sampled` with the period's margins given as a function.

    Shared by :func:`check_sampled` (a held impedance, :func:`period_margins`) and
    :func:`vicopt.sampled_torque.check_held_torque` (a held torque): the arguments' checks, the
    storages (with the held V3 storage's refusal and plan note), the tolerance and the storage
    check are the same; only the forms of a period differ.

    Parameters
    ----------
    profile : Profile
        Samples on the controller grid (at least 2).
    storage : {"v4", "v2", "v3-held", "v3"}
        Storage at the samples (:func:`check_sampled`).
    margins : callable
        ``margins(k, d, m, dt, P, port)`` with k, d of shape (N + 1,) [N/m], [N s/m], m [kg],
        dt [s], P of shape (N + 1, 2, 2) and port "best" (v3-held, v3) or None: the relative margin
        of every period, shape (N,) [-].
    rtol : float
        Tolerance (:func:`check_sampled`).
    alpha : float, optional
        alpha of V2 [1/s]; default :func:`vicopt.conditions.profile_alpha`.
    force : {"held", "none"}
        Force model the margins were computed for (recorded in the result).

    Returns
    -------
    SampledCertificate
    """
    if storage not in SAMPLED_CHECKS:
        raise InputError("storage", storage, f"the sampled check supports {', '.join(SAMPLED_CHECKS)}")
    if storage == PROFILE_B_STORAGE:
        require_b_column(profile)
    if profile.n_samples < 2:
        raise InputError("profile", profile.n_samples, "needs at least 2 samples (one period)")
    if not rtol >= 0:
        raise InputError("rtol", rtol, "must be >= 0")
    if force not in FORCES:
        raise InputError("force", force, f"must be one of {', '.join(FORCES)}")
    a = profile_alpha(profile) if (alpha is None and storage == "v2") else alpha
    dt = profile.dt
    out: List[SampledAxis] = []
    for name, ax in profile.axes.items():
        k, d, m = np.asarray(ax.k, float), np.asarray(ax.d, float), float(ax.mass)
        port, eps, reason, note = None, None, None, None
        if storage == HELD_STORAGE:
            P, eps = held_storage(k, d, m, dt)
            port = "best"
            reason = held_refusal(k, d, m, dt, eps, profile.t)
            note = held_plan_note(k, d, m, dt)
        elif storage == PROFILE_B_STORAGE:
            b = np.asarray(ax.extra["b"], float)
            P = held_storage_b(k, d, b, m, dt)
            port = "best"
            reason = held_b_refusal(d, b, profile.t, rtol)
        else:
            P = storage_matrices(k, d, m, dt, storage, a)
        mu = margins(k, d, m, dt, P, port)
        tol = period_tolerance(d, m, dt, rtol)
        # v3-held: the last storage is the smallest of its family, singular by construction
        last = -1 if storage in (HELD_STORAGE, PROFILE_B_STORAGE) and profile.n_samples > 2 else None
        out.append(SampledAxis(name, storage, force, profile.t[:-1], mu, tol, profile.t[:last],
                               storage_margins(P[:last], k[:last], m, d[:last], dt), rtol, eps,
                               reason, note))
    return SampledCertificate(storage, force, rtol, a if storage == "v2" else None, dt, out)


def format_sampled(cert: SampledCertificate) -> str:
    """Text table of a sampled certificate (for the CLI)."""
    head = (f"storage {cert.storage}, sampled (zero-order hold, dt {cert.dt:g} s, force {cert.force}): "
            f"{'HOLDS' if cert.holds else 'FAILS'} (rtol {cert.rtol:g}")
    head += f", alpha {cert.alpha:.6g} 1/s)" if cert.alpha is not None else ")"
    lines = [head, f"{'axis':<5} {'worst period':>13} {'at t [s]':>10} {'violations':>10} "
                   f"{'storage>=0':>11} {'at t [s]':>10} {'violations':>10}  status"]
    for r in cert.rows():
        lines.append(f"{r['axis']:<5} {r['min_margin']:>13.4g} {r['t_min_s']:>10.3f} {r['violations']:>10d} "
                     f"{r['storage_min_margin']:>11.4g} {r['storage_t_min_s']:>10.3f} "
                     f"{r['storage_violations']:>10d}  {'ok' if r['holds'] else 'FAIL'}")
    for r in cert.rows():
        if r.get("reason"):
            lines.append(f"{r['axis']}: {cert.storage} does not apply: {r['reason']}")
        if r.get("note"):
            lines.append(f"{r['axis']}: {r['note']}")
    eps = [f"{r['axis']} {r['epsilon']:.4g}" for r in cert.rows() if r.get("epsilon") is not None]
    if eps:
        lines.append("held V3 storage (23): b = (1 - eps) d, p = k + b d/m - bdot (1 - dt d/(2m)) - dt b k/m; "
                     "eps per axis: " + ", ".join(eps))
    if cert.storage == PROFILE_B_STORAGE:
        lines.append("held V3 storage (23) with the profile's own b (its b column): "
                     "p = k + b d/m - bdot (1 - dt d/(2m)) - dt b k/m")
    over = "states and held forces" if cert.force == "held" else "states (no external force)"
    lines.append(f"worst period: min over {over} of int r f - (V_(n+1) - V_n), as a fraction of the "
                 "storage's scale (< 0: the storage gains energy over that period)")
    return "\n".join(lines)


def sampled_summary(profile: Profile, storage: str, alpha: Optional[float] = None) -> Optional[Dict[str, object]]:
    """One-line summary of the held-force sampled check for reports (None for V1/V3).

    Parameters
    ----------
    profile : Profile
        The profile held over each period.
    storage : str
        ``v2``, ``v4``, ``v3-held`` or ``v3`` (the profile's own b; None without a ``b`` column);
        any other storage (and a one-sample profile) gives None.
    alpha : float, optional
        alpha of V2 [1/s]; default the profile's own (:func:`vicopt.conditions.profile_alpha`).

    Returns
    -------
    dict or None
        ``holds``, ``min_margin`` [-] (worst period over all axes), ``t_min_s`` [s], ``axis``,
        ``violations`` (periods failing, all axes), ``storage_violations``, ``reason`` (the first
        axis on which the storage does not exist, ``"axis: why"``, or None).
    """
    if storage not in SAMPLED_CHECKS or profile.n_samples < 2:
        return None
    if storage == PROFILE_B_STORAGE and any("b" not in ax.extra for ax in profile.axes.values()):
        return None
    cert = check_sampled(profile, storage, alpha=alpha)
    worst = min(cert.axes, key=lambda a: a.min_margin)
    return {"holds": cert.holds, "min_margin": worst.min_margin, "t_min_s": worst.t_min, "axis": worst.axis,
            "violations": sum(a.n_violations for a in cert.axes),
            "storage_violations": sum(a.n_storage_violations for a in cert.axes),
            "reason": next((f"{a.axis}: {a.reason}" for a in cert.axes if a.reason), None)}


def summary_text(summary: Optional[Dict[str, object]]) -> str:
    """``HOLDS``/``FAILS`` with the worst period, for one report line or table cell."""
    if summary is None:
        return "n/a"
    text = (f"{'HOLDS' if summary['holds'] else 'FAILS'}, worst period {summary['min_margin']:.3g} "
            f"at {summary['t_min_s']:.3f} s ({summary['axis']}), {summary['violations']} periods failing")
    if summary.get("reason"):
        text += f"; the storage does not apply on {summary['reason']}"
    return text
