"""Transcription of one axis window into a stage-structured NLP (one stencil per sample).

Decision variables per free sample n (normalised, sample-major):

- ``g``: gamma_n = (k_n - k_lo) / dk, so k_n = k_lo + dk gamma_n [N/m]; with the damping-ratio
  rule (d = 2 zeta sqrt(m k)) gamma normalises r = sqrt(k) instead, r_n = r_lo + (r_hi - r_lo)
  gamma_n, k_n = r_n^2, d_n = 2 zeta sqrt(m) r_n: every constraint is then a polynomial in the
  variables, finite with finite derivatives at k = 0 (sqrt(k) has an infinite derivative there,
  which put NaN into the Jacobian of a window starting at k = 0);
- ``e`` (free damping only): d_n = d_lo + dd e_n [N s/m];
- ``c`` (V3 only): b_n = b_ref c_n [N s/m].

A window whose stiffness levels span more than :data:`WIDE_RANGE` (k_hi / k_lo, k_lo > 0; e.g. a
1 -> 1e6 N/m step) is *wide*: gamma normalises log k, k_n = k_lo (k_hi / k_lo)^gamma_n, for every
damping mode, and each condition is divided by its own scale (below). With a linear or sqrt(k)
variable and one constant normaliser per condition, the samples near k_lo had constraint values
~1e-9 (the normaliser is that of k_hi) and gamma changes of ~1e-6: the interior point and IPOPT
both stopped "infeasible" or at their iteration limits from the online filter's output.

With coupled damping d_n = D(k_n): D(k) = a + s k (d affine in k between the two levels of a
transition, the paper's (15)-(16)) or D(k) = 2 zeta sqrt(m k) (damping-ratio rule).

Stage objective (the ``track`` cost divided by dt), for a free sample n, with
w = (dk / dk_axis)^2:

    w (gammabar_n - gamma_n)^2 + rho w (gammaddot_n)^2
      [+ free: w_d wd (ebar_n - e_n)^2 + rho wd (eddot_n)^2]
      [+ V3:   rho (cddot_n)^2]

gammaddot the three-point second difference [1/s^2]; rho [s^4] is the ``regularisation`` option.
The two samples on each side of the window are fixed at the desired levels; the conditions are
constraints at every free sample and at the two fixed neighbours (whose central differences
involve free samples), so the checker's conditions at all interior samples of the grid are
either constraints here or hold trivially (constant profile). A window may end at the last
sample N (free end): the stages centred on N and N + 1 are then switched off by the ``active``
parameter (the checker has no condition there), and the "fixed neighbours" beyond N are
placeholders that enter no active stage. Likewise a window may start at sample 1.

Constraints per free sample: each condition of the storage strategy as
(expr - margin * scale) / norm >= 0, margin = :data:`DESIGN_MARGIN`; on a wide window
(expr - margin * scale) / (scale + WIDE_FLOOR * norm) >= 0, the condition's margin relative to
its own scale (the checker's relative margin; the same feasible set, since scale >= 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import FrozenSet, List, Optional, Tuple

import casadi as ca
import numpy as np

from . import storages
from .nlp import StageNLP, from_stage_functions, stage_pair
from .storages import STRATEGIES, Stencil, held_delta, rise_implies

#: Relative safety margin of every designed condition: expr >= DESIGN_MARGIN * scale, with the
#: checker's scale. The checker accepts expr >= -1e-6 * scale, so the designed profile passes
#: even with a solver residual of up to DESIGN_MARGIN + 1e-6 relative.
DESIGN_MARGIN = 1e-6

#: A window is *wide* (log-stiffness variable, conditions relative to their own scale) when
#: k_lo > 0 and k_hi / k_lo exceeds this.
WIDE_RANGE = 1e3

#: Floor of a wide window's per-condition denominator, relative to the condition's constant
#: normaliser (the scale is 0 where the damping is 0).
WIDE_FLOOR = 1e-9

@dataclass(frozen=True)
class DampingRule:
    """d = a + s k + c sqrt(k) [N s/m] (coupled); ``free`` when d is a decision variable."""

    free: bool
    a: float = 0.0
    s: float = 0.0
    c: float = 0.0
    label: str = ""

    @property
    def root(self) -> bool:
        """The rule has a sqrt(k) term (damping-ratio rule): the stiffness variable is then the
        normalised sqrt(k) (see :class:`WindowModel`)."""
        return self.c != 0.0

    def of(self, k, coeffs=None):
        """d [N s/m] of stiffness ``k`` [N/m] under the rule (float, array or CasADi expression);
        ``coeffs`` (a, s, c) in place of the rule's own (CasADi symbols of a stage template: the
        rule's own c decides whether the sqrt(k) term is there)."""
        a, s, c = (self.a, self.s, self.c) if coeffs is None else coeffs
        if self.c != 0.0:
            return a + s * k + c * (ca.sqrt(k) if isinstance(k, (ca.SX, ca.MX)) else np.sqrt(k))
        return a + s * k

    def of_root(self, r, coeffs=None):
        """d at k = r^2 (r = sqrt(k) [sqrt(N/m)]): polynomial in r, smooth at k = 0; ``coeffs`` as
        in :meth:`of`."""
        a, s, c = (self.a, self.s, self.c) if coeffs is None else coeffs
        return a + s * r * r + c * r


