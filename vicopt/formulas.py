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
    """V2 (10) of Kronander and Billard: (12) d - alpha m >= 0 [N s/m], scale d;
    (13) 2 alpha k - kdot - alpha ddot >= 0 [N/(m s)], scale 2 alpha k."""
    return {"(12)": (d - alpha * m, d),
            "(13)": (2 * alpha * k - kdot - alpha * ddot, 2 * alpha * k)}


def v4(k: X, d: X, kdot: X, ddot: X, dddot: X, m: float) -> Dict[str, Tuple[X, X]]:
    """V4 (28): (29) k - ddot >= 0 [N/m], scale k; (30) 2 (d/m)(k - ddot) - kdot + dddot >= 0
    [N/(m s)], scale 2 d k / m (the d-double-dot term kept)."""
    return {"(29)": (k - ddot, k),
            "(30)": (2 * d / m * (k - ddot) - kdot + dddot, 2 * d * k / m)}


def v3(k: X, d: X, b: X, kdot: X, ddot: X, bdot: X, bddot: X, m: float) -> Dict[str, Tuple[X, X]]:
    """V3 (23) with b(t): c = k + b (d - b)/m - bdot, cdot = kdot + [bdot (d - b) + b (ddot - bdot)]/m
    - bddot (the derivative of c written with the same first and second derivatives, so that
    b = d gives half of (30) and b = alpha m half of (13)); (25) c >= 0 [N/m], scale k;
    (26) d - b >= 0 [N s/m], scale d; (27) (b/m)(k - bdot) - cdot/2 >= 0 [N/(m s)], scale b k / m."""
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
    """Coefficients of (31): (30) with kdot = gammadot dk, ddot = gammadot dd,
    dddot = gammaddot dd, multiplied by -1: (a1, ..., a6) with a1 = dd, a2 = dk + 2 d0 dd / m,
    a3 = 2 dd^2 / m, a4 = 2 (d0 dk + k0 dd) / m, a5 = 2 dk dd / m, a6 = 2 k0 d0 / m (a plain tuple:
    the streaming filters call this every sample; :class:`V4Coefficients` names the fields)."""
    tm = 2.0 / m
    return (dd, dk + tm * d0 * dd, tm * dd * dd, tm * (d0 * dk + k0 * dd), tm * dk * dd, tm * k0 * d0)


def v2_coefficients(k0: float, dk: float, dd: float, alpha: float) -> Tuple[float, float, float]:
    """(17)-(18): (13) along the transition is gammadot (alpha dd + dk) <= 2 alpha (k0 + gamma dk);
    returns (den, a, b) with den = alpha dd + dk and, for den > 0, gammadot <= a gamma + b,
    a = 2 alpha dk / den, b = 2 alpha k0 / den (a = b = inf when den <= 0: no bound)."""
    den = alpha * dd + dk
    if den > 0:
        return den, 2.0 * alpha * dk / den, 2.0 * alpha * k0 / den
    return den, float("inf"), float("inf")
