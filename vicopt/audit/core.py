"""The energy bookkeeping of a recorded run, streaming: storage, supplied energy, balance,
the intervals where the balance fell, and the checker's verdict on the applied K, D.

Per audited axis, at the kept samples t_n of each gap-free segment (:mod:`vicopt.audit.clean`):

- storage V (paper (3) V1, (10) V2, (28) V4), the port variable r = edot + (b/m) e (paper (20);
  b = 0, alpha m, d) and the balance B = int r f - (V - V(0)), all with the functions of
  :mod:`vicopt.storage` that ``vicopt simulate`` uses (trapezoidal rule on the actual stamps);
- the damping rate of V4 is the central difference (d_{n+1} - d_{n-1}) / (t_{n+1} - t_{n-1}),
  with the segment held constant outside its ends, i.e. (d_1 - d_0) / (2 (t_1 - t_0)) at the
  first sample and the mirror at the last: on a uniform grid exactly
  :func:`vicopt.conditions.held_rate`, the rate simulate uses;
- across a gap nothing is integrated: the balance (and the supplied energy) are carried
  unchanged, and the storage jump V(after) - V(before) is reported with the gap;
- the total is the sum over the audited axes (simulate's ``storage_balance_min`` is the minimum of
  that sum over x, y, z).

The dissipation inequality of a passive port must hold over *every* interval, not only from the
start: V(t_b) - V(t_a) <= int_{t_a}^{t_b} r f. A violation is an interval where the balance fell:
from a running maximum of B at t_a, B stays below it until t_b (recovery, or the end of the
log); its size is the largest fall, B(t_a) - min B, at the time of that minimum. An interval
counts when its size exceeds ``rtol`` V_max (:data:`vicopt.storage.BALANCE_RTOL`, the allowance
simulate uses for the integration and zero-order-hold error). The balance *holds* when no
interval of the total counts; this implies simulate's criterion B_min >= -rtol V_max, which is
reported too.

Memory: every stage keeps O(1) samples of state (a two-sample tail for the differences, the
carried balance) and bounded summaries (min/max envelopes of fixed size for the plots, at most
:data:`MAX_INTERVALS` intervals); the checker sees windows of :data:`CHECK_WINDOW` samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from .. import storage as stg
from ..conditions import check
from ..profile import AxisProfile, Profile

STORAGES = ("v1", "v2", "v4")
#: Intervals kept per series (the largest ones; the count of all is reported).
MAX_INTERVALS = 2000
#: Samples per checker window (2 samples of overlap between windows, so that every interior
#: sample of a segment is checked exactly once with its own neighbours).
CHECK_WINDOW = 65536
#: Buckets of the min/max envelopes drawn in the plots.
ENVELOPE_BUCKETS = 2000


# ---------------------------------------------------------------------- envelopes
class Envelope:
    """Min/max envelope of a streamed series in at most 2 x ``buckets`` buckets."""

    def __init__(self, buckets: int = ENVELOPE_BUCKETS):
        self.nmax = buckets
        self.w = 1
        self.t: List[float] = []
        self.lo: List[float] = []
        self.hi: List[float] = []
        self._cnt = 0

    def add(self, t: np.ndarray, y: np.ndarray) -> None:
        """Append samples ``t`` [s] and ``y`` (arrays of one length) to the envelope, halving its resolution
        whenever it holds more than 2 x ``buckets`` buckets."""
        i = 0
        n = len(y)
        if self._cnt and n:  # fill the open bucket
            take = min(self.w - self._cnt, n)
            self.lo[-1] = min(self.lo[-1], float(np.min(y[:take])))
            self.hi[-1] = max(self.hi[-1], float(np.max(y[:take])))
            self._cnt = (self._cnt + take) % self.w
            i = take
        rest = n - i
        full = rest // self.w
        if full:
            blk = y[i:i + full * self.w].reshape(full, self.w)
            self.t.extend(t[i:i + full * self.w:self.w].tolist())
            self.lo.extend(blk.min(axis=1).tolist())
            self.hi.extend(blk.max(axis=1).tolist())
            i += full * self.w
        if i < n:
            self.t.append(float(t[i]))
            self.lo.append(float(np.min(y[i:])))
            self.hi.append(float(np.max(y[i:])))
            self._cnt = n - i
        while len(self.t) > 2 * self.nmax:
            self._halve()

    def _halve(self) -> None:
        m = len(self.t) // 2 * 2
        tail = (self.t[m:], self.lo[m:], self.hi[m:])
        lo = np.minimum(self.lo[0:m:2], self.lo[1:m:2])
        hi = np.maximum(self.hi[0:m:2], self.hi[1:m:2])
        self.t = self.t[0:m:2] + tail[0]
        self.lo = lo.tolist() + tail[1]
        self.hi = hi.tolist() + tail[2]
        # the open bucket merged with its left neighbour when m < len: keep counts honest
        self.w *= 2
        self._cnt = 0

    def arrays(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, lo, hi): bucket start times [s] and the min and max of the series in each bucket, arrays of one
        length."""
        return np.array(self.t), np.array(self.lo), np.array(self.hi)


