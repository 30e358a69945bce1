"""Cleaning a recorded log before the energy bookkeeping, streaming (one chunk at a time).

Rules, in this order, each counted and reported (``Quality.lines``):

1. rows the reader could not form (wrong matrix length, zero stamp, bad quaternion) are dropped;
2. rows with a non-finite field (NaN, inf, an empty CSV cell) are dropped, counted per quantity;
3. rows with a non-positive inertia m are dropped (the storage functions divide by m);
4. a stamp equal to the latest kept stamp is a duplicate, dropped (the first row is kept;
   identical content or not is reported); a stamp before it is out of order, dropped;
5. the nominal period T is the median interval of the first kept samples (up to
   :data:`NOMINAL_WINDOW`); an interval longer than ``gap_factor`` T is a **gap**: the samples on
   each side belong to different segments, and nothing is integrated across it (the supplied
   energy over a gap is unknown, so the balance is carried unchanged over it and the storage
   jump across it is reported, never bridged);
6. the other intervals may be irregular (jitter): they are integrated with their own length
   (trapezoidal rule on the actual stamps) and their spread is reported.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Iterator, List, Optional, Tuple

import numpy as np

from ..errors import InputError
from .sources import QUANTITIES, Chunk

#: Samples used to estimate the nominal period.
NOMINAL_WINDOW = 1000
#: An interval longer than this many nominal periods is a gap (default of ``--gap-factor``).
DEFAULT_GAP_FACTOR = 1.5
#: Intervals off the nominal period by more than this fraction count as jittered.
JITTER_FRACTION = 0.1
#: At most this many gaps and first-times are listed individually.
MAX_LISTED = 200


@dataclass
class Quality:
    """What the cleaner found (figures for the report)."""

    rows: int = 0
    kept: int = 0
    dropped_reader: int = 0
    nonfinite: int = 0
    nonfinite_by: Dict[str, int] = field(default_factory=dict)
    nonpositive_mass: int = 0
    dup_identical: int = 0
    dup_different: int = 0
    out_of_order: int = 0
    first_times: Dict[str, float] = field(default_factory=dict)
    nominal_period_s: float = float("nan")
    gap_factor: float = DEFAULT_GAP_FACTOR
    gaps: List[Dict[str, float]] = field(default_factory=list)
    n_gaps: int = 0
    gap_time_s: float = 0.0
    segments: int = 0
    dt_min: float = float("inf")
    dt_max: float = 0.0
    dt_sum: float = 0.0
    dt_sumsq: float = 0.0
    dt_count: int = 0
    jittered: int = 0
    t_first: float = float("nan")
    t_last: float = float("nan")

    def _first(self, key: str, t: float) -> None:
        if key not in self.first_times and np.isfinite(t):
            self.first_times[key] = float(t)

    def jitter(self) -> Dict[str, float]:
        """Statistics of the intervals between kept stamps: count, min, max, mean and standard deviation [s], and
        how many are off the nominal period by more than ``JITTER_FRACTION``."""
        n = self.dt_count
        if n == 0:
            return {"intervals": 0}
        mean = self.dt_sum / n
        var = max(self.dt_sumsq / n - mean * mean, 0.0)
        return {"intervals": n, "min_s": self.dt_min, "max_s": self.dt_max, "mean_s": mean,
                "std_s": float(np.sqrt(var)), "jittered": self.jittered,
                "jitter_fraction": JITTER_FRACTION}

    def lines(self) -> List[str]:
        """One report line per finding (empty when the log was clean)."""
        out = []
        ft = self.first_times

        def at(key):
            return f" (first at t = {ft[key]:.6g} s)" if key in ft else ""

        if self.dropped_reader:
            out.append(f"{self.dropped_reader} message(s) unusable as read, dropped (reasons below)")
        if self.nonfinite:
            by = ", ".join(f"{k}: {v}" for k, v in self.nonfinite_by.items() if v)
            out.append(f"{self.nonfinite} sample(s) with a non-finite field (NaN/inf/empty) dropped{at('nonfinite')}"
                       f" [by quantity: {by}]")
        if self.nonpositive_mass:
            out.append(f"{self.nonpositive_mass} sample(s) with inertia m <= 0 dropped{at('mass')}")
        if self.dup_identical:
            out.append(f"{self.dup_identical} duplicate stamp(s) with identical content dropped{at('dup_identical')}")
        if self.dup_different:
            out.append(f"{self.dup_different} duplicate stamp(s) with different values dropped (first sample "
                       f"kept){at('dup_different')}")
        if self.out_of_order:
            out.append(f"{self.out_of_order} sample(s) stamped before an earlier one (out of order) dropped"
                       f"{at('out_of_order')}")
        if self.n_gaps:
            out.append(f"{self.n_gaps} gap(s) longer than {self.gap_factor:g} x the nominal period "
                       f"{self.nominal_period_s * 1e3:.4g} ms, {self.gap_time_s:.6g} s in all: excluded from the "
                       f"integral (the balance is carried across each gap unchanged; storage jumps listed)")
        if self.jittered:
            j = self.jitter()
            out.append(f"{self.jittered} of {j['intervals']} interval(s) off the nominal period by more than "
                       f"{100 * JITTER_FRACTION:.0f} % (min {j['min_s'] * 1e3:.4g} ms, max {j['max_s'] * 1e3:.4g} ms,"
                       f" std {j['std_s'] * 1e3:.3g} ms): integrated on the actual stamps")
        return out

    def as_dict(self) -> Dict[str, object]:
        """The counts, gaps, segments and jitter as a JSON-ready dict (times in seconds)."""
        return {"rows": self.rows, "kept": self.kept, "dropped_by_reader": self.dropped_reader,
                "nonfinite": self.nonfinite, "nonfinite_by_quantity": dict(self.nonfinite_by),
                "nonpositive_mass": self.nonpositive_mass, "duplicates_identical": self.dup_identical,
                "duplicates_different": self.dup_different, "out_of_order": self.out_of_order,
                "first_times_s": dict(self.first_times), "nominal_period_s": self.nominal_period_s,
                "gap_factor": self.gap_factor, "gaps": self.n_gaps, "gap_time_s": self.gap_time_s,
                "gap_list": self.gaps, "gap_list_truncated": self.n_gaps > len(self.gaps),
                "segments": self.segments, "jitter": self.jitter(),
                "t_first_s": self.t_first, "t_last_s": self.t_last}


@dataclass
class Piece:
    """Kept consecutive samples of one segment: ``t`` (n,), ``q`` dict of (n, A) arrays."""

    t: np.ndarray
    q: Dict[str, np.ndarray]
    new_segment: bool


class Cleaner:
    """Apply the rules of the module docstring to a stream of :class:`~vicopt.audit.sources.Chunk`."""

    def __init__(self, gap_factor: float = DEFAULT_GAP_FACTOR, period_s: Optional[float] = None):
        if not (np.isfinite(gap_factor) and gap_factor > 1.0):
            raise InputError("--gap-factor", gap_factor, "must be a number > 1")
        if period_s is not None and not (np.isfinite(period_s) and period_s > 0):
            raise InputError("--period", period_s, "must be > 0 s")
        self.q = Quality(gap_factor=float(gap_factor))
        self.period = period_s
        self._last_t: Optional[float] = None
        self._last_row: Optional[np.ndarray] = None
        self._started = False

    # ------------------------------------------------------------------ per chunk
    def _filter(self, ch: Chunk) -> Tuple[np.ndarray, Dict[str, np.ndarray]]:
        Q = self.q
        n = len(ch)
        Q.rows += n
        keep = ~ch.invalid
        Q.dropped_reader += int(ch.invalid.sum())
        fin = np.isfinite(ch.t)
        nf_t = int((keep & ~fin).sum())
        if nf_t:
            Q.nonfinite_by["t"] = Q.nonfinite_by.get("t", 0) + nf_t
        for name in QUANTITIES:
            ok = np.isfinite(ch.q[name]).all(axis=1)
            cnt = int((keep & ~ok).sum())
            if cnt:
                Q.nonfinite_by[name] = Q.nonfinite_by.get(name, 0) + cnt
            fin &= ok
        bad = keep & ~fin
        if bad.any():
            Q.nonfinite += int(bad.sum())
            Q._first("nonfinite", float(ch.t[np.nonzero(bad)[0][0]]))
        keep &= fin
        mpos = (ch.q["m"] > 0).all(axis=1)
        badm = keep & ~mpos
        if badm.any():
            Q.nonpositive_mass += int(badm.sum())
            Q._first("mass", float(ch.t[np.nonzero(badm)[0][0]]))
        keep &= mpos
        t = ch.t[keep]
        q = {k: v[keep] for k, v in ch.q.items()}
        if not len(t):
            return t, q
        # order: keep a sample only if its stamp is after every earlier kept stamp
        last = -np.inf if self._last_t is None else self._last_t
        prev_max = np.maximum.accumulate(np.concatenate(([last], t)))[:-1]
        ordered = t > prev_max
        if not ordered.all():
            rows = np.column_stack([q[k] for k in QUANTITIES])
            dup = t == prev_max
            ooo = t < prev_max
            if ooo.any():
                Q.out_of_order += int(ooo.sum())
                Q._first("out_of_order", float(t[np.nonzero(ooo)[0][0]]))
            if dup.any():
                # compare with the kept row of the same stamp (the latest kept before it)
                kept_idx = np.where(ordered, np.arange(len(t)), -1)
                ref = np.maximum.accumulate(kept_idx)
                di = np.nonzero(dup)[0]
                same = np.zeros(len(di), dtype=bool)
                inside = ref[di] >= 0
                same[inside] = (rows[di[inside]] == rows[ref[di[inside]]]).all(axis=1)
                if (~inside).any() and self._last_row is not None:
                    same[~inside] = (rows[di[~inside]] == self._last_row).all(axis=1)
                nsame = int(same.sum())
                Q.dup_identical += nsame
                Q.dup_different += len(di) - nsame
                if nsame:
                    Q._first("dup_identical", float(t[di[same][0]]))
                if len(di) - nsame:
                    Q._first("dup_different", float(t[di[~same][0]]))
            t = t[ordered]
            q = {k: v[ordered] for k, v in q.items()}
        self._last_t = float(t[-1])
        self._last_row = np.concatenate([q[k][-1] for k in QUANTITIES])
        return t, q

    def _split(self, t: np.ndarray, q: Dict[str, np.ndarray], prev_t: Optional[float]) -> Iterator[Piece]:
        """Pieces of a filtered run of samples, split at gaps; prev_t is the last sample before."""
        Q = self.q
        T = Q.nominal_period_s
        ext = np.concatenate(([prev_t], t)) if prev_t is not None else t
        dt = np.diff(ext)
        limit = Q.gap_factor * T
        gap = dt > limit
        normal = dt[~gap]
        if normal.size:
            Q.dt_min = min(Q.dt_min, float(normal.min()))
            Q.dt_max = max(Q.dt_max, float(normal.max()))
            Q.dt_sum += float(normal.sum())
            Q.dt_sumsq += float((normal * normal).sum())
            Q.dt_count += int(normal.size)
            Q.jittered += int((np.abs(normal / T - 1.0) > JITTER_FRACTION).sum())
        off = 1 if prev_t is not None else 0      # dt[j] is the interval before t[j + 1 - off]
        cuts = np.nonzero(gap)[0] + (1 - off)     # index in t of the first sample after each gap
        for j in np.nonzero(gap)[0]:
            Q.n_gaps += 1
            Q.gap_time_s += float(dt[j])
            if len(Q.gaps) < MAX_LISTED:
                Q.gaps.append({"t_before_s": float(ext[j]), "t_after_s": float(ext[j + 1]),
                               "duration_s": float(dt[j]), "missing_samples": int(round(dt[j] / T)) - 1})
        bounds = [0] + [int(c) for c in cuts] + [len(t)]
        for i in range(len(bounds) - 1):
            a, b = bounds[i], bounds[i + 1]
            if b <= a:
                continue
            new = (not self._started) or (i > 0) or (a == 0 and prev_t is not None and bool(gap[0]))
            if new:
                Q.segments += 1
            self._started = True
            yield Piece(t[a:b], {k: v[a:b] for k, v in q.items()}, new)

    def pieces(self, chunks) -> Iterator[Piece]:
        """Kept samples in segment pieces, in time order."""
        Q = self.q
        held_t: List[np.ndarray] = []
        held_q: List[Dict[str, np.ndarray]] = []
        prev_t: Optional[float] = None
        for ch in chunks:
            t, q = self._filter(ch)
            if not len(t):
                continue
            if np.isnan(Q.t_first):
                Q.t_first = float(t[0])
            Q.t_last = float(t[-1])
            Q.kept += len(t)
            if np.isnan(Q.nominal_period_s):
                held_t.append(t)
                held_q.append(q)
                if sum(len(x) for x in held_t) < NOMINAL_WINDOW + 1 and self.period is None:
                    continue
                t, q = self._release(held_t, held_q)
                held_t, held_q = [], []
            yield from self._split(t, q, prev_t)
            prev_t = float(t[-1])
        if held_t:
            t, q = self._release(held_t, held_q)
            yield from self._split(t, q, prev_t)

    def _release(self, held_t, held_q):
        t = np.concatenate(held_t)
        q = {k: np.concatenate([h[k] for h in held_q]) for k in held_q[0]}
        if self.period is not None:
            self.q.nominal_period_s = float(self.period)
        else:
            dt = np.diff(t[: NOMINAL_WINDOW + 1])
            if not dt.size:
                raise InputError("LOG", f"{len(t)} usable sample(s)", "needs at least 2 samples with finite values")
            self.q.nominal_period_s = float(np.median(dt))
        return t, q
