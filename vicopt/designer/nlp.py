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
from enum import Enum
from typing import Callable, Tuple

import casadi as ca
import numpy as np

from .vectorize import VectorFunction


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


class Termination(Enum):
    """How a solver run ended (a value, not a message: callers test it, never the text).

    Successes: ``CONVERGED`` (the solver's tolerance) and ``ACCEPTABLE`` (its acceptable
    tolerance, :data:`vicopt.designer.ipm.ACCEPTABLE_KKT` for the interior point). Failures:
    ``INFEASIBLE`` (no feasible point found: the constraint violation stalled, IPOPT's
    Infeasible_Problem_Detected), ``STALLED`` (feasible, the KKT error no longer decreases),
    ``NO_DECREASE`` (no predicted merit decrease left above rounding), ``LINE_SEARCH`` (the line
    search or IPOPT's restoration failed), ``INERTIA`` (no inertia correction made the Newton
    matrix factorisable), ``MAX_ITER`` (iteration limit), ``STOPPED`` (ended by the caller,
    feasible or not: ``ipm.solve``'s ``stop``), ``ERROR`` (any other solver status,
    e.g. an invalid number).
    """

    CONVERGED = "converged"
    ACCEPTABLE = "acceptable"
    INFEASIBLE = "infeasible"
    STALLED = "stalled"
    NO_DECREASE = "no further decrease"
    LINE_SEARCH = "line search failed"
    INERTIA = "inertia correction failed"
    MAX_ITER = "maximum iterations"
    STOPPED = "stopped by the caller"
    ERROR = "solver error"

    @property
    def success(self) -> bool:
        """Converged, to the tolerance or to the acceptable tolerance."""
        return self in (Termination.CONVERGED, Termination.ACCEPTABLE)


#: IPOPT's (and fatrop's) return status names as terminations; others are ERROR.
_NLPSOL_TERMINATIONS = {
    "Solve_Succeeded": Termination.CONVERGED,
    "Solved_To_Acceptable_Level": Termination.ACCEPTABLE,
    "Infeasible_Problem_Detected": Termination.INFEASIBLE,
    "Maximum_Iterations_Exceeded": Termination.MAX_ITER,
    "Restoration_Failed": Termination.LINE_SEARCH,
    "Search_Direction_Becomes_Too_Small": Termination.NO_DECREASE,
}