# ---------------------------------------------------------------------- intervals
@dataclass
class Interval:
    t_start_s: float
    t_end_s: Optional[float]
    t_worst_s: float
    size_j: float

    def as_dict(self, scale: float) -> Dict[str, object]:
        """The interval as a JSON-ready dict; ``size_relative`` is ``size_j / scale`` (``scale``: the storage's max
        V [J]; None when it is 0)."""
        return {"t_start_s": self.t_start_s, "t_end_s": self.t_end_s, "t_worst_s": self.t_worst_s,
                "size_j": self.size_j, "size_relative": self.size_j / scale if scale > 0 else None,
                "recovered": self.t_end_s is not None}


class Drawdowns:
    """Falls of a streamed series below its running maximum (see the module docstring)."""

    def __init__(self):
        self.peak = -np.inf
        self.peak_t = float("nan")
        self.open: Optional[Interval] = None
        self.items: List[Interval] = []
        self.count = 0
        self.worst = 0.0
        self.worst_item: Optional[Interval] = None

    def _record(self, it: Interval, thr: float) -> None:
        if it.size_j > self.worst:
            self.worst = it.size_j
            self.worst_item = it
        if it.size_j > thr:
            self.count += 1
            self.items.append(it)
            if len(self.items) > 2 * MAX_INTERVALS:
                self.items.sort(key=lambda x: -x.size_j)
                del self.items[MAX_INTERVALS:]

    def feed(self, t: np.ndarray, B: np.ndarray, thr: float) -> None:
        """Advance over the next samples of the series.

        Parameters
        ----------
        t : ndarray, shape (n,)
            Sample times [s], continuing the previous call's.
        B : ndarray, shape (n,)
            The balance B [J] at those times.
        thr : float
            Size [J] above which an interval is kept (rtol times the storage's max V so far).
        """
        n = len(B)
        if not n:
            return
        P = np.maximum.accumulate(np.concatenate(([self.peak], B)))   # P[i]: running max before B[i]
        top = B >= P[1:]                                               # at a (new or equal) maximum
        change = np.nonzero(top[1:] != top[:-1])[0] + 1
        starts = np.concatenate(([0], change))
        ends = np.concatenate((change, [n]))
        low = ~top[starts]
        ls, le = starts[low], ends[low]
        sizes = P[ls] - np.minimum.reduceat(B, starts)[low] if len(ls) else np.zeros(0)

        def make(j: int) -> Interval:
            s0, e0 = int(ls[j]), int(le[j])
            tp = float(t[s0 - 1]) if s0 > 0 else self.peak_t
            return Interval(tp, float(t[e0]) if e0 < n else None, float(t[s0 + int(np.argmin(B[s0:e0]))]),
                            float(sizes[j]))

        j0 = 0
        if self.open is not None:
            if len(ls) and ls[0] == 0:                 # the open interval goes on
                if sizes[0] > self.open.size_j:
                    self.open.size_j = float(sizes[0])
                    self.open.t_worst_s = float(t[int(np.argmin(B[:le[0]]))])
                j0 = 1
                if le[0] < n:
                    self._close(float(t[le[0]]), thr)
            else:
                self._close(float(t[0]), thr)
        if len(ls) > j0:
            last_open = le[-1] == n
            stop = len(ls) - 1 if last_open else len(ls)
            if stop > j0:
                sub = sizes[j0:stop]
                jmax = j0 + int(np.argmax(sub))
                for j in (j0 + np.nonzero(sub > thr)[0]).tolist():
                    self._record(make(j), thr)
                if thr >= sizes[jmax] > self.worst:   # below threshold: only the worst is remembered
                    self._record(make(jmax), thr)
            if last_open and (len(ls) - 1) >= j0:
                self.open = make(len(ls) - 1)
        if top[-1]:
            self.peak, self.peak_t = float(B[-1]), float(t[-1])
        elif len(ls) and ls[-1] > 0:
            self.peak, self.peak_t = float(P[ls[-1]]), float(t[ls[-1] - 1])

    def _close(self, t_end: float, thr: float) -> None:
        if self.open is not None:
            self.open.t_end_s = t_end
            self._record(self.open, thr)
            self.open = None

    def finish(self, thr_final: float) -> Tuple[List[Interval], int, float, Optional[Interval]]:
        """Close an interval still open at the end of the log and return ``(intervals, count, worst,
        worst_interval)``: the at most ``MAX_INTERVALS`` intervals larger than ``thr_final`` [J] in time order,
        how many there were, the largest fall [J] and its interval (None if the balance never fell)."""
        if self.open is not None:
            self._record(self.open, thr_final)
            self.open = None
        kept = sorted((i for i in self.items if i.size_j > thr_final), key=lambda x: x.t_start_s)
        count = sum(1 for i in self.items if i.size_j > thr_final) + max(self.count - len(self.items), 0)
        return kept[:MAX_INTERVALS], count, self.worst, self.worst_item


