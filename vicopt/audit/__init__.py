"""Passivity audit of a recorded run (``vicopt audit``): from a controller log to a verdict.

Pipeline (all streaming, one chunk of :data:`~vicopt.audit.sources.CHUNK` messages at a time):

1. :mod:`.sources` reads a CSV log or a rosbag2 of ``cartesian_control_msgs/msg/VicControllerState``
   (vectorised CDR decoding, :mod:`vicopt.export.cdr`) into the per-axis port variables e, edot, f and the
   applied k, d, m;
2. :mod:`.clean` drops unusable samples, duplicates and out-of-order stamps and splits the log
   at gaps;
3. :mod:`.core` computes V1/V2/V4, the supplied energy and the balance with
   :mod:`vicopt.storage` (the formulas of ``vicopt simulate``), the intervals where the balance
   fell, and the checker's verdict on the applied k, d;
4. :mod:`.report` writes ``report.json``, ``report.md`` and the plots (all or nothing).

Conventions and tolerance: docs/audit.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Sequence

import numpy as np

from ..errors import InputError
from ..storage import BALANCE_RTOL
from .clean import DEFAULT_GAP_FACTOR, Cleaner
from .core import STORAGES, Audit
from .sources import open_source, parse_axes

#: ``--storage`` choices.
STORAGE_CHOICES = ("v1", "v2", "v4", "all")


@dataclass
class AuditOutcome:
    """The report (``report.json`` content), the plot data and the exit status."""

    report: Dict[str, object]
    audit: Audit
    exit_code: int


def _alpha_pass(log, axes, topic, gap_factor, period_s) -> float:
    """alpha of V2 by the checker's rule over the kept samples: min d / max m over axes."""
    src = open_source(log, axes, topic)
    cl = Cleaner(gap_factor, period_s)
    dmin, mmax = np.inf, 0.0
    for piece in cl.pieces(src.chunks()):
        dmin = min(dmin, float(piece.q["d"].min()))
        mmax = max(mmax, float(piece.q["m"].max()))
    if not np.isfinite(dmin) or mmax <= 0:
        raise InputError("LOG", str(log), "has no usable samples")
    return dmin / mmax


