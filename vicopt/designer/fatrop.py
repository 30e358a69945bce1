"""fatrop (shipped in the CasADi wheel) for a stage-structured NLP, as an optimal control problem.

The banded NLP of :mod:`vicopt.designer.ipm` is rewritten as an OCP that fatrop's Riccati-based
interior point factorises stage by stage: state s_j = (X_j, X_{j+1}) (2p), control u_j = X_{j+2}
(p), dynamics s_{j+1} = (X_{j+1}, u_j), path constraints c_j(s_j, u_j) = the stencil's
conditions, stage cost f_j(s_j, u_j), for the stages j = 0 .. n + 1 of the window (X the block
with its two fixed neighbours on each side, fixed by bounds). Built with whole-matrix SX
expressions (``map`` over the stages), structure detected by CasADi from the ``equality``
flags. A reference solver for the tests (``test_fatrop_agrees``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import raise_if_signalled
from .nlp import SolverResult, StageNLP, nlpsol_termination


def solve(nlp: StageNLP, x0: np.ndarray, tol: float = 1e-8, max_iter: int = 500) -> SolverResult:
    """Solve a window's NLP with fatrop from ``x0`` (a multiple-shooting form of the same stages).

    Parameters
    ----------
    nlp, x0, tol, max_iter
        As :func:`vicopt.designer.ipopt.solve`; ``tol`` and ``max_iter`` are fatrop's.

    Returns
    -------
    SolverResult
    """
    n, p = nlp.n, nlp.p
    m = n + 2  # stages
    ms = nlp.ms
    S = ca.SX.sym("s", 2 * p, m + 1)
    U = ca.SX.sym("u", p, m)
    w = ca.vertcat(ca.vec(ca.vertcat(S[:, :-1], U)), S[:, -1])
    dyn = S[:, 1:] - ca.vertcat(S[p:, :-1], U)
    f, c = nlp.stage_function.map(m)(ca.vertcat(S[:, :-1], U), ca.DM(nlp.params))
    g = ca.vec(ca.vertcat(dyn, c))
    equality = ([True] * (2 * p) + [False] * ms) * m
    opts = {"structure_detection": "auto", "equality": equality, "print_time": False,
            "fatrop": {"print_level": 0, "tol": tol, "max_iter": max_iter}}
    solver = ca.nlpsol("designer_fatrop", "fatrop", {"x": w, "f": ca.sum2(f), "g": g}, opts)
    # bounds and initial guess, in the same stage-wise order
    X = np.concatenate([nlp.left, np.asarray(x0, float), nlp.right]).reshape(-1, p)  # (n + 4, p)
    Xlb = np.concatenate([nlp.left, nlp.lb, nlp.right]).reshape(-1, p)
    Xub = np.concatenate([nlp.left, nlp.ub, nlp.right]).reshape(-1, p)
    Xlb = np.where(np.isfinite(Xlb), Xlb, -np.inf)
    Xub = np.where(np.isfinite(Xub), Xub, np.inf)

    def stagewise(arr, free_state):
        st = np.concatenate([arr[:-1], arr[1:]], axis=1)[: m + 1]  # s_j = (X_j, X_{j+1}), j = 0 .. m
        if free_state is not None:
            st = st.copy()
            st[1:] = free_state
        blocks = np.concatenate([st[:-1], arr[2:m + 2]], axis=1)  # (s_j, u_j)
        return np.concatenate([blocks.ravel(), st[-1]])

    w0 = stagewise(X, None)
    lbw = stagewise(Xlb, -np.inf)
    ubw = stagewise(Xub, np.inf)
    sol = solver(x0=np.clip(w0, lbw, ubw), lbx=lbw, ubx=ubw, lbg=np.repeat(
        np.concatenate([np.zeros(2 * p), np.zeros(ms)])[None, :], m, 0).ravel(),
        ubg=np.repeat(np.concatenate([np.zeros(2 * p), np.full(ms, np.inf)])[None, :], m, 0).ravel())
    # CasADi checks for signals between iterations and turns the CLI handler's exception into an
    # error status: unwind here instead of carrying on with the next window (the signal is recorded)
    raise_if_signalled()
    st = solver.stats()
    wopt = np.asarray(sol["x"]).ravel()
    blocks = wopt[: m * 3 * p].reshape(m, 3 * p)
    x = blocks[:n, 2 * p:].ravel()  # u_j = X_{j+2} = x_j for j < n
    gv = np.asarray(sol["g"]).ravel().reshape(m, 2 * p + ms)[:, 2 * p:]
    ok = bool(st.get("success", False))
    status = "converged" if ok else f"fatrop return status {st.get('return_status', 'unknown')}"
    return SolverResult(x=x, z=np.asarray(sol["lam_g"]).ravel(), f=float(sol["f"]),
                        termination=nlpsol_termination(str(st.get("return_status", "")), ok),
                        status=status, iterations=int(st.get("iter_count", 0)),
                        primal_infeasibility=float(max(0.0, -np.min(gv, initial=0.0))), kkt_error=float("nan"),
                        solver="fatrop")
