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
    "(5)": "-kdot >= 0",
    "d>=0": "d >= 0",
    "(12)": "d - alpha m >= 0",
    "(13)": "2 alpha k - kdot - alpha ddot >= 0",
    "(29)": "k - ddot >= 0",
    "(30)": "2 (d/m)(k - ddot) - kdot + dddot >= 0",
    "(25)": "c = k + b (d - b)/m - bdot >= 0",
    "(26)": "d - b >= 0",
    "(27)": "(b/m)(k - bdot) - cdot/2 >= 0",
}


def v1(k: X, d: X, kdot: X, m: float) -> Dict[str, Tuple[X, X]]:
    """Conditions of storage V1 (3): (5) -kdot >= 0 (no rise of the stiffness) and d >= 0.

    Parameters
    ----------
    k, d : float, ndarray or casadi.SX
        Stiffness [N/m] and damping [N s/m]; arrays of one shape.
    kdot : same type and shape as ``k``
        Stiffness rate [N/(m s)].
    m : float
        Mass [kg].

    Returns
    -------
    dict
        ``{"(5)": (-kdot, 2 d k / m), "d>=0": (d, d)}``: (margin, scale) per condition,
        [N/(m s)] and [N s/m].
    """
    return {"(5)": (-kdot, 2 * d * k / m), "d>=0": (d, d)}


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
    c = v3_c(k, d, b, bdot, m)
    cdot = kdot + (bdot * (d - b) + b * (ddot - bdot)) / m - bddot
    return {"(25)": (c, k),
            "(26)": (d - b, d),
            "(27)": (b / m * (k - bdot) - 0.5 * cdot, b * k / m)}


def v3_c(k: X, d: X, b: X, bdot: X, m: float) -> X:
    """The coefficient c = k + b (d - b)/m - bdot of storage V3 (23) [N/m]; (25) is c >= 0.

    Parameters
    ----------
    k, d, b : float, ndarray or casadi.SX
        Stiffness [N/m], damping and port coefficient [N s/m]; arrays of one shape.
    bdot : same type and shape as ``k``
        Rate of b [N/m].
    m : float
        Mass [kg].

    Returns
    -------
    same type and shape as ``k``
        c [N/m].
    """
    return k + b * (d - b) / m - bdot


def v4_forward(k: float, d: float, v_p: float, w_p: float, m: float, dt: float) -> Tuple[float, float, float, float]:
    """(29) and (30) of :func:`v4` at sample n, in the forward rates of the next period.

    A streaming filter at sample n chooses v = (k[n+1] - k[n]) / dt and w = (d[n+1] - d[n]) / dt,
    the past fixes v_p, w_p (period n-1). The checker's differences at n are then
    kdot = (v + v_p)/2, ddot = (w + w_p)/2, dddot = (w - w_p)/dt, and (30) is affine in (v, w):
    (30) = c_d w + c_k v + c0, while (29) k - ddot >= 0 reads w <= w_29.

    Parameters
    ----------
    k, d : float
        Stiffness [N/m] and damping [N s/m] at sample n.
    v_p, w_p : float
        Forward rates of period n-1 [N/(m s)], [N/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].

    Returns
    -------
    w_29 : float
        2 k - w_p [N/m], the largest w that (29) allows.
    c_d, c_k : float
        1/dt - d/m [1/s] and -1/2 [-].
    c0 : float
        2 d k/m - (d/m) w_p - v_p/2 - w_p/dt [N/(m s)].
    """
    return 2.0 * k - w_p, 1.0 / dt - d / m, -0.5, (2.0 / m) * d * k - (d / m) * w_p - 0.5 * v_p - w_p / dt