# ---------------------------------------------------------------------- per-sample damping rate
@dataclass
class Block:
    """Finalised samples of one segment: t (n,), q (n, A) arrays, ddot (n, A); ``first`` when
    the block starts a segment."""

    t: np.ndarray
    q: Dict[str, np.ndarray]
    ddot: np.ndarray
    first: bool


class Rates:
    """Damping rate at every sample of a streamed segment (module docstring), emitting blocks."""

    def __init__(self):
        self.left: Optional[Tuple[float, np.ndarray]] = None    # last emitted sample (t, d)
        self.pend_t = np.zeros(0)
        self.pend_q: Optional[Dict[str, np.ndarray]] = None
        self.seg_first = True

    def push(self, t: np.ndarray, q: Dict[str, np.ndarray], new_segment: bool) -> List[Block]:
        """Add the next samples of a segment and return the blocks now final.

        Each block carries the damping rate ddot [N/m] by central differences on the actual stamps;
        the last sample is held back until its right neighbour arrives.

        Parameters
        ----------
        t : ndarray, shape (n,)
            Sample times [s].
        q : dict of str to ndarray, shape (n, A)
            ``e``, ``edot``, ``f``, ``k``, ``d``, ``m`` per audited axis.
        new_segment : bool
            The samples start a new segment (after a gap): the current one is ended first.

        Returns
        -------
        list of Block
        """
        out = []
        if new_segment:
            out += self.end_segment()
        if self.pend_q is not None and len(self.pend_t):
            t = np.concatenate((self.pend_t, t))
            q = {k: np.concatenate((self.pend_q[k], v)) for k, v in q.items()}
        if len(t) < 2:
            self.pend_t, self.pend_q = t, q
            return out
        d = q["d"]
        n = len(t) - 1                                    # emit samples 0 .. n-1
        dd = np.empty((n,) + d.shape[1:])
        if n > 1:
            dd[1:] = (d[2:] - d[:-2]) / (t[2:] - t[:-2])[:, None]
        if self.left is None:
            dd[0] = (d[1] - d[0]) / (2.0 * (t[1] - t[0]))
        else:
            tl, dl = self.left
            dd[0] = (d[1] - dl) / (t[1] - tl)
        out.append(Block(t[:n], {k: v[:n] for k, v in q.items()}, dd, self.seg_first))
        self.seg_first = False
        self.left = (float(t[n - 1]), d[n - 1].copy())
        self.pend_t, self.pend_q = t[n:], {k: v[n:] for k, v in q.items()}
        return out

    def end_segment(self) -> List[Block]:
        """Emit the samples held back at the end of a segment (its last rate one-sided, the segment held constant
        beyond its end) and start a new segment."""
        out = []
        if self.pend_q is not None and len(self.pend_t):
            t, q = self.pend_t, self.pend_q
            if self.left is None:
                dd = np.zeros_like(q["d"])
            else:
                tl, dl = self.left
                dd = ((q["d"][0] - dl) / (2.0 * (t[0] - tl)))[None, :]
            out.append(Block(t, q, dd, self.seg_first))
        self.left = None
        self.pend_t, self.pend_q = np.zeros(0), None
        self.seg_first = True
        return out


