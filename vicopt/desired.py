"""Desired stiffness and damping signals: reading, checking and resampling onto the controller grid.

A desired signal is a function of time v(t) (stiffness k [N/m] or damping d [N s/m]) given as
one of

- breakpoints (t_i, v_i) with ``previous`` interpolation (piecewise constant, right-continuous:
  v_i holds from the first sample t_n >= t_i until the next breakpoint; the list form of the
  problem file) or ``linear`` interpolation (straight lines between breakpoints, the last value
  held after the last breakpoint);
- a column of a CSV file with a time column ``t`` [s], same two interpolations;
- values on the grid itself, one per sample (built from numpy arrays in Python).

:func:`resample` evaluates a signal on the grid t_n = n / rate_hz, n = 0 .. N. With ``linear``
this is exact linear interpolation between the two surrounding times, so a signal that is affine
between its breakpoints is reproduced to rounding. This module depends on numpy only; it knows
nothing of the problem model that calls it (:mod:`vicopt.problem`) and reports bad data by
raising :class:`SignalError`, whose ``where`` completes the field name.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

#: Tolerance [in samples] when deciding on which sample a breakpoint time falls.
GRID_EPS = 1e-9

#: A CSV's time column may start after 0 or end before duration_s by this many sample periods.
COVER_RTOL = 1e-6

INTERPOLATIONS = ("previous", "linear")


class SignalError(Exception):
    """Bad data in a desired signal; ``where`` is appended to the field name (``csv``,
    ``column``, ``breakpoints`` ...), ``value`` is the offending value.

    Not a ValueError on purpose: pydantic passes it through its validators unchanged, and
    :mod:`vicopt.problem` turns it into an :class:`~vicopt.errors.InputError` naming the field."""

    def __init__(self, where: str, value: object, reason: str):
        super().__init__(reason)
        self.where, self.value, self.reason = where, value, reason


@dataclass(frozen=True)
class Signal:
    """A desired signal: times ``t`` [s] (None: ``v`` is already on the grid), values ``v`` and
    the interpolation (``previous``, ``linear`` or ``grid``)."""

    t: Optional[np.ndarray]
    v: np.ndarray
    interpolation: str

    @property
    def piecewise_constant(self) -> bool:
        return self.interpolation == "previous"


def resample(sig: Signal, rate_hz: float, n_intervals: int) -> np.ndarray:
    """Values of a signal on the controller grid.

    Parameters
    ----------
    sig : Signal
        The desired signal; ``previous`` holds each value from the first sample t_n >= t_i (to
        ``GRID_EPS`` of a sample), ``linear`` interpolates, ``grid`` is already sampled.
    rate_hz : float
        Controller rate [Hz]; t_n = n / rate_hz [s].
    n_intervals : int
        N: the grid has N + 1 samples.

    Returns
    -------
    ndarray, shape (N + 1,)
        A new float array in the signal's unit (N/m or N s/m).
    """
    if sig.t is None:
        return np.array(sig.v, dtype=float)
    n = np.arange(n_intervals + 1)
    if sig.interpolation == "previous":
        # breakpoint i holds from the first sample n >= t_i rate_hz (to GRID_EPS of a sample)
        idx = np.searchsorted(sig.t * rate_hz - GRID_EPS, n, side="right") - 1
        return sig.v[np.maximum(idx, 0)].astype(float)
    return np.interp(n / rate_hz, sig.t, sig.v)


def _check_values(t: Optional[np.ndarray], v: np.ndarray, where: str, row0: int = 0, unit: str = "",
                  nonnegative: bool = True) -> None:
    """Finite (and >= 0 unless ``nonnegative`` is False); ``row0`` converts an index into a CSV
    row number (header = row 1)."""
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        i = int(bad[0])
        at = f" at t = {float(t[i])!r}" if t is not None and np.isfinite(t[i]) else f" at sample {i}"
        raise SignalError(where, float(v[i]), f"values must be finite{_row(i, row0)}{at}")
    if not nonnegative:
        return
    neg = np.flatnonzero(v < 0)
    if neg.size:
        i = int(neg[0])
        at = f" at t = {float(t[i])!r}" if t is not None else f" at sample {i}"
        raise SignalError(where, float(v[i]), f"values must be >= 0{unit}{_row(i, row0)}{at}")


def _row(i: int, row0: int) -> str:
    return f" (row {i + row0})" if row0 else ""


def _check_times(t: np.ndarray, where: str, row0: int = 0) -> None:
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        i = int(bad[0])
        raise SignalError(where, float(t[i]), f"times must be finite{_row(i, row0)}")
    if t.size > 1:
        dec = np.flatnonzero(np.diff(t) <= 0)
        if dec.size:
            i = int(dec[0]) + 1
            raise SignalError(where, float(t[i]), f"times must increase strictly{_row(i, row0)}: "
                              f"{float(t[i - 1])!r} then {float(t[i])!r}")


def from_breakpoints(bps: List[Tuple[float, float]], interpolation: str, duration_s: float,
                     where: str = "breakpoints", nonnegative: bool = True) -> Signal:
    """A signal given by breakpoints (t [s], v).

    Parameters
    ----------
    bps : sequence of (float, float)
        Breakpoints; times strictly increasing, the first at t = 0, all within [0, duration_s].
    interpolation : {"previous", "linear"}
        Piecewise constant (right-continuous) or straight lines between breakpoints.
    duration_s : float
        Horizon of the problem [s].
    where : str, optional
        Field suffix named in errors.
    nonnegative : bool, optional
        Refuse negative values (default; stiffness and damping). False for a position or a force
        (the ``loop1d`` reference and force).

    Returns
    -------
    Signal

    Raises
    ------
    SignalError
        Empty list, times not finite or not increasing, first time not 0, a time after
        ``duration_s``, or a value that is not finite (or, with ``nonnegative``, negative).
    """
    if len(bps) == 0:
        raise SignalError(where, [], "needs at least one (time, value) breakpoint")
    arr = np.asarray(bps, dtype=float).reshape(-1, 2)
    t, v = arr[:, 0].copy(), arr[:, 1].copy()
    _check_times(t, where)
    if t[0] != 0.0:
        raise SignalError(where, float(t[0]), "first breakpoint time must be 0 s")
    if t[-1] > duration_s:
        raise SignalError(where, float(t[-1]), f"breakpoint time is after duration_s = {duration_s!r}")
    _check_values(t, v, where, nonnegative=nonnegative)
    return Signal(t=t, v=v, interpolation=interpolation)


def from_grid(values: np.ndarray, n_intervals: int, where: str = "samples", nonnegative: bool = True) -> Signal:
    """A signal given by its values on the grid, one per sample.

    Parameters
    ----------
    values : array_like, shape (N + 1,)
        Values [N/m or N s/m; m or N for the ``loop1d`` signals], finite (and >= 0 unless
        ``nonnegative`` is False).
    n_intervals : int
        N, the number of grid intervals.
    where : str, optional
        Field suffix named in errors.
    nonnegative : bool, optional
        Refuse negative values (default; stiffness and damping). False for a position or a force
        (the ``loop1d`` reference and force).

    Returns
    -------
    Signal
        ``interpolation == "grid"``, holding a read-only copy of the values.

    Raises
    ------
    SignalError
        Wrong shape, or a value that is not finite (or, with ``nonnegative``, negative).
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size != n_intervals + 1:
        raise SignalError(where, f"shape {v.shape}", f"needs one value per grid sample, "
                          f"{n_intervals + 1} (duration_s * rate_hz + 1)")
    _check_values(None, v, where, nonnegative=nonnegative)
    v = v.copy()
    v.setflags(write=False)
    return Signal(t=None, v=v, interpolation="grid")


