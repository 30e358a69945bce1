"""Frozen-time LTI models of each impedance level (python-control).

Holding one desired level (k, d) of an axis constant, paper (2) is the LTI system
m e'' + d e' + k e = f_ext, with mass m [kg], damping d [N s/m], stiffness k [N/m]. Per level
this module reports:

- the natural frequency omega_n = sqrt(k / m) [rad/s] and damping ratio zeta = d / (2 sqrt(k m));
- passivity of the frozen system from f_ext [N] to a port variable r = e' + (b/m) e [m/s]:
  the admittance Y_b(s) = (s + b/m) / (m s^2 + d s + k) for
    * b = 0: the physical port (f_ext, e'), storage V1 (3);
    * b = alpha m: the port of V2 (10), alpha the problem's scalar alpha [1/s];
    * b = d: the port of V4 (28).
  Re Y_b(j w) = (b k / m + (d - b) w^2) / |k - m w^2 + j d w|^2, so a frozen level is passive
  at port b iff b k >= 0 and d >= b: conditions (12) (V2) and (26) (V3) are
  exactly frozen-time passivity. What the frozen models cannot see is the variation between
  levels (conditions (13), (27), (30)); that is what the filters and the checker are for.

Passivity is decided with ``control.ispassive`` (an LMI, McCourt and Antsaklis 2013) when the
installed python-control can run it (it needs the ``cvxopt`` package), and with an independent
positive-real test otherwise (:func:`is_positive_real`: poles in the closed left half-plane,
imaginary-axis poles simple with positive real residue, and Re Y(j w) >= 0 for all w, decided
exactly from the real roots of the even polynomial Re[N(j w) D(-j w)]). The method used is
reported with each result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import control
import numpy as np

from ..problem import Problem

PORTS = ("v1", "v2", "v4")


def admittance(m: float, d: float, k: float, b: float = 0.0) -> control.TransferFunction:
    """Admittance of a frozen level at the port r = e' + (b/m) e.

    Y_b(s) = r(s) / f_ext(s) = (s + b/m) / (m s^2 + d s + k), paper (2) with (k, d) held.

    Parameters
    ----------
    m : float
        Mass [kg].
    d : float
        Damping [N s/m].
    k : float
        Stiffness [N/m].
    b : float, optional
        Port coefficient [N s/m]: 0 (V1), alpha m (V2) or d (V4).

    Returns
    -------
    control.TransferFunction
        SISO, from f_ext [N] to r [m/s], unit [m/(N s)].
    """
    return control.tf([1.0, b / m], [m, d, k])


def _cancel_at_origin(num: np.ndarray, den: np.ndarray):
    """Cancel common factors s of N and D (a frozen level with k = 0 has s / (m s^2 + d s))."""
    while len(num) > 1 and len(den) > 1 and num[-1] == 0.0 and den[-1] == 0.0:
        num, den = num[:-1], den[:-1]
    return num, den


def is_positive_real(num, den, tol: float = 1e-12) -> bool:
    """Independent positive-real test of a SISO rational function N(s)/D(s).

    Parameters
    ----------
    num, den : array_like
        Polynomial coefficients, highest power first (real).
    tol : float
        Relative tolerance on roots and signs.

    Returns
    -------
    bool
        True iff (i) every pole has Re <= 0, (ii) poles on the imaginary axis are simple with a
        real positive residue, (iii) Re G(j w) >= 0 for every real w (and the relative degree is
        at most one, as for any positive-real function).
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if num.size == 0:
        return True
    num, den = _cancel_at_origin(num, den)
    if abs((len(den) - 1) - (len(num) - 1)) > 1:
        return False
    poles = np.roots(den)
    scale = max(1.0, float(np.max(np.abs(poles)))) if poles.size else 1.0
    if np.any(poles.real > tol * scale):
        return False
    axis_poles = poles[np.abs(poles.real) <= 64 * np.finfo(float).eps * scale]
    nscale = float(np.max(np.abs(num))) * max(1.0, scale) ** (len(num) - 1)
    for p in axis_poles:
        if abs(np.polyval(num, p)) <= 1e-9 * nscale:
            continue  # (near) pole-zero cancellation: no pole there
        if np.sum(np.abs(poles - p) <= 1e-8 * scale) > 1:
            return False
        res = np.polyval(num, p) / np.polyval(np.polyder(den), p)
        if res.real <= 0 or abs(res.imag) > 1e-8 * max(1.0, abs(res)):
            return False
    # P(w) = Re[N(jw) D(-jw)], a real even polynomial in w; Re G(jw) = P(w) / |D(jw)|^2
    jw = np.poly1d([1j, 0.0])
    nj, dj = np.poly1d(num)(jw), np.poly1d(den)(-jw)
    P = np.real(np.atleast_1d((nj * dj).coeffs))
    # rounding bound of each coefficient (sum of |products|); smaller coefficients are zero
    bound = np.atleast_1d(np.polymul(np.abs(nj.coeffs), np.abs(dj.coeffs)))[-len(P):]
    P = np.where(np.abs(P) <= 64 * np.finfo(float).eps * bound, 0.0, P)
    P = np.trim_zeros(P, "f") if np.any(P) else np.zeros(1)
    mag = np.abs(P)

    def nonneg(w: float) -> bool:
        powers = np.abs(w) ** np.arange(len(P) - 1, -1, -1)
        return float(np.polyval(P, w)) >= -tol * float(np.dot(mag, powers))

    if len(P) == 1:
        return nonneg(0.0)
    roots = np.roots(P)
    real = np.sort(roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots))].real)
    probes = [0.0]
    if real.size:
        probes += [real[0] - 1.0, real[-1] + 1.0]
        probes += [0.5 * (a + c) for a, c in zip(real[:-1], real[1:], strict=True)]
    else:
        probes += [1.0, 1e6]
    return all(nonneg(w) for w in probes)


