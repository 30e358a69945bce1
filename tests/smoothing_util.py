"""Independent reference for the rate floors of vicopt/designer/bounds.py (tests only)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import lsq_linear


def bvls_smoothing_minimum(target, dt, rho, x0, M):
    """min over e >= 0 of dt sum_{n=1}^{N-1} [(target_n - x_n)^2 + rho (second difference of x /
    dt^2)^2] with x = x0 - M e (x0 of shape (N + 1,), x0_0 = target_0; M of shape (N + 1, N), row 0
    zero), by scipy's BVLS: the conditions of a rate floor written as e >= 0."""
    N = len(target) - 1
    D = np.zeros((N - 1, N + 1))
    for i in range(1, N):
        D[i - 1, i - 1:i + 2] = (1.0, -2.0, 1.0)
    s = np.sqrt(rho) / dt ** 2
    A = np.vstack([M[1:N], -s * D @ M])
    b = np.concatenate([x0[1:N] - target[1:N], -s * D @ x0])
    e = lsq_linear(A, b, bounds=(0.0, np.inf), method="bvls", tol=1e-15).x
    x = x0 - M @ e
    return dt * (np.sum((target[1:N] - x[1:N]) ** 2) + rho * np.sum(((x[2:] - 2 * x[1:-1] + x[:-2]) / dt ** 2) ** 2))
