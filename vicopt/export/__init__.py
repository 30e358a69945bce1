"""Exporters: a checked profile to what controllers consume.

- ``csv``: the profile CSV (:mod:`.tables`);
- ``json``: arrays plus provenance and the checker's margins (:mod:`.tables`, schema
  ``profile_export.schema.json``);
- ``ros2-bag``: a rosbag2 directory of ``cartesian_control_msgs/msg/CompliantFrameTrajectory``
  messages for ICube's cartesian_vic_controller (:mod:`.rosbag`, types in :mod:`.msgs`);
- ``c``: the online filters as C99 sources plus a generated problem header (:mod:`.ccode`).

:func:`export` is what ``vicopt export`` calls. The profile formats (csv, json, ros2-bag) refuse
a profile whose certificate for the chosen storage fails, unless ``allow_failing``: these files
go to a robot. Nothing is written when an error is raised.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Optional

from .. import __version__
from ..conditions import DEFAULT_RTOL, Certificate, check
from ..errors import InputError, SolveError
from ..problem import Problem
from ..profile import Profile

#: Export formats and what they write.
FORMATS: Dict[str, str] = {
    "csv": "profile CSV (t, k_A, d_A, gamma_A, ...), 17 significant digits",
    "json": "arrays with provenance and the checker's margins (schema vicopt-profile-export 1)",
    "ros2-bag": "rosbag2 directory of CompliantFrameTrajectory messages for cartesian_vic_controller",
    "c": "directory with the C99 online filters and a generated problem header",
}

__all__ = ["FORMATS", "export", "certificate_failure"]


def certificate_failure(cert: Certificate) -> str:
    """One line naming the worst failing condition of a certificate."""
    bad = [m for m in cert.margins if not m.holds]
    worst = min(bad, key=lambda m: m.min_relative)
    return (f"the {cert.storage} certificate fails: condition {worst.condition} ({worst.formula}) on axis "
            f"{worst.axis}, {worst.n_violations} samples, worst relative margin {worst.min_relative:.3g} "
            f"at t = {worst.t_min:.6g} s")


def export(fmt: str, out: str | Path, profile: Profile, problem: Problem, problem_path: str | Path, *,
           profile_path: Optional[str | Path] = None, storage: str = "v4", rtol: float = DEFAULT_RTOL,
           allow_failing: bool = False, method: str = "v4-smooth",
           bag_options: Optional[dict] = None) -> str:
    """Write ``profile`` in format ``fmt`` to ``out``; return a one-line summary.

    Parameters
    ----------
    fmt : {"csv", "json", "ros2-bag", "c"}
    out : path
        Output file (csv, json) or directory (ros2-bag: must not exist; c: created if missing).
    profile, problem : Profile, Problem
        A profile read with :func:`vicopt.profile_io.read_profile_csv` against ``problem``.
    problem_path : path
        The problem file (its SHA-256 goes into the provenance).
    profile_path : path, optional
        The profile file (hashed into the JSON provenance).
    storage : {"v1", "v2", "v3", "v4"}
        Storage function of the certificate (paper (3), (10), (23), (28)).
    rtol : float
        Checker tolerance.
    allow_failing : bool
        Export a profile whose certificate fails (csv, json, ros2-bag).
    method : {"v2", "v4", "v4-smooth"}
        Filter law of the C export.
    bag_options : dict, optional
        Keyword arguments of :func:`vicopt.export.rosbag.write_bag`.

    Raises
    ------
    InputError
        Unknown format or bad option (exit 2).
    SolveError
        The certificate fails and ``allow_failing`` is false (exit 1).
    """
    if fmt not in FORMATS:
        raise InputError("--format", fmt, f"must be one of {', '.join(FORMATS)}")
    from .tables import sha256_file

    if fmt == "c":
        from .ccode import LAWS, c_files, write_c_dir
        if method not in LAWS:
            raise InputError("--method", method, f"must be one of {', '.join(LAWS)}")
        files = c_files(problem, method, sha256_file(problem_path))
        write_c_dir(out, files, inputs=[problem_path, profile_path])
        n_axes = len(problem.axes)
        return (f"wrote {out}/: {', '.join(sorted(files))} (filter {method}, {n_axes} "
                f"{'axis' if n_axes == 1 else 'axes'})")

    cert = check(profile, storage, rtol=rtol)
    if not cert.holds and not allow_failing:
        raise SolveError(certificate_failure(cert) + "; nothing written (--allow-failing exports anyway)")
    verdict = f"{storage} certificate {'holds' if cert.holds else 'FAILS'}"
    if fmt == "csv":
        from .tables import write_csv
        write_csv(out, profile)
        return f"wrote {out}: {profile.n_samples} samples, axes {', '.join(profile.axes)}; {verdict}"
    if fmt == "json":
        from .tables import export_dict, write_json
        write_json(out, export_dict(profile, problem, cert, problem_path, profile_path))
        return f"wrote {out}: {profile.n_samples} samples, axes {', '.join(profile.axes)}; {verdict}"
    from .rosbag import DEFAULT_TOPIC, write_bag
    opts = dict(bag_options or {})
    custom = {"vicopt.version": __version__, "vicopt.problem": problem.name,
              "vicopt.problem_sha256": sha256_file(problem_path), "vicopt.storage": storage,
              "vicopt.certificate_holds": str(cert.holds).lower()}
    n = write_bag(out, profile, problem, custom_data=custom, **opts)
    return f"wrote {out}: {n} messages on {opts.get('topic', DEFAULT_TOPIC)}; {verdict}"
