"""Readers of recorded runs: a CSV log, or a rosbag2 of ``VicControllerState`` (sqlite3 or mcap).

Both yield the same thing, in chunks (never the whole log at once): :class:`Chunk`, the sample
times and, per audited axis A, the port variables of paper (2) and the impedance applied:

=========  ============================================================  =================
column     meaning                                                       unit (rotation)
=========  ============================================================  =================
``t``      time of the sample, from the log's first stamp                 s
``e_A``    desired minus actual position (orientation error on rx/ry/rz)  m (rad)
``edot_A`` desired minus actual velocity                                  m/s (rad/s)
``f_A``    force of the robot on the environment (minus the measured      N (N m)
           external wrench on the robot), so that int edot f dt is the
           energy supplied to the robot through the port (paper (14))
``k_A``    stiffness (diagonal of K)                                      N/m (N m/rad)
``d_A``    damping (diagonal of D)                                        N s/m (N m s/rad)
``m_A``    inertia (diagonal of M)                                        kg (kg m^2)
=========  ============================================================  =================

With this sign the impedance is M edd + D edot + K e = f per axis (paper (2)). The bag reader
forms these columns from the message fields (docs/audit.md has the conventions: frames, the
orientation error log(R_d R^T), rendered before desired impedance). Rows the reader cannot use
(a matrix of the wrong length, a zero stamp) are flagged in ``Chunk.invalid`` with a reason and
counted in the reader's ``notes``; the cleaning of times, gaps and non-finite values is
:mod:`vicopt.audit.clean`'s.
"""

from __future__ import annotations

import csv
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import InputError
from ..profile import AXIS_ORDER

#: Rows read and decoded at a time (bounds memory: about 3 kB per bag message).
CHUNK = 8192
QUANTITIES = ("e", "edot", "f", "k", "d", "m")
ROTATIONS = ("rx", "ry", "rz")


@dataclass
class Chunk:
    """Consecutive samples of a log, as read (not yet cleaned).

    Attributes
    ----------
    t : ndarray (n,)
        Sample time [s] since the log's first stamp.
    q : dict of str to ndarray (n, A)
        ``e``, ``edot``, ``f``, ``k``, ``d``, ``m`` per audited axis (columns in ``axes`` order).
    invalid : ndarray of bool (n,)
        Rows the reader could not form (reason counted in the reader's notes).
    index : ndarray of int (n,)
        Position of each row in the log (0-based message or data-row number).
    """

    t: np.ndarray
    q: Dict[str, np.ndarray]
    invalid: np.ndarray
    index: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


@dataclass
class SourceInfo:
    """What a reader found: format, topic, counts and one-line notes for the report."""

    path: str
    format: str
    axes: Tuple[str, ...]
    topic: Optional[str] = None
    msgtype: Optional[str] = None
    storage: Optional[str] = None
    t0_ns: Optional[int] = None
    stamps: str = "log column t"
    ignored_topics: List[str] = field(default_factory=list)
    impedance_source: Counter = field(default_factory=Counter)
    counts: Counter = field(default_factory=Counter)
    notes: List[str] = field(default_factory=list)
    offdiag_max: Dict[str, float] = field(default_factory=dict)
    messages: int = 0


def parse_axes(text: Optional[str]) -> Optional[Tuple[str, ...]]:
    """Axes of ``--axes`` (comma-separated among x, y, z, rx, ry, rz); None when not given (a CSV
    log then audits the axes it has columns for, a bag x, y, z)."""
    if text is None:
        return None
    names = tuple(a.strip() for a in text.split(",") if a.strip())
    if not names:
        raise InputError("--axes", text, "names no axis")
    for a in names:
        if a not in AXIS_ORDER:
            raise InputError("--axes", a, f"unknown axis (axes are {', '.join(AXIS_ORDER)})")
    if len(set(names)) != len(names):
        raise InputError("--axes", text, "names an axis twice")
    return tuple(a for a in AXIS_ORDER if a in names)