def nlpsol_termination(return_status: str, success: bool) -> Termination:
    """The :class:`Termination` of a CasADi ``nlpsol`` run (IPOPT, fatrop).

    Parameters
    ----------
    return_status : str
        ``solver.stats()["return_status"]``.
    success : bool
        ``solver.stats()["success"]``.

    Returns
    -------
    Termination
        CONVERGED for a success whose status is not named; ERROR for an unnamed failure.
    """
    term = _NLPSOL_TERMINATIONS.get(return_status)
    if term is None:
        return Termination.CONVERGED if success else Termination.ERROR
    if term.success != success:  # the solver's own flag decides between success and failure
        return Termination.CONVERGED if success else Termination.ERROR
    return term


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
    termination : Termination
        How the run ended; ``success`` and ``acceptable`` derive from it.
    status : str
        The solver's own message (for reports only; test ``termination``).
    iterations : int
    primal_infeasibility : float
        max(0, -min c(x)) [normalised constraint units].
    kkt_error : float
        The solver's final optimality error (ipm: scaled KKT error; IPOPT: max of its final
        primal and dual infeasibility; NaN when the solver does not report one).
    solver : str
        "ipm", "ipopt" or "fatrop".
    mu : float
        ipm: the barrier parameter of the returned iterate (its distance from a bound that is
        also its target is about sqrt(mu / (2 w)), w the weight of the tracking term); 0 for
        the other solvers.
    complementarity : float
        ipm: the returned iterate's largest complementarity product, max(s z, (x - lb) zl,
        (ub - x) zu) [normalised units, unscaled]; NaN for the other solvers and where unknown
        (the iteration limit).
    dual_residual : float
        ipm: the returned iterate's largest dual residual |grad f - J^T z - zl + zu| [normalised
        units, unscaled]; NaN as ``complementarity``.
    """

    x: np.ndarray
    z: np.ndarray
    f: float
    termination: Termination
    status: str
    iterations: int
    primal_infeasibility: float
    kkt_error: float
    solver: str = "ipm"
    mu: float = 0.0
    complementarity: float = float("nan")
    dual_residual: float = float("nan")

    @property
    def success(self) -> bool:
        """The solver converged, to its tolerance or to its acceptable tolerance."""
        return self.termination.success

    @property
    def acceptable(self) -> bool:
        """Converged only to the acceptable tolerance (:data:`vicopt.designer.ipm.ACCEPTABLE_KKT`)."""
        return self.termination is Termination.ACCEPTABLE


def stage_pair(z: ca.SX, P: ca.SX, f: ca.SX, c: ca.SX) -> Tuple[ca.Function, ca.Function]:
    """The stage functions of one stencil z = (x_{i-1}, x_i, x_{i+1}).

    Parameters
    ----------
    z : casadi.SX, shape (3 p,)
        The stencil's normalised variables.
    P : casadi.SX
        The stage's parameters.
    f : casadi.SX, scalar
        Stage objective.
    c : casadi.SX, shape (ms,)
        Stage constraints, c >= 0.

    Returns
    -------
    stage : casadi.Function
        ``stage(z, P) -> (f, c)``.
    stage_derivatives : casadi.Function
        ``(z, P, lam) -> (grad_f, jac_c, hess_l)`` (dense; hess_l the Hessian of f - lam^T c).
    """
    lam = ca.SX.sym("lam", c.shape[0])
    grad = ca.gradient(f, z)
    jac = ca.densify(ca.jacobian(c, z))
    hess = ca.densify(ca.hessian(f - ca.dot(lam, c), z)[0])
    # common subexpressions eliminated (CasADi's cse): fewer instructions to replay per sample
    f, c = ca.cse([f, c])
    grad, jac, hess = ca.cse([grad, jac, hess])
    stage = ca.Function("stage", [z, P], [f, c], ["z", "P"], ["f", "c"])
    deriv = ca.Function("stage_derivatives", [z, P, lam], [grad, jac, hess],
                        ["z", "P", "lam"], ["grad_f", "jac_c", "hess_l"])
    return stage, deriv


def from_stage_functions(stage: ca.Function, deriv: ca.Function, left: np.ndarray, right: np.ndarray,
                         params: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> StageNLP:
    """A :class:`StageNLP` from the pair of :func:`stage_pair`, evaluated over all stages at once by
    :class:`~vicopt.designer.vectorize.VectorFunction`.

    Parameters
    ----------
    stage, deriv : casadi.Function
        From :func:`stage_pair`.
    left, right : ndarray, shape (2 p,)
        The fixed samples on each side of the window.
    params : ndarray, shape (np, n + 2)
        Stage parameters; ``n = params.shape[1] - 2`` free samples of ``p = stage.nnz_in(0) // 3``
        variables.
    lb, ub : ndarray, shape (n * p,)
        Bounds of the variables.

    Returns
    -------
    StageNLP
    """
    p = stage.nnz_in(0) // 3
    ms = stage.nnz_out(1)
    n = params.shape[1] - 2
    fvec, dvec = VectorFunction(stage), VectorFunction(deriv)
    w = 3 * p

    def evaluate(Z, P):
        f, c = fvec(Z, P)
        return f[0], c

    def derivatives(Z, P, lam):
        g, J, H = dvec(Z, P, lam.reshape(ms, -1))
        # dense column-major nonzeros: J[k] is (row k % ms, col k // ms); H[k] is (k % w, k // w)
        m = Z.shape[1]
        return g, J.reshape(w, ms, m).transpose(1, 0, 2), H.reshape(w, w, m).transpose(1, 0, 2)

    return StageNLP(n=n, p=p, ms=ms, left=np.asarray(left, float), right=np.asarray(right, float),
                    params=np.asarray(params, float), lb=np.asarray(lb, float), ub=np.asarray(ub, float),
                    evaluate=evaluate, derivatives=derivatives, stage_function=stage)