# ---------------------------------------------------------------------- one storage function
class StorageTrack:
    """V, supplied energy and balance of one storage function, per axis and in total."""

    def __init__(self, storage: str, axes: Sequence[str], alpha: Optional[float], rtol: float):
        self.storage = storage
        self.axes = tuple(axes)
        self.alpha = alpha
        self.rtol = rtol
        A = len(self.axes)
        self.carry: Optional[Dict[str, np.ndarray]] = None   # last sample: t, r, f, V, B, W (per axis)
        self.B = np.zeros(A)
        self.W = np.zeros(A)
        self.series = ["total"] + list(self.axes)
        S = len(self.series)
        self.vmax = np.full(S, -np.inf)
        self.bmin = np.full(S, np.inf)
        self.bmin_t = np.full(S, np.nan)
        self.v_first: Optional[np.ndarray] = None
        self.last: Optional[Dict[str, np.ndarray]] = None
        self.draw = [Drawdowns() for _ in range(S)]
        self.env_B = Envelope()
        self.env_V = Envelope()
        self.env_Bax = [Envelope() for _ in self.axes]
        self.env_Vax = [Envelope() for _ in self.axes]
        self.gap_jumps: List[float] = []

    def _values(self, blk: Block) -> Tuple[np.ndarray, np.ndarray]:
        q = blk.q
        e, ed, k, d, m = q["e"], q["edot"], q["k"], q["d"], q["m"]
        if self.storage == "v4":
            V = stg.v4(e, ed, k, d, m, blk.ddot)
            b = d
        elif self.storage == "v2":
            V = stg.v2(e, ed, k, d, m, self.alpha)
            b = self.alpha * m
        else:
            V = stg.v1(e, ed, k, m)
            b = 0.0
        return V, stg.port_variable(e, ed, b, m)

    def consume(self, blk: Block) -> None:
        """Integrate one block: storage V [J], port variable r [m/s] and balance B = int r f - (V - V(0)) [J] per
        axis and in total, carried across blocks (across a gap only the storage jump is recorded)."""
        V, r = self._values(blk)
        f = blk.q["f"]
        t = blk.t
        A = len(self.axes)
        if self.v_first is None:
            self.v_first = V[0].copy()
        if blk.first or self.carry is None:
            if self.carry is not None:
                self.gap_jumps.append(float(V[0].sum() - self.carry["V"].sum()))
            B0, W0 = self.B.copy(), self.W.copy()
            loc = np.column_stack([stg.storage_balance(t, r[:, a], f[:, a], V[:, a]) for a in range(A)])
            Vref = V[0]
        else:
            c = self.carry
            tt = np.concatenate(([c["t"]], t))
            loc = np.column_stack([
                stg.storage_balance(tt, np.concatenate(([c["r"][a]], r[:, a])), np.concatenate(([c["f"][a]], f[:, a])),
                                    np.concatenate(([c["V"][a]], V[:, a])))[1:] for a in range(A)])
            B0, W0 = self.B.copy(), self.W.copy()
            Vref = c["V"]
        B = B0 + loc
        W = W0 + loc + (V - Vref)
        self.B, self.W = B[-1].copy(), W[-1].copy()
        self.carry = {"t": float(t[-1]), "r": r[-1].copy(), "f": f[-1].copy(), "V": V[-1].copy()}
        self.last = {"V": V[-1].copy(), "B": B[-1].copy(), "W": W[-1].copy()}
        Bt = B.sum(axis=1)
        Vt = V.sum(axis=1)
        cols_B = [Bt] + [B[:, a] for a in range(A)]
        cols_V = [Vt] + [V[:, a] for a in range(A)]
        for s, (bs, vs) in enumerate(zip(cols_B, cols_V, strict=True)):
            self.vmax[s] = max(self.vmax[s], float(vs.max()))
            i = int(np.argmin(bs))
            if bs[i] < self.bmin[s]:
                self.bmin[s] = float(bs[i])
                self.bmin_t[s] = float(t[i])
            self.draw[s].feed(t, bs, self.rtol * max(self.vmax[s], 0.0))
        self.env_B.add(t, Bt)
        self.env_V.add(t, Vt)
        for a in range(A):
            self.env_Bax[a].add(t, B[:, a])
            self.env_Vax[a].add(t, V[:, a])

    def result(self) -> Dict[str, object]:
        """The JSON-ready balance of this storage: per series (total and each axis) max, initial and final V,
        supplied energy, min and final balance [J], the intervals where it fell beyond rtol max V, and ``holds``."""
        out: Dict[str, object] = {"storage": self.storage, "alpha": self.alpha if self.storage == "v2" else None}
        per = {}
        for s, name in enumerate(self.series):
            vmax = float(self.vmax[s]) if np.isfinite(self.vmax[s]) else 0.0
            scale = max(vmax, 0.0)
            thr = self.rtol * scale
            items, count, worst, worst_item = self.draw[s].finish(thr)
            if self.last is None:
                v_fin = b_fin = w_fin = 0.0
            elif name == "total":
                v_fin, b_fin, w_fin = (float(self.last[k].sum()) for k in ("V", "B", "W"))
            else:
                a = s - 1
                v_fin, b_fin, w_fin = (float(self.last[k][a]) for k in ("V", "B", "W"))
            bmin = float(self.bmin[s]) if np.isfinite(self.bmin[s]) else 0.0
            per[name] = {
                "storage_max": vmax,
                "storage_initial": float(self.v_first.sum() if name == "total" else self.v_first[s - 1])
                if self.v_first is not None else 0.0,
                "storage_final": v_fin,
                "supplied_energy_j": w_fin,
                "storage_balance_min": bmin,
                "storage_balance_min_t_s": float(self.bmin_t[s]),
                "storage_balance_final": b_fin,
                "storage_balance_relative_min": bmin / scale if scale > 0 else 0.0,
                "storage_balance_ok": bool(bmin >= -thr),
                "tolerance_j": thr,
                "worst_fall_j": float(worst),
                "worst_fall_relative": float(worst / scale) if scale > 0 else (0.0 if worst == 0 else float("inf")),
                "worst_fall": worst_item.as_dict(scale) if worst_item is not None else None,
                "intervals_count": int(count),
                "intervals": [i.as_dict(scale) for i in items],
                "intervals_truncated": count > len(items),
                "holds": bool(count == 0),
            }
        out["total"] = per.pop("total")
        out["per_axis"] = per
        out["holds"] = out["total"]["holds"]
        out["gap_storage_jumps_j"] = self.gap_jumps[:200]
        return out


