"""The passivity conditions of V2, V3, V4 and the coefficients of (17)-(18) and (31), written once.

Every function uses only ``+ - * /`` on its arguments, so the same code evaluates plain floats
(the streaming filters), numpy arrays (the checker, :mod:`vicopt.conditions`) and CasADi SX
expressions (the designer's constraints, :mod:`vicopt.designer.storages`). The derivatives are
inputs: the checker and the designer pass the grid's central differences, the filters the
rates of their transition.

Units: k [N/m], d and b [N s/m], m [kg], alpha [1/s]; first derivatives per second, second
derivatives per second squared. Each condition is returned as ``(margin, scale)``: the
condition holds when ``margin >= 0``; ``scale`` (same unit) is what the checker's relative
tolerance refers to.
"""

from __future__ import annotations

from typing import Any, Dict, NamedTuple, Tuple

X = Any  # float, numpy array or casadi.SX: only + - * / are used

#: Paper formula of each condition (for reports), keyed by its equation number.
FORMULAS = {
    "(12)": "d - alpha m >= 0",
    "(13)": "2 alpha k - kdot - alpha ddot >= 0",
    "(29)": "k - ddot >= 0",
    "(30)": "2 (d/m)(k - ddot) - kdot + dddot >= 0",
    "(25)": "c = k + b (d - b)/m - bdot >= 0",
    "(26)": "d - b >= 0",
    "(27)": "(b/m)(k - bdot) - cdot/2 >= 0",
}


def v2(k: X, d: X, kdot: X, ddot: X, m: float, alpha: float) -> Dict[str, Tuple[X, X]]:
    """Conditions (12) and (13) of storage V2 (10) (Kronander and Billard).

    Parameters
    ----------
    k, d : float, ndarray or casadi.SX
        Stiffness [N/m] and damping [N s/m]; arrays of one shape, e.g. (N - 1,) interior samples.
    kdot, ddot : same type and shape as ``k``
        Their first time derivatives [N/(m s)], [N/m].
    m : float
        Mass [kg].
    alpha : float
        The scalar alpha of V2 [1/s].

    Returns
    -------
    dict
        ``{"(12)": (d - alpha m, d), "(13)": (2 alpha k - kdot - alpha ddot, 2 alpha k)}``:
        (margin, scale) per condition, [N s/m] for (12) and [N/(m s)] for (13), each of the
        arguments' shape. A condition holds where its margin is >= 0.
    """
    return {"(12)": (d - alpha * m, d),
            "(13)": (2 * alpha * k - kdot - alpha * ddot, 2 * alpha * k)}


def v4(k: X, d: X, kdot: X, ddot: X, dddot: X, m: float) -> Dict[str, Tuple[X, X]]:
    """Conditions (29) and (30) of storage V4 (28), the d-double-dot term of (30) kept.

    Parameters
    ----------
    k, d : float, ndarray or casadi.SX
        Stiffness [N/m] and damping [N s/m]; arrays of one shape.
    kdot, ddot : same type and shape as ``k``
        First time derivatives [N/(m s)], [N/m].
    dddot : same type and shape as ``k``
        Second time derivative of the damping [N/(m s)].
    m : float
        Mass [kg].

    Returns
    -------
    dict
        ``{"(29)": (k - ddot, k), "(30)": (2 (d/m)(k - ddot) - kdot + dddot, 2 d k / m)}``:
        (margin, scale) per condition, [N/m] for (29) and [N/(m s)] for (30).
    """
    return {"(29)": (k - ddot, k),
            "(30)": (2 * d / m * (k - ddot) - kdot + dddot, 2 * d * k / m)}


def v3(k: X, d: X, b: X, kdot: X, ddot: X, bdot: X, bddot: X, m: float) -> Dict[str, Tuple[X, X]]:
    """Conditions (25)-(27) of storage V3 (23) with a time-varying port coefficient b(t).

    c = k + b (d - b)/m - bdot and cdot = kdot + [bdot (d - b) + b (ddot - bdot)]/m - bddot (the
    derivative of c written with the same first and second derivatives, so that b = d gives half
    of (30) and b = alpha m half of (13)).

    Parameters
    ----------
    k, d, b : float, ndarray or casadi.SX
        Stiffness [N/m], damping [N s/m] and port coefficient b [N s/m]; arrays of one shape.
    kdot, ddot, bdot : same type and shape as ``k``
        First time derivatives [N/(m s)], [N/m], [N/m].
    bddot : same type and shape as ``k``
        Second time derivative of b [N/(m s)].
    m : float
        Mass [kg].

    Returns
    -------
    dict
        (margin, scale) per condition: ``"(25)"``: (c, k) [N/m]; ``"(26)"``: (d - b, d)
        [N s/m]; ``"(27)"``: ((b/m)(k - bdot) - cdot/2, b k / m) [N/(m s)].
    """
    c = k + b * (d - b) / m - bdot
    cdot = kdot + (bdot * (d - b) + b * (ddot - bdot)) / m - bddot
    return {"(25)": (c, k),
            "(26)": (d - b, d),
            "(27)": (b / m * (k - bdot) - 0.5 * cdot, b * k / m)}