def run_audit(log: str | Path, storage: str = "v4", axes: Optional[Sequence[str] | str] = None,
              topic: Optional[str] = None, alpha: Optional[float] = None, rtol: float = BALANCE_RTOL,
              gap_factor: float = DEFAULT_GAP_FACTOR, period_s: Optional[float] = None) -> AuditOutcome:
    """Audit one log.

    Parameters
    ----------
    log : path
        CSV file or rosbag2 directory.
    storage : {"v1", "v2", "v4", "all"}
        Storage function(s) of the balance.
    axes : sequence or comma-separated str, optional
        Audited axes (default: a CSV log's axes, a bag's x, y, z as ``vicopt simulate``).
    topic : str, optional
        Bag topic (default: the only ``VicControllerState`` topic).
    alpha : float, optional
        alpha of V2 [1/s]; default min d / max m over the log (the checker's rule; a first pass
        over the log).
    rtol : float
        Tolerance of the balance relative to the largest storage value.
    gap_factor : float
        An interval longer than gap_factor nominal periods is a gap.
    period_s : float, optional
        Nominal period [s]; default the median interval of the first samples.

    Returns
    -------
    AuditOutcome
        ``exit_code`` 0 when the balance holds for (one of) the storage(s), else 1.
    """
    if storage not in STORAGE_CHOICES:
        raise InputError("--storage", storage, f"must be one of {', '.join(STORAGE_CHOICES)}")
    storages = STORAGES if storage == "all" else (storage,)
    ax = parse_axes(axes) if (axes is None or isinstance(axes, str)) else parse_axes(",".join(axes))
    if not (np.isfinite(rtol) and rtol >= 0):
        raise InputError("--rtol", rtol, "must be a finite number >= 0")
    if alpha is not None and not (np.isfinite(alpha) and alpha > 0):
        raise InputError("--alpha", alpha, "must be > 0")
    alpha_source = "given"
    src = open_source(log, ax, topic)
    ax = src.axes                      # the log's own default when not given (CSV: its columns)
    if "v2" in storages and alpha is None:
        try:
            alpha = _alpha_pass(log, ax, topic, gap_factor, period_s)
        except BaseException:
            src.close()
            raise
        alpha_source = "min d / max m over the log (first pass)"
    cleaner = Cleaner(gap_factor, period_s)
    audit: Optional[Audit] = None
    for piece in cleaner.pieces(src.chunks()):
        if audit is None:
            audit = Audit(storages, ax, alpha, rtol, cleaner.q.nominal_period_s)
        audit.feed(piece.t, piece.q, piece.new_segment)
    q = cleaner.q
    if audit is None or q.kept < 2:
        raise InputError("LOG", str(log), f"has {q.kept} usable sample(s) of {q.rows}; the audit needs at least 2")
    audit.finish()
    res = audit.result()
    info = src.info
    holding = [s for s in storages if res["storages"][s]["holds"]]
    passive = bool(holding)
    report: Dict[str, object] = {
        "kind": "vicopt-audit",
        "log": {
            "path": info.path, "format": info.format, "storage_plugin": info.storage, "topic": info.topic,
            "message_type": info.msgtype, "messages": info.messages or q.rows, "stamps": info.stamps,
            "t0_ns": info.t0_ns, "ignored_topics": info.ignored_topics,
            "impedance_source": dict(info.impedance_source), "offdiagonal_max_relative": info.offdiag_max,
            "reader_counts": dict(info.counts), "notes": list(info.notes),
            "duration_s": q.t_last - q.t_first, "nominal_period_s": q.nominal_period_s,
            "rate_hz": 1.0 / q.nominal_period_s if q.nominal_period_s > 0 else None,
        },
        "axes": list(ax),
        "storages": list(storages),
        "alpha": alpha if "v2" in storages else None,
        "alpha_source": alpha_source if "v2" in storages else None,
        "tolerance": {"rtol": rtol, "rule": "an interval counts when the balance falls by more than rtol * "
                                            "max V below an earlier value; holds when none counts"},
        "quality": q.as_dict(),
        "balance": res["storages"],
        "checker": res["checker"],
        "verdict": {"passive": passive, "storages_holding": holding,
                    "exit_code": 0 if passive else 1},
    }
    report["findings"] = findings(report, q.lines(), info)
    return AuditOutcome(report=report, audit=audit, exit_code=0 if passive else 1)


def findings(report: Dict[str, object], quality_lines, info) -> list:
    """The report's data-quality and convention lines (one finding per line).

    Parameters
    ----------
    report : dict
        The audit report being built (its ``checker`` entry is read).
    quality_lines : list of str
        :meth:`Quality.lines` of the cleaning stage.
    info : SourceInfo
        What the reader saw: dropped-message counts, ignored topics, where each impedance came
        from (rendered or desired fields), off-diagonal magnitudes, notes.

    Returns
    -------
    list of str
    """
    lines = list(quality_lines)
    for key, n in info.counts.items():
        lines.append(f"{n} message(s): {key}; dropped")
    if info.ignored_topics:
        lines.append(f"other topics in the bag ignored: {', '.join(info.ignored_topics)}")
    src = dict(info.impedance_source)
    if info.format == "rosbag2":
        for name in ("inertia", "damping", "stiffness"):
            r, d = src.get(f"{name}: rendered", 0), src.get(f"{name}: desired", 0)
            if r and d:
                lines.append(f"{name}: rendered_{name} used in {r} message(s), desired_{name} in {d} "
                             f"(rendered_{name} empty there)")
            elif d:
                lines.append(f"{name}: rendered_{name} empty or absent, desired_{name} used ({d} messages)")
    for name, rel in info.offdiag_max.items():
        if rel > 1e-12:
            lines.append(f"{name}: off-diagonal entries up to {rel:.3g} of the largest diagonal one; the per-axis "
                         f"audit uses the diagonal only")
    ck = report["checker"]
    for a, (lo, hi) in ck.get("mass_varies", {}).items():
        lines.append(f"inertia of {a} varies ({lo:.6g} .. {hi:.6g}); storages use m(t) sample by sample, the "
                     f"checker the window median (the storage functions assume a constant m)")
    lines.extend(info.notes)
    return lines
