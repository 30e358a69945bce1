"""The storages the sampled check knows, by name, and their matrices at the samples.

V4 (28), V2 (10) and the held V3 storage of a V4 profile (23) (:mod:`.held`); every
storage is V_n(x) = 1/2 x^T P_n x with P_n = [[p_n, b_n], [b_n, m]] in the basis (e, e') [m, m/s].
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from ..conditions import held_rate
from ..errors import InputError

#: ``v3-held``: the storage of the V3 family (23) that certifies a V4-type profile as held
#: (:func:`.held.held_storage`, docs/sampled.md "The held V3 storage of a V4 profile").
HELD_STORAGE = "v3-held"
#: The storages whose held form is built from the profile's k and d alone (the report columns).
SAMPLED_STORAGES = ("v2", "v4", HELD_STORAGE)
#: ``v3``: the held V3 storage (the same p_n as :func:`.held.held_storage`) with the profile's own b, the
#: ``b`` column a V3 design writes (:func:`.held.held_storage_b`, docs/sampled.md "A V3 profile's own b").
PROFILE_B_STORAGE = "v3"
#: Every storage ``check --sampled`` (:func:`.certificate.check_sampled`) accepts.
SAMPLED_CHECKS = SAMPLED_STORAGES + (PROFILE_B_STORAGE,)
#: The storage whose sampled check certifies a design (or filter output) made for a storage:
#: V2 profiles are certified held by V2 itself, V4 profiles by the held V3 storage, V3 profiles
#: by the held V3 storage with their own b.
HELD_CERTIFICATE = {"v2": "v2", "v4": HELD_STORAGE, "v3": PROFILE_B_STORAGE}
#: ``held``: the external force is held over each period, like the impedance (the certificate);
#: ``none``: no external force (the free response, what the 1-D closed loop of compare runs).
FORCES = ("held", "none")


# ----------------------------------------------------------------- storages
def storage_matrices(k: np.ndarray, d: np.ndarray, m: float, dt: float, storage: str,
                     alpha: Optional[float] = None) -> np.ndarray:
    """P_n of V4 (28) or V2 (10) at every sample, in the basis (e, e') (module docstring).

    Parameters
    ----------
    k, d : ndarray, shape (N + 1,)
        Held stiffness [N/m] and damping [N s/m].
    m : float
        Mass [kg].
    dt : float
        Period [s]; V4's ddot is :func:`vicopt.conditions.held_rate` on it.
    storage : {"v4", "v2"}
        V4: [[k + d^2/m - ddot, d], [d, m]]; V2: [[k + alpha d, alpha m], [alpha m, m]].
    alpha : float, optional
        alpha of V2 [1/s]; required for ``v2``.

    Returns
    -------
    ndarray, shape (N + 1, 2, 2)
        [N/m, N s/m; N s/m, kg].

    Raises
    ------
    InputError
        ``v2`` without alpha, or a storage other than V2 and V4.
    """
    k = np.asarray(k, float)
    d = np.asarray(d, float)
    P = np.empty(k.shape + (2, 2))
    P[:, 1, 1] = m
    if storage == "v4":
        P[:, 0, 0] = k + d * d / m - held_rate(d, dt)
        P[:, 0, 1] = P[:, 1, 0] = d
    elif storage == "v2":
        if alpha is None:
            raise InputError("alpha", alpha, "V2 needs alpha")
        P[:, 0, 0] = k + alpha * d
        P[:, 0, 1] = P[:, 1, 0] = alpha * m
    else:
        raise InputError("storage", storage, f"the sampled check supports {', '.join(SAMPLED_STORAGES)}")
    return P