# ---------------------------------------------------------------------- checker on windows
class CheckerWindows:
    """The checker (:func:`vicopt.conditions.check`) of the applied k, d on windows of each
    segment, on the nominal period (the controller's cycle), merged per axis and condition.

    The checker's scale floor (1e-6 of the largest scale on the axis) is taken per window.
    """

    def __init__(self, storages: Sequence[str], axes: Sequence[str], alpha: Optional[float], period_s: float):
        self.storages = tuple(storages)
        self.axes = tuple(axes)
        self.alpha = alpha
        self.dt = period_s
        self.buf: List[Tuple[np.ndarray, Dict[str, np.ndarray]]] = []
        self.nbuf = 0
        self.rows: Dict[Tuple[str, str, str], Dict[str, object]] = {}
        self.windows = 0
        self.mass_varies: Dict[str, Tuple[float, float]] = {}
        self.unchecked = 0

    def push(self, blk: Block) -> None:
        """Add a block of applied k, d, m; every ``CHECK_WINDOW`` samples the checker runs on a window (two samples
        overlap between windows, so every interior sample gets its central differences)."""
        if blk.first:
            self.end_segment()
        self.buf.append((blk.t, {k: blk.q[k] for k in ("k", "d", "m")}))
        self.nbuf += len(blk.t)
        while self.nbuf >= CHECK_WINDOW:
            t, q = self._take(CHECK_WINDOW)
            self._check(t, q)
            keep = 2
            self.buf = [(t[-keep:], {k: v[-keep:] for k, v in q.items()})] + self.buf
            self.nbuf += keep

    def _take(self, n: int):
        t = np.concatenate([b[0] for b in self.buf])
        q = {k: np.concatenate([b[1][k] for b in self.buf]) for k in ("k", "d", "m")}
        self.buf = [(t[n:], {k: v[n:] for k, v in q.items()})] if len(t) > n else []
        self.nbuf = len(t) - n if len(t) > n else 0
        return t[:n], {k: v[:n] for k, v in q.items()}

    def end_segment(self) -> None:
        """Check what is buffered of the current segment (fewer than three samples: counted as not checked) and
        empty the buffer."""
        if self.nbuf:
            t, q = self._take(self.nbuf)
            if len(t) >= 3:
                self._check(t, q)
            else:
                self.unchecked += len(t)
        self.buf, self.nbuf = [], 0

    def _check(self, t: np.ndarray, q: Dict[str, np.ndarray]) -> None:
        self.windows += 1
        axes = {}
        for i, a in enumerate(self.axes):
            m = q["m"][:, i]
            lo, hi = float(m.min()), float(m.max())
            if hi - lo > 1e-12 * max(abs(hi), 1.0):
                p = self.mass_varies.get(a, (lo, hi))
                self.mass_varies[a] = (min(p[0], lo), max(p[1], hi))
            axes[a] = AxisProfile(k=q["k"][:, i].copy(), d=q["d"][:, i].copy(), mass=float(np.median(m)))
        prof = Profile(t=np.arange(len(t)) * self.dt, axes=axes)
        for s in self.storages:
            cert = check(prof, s, alpha=self.alpha if s == "v2" else None)
            for mg in cert.margins:
                key = (s, mg.axis, mg.condition)
                j = mg.index_min
                cur = self.rows.get(key)
                rel = mg.min_relative
                if cur is None:
                    cur = {"storage": s, "axis": mg.axis, "condition": mg.condition, "formula": mg.formula,
                           "min_margin": mg.min_margin, "min_relative": rel, "t_min_s": float(t[1 + j]),
                           "violations": 0, "holds": True}
                    self.rows[key] = cur
                elif rel < cur["min_relative"]:
                    cur.update(min_margin=mg.min_margin, min_relative=rel, t_min_s=float(t[1 + j]))
                cur["violations"] += mg.n_violations
                cur["holds"] = cur["holds"] and mg.holds

    def result(self) -> Dict[str, object]:
        """The checker's verdict merged over the windows: per storage, per axis and condition the minimum margin,
        where it occurs and the violation count, with ``holds``."""
        self.end_segment()
        out = {}
        for s in self.storages:
            rows = [r for (st, _, _), r in self.rows.items() if st == s]
            out[s] = {"holds": bool(rows) and all(r["holds"] for r in rows), "rows": rows,
                      "checked": bool(rows)}
        return {"by_storage": out, "windows": self.windows, "window_samples": CHECK_WINDOW,
                "period_s": self.dt, "samples_not_checked": self.unchecked,
                "mass_varies": {a: list(v) for a, v in self.mass_varies.items()}}


