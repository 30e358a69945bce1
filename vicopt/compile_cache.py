"""A private, verified cache of compiled C libraries (the simulator's step, the designer's replay).

:func:`cached_library` compiles a C source with the system C compiler into a shared library under
``$VICOPT_CACHE_DIR`` (default ``~/.cache/vicopt``, else ``$TMPDIR/vicopt-cache-<uid>``; the file
name is a hash of the source and the compile command) and loads it with ctypes. The cache is
private (:func:`private_dir`: created 0700, owned by the user, writable by nobody else, else not
used) and every library is verified before it is loaded (:func:`load_verified`: its SHA-256 and
size against the record written when it was built), so a library planted by someone else is
never run and a corrupted one (truncated, emptied) is rebuilt with one line on stderr instead of
crashing the process. Concurrent processes stage their own uniquely named copies and rename them
into place (:func:`_install`). Moved here unchanged from :mod:`vicopt.sim.compiled` (which
re-exports these names), with the compile flags and the fallback's name as parameters.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import List, Optional, Tuple


def cache_dir() -> Path:
    """Directory of compiled step libraries (``$VICOPT_CACHE_DIR``, else ``~/.cache/vicopt``)."""
    env = os.environ.get("VICOPT_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "vicopt"


def _cache_candidates() -> List[Path]:
    """Where the cache may live, in order: ``$VICOPT_CACHE_DIR`` alone when it is set; else
    ``~/.cache/vicopt``, then ``$TMPDIR/vicopt-cache-<uid>`` (private to the user)."""
    if os.environ.get("VICOPT_CACHE_DIR"):
        return [cache_dir()]
    return [cache_dir(), Path(tempfile.gettempdir()) / f"vicopt-cache-{os.getuid()}"]


def _note(text: str) -> None:
    """One line on stderr about the cache (never a traceback)."""
    print(f"vicopt: {text}", file=sys.stderr)


def private_dir(path: Path) -> Tuple[Optional[Path], str]:
    """``path`` as a private cache directory, or (None, why not).

    Created with mode 0700 when missing. An existing directory is used only when it belongs to
    the current user and neither its group nor others may write to it; the same holds for a
    symbolic link in its place. Nothing is loaded from, or written to, a directory that fails.
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError as exc:
        return None, f"cannot be created ({exc.strerror or exc})"
    uid = os.getuid()
    try:
        lst = os.lstat(path)
        st = os.stat(path)
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror or exc})"
    if stat.S_ISLNK(lst.st_mode) and lst.st_uid != uid:
        return None, f"is a symbolic link owned by uid {lst.st_uid}"
    if not stat.S_ISDIR(st.st_mode):
        return None, "is not a directory"
    if st.st_uid != uid:
        return None, f"belongs to uid {st.st_uid}, not to this user (uid {uid})"
    if st.st_mode & 0o022:
        return None, f"is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
    if not os.access(path, os.W_OK | os.X_OK):
        return None, "is not writable"
    return path, ""


def _read_verified(fd: int, expect: Optional[str]) -> Tuple[bool, str]:
    """Check an open library file: a regular file of this user, not group/other-writable, whose
    SHA-256 and size equal the record ``expect`` ("<sha256> <size>") written at build time."""
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        return False, "not a regular file"
    if st.st_uid != os.getuid():
        return False, f"owned by uid {st.st_uid}"
    if st.st_mode & 0o022:
        return False, "writable by group or others"
    if expect is None:
        return False, "no build record"
    h = hashlib.sha256()
    size = 0
    while True:
        block = os.read(fd, 1 << 20)
        if not block:
            break
        h.update(block)
        size += len(block)
    if f"{h.hexdigest()} {size}" != expect.strip():
        return False, f"content does not match its build record ({size} bytes)"
    return True, ""


def _record_of(path: Path) -> Optional[str]:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o022 or st.st_size > 200:
            return None
        return os.read(fd, 200).decode("ascii", "replace")
    finally:
        os.close(fd)


