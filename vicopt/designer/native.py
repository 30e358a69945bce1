"""The replay of :mod:`vicopt.designer.vectorize` and the interior point's banded algebra in C, where a C compiler is found.

:class:`~vicopt.designer.vectorize.VectorFunction` replays a CasADi SX function's instruction
list as one numpy ufunc per instruction over all samples: each call costs 1-6 us on the designer's
windows (numpy's dispatch, and a pass over a work row that leaves the cache on long windows).
Here one C interpreter (:data:`_VM_SRC`, the same library for every program: nothing is compiled
per model) runs the same instruction list over chunks of :data:`CHUNK` samples, each instruction
a loop the compiler vectorises over the chunk's work rows, which stay in the cache; the dispatch
is paid once per instruction and chunk. The banded Cholesky factorisation and solve of
:mod:`vicopt.designer.ipm` (:func:`banded`) are LAPACK's unblocked algorithm on numpy's layout.

Both libraries go into the private, verified compile cache the simulator uses
(:mod:`vicopt.compile_cache`: $VICOPT_CACHE_DIR, else ~/.cache/vicopt, created 0700 and used
only when no one else can write to it; a library is loaded only when its SHA-256 and size match
the record written when it was built, so a planted or damaged one is rebuilt, never run), are
compiled once per machine and loaded (and verified) once per process.

The values are those of the numpy replay bit for bit: only operations that IEEE 754 rounds
correctly, or that select or compare (+, -, *, /, sqrt, square, reciprocal, negation, fabs,
fmin, fmax, sign, comparisons), are translated, with numpy's own choice of operand where fmin or
fmax see equal values (+0 and -0) or a NaN, and numpy's sign of -0 and NaN; the compiler may not
contract a * b + c into a fused multiply-add (``-ffp-contract=off``) nor reorder (no fast-math).
A program with any other operation (exp, log, pow, trigonometric: numpy's implementations differ
from the C library's in the last bit) stays on the numpy replay, as does every program where no
compiler works or ``VICOPT_REPLAY=numpy`` is set (the numpy replay is the reference, and the
fallback; the variable also selects LAPACK for the banded algebra).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
from typing import Callable, Dict, List, Optional

import numpy as np

from ..compile_cache import cached_library

#: Operation codes of the interpreter, by ufunc name (numpy's semantics in C: see _VM_SRC).
_UNARY = {"negative": 3, "square": 4, "fabs": 5, "sqrt": 6, "reciprocal": 7, "sign": 8}
_BINARY = {"add": 10, "subtract": 11, "multiply": 12, "divide": 13, "fmin": 14, "fmax": 15,
           "less": 16, "less_equal": 17, "equal": 18, "not_equal": 19}
_IN, _OUT, _COPY = 0, 1, 2

#: Samples per chunk: the work rows of a chunk (sz_w x CHUNK doubles, 50-100 KB for the V4
#: models' 100-200 slots) stay in the L2 cache, and each instruction's dispatch is paid once per
#: chunk (32 .. 1024 measured on paper_1d's stage derivatives, docs/designer.md).
CHUNK = 64

#: Longest input (samples) the interpreter takes: beyond it the numpy replay is as fast or faster
#: (the interpreter's dispatch per instruction and chunk then outweighs numpy's per call: on
#: 24,000 samples the V2 / V3 models' stage derivatives 1.6 / 2.8 ms with numpy, 2.2 / 3.6 ms
#: here; on 9,677 samples 2.4 -> 1.7 ms, on 1,286 0.40 -> 0.26 ms for V4's held model).
MAX_SAMPLES = 12000

#: One interpreter for every program: each instruction is a loop over a chunk of samples (which
#: the compiler vectorises), the chunk's work rows in ``work``. An instruction is 5 integers:
#: opcode, destination slot (IN: slot; OUT: output array), first operand (IN: input array; a
#: slot or a constant index), second operand (IN and OUT: the row), and flags (bit 0: the first
#: operand is a constant, bit 1: the second). numpy's fmax / fmin return the second operand where
#: the two compare equal (+0, -0) or the first is NaN, the first where the second is NaN; its sign
#: is +0 at -0 and NaN at NaN; comparisons write 1.0 or 0.0.
_VM_SRC = r"""#include <math.h>
#define LOOP(EXPR) do { \
    if (fl == 0) { const double *pa = W + a * ch, *pb = W + b * ch; \
        for (long l = 0; l < len; ++l) { double x = pa[l], y = pb[l]; D[l] = (EXPR); } } \
    else if (fl == 1) { const double x = K[a]; const double *pb = W + b * ch; \
        for (long l = 0; l < len; ++l) { double y = pb[l]; D[l] = (EXPR); } } \
    else if (fl == 2) { const double *pa = W + a * ch; const double y = K[b]; \
        for (long l = 0; l < len; ++l) { double x = pa[l]; D[l] = (EXPR); } } \
    else { const double x = K[a], y = K[b]; for (long l = 0; l < len; ++l) D[l] = (EXPR); } \
} while (0)
#define ULOOP(EXPR) do { \
    if (fl & 1) { const double x = K[a]; for (long l = 0; l < len; ++l) D[l] = (EXPR); } \
    else { const double *pa = W + a * ch; for (long l = 0; l < len; ++l) { double x = pa[l]; D[l] = (EXPR); } } \
} while (0)
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
void vm(long n, long ch, const long *prog, long n_ins, double *const *A, double *const *Y,
        const double *K, double *W) {
    for (long s0 = 0; s0 < n; s0 += ch) {
        long len = n - s0 < ch ? n - s0 : ch;
        for (long q = 0; q < n_ins; ++q) {
            const long *I = prog + 5 * q;
            long op = I[0], dst = I[1], a = I[2], b = I[3], fl = I[4];
            if (op == 0) {  /* IN: slot dst <- input a, row b */
                const double *src = A[a] + b * n + s0; double *D = W + dst * ch;
                for (long l = 0; l < len; ++l) D[l] = src[l];
                continue;
            }
            if (op == 1) {  /* OUT: output dst, row b <- operand a */
                double *D = Y[dst] + b * n + s0;
                ULOOP(x);
                continue;
            }
            double *D = W + dst * ch;
            switch (op) {
            case 2: ULOOP(x); break;
            case 3: ULOOP(-x); break;
            case 4: ULOOP(x * x); break;
            case 5: ULOOP(fabs(x)); break;
            case 6: ULOOP(sqrt(x)); break;
            case 7: ULOOP(1.0 / x); break;
            case 8: ULOOP(x != x ? x : (double)(x > 0.0) - (double)(x < 0.0)); break;
            case 10: LOOP(x + y); break;
            case 11: LOOP(x - y); break;
            case 12: LOOP(x * y); break;
            case 13: LOOP(x / y); break;
            case 14: LOOP(((x < y) | (y != y)) ? x : y); break;
            case 15: LOOP(((x > y) | (y != y)) ? x : y); break;
            case 16: LOOP((double)(x < y)); break;
            case 17: LOOP((double)(x <= y)); break;
            case 18: LOOP((double)(x == y)); break;
            case 19: LOOP((double)(x != y)); break;
            }
        }
    }
}
"""


#: Compiler flags: position-independent shared object, optimised (-O3: at -O2 gcc 12 does not
#: vectorise loops that need a run-time alias check, 2.5 x slower), no contraction into FMA, IEEE
#: semantics kept (no fast-math; errno is not read, so sqrt needs no error branch).
FLAGS = ("-O3", "-shared", "-fPIC", "-ffp-contract=off", "-fno-fast-math", "-fno-math-errno")

#: Loaded libraries by source hash (each loaded once per process; never unloaded), and the hashes
#: that failed to compile.
_LOADED: Dict[str, ctypes.CDLL] = {}
_FAILED: set = set()


def enabled() -> bool:
    """Whether the C replay may be used: not with VICOPT_REPLAY=numpy."""
    return os.environ.get("VICOPT_REPLAY", "").strip().lower() != "numpy"


def encode(prog: list) -> Optional[tuple]:
    """(instructions, constants) of ``prog`` (:class:`~vicopt.designer.vectorize.VectorFunction`'s
    instruction list) for the interpreter (_VM_SRC), None when it holds an operation without an
    exact C translation."""
    consts: list = []
    code: list = []

    def opnd(v) -> tuple:
        if type(v) is float:
            consts.append(v)
            return len(consts) - 1, 1
        return v, 0

    for ins in prog:
        kind = ins[0]
        if kind == "in":
            code.append((_IN, ins[1], ins[2], ins[3], 0))
        elif kind == "out":
            a, ka = opnd(ins[1])
            code.append((_OUT, ins[2], a, ins[3], ka))
        elif kind == "copy":
            a, ka = opnd(ins[2])
            code.append((_COPY, ins[1], a, 0, ka))
        elif kind == "un":
            if ins[1].__name__ not in _UNARY:
                return None
            a, ka = opnd(ins[3])
            code.append((_UNARY[ins[1].__name__], ins[2], a, 0, ka))
        else:
            if ins[1].__name__ not in _BINARY:
                return None
            a, ka = opnd(ins[3])
            b, kb = opnd(ins[4])
            code.append((_BINARY[ins[1].__name__], ins[2], a, b, ka | (kb << 1)))
    return code, consts


def library(src: str) -> Optional[ctypes.CDLL]:
    """The shared library of the C source ``src``, compiled into (or a verified earlier build
    loaded from) the private compile cache (:func:`vicopt.compile_cache.cached_library`), None
    where there is no compiler, no private cache or the build fails. Each library is loaded (and
    verified) once per process."""
    key = hashlib.sha256(src.encode()).hexdigest()
    lib = _LOADED.get(key)
    if lib is not None or key in _FAILED:
        return lib
    lib, _ = cached_library(src.encode(), stem="vic_replay", flags=list(FLAGS), fallback="the numpy replay")
    if lib is None:
        _FAILED.add(key)
        return None
    _LOADED[key] = lib
    return lib


def replay(prog: list, n_in: List[int], out_nnz: List[int], sz_w: int) -> Optional[Callable]:
    """``run(args, outs, work)``: the program evaluated by the C interpreter (the arguments (nnz, n)
    arrays, the outputs preallocated C-contiguous (nnz, n) float64 arrays, ``work`` the caller's
    float64 array of max(1, sz_w) x CHUNK entries), or None where that is not available for it
    (:func:`enabled`, :func:`encode`, :func:`library`).

    Parameters
    ----------
    prog : list
        :class:`~vicopt.designer.vectorize.VectorFunction`'s instruction list.
    n_in : list of int
        Nonzeros of each input (the rows an argument must have at least).
    out_nnz : list of int
        Nonzeros (rows) of each output.
    sz_w : int
        Work slots of the program (CasADi's ``sz_w``).
    """
    if not enabled():
        return None
    made = encode(prog)
    if made is None:
        return None
    lib = library(_VM_SRC)
    if lib is None:
        return None
    fn = lib.vm
    fn.restype = None
    fn.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p,
                   ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    code = np.array(made[0] if made[0] else [(_COPY, 0, 0, 0, 0)], dtype=np.int64).reshape(-1, 5)
    n_code = len(made[0])
    K = np.array(made[1] if made[1] else [0.0], dtype=np.float64)
    if ctypes.sizeof(ctypes.c_long) != 8:
        return None
    n_a, n_y = len(n_in), len(out_nnz)
    PA, PY = ctypes.c_void_p * n_a, ctypes.c_void_p * n_y
    ptrs = (code.ctypes.data, K.ctypes.data)
    keep = (code, K)  # the arrays behind ptrs, alive as long as run()
    size = max(1, sz_w) * CHUNK

    def run(args, outs, work: np.ndarray) -> None:
        n = outs[0].shape[1] if outs else args[0].shape[1]
        arrs = [np.ascontiguousarray(a, dtype=np.float64) for a in args]
        if len(arrs) != n_a or any(a.ndim != 2 or a.shape[1] != n or a.shape[0] < r
                                   for a, r in zip(arrs, n_in, strict=True)):
            raise ValueError("replay: the inputs must be arrays (nnz_in, n) of one n")
        if not (keep and work.dtype == np.float64 and work.flags.c_contiguous and work.size >= size):
            raise ValueError(f"replay: the work array must be C-contiguous float64 of {size} entries")
        fn(n, CHUNK, ptrs[0], n_code, PA(*[a.ctypes.data for a in arrs]), PY(*[o.ctypes.data for o in outs]),
           ptrs[1], work.ctypes.data)

    return run


#: The banded Cholesky factorisation and solve of :mod:`vicopt.designer.ipm` (LAPACK's dpbtf2 /
#: dpbtrs, lower, unblocked, one column at a time), on the C-contiguous (kd + 1, n) band as numpy
#: holds it (band[k, j] = A[j + k, j]): LAPACK's routines take the Fortran-ordered transpose
#: (a copy per call through scipy) and call BLAS once or twice per column (dscal, dsyr; dtbsv),
#: about 50 ns of call overhead for the 3 .. 6 multiplications a column has at kd = 2.
_BANDED_SRC = """#include <math.h>
long pbtrf(long n, long kd, double *ab) {
    for (long j = 0; j < n; ++j) {
        double ajj = ab[j];
        if (!(ajj > 0.0)) return j + 1;  /* not positive definite (NaN too), as LAPACK's info */
        ajj = sqrt(ajj);
        ab[j] = ajj;
        long kn = kd < n - 1 - j ? kd : n - 1 - j;
        double r = 1.0 / ajj;
        for (long k = 1; k <= kn; ++k) ab[k * n + j] *= r;
        for (long c = 0; c < kn; ++c) {
            double xc = ab[(c + 1) * n + j];
            for (long q = c; q < kn; ++q) ab[(q - c) * n + j + 1 + c] -= ab[(q + 1) * n + j] * xc;
        }
    }
    return 0;
}
void pbtrs(long n, long kd, const double *ab, double *b) {
    for (long j = 0; j < n; ++j) {
        double y = b[j] / ab[j];
        b[j] = y;
        long kn = kd < n - 1 - j ? kd : n - 1 - j;
        for (long k = 1; k <= kn; ++k) b[j + k] -= ab[k * n + j] * y;
    }
    for (long j = n - 1; j >= 0; --j) {
        long kn = kd < n - 1 - j ? kd : n - 1 - j;
        double dot = 0.0;  /* a dot product subtracted at once, as LAPACK's dtbsv through ddot */
        for (long k = 1; k <= kn; ++k) dot += ab[k * n + j] * b[j + k];
        b[j] = (b[j] - dot) / ab[j];
    }
}
"""


def banded() -> Optional[tuple]:
    """(factor, solve) in C where the C replay is available (:func:`enabled`, :func:`library`), else
    None. ``factor(band)`` overwrites the C-contiguous float64 (kd + 1, n) lower band with its
    Cholesky factor and returns 0, or j + 1 where the leading minor of order j + 1 is not positive
    (LAPACK's info); ``solve(factor, b)`` overwrites the C-contiguous b (n,) with A^-1 b."""
    if not enabled():
        return None
    lib = library(_BANDED_SRC)
    if lib is None:
        return None
    f, s = lib.pbtrf, lib.pbtrs
    f.restype, s.restype = ctypes.c_long, None
    f.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_void_p]
    s.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]

    def factor(band: np.ndarray) -> int:
        if band.dtype != np.float64 or not band.flags.c_contiguous or band.ndim != 2:
            raise ValueError("factor: a C-contiguous float64 (kd + 1, n) band")
        return int(f(band.shape[1], band.shape[0] - 1, band.ctypes.data))

    def solve(fac: np.ndarray, b: np.ndarray) -> None:
        if (b.dtype != np.float64 or not b.flags.c_contiguous or b.shape != (fac.shape[1],)
                or not fac.flags.c_contiguous or fac.dtype != np.float64):
            raise ValueError("solve: a C-contiguous float64 factor (kd + 1, n) and b (n,)")
        s(fac.shape[1], fac.shape[0] - 1, fac.ctypes.data, b.ctypes.data)

    return factor, solve