def v2_forward_cap(k: float, r_p: float, alpha: float) -> float:
    """(13) of :func:`v2` at sample n, in the forward rate of the next period.

    With r = kdot + alpha ddot over period n (forward differences) and r_p over period n-1, the
    checker's central differences at n give (13) as (r + r_p)/2 <= 2 alpha k, i.e. r <= cap.

    Parameters
    ----------
    k : float
        Stiffness at sample n [N/m].
    r_p : float
        Forward rate kdot + alpha ddot of period n-1 [N/(m s)].
    alpha : float
        alpha of V2 [1/s].

    Returns
    -------
    float
        cap = 4 alpha k - r_p [N/(m s)].
    """
    return 4.0 * alpha * k - r_p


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


def v3_held_end(k0: X, d0: X, d1: X, m: float, dt: float, beta: float) -> Tuple[X, X]:
    """:func:`v3_held` for the last period of the grid, N-1 -> N, where the held V3 storage ends.

    At the last sample the storage is the smallest of its family, p_N = b_N^2/m
    (:func:`vicopt.sampled.held_storage`), so X_{N-1} = b_bar k_{N-1}/m - (p_N - p_{N-1})/(2 dt)
    with p_{N-1} as in :func:`v3_held` (its bdot the forward difference to N). Needs no sample
    beyond N.

    Returns ``(2 X_{N-1}, 2 b_bar k_{N-1} / m)`` [N/(m s)]: margin and scale.

    Parameters
    ----------
    k0 : X
        Stiffness at sample N-1 [N/m].
    d0, d1 : X
        Damping at samples N-1, N [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    beta : float
        1 - epsilon [-].
    """
    s = beta * (d0 + d1) * k0 / m
    bd0 = beta * (d1 - d0) / dt
    p0 = k0 + beta * d0 * d0 / m - bd0 * (1 - 0.5 * dt * d0 / m) - dt * beta * d0 * k0 / m
    p1 = beta * beta * d1 * d1 / m
    return s - (p1 - p0) / dt, s


def v3_held_forward(k: float, d: float, v_p: float, w_p: float, m: float, dt: float) -> Tuple[float, float, float]:
    """:func:`v3_held` over period n-1, in the damping rate of period n.

    Samples n-1, n, n+1 with k[n-1] = k - dt v_p, d[n-1] = d - dt w_p and d[n+1] = d + dt w: the
    margin of :func:`v3_held` (arguments k[n-1], k, d[n-1], d, d[n+1]) is
    beta (a0 + c_w w) - v_p, affine in w and in beta (the smooth V4 filter's lower bound on w).

    Parameters
    ----------
    k, d, v_p, w_p, m, dt : float
        As :func:`v4_forward`: k [N/m], d [N s/m] at sample n, the rates of period n-1
        [N/(m s)], [N/m], the mass [kg] and the period [s].

    Returns
    -------
    s : float
        (d[n-1] + d) k[n-1] / m [N/(m s)]: the scale of the margin divided by beta.
    a0 : float
        [N/(m s)].
    c_w : float
        (1 - dt d/(2m)) / dt [1/s].
    """
    d0, k0 = d - dt * w_p, k - dt * v_p
    s = (d0 + d) * k0 / m
    a0 = s - (d * d - d0 * d0) / (m * dt) + (d * k - d0 * k0) / m - w_p * (1.0 - 0.5 * dt * d0 / m) / dt
    return s, a0, (1.0 - 0.5 * dt * d / m) / dt


