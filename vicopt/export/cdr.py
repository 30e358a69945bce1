"""Vectorised CDR (XCDR1) decoding of the leading fields of many messages at once, and a
template encoder for messages of one constant layout.

A ROS 2 message in a bag is CDR: a 4-byte encapsulation header (byte 1 = 1 for little endian)
and the body, every primitive aligned to its own size (8 at most) relative to the start of the
body; a string is a uint32 length (NUL included) then its bytes; a sequence is a uint32 count
then its elements (aligned only when there is at least one). The layout of a message therefore
depends on its string lengths and sequence counts, but only through those counts, so one pass
over the type's fields with *arrays* of offsets (one per message) finds every field of every
message of a batch: :class:`BatchDecoder` does that with numpy, driven by the type definitions
of a rosbags typestore (so it follows whatever definition the bag stores, not a fixed one), and
stops after the last wanted field (the rest of the message is never touched).

Wanted fields are named by dotted paths from the top-level type; each must be

- a struct made only of float64 fields (``geometry_msgs/Pose``, ``Twist``, ``Wrench``): returns
  an (n, k) float64 array of its k doubles, in field order;
- a float64 sequence (``std_msgs/Float64MultiArray.data``): returns the counts (n,) and an
  (n, width) array of the first ``width`` values (NaN where a message holds fewer);
- a primitive: returns an (n,) array.

Messages too short for a wanted field, or with a length/count running past their end, are
reported in ``bad`` (their values are NaN / 0) instead of raising, so that the caller can name
them. The result is checked against rosbags' own deserializer in the tests.
"""

from __future__ import annotations

from typing import Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
from rosbags.interfaces import Nodetype

SIZES = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
         "int32": 4, "uint32": 4, "float32": 4, "int64": 8, "uint64": 8, "float64": 8}
DTYPES = {"bool": "u1", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "i2",
          "uint16": "u2", "int32": "i4", "uint32": "u4", "float32": "f4", "int64": "i8",
          "uint64": "u8", "float64": "f8"}


class CdrLayoutError(ValueError):
    """A wanted field that the type definition does not have, or cannot be decoded in bulk."""


def _float_struct_width(store, typename: str) -> Optional[int]:
    """Number of doubles of a struct made only of float64 fields (nested), else None."""
    n = 0
    for _, desc in store.fielddefs[typename][1]:
        if desc[0] == Nodetype.BASE and desc[1][0] == "float64":
            n += 1
        elif desc[0] == Nodetype.NAME:
            w = _float_struct_width(store, desc[1])
            if w is None:
                return None
            n += w
        else:
            return None
    return n


def has_field(store, typename: str, path: str) -> bool:
    """Whether a dotted field path names a field of a message type.

    Parameters
    ----------
    store : rosbags Typestore
        The typestore holding the message definitions.
    typename : str
        Message type, e.g. ``cartesian_control_msgs/msg/VicControllerState``.
    path : str
        Dotted field path, e.g. ``header.stamp``; nested types are followed.

    Returns
    -------
    bool
    """
    fields = store.fielddefs.get(typename)
    head, _, rest = path.partition(".")
    if fields is None:
        return False
    for name, desc in fields[1]:
        if name == head:
            if not rest:
                return True
            return desc[0] == Nodetype.NAME and has_field(store, desc[1], rest)
    return False


