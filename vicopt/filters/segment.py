"""One transition between impedance levels and the coefficients of the paper's conditions.

Between an anchor (k0, d0) and a target (k1, d1) the profile is k = k0 + gamma delta_k,
d = d0 + gamma delta_d, gamma in [0, 1] (paper (15), (16)), delta_k = k1 - k0, delta_d = d1 - d0.

Coefficients (scalar, per axis; computed by :func:`vicopt.formulas.v4_coefficients` and
:func:`vicopt.formulas.v2_coefficients`):

- V2 (17)-(18): gammadot (alpha delta_d + delta_k) <= 2 alpha (k0 + gamma delta_k), i.e. for
  alpha delta_d + delta_k > 0, gammadot <= a gamma + b with a = 2 alpha delta_k / (alpha delta_d + delta_k),
  b = 2 alpha k0 / (alpha delta_d + delta_k).
- V4 (31): -a1 gammaddot + (a2 + a3 gamma) gammadot - (a4 gamma + a5 gamma^2 + a6) <= 0 with
  a1 = delta_d, a2 = delta_k + 2 d0 delta_d / m, a3 = 2 delta_d^2 / m, a4 = 2 (d0 delta_k + k0 delta_d) / m,
  a5 = 2 delta_k delta_d / m, a6 = 2 k0 d0 / m.
- h2 (33) = (delta_k / delta_d) gamma + k0 / delta_d (only when delta_d > 0), h3 (35) = (a4 gamma + a5 gamma^2 + a6)
  / (a2 + a3 gamma).

The formulas hold for any signs of delta_k and delta_d (they are substitutions into (13) and (30)); a
bound applies only where its denominator is positive: otherwise the first-order condition holds
for every gammadot >= 0, since its numerator (2 alpha k, 2 k d / m, k) is non-negative.
"""

from __future__ import annotations

import math

from ..formulas import v2_coefficients, v4_coefficients

INF = math.inf


class Segment:
    """Anchor, target and condition coefficients of one transition (plain floats, for speed)."""

    __slots__ = ("k0", "d0", "k1", "d1", "delta_k", "delta_d", "m", "alpha",
                 "a1", "a2", "a3", "a4", "a5", "a6", "v2a", "v2b", "v2den", "moving")

    def __init__(self, k0: float, d0: float, k1: float, d1: float, m: float, alpha: float = 0.0):
        self.k0, self.d0, self.k1, self.d1, self.m, self.alpha = k0, d0, k1, d1, m, alpha
        delta_k = self.delta_k = k1 - k0
        delta_d = self.delta_d = d1 - d0
        self.moving = delta_k != 0.0 or delta_d != 0.0
        self.a1, self.a2, self.a3, self.a4, self.a5, self.a6 = v4_coefficients(k0, d0, delta_k, delta_d, m)
        self.v2den, self.v2a, self.v2b = v2_coefficients(k0, delta_k, delta_d, alpha)

    # -------------------------------------------------------- first-order bounds
    def h2(self, g: float) -> float:
        """(33): gammadot bound from (29), k - ddot >= 0 [1/s]; inf when delta_d <= 0."""
        delta_d = self.delta_d
        return (self.k0 + g * self.delta_k) / delta_d if delta_d > 0 else INF

    def h3(self, g: float) -> float:
        """(35): gammadot bound from (30) without its gammaddot term [1/s]; inf if a2 + a3 g <= 0."""
        den = self.a2 + self.a3 * g
        return (self.a4 * g + self.a5 * g * g + self.a6) / den if den > 0 else INF

    def v2_bound(self, g: float) -> float:
        """(18): a gamma + b [1/s]; inf when alpha delta_d + delta_k <= 0."""
        return self.v2a * g + self.v2b if self.v2den > 0 else INF