def v3_held_b(k0: X, k1: X, d0: X, d1: X, b0: X, b1: X, b2: X, m: float, dt: float) -> Tuple[X, X]:
    """:func:`v3_held` with a b of its own (a V3 design's b column), over period n.

    The held V3 storage with the profile's b (:func:`vicopt.sampled.held_storage_b`,
    docs/sampled.md "A V3 profile's own b"): p_j = k_j + b_j d_j/m - bdot_j (1 - dt d_j/(2m)) -
    dt b_j k_j/m, bdot_j = (b_{j+1} - b_j)/dt. The e^2 entry of the period's form is dt X_n to
    leading order, X_n = b_bar k_n/m - (p_{n+1} - p_n)/(2 dt), b_bar = (b_n + b_{n+1})/2. With
    b_j = beta d_j it is :func:`v3_held`.

    Returns ``(2 X_n, 2 b_bar k_n / m)`` [N/(m s)]: margin and scale.

    Parameters
    ----------
    k0, k1 : X
        Stiffness at samples n, n+1 [N/m].
    d0, d1 : X
        Damping at samples n, n+1 [N s/m].
    b0, b1, b2 : X
        The storage's b at samples n, n+1, n+2 [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    """
    s = (b0 + b1) * k0 / m
    bd0, bd1 = (b1 - b0) / dt, (b2 - b1) / dt
    dp = ((k1 - k0) + (b1 * d1 - b0 * d0) / m - bd1 * (1 - 0.5 * dt * d1 / m)
          + bd0 * (1 - 0.5 * dt * d0 / m) - dt * (b1 * k1 - b0 * k0) / m)
    return s - dp / dt, s


def v3_held_b_end(k0: X, d0: X, b0: X, b1: X, m: float, dt: float) -> Tuple[X, X]:
    """:func:`v3_held_b` for the last period of the grid, N-1 -> N, where p_N = b_N^2/m.

    Returns ``(2 X_{N-1}, 2 b_bar k_{N-1} / m)`` [N/(m s)]: margin and scale.

    Parameters
    ----------
    k0 : X
        Stiffness at sample N-1 [N/m].
    d0 : X
        Damping at sample N-1 [N s/m].
    b0, b1 : X
        The storage's b at samples N-1, N [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].
    """
    s = (b0 + b1) * k0 / m
    p0 = k0 + b0 * d0 / m - (b1 - b0) / dt * (1 - 0.5 * dt * d0 / m) - dt * b0 * k0 / m
    return s - (b1 * b1 / m - p0) / dt, s


def v3_held_b_state(k0: X, d0: X, b0: X, b1: X, m: float, dt: float) -> Dict[str, Tuple[X, X]]:
    """The other leading-order conditions of the held V3 storage with its own b, period n.

    - ``"b_n"`` and ``"b_n+1"``: the held damping d_n above b at both ends of the period,
      (d_n - b_n, d_n) and (d_n - b_{n+1}, d_n) [N s/m]. Their mean is the velocity direction,
      M_n[e', e'] = dt (d_n - b_bar_n) + O(dt^3); the second is what the force direction needs
      where b rises: the jump of b at t_{n+1} costs about dt^3 (b_{n+1} - b_n)/(2 m^2) of
      M_n[f, f], against the dissipation dt^3 (d_n - b_n)/(3 m^2) (r9-156 of the random suite:
      d_n - b_n = 0.85 (b_{n+1} - b_n) with the velocity direction kept fails in f by 1.9e-6;
      the v3-held rule b = (1 - epsilon) d, epsilon >= 2 r_n, keeps d_n - b_n >= b_{n+1} - b_n);
    - ``"storage"``: P_n >= 0, p_n - b_n^2/m with p_n as in :func:`v3_held_b`,
      (k_n (1 - dt b_n/m) + b_n (d_n - b_n)/m - bdot_n (1 - dt d_n/(2m)), k_n) [N/m]: (25) on
      the held profile's forward difference.

    Parameters
    ----------
    k0, d0 : X
        Stiffness [N/m] and damping [N s/m] at sample n.
    b0, b1 : X
        The storage's b at samples n, n+1 [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s].

    Returns
    -------
    dict
        (margin, scale) per condition.
    """
    return {"b_n": (d0 - b0, d0), "b_n+1": (d0 - b1, d0),
            "storage": (k0 * (1 - dt * b0 / m) + b0 * (d0 - b0) / m - (b1 - b0) / dt * (1 - 0.5 * dt * d0 / m), k0)}
