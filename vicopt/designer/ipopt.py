"""The IPOPT reference solver (CasADi ``nlpsol``) for a stage-structured NLP.

The same stencil function as the banded interior point, mapped over the window: an MX graph
with one map node (CasADi differentiates the map of the stencil function, no Python loop over
samples). IPOPT with MUMPS and the QAMD ordering (``mumps_pivot_order`` 6). Slower on long
windows (general sparse linear algebra); used to cross-check :mod:`vicopt.designer.ipm`, as the
fallback of a window it fails, and by the min-time bisection.

An MX graph, not the map expanded to SX expressions: IPOPT's Hessian of an SX graph of the whole
window is built in one uninterruptible C++ call (r9-008's V4 fallback window: 1.98 s CPU to build,
0.75 s to solve; MX: 0.17 s and 1.96 s, the same iterate), which also delayed a termination signal
by the whole build (a 1 kHz, 20 s problem with ``--solver ipopt``: 70 s of build at load 10).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import raise_if_signalled
from .nlp import SolverResult, StageNLP, nlpsol_termination


def solve(nlp: StageNLP, x0: np.ndarray, tol: float = 1e-8, max_iter: int = 500) -> SolverResult:
    """Solve a window's NLP with IPOPT from ``x0``.

    Parameters
    ----------
    nlp : StageNLP
        The window's NLP.
    x0 : ndarray, shape (n * p,)
        Initial iterate, normalised variables, sample-major.
    tol : float, optional
        IPOPT's tolerance.
    max_iter : int, optional
        Iteration limit.

    Returns
    -------
    SolverResult
    """
    n, p = nlp.n, nlp.p
    X = ca.MX.sym("x", n * p)
    full = ca.reshape(ca.vertcat(ca.MX(ca.DM(nlp.left)), X, ca.MX(ca.DM(nlp.right))), p, n + 4)
    Z = ca.vertcat(full[:, :-2], full[:, 1:-1], full[:, 2:])
    f, c = nlp.stage_function.map(n + 2)(Z, ca.DM(nlp.params))
    prob = {"x": X, "f": ca.sum2(f), "g": ca.vec(c)}
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": tol,
            "ipopt.constr_viol_tol": tol, "ipopt.max_iter": max_iter, "ipopt.mumps_pivot_order": 6}
    solver = ca.nlpsol("designer_ipopt", "ipopt", prob, opts)
    lb = np.where(np.isfinite(nlp.lb), nlp.lb, -np.inf)
    ub = np.where(np.isfinite(nlp.ub), nlp.ub, np.inf)
    x0 = np.clip(np.asarray(x0, float), lb, ub)
    sol = solver(x0=x0, lbx=lb, ubx=ub, lbg=0.0, ubg=np.inf)
    # CasADi checks for signals between iterations and turns the CLI handler's exception into an
    # error status: unwind here instead of carrying on with the next window (the signal is recorded)
    raise_if_signalled()
    st = solver.stats()
    x = np.asarray(sol["x"]).ravel()
    g = np.asarray(sol["g"]).ravel()
    ok = bool(st.get("success", False))
    status = str(st.get("return_status", "unknown"))
    hist = st.get("iterations") or {}
    try:
        kkt = max(float(hist["inf_pr"][-1]), float(hist["inf_du"][-1]))
    except (KeyError, IndexError, TypeError):
        kkt = float("nan")
    return SolverResult(x=x, z=np.asarray(sol["lam_g"]).ravel(), f=float(sol["f"]),
                        termination=nlpsol_termination(status, ok), status=status,
                        iterations=int(st.get("iter_count", 0)),
                        primal_infeasibility=float(max(0.0, -np.min(g, initial=0.0))), kkt_error=kkt,
                        solver="ipopt")