def passivity(sys: control.TransferFunction) -> Tuple[bool, str]:
    """(passive, method) for a SISO transfer function: ``control.ispassive`` if it can run here,
    else :func:`is_positive_real`."""
    try:
        return bool(control.ispassive(sys)), "control.ispassive"
    except ModuleNotFoundError:
        num = np.asarray(sys.num[0][0], float)
        den = np.asarray(sys.den[0][0], float)
        return is_positive_real(num, den), "positive-real test"


@dataclass(frozen=True)
class LevelModel:
    """One frozen impedance level of one axis.

    Attributes
    ----------
    axis : str
    t_start : float
        First time [s] the desired profile takes this level.
    k, d, mass : float
        [N/m], [N s/m], [kg].
    omega_n : float
        sqrt(k/m) [rad/s].
    zeta : float
        d / (2 sqrt(k m)) [-] (inf when k = 0).
    passive : dict of bool
        Per port (``v1``: b = 0, ``v2``: b = alpha m, ``v4``: b = d).
    method : str
        How passivity was decided.
    """

    axis: str
    t_start: float
    k: float
    d: float
    mass: float
    omega_n: float
    zeta: float
    passive: Dict[str, bool]
    method: str

    def system(self, port: str = "v1", alpha: float = 0.0) -> control.TransferFunction:
        """The frozen admittance at ``port``."""
        b = {"v1": 0.0, "v2": alpha * self.mass, "v4": self.d}[port]
        return admittance(self.mass, self.d, self.k, b)


def _distinct_levels(problem: Problem, name: str) -> List[int]:
    """First sample of every distinct desired (k, d) of one axis, in time order."""
    des = problem.desired_axis(name)
    change = np.flatnonzero((np.diff(des.k) != 0) | (np.diff(des.d) != 0)) + 1
    seen, out = set(), []
    for i in np.concatenate(([0], change)).astype(int).tolist():
        key = (float(des.k[i]), float(des.d[i]))
        if key not in seen:
            seen.add(key)
            out.append(i)
    return out


