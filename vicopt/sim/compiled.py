"""Run the closed-loop step as compiled C: CasADi code generation, gcc, ctypes.

The step Function of :func:`vicopt.sim.robot.build_step` and a chunked form of it (CasADi
``mapaccum``: ``CHUNK`` control periods in one C call, a loop in the generated code) are written
to one C file, compiled with the system C compiler into a shared library cached under
``$VICOPT_CACHE_DIR`` (default ``~/.cache/vicopt``, else ``$TMPDIR/vicopt-cache-<uid>``; the file
name is a hash of the source, so a changed model recompiles and an unchanged one loads at once)
and called through ctypes with pointers to preallocated NumPy rows: no conversion and no
allocation per step.

The cache is private (:func:`private_dir`: created 0700, owned by the user, writable by nobody
else, else not used) and every library is verified before it is loaded (:func:`load_verified`:
its SHA-256 and size against the record written when it was built), so a library planted by
someone else is never run and a corrupted one (truncated, emptied) is rebuilt with one line on
stderr instead of crashing the process.

Without a working compiler the same Functions are evaluated by CasADi's virtual machine
(``backend = "casadi"``), which gives the same numbers, only slower.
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

import numpy as np

from .robot import INPUT, OUTPUT, PARAM, STATE

#: Control periods per chunk call.
CHUNK = 250

_INT = ctypes.c_longlong  # casadi_int of the generated code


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


def _chunk_function(step):
    """mapaccum over CHUNK periods; the parameters and dt ride along in the accumulated state."""
    import casadi as ca

    nx, npar = STATE.size, PARAM.size
    # an MX step (held impedance: a loop over the sub-steps) stays a call; SX would inline it
    sym = ca.MX if step.is_a("MXFunction") else ca.SX
    xp = sym.sym("xp", nx + npar + 1)
    u = sym.sym("u", INPUT.size)
    x_next, y = step(xp[0:nx], u, xp[nx:nx + npar], xp[nx + npar])
    aug = ca.Function("vic_aug", [xp, u], [ca.vertcat(x_next, xp[nx:]), y])
    return aug.mapaccum("vic_chunk", CHUNK)


def cached_library(src: bytes, stem: str = "vic_sim") -> Tuple[Optional[ctypes.CDLL], Optional[Path]]:
    """Compile the C source ``src`` into a shared library in the private cache, or reuse a
    verified earlier build; return (library, path) or (None, None) when there is no compiler,
    no private cache directory or the build fails (the caller falls back to CasADi).

    The file name is a hash of the source and the compile command. A cached library is loaded
    only after :func:`load_verified`; one that fails (truncated, emptied, replaced, no record)
    is rebuilt, and one line on stderr says so.
    """
    cc = _compiler()
    if cc is None:
        return None, None
    flags = ["-O2", "-shared", "-fPIC"]
    key = hashlib.sha256(src + b"\0" + " ".join([cc, *flags]).encode()).hexdigest()[:16]
    base, reasons = None, []
    for cand in _cache_candidates():
        d, why = private_dir(cand)
        if d is not None:
            base = d
            break
        reasons.append(f"{cand} {why}")
    if base is None:
        _note("no private compile cache (" + "; ".join(reasons) + "); using CasADi's evaluator")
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
            _note(f"compile cache {base} cannot be written ({exc.strerror or exc}); using CasADi's evaluator")
            return None, None
    lib, why2 = load_verified(out)
    if existed:
        _note(f"compiled step {out.name} in {base} failed verification ({why}); rebuilt"
              + ("" if lib is not None else f", but the rebuild fails too ({why2}); using CasADi's evaluator"))
    elif lib is None:
        _note(f"compiled step {out.name} cannot be loaded ({why2}); using CasADi's evaluator")
    return (lib, out) if lib is not None else (None, None)


def _build_library(step, chunk) -> Tuple[Optional[ctypes.CDLL], Optional[Path]]:
    import casadi as ca

    with tempfile.TemporaryDirectory(prefix="vicopt-cg-") as tmp:
        cg = ca.CodeGenerator("vic_sim.c", {"with_header": False})
        cg.add(step)
        cg.add(chunk)
        src = Path(cg.generate(tmp + os.sep)).read_bytes()
    return cached_library(src)


class _CFunction:
    """One generated C function with its work arrays."""

    def __init__(self, lib, name: str):
        self.fn = getattr(lib, name)
        self.fn.restype = ctypes.c_int
        self.fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
        work = getattr(lib, name + "_work")
        sz = [_INT() for _ in range(4)]
        work(*[ctypes.byref(s) for s in sz])
        n_arg, n_res, n_iw, n_w = (int(s.value) for s in sz)
        # pointer arrays hold plain addresses (c_void_p): setting an entry costs ~0.1 us
        self.arg = (ctypes.c_void_p * max(n_arg, 1))()
        self.res = (ctypes.c_void_p * max(n_res, 1))()
        self._iw = np.zeros(max(n_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(n_w, 1))
        self._call_args = (ctypes.addressof(self.arg), ctypes.addressof(self.res),
                           self._iw.ctypes.data, self._w.ctypes.data, 0)

    def __call__(self) -> None:
        if self.fn(*self._call_args) != 0:
            raise RuntimeError("generated step function failed")


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


class CompiledStep:
    """The step, callable per control period and per chunk.

    Parameters
    ----------
    step : casadi.Function
        From :func:`vicopt.sim.robot.build_step`.
    compile : bool
        Try C code generation (else CasADi's virtual machine).

    Attributes
    ----------
    backend : str
        ``"c"`` (generated, compiled, ctypes) or ``"casadi"``.
    library : Path or None
    """

    def __init__(self, step, compile: bool = True):
        self.step = step
        self.chunk = _chunk_function(step)
        lib, self.library = _build_library(step, self.chunk) if compile else (None, None)
        self.backend = "c" if lib is not None else "casadi"
        if self.backend == "c":
            self._lib = lib
            self._step = _CFunction(lib, "vic_step")
            self._chunk = _CFunction(lib, "vic_chunk")
        self._xp = np.zeros(STATE.size + PARAM.size + 1)
        self._xp_out = np.zeros((CHUNK, STATE.size + PARAM.size + 1))
        self._y_out = np.zeros((CHUNK, OUTPUT.size))
        self._u = np.zeros((CHUNK, INPUT.size))

    # ------------------------------------------------------------ whole profile, chunked
    def run(self, x0: np.ndarray, params: np.ndarray, dt: float, U: np.ndarray, X: np.ndarray,
            Y: np.ndarray) -> None:
        """Run len(U) control periods from x0 in compiled chunks of ``CHUNK`` periods.

        Parameters
        ----------
        x0 : ndarray, shape (STATE.size,)
            State at t_0 (joint positions [rad], velocities [rad/s], needle state).
        params : ndarray, shape (PARAM.size,)
            The scenario's parameter vector.
        dt : float
            Control period [s].
        U : ndarray, shape (N, INPUT.size)
            Inputs per period: reference and the held impedance k_n [N/m], d_n [N s/m].
        X : ndarray, shape (N + 1, STATE.size)
            Filled with the states at t_0 .. t_N.
        Y : ndarray, shape (N, OUTPUT.size)
            Filled with the outputs of each period (evaluated at t_n).
        """
        n_total = len(U)
        nx = STATE.size
        X[0] = x0
        self._xp[:nx] = x0
        self._xp[nx:nx + PARAM.size] = params
        self._xp[-1] = dt
        n = 0
        while n < n_total:
            m = min(CHUNK, n_total - n)
            self._u[:m] = U[n:n + m]
            self._u[m:] = U[n + m - 1]
            if self.backend == "c":
                f = self._chunk
                f.arg[0], f.arg[1] = _ptr(self._xp), _ptr(self._u)
                f.res[0], f.res[1] = _ptr(self._xp_out), _ptr(self._y_out)
                f()
            else:
                xp, y = self.chunk(self._xp, self._u.T)
                self._xp_out[:] = np.asarray(xp).T
                self._y_out[:] = np.asarray(y).T
            X[n + 1:n + m + 1] = self._xp_out[:m, :nx]
            Y[n:n + m] = self._y_out[:m]
            self._xp[:] = self._xp_out[m - 1]
            n += m

    # ------------------------------------------------------------ one period at a time
    def bind(self, X: np.ndarray, U: np.ndarray, Y: np.ndarray, params: np.ndarray, dt: np.ndarray):
        """Prepare :meth:`advance` on the log arrays (C-contiguous float64, kept alive by the caller).

        Parameters
        ----------
        X : ndarray, shape (N + 1, STATE.size)
            States, written one row ahead by each :meth:`advance`.
        U : ndarray, shape (N, INPUT.size)
            Inputs, read per period (the caller may fill row n just before ``advance(n)``).
        Y : ndarray, shape (N, OUTPUT.size)
            Outputs, written per period.
        params : ndarray, shape (PARAM.size,)
            The scenario's parameter vector.
        dt : ndarray, shape (1,)
            Control period [s].
        """
        self._bound = (X, U, Y, params, dt)
        if self.backend == "c":
            f = self._step
            f.arg[2], f.arg[3] = _ptr(params), _ptr(dt)
            self._addr = (X.ctypes.data, X.strides[0], U.ctypes.data, U.strides[0], Y.ctypes.data, Y.strides[0])

    def advance(self, n: int) -> None:
        """Step from X[n] with U[n]: write X[n + 1] and Y[n]."""
        if self.backend == "c":
            f = self._step
            xa, xs, ua, us, ya, ys = self._addr
            arg, res = f.arg, f.res
            arg[0] = xa + n * xs
            arg[1] = ua + n * us
            res[0] = xa + (n + 1) * xs
            res[1] = ya + n * ys
            f()
        else:
            X, U, Y, params, dt = self._bound
            x_next, y = self.step(X[n], U[n], params, dt[0])
            X[n + 1] = np.asarray(x_next).ravel()
            Y[n] = np.asarray(y).ravel()