# ---------------------------------------------------------------------- CSV
class CsvSource:
    """A CSV log: header row, then one row per control cycle (see the module table).

    Empty cells and ``nan`` are non-finite values (the row is dropped by the cleaner and
    reported); a cell that is not a number, or a row with the wrong number of cells, is bad
    input (:class:`~vicopt.errors.InputError` naming the line and column).
    """

    def __init__(self, path: Path, axes: Optional[Sequence[str]]):
        self.path = Path(path)
        try:
            self._fh = open(self.path, newline="", encoding="utf-8")
            self._reader = csv.reader(self._fh)
            header = next(self._reader, None)
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            raise InputError("LOG", str(path), f"cannot be read as CSV ({type(exc).__name__}: {exc})") from None
        if header is None:
            raise InputError("LOG", str(path), "is empty (no header row)")
        self.header = [h.strip() for h in header]
        if len(set(self.header)) != len(self.header):
            dup = sorted({h for h in self.header if self.header.count(h) > 1})
            raise InputError("LOG header", ",".join(dup), "repeats a column")
        if axes is None:
            axes = tuple(a for a in AXIS_ORDER if any(f"{q}_{a}" in self.header for q in QUANTITIES))
            if not axes:
                raise InputError("LOG header", ",".join(self.header[:8]), "has no e_A/edot_A/f_A/k_A/d_A/m_A columns")
        self.axes = tuple(axes)
        self.info = SourceInfo(path=str(path), format="csv", axes=self.axes)
        need = ["t"] + [f"{q}_{a}" for a in self.axes for q in QUANTITIES]
        missing = [c for c in need if c not in self.header]
        if missing:
            raise InputError("LOG header", ",".join(missing), f"missing column(s) for axes {','.join(self.axes)}")
        self.cols = [self.header.index(c) for c in need]
        extra = [h for h in self.header if h not in need]
        if extra:
            self.info.notes.append(f"CSV columns not used: {', '.join(extra[:12])}{' ...' if len(extra) > 12 else ''}")
        self.info.impedance_source["log columns k, d, m"] = 0

    def close(self) -> None:
        """Close the CSV file."""
        self._fh.close()

    def chunks(self) -> Iterator[Chunk]:
        """Yield the log as :class:`Chunk` s of at most ``CHUNK`` data rows (rows that do not parse are marked
        invalid, blank lines skipped)."""
        width = len(self.header)
        line = 1
        row_no = 0
        try:
            while True:
                rows: List[List[str]] = []
                for row in self._reader:
                    line += 1
                    if not row or (len(row) == 1 and not row[0].strip()):
                        continue  # blank line
                    if len(row) != width:
                        raise InputError(f"LOG line {line}", len(row), f"has {len(row)} cells, the header has {width}")
                    rows.append(row)
                    if len(rows) == CHUNK:
                        break
                if not rows:
                    break
                chunk = self._convert(rows, line - len(rows) + 1, row_no)
                row_no += len(rows)
                self.info.messages += len(rows)
                self.info.impedance_source["log columns k, d, m"] += len(rows)
                yield chunk
        except csv.Error as exc:
            raise InputError(f"LOG line {line}", str(self.path), f"is not valid CSV ({exc})") from None
        finally:
            self._fh.close()

    def _convert(self, rows, first_line: int, row_no: int) -> Chunk:
        arr = np.array(rows, dtype=str)[:, self.cols]
        arr = np.char.strip(arr)
        arr[arr == ""] = "nan"
        try:
            vals = arr.astype(np.float64)
        except ValueError:
            for i, r in enumerate(arr):
                for j, cell in enumerate(r):
                    try:
                        float(cell)
                    except ValueError:
                        col = self.header[self.cols[j]]
                        raise InputError(f"LOG line {first_line + i} column {col}", str(cell),
                                         "is not a number") from None
            raise  # pragma: no cover - astype and float() agree
        n, A = len(rows), len(self.axes)
        q = {}
        for iq, name in enumerate(QUANTITIES):
            q[name] = np.ascontiguousarray(vals[:, 1 + iq + len(QUANTITIES) * np.arange(A)])
        return Chunk(t=vals[:, 0], q=q, invalid=np.zeros(n, dtype=bool),
                     index=row_no + np.arange(n))


