"""Resource limits on inputs, with the way to raise each (the README's limit table).

A limit refuses an input with exit status 2 and one line naming the limit, before the memory or
time it would take is spent. Each is read at the moment it is checked, from the environment
variable named below; ``vicopt --max-samples N`` (an option of every command) sets the grid
limit for one run.

| limit | default | raise with |
|---|---|---|
| samples of a time grid, N + 1 | 5,000,000 | ``--max-samples`` or ``VICOPT_MAX_SAMPLES`` |
| size of a YAML file (problem, sweep) | 16 MiB | ``VICOPT_MAX_YAML_BYTES`` |
| YAML nodes after alias expansion | 1,000,000 | ``VICOPT_MAX_YAML_NODES`` |
| YAML nesting depth | 64 | ``VICOPT_MAX_YAML_DEPTH`` |

A profile CSV is bounded by its problem's grid: reading stops at the first row beyond it.
"""

from __future__ import annotations

import os

from .errors import InputError

DEFAULTS = {
    "VICOPT_MAX_SAMPLES": 5_000_000,
    "VICOPT_MAX_YAML_BYTES": 16 * 1024 * 1024,
    "VICOPT_MAX_YAML_NODES": 1_000_000,
    "VICOPT_MAX_YAML_DEPTH": 64,
}


def limit(name: str) -> int:
    """The current value of a limit (its environment variable, else the default)."""
    raw = os.environ.get(name)
    if raw is None or raw == "":
        return DEFAULTS[name]
    try:
        value = int(raw)
    except ValueError:
        raise InputError(name, raw, "must be a positive integer") from None
    if value < 1:
        raise InputError(name, raw, "must be a positive integer")
    return value


def max_samples() -> int:
    """Largest time grid accepted, in samples (N + 1)."""
    return limit("VICOPT_MAX_SAMPLES")


#: Largest magnitude a derived quantity may reach (a margin of 1e8 below the double's overflow,
#: for the sums and scale factors the filters and the checker apply on top).
MAX_DERIVED = 1e300


def derived_overflow(k, d, mass: float, dt: float) -> str:
    """Why a profile's values would overflow a quantity the filters or the checker compute.

    The quantities are the scales of the paper's conditions and of the filters: k m, d^2,
    2 d k / m (V4 (30)), d^2 / m, k / dt and d / dt^2 (differences on the grid). Each must stay
    below :data:`MAX_DERIVED`; otherwise a NaN or infinity would appear in an output.

    Parameters
    ----------
    k : array_like
        Stiffness samples [N/m].
    d : array_like
        Damping samples [N s/m].
    mass : float
        Mass [kg].
    dt : float
        Sample period [s].

    Returns
    -------
    str
        A reason naming the quantity and the values, or "" when none overflows.
    """
    import numpy as np

    kmax = float(np.max(np.abs(k))) if np.size(k) else 0.0
    dmax = float(np.max(np.abs(d))) if np.size(d) else 0.0
    m = float(mass)
    checks = (("k m", kmax * m), ("d^2", dmax * dmax), ("2 d k / m", 2.0 * dmax * kmax / m),
              ("d^2 / m", dmax * dmax / m), ("k / dt", kmax / dt), ("d / dt^2", dmax / (dt * dt)),
              ("d", dmax), ("k", kmax))
    for what, value in checks:
        if not value <= MAX_DERIVED:  # also catches NaN
            return (f"values too large: {what} = {value:.3g} exceeds {MAX_DERIVED:g} (k up to {kmax:.3g} N/m, "
                    f"d up to {dmax:.3g} N s/m, m = {m:.3g} kg, dt = {dt:.3g} s)")
    return ""
