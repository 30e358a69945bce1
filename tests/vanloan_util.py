"""The brute-force reference of the sampled-data check's per-period forms (docs/sampled.md).

One definition, used by every sampled test: z^T M_n z = int r f dt - (V_{n+1}(x_{n+1}) - V_n(x_n))
over each held period, from scipy's matrix exponential of the loop augmented with the held force
and the integral of the state (Van Loan), independent of the power series of vicopt.sampled.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
from scipy.linalg import expm


def van_loan_step(k: float, d: float, m: float, dt: float) -> Tuple[np.ndarray, np.ndarray]:
    """Rows of x_{n+1} and of int_0^dt x dt as linear maps of z = (e_n, e'_n, f_n), each (2, 3).

    exp of [[A, B, 0], [0, 0, 0], [I, 0, 0]] dt with A = [[0, 1], [-k/m, -d/m]], B = (0, 1/m)
    [k in N/m, d in N s/m, m in kg, dt in s].
    """
    Ab = np.zeros((5, 5))
    Ab[:2, :2] = [[0.0, 1.0], [-k / m, -d / m]]
    Ab[:2, 2] = [0.0, 1.0 / m]
    Ab[3:5, :2] = np.eye(2)
    E = expm(Ab * dt)
    return E[:2, :3], E[3:5, :3]


def van_loan_forms(k, d, m: float, dt: float, P: np.ndarray, port: Optional[np.ndarray] = None) -> np.ndarray:
    """M_n (n = 0 .. N-1), shape (N, 3, 3), from the definition of the per-period condition.

    Parameters: held stiffness k and damping d (N + 1 samples) [N/m, N s/m], mass m [kg], period
    dt [s], storage matrices P (N + 1, 2, 2) and the port parameter of each period (N,) [N s/m]
    (r = e' + (port_n/m) e; None: the storage's b_n = P[n, 0, 1]).
    """
    k = np.asarray(k, float)
    d = np.asarray(d, float)
    port = P[:-1, 0, 1] if port is None else np.asarray(port, float)
    out = []
    for n in range(len(k) - 1):
        G, W = van_loan_step(k[n], d[n], m, dt)
        row = np.array([port[n] / m, 1.0]) @ W           # int r dt as a row in z; times the held f
        S = np.zeros((3, 3))
        S[2, :] += row / 2
        S[:, 2] += row / 2
        V0 = np.zeros((3, 3))
        V0[:2, :2] = P[n] / 2
        out.append(S + V0 - G.T @ P[n + 1] @ G / 2)
    return np.array(out)