def level_models(problem: Problem, alpha: Optional[float] = None,
                 max_levels: Optional[int] = None) -> List[LevelModel]:
    """Frozen-time models of every distinct desired level of every axis, in time order.

    Parameters
    ----------
    problem : Problem
        Its desired profiles are read (:meth:`Problem.desired_axis`).
    alpha : float, optional
        alpha of the V2 port [1/s]; default the problem's (:meth:`Problem.alpha`).
    max_levels : int, optional
        With it, an axis with more distinct levels (a continuous profile has one per sample) is
        represented by ``max_levels`` of them evenly spaced in time order, its first and last
        included.

    Returns
    -------
    list of LevelModel
        One per level kept, axes in the problem's order.
    """
    a = problem.alpha() if alpha is None else float(alpha)
    t = problem.times()
    out: List[LevelModel] = []
    for name in problem.axis_names:
        des = problem.desired_axis(name)
        idx = _distinct_levels(problem, name)
        if max_levels is not None and len(idx) > max_levels:
            pick = np.unique(np.round(np.linspace(0, len(idx) - 1, max(max_levels, 2))).astype(int))
            idx = [idx[j] for j in pick]
        for i in idx:
            k, d, m = float(des.k[i]), float(des.d[i]), float(des.mass)
            flags, method = {}, ""
            for port, b in (("v1", 0.0), ("v2", a * m), ("v4", d)):
                flags[port], method = passivity(admittance(m, d, k, b))
            wn = math.sqrt(k / m)
            zeta = d / (2.0 * math.sqrt(k * m)) if k > 0 else math.inf
            out.append(LevelModel(name, float(t[i]), k, d, m, wn, zeta, flags, method))
    return out


def levels_report(problem: Problem, alpha: Optional[float] = None, max_levels: int = 20) -> str:
    """Markdown table of the frozen levels: omega_n, zeta and passivity per port.

    Parameters
    ----------
    problem : Problem
        The problem whose desired levels are tabulated.
    alpha : float, optional
        alpha of the V2 port [1/s]; default the problem's.
    max_levels : int, optional
        An axis with more distinct levels shows this many, evenly spaced, and a line with its
        count and the ranges of k [N/m] and zeta [-] over all of them.

    Returns
    -------
    str
        The table, ending in a newline.
    """
    a = problem.alpha() if alpha is None else float(alpha)
    models = level_models(problem, a, max_levels=max_levels)
    method = models[0].method if models else ""
    lines = [f"Frozen-time levels of `{problem.name}` (alpha = {a:.6g} 1/s; passivity by {method}):", "",
             ("| axis | from t [s] | k [N/m] | d [N s/m] | omega_n [rad/s] | zeta | passive (f, e') | "
              "passive V2 port | passive V4 port |"), "|---|---|---|---|---|---|---|---|---|"]
    yn = {True: "yes", False: "no"}
    for lm in models:
        lines.append(f"| {lm.axis} | {lm.t_start:g} | {lm.k:g} | {lm.d:.4g} | {lm.omega_n:.4g} | {lm.zeta:.3g} | "
                     f"{yn[lm.passive['v1']]} | {yn[lm.passive['v2']]} | {yn[lm.passive['v4']]} |")
    for name in problem.axis_names:
        idx = _distinct_levels(problem, name)
        if len(idx) > max_levels:
            des = problem.desired_axis(name)
            k, d = des.k[idx], des.d[idx]
            pos = k > 0
            z = d[pos] / (2.0 * np.sqrt(k[pos] * des.mass))
            zr = f", zeta {z.min():.3g} to {z.max():.3g}" if z.size else ""
            lines.append(f"\nAxis {name}: {len(idx)} distinct levels (a continuously varying profile); the table "
                         f"shows {max_levels} evenly spaced; over all of them k {k.min():g} to {k.max():g} N/m{zr}.")
    return "\n".join(lines) + "\n"