# ---------------------------------------------------------------------------------------- CSV
def _read_columns(path: Path, column: str) -> Tuple[np.ndarray, np.ndarray]:
    """The ``t`` column and ``column`` of a CSV file with a header row (rows 2.. are numbers)."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise SignalError("csv", str(path), f"cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise SignalError("csv", str(path), "is not a text file") from None
    first, _, body = text.lstrip("\ufeff").partition("\n")  # a byte-order mark is not part of the header
    header = [h.strip() for h in next(csv.reader([first]), [])]
    if "t" not in header:
        raise SignalError("csv", str(path), f"has no time column 't' in its header row ({', '.join(header)})")
    if column not in header:
        raise SignalError("column", column, f"is not a column of {path.name} (columns: {', '.join(header)})")
    cols = (header.index("t"), header.index(column))
    if not body.strip():
        raise SignalError("csv", str(path), "has no data rows")
    try:
        data = np.loadtxt(io.StringIO(body), delimiter=",", usecols=cols, ndmin=2, dtype=float,
                          comments=None)
    except ValueError as exc:
        msg = (str(exc).splitlines() or ["not a number"])[0].rstrip(".")
        # numpy counts the rows after the header from 0; the file's rows count from 1, header first
        msg = re.sub(r"at row (\d+)", lambda mt: f"at row {int(mt.group(1)) + 2}", msg)
        raise SignalError("csv", str(path), f"has a row that does not parse ({msg})") from None
    if data.shape[0] == 0:
        raise SignalError("csv", str(path), "has no data rows")
    return data[:, 0].copy(), data[:, 1].copy()


def from_csv(path: Path, column: str, interpolation: str, duration_s: float, dt: float,
             cache: Optional[Dict[Tuple[str, str], Tuple[np.ndarray, np.ndarray]]] = None,
             nonnegative: bool = True) -> Signal:
    """A signal read from a column of a CSV file with a time column ``t`` [s].

    Parameters
    ----------
    path : Path
        The CSV file (header row, then numbers).
    column : str
        Name of the value column.
    interpolation : {"previous", "linear"}
        How the rows are interpolated onto the grid.
    duration_s : float
        Horizon [s]; the times must cover [0, duration_s] to ``COVER_RTOL`` of a sample period.
    dt : float
        Sample period [s] of the grid.
    cache : dict, optional
        Parses keyed by (path, column), shared between the fields of one problem.
    nonnegative : bool, optional
        Refuse negative values (default; stiffness and damping). False for a position or a force
        (the ``loop1d`` reference and force).

    Returns
    -------
    Signal

    Raises
    ------
    SignalError
        Unreadable file, missing column, a row that does not parse, times not increasing or not
        covering the horizon, or a value that is not finite (or, with ``nonnegative``, negative;
        with its row number).
    """
    key = (str(path), column)
    if cache is not None and key in cache:
        t, v = cache[key]
    else:
        t, v = _read_columns(path, column)
        if cache is not None:
            cache[key] = (t, v)
    _check_times(t, "csv", row0=2)
    tol = COVER_RTOL * dt
    if t[0] > tol:
        raise SignalError("csv", float(t[0]), f"times of {path.name} must start at or before 0 s")
    if t[-1] < duration_s - tol:
        raise SignalError("csv", float(t[-1]), f"times of {path.name} must reach duration_s = {duration_s!r}")
    _check_values(t, v, "column", row0=2, nonnegative=nonnegative)
    return Signal(t=t, v=v, interpolation=interpolation)
