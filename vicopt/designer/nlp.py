"""The stage-structured NLP of one window and the result every solver returns.

Problem (one block of ``p`` variables per sample; stage i depends on samples i-1, i, i+1)::

    min  sum_i f_i(z_i)          z_i = (x_{i-1}, x_i, x_{i+1}), i = -1 .. n (the stages centred
    s.t. c_i(z_i) >= 0           on the two fixed neighbours -1 and n are included: their
         lb <= x <= ub           conditions depend on the free samples); m_s constraints each

Built by :func:`vicopt.designer.transcription.stage_nlp`; solved by :mod:`.ipm` (banded
interior point), :mod:`.ipopt` or :mod:`.fatrop`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class StageNLP:
    """A stage-structured NLP (see module docstring).

    Attributes
    ----------
    n, p : int
        Number of free samples and variables per sample.
    ms : int
        Constraints per sample.
    left, right : ndarray, shape (2 p,)
        Fixed values of the two samples on each side of the free block (samples -2, -1 and
        n, n + 1).
    params : ndarray, shape (npar, n + 2)
        Per-sample parameters passed to the stage functions.
    lb, ub : ndarray, shape (n * p,)
        Variable bounds (may be infinite), sample-major.
    evaluate : callable
        ``evaluate(Z, P) -> (f (n + 2,), c (ms, n + 2))`` with Z of shape (3 p, n + 2).
    derivatives : callable
        ``derivatives(Z, P, lam) -> (grad (3p, m), jac (ms, 3p, m), hess (3p, 3p, m))``, m = n + 2,
        where hess is the Hessian of f_i - lam_i^T c_i.
    stage_function : casadi.Function, optional
        ``stage(z, P) -> (f, c)`` of one stencil (used by the IPOPT and fatrop solvers).
    """

    n: int
    p: int
    ms: int
    left: np.ndarray
    right: np.ndarray
    params: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    evaluate: Callable
    derivatives: Callable
    stage_function: object = None


@dataclass
class SolverResult:
    """Outcome of one solver run on a :class:`StageNLP`.

    Attributes
    ----------
    x : ndarray
        Last iterate (sample-major).
    z : ndarray
        Constraint multipliers (solver-specific layout).
    f : float
        Objective at ``x``.
    success : bool
        The solver reports convergence (to its tolerance, or to its acceptable tolerance).
    acceptable : bool
        Converged only to the acceptable tolerance (see :data:`vicopt.designer.ipm.ACCEPTABLE_KKT`).
    status : str
        The solver's own message.
    iterations : int
    primal_infeasibility : float
        max(0, -min c(x)) [normalised constraint units].
    kkt_error : float
        The solver's final optimality error (ipm: scaled KKT error; IPOPT: max of its final
        primal and dual infeasibility; NaN when the solver does not report one).
    solver : str
        "ipm", "ipopt" or "fatrop".
    """

    x: np.ndarray
    z: np.ndarray
    f: float
    success: bool
    status: str
    iterations: int
    primal_infeasibility: float
    kkt_error: float
    solver: str = "ipm"
    acceptable: bool = False
