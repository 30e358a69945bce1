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
stderr instead of crashing the process. That cache is :mod:`vicopt.compile_cache` (shared with the designer's C
replay, :mod:`vicopt.designer.native`); its names are importable from here too.

Without a working compiler the same Functions are evaluated by CasADi's virtual machine
(``backend = "casadi"``), which gives the same numbers, only slower.
"""

from __future__ import annotations

import ctypes
import os
import tempfile
from pathlib import Path
from typing import Optional, Tuple

import numpy as np

from ..compile_cache import (_cache_candidates, _compiler, _install, _note, _read_verified, _record_of,  # noqa: F401
                             cache_dir, cached_library, load_verified, private_dir)
from .robot import INPUT, OUTPUT, PARAM, STATE

#: Control periods per chunk call.
CHUNK = 250

_INT = ctypes.c_longlong  # casadi_int of the generated code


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
