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
from .errors import InputError, SolveError
from .limits import derived_overflow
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


def _csv_table(profile: Profile):
    """(header line, data array) of a profile's CSV; refuses a non-finite value."""
    cols = profile_columns(profile)
    data = np.column_stack(list(cols.values()))
    bad = ~np.isfinite(data)
    if bad.any():  # never write a NaN or an infinity (an overflow upstream)
        i, j = (int(v[0]) for v in np.nonzero(bad))
        raise SolveError(f"the computed profile holds {data[i, j]!r} in column {list(cols)[j]} at t = "
                         f"{float(data[i, 0]):.6g} s (an overflow); nothing written")
    return ",".join(cols) + "\n", data


def profile_to_csv_text(profile: Profile) -> str:
    """The profile CSV as text: header ``t,k_A,d_A,...`` and 17 significant digits per value.

    Raises
    ------
    SolveError
        A value is NaN or infinite (an overflow upstream): nothing is returned.
    """
    header, data = _csv_table(profile)
    buf = io.StringIO()
    buf.write(header)
    np.savetxt(buf, data, delimiter=",", fmt="%.17g")
    return buf.getvalue()


def write_profile_csv(profile: Profile, path: str | Path, option: str = "-o") -> None:
    """Write a profile CSV atomically, streamed to its temporary (no copy of the text in memory).

    Parameters
    ----------
    profile : Profile
        Written as ``t`` [s], then ``k_A`` [N/m], ``d_A`` [N s/m] and extra series per axis.
    path : str or Path
        Destination file.
    option : str, optional
        The command-line option named in errors.

    Raises
    ------
    SolveError
        A value is NaN or infinite; nothing is written.
    OutputError
        The destination cannot be written.
    """
    header, data = _csv_table(profile)
    with atomic_path(path, option) as tmp, open(tmp, "w", encoding="utf-8", newline="") as f:
        f.write(header)
        np.savetxt(f, data, delimiter=",", fmt="%.17g")


def _number(cell: str) -> float:
    """A CSV cell as a float: Python's float syntax without digit-group underscores (``1_000``)."""
    if "_" in cell:
        raise ValueError(cell)
    return float(cell)


def read_profile_csv(path: str | Path, problem: Problem) -> Profile:
    """Read a profile CSV and check it against its problem (axes, grid, values).

    The file is read row by row into arrays of the grid's size, so memory stays near the size of
    the data (8 bytes per number kept), and reading stops at the first row beyond the problem's
    grid. Columns ``t``, ``k_A``, ``d_A`` and every ``<name>_A`` of a problem axis A (``gamma_A``,
    ``b_A``, ...) must hold numbers; other columns (a text note, another tool's column) are
    ignored.

    Raises
    ------
    InputError
        Unreadable or non-UTF-8 file, missing or unknown-axis columns, a non-numeric, NaN,
        infinite or negative k or d, values whose derived quantities overflow
        (:func:`vicopt.limits.derived_overflow`), or a time column that is not the problem's
        grid t_n = n / rate_hz (the first bad row is named).
    """
    p = Path(path)
    names = problem.axis_names
    expected = problem.times()
    n_rows = len(expected)
    try:
        f = open(p, encoding="utf-8-sig", newline="")
    except OSError as exc:
        raise InputError("profile file", str(p), f"cannot be read ({exc.strerror or exc})") from None
    row_no = 1
    try:
        with f:
            reader = csv.reader(f)
            first = next(reader, None)
            if first is None:
                raise InputError("profile file", str(p), "is empty")
            header = [h.strip() for h in first]
            if not header or header[0] != "t":
                raise InputError("profile header", header[0] if header else "", "first column must be 't'")
            if len(set(header)) != len(header):
                dup = next(h for h in header if header.count(h) > 1)
                raise InputError("profile header", dup, "duplicate column")
            keep = [j for j, h in enumerate(header)
                    if j == 0 or any(h.endswith(f"_{a}") and len(h) > len(a) + 1 for a in names)]
            csv_axes = sorted({h[2:] for h in header if h.startswith(("k_", "d_"))})
            for a in csv_axes:
                if a not in names:
                    raise InputError("profile header", f"k_{a}/d_{a}", f"axis {a!r} is not in the problem "
                                     f"(axes: {', '.join(names)})")
            for a in names:
                for key in (f"k_{a}", f"d_{a}"):
                    if key not in header:
                        raise InputError("profile header", key, "missing column for a problem axis")
            data = np.empty((n_rows, len(keep)))
            width = len(header)
            n = 0
            for row in reader:
                row_no += 1
                if n >= n_rows:
                    raise InputError("profile column t", f"more than {n_rows} samples",
                                     f"problem grid has {n_rows} samples ({problem.rate_hz:g} Hz, "
                                     f"{problem.duration_s:g} s)")
                if len(row) != width:
                    raise InputError(f"profile row {row_no}", len(row), f"expected {width} columns")
                try:
                    data[n] = [_number(row[j]) for j in keep]
                except ValueError:
                    for j in keep:
                        try:
                            _number(row[j])
                        except ValueError:
                            raise InputError(f"profile column {header[j]} row {row_no}", row[j],
                                             "not a number") from None
                    raise
                n += 1
    except UnicodeDecodeError as exc:
        raise InputError("profile file", str(p), f"is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} "
                         f"after row {row_no})") from None
    except csv.Error as exc:
        raise InputError("profile file", str(p), f"is not valid CSV at row {row_no} ({exc})") from None
    if n != n_rows:
        raise InputError("profile column t", f"{n} samples",
                         f"problem grid has {n_rows} samples ({problem.rate_hz:g} Hz, {problem.duration_s:g} s)")
    cols = {header[j]: data[:, jj] for jj, j in enumerate(keep)}
    for h, arr in cols.items():
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"profile column {h} row {i + 2}", float(arr[i]), "must be finite")
    # grid: the first row off the grid is named
    t = cols["t"]
    off = np.abs(t - expected) > GRID_RTOL * problem.dt
    if off.any():
        i = int(np.argmax(off))
        raise InputError(f"profile column t row {i + 2}", float(t[i]),
                         f"expected t = {float(expected[i])!r} on the {problem.rate_hz:g} Hz grid")
    axes = {}
    for a in names:
        k, d = cols[f"k_{a}"], cols[f"d_{a}"]
        for key, arr in ((f"k_{a}", k), (f"d_{a}", d)):
            if np.any(arr < 0):
                i = int(np.argmax(arr < 0))
                raise InputError(f"profile column {key} row {i + 2}", float(arr[i]), "must be >= 0")
        why = derived_overflow(k, d, problem.axes[a].mass, problem.dt)
        if why:
            raise InputError(f"profile columns k_{a}, d_{a}", str(p), why)
        extra = {h[: -len(a) - 1]: cols[h] for h in cols
                 if h.endswith(f"_{a}") and h not in (f"k_{a}", f"d_{a}")}
        axes[a] = AxisProfile(k=k, d=d, mass=problem.axes[a].mass, extra=extra)
    return Profile(t=expected, axes=axes, meta={"source": str(p), "problem": problem.name})
