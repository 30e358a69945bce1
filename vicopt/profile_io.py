"""Profile CSV files and atomic output.

Format: a header row; first column ``t`` [s]; then for each axis A of the problem, in axis order,
``k_A`` [N/m] and ``d_A`` [N s/m]; other columns may follow (``gamma_A``, ``b_A`` [N s/m], ...).
Values are written with 17 significant digits, so that reading a written profile gives back the
same floats.

Output is atomic (:mod:`vicopt.atomic`): a temporary beside the destination, renamed last.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Dict

import numpy as np

from .atomic import atomic_path, write_text_atomic  # noqa: F401 (re-exported)
from .errors import InputError
from .problem import Problem
from .profile import AxisProfile, Profile

#: A time-grid sample may differ from n / rate_hz by this many sample periods.
GRID_RTOL = 1e-6


def profile_columns(profile: Profile) -> Dict[str, np.ndarray]:
    """The CSV columns of a profile, in order."""
    cols: Dict[str, np.ndarray] = {"t": profile.t}
    for name, ax in profile.axes.items():
        cols[f"k_{name}"] = ax.k
        cols[f"d_{name}"] = ax.d
    for name, ax in profile.axes.items():
        if "gamma" not in ax.extra:
            cols[f"gamma_{name}"] = profile.gamma(name)
        for key, arr in ax.extra.items():
            cols[f"{key}_{name}"] = np.asarray(arr, float)
    return cols


def profile_to_csv_text(profile: Profile) -> str:
    cols = profile_columns(profile)
    buf = io.StringIO()
    buf.write(",".join(cols) + "\n")
    data = np.column_stack(list(cols.values()))
    np.savetxt(buf, data, delimiter=",", fmt="%.17g")
    return buf.getvalue()


def write_profile_csv(profile: Profile, path: str | Path) -> None:
    """Write a profile CSV atomically."""
    write_text_atomic(path, profile_to_csv_text(profile))


def read_profile_csv(path: str | Path, problem: Problem) -> Profile:
    """Read a profile CSV and check it against its problem (axes, grid, values).

    Raises
    ------
    InputError
        Unreadable file, missing or unknown-axis columns, a non-numeric, NaN, infinite or
        negative k or d, or a time column that is not the problem's grid t_n = n / rate_hz.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise InputError("profile file", str(p), f"cannot be read ({exc.strerror or exc})") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise InputError("profile file", str(p), "is empty")
    header = [h.strip() for h in rows[0]]
    if not header or header[0] != "t":
        raise InputError("profile header", header[0] if header else "", "first column must be 't'")
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise InputError("profile header", dup, "duplicate column")
    body = rows[1:]
    data = np.empty((len(body), len(header)))
    for i, row in enumerate(body):
        if len(row) != len(header):
            raise InputError(f"profile row {i + 2}", len(row), f"expected {len(header)} columns")
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise InputError(f"profile column {header[j]} row {i + 2}", cell, "not a number") from None
    cols = {h: data[:, j] for j, h in enumerate(header)}
    for h, arr in cols.items():
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"profile column {h} row {i + 2}", float(arr[i]), "must be finite")
    # axes: exactly the problem's
    names = problem.axis_names
    csv_axes = sorted({h[2:] for h in header if h.startswith(("k_", "d_"))})
    for a in csv_axes:
        if a not in names:
            raise InputError("profile header", f"k_{a}/d_{a}", f"axis {a!r} is not in the problem "
                             f"(axes: {', '.join(names)})")
    for a in names:
        for key in (f"k_{a}", f"d_{a}"):
            if key not in cols:
                raise InputError("profile header", key, "missing column for a problem axis")
    # grid
    t = cols["t"]
    expected = problem.times()
    if len(t) != len(expected):
        raise InputError("profile column t", f"{len(t)} samples",
                         f"problem grid has {len(expected)} samples ({problem.rate_hz:g} Hz, {problem.duration_s:g} s)")
    err = np.abs(t - expected)
    if np.any(err > GRID_RTOL * problem.dt):
        i = int(np.argmax(err))
        raise InputError(f"profile column t row {i + 2}", float(t[i]),
                         f"expected t = {expected[i]!r} on the {problem.rate_hz:g} Hz grid")
    axes = {}
    for a in names:
        k, d = cols[f"k_{a}"], cols[f"d_{a}"]
        for key, arr in ((f"k_{a}", k), (f"d_{a}", d)):
            if np.any(arr < 0):
                i = int(np.argmax(arr < 0))
                raise InputError(f"profile column {key} row {i + 2}", float(arr[i]), "must be >= 0")
        extra = {h[: -len(a) - 1]: cols[h] for h in header
                 if h.endswith(f"_{a}") and h not in (f"k_{a}", f"d_{a}")}
        axes[a] = AxisProfile(k=k, d=d, mass=problem.axes[a].mass, extra=extra)
    return Profile(t=expected, axes=axes, meta={"source": str(p), "problem": problem.name})