class BatchDecoder:
    """Decode the wanted fields of a batch of raw CDR messages of one type.

    Parameters
    ----------
    store : rosbags Typestore
        Holds the definition of ``typename`` and of every type it uses.
    typename : str
        e.g. ``cartesian_control_msgs/msg/VicControllerState``.
    wanted : mapping of dotted path to int
        Paths of the fields to return; the value is the width kept of a float64 sequence
        (ignored for other fields). Paths absent from the definition raise
        :class:`CdrLayoutError`; test :func:`has_field` first for optional ones.
    """

    def __init__(self, store, typename: str, wanted: Mapping[str, int]):
        self.store = store
        self.typename = typename
        self.wanted = dict(wanted)
        for path in self.wanted:
            if not has_field(store, typename, path):
                raise CdrLayoutError(f"{typename} has no field {path!r}")

    # ------------------------------------------------------------------ low level
    def _setup(self, raws: Sequence[bytes]):
        lens = np.fromiter((len(r) for r in raws), dtype=np.int64, count=len(raws))
        self.buf = np.frombuffer(b"".join(raws), dtype=np.uint8)
        starts = np.zeros(len(raws), dtype=np.int64)
        np.cumsum(lens[:-1], out=starts[1:])
        self.body = starts + 4          # body start (alignment origin) of each message
        self.blen = lens - 4            # body length
        self.bad = lens < 4
        self.out: Dict[str, object] = {}
        self._views: Dict[tuple, np.ndarray] = {}

    def _view(self, typ: str, phase: int) -> np.ndarray:
        """The batch buffer as an array of ``typ`` starting at byte ``phase`` (cached)."""
        key = (typ, phase)
        v = self._views.get(key)
        if v is None:
            size = SIZES[typ]
            v = np.frombuffer(self.buf, dtype=self._endian + DTYPES[typ], offset=phase,
                              count=max((len(self.buf) - phase) // size, 0))
            self._views[key] = v
        return v

    def _read(self, idx, o, typ: str, count: int = 1) -> Tuple[np.ndarray, np.ndarray]:
        """``count`` values of ``typ`` at the aligned offset ``o`` of messages ``idx``:
        (len(idx), count) array and the offsets after them. Messages too short get zeros and
        are marked bad."""
        size = SIZES[typ]
        if size > 1:
            o = (o + size - 1) & -size
        nbytes = size * count
        short = o + nbytes > self.blen[idx]
        pos = self.body[idx] + o
        if short.any():
            self.bad[idx[short]] = True
            pos = np.where(short, self.body[idx], pos)
            short_rows = short
        else:
            short_rows = None
        dtype = self._endian + DTYPES[typ]
        n = len(idx)
        if n > 1 and short_rows is None:
            step = int(pos[1] - pos[0])
            if step > 0 and int(pos[-1] - pos[0]) == step * (n - 1) and np.all(np.diff(pos) == step):
                # evenly spaced (messages of one layout): a strided view, no index arrays
                base = np.frombuffer(self.buf, dtype=dtype, offset=int(pos[0]),
                                     count=(len(self.buf) - int(pos[0])) // size)
                view = np.lib.stride_tricks.as_strided(base, shape=(n, count), strides=(step, size),
                                                       writeable=False)
                return np.array(view), o + nbytes
        out = np.zeros((n, count), dtype=dtype)
        phases = pos % size
        for ph in np.unique(phases) if size > 1 else (0,):
            sel = phases == ph if size > 1 else slice(None)
            view = self._view(typ, int(ph))
            first = (pos[sel] - ph) // size
            room = len(view) - count
            safe = np.minimum(first, max(room, 0))
            out[sel] = view[safe[:, None] + np.arange(count)] if count > 1 else view[safe][:, None]
        if short_rows is not None:
            out[short_rows] = 0
        return out, o + nbytes

    # ------------------------------------------------------------------ walk
    def _walk(self, typename: str, idx: np.ndarray, o: np.ndarray, prefix: str, remaining: set) -> np.ndarray:
        for name, desc in self.store.fielddefs[typename][1]:
            if not remaining:
                return o
            path = f"{prefix}{name}"
            if path in remaining:
                o = self._extract(path, desc, idx, o)
                remaining.discard(path)
                continue
            below = any(p.startswith(path + ".") for p in remaining)
            if desc[0] == Nodetype.NAME and below:
                o = self._walk(desc[1], idx, o, path + ".", remaining)
            else:
                o = self._skip(desc, idx, o)
        return o

    def _extract(self, path: str, desc, idx, o):
        kind = desc[0]
        if kind == Nodetype.NAME:
            width = _float_struct_width(self.store, desc[1])
            if width is None:
                raise CdrLayoutError(f"{path}: only structs of float64 fields can be decoded in bulk")
            vals, o = self._read(idx, o, "float64", width)
            self.out[path] = vals
            return o
        if kind == Nodetype.BASE and desc[1][0] in SIZES:
            vals, o = self._read(idx, o, desc[1][0])
            self.out[path] = vals[:, 0]
            return o
        if kind == Nodetype.SEQUENCE and desc[1][0][0] == Nodetype.BASE and desc[1][0][1][0] == "float64":
            width = int(self.wanted[path])
            cnt, o = self._read(idx, o, "uint32")
            cnt = cnt[:, 0].astype(np.int64)
            nonempty = cnt > 0
            o = np.where(nonempty, (o + 7) & -8, o)
            over = o + 8 * cnt > self.blen[idx]
            if over.any():
                self.bad[idx[over]] = True
                cnt = np.where(over, 0, cnt)
            vals = np.full((len(idx), width), np.nan)
            take = np.minimum(cnt, width)
            full = take == width
            if full.any() and width:
                vals[full] = self._read(idx[full], o[full], "float64", width)[0]
            for r in np.nonzero(~full & (take > 0))[0]:
                vals[r, :take[r]] = self._read(idx[r:r + 1], o[r:r + 1], "float64", int(take[r]))[0][0]
            self.out[path] = (cnt, vals)
            return o + 8 * cnt
        raise CdrLayoutError(f"{path}: field type {desc!r} cannot be decoded in bulk")

    def _skip(self, desc, idx, o):
        kind = desc[0]
        if kind == Nodetype.BASE:
            typ = desc[1][0]
            if typ == "string":
                n, o = self._read(idx, o, "uint32")
                n = n[:, 0].astype(np.int64)
                over = o + n > self.blen[idx]
                if over.any():
                    self.bad[idx[over]] = True
                    n = np.where(over, 0, n)
                return o + n
            if typ not in SIZES:
                raise CdrLayoutError(f"field type {typ!r} is not supported")
            size = SIZES[typ]
            return ((o + size - 1) & -size) + size if size > 1 else o + 1
        if kind == Nodetype.NAME:
            for _, sub in self.store.fielddefs[desc[1]][1]:
                o = self._skip(sub, idx, o)
            return o
        if kind == Nodetype.ARRAY:
            sub, length = desc[1]
            for _ in range(length):
                o = self._skip(sub, idx, o)
            return o
        # sequence
        sub = desc[1][0]
        cnt, o = self._read(idx, o, "uint32")
        cnt = cnt[:, 0].astype(np.int64)
        if sub[0] == Nodetype.BASE and sub[1][0] in SIZES:
            size = SIZES[sub[1][0]]
            if size > 1:
                o = np.where(cnt > 0, (o + size - 1) & -size, o)
            o = o + size * cnt
            over = o > self.blen[idx]
            if over.any():
                self.bad[idx[over]] = True
            return o
        # sequence of strings or structs: element by element, masked by count
        limit = int(cnt.max()) if len(cnt) else 0
        too_many = cnt > np.maximum(self.blen[idx] // 4, 0)   # every element takes >= 1 byte; guard loops
        if too_many.any():
            self.bad[idx[too_many]] = True
            cnt = np.where(too_many, 0, cnt)
            limit = int(cnt.max()) if len(cnt) else 0
        o = o.copy()
        for i in range(limit):
            sel = cnt > i
            o[sel] = self._skip(sub, idx[sel], o[sel])
        return o

    # ------------------------------------------------------------------ entry point
    def decode(self, raws: Sequence[bytes]) -> Tuple[Dict[str, object], np.ndarray]:
        """Decode a batch.

        Returns
        -------
        fields : dict
            By wanted path (see the class docstring).
        bad : ndarray of bool (n,)
            Messages that are truncated or inconsistent (their fields are not to be trusted).
        """
        n = len(raws)
        self._setup(raws)
        if n == 0:
            return {}, self.bad
        idx = np.arange(n)
        if len(self.buf):
            little = self.buf[np.clip(self.body - 3, 0, len(self.buf) - 1)]
        else:
            little = np.ones(n, np.uint8)
        if np.all(little == 1) or np.all(little == 0):
            self._endian = "<" if little[0] == 1 else ">"
            self._walk(self.typename, idx, np.zeros(n, dtype=np.int64), "", set(self.wanted))
            out, bad = self.out, self.bad.copy()
        else:  # mixed endianness in one batch: decode each part on its own
            out, bad = {}, np.zeros(n, dtype=bool)
            parts = [np.nonzero(little == v)[0] for v in (0, 1)]
            parts.append(np.nonzero((little != 0) & (little != 1))[0])
            results = []
            for part in parts[:2]:
                if len(part):
                    sub_out, sub_bad = self.decode([raws[i] for i in part])
                    results.append((part, sub_out, sub_bad))
                    bad[part] = sub_bad
            bad[parts[2]] = True
            for path in self.wanted:
                first = results[0][1][path]
                if isinstance(first, tuple):
                    cnt = np.zeros(n, dtype=np.int64)
                    vals = np.full((n, first[1].shape[1]), np.nan)
                    for part, sub_out, _ in results:
                        cnt[part], vals[part] = sub_out[path]
                    out[path] = (cnt, vals)
                else:
                    vals = np.full((n,) + first.shape[1:], np.nan)
                    for part, sub_out, _ in results:
                        vals[part] = sub_out[path]
                    out[path] = vals
        self.buf = None
        return out, bad


# ---------------------------------------------------------------------- template encoder
class TemplateEncoder:
    """Serialise many messages that share one layout (same string lengths and sequence counts):
    one template serialised by rosbags, then the wanted fields overwritten in bulk.

    ``offsets`` of every wanted field are found by :class:`BatchDecoder`'s walk over the template,
    so the encoder and the decoder agree by construction; the tests compare its bytes with
    rosbags' serializer message by message.
    """

    def __init__(self, store, typename: str, template_msg, wanted: Mapping[str, int]):
        self.template = np.frombuffer(store.serialize_cdr(template_msg, typename), dtype=np.uint8).copy()
        if self.template[1] != 1:
            raise CdrLayoutError("template must be little-endian CDR")
        self.offsets: Dict[str, Tuple[int, str, int]] = {}
        dec = _OffsetFinder(store, typename, wanted)
        self.offsets = dec.find(self.template.tobytes())

    def encode(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """(n, L) uint8: row i is the serialised message i (``columns`` by wanted path; arrays of
        shape (n,) or (n, k) with k the template's count of that field)."""
        n = len(next(iter(columns.values())))
        out = np.tile(self.template, (n, 1))
        for path, vals in columns.items():
            off, typ, count = self.offsets[path]
            v = np.ascontiguousarray(np.asarray(vals).reshape(n, count), dtype="<" + DTYPES[typ])
            out[:, off:off + SIZES[typ] * count] = v.view(np.uint8).reshape(n, -1)
        return out


class _OffsetFinder(BatchDecoder):
    """The byte offset (from the start of the message), type and count of each wanted field."""

    def find(self, raw: bytes) -> Dict[str, Tuple[int, str, int]]:
        self._found: Dict[str, Tuple[int, str, int]] = {}
        self._setup([raw])
        self._endian = "<"
        self._walk(self.typename, np.arange(1), np.zeros(1, dtype=np.int64), "", set(self.wanted))
        if self.bad[0]:
            raise CdrLayoutError("template message is inconsistent")
        return self._found

    def _extract(self, path, desc, idx, o):
        kind = desc[0]
        if kind == Nodetype.NAME:
            width = _float_struct_width(self.store, desc[1])
            if width is None:
                raise CdrLayoutError(f"{path}: only structs of float64 fields are supported")
            o = (o + 7) & -8
            self._found[path] = (int(o[0]) + 4, "float64", width)
            return o + 8 * width
        if kind == Nodetype.BASE and desc[1][0] in SIZES:
            typ = desc[1][0]
            size = SIZES[typ]
            o = (o + size - 1) & -size if size > 1 else o
            self._found[path] = (int(o[0]) + 4, typ, 1)
            return o + size
        if kind == Nodetype.SEQUENCE and desc[1][0][0] == Nodetype.BASE and desc[1][0][1][0] == "float64":
            cnt, o = self._read(idx, o, "uint32")
            c = int(cnt[0, 0])
            if c:
                o = (o + 7) & -8
            self._found[path] = (int(o[0]) + 4, "float64", c)
            return o + 8 * c
        raise CdrLayoutError(f"{path}: field type {desc!r} is not supported")


def stamps_split(ns: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """builtin_interfaces/Time (sec int32, nanosec uint32) of integer nanoseconds."""
    ns = np.asarray(ns, dtype=np.int64)
    return ns // 1_000_000_000, ns % 1_000_000_000


