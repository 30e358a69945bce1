"""Plain-table exports of a profile: CSV and JSON with provenance and the checker's margins.

CSV: the profile CSV of :mod:`vicopt.profile_io` (``t``, then ``k_A``, ``d_A`` per axis, then
``gamma_A`` and other per-axis series), 17 significant digits, so a reader gets the same doubles.

JSON (schema ``vicopt-profile-export``, version 1, JSON Schema in
``vicopt/export/profile_export.schema.json``; field by field in docs/export.md)::

    {"schema": "vicopt-profile-export", "schema_version": 1, "vicopt_version": "0.1.0",
     "problem": {"name", "file", "sha256", "rate_hz", "dt_s", "duration_s", "beta", "n_samples"},
     "profile_file": {"path", "sha256"},
     "storage": "v4",
     "certificate": {"storage", "holds", "rtol", "alpha", "min_relative": {cond: value},
                     "margins": [{"axis", "condition", "formula", "min_margin", "t_min_s",
                                  "min_relative", "violations", "holds", "note", "relative_to"}, ...]},
     "axis_order": ["x", ...],
     "t": [t_0, ..., t_N],                            # [s]
     "axes": {"x": {"mass": m, "k": [...], "d": [...], "gamma": [...], ...}, ...}}

Floats are written by Python's shortest round-trip repr, so they read back exactly; the file
never contains NaN or infinity (``allow_nan=False``).
"""

from __future__ import annotations

import hashlib
import json
from importlib import resources
from pathlib import Path
from typing import Dict, Optional

import numpy as np

from .. import __version__
from ..conditions import Certificate
from ..errors import SolveError
from ..problem import Problem
from ..profile import Profile
from ..profile_io import profile_columns, write_profile_csv, write_text_atomic

SCHEMA_NAME = "vicopt-profile-export"
SCHEMA_VERSION = 1
SCHEMA_FILE = "profile_export.schema.json"


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of the JSON export."""
    return json.loads(resources.files(__package__).joinpath(SCHEMA_FILE).read_text())


def _finite(x: float) -> Optional[float]:
    x = float(x)
    return x if np.isfinite(x) else None


def certificate_dict(cert: Certificate) -> dict:
    """The checker's verdict as JSON-ready data (the rows of :meth:`Certificate.rows`)."""
    rows = []
    for r in cert.rows():
        rows.append({"axis": r["axis"], "condition": r["condition"], "formula": r["formula"],
                     "min_margin": float(r["min_margin"]), "t_min_s": float(r["t_min_s"]),
                     "min_relative": float(r["min_relative"]), "violations": int(r["violations"]),
                     "holds": bool(r["holds"]), "note": r["note"], "relative_to": r["relative_to"]})
    return {"storage": cert.storage, "holds": bool(cert.holds), "rtol": float(cert.rtol),
            "alpha": None if cert.alpha is None else float(cert.alpha),
            "min_relative": {c: _finite(v) for c, v in cert.min_relative().items()},
            "margins": rows}


def export_dict(profile: Profile, problem: Problem, cert: Certificate, problem_path: str | Path,
                profile_path: Optional[str | Path] = None) -> dict:
    """The JSON export as a dict (see the module docstring for the layout).

    Parameters
    ----------
    profile : Profile
        The exported profile: ``t`` [s], per axis mass [kg], k [N/m], d [N s/m] and extra series.
    problem : Problem
        Its name, rate [Hz], duration [s] and beta [1/s] are recorded.
    cert : Certificate
        The profile's certificate (:func:`vicopt.conditions.check`), recorded with its margins.
    problem_path : str or Path
        The problem file, named with its sha256.
    profile_path : str or Path, optional
        The profile file, named with its sha256.

    Returns
    -------
    dict
        JSON-ready, non-finite numbers replaced by None.
    """
    cols = profile_columns(profile)
    axes: Dict[str, dict] = {}
    for name, ax in profile.axes.items():
        entry: dict = {"mass": float(ax.mass), "k": ax.k.tolist(), "d": ax.d.tolist()}
        for key, arr in cols.items():
            if key.endswith(f"_{name}") and key not in (f"k_{name}", f"d_{name}"):
                entry[key[: -len(name) - 1]] = np.asarray(arr, float).tolist()
        axes[name] = entry
    out = {
        "schema": SCHEMA_NAME,
        "schema_version": SCHEMA_VERSION,
        "vicopt_version": __version__,
        "problem": {"name": problem.name, "file": str(problem_path), "sha256": sha256_file(problem_path),
                    "rate_hz": float(problem.rate_hz), "dt_s": float(problem.dt),
                    "duration_s": float(problem.duration_s), "beta": float(problem.beta),
                    "n_samples": int(profile.n_samples)},
        "profile_file": None if profile_path is None else {"path": str(profile_path),
                                                           "sha256": sha256_file(profile_path)},
        "storage": cert.storage,
        "certificate": certificate_dict(cert),
        "axis_order": list(profile.axes),
        "t": profile.t.tolist(),
        "axes": axes,
    }
    return out


def write_json(path: str | Path, data: dict) -> None:
    """Write the JSON export atomically (no NaN or infinity)."""
    try:
        text = json.dumps(data, allow_nan=False, separators=(",", ":")) + "\n"
    except ValueError:
        raise SolveError("a value of the JSON export is not finite (an overflow); nothing written") from None
    write_text_atomic(path, text)


def write_csv(path: str | Path, profile: Profile) -> None:
    """Write the profile CSV atomically."""
    write_profile_csv(profile, path)