@dataclass(frozen=True)
class WindowModel:
    """Constants of one axis window (everything but the sample data)."""

    storage: str
    mass: float
    dt: float
    alpha: float
    k_lo: float
    dk: float
    damping: DampingRule
    d_lo: float
    dd: float
    b_ref: float
    k_max: float
    d_max: float
    rho: float
    w_d: float
    margin: float = DESIGN_MARGIN
    wide: bool = False
    #: held V3 storage bounds of the axis (V4 only; storages.Stencil)
    held_cap: float = float("inf")
    held_eps: Optional[float] = None
    #: V3's held conditions with the design's own b (storages.Stencil.held_b_margin)
    held_b_margin: Optional[float] = None

    @staticmethod
    def is_wide(k_lo: float, k_hi: float) -> bool:
        """The levels k_lo, k_hi [N/m] make a wide window (see module docstring)."""
        return k_lo > 0.0 and k_hi > WIDE_RANGE * k_lo

    @property
    def p(self) -> int:
        return 1 + int(self.damping.free) + int(self.storage == "v3")

    @property
    def root(self) -> bool:
        """gamma normalises sqrt(k) instead of k (coupled damping-ratio rule, see module docstring)."""
        return (not self.damping.free) and self.damping.root and not self.wide

    def _log_ratio(self) -> float:
        return float(np.log((self.k_lo + self.dk) / self.k_lo))

    def _roots(self) -> Tuple[float, float]:
        r_lo = float(np.sqrt(self.k_lo))
        return r_lo, float(np.sqrt(self.k_lo + self.dk)) - r_lo

    def k_of(self, g, K=None):
        """Stiffness [N/m] of the normalised variable gamma (numpy or CasADi); ``K`` the window's
        constants (:meth:`constants`, or a stage template's symbols of them), None: the model's own."""
        if K is None:
            K = self.constants()
        if self.wide:
            x = K.log_ratio * g
            return K.k_lo * (ca.exp(x) if isinstance(x, (ca.SX, ca.MX)) else np.exp(x))
        if self.root:
            r = K.r_lo + K.dr * g
            return r * r
        return K.k_lo + K.dk * g

    def gamma_of(self, k: np.ndarray) -> np.ndarray:
        """The normalised variable gamma of stiffness samples k [N/m] (inverse of :meth:`k_of`)."""
        if self.wide:
            return np.log(np.maximum(k, 1e-300) / self.k_lo) / self._log_ratio()
        if self.root:
            r_lo, dr = self._roots()
            return (np.sqrt(np.maximum(k, 0.0)) - r_lo) / dr
        return (k - self.k_lo) / self.dk

    # ------------------------------------------------------------ variable maps
    def physical(self, X: np.ndarray) -> Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
        """(k, d, b) from normalised variables X of shape (m, p)."""
        k = self.k_of(X[:, 0])
        if self.damping.free:
            d = self.d_lo + self.dd * X[:, 1]
        elif self.root:
            r_lo, dr = self._roots()
            d = self.damping.of_root(r_lo + dr * X[:, 0])
        else:
            d = self.damping.of(k)
        b = self.b_ref * X[:, -1] if self.storage == "v3" else None
        return k, d, b

    def normalised(self, k: np.ndarray, d: np.ndarray, b: Optional[np.ndarray]) -> np.ndarray:
        """Normalised variables of (k, d, b): the inverse of :meth:`physical`.

        Parameters
        ----------
        k : ndarray, shape (m,)
            Stiffness [N/m].
        d : ndarray, shape (m,)
            Damping [N s/m] (used only when the damping is free).
        b : ndarray, shape (m,), optional
            V3's port coefficient [N s/m]; None gives b = d.

        Returns
        -------
        ndarray, shape (m, p)
        """
        cols = [self.gamma_of(k)]
        if self.damping.free:
            cols.append((d - self.d_lo) / self.dd)
        if self.storage == "v3":
            cols.append((d if b is None else b) / self.b_ref)
        return np.column_stack(cols)

    def _ranges(self, left: np.ndarray, right: np.ndarray, lb: np.ndarray,
                ub: np.ndarray) -> Optional[Tuple[float, float, float, float, float]]:
        """Bounds over a window's variable bounds and fixed samples (normalised): (k_min, k_max)
        [N/m], (d_min, d_max) [N s/m] and an upper bound of d/k [s]; None where a bound is not
        finite or k can reach 0."""
        p = self.p
        fixed = np.concatenate([np.asarray(left, float), np.asarray(right, float)]).reshape(-1, p)
        lo = np.minimum(np.min(np.asarray(lb, float).reshape(-1, p), axis=0, initial=np.inf), fixed.min(axis=0))
        hi = np.maximum(np.max(np.asarray(ub, float).reshape(-1, p), axis=0, initial=-np.inf), fixed.max(axis=0))
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            return None
        if self.root:
            r_lo, dr = self._roots()
            if (r_lo + dr * lo[0]) * (r_lo + dr * hi[0]) <= 0:
                return None  # r = sqrt(k) reaches 0 on the range
        k_ends = np.asarray(self.k_of(np.array([lo[0], hi[0]])), float)  # k is monotone in gamma
        k_min, k_max = float(np.min(k_ends)), float(np.max(k_ends))
        if not k_min > 0.0:
            return None
        if self.damping.free:
            d_ends = self.d_lo + self.dd * np.array([lo[1], hi[1]])
            d_min, d_max = float(np.min(d_ends)), float(np.max(d_ends))
            d_over_k = max(d_max / k_min, d_max / k_max)
        else:  # d = a + s k + c sqrt(k): each term bounded at an end of [k_min, k_max]
            a, sl, c = self.damping.a, self.damping.s, self.damping.c
            rt = np.sqrt([k_min, k_max])
            d_min = a + min(sl * k_min, sl * k_max) + float(np.min(c * rt))
            d_max = a + max(sl * k_min, sl * k_max) + float(np.max(c * rt))
            d_over_k = max(a / k_min, a / k_max) + sl + float(np.max(c / rt))
        return k_min, k_max, d_min, d_max, d_over_k

    def implied(self, left: np.ndarray, right: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> FrozenSet[str]:
        """V4's conditions implied by "held rise" on a window (:func:`~.storages.rise_implies`), from
        upper bounds of d [N s/m] and d/k [s] over its variable bounds and fixed samples.

        Parameters
        ----------
        left, right : ndarray, shape (2 p,)
            The fixed samples on each side (normalised).
        lb, ub : ndarray, shape (n p,)
            The variables' bounds.

        Returns
        -------
        frozenset of str
            Empty outside V4 with a finite rise cap, where a bound is infinite or k can reach 0,
            and without "(29)" where a pair of fixed samples breaks the rise cap itself (the
            window's last stage relies on its right pair; the first on its left pair).
        """
        return self._implied(left, right, self._ranges(left, right, lb, ub))

    def _implied(self, left: np.ndarray, right: np.ndarray, ranges: Optional[tuple]) -> FrozenSet[str]:
        """:meth:`implied` from the window's :meth:`_ranges`."""
        if self.storage != "v4" or self.held_eps is None or not np.isfinite(self.held_cap) or ranges is None:
            return frozenset()
        out = rise_implies(self.held_cap, self.dt, self.mass, self.margin, ranges[3], ranges[4])
        if "(29)" in out:
            for pair in (np.asarray(left, float), np.asarray(right, float)):
                _, d, _ = self.physical(pair.reshape(2, self.p))
                if not d[1] - d[0] <= self.held_cap * (d[0] + d[1]):
                    return out - {"(29)"}
        return out

    def held_delta(self, left: np.ndarray, right: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> Optional[float]:
        """The held (27)'s constant smoothing width on a window (:func:`~.storages.held_delta`,
        from the bounds 2 d_min k_min / m <= s <= 2 d_max k_max / m).

        Parameters
        ----------
        left, right : ndarray, shape (2 p,)
            The fixed samples on each side (normalised).
        lb, ub : ndarray, shape (n p,)
            The variables' bounds.

        Returns
        -------
        float or None
            The width [N/(m s)]; None outside V4 with the held conditions, where a bound is
            infinite or k can reach 0, and where the scale's bounds are too far apart.
        """
        return self._held_delta(self._ranges(left, right, lb, ub))

    def _held_delta(self, ranges: Optional[tuple]) -> Optional[float]:
        """:meth:`held_delta` from the window's :meth:`_ranges`."""
        if self.storage != "v4" or self.held_eps is None or ranges is None:
            return None
        k_min, k_max, d_min, d_max, _ = ranges
        return held_delta(2.0 * d_min * k_min / self.mass, 2.0 * d_max * k_max / self.mass)

    def row_plan(self, left: np.ndarray, right: np.ndarray, lb: np.ndarray,
                 ub: np.ndarray) -> Tuple[FrozenSet[str], Optional[float]]:
        """:meth:`implied` and :meth:`held_delta` of a window, from one pass over its bounds.

        Parameters
        ----------
        left, right : ndarray, shape (2 p,)
            The fixed samples on each side (normalised).
        lb, ub : ndarray, shape (n p,)
            The variables' bounds.

        Returns
        -------
        (frozenset of str, float or None)
            The conditions left out and the held (27)'s smoothing width [N/(m s)].
        """
        if self.storage != "v4" or self.held_eps is None:
            return frozenset(), None
        ranges = self._ranges(left, right, lb, ub)
        return self._implied(left, right, ranges), self._held_delta(ranges)

    # ------------------------------------------------------------ stage functions
    def constants(self, delta: Optional[float] = None) -> "WindowConstants":
        """The window's constants that enter its stage functions (:data:`CONSTANTS`), with the held
        (27)'s smoothing width ``delta`` [N/(m s)]; 0.0 in place of one the model's structure does
        not use (a log ratio on a window that is not wide, an infinite rise cap, ...)."""
        log_ratio = self._log_ratio() if self.wide else 0.0
        r_lo, dr = self._roots() if self.root else (0.0, 0.0)
        finite_cap = bool(np.isfinite(self.held_cap))
        return WindowConstants(
            mass=self.mass, dt=self.dt, alpha=self.alpha, k_lo=self.k_lo, dk=self.dk, log_ratio=log_ratio,
            r_lo=r_lo, dr=dr, d_lo=self.d_lo, dd=self.dd, b_ref=self.b_ref, k_max=self.k_max, d_max=self.d_max,
            rho=self.rho, w_d=self.w_d, a=self.damping.a, s=self.damping.s, c=self.damping.c,
            held_cap=self.held_cap if finite_cap else 0.0, held_eps=0.0 if self.held_eps is None else self.held_eps,
            held_b_margin=0.0 if self.held_b_margin is None else self.held_b_margin,
            delta=0.0 if delta is None else delta)

    def structure(self, end: bool = True, omit: FrozenSet[str] = frozenset(),
                  delta: Optional[float] = None) -> tuple:
        """What decides the expression graph of the stage functions, beside the values of
        :meth:`constants`: the storage, the damping mode, the variable map, which optional
        conditions there are (``end``, ``omit``, held bounds, a constant smoothing width), V2's
        choice of normaliser (alpha > 0) and the margin; and the strategy function itself and the
        module constants its conditions hold (a test that patches one gets a template of its
        own). Models of one structure share a stage template (:func:`_template`).

        Parameters
        ----------
        end, omit, delta
            As in :meth:`stage_functions` (of delta only whether it is None).

        Returns
        -------
        tuple
            A hashable key.
        """
        return (self.storage, self.damping.free, self.damping.c != 0.0, self.wide, bool(end), frozenset(omit),
                self.held_eps is None, bool(np.isfinite(self.held_cap)), self.held_b_margin is None,
                delta is None, self.alpha > 0, self.margin, STRATEGIES[self.storage], WIDE_FLOOR,
                storages.HELD_SMOOTH, storages.HELD_MARGIN, storages.SAMPLED_MARGIN, storages.V4_MARGIN)

    def stage_expressions(self, K: "WindowConstants", end: bool = True, omit: FrozenSet[str] = frozenset(),
                          fixed_width: bool = False) -> Tuple[ca.SX, ca.SX, ca.SX, ca.SX, List[str]]:
        """The stencil's objective and constraints as CasADi expressions of (z, P) and the constants
        ``K`` (floats: the model's own values baked in; SX symbols: a template of every model of
        this :meth:`structure`). The model itself decides the structure only.

        Parameters
        ----------
        K : WindowConstants
            The constants (:meth:`constants`, or :meth:`WindowConstants.symbols`).
        end, omit
            As in :meth:`stage_functions`.
        fixed_width : bool
            The held (27) with the constant smoothing width K.delta (else per stage).

        Returns
        -------
        z, P : casadi.SX
            The stencil's variables (3 p,) and the stage's parameters (6,).
        f, c : casadi.SX
            Objective and constraints.
        names : list of str
            The condition names, one per constraint row.
        """
        p = self.p
        z = ca.SX.sym("z", 3 * p)
        P = ca.SX.sym("P", 6)
        cols = [[z[j * p + i] for j in range(3)] for i in range(p)]  # cols[var][stencil pos]
        g3 = cols[0]
        k3 = tuple(self.k_of(g, K) for g in g3)
        coeffs = (K.a, K.s, K.c)
        if self.damping.free:
            d3 = tuple(K.d_lo + K.dd * e for e in cols[1])
        elif self.root:
            d3 = tuple(self.damping.of_root(K.r_lo + K.dr * g, coeffs) for g in g3)
        else:
            d3 = tuple(self.damping.of(k, coeffs) for k in k3)
        if self.root or self.wide:
            g3 = [(k - K.k_lo) / K.dk for k in k3]  # the objective tracks k, normalised linearly
        b3 = tuple(K.b_ref * c for c in cols[-1]) if self.storage == "v3" else None
        finite_cap = bool(np.isfinite(self.held_cap))
        st = Stencil(k=k3, d=d3, b=b3, mass=K.mass, dt=K.dt, alpha=K.alpha, k_max=K.k_max,
                     d_max=K.d_max, free_damping=self.damping.free, held_cap=K.held_cap if finite_cap else float("inf"),
                     held_eps=None if self.held_eps is None else K.held_eps,
                     held_b_margin=None if self.held_b_margin is None else K.held_b_margin, omit=omit,
                     held_delta=K.delta if fixed_width else None, alpha_positive=self.alpha > 0)
        conds = STRATEGIES[self.storage](st)
        on, at_end = P[4], (P[5] if end else 0.0)

        def scaled(expr, scale, cd):
            return ((expr - (self.margin if cd.margin is None else cd.margin) * scale)
                    / ((scale + WIDE_FLOOR * cd.norm) if self.wide else cd.norm))

        # on the stage centred at N (end = 1, on = 0) only the conditions of the grid's last
        # period (Condition.end); elsewhere a switched-off stage holds trivially (value 1)
        c = ca.vertcat(*[on * scaled(cd.expr, cd.scale, cd) + (1 - on - at_end)
                         + (at_end * scaled(*cd.end, cd) if cd.end is not None else at_end)
                         for cd in conds])
        dt = K.dt

        def acc(x3):
            return (x3[2] - 2 * x3[1] + x3[0]) / (dt * dt)

        # the solver minimises the objective divided by dt (per-sample terms of order 1, so that
        # the barrier's bias at a bound that is also the target, e.g. gamma = 1, is ~sqrt(mu))
        f = P[1] * ((P[0] - g3[1]) ** 2 + on * K.rho * acc(g3) ** 2)
        if self.damping.free:
            e3 = cols[1]
            f += P[3] * K.w_d * (P[2] - e3[1]) ** 2 + on * P[3] * K.rho * acc(e3) ** 2
        if self.storage == "v3":
            f += on * K.rho * acc(cols[-1]) ** 2
        return z, P, f, c, [cd.name for cd in conds]

    def stage_functions(self, end: bool = True, omit: FrozenSet[str] = frozenset(),
                        delta: Optional[float] = None) -> Tuple[ca.Function, ca.Function, List[str]]:
        """Named CasADi functions of one stencil: ``stage(z, P) -> (f, c)`` and
        ``stage_derivatives(z, P, lam) -> (grad_f, jac_c, hess_l)``, and the condition names.

        P = (gammabar, w, ebar, wd, active, end): desired normalised stiffness and damping, the
        weights, 1 where the stage's centre is an interior sample of the grid (0 on the
        fictitious stages beyond a free end or before the first sample: no condition, no
        curvature term there), and 1 on the stage centred at the last sample N, where only the
        conditions of the grid's last period N-1 -> N hold (``Condition.end``: V4's held
        conditions, which the sampled check has for every period). ``end=False`` leaves those
        out (a window without the stage centred at N, where ``end`` is 0 on every stage): the
        same values, fewer instructions (paper_1d: 519 -> 452 for the derivatives).

        f and c are those of the template of the model's :meth:`structure` (:func:`_template`,
        built once per structure and process, the constants an input) evaluated at the model's
        constants: CasADi folds every operation on constants as it evaluates the template on
        symbolic (z, P), which gives the expressions :meth:`stage_expressions` builds with the
        constants as numbers, node for node (the same instructions and values), in about 0.1 ms
        instead of 8-13 ms (CasADi's Python operators cost 30-80 us each here). Their
        derivatives are then taken as before (:func:`~.nlp.stage_pair`). :meth:`baked_stage_functions`
        builds them without the template (tests compare the two).

        Parameters
        ----------
        end : bool
            Build the last period's conditions (a window with the stage centred at N).
        omit : frozenset of str
            V4 conditions the others imply on the window (:meth:`implied`), left out.
        delta : float, optional
            The held (27)'s constant smoothing width [N/(m s)] (:meth:`held_delta`); None: per
            stage, HELD_SMOOTH times the condition's scale.

        Returns
        -------
        stage, stage_derivatives : casadi.Function
        names : list of str
            The condition names, one per constraint row.
        """
        template, names = _template(self, end, frozenset(omit), delta)
        z = ca.SX.sym("z", template.size1_in(0))
        P = ca.SX.sym("P", template.size1_in(1))
        f, c = template(z, P, ca.DM(self.constants(delta).vector()))
        stage, deriv = stage_pair(z, P, f, c)
        return stage, deriv, names

    def baked_stage_functions(self, end: bool = True, omit: FrozenSet[str] = frozenset(),
                              delta: Optional[float] = None) -> Tuple[ca.Function, ca.Function, List[str]]:
        """:meth:`stage_functions` built from the expressions with the model's constants as numbers
        (no template), as the designer built them before the templates: the same instructions and
        values (tests compare them).

        Parameters
        ----------
        end, omit, delta
            As in :meth:`stage_functions`.

        Returns
        -------
        stage, stage_derivatives : casadi.Function
        names : list of str
        """
        z, P, f, c, names = self.stage_expressions(self.constants(delta), end, omit, delta is not None)
        stage, deriv = stage_pair(z, P, f, c)
        return stage, deriv, names


#: The constants of a window that enter its stage functions, in the order of a template's input K:
#: mass [kg], dt [s], alpha [1/s], k_lo, dk [N/m], log_ratio [-] (wide windows: log(k_hi / k_lo)),
#: r_lo, dr [sqrt(N/m)] (the sqrt(k) variable), d_lo, dd [N s/m], b_ref [N s/m], k_max [N/m],
#: d_max [N s/m], rho [s^4], w_d [-], the coupled rule's a [N s/m], s [s], c [N s/m / sqrt(N/m)],
#: held_cap, held_eps, held_b_margin [-], delta [N/(m s)].
CONSTANTS = ("mass", "dt", "alpha", "k_lo", "dk", "log_ratio", "r_lo", "dr", "d_lo", "dd", "b_ref", "k_max",
             "d_max", "rho", "w_d", "a", "s", "c", "held_cap", "held_eps", "held_b_margin", "delta")


class WindowConstants:
    """The values (floats) or symbols (CasADi SX) of :data:`CONSTANTS`, as attributes."""

    __slots__ = CONSTANTS

    def __init__(self, **values):
        for name in CONSTANTS:
            setattr(self, name, values[name])

    @staticmethod
    def symbols() -> Tuple["WindowConstants", ca.SX]:
        """Symbols of every constant and their vector (the template's input K)."""
        K = ca.SX.sym("K", len(CONSTANTS))
        return WindowConstants(**{name: K[i] for i, name in enumerate(CONSTANTS)}), K

    def vector(self) -> np.ndarray:
        """The values as a vector in the order of :data:`CONSTANTS`."""
        return np.array([float(getattr(self, name)) for name in CONSTANTS])


#: Stage templates kept by :func:`_template` (by structure, most recently used).
TEMPLATE_CACHE_SIZE = 64


class _Structure:
    """A model as a cache key of its structure (:meth:`WindowModel.structure`): models of one
    structure are equal keys, so the first of them builds the template the others use."""

    __slots__ = ("model", "end", "omit", "fixed_width", "key")

    def __init__(self, model: WindowModel, end: bool, omit: FrozenSet[str], delta: Optional[float]):
        self.model, self.end, self.omit, self.fixed_width = model, end, omit, delta is not None
        self.key = model.structure(end, omit, delta)

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Structure) and self.key == other.key


@lru_cache(maxsize=TEMPLATE_CACHE_SIZE)
def _build_template(structure: _Structure) -> Tuple[ca.Function, List[str]]:
    Ks, K = WindowConstants.symbols()
    z, P, f, c, names = structure.model.stage_expressions(Ks, structure.end, structure.omit, structure.fixed_width)
    return ca.Function("stage_template", [z, P, K], [f, c], ["z", "P", "K"], ["f", "c"]), names


def _template(model: WindowModel, end: bool, omit: FrozenSet[str],
              delta: Optional[float]) -> Tuple[ca.Function, List[str]]:
    """The stage template of ``model.structure(end, omit, delta)``, ``stage_template(z, P, K) ->
    (f, c)`` with the constants K (:data:`CONSTANTS`) an input, and the condition names; built
    once per structure and process (an LRU of TEMPLATE_CACHE_SIZE structures)."""
    return _build_template(_Structure(model, end, omit, delta))


def stage_nlp(model: WindowModel, left: np.ndarray, right: np.ndarray, params: np.ndarray,
              lb: np.ndarray, ub: np.ndarray) -> StageNLP:
    """The :class:`~vicopt.designer.nlp.StageNLP` of a window.

    Parameters
    ----------
    model : WindowModel
        Constants of the axis window.
    left, right : ndarray
        The fixed neighbour samples on each side (normalised).
    params : ndarray, shape (np, n + 2)
        Stage parameters of the n free samples and their two fixed neighbours.
    lb, ub : ndarray, shape (n * p,)
        Bounds of the variables.

    Returns
    -------
    StageNLP
    """
    # the last period's conditions only where a stage of the window is centred at N
    # and without the V4 conditions that "held rise" implies on the window (the same feasible set),
    # with the held (27)'s smoothing width a constant of the window
    omit, delta = model.row_plan(left, right, lb, ub)
    stage, deriv = _cached_stage_functions(model, bool(np.any(np.asarray(params)[5] != 0.0)), omit, delta)
    return from_stage_functions(stage, deriv, left, right, params, lb, ub)


#: Stage-function pairs kept by :func:`_cached_stage_functions` (most recently used).
STAGE_CACHE_SIZE = 32


@lru_cache(maxsize=STAGE_CACHE_SIZE)
def _cached_stage_functions(model: WindowModel, end: bool, omit: FrozenSet[str] = frozenset(),
                            delta: Optional[float] = None) -> Tuple[ca.Function, ca.Function]:
    """``model.stage_functions(end, omit, delta)`` without the names, built once per process for
    each (model, end, omit, delta): the functions depend on nothing else (the model is a frozen dataclass of every
    constant that enters them; the sample data are their parameters), and CasADi functions are
    immutable. The windows of an axis share their model (paper_1d's two windows, a window and
    the grown window that replaces it), so each pair is built once per axis and storage instead
    of once per window; a model not seen yet evaluates its structure's template
    (:meth:`WindowModel.stage_functions`, 4-10 ms instead of 12-27 ms)."""
    stage, deriv, _ = model.stage_functions(end=end, omit=omit, delta=delta)
    return stage, deriv