# ---------------------------------------------------------------------- whole pipeline
@dataclass
class Audit:
    """The streamed audit of one log: feed :class:`~vicopt.audit.clean.Piece` s, then ``result``."""

    storages: Sequence[str]
    axes: Sequence[str]
    alpha: Optional[float]
    rtol: float
    period_s: float
    tracks: List[StorageTrack] = field(init=False)
    rates: Rates = field(init=False)
    env_k: List[Envelope] = field(init=False)
    env_d: List[Envelope] = field(init=False)

    def __post_init__(self):
        self.tracks = [StorageTrack(s, self.axes, self.alpha, self.rtol) for s in self.storages]
        self.rates = Rates()
        self.checker = CheckerWindows(self.storages, self.axes, self.alpha, self.period_s)
        self.env_k = [Envelope() for _ in self.axes]
        self.env_d = [Envelope() for _ in self.axes]
        self.segment_starts: List[float] = []

    def _blocks(self, blocks: Iterable[Block]) -> None:
        for blk in blocks:
            if blk.first:
                self.segment_starts.append(float(blk.t[0]))
            for tr in self.tracks:
                tr.consume(blk)
            self.checker.push(blk)
            for i in range(len(self.axes)):
                self.env_k[i].add(blk.t, blk.q["k"][:, i])
                self.env_d[i].add(blk.t, blk.q["d"][:, i])

    def feed(self, t: np.ndarray, q: Dict[str, np.ndarray], new_segment: bool) -> None:
        """Advance over the next kept samples.

        Parameters
        ----------
        t : ndarray, shape (n,)
            Sample times [s].
        q : dict of str to ndarray, shape (n, A)
            ``e`` [m], ``edot`` [m/s], ``f`` [N], ``k`` [N/m], ``d`` [N s/m], ``m`` [kg] per audited
            axis.
        new_segment : bool
            The samples are the first after a gap.
        """
        self._blocks(self.rates.push(t, q, new_segment))

    def finish(self) -> None:
        """Flush the last segment's held-back samples into every track and the checker."""
        self._blocks(self.rates.end_segment())

    def result(self) -> Dict[str, object]:
        """``{"storages": ..., "checker": ...}``: :meth:`StorageTrack.result` per storage and
        :meth:`CheckerWindows.result`."""
        return {"storages": {tr.storage: tr.result() for tr in self.tracks}, "checker": self.checker.result()}
