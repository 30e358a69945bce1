"""The margin of every period: the smallest eigenvalue of M_n relative to N_n(z).

A closed-form eigenvalue of symmetric 3 x 3 matrices (vectorised, deflated where it loses
digits), runs of identical periods computed once, and the storage's own margin P_n >= 0.
"""

from __future__ import annotations

from typing import Optional, Union

import numpy as np

from ..errors import InputError
from .forms import _axis_rho, energy_scale, _period_entries, _scales
from .storages import FORCES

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