# ---------------------------------------------------------------------- rosbag2
def quat_rotvec_error(q_des: np.ndarray, q_act: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] of R_d R^T, shape (n, 3), quaternions (x, y, z, w) of shape (n, 4).

    The axis-angle of the rotation that takes the actual orientation to the desired one,
    expressed in the base frame, angle in [0, pi] (the orientation error of
    cartesian_vic_controller's impedance rule, Eigen::AngleAxisd of R_d R^T). Quaternions are
    normalised first.
    """
    qd = q_des / np.linalg.norm(q_des, axis=1, keepdims=True)
    qa = q_act / np.linalg.norm(q_act, axis=1, keepdims=True)
    # q_err = q_d * conj(q_a)   (Hamilton product, (x, y, z, w))
    xd, yd, zd, wd = qd.T
    xa, ya, za, wa = (-qa[:, 0], -qa[:, 1], -qa[:, 2], qa[:, 3])
    w = wd * wa - xd * xa - yd * ya - zd * za
    x = wd * xa + xd * wa + yd * za - zd * ya
    y = wd * ya - xd * za + yd * wa + zd * xa
    z = wd * za + xd * ya - yd * xa + zd * wa
    v = np.column_stack([x, y, z])
    sign = np.where(w < 0.0, -1.0, 1.0)          # shortest rotation: w >= 0
    v *= sign[:, None]
    w = w * sign
    s = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(s, w)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(s > 1e-12, angle / np.where(s > 0, s, 1.0), 2.0 / np.where(w > 0, w, 1.0))
    return v * scale[:, None]


#: Fields the audit needs (dotted paths in VicControllerState) and the optional ones.
REQUIRED = ("header.stamp.sec", "header.stamp.nanosec", "desired_pose", "desired_velocity", "pose", "velocity",
            "wrench", "desired_inertia.data", "desired_damping.data", "desired_stiffness.data")
OPTIONAL = ("rendered_inertia.data", "rendered_damping.data", "rendered_stiffness.data")
MATRICES = (("m", "inertia"), ("d", "damping"), ("k", "stiffness"))


@dataclass(frozen=True)
class _Conn:
    """A topic of a bag read without rosbags' reader (same attributes the audit uses)."""

    topic: str
    msgtype: str


def _bag_error(path, exc) -> InputError:
    text = " ".join(str(exc).split()) or type(exc).__name__
    if len(text) > 160:
        text = text[:157] + "..."
    return InputError("LOG", str(path), f"is not a readable rosbag2 ({type(exc).__name__}: {text})")


class BagSource:
    """The ``VicControllerState`` messages of one topic of a rosbag2 directory.

    The topic is ``topic`` when given, else the only topic of that message type (other topics are
    listed in the report and ignored). Message definitions come from the bag (rosbags builds its
    typestore from them; vicopt's own definitions are the fallback for a bag that stores none),
    so any version of the message that has the fields the audit needs is read.
    """

    def __init__(self, path: Path, axes: Sequence[str], topic: Optional[str] = None):
        from ..export.cdr import BatchDecoder, has_field
        from ..export.msgs import VIC_CONTROLLER_STATE

        self.path = Path(path)
        self.axes = ("x", "y", "z") if axes is None else tuple(axes)
        self.info = SourceInfo(path=str(path), format="rosbag2", axes=self.axes)
        self.reader = None
        self._sqlite_files: Optional[List[Path]] = None
        meta = self._metadata()
        if meta is not None and str(meta.get("storage_identifier")) == "sqlite3" \
                and not (meta.get("compression_format") or ""):
            conns, store = self._open_sqlite(meta)
        else:
            conns, store = self._open_rosbags()
        self.info.storage = str(meta.get("storage_identifier")) if meta is not None else None
        topics = sorted({c.topic for c in conns})
        if topic is not None:
            chosen = [c for c in conns if c.topic == topic]
            if not chosen:
                self.close()
                raise InputError("--topic", topic, f"not in the bag (topics: {', '.join(topics) or 'none'})")
        else:
            chosen = [c for c in conns if c.msgtype == VIC_CONTROLLER_STATE]
            if not chosen:
                self.close()
                listing = ", ".join(f"{c.topic} [{c.msgtype}]" for c in conns) or "none"
                raise InputError("LOG", str(path), f"has no {VIC_CONTROLLER_STATE} topic (topics: {listing})")
            if len({c.topic for c in chosen}) > 1:
                self.close()
                raise InputError("--topic", None, "the bag has several VicControllerState topics "
                                 f"({', '.join(sorted({c.topic for c in chosen}))}); choose one")
        types = {c.msgtype for c in chosen}
        if len(types) > 1:
            self.close()
            raise InputError("--topic", chosen[0].topic, f"carries several message types ({', '.join(sorted(types))})")
        self.msgtype = types.pop()
        self.conns = chosen
        self.info.topic = chosen[0].topic
        self.info.msgtype = self.msgtype
        self.info.ignored_topics = [f"{c.topic} [{c.msgtype}]" for c in conns if c not in chosen]
        missing = [p for p in REQUIRED if not has_field(store, self.msgtype, p)]
        if missing:
            self.close()
            raise InputError("--topic", self.info.topic,
                             f"message type {self.msgtype} lacks field(s) {', '.join(missing)}")
        self.optional = [p for p in OPTIONAL if has_field(store, self.msgtype, p)]
        wanted = {p: 36 for p in REQUIRED + tuple(self.optional)}
        self.decoder = BatchDecoder(store, self.msgtype, wanted)
        self.idx = [AXIS_ORDER.index(a) for a in self.axes]
        self._t0: Optional[int] = None
        self._use_log_time = False

    def _metadata(self) -> Optional[dict]:
        """metadata.yaml's ``rosbag2_bagfile_information``, None when unreadable (rosbags' reader
        then gives the error)."""
        try:
            import yaml

            meta = yaml.safe_load((self.path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
            return meta if isinstance(meta, dict) else None
        except Exception:
            return None

    def _open_rosbags(self):
        """Connections and typestore through rosbags' AnyReader (mcap, compressed bags)."""
        from rosbags.highlevel import AnyReader

        from ..export.msgs import make_typestore

        try:
            self.reader = AnyReader([self.path], default_typestore=make_typestore())
            self.reader.open()
        except InputError:
            raise
        except Exception as exc:  # rosbags, sqlite3, yaml and OS errors: one line
            raise _bag_error(self.path, exc) from None
        return list(self.reader.connections), self.reader.typestore

    def _open_sqlite(self, meta: dict):
        """Topics and message definitions straight from the sqlite3 files of an uncompressed bag.

        rosbags' reader counts every topic's messages when it opens a bag (a scan of the whole
        messages table, about 1 s for a 10-minute log); the audit needs only the topics and the
        definitions. Types are built from the bag's stored definitions as rosbags' AnyReader
        does (vicopt's own when the bag stores none).
        """
        import sqlite3

        from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

        from ..export.msgs import make_typestore

        try:
            files = [self.path / Path(str(p)).name for p in meta["relative_file_paths"]]
        except Exception as exc:
            raise _bag_error(self.path, exc) from None
        missing = [str(f.name) for f in files if not f.is_file()]
        if missing or not files:
            raise InputError("LOG", str(self.path),
                             f"is missing its database file(s) {', '.join(missing) or '(none listed)'}")
        conns, seen, defs = [], set(), {}
        try:
            for f in files:
                con = sqlite3.connect(f"file:{f}?mode=ro", uri=True)
                try:
                    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
                    if not {"messages", "topics"} <= tables:
                        raise InputError("LOG", str(self.path), f"database {f.name} lacks the messages/topics tables")
                    for name, typ in con.execute("SELECT name, type FROM topics ORDER BY id"):
                        if name not in seen:
                            seen.add(name)
                            conns.append(_Conn(name, typ))
                    if "message_definitions" in tables:
                        for typ, enc, text in con.execute(
                                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"):
                            if text:
                                defs[typ] = (enc, text)
                finally:
                    con.close()
            if defs:
                typs = {}
                sep = "=" * 80 + "\n"
                for typ, (enc, text) in defs.items():
                    if enc == "ros2msg":
                        typs.update(get_types_from_msg(text, typ))
                    elif text.startswith(f"{sep}IDL: "):
                        for part in text.split(sep)[1:]:
                            typs.update(get_types_from_idl(part.split("\n", 1)[1]))
                    else:
                        typs.update(get_types_from_idl(text))
                store = get_typestore(Stores.EMPTY)
                store.register(typs)
            else:
                store = make_typestore()
        except InputError:
            raise
        except Exception as exc:  # sqlite3 and type-parsing errors: one line
            raise _bag_error(self.path, exc) from None
        self._sqlite_files = files
        return conns, store

    def close(self) -> None:
        """Close the bag reader (again is a no-op)."""
        if self.reader is None:
            return
        try:
            self.reader.close()
        except Exception:  # pragma: no cover
            pass
        self.reader = None

    def _sqlite_batches(self) -> Iterator[Tuple[List[bytes], np.ndarray]]:
        """(raws, receive times) of the topic straight from the sqlite3 files of an uncompressed
        bag, CHUNK rows at a time (the rosbag2 schema: messages(topic_id, timestamp, data) and
        topics(id, name)), in the files' order and by receive time as rosbags reads them. About
        twice as fast as rosbags' row-by-row generator; the reader still parsed the metadata
        and the message definitions."""
        import sqlite3

        for path in self._sqlite_files or []:
            con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
            try:
                cur = con.execute("SELECT timestamp, data FROM messages WHERE topic_id IN "
                                  "(SELECT id FROM topics WHERE name = ?) ORDER BY timestamp, id",
                                  (self.info.topic,))
                while True:
                    rows = cur.fetchmany(CHUNK)
                    if not rows:
                        break
                    yield [r[1] for r in rows], np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
            finally:
                con.close()

    def chunks(self) -> Iterator[Chunk]:
        """Yield the topic's messages as :class:`Chunk` s of at most ``CHUNK`` messages, decoded in batches
        (straight from the sqlite3 files of an uncompressed bag, else through rosbags)."""
        if self._sqlite_files:
            n_done = 0
            try:
                batches = self._sqlite_batches()
                while True:
                    try:
                        item = next(batches, None)
                    except Exception as exc:
                        raise _bag_error(self.path, exc) from None
                    if item is None:
                        break
                    raws, logt = item
                    chunk = self._convert(raws, logt, n_done)
                    n_done += len(raws)
                    self.info.messages = n_done
                    yield chunk
            finally:
                self.close()
            return
        raws: List[bytes] = []
        logt: List[int] = []
        n_done = 0
        try:
            it = self.reader.messages(connections=self.conns)
            while True:
                try:
                    for _, ts, raw in it:
                        raws.append(raw)
                        logt.append(ts)
                        if len(raws) == CHUNK:
                            break
                except InputError:
                    raise
                except Exception as exc:
                    raise _bag_error(self.path, exc) from None
                if not raws:
                    break
                chunk = self._convert(raws, np.array(logt, dtype=np.int64), n_done)
                n_done += len(raws)
                self.info.messages = n_done
                raws, logt = [], []
                yield chunk
        finally:
            self.close()

    def _convert(self, raws: List[bytes], logt: np.ndarray, first: int) -> Chunk:
        out, bad = self.decoder.decode(raws)
        n = len(raws)
        if bad.any():
            i = int(np.nonzero(bad)[0][0])
            raise InputError("LOG", f"{self.info.topic} message {first + i}",
                             "is truncated or corrupt (its CDR fields run past its end)")
        stamp = out["header.stamp.sec"].astype(np.int64) * 1_000_000_000 + out["header.stamp.nanosec"].astype(np.int64)
        if self._t0 is None:
            if stamp[0] == 0:
                self._use_log_time = True
                self.info.stamps = "bag receive time (the first message has a zero header stamp)"
                self.info.notes.append("header stamps are zero: the bag's receive times are used as sample times")
            else:
                self.info.stamps = "header.stamp"
            self._t0 = int(logt[0] if self._use_log_time else stamp[0])
            self.info.t0_ns = self._t0
        invalid = np.zeros(n, dtype=bool)
        if self._use_log_time:
            ns = logt
        else:
            ns = stamp
            zero = stamp == 0
            if zero.any():
                invalid |= zero
                self.info.counts["zero header stamp"] += int(zero.sum())
        t = (ns - self._t0).astype(np.float64) * 1e-9

        dp, dv = out["desired_pose"], out["desired_velocity"]
        p, v, w = out["pose"], out["velocity"], out["wrench"]
        e6 = np.empty((n, 6))
        e6[:, 0:3] = dp[:, 0:3] - p[:, 0:3]
        if any(a in ROTATIONS for a in self.axes):
            e6[:, 3:6] = quat_rotvec_error(dp[:, 3:7], p[:, 3:7])
            qn = np.abs(np.linalg.norm(p[:, 3:7], axis=1) - 1.0) > 1e-3
            qn |= np.abs(np.linalg.norm(dp[:, 3:7], axis=1) - 1.0) > 1e-3
            qn &= np.isfinite(p[:, 3:7]).all(axis=1) & np.isfinite(dp[:, 3:7]).all(axis=1)
            if qn.any():
                invalid |= qn
                self.info.counts["quaternion not of unit norm (|norm - 1| > 1e-3)"] += int(qn.sum())
        else:
            e6[:, 3:6] = 0.0
        ed6 = dv - v
        f6 = -w
        q = {"e": e6[:, self.idx], "edot": ed6[:, self.idx], "f": f6[:, self.idx]}
        diag = 7 * np.array(self.idx)
        for key, name in MATRICES:
            cnt_d, vals_d = out[f"desired_{name}.data"]
            use = vals_d
            src_rendered = np.zeros(n, dtype=bool)
            rpath = f"rendered_{name}.data"
            if rpath in out:
                cnt_r, vals_r = out[rpath]
                src_rendered = cnt_r == 36
                odd = (cnt_r != 36) & (cnt_r != 0)
                if odd.any():
                    self.info.counts[f"rendered_{name} neither empty nor 36 values (desired used)"] += int(odd.sum())
                use = np.where(src_rendered[:, None], vals_r, vals_d)
            bad_d = (~src_rendered) & (cnt_d != 36)
            if bad_d.any():
                invalid |= bad_d
                self.info.counts[f"desired_{name} without 36 values (and no rendered_{name})"] += int(bad_d.sum())
            nr = int(src_rendered.sum())
            self.info.impedance_source[f"{name}: rendered"] += nr
            self.info.impedance_source[f"{name}: desired"] += n - nr - int(bad_d.sum())
            q[key] = use[:, diag]
            ok = ~bad_d
            if ok.any():
                mats = use[ok].reshape(-1, 6, 6)
                dg = np.abs(np.diagonal(mats, axis1=1, axis2=2))
                off = np.abs(mats * (1.0 - np.eye(6))).max(axis=(1, 2))
                top = dg.max(axis=1)
                with np.errstate(invalid="ignore", divide="ignore"):
                    rel = np.where(top > 0, off / np.where(top > 0, top, 1.0), np.where(off > 0, np.inf, 0.0))
                rel = rel[~np.isnan(rel)]
                if rel.size:
                    self.info.offdiag_max[name] = max(self.info.offdiag_max.get(name, 0.0), float(rel.max()))
        for key in q:
            q[key] = np.ascontiguousarray(q[key])
        return Chunk(t=t, q=q, invalid=invalid, index=first + np.arange(n))


def open_source(path: str | Path, axes: Optional[Sequence[str]], topic: Optional[str] = None):
    """Open a recorded run for reading.

    Parameters
    ----------
    path : str or Path
        A CSV log (a file) or a rosbag2 directory.
    axes : sequence of str, optional
        Axes to audit; default x, y, z.
    topic : str, optional
        Topic of a bag (default: the only topic of the controller-state type); refused for a CSV.

    Returns
    -------
    CsvSource or BagSource

    Raises
    ------
    InputError
        The path does not exist, is a bag's storage file rather than its directory, or ``topic``
        is given for a CSV.
    """
    p = Path(path)
    if not p.exists():
        raise InputError("LOG", str(path), "does not exist")
    if p.is_dir():
        return BagSource(p, axes, topic)
    if topic is not None:
        raise InputError("--topic", topic, "only applies to a rosbag2 log (LOG is a file)")
    with open(p, "rb") as fh:
        head = fh.read(16)
    if head.startswith(b"SQLite format 3") or head.startswith(b"\x89MCAP"):
        raise InputError("LOG", str(path), "is a bag storage file; pass the rosbag2 directory that holds it")
    return CsvSource(p, axes)