class V4Coefficients(NamedTuple):
    """(31) along k = k0 + gamma dk, d = d0 + gamma dd:
    -a1 gammaddot + (a2 + a3 gamma) gammadot - (a4 gamma + a5 gamma^2 + a6) <= 0."""

    a1: float
    a2: float
    a3: float
    a4: float
    a5: float
    a6: float


def v4_coefficients(k0: float, d0: float, dk: float, dd: float, m: float) -> Tuple[float, ...]:
    """Coefficients of (31): condition (30) along a straight transition, multiplied by -1.

    Along k = k0 + gamma dk, d = d0 + gamma dd one has kdot = gammadot dk, ddot = gammadot dd
    and dddot = gammaddot dd, so (30) becomes
    -a1 gammaddot + (a2 + a3 gamma) gammadot - (a4 gamma + a5 gamma^2 + a6) <= 0.

    Parameters
    ----------
    k0, d0 : float
        Start of the transition: stiffness [N/m], damping [N s/m].
    dk, dd : float
        Change over the whole transition (gamma from 0 to 1): [N/m], [N s/m].
    m : float
        Mass [kg].

    Returns
    -------
    tuple of 6 float
        (a1, ..., a6) with a1 = dd, a2 = dk + 2 d0 dd / m, a3 = 2 dd^2 / m,
        a4 = 2 (d0 dk + k0 dd) / m, a5 = 2 dk dd / m, a6 = 2 k0 d0 / m. A plain tuple, since
        the streaming filters call this every sample; :class:`V4Coefficients` names the fields.
    """
    tm = 2.0 / m
    return (dd, dk + tm * d0 * dd, tm * dd * dd, tm * (d0 * dk + k0 * dd), tm * dk * dd, tm * k0 * d0)


def v2_coefficients(k0: float, dk: float, dd: float, alpha: float) -> Tuple[float, float, float]:
    """Coefficients (17)-(18) of filter (19): condition (13) along a straight transition.

    Along k = k0 + gamma dk, d = d0 + gamma dd, (13) reads
    gammadot (alpha dd + dk) <= 2 alpha (k0 + gamma dk).

    Parameters
    ----------
    k0 : float
        Stiffness at the start of the transition [N/m].
    dk, dd : float
        Change of stiffness [N/m] and damping [N s/m] over the whole transition.
    alpha : float
        The scalar alpha of V2 [1/s].

    Returns
    -------
    den, a, b : float
        den = alpha dd + dk [N/m]; for den > 0 the bound gammadot <= a gamma + b [1/s] with
        a = 2 alpha dk / den and b = 2 alpha k0 / den; a = b = inf when den <= 0 (no bound).
    """
    den = alpha * dd + dk
    if den > 0:
        return den, 2.0 * alpha * dk / den, 2.0 * alpha * k0 / den
    return den, float("inf"), float("inf")


def v3_held(k0: X, k1: X, d0: X, d1: X, d2: X, m: float, dt: float, beta: float) -> Tuple[X, X]:
    """The e-direction condition of the held V3 storage of a V4-type profile over period n.

    The storage of :func:`vicopt.sampled.held_storage` (docs/sampled.md): b_j = beta d_j,
    p_j = k_j + b_j d_j/m - bdot_j (1 - dt d_j/(2m)) - dt b_j k_j/m with
    bdot_j = (b_{j+1} - b_j)/dt. To leading order in dt, the e^2 entry of the period's form is
    dt X_n with X_n = b_bar k_n/m - (p_{n+1} - p_n)/(2 dt), b_bar = (b_n + b_{n+1})/2: (27) on
    the held profile's own stencil (forward differences over the period, the second difference
    centred at n + 1). Arguments are the samples n, n+1 (k0, k1) and n, n+1, n+2 (d0, d1, d2).

    Returns ``(2 X_n, 2 b_bar k_n / m)`` [N/(m s)]: margin and scale. With beta = 1 and dt -> 0
    it is (30): 2 (d/m) k - kdot - (d^2)dot/m + dddot.

    Parameters
    ----------
    k0, k1 : X
        Stiffness at samples n, n+1 [N/m].
    d0, d1, d2 : X
        Damping at samples n, n+1, n+2 [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    beta : float
        1 - epsilon [-].
    """
    s = beta * (d0 + d1) * k0 / m
    bd0, bd1 = beta * (d1 - d0) / dt, beta * (d2 - d1) / dt
    dp = ((k1 - k0) + beta * (d1 * d1 - d0 * d0) / m - bd1 * (1 - 0.5 * dt * d1 / m)
          + bd0 * (1 - 0.5 * dt * d0 / m) - dt * beta * (d1 * k1 - d0 * k0) / m)
    return s - dp / dt, s