def load_verified(lib_path: Path) -> Tuple[Optional[ctypes.CDLL], str]:
    """Load ``lib_path`` (and return (library, "")) only if it passes :func:`_read_verified`
    against its ``.sha256`` record; else (None, why). The path loaded must still be the file
    checked (same device and inode; only this user can replace it, the directory is private)."""
    record = _record_of(lib_path.with_suffix(".sha256"))
    try:
        fd = os.open(lib_path, os.O_RDONLY | os.O_NOFOLLOW)
    except FileNotFoundError:
        return None, "missing"
    except OSError as exc:
        return None, f"cannot be opened ({exc.strerror or exc})"
    try:
        ok, why = _read_verified(fd, record)
        if not ok:
            return None, why
        a, b = os.fstat(fd), os.stat(lib_path)
        if (a.st_dev, a.st_ino) != (b.st_dev, b.st_ino):
            return None, "replaced while being verified"
        try:
            return ctypes.CDLL(str(lib_path)), ""
        except OSError as exc:
            return None, f"cannot be loaded ({str(exc).splitlines()[0] if str(exc) else exc})"
    finally:
        os.close(fd)


def _install(lib_bytes: bytes, out: Path) -> None:
    """Put a library and its build record into the (private) cache directory, each by rename.

    Concurrent processes (sweep workers) may build the same library at once: each stages its own
    uniquely named copies, so readers only ever see complete files; a reader that sees a library
    and a record of different builds finds a mismatch and builds again."""
    record = f"{hashlib.sha256(lib_bytes).hexdigest()} {len(lib_bytes)}\n".encode()
    for data, dest in ((lib_bytes, out), (record, out.with_suffix(".sha256"))):
        fd, staged = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".part", dir=out.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.chmod(staged, 0o600)
            os.replace(staged, dest)
        finally:
            if os.path.exists(staged):
                os.unlink(staged)


def _compiler() -> Optional[str]:
    for name in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def cached_library(src: bytes, stem: str = "vic_sim", flags: Optional[List[str]] = None,
                   fallback: str = "CasADi's evaluator") -> Tuple[Optional[ctypes.CDLL], Optional[Path]]:
    """Compile the C source ``src`` into a shared library in the private cache, or reuse a
    verified earlier build; return (library, path) or (None, None) when there is no compiler,
    no private cache directory or the build fails (the caller falls back to ``fallback``, the
    evaluator named in the notes on stderr).

    The file name is a hash of the source and the compile command. A cached library is loaded
    only after :func:`load_verified`; one that fails (truncated, emptied, replaced, no record)
    is rebuilt, and one line on stderr says so.

    Parameters
    ----------
    src : bytes
        The C source.
    stem : str
        Start of the library's file name (``<stem>_<hash>.so``).
    flags : list of str, optional
        Compiler flags (default ``-O2 -shared -fPIC``); part of the hash.
    fallback : str
        What the caller uses instead, named in the notes on stderr.
    """
    cc = _compiler()
    if cc is None:
        return None, None
    flags = ["-O2", "-shared", "-fPIC"] if flags is None else list(flags)
    key = hashlib.sha256(src + b"\0" + " ".join([cc, *flags]).encode()).hexdigest()[:16]
    base, reasons = None, []
    for cand in _cache_candidates():
        d, why = private_dir(cand)
        if d is not None:
            base = d
            break
        reasons.append(f"{cand} {why}")
    if base is None:
        _note("no private compile cache (" + "; ".join(reasons) + f"); using {fallback}")
        return None, None
    for old in base.glob(f".{stem}_*.part"):  # staged copies of builds killed mid-install
        with contextlib.suppress(OSError):
            if time.time() - old.stat().st_mtime > 600:
                old.unlink()
    out = base / f"{stem}_{key}.so"
    lib, why = load_verified(out)
    if lib is not None:
        return lib, out
    existed = why != "missing"
    with tempfile.TemporaryDirectory(prefix="vicopt-cg-") as tmp:
        src_path = Path(tmp) / f"{stem}.c"
        src_path.write_bytes(src)
        lib_tmp = Path(tmp) / "lib.so"
        cmd = [cc, *flags, "-o", str(lib_tmp), str(src_path), "-lm"]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.TimeoutExpired):
            return None, None
        if proc.returncode != 0:
            return None, None
        try:
            _install(lib_tmp.read_bytes(), out)
        except OSError as exc:
            _note(f"compile cache {base} cannot be written ({exc.strerror or exc}); using {fallback}")
            return None, None
    lib, why2 = load_verified(out)
    if existed:
        _note(f"compiled step {out.name} in {base} failed verification ({why}); rebuilt"
              + ("" if lib is not None else f", but the rebuild fails too ({why2}); using {fallback}"))
    elif lib is None:
        _note(f"compiled step {out.name} cannot be loaded ({why2}); using {fallback}")
    return (lib, out) if lib is not None else (None, None)
