"""The replay of :mod:`vicopt.designer.vectorize` and the interior point's banded algebra in C, where a C compiler is found.

:class:`~vicopt.designer.vectorize.VectorFunction` replays a CasADi SX function's instruction
list as one numpy ufunc per instruction over all samples: each call costs 1-6 us on the designer's
windows (numpy's dispatch, and a pass over a work row that leaves the cache on long windows).
Here one C interpreter (:data:`_VM_SRC`, the same library for every program: nothing is compiled
per model) runs the same instruction list over chunks of samples (:func:`chunk`), each instruction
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
_IN, _OUT, _COPY, _SETOUT = 0, 1, 2, 9

#: Most samples per chunk (:func:`chunk`).
CHUNK = 1024

#: Bytes of a chunk's work rows: they stay in the L2 cache (512 KB a core here).
CHUNK_BYTES = 256 * 1024


def chunk(sz_w: int) -> int:
    """Samples per chunk of a program with ``sz_w`` work slots: the largest power of two whose work
    rows (sz_w x chunk doubles) fit CHUNK_BYTES, within 64 .. CHUNK; each instruction's dispatch is
    paid once per chunk. paper_1d's stage derivatives (56 slots: 512) on its 9,677-sample window,
    best of 80 interleaved calls (docs/designer.md): 979 / 782 / 736 / 690 us at 64 / 256 / 512 /
    1024 samples, its stage values (19 slots: 1024) 287 / 274 / 258 / 273 us; on 1,286 samples 137 /
    111 / 99 / 100 and 51 / 47 / 45 / 47 us (64 before)."""
    fit = CHUNK_BYTES // (8 * max(1, sz_w))
    ch = 64
    while ch * 2 <= min(fit, CHUNK):
        ch *= 2
    return ch

#: Longest input (samples) the interpreter takes: beyond it the numpy replay is as fast or faster
#: (the interpreter's dispatch per instruction and chunk then outweighs numpy's per call: on
#: 24,000 samples the V2 / V3 models' stage derivatives 1.6 / 2.8 ms with numpy, 2.2 / 3.6 ms
#: here; on 9,677 samples 2.4 -> 1.7 ms, on 1,286 0.40 -> 0.26 ms for V4's held model).
MAX_SAMPLES = 12000

#: One interpreter for every program: each instruction is a loop over a chunk of samples (which
#: the compiler vectorises), the chunk's work rows in ``work``. An instruction is 5 integers:
#: opcode, destination slot (IN: slot; OUT, SETOUT: output array), first operand (IN: input array; a
#: slot or a constant index), second operand (IN, OUT and SETOUT: the row), and flags (bit 0: the first
#: operand is a constant, bit 1: the second; bit 2: the destination is the output row of the last
#: SETOUT, bit 3: it is the slot's work row again). A slot is read through a pointer per chunk: its
#: work row, or an input row where IN bound it (read in place, not copied), or the output row its
#: value was computed into (an output's first instruction writes the output row where
#: :func:`vicopt.designer.vectorize._direct_outputs` says it can, and that OUT is dropped: the copies
#: of 8 inputs and 17 of 21 outputs of paper_1d's stage derivatives); the same values, the same
#: operations. numpy's fmax / fmin return the second operand where
#: the two compare equal (+0, -0) or the first is NaN, the first where the second is NaN; its sign
#: is +0 at -0 and NaN at NaN; comparisons write 1.0 or 0.0.
_VM_SRC = r"""#include <math.h>
#include <stdlib.h>
#define LOOP(EXPR) do { \
    if (fl == 0) { const double *pa = Pa, *pb = Pb; \
        for (long l = 0; l < len; ++l) { double x = pa[l], y = pb[l]; D[l] = (EXPR); } } \
    else if (fl == 1) { const double x = K[a]; const double *pb = Pb; \
        for (long l = 0; l < len; ++l) { double y = pb[l]; D[l] = (EXPR); } } \
    else if (fl == 2) { const double *pa = Pa; const double y = K[b]; \
        for (long l = 0; l < len; ++l) { double x = pa[l]; D[l] = (EXPR); } } \
    else { const double x = K[a], y = K[b]; for (long l = 0; l < len; ++l) D[l] = (EXPR); } \
} while (0)
#define ULOOP(EXPR) do { \
    if (fl & 1) { const double x = K[a]; for (long l = 0; l < len; ++l) D[l] = (EXPR); } \
    else { const double *pa = Pa; for (long l = 0; l < len; ++l) { double x = pa[l]; D[l] = (EXPR); } } \
} while (0)
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
static void vm_chunks(long n, long ch, const long *prog, long n_ins, double *const *A, double *const *Y,
                      const double *K, double *W, long n_slots, double **P) {
    for (long s0 = 0; s0 < n; s0 += ch) {
        long len = n - s0 < ch ? n - s0 : ch;
        double *pend = W;  /* the output row of the last SETOUT */
        for (long q = 0; q < n_slots; ++q) P[q] = W + q * ch;
        for (long q = 0; q < n_ins; ++q) {
            const long *I = prog + 5 * q;
            long op = I[0], dst = I[1], a = I[2], b = I[3], fl = I[4];
            if (op == 0) {  /* IN: slot dst reads input a, row b, in place */
                P[dst] = A[a] + b * n + s0;
                continue;
            }
            if (op == 9) {  /* SETOUT: the next instruction's destination, output dst, row b */
                pend = Y[dst] + b * n + s0;
                continue;
            }
            const double *Pa = (fl & 1) ? W : P[a], *Pb = (fl & 2) ? W : P[b];  /* before a rebinding */
            if (op == 1) {  /* OUT: output dst, row b <- operand a */
                double *D = Y[dst] + b * n + s0;
                ULOOP(x);
                continue;
            }
            if (fl & 4) P[dst] = pend;
            else if (fl & 8) P[dst] = W + dst * ch;
            fl &= 3;
            double *D = P[dst];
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
/* returns 0, or 1 where the slot pointers could not be allocated */
long vm(long n, long ch, const long *prog, long n_ins, double *const *A, double *const *Y, const double *K,
        double *W, long n_slots) {
    double **P = malloc(sizeof(double *) * (n_slots > 0 ? n_slots : 1));
    if (!P) return 1;
    vm_chunks(n, ch, prog, n_ins, A, Y, K, W, n_slots, P);
    free(P);
    return 0;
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


def encode(prog: list, direct: Optional[Dict[int, int]] = None) -> Optional[tuple]:
    """(instructions, constants) of ``prog`` (:class:`~vicopt.designer.vectorize.VectorFunction`'s
    instruction list) for the interpreter (_VM_SRC), None when it holds an operation without an
    exact C translation. ``direct`` ({instruction: its "out" instruction}, from
    :func:`vicopt.designer.vectorize._direct_outputs`) are written into their output rows (_SETOUT
    and flag 4; that OUT dropped); a slot bound to an input or output row is bound to its work row
    again where it is next written (flag 8)."""
    direct = direct or {}
    direct_outs = set(direct.values())
    bound: set = set()  # slots read from an input or output row, not their work row
    consts: list = []
    code: list = []

    def opnd(v) -> tuple:
        if type(v) is float:
            consts.append(v)
            return len(consts) - 1, 1
        return v, 0

    def dest_flags(k: int, dest: int) -> int:
        if k in direct:
            o = prog[direct[k]]
            code.append((_SETOUT, o[2], 0, o[3], 0))
            bound.add(dest)
            return 4
        if dest in bound:
            bound.discard(dest)
            return 8
        return 0

    for k, ins in enumerate(prog):
        kind = ins[0]
        if kind == "in":
            code.append((_IN, ins[1], ins[2], ins[3], 0))
            bound.add(ins[1])
        elif kind == "out":
            if k not in direct_outs:
                a, ka = opnd(ins[1])
                code.append((_OUT, ins[2], a, ins[3], ka))
        elif kind == "copy":
            a, ka = opnd(ins[2])
            code.append((_COPY, ins[1], a, 0, ka | dest_flags(k, ins[1])))
        elif kind == "un":
            if ins[1].__name__ not in _UNARY:
                return None
            a, ka = opnd(ins[3])
            code.append((_UNARY[ins[1].__name__], ins[2], a, 0, ka | dest_flags(k, ins[2])))
        else:
            if ins[1].__name__ not in _BINARY:
                return None
            a, ka = opnd(ins[3])
            b, kb = opnd(ins[4])
            code.append((_BINARY[ins[1].__name__], ins[2], a, b, ka | (kb << 1) | dest_flags(k, ins[2])))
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


def replay(prog: list, n_in: List[int], out_nnz: List[int], sz_w: int,
           direct: Optional[Dict[int, int]] = None) -> Optional[Callable]:
    """``run(args, outs, work)``: the program evaluated by the C interpreter (the arguments (nnz, n)
    arrays, the outputs preallocated C-contiguous (nnz, n) float64 arrays, ``work`` the caller's
    float64 array of max(1, sz_w) x chunk(sz_w) entries), or None where that is not available for it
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
    direct : dict, optional
        The instructions computed into their output rows (:func:`encode`).
    """
    if not enabled():
        return None
    made = encode(prog, direct)
    if made is None:
        return None
    lib = library(_VM_SRC)
    if lib is None:
        return None
    fn = lib.vm
    fn.restype = ctypes.c_long
    fn.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p,
                   ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long]
    code = np.array(made[0] if made[0] else [(_COPY, 0, 0, 0, 0)], dtype=np.int64).reshape(-1, 5)
    n_code = len(made[0])
    K = np.array(made[1] if made[1] else [0.0], dtype=np.float64)
    if ctypes.sizeof(ctypes.c_long) != 8:
        return None
    n_a, n_y = len(n_in), len(out_nnz)
    PA, PY = ctypes.c_void_p * n_a, ctypes.c_void_p * n_y
    ptrs = (code.ctypes.data, K.ctypes.data)
    keep = (code, K)  # the arrays behind ptrs, alive as long as run()
    ch = chunk(sz_w)
    size = max(1, sz_w) * ch

    def run(args, outs, work: np.ndarray) -> None:
        n = outs[0].shape[1] if outs else args[0].shape[1]
        arrs = [np.ascontiguousarray(a, dtype=np.float64) for a in args]
        if len(arrs) != n_a or any(a.ndim != 2 or a.shape[1] != n or a.shape[0] < r
                                   for a, r in zip(arrs, n_in, strict=True)):
            raise ValueError("replay: the inputs must be arrays (nnz_in, n) of one n")
        if not (keep and work.dtype == np.float64 and work.flags.c_contiguous and work.size >= size):
            raise ValueError(f"replay: the work array must be C-contiguous float64 of {size} entries")
        if fn(n, ch, ptrs[0], n_code, PA(*[a.ctypes.data for a in arrs]), PY(*[o.ctypes.data for o in outs]),
              ptrs[1], work.ctypes.data, max(1, sz_w)):
            raise MemoryError("replay: no memory for the slot pointers")

    return run


#: The banded Cholesky factorisation and solve of :mod:`vicopt.designer.ipm` (LAPACK's dpbtf2 /
#: dpbtrs, lower, unblocked, one column at a time), on the C-contiguous (kd + 1, n) band as numpy
#: holds it (band[k, j] = A[j + k, j]): LAPACK's routines take the Fortran-ordered transpose
#: (a copy per call through scipy) and call BLAS once or twice per column (dscal, dsyr; dtbsv),
#: about 50 ns of call overhead for the 3 .. 6 multiplications a column has at kd = 2.
_BANDED_SRC = """#include <math.h>
/* kd = 2 (p = 1): pbtrf's operations in its order, the running entries (the next diagonal entry,
   the next subdiagonal one, the one after next) in registers instead of a store and a load per
   column on the chain of sqrt and division (9,675 columns 0.16 -> 0.13 ms); the last two columns
   by the general loop below. */
static long pbtrf2(long n, double *ab, long *j_end) {
    double *d = ab, *o1 = ab + n, *o2 = ab + 2 * n;
    long j = 0;
    if (n >= 3) {
        double dj = d[0], oj = o1[0], dj1 = d[1];
        for (; j < n - 2; ++j) {
            if (!(dj > 0.0)) return j + 1;
            double ajj = sqrt(dj);
            d[j] = ajj;
            double r = 1.0 / ajj;
            double l1 = oj * r, l2 = o2[j] * r;
            o1[j] = l1;
            o2[j] = l2;
            dj = dj1 - l1 * l1;
            oj = o1[j + 1] - l2 * l1;
            dj1 = d[j + 2] - l2 * l2;
            d[j + 1] = dj;
            o1[j + 1] = oj;
            d[j + 2] = dj1;
        }
    }
    *j_end = j;
    return 0;
}
long pbtrf(long n, long kd, double *ab) {
    long j0 = 0;
    if (kd == 2) {
        long info = pbtrf2(n, ab, &j0);
        if (info) return info;
    }
    for (long j = j0; j < n; ++j) {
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
/* kd = 2, n >= 3: pbtrs's operations in its order, the running entries in registers (9,675
   samples 0.20 -> 0.14 ms: the chain of divisions without a store and a load per step). */
static void pbtrs2(long n, const double *ab, double *b) {
    const double *d = ab, *l1 = ab + n, *l2 = ab + 2 * n;
    double bj = b[0], bj1 = b[1];
    for (long j = 0; j < n - 2; ++j) {
        double y = bj / d[j];
        b[j] = y;
        bj = bj1 - l1[j] * y;
        bj1 = b[j + 2] - l2[j] * y;
    }
    double y = bj / d[n - 2];
    b[n - 2] = y;
    bj = bj1 - l1[n - 2] * y;
    b[n - 1] = bj / d[n - 1];
    double x2 = (b[n - 1] - 0.0) / d[n - 1];
    b[n - 1] = x2;
    double x1 = (b[n - 2] - (0.0 + l1[n - 2] * x2)) / d[n - 2];
    b[n - 2] = x1;
    for (long j = n - 3; j >= 0; --j) {
        double dot = 0.0 + l1[j] * x1;
        dot += l2[j] * x2;
        double x = (b[j] - dot) / d[j];
        b[j] = x;
        x2 = x1;
        x1 = x;
    }
}
/* kd = 5, 8 (p = 2, 3: V3's b-free windows, k and b per sample): the general loops below with the
   bandwidth a constant where kn = kd (j < n - kd), the same operations in the same order, the inner
   loops unrolled by the compiler (16,190 unknowns at kd = 5: 482 -> 304 us; the factorisation's
   loop so specialised was not faster, 342 -> 335 us: its chain of sqrt and division bounds it). */
#define PBTRS_FIXED(KD) \
static void pbtrs_##KD(long n, const double *ab, double *b) { \
    long jm = n - KD; \
    for (long j = 0; j < jm; ++j) { \
        double y = b[j] / ab[j]; \
        b[j] = y; \
        for (long k = 1; k <= KD; ++k) b[j + k] -= ab[k * n + j] * y; \
    } \
    for (long j = jm; j < n; ++j) { \
        double y = b[j] / ab[j]; \
        b[j] = y; \
        long kn = n - 1 - j; \
        for (long k = 1; k <= kn; ++k) b[j + k] -= ab[k * n + j] * y; \
    } \
    for (long j = n - 1; j >= jm; --j) { \
        long kn = n - 1 - j; \
        double dot = 0.0; \
        for (long k = 1; k <= kn; ++k) dot += ab[k * n + j] * b[j + k]; \
        b[j] = (b[j] - dot) / ab[j]; \
    } \
    for (long j = jm - 1; j >= 0; --j) { \
        double dot = 0.0; \
        for (long k = 1; k <= KD; ++k) dot += ab[k * n + j] * b[j + k]; \
        b[j] = (b[j] - dot) / ab[j]; \
    } \
}
PBTRS_FIXED(5)
PBTRS_FIXED(8)
void pbtrs(long n, long kd, const double *ab, double *b) {
    if (kd == 2 && n >= 3) {
        pbtrs2(n, ab, b);
        return;
    }
    if ((kd == 5 || kd == 8) && n > kd) {
        if (kd == 5) pbtrs_5(n, ab, b); else pbtrs_8(n, ab, b);
        return;
    }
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

/* The interior point's elementwise passes over the stages (vicopt.designer.ipm), each the numpy
   expression it replaces with the same operations in the same order (-ffp-contract=off): the same
   values bit for bit. A stage array X[r][a][i] (r < ms, a < w = 3p, i < m = n + 2 stages) is read at
   X + r*x0 + a*x1 + i (strides in doubles; the samples contiguous); the stage arrays s, z, sig, c ...
   (ms, m) and the vectors (n p) are C-contiguous. Stage i's stencil entry a is the variable
   (i - 2) p + a (dropped outside 0 .. np - 1); the masks hl, hu (NULL: every bound finite) say
   where the bounds are finite; ``e`` is the caller's scratch of max(m, n p) doubles. Each inner
   loop runs over the samples without a branch (vectorised). */
#include <stddef.h>
#include <stdlib.h>
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define IPM_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define IPM_CLONES
#endif

/* 4 doubles, and 4 comparison masks (gcc's vector extensions: AVX2 in the kernels' avx2 clones, SSE2
   pairs otherwise): the reductions below in 4 lanes, which gcc does not vectorise itself (a select on
   a comparison is not a reduction it knows without -ffinite-math-only -fno-signed-zeros). */
typedef double vd4 __attribute__((vector_size(32)));
typedef long vl4 __attribute__((vector_size(32)));
#define VSEL(mask, a, b) ((vd4)(((vl4)(a) & (mask)) | ((vl4)(b) & ~(mask))))

/* The smallest q[j] (NaN ignored; +inf where there is none): numpy's fmin.reduce, in 4 lanes (lane k
   the entries j = k mod 4, the rest in lane 0; then lanes 1 into 0, 3 into 2, 2 into 0). */
static inline double min_nan(const double *q, long len) {
    double inf = 1.0 / 0.0;
    vd4 m = {inf, inf, inf, inf};
    long j = 0;
    for (; j + 4 <= len; j += 4) {
        vd4 v;
        __builtin_memcpy(&v, q + j, sizeof v);
        m = VSEL(v < m, v, m);
    }
    double m0 = m[0], m1 = m[1], m2 = m[2], m3 = m[3];
    for (; j < len; ++j) m0 = q[j] < m0 ? q[j] : m0;
    m0 = m1 < m0 ? m1 : m0;
    m2 = m3 < m2 ? m3 : m2;
    return m2 < m0 ? m2 : m0;
}

/* The largest of m0 and q[0 .. len) (v > m ? v : m, in 4 lanes from m0, then lanes 1, 2, 3 into 0 and
   the rest), *nan set where an entry is NaN (the caller's value: NaN then). Of equal values (+0 and -0)
   another one than a single running maximum may be kept; the callers' values are never -0 (products of
   positive numbers, absolute values, the 0.0 of an infinite bound). */
static inline double max_nan(const double *q, long len, double m0, int *nan) {
    vd4 m = {m0, m0, m0, m0};
    vl4 bad = {0, 0, 0, 0};
    long j = 0;
    for (; j + 4 <= len; j += 4) {
        vd4 v;
        __builtin_memcpy(&v, q + j, sizeof v);
        bad |= v != v;
        m = VSEL(v > m, v, m);
    }
    double r = m[0];
    for (int k = 1; k < 4; ++k) r = m[k] > r ? m[k] : r;
    int bd = (bad[0] | bad[1] | bad[2] | bad[3]) != 0;
    for (; j < len; ++j) {
        double v = q[j];
        bd |= v != v;
        r = v > r ? v : r;
    }
    *nan |= bd;
    return r;
}

/* Stages i in [*lo, *hi) whose entries a and a2 are both variables. */
static void stage_range(long m, long p, long size, long a, long a2, long *lo, long *hi) {
    long amin = a < a2 ? a : a2, amax = a < a2 ? a2 : a;
    long l = 0, h = m;
    while (l < m && (l - 2) * p + amin < 0) ++l;
    while (h > l && (h - 3) * p + amax >= size) --h;
    *lo = l;
    *hi = h;
}

/* The band of hess + J^T diag(sig) J + diag(L(zl_dl) + U(zu_du)): band[k][j] = A[j + k][j] (k <= 3p - 1,
   j < np, C-contiguous, written whole), the stage matrices' entries (a, b <= a) added in numpy's
   order (a, then b); returns max |band[0]| (NaN where one is NaN). */
/* Samples per block of the p = 1 passes: a block's rows (the stage derivatives' 18, the stage
   arrays') stay in the L1 cache; each output entry still receives its terms in numpy's order. */
#define BLK 256

/* k_band for p = 1, by blocks of band columns j: entry (k, j) is the sum, from 0 and in numpy's
   order (a = b + k, b = 0 .. 2 - k), of the stage i = j - b + 2's H[a][b] + sum_r sig J[r][a] J[r][b]. */
IPM_CLONES
static double k_band1(long n, long ms, const double *J, long j0, long j1, const double *H, long h0,
                      long h1, const double *sig, const double *zl_dl, const double *zu_du,
                      const unsigned char *hl, const unsigned char *hu, double *band) {
    long m = n + 2, size = n;
    double e[BLK], top = 0.0;
    int nan = 0;
    for (long c0 = 0; c0 < size; c0 += BLK) {
        long c1 = c0 + BLK < size ? c0 + BLK : size;
        for (long k = 0; k < 3; ++k) {
            double *row = band + k * size;
            long hi = c1 < size - k ? c1 : size - k;  /* A[j + k][j] beyond the last variable: 0 */
            for (long j = c0; j < c1; ++j) row[j] = 0.0;
            for (long b = 0; b + k < 3; ++b) {
                long a = b + k, off = 2 - b;
                for (long j = c0; j < hi; ++j) e[j - c0] = 0.0;
                for (long r = 0; r < ms; ++r) {
                    const double *sr = sig + r * m + off, *ja = J + r * j0 + a * j1 + off, *jb = J + r * j0 + b * j1 + off;
                    for (long j = c0; j < hi; ++j) e[j - c0] = sr[j] * ja[j] * jb[j] + e[j - c0];
                }
                const double *h = H + a * h0 + b * h1 + off;
                for (long j = c0; j < hi; ++j) row[j] += h[j] + e[j - c0];
            }
        }
        for (long j = c0; j < c1; ++j) {
            double d = (hl ? (hl[j] ? zl_dl[j] : 0.0) : zl_dl[j]) + (hu ? (hu[j] ? zu_du[j] : 0.0) : zu_du[j]);
            double v = band[j] + d;
            band[j] = v;
            double av = v < 0 ? -v : v;
            nan |= av != av;
            top = av > top ? av : top;
        }
    }
    return nan ? (0.0 / 0.0) : top;
}

/* e[i] for i in [lo, hi): the sum, from 0 and in the order r = 0 .. ms - 1, of S[r][i] X[r][i] Y[r][i]
   (rows m apart in S, j0 in X and Y), the operations of the loop e[i] = S X Y + e[i] over r, in one
   pass over the samples for up to four rows r (the sum in a register instead of a load and a store
   of e per row): k_band's pairs (a, b) for p >= 2, V3's b-free windows (p = 2, ms = 5 on 8,095
   samples 484 -> 444 us a band, best of 9 interleaved calls; the same for jt_scatter's J^T v was not
   faster, 103 -> 103 us). */
#define SXY(q) (S[(q) * m + i] * X[(q) * j0 + i] * Y[(q) * j0 + i])
IPM_CLONES
static void row_sums(long lo, long hi, long ms, long m, long j0, const double *restrict S,
                     const double *restrict X, const double *restrict Y, double *restrict e) {
    if (ms == 0)
        for (long i = lo; i < hi; ++i) e[i] = 0.0;
    for (long r = 0; r < ms; r += 4, S += 4 * m, X += 4 * j0, Y += 4 * j0) {
        long cnt = ms - r < 4 ? ms - r : 4;  /* rows in this pass: one loop per count, unrolled */
        int first = r == 0;
        if (cnt == 4)
            for (long i = lo; i < hi; ++i) {
                double acc = first ? 0.0 : e[i];
                acc = SXY(0) + acc;
                acc = SXY(1) + acc;
                acc = SXY(2) + acc;
                acc = SXY(3) + acc;
                e[i] = acc;
            }
        else if (cnt == 3)
            for (long i = lo; i < hi; ++i) {
                double acc = first ? 0.0 : e[i];
                acc = SXY(0) + acc;
                acc = SXY(1) + acc;
                acc = SXY(2) + acc;
                e[i] = acc;
            }
        else if (cnt == 2)
            for (long i = lo; i < hi; ++i) {
                double acc = first ? 0.0 : e[i];
                acc = SXY(0) + acc;
                acc = SXY(1) + acc;
                e[i] = acc;
            }
        else
            for (long i = lo; i < hi; ++i) {
                double acc = first ? 0.0 : e[i];
                acc = SXY(0) + acc;
                e[i] = acc;
            }
    }
}
#undef SXY

IPM_CLONES
static double k_band(long n, long p, long ms, const double *J, long j0, long j1, const double *H, long h0,
                long h1, const double *sig, const double *zl_dl, const double *zu_du,
                const unsigned char *hl, const unsigned char *hu, double *band, double *e) {
    long w = 3 * p, m = n + 2, size = n * p;
    if (p == 1) return k_band1(n, ms, J, j0, j1, H, h0, h1, sig, zl_dl, zu_du, hl, hu, band);
    for (long q = 0; q < w * size; ++q) band[q] = 0.0;
    for (long a = 0; a < w; ++a)
        for (long b = 0; b <= a; ++b) {
            long lo, hi;
            stage_range(m, p, size, a, b, &lo, &hi);
            row_sums(lo, hi, ms, m, j0, sig, J + a * j1, J + b * j1, e);  /* sum_r sig J[r][a] J[r][b] */
            const double *h = H + a * h0 + b * h1;
            double *row = band + (a - b) * size + b - 2 * p;
            if (p == 1)
                for (long i = lo; i < hi; ++i) row[i] += h[i] + e[i];
            else
                for (long i = lo; i < hi; ++i) row[i * p] += h[i] + e[i];
        }
    for (long j = 0; j < size; ++j) {
        double d = (hl ? (hl[j] ? zl_dl[j] : 0.0) : zl_dl[j]) + (hu ? (hu[j] ? zu_du[j] : 0.0) : zu_du[j]);
        band[j] = band[j] + d;
    }
    double top = 0.0;
    int nan = 0;
    for (long j = 0; j < size; ++j) {
        double av = band[j] < 0 ? -band[j] : band[j];
        nan |= av != av;
        top = av > top ? av : top;
    }
    return nan ? (0.0 / 0.0) : top;
}

/* out = scatter_vec(einsum("rai,ri->ai", J, v)) (n p). */
/* jt_scatter for p = 1, by blocks: out[j] = sum, from 0 and in order a = 0, 1, 2, of the stage
   i = j - a + 2's sum_r J[r][a] v[r]. */
IPM_CLONES
static void jt_scatter1(long n, long ms, const double *J, long j0, long j1, const double *v, double *out) {
    long m = n + 2;
    double e[BLK];
    for (long c0 = 0; c0 < n; c0 += BLK) {
        long c1 = c0 + BLK < n ? c0 + BLK : n;
        for (long j = c0; j < c1; ++j) out[j] = 0.0;
        for (long a = 0; a < 3; ++a) {
            long off = 2 - a;
            for (long j = c0; j < c1; ++j) e[j - c0] = 0.0;
            for (long r = 0; r < ms; ++r) {
                const double *ja = J + r * j0 + a * j1 + off, *vr = v + r * m + off;
                for (long j = c0; j < c1; ++j) e[j - c0] = ja[j] * vr[j] + e[j - c0];
            }
            for (long j = c0; j < c1; ++j) out[j] += e[j - c0];
        }
    }
}

IPM_CLONES
static void jt_scatter(long n, long p, long ms, const double *J, long j0, long j1, const double *v,
                       double *out, double *e) {
    long w = 3 * p, m = n + 2, size = n * p;
    if (p == 1) {
        jt_scatter1(n, ms, J, j0, j1, v, out);
        return;
    }
    for (long j = 0; j < size; ++j) out[j] = 0.0;
    for (long a = 0; a < w; ++a) {
        long lo, hi;
        stage_range(m, p, size, a, a, &lo, &hi);
        for (long i = lo; i < hi; ++i) e[i] = 0.0;
        for (long r = 0; r < ms; ++r) {
            const double *ja = J + r * j0 + a * j1, *vr = v + r * m;
            for (long i = lo; i < hi; ++i) e[i] = ja[i] * vr[i] + e[i];
        }
        double *dst = out + a - 2 * p;
        if (p == 1)
            for (long i = lo; i < hi; ++i) dst[i] += e[i];
        else
            for (long i = lo; i < hi; ++i) dst[i * p] += e[i];
    }
}


/* The Newton right-hand side: mcs = (mu - cs) / s, mcl = (mu - cl) / dl, mcu = (mu - cu) / du (cs,
   cl, cu NULL: 0), v = mcs - sig r (r NULL: mcs), rhs = (-grad + J^T v) + (L(mcl) - U(mcu)). */
IPM_CLONES
static void k_rhs(long n, long p, long ms, const double *J, long j0, long j1, const double *grad, double mu,
             const double *cs, const double *s, const double *sig, const double *r, const double *cl,
             const double *cu, const double *dl, const double *du, const unsigned char *hl,
             const unsigned char *hu, double *mcs, double *v, double *mcl, double *mcu, double *rhs,
             double *e) {
    long m = n + 2, size = n * p, nm = ms * m;
    if (cs) for (long q = 0; q < nm; ++q) mcs[q] = (mu - cs[q]) / s[q];
    else for (long q = 0; q < nm; ++q) mcs[q] = (mu - 0.0) / s[q];
    if (r) for (long q = 0; q < nm; ++q) v[q] = mcs[q] - sig[q] * r[q];
    jt_scatter(n, p, ms, J, j0, j1, r ? v : mcs, rhs, e);
    if (cl) for (long j = 0; j < size; ++j) mcl[j] = (mu - cl[j]) / dl[j];
    else for (long j = 0; j < size; ++j) mcl[j] = (mu - 0.0) / dl[j];
    if (cu) for (long j = 0; j < size; ++j) mcu[j] = (mu - cu[j]) / du[j];
    else for (long j = 0; j < size; ++j) mcu[j] = (mu - 0.0) / du[j];
    for (long j = 0; j < size; ++j) {
        double t = (hl ? (hl[j] ? mcl[j] : 0.0) : mcl[j]) - (hu ? (hu[j] ? mcu[j] : 0.0) : mcu[j]);
        rhs[j] = (-grad[j] + rhs[j]) + t;
    }
}

/* The step from dx: Jdx = einsum("rai,ai->ri", J, stencils(dx)) (the fixed samples 0: dpad, the
   caller's (n + 4) p doubles), ds = (Jdx + c) - s, dz = (mcs - z) - sig ds (mcs NULL: -z - sig ds, the
   affine step), dzl = L((mcl - zl) - zl_dl dx), dzu = U((mcu - zu) + zu_du dx) (NULL: -zl ..., -zu
   ...); mins[0 .. 5] the smallest of ds / s, dx / dl, -dx / du, dz / z, dzl / zl, dzu / zu (0 where a
   bound is infinite, NaN ignored, +inf where there is none): the fraction-to-the-boundary steps; qs = ds /
   s, ql = L(dx / dl, 0), qu = U(dx / du, 0), the ratios of the barrier's directional derivative. */
IPM_CLONES
static void k_step(long n, long p, long ms, const double *J, long j0, long j1, const double *dx,
              const double *c, const double *s, const double *z, const double *sig, const double *mcs,
              const double *zl, const double *zu, const double *dl, const double *du,
              const double *mcl, const double *mcu, const double *zl_dl, const double *zu_du,
              const unsigned char *hl, const unsigned char *hu, double *Jdx, double *ds,
              double *dz, double *dzl, double *dzu, double *mins, double *qs, double *ql, double *qu,
              double *dpad) {
    long w = 3 * p, m = n + 2, size = n * p;
    double e[BLK], mn[6];
    for (int k = 0; k < 6; ++k) mn[k] = 1.0 / 0.0;
    for (long j = 0; j < 2 * p; ++j) dpad[j] = dpad[size + 2 * p + j] = 0.0;
    for (long j = 0; j < size; ++j) dpad[2 * p + j] = dx[j];
    /* the stage arrays, by blocks of stages */
    for (long c0 = 0; c0 < m; c0 += BLK) {
        long c1 = c0 + BLK < m ? c0 + BLK : m, len = c1 - c0;
        for (long r = 0; r < ms; ++r) {
            double *out = Jdx + r * m + c0;
            for (long i = 0; i < len; ++i) out[i] = 0.0;
            for (long a = 0; a < w; ++a) {
                const double *ja = J + r * j0 + a * j1 + c0, *d = dpad + a + c0 * p;
                if (p == 1)
                    for (long i = 0; i < len; ++i) out[i] = ja[i] * d[i] + out[i];
                else
                    for (long i = 0; i < len; ++i) out[i] = ja[i] * d[i * p] + out[i];
            }
            long q0 = r * m + c0;
            const double *Jq = Jdx + q0, *cq = c + q0, *sq = s + q0, *zq = z + q0, *gq = sig + q0;
            double *dsq = ds + q0, *dzq = dz + q0;
            for (long i = 0; i < len; ++i) dsq[i] = (Jq[i] + cq[i]) - sq[i];
            if (mcs) {
                const double *mq = mcs + q0;
                for (long i = 0; i < len; ++i) dzq[i] = (mq[i] - zq[i]) - gq[i] * dsq[i];
            } else
                for (long i = 0; i < len; ++i) dzq[i] = -zq[i] - gq[i] * dsq[i];
            double *qsq = qs + q0;
            for (long i = 0; i < len; ++i) qsq[i] = dsq[i] / sq[i];
            double t = min_nan(qsq, len);
            mn[0] = t < mn[0] ? t : mn[0];
            for (long i = 0; i < len; ++i) e[i] = dzq[i] / zq[i];
            t = min_nan(e, len);
            mn[3] = t < mn[3] ? t : mn[3];
        }
    }
    /* the variables, by blocks */
    for (long c0 = 0; c0 < size; c0 += BLK) {
        long c1 = c0 + BLK < size ? c0 + BLK : size, len = c1 - c0;
        const double *x = dx + c0, *zlq = zl + c0, *zuq = zu + c0, *dlq = dl + c0, *duq = du + c0;
        const double *al = zl_dl + c0, *au = zu_du + c0;
        const unsigned char *ml = hl ? hl + c0 : NULL, *mu = hu ? hu + c0 : NULL;
        double *gl = dzl + c0, *gu = dzu + c0, t;
        if (mcl) {
            const double *q = mcl + c0;
            for (long i = 0; i < len; ++i) gl[i] = (q[i] - zlq[i]) - al[i] * x[i];
        } else
            for (long i = 0; i < len; ++i) gl[i] = -zlq[i] - al[i] * x[i];
        if (mcu) {
            const double *q = mcu + c0;
            for (long i = 0; i < len; ++i) gu[i] = (q[i] - zuq[i]) + au[i] * x[i];
        } else
            for (long i = 0; i < len; ++i) gu[i] = -zuq[i] + au[i] * x[i];
        if (ml) for (long i = 0; i < len; ++i) gl[i] = ml[i] ? gl[i] : 0.0;
        if (mu) for (long i = 0; i < len; ++i) gu[i] = mu[i] ? gu[i] : 0.0;
        double *qlq = ql + c0, *quq = qu + c0;
        for (long i = 0; i < len; ++i) qlq[i] = x[i] / dlq[i];
        if (ml) for (long i = 0; i < len; ++i) qlq[i] = ml[i] ? qlq[i] : 0.0;
        t = min_nan(qlq, len);
        mn[1] = t < mn[1] ? t : mn[1];
        for (long i = 0; i < len; ++i) {  /* -(x / du): (-x) / du but for a NaN's sign (min_nan drops NaN) */
            double r = x[i] / duq[i];
            quq[i] = r;
            e[i] = -r;
        }
        if (mu)
            for (long i = 0; i < len; ++i) {
                quq[i] = mu[i] ? quq[i] : 0.0;
                e[i] = mu[i] ? e[i] : 0.0;
            }
        t = min_nan(e, len);
        mn[2] = t < mn[2] ? t : mn[2];
        for (long i = 0; i < len; ++i) e[i] = gl[i] / zlq[i];
        if (ml) for (long i = 0; i < len; ++i) e[i] = ml[i] ? e[i] : 0.0;
        t = min_nan(e, len);
        mn[4] = t < mn[4] ? t : mn[4];
        for (long i = 0; i < len; ++i) e[i] = gu[i] / zuq[i];
        if (mu) for (long i = 0; i < len; ++i) e[i] = mu[i] ? e[i] : 0.0;
        t = min_nan(e, len);
        mn[5] = t < mn[5] ? t : mn[5];
    }
    for (int k = 0; k < 6; ++k) mins[k] = mn[k];
}

/* The multipliers' step and safeguard at the end of an iteration (ipm._update_np), in one pass over
   the stages and one over the variables instead of 7 and 16 numpy passes (each a new array): z' =
   min(max(z + ad dz, mu / (ks s)), ks mu / s); dl = L(x - lb, 1), du = U(ub - x, 1); zl' = L(min(max(zl
   + ad dzl, mu / (ks dl)), ks mu / dl), 0), zu' likewise (ksmu = ks mu, the caller's product). numpy's
   maximum / minimum return the first operand where it is NaN, else the second where the first is
   not larger / smaller (its SIMD loops' choice, a NaN second operand or equal values): the same
   values bit for bit (the bounds mu / (ks s) are positive, so no +0 / -0 tie arises). */
static inline double maxn(double a, double b) { double t = a > b ? a : b; return a != a ? a : t; }
static inline double minn(double a, double b) { double t = a < b ? a : b; return a != a ? a : t; }
#define MAXN(a, b) maxn(a, b)
#define MINN(a, b) minn(a, b)
/* (the comparison a > b evaluated, then two selects: the same values as a != a ? a : (a > b ? a : b), in a
   loop gcc vectorises, where the comparison made conditional by the nested selects was control flow) */
#define UPD_VARS(LSEL, USEL) \
    for (long j = 0; j < size; ++j) { \
        double d = LSEL(j, x[j] - lb[j], 1.0), e = USEL(j, ub[j] - x[j], 1.0); \
        dl[j] = d; \
        du[j] = e; \
        double t = zl[j] + ad * dzl[j], lo = mu / (ks * d), hi = ksmu / d; \
        t = MAXN(t, lo); \
        t = MINN(t, hi); \
        zlo[j] = LSEL(j, t, 0.0); \
        t = zu[j] + ad * dzu[j]; \
        lo = mu / (ks * e); \
        hi = ksmu / e; \
        t = MAXN(t, lo); \
        t = MINN(t, hi); \
        zuo[j] = USEL(j, t, 0.0); \
    }
#define SEL_ALL(j, v, fill) (v)
#define SEL_L(j, v, fill) (hl[j] ? (v) : (fill))
#define SEL_U(j, v, fill) (hu[j] ? (v) : (fill))
IPM_CLONES
static void k_update(long nm, long size, double ad, double mu, double ks, double ksmu, const double *restrict z,
                     const double *restrict dz, const double *restrict s, const double *restrict zl,
                     const double *restrict dzl, const double *restrict zu, const double *restrict dzu,
                     const double *restrict x, const double *restrict lb, const double *restrict ub,
                     const unsigned char *restrict hl, const unsigned char *restrict hu, double *restrict zo,
                     double *restrict zlo, double *restrict zuo, double *restrict dl, double *restrict du) {
    for (long q = 0; q < nm; ++q) {
        double t = z[q] + ad * dz[q], lo = mu / (ks * s[q]), hi = ksmu / s[q];
        t = MAXN(t, lo);
        zo[q] = MINN(t, hi);
    }
    if (hl && hu) UPD_VARS(SEL_L, SEL_U)
    else if (hl) UPD_VARS(SEL_L, SEL_ALL)
    else if (hu) UPD_VARS(SEL_ALL, SEL_U)
    else UPD_VARS(SEL_ALL, SEL_ALL)
}
#undef UPD_VARS
#undef MAXN
#undef MINN

/* The convergence test's passes (ipm._kkt_np) in one pass over the stages and one over the variables
   instead of 10 numpy passes: sz = s z, dlzl = L(dl zl, 0), duzu = U(du zu, 0) and the largest sz,
   dlzl, duzu, |((grad - jtz) - zl) + zu| (the dual residual) and max(0, |rp|) (the primal residual rp,
   NULL: 0) into out[0 .. 4], NaN where an entry is NaN (numpy's max); -inf for an empty max; and the
   Newton matrix's ratios sig = z / s, zl_dl = zl / dl, zu_du = zu / du. k_comp_mu: the largest |sz - mu|,
   |L(dl zl - mu, 0)|, |U(du zu - mu, 0)| (from 0), the barrier error's complementarity (ipm._comp_mu_np). */
#define KKT_VARS(LSEL, USEL) \
    for (long c0 = 0; c0 < size; c0 += BLK) { \
        long len = size - c0 < BLK ? size - c0 : BLK; \
        const double *dlq = dl + c0, *zlq = zl + c0, *duq = du + c0, *zuq = zu + c0, *gq = grad + c0, \
            *tq = jtz + c0; \
        double *aq = dlzl + c0, *bq = duzu + c0, *lq = zl_dl + c0, *uq = zu_du + c0; \
        for (long i = 0; i < len; ++i) { \
            long j = c0 + i; \
            (void)j; \
            aq[i] = LSEL(j, dlq[i] * zlq[i], 0.0); \
            bq[i] = USEL(j, duq[i] * zuq[i], 0.0); \
            e[i] = fabs(((gq[i] - tq[i]) - zlq[i]) + zuq[i]); \
            lq[i] = zlq[i] / dlq[i]; \
            uq[i] = zuq[i] / duq[i]; \
        } \
        m1 = max_nan(aq, len, m1, &n1); \
        m2 = max_nan(bq, len, m2, &n2); \
        m3 = max_nan(e, len, m3, &n3); \
    }
IPM_CLONES
static void k_kkt(long nm, long size, const double *restrict grad, const double *restrict jtz,
                  const double *restrict zl, const double *restrict zu, const double *restrict s,
                  const double *restrict z, const double *restrict rp, const double *restrict dl,
                  const double *restrict du, const unsigned char *restrict hl, const unsigned char *restrict hu,
                  double *restrict sz, double *restrict dlzl, double *restrict duzu, double *restrict sig,
                  double *restrict zl_dl, double *restrict zu_du, double *restrict out) {
    double ninf = -1.0 / 0.0, m0 = ninf, m1 = ninf, m2 = ninf, m3 = ninf, m4 = 0.0, e[BLK];
    int n0 = 0, n1 = 0, n2 = 0, n3 = 0, n4 = 0;
    for (long c0 = 0; c0 < nm; c0 += BLK) {
        long len = nm - c0 < BLK ? nm - c0 : BLK;
        const double *sq = s + c0, *zq = z + c0;
        double *o = sz + c0, *g = sig + c0;
        for (long i = 0; i < len; ++i) {
            o[i] = sq[i] * zq[i];
            g[i] = zq[i] / sq[i];
        }
        m0 = max_nan(o, len, m0, &n0);
        if (rp) {
            const double *r = rp + c0;
            for (long i = 0; i < len; ++i) e[i] = fabs(r[i]);
            m4 = max_nan(e, len, m4, &n4);
        }
    }
    if (hl && hu) KKT_VARS(SEL_L, SEL_U)
    else if (hl) KKT_VARS(SEL_L, SEL_ALL)
    else if (hu) KKT_VARS(SEL_ALL, SEL_U)
    else KKT_VARS(SEL_ALL, SEL_ALL)
    double nan = NAN;  /* positive, as numpy's nan */
    out[0] = n0 ? nan : m0;
    out[1] = n1 ? nan : m1;
    out[2] = n2 ? nan : m2;
    out[3] = n3 ? nan : m3;
    out[4] = n4 ? nan : m4;
}
#undef KKT_VARS

#define COMP_VARS(LSEL, USEL) \
    for (long c0 = 0; c0 < size; c0 += BLK) { \
        long len = size - c0 < BLK ? size - c0 : BLK; \
        const double *dlq = dl + c0, *zlq = zl + c0, *duq = du + c0, *zuq = zu + c0; \
        for (long i = 0; i < len; ++i) { \
            long j = c0 + i; \
            (void)j; \
            e[i] = fabs(LSEL(j, dlq[i] * zlq[i] - mu, 0.0)); \
            f[i] = fabs(USEL(j, duq[i] * zuq[i] - mu, 0.0)); \
        } \
        m1 = max_nan(e, len, m1, &n1); \
        m2 = max_nan(f, len, m2, &n2); \
    }
IPM_CLONES
static void k_comp_mu(long nm, long size, double mu, const double *restrict sz, const double *restrict zl,
                      const double *restrict zu, const double *restrict dl, const double *restrict du,
                      const unsigned char *restrict hl, const unsigned char *restrict hu, double *restrict out) {
    double m0 = 0.0, m1 = 0.0, m2 = 0.0, e[BLK], f[BLK];
    int n0 = 0, n1 = 0, n2 = 0;
    for (long c0 = 0; c0 < nm; c0 += BLK) {
        long len = nm - c0 < BLK ? nm - c0 : BLK;
        const double *q = sz + c0;
        for (long i = 0; i < len; ++i) e[i] = fabs(q[i] - mu);
        m0 = max_nan(e, len, m0, &n0);
    }
    if (hl && hu) COMP_VARS(SEL_L, SEL_U)
    else if (hl) COMP_VARS(SEL_L, SEL_ALL)
    else if (hu) COMP_VARS(SEL_ALL, SEL_U)
    else COMP_VARS(SEL_ALL, SEL_ALL)
    double nan = NAN;  /* positive, as numpy's nan */
    out[0] = n0 ? nan : m0;
    out[1] = n1 ? nan : m1;
    out[2] = n2 ? nan : m2;
}
#undef COMP_VARS

/* Mehrotra's predictor (ipm._predictor_np): the complementarity products at the affine-scaling trial
   point, sz = (s + ap ds) (z + ad dz), dlzl = L((dl + ap dx) (zl + ad dzl), 0), duzu = U((du - ap dx) (zu
   + ad dzu), 0), and the corrections cs = ((ap ad) ds) dz, cl = L(((ap ad) dx) dzl, 0), cu = U((napad dx)
   dzu, 0) (napad = (-ap) ad, the caller's: computed here, gcc takes napad dx as -(ap ad dx), the same
   but for a NaN's sign), in one pass over the stages and one over the variables instead of 20 numpy
   passes. */
#define PRED_VARS(LSEL, USEL) \
    for (long j = 0; j < size; ++j) { \
        dlzl[j] = LSEL(j, (dl[j] + ap * dx[j]) * (zl[j] + ad * dzl[j]), 0.0); \
        duzu[j] = USEL(j, (du[j] - ap * dx[j]) * (zu[j] + ad * dzu[j]), 0.0); \
        cl[j] = LSEL(j, (apad * dx[j]) * dzl[j], 0.0); \
        cu[j] = USEL(j, (napad * dx[j]) * dzu[j], 0.0); \
    }
IPM_CLONES
static void k_predictor(long nm, long size, double ap, double ad, double napad, const double *restrict s, const double *restrict ds,
                        const double *restrict z, const double *restrict dz, const double *restrict dl,
                        const double *restrict dx, const double *restrict zl, const double *restrict dzl,
                        const double *restrict du, const double *restrict zu, const double *restrict dzu,
                        const unsigned char *restrict hl, const unsigned char *restrict hu, double *restrict sz,
                        double *restrict dlzl, double *restrict duzu, double *restrict cs, double *restrict cl,
                        double *restrict cu) {
    double apad = ap * ad;
    for (long q = 0; q < nm; ++q) {
        sz[q] = (s[q] + ap * ds[q]) * (z[q] + ad * dz[q]);
        cs[q] = (apad * ds[q]) * dz[q];
    }
    if (hl && hu) PRED_VARS(SEL_L, SEL_U)
    else if (hl) PRED_VARS(SEL_L, SEL_ALL)
    else if (hu) PRED_VARS(SEL_ALL, SEL_U)
    else PRED_VARS(SEL_ALL, SEL_ALL)
}
#undef PRED_VARS

/* The barrier's products (ipm._log_factors_np): ps[i] = the product of the slacks ss[0][i] ss[1][i] ...
   (in that order; 1 where ms = 0), pb = L(x - lb, 1) U(ub - x, 1), and ext = [the smallest, the largest]
   of 1 and every entry of ps and pb (NaN, both, where an entry is NaN). */
#define LOG_VARS(LSEL, USEL) \
    for (long j = 0; j < size; ++j) pb[j] = LSEL(j, x[j] - lb[j], 1.0) * USEL(j, ub[j] - x[j], 1.0);
static inline void min_max(const double *q, long len, vd4 *lo, vd4 *hi, vl4 *bad, double *l0, double *h0, int *nan) {
    long j = 0;
    for (; j + 4 <= len; j += 4) {
        vd4 v;
        __builtin_memcpy(&v, q + j, sizeof v);
        *bad |= v != v;
        *lo = VSEL(v < *lo, v, *lo);
        *hi = VSEL(v > *hi, v, *hi);
    }
    for (; j < len; ++j) {
        double v = q[j];
        *nan |= v != v;
        *l0 = v < *l0 ? v : *l0;
        *h0 = v > *h0 ? v : *h0;
    }
}
IPM_CLONES
static void k_log_factors(long ms, long m, long size, const double *restrict ss, const double *restrict x,
                          const double *restrict lb, const double *restrict ub, const unsigned char *restrict hl,
                          const unsigned char *restrict hu, double *restrict ps, double *restrict pb,
                          double *restrict ext) {
    if (ms == 0)
        for (long i = 0; i < m; ++i) ps[i] = 1.0;
    else
        for (long i = 0; i < m; ++i) ps[i] = ss[i];
    for (long r = 1; r < ms; ++r) {
        const double *q = ss + r * m;
        for (long i = 0; i < m; ++i) ps[i] = ps[i] * q[i];
    }
    if (hl && hu) LOG_VARS(SEL_L, SEL_U)
    else if (hl) LOG_VARS(SEL_L, SEL_ALL)
    else if (hu) LOG_VARS(SEL_ALL, SEL_U)
    else LOG_VARS(SEL_ALL, SEL_ALL)
    vd4 lo = {1.0, 1.0, 1.0, 1.0}, hi = lo;
    vl4 bad = {0, 0, 0, 0};
    double l0 = 1.0, h0 = 1.0;
    int nan = 0;
    min_max(ps, m, &lo, &hi, &bad, &l0, &h0, &nan);
    min_max(pb, size, &lo, &hi, &bad, &l0, &h0, &nan);
    for (int k = 0; k < 4; ++k) {
        nan |= bad[k] != 0;
        l0 = lo[k] < l0 ? lo[k] : l0;
        h0 = hi[k] > h0 ? hi[k] : h0;
    }
    ext[0] = nan ? NAN : l0;
    ext[1] = nan ? NAN : h0;
}
#undef LOG_VARS
#undef SEL_ALL
#undef SEL_L
#undef SEL_U

/* The exported functions take the numpy arrays themselves (ctypes.py_object: no conversion, where
   ndarray.ctypes.data costs 1-4 us an array) and check them here: an exact numpy.ndarray (its type
   object, given once to ipm_init with None's), float64 in the native byte order (bool for the
   masks), of the expected shape, C-contiguous (the stage arrays: unit stride along the samples), the
   outputs writeable; None for an optional argument. The fields are read at the offsets of numpy's
   PyArrayObject_fields (data, nd, dimensions, strides, descr, flags; the descriptor's byte order
   and type_num), which ipm_probe reports for the Python side to verify once against numpy's own
   attributes before any kernel is used. Each returns 0, or which check failed first: 1 the sizes
   (n, p, ms), 2 .. the array arguments in their order (then 1 + the number of arrays: no memory). */
static const void *PY_NONE, *PY_NDARRAY;
void ipm_init(const void *none, const void *ndarray) { PY_NONE = none; PY_NDARRAY = ndarray; }
#define F_TYPE(o) (*(const void *const *)((const char *)(o) + 8))
#define F_DATA(o) (*(char *const *)((const char *)(o) + 16))
#define F_ND(o) (*(const int *)((const char *)(o) + 24))
#define F_DIMS(o) (*(const long *const *)((const char *)(o) + 32))
#define F_STRIDES(o) (*(const long *const *)((const char *)(o) + 40))
#define F_DESCR(o) (*(const char *const *)((const char *)(o) + 56))
#define F_FLAGS(o) (*(const int *)((const char *)(o) + 64))
#define NPY_C_CONTIGUOUS 0x0001
#define NPY_WRITEABLE 0x0400

/* data, nd, the first two dimensions and strides, flags, type_num, byte order of an array */
void ipm_probe(const void *o, long *out) {
    const char *d = F_DESCR(o);
    int nd = F_ND(o);
    out[0] = (long)F_DATA(o);
    out[1] = nd;
    out[2] = nd > 0 ? F_DIMS(o)[0] : -1;
    out[3] = nd > 1 ? F_DIMS(o)[1] : -1;
    out[4] = nd > 0 ? F_STRIDES(o)[0] : -1;
    out[5] = nd > 1 ? F_STRIDES(o)[1] : -1;
    out[6] = F_FLAGS(o);
    out[7] = *(const int *)(d + 28);
    out[8] = d[26];
    out[9] = F_TYPE(o) == PY_NDARRAY;
}

static int is_arr(const void *o, int type_num) {
    if (F_TYPE(o) != PY_NDARRAY) return 0;
    const char *d = F_DESCR(o);
    return *(const int *)(d + 28) == type_num && (type_num == 0 || d[26] == '=' || d[26] == '<');
}

/* a C-contiguous float64 array (d0,) (d1 < 0) or (d0, d1); None where opt; writeable where out */
static int dense(const void *o, long d0, long d1, int opt, int out, double **ptr) {
    if (o == PY_NONE) { *ptr = NULL; return opt; }
    if (!is_arr(o, 12) || !(F_FLAGS(o) & NPY_C_CONTIGUOUS) || (out && !(F_FLAGS(o) & NPY_WRITEABLE))) return 0;
    const long *dims = F_DIMS(o);
    if (d1 < 0 ? (F_ND(o) != 1 || dims[0] != d0) : (F_ND(o) != 2 || dims[0] != d0 || dims[1] != d1)) return 0;
    *ptr = (double *)F_DATA(o);
    return 1;
}

static int bmask(const void *o, long d0, const unsigned char **ptr) {
    if (o == PY_NONE) { *ptr = NULL; return 1; }
    if (!is_arr(o, 0) || !(F_FLAGS(o) & NPY_C_CONTIGUOUS) || F_ND(o) != 1 || F_DIMS(o)[0] != d0) return 0;
    *ptr = (const unsigned char *)F_DATA(o);
    return 1;
}

/* a float64 array (d0, d1, m), the samples at unit stride: its data and first two strides (doubles) */
static int stage3(const void *o, long d0, long d1, long m, const double **ptr, long *s0, long *s1) {
    if (!is_arr(o, 12) || F_ND(o) != 3) return 0;
    const long *dims = F_DIMS(o), *st = F_STRIDES(o);
    if (dims[0] != d0 || dims[1] != d1 || dims[2] != m || st[0] % 8 || st[1] % 8 || (m > 1 && st[2] != 8)) return 0;
    *ptr = (const double *)F_DATA(o);
    *s0 = st[0] / 8;
    *s1 = st[1] / 8;
    return 1;
}

#define NEED(k, cond) do { if (!(cond)) return k; } while (0)

long ipm_band(long n, long p, long ms, const void *oJ, const void *oH, const void *osig, const void *ozl_dl,
              const void *ozu_du, const void *ohl, const void *ohu, const void *oband, const void *otop) {
    long w = 3 * p, m = n + 2, size = n * p, j0, j1, h0, h1;
    const double *J, *H;
    double *sig, *zl_dl, *zu_du, *band, *top;
    const unsigned char *hl, *hu;
    NEED(1, n >= 0 && p >= 1 && ms >= 0);
    NEED(2, stage3(oJ, ms, w, m, &J, &j0, &j1));
    NEED(3, stage3(oH, w, w, m, &H, &h0, &h1));
    NEED(4, dense(osig, ms, m, 0, 0, &sig));
    NEED(5, dense(ozl_dl, size, -1, 0, 0, &zl_dl));
    NEED(6, dense(ozu_du, size, -1, 0, 0, &zu_du));
    NEED(7, bmask(ohl, size, &hl));
    NEED(8, bmask(ohu, size, &hu));
    NEED(9, dense(oband, w, size, 0, 1, &band));
    NEED(10, dense(otop, 1, -1, 0, 1, &top));
    double *e = malloc(sizeof(double) * (m > 0 ? m : 1));
    NEED(11, e != NULL);
    top[0] = k_band(n, p, ms, J, j0, j1, H, h0, h1, sig, zl_dl, zu_du, hl, hu, band, e);
    free(e);
    return 0;
}

long ipm_jt(long n, long p, long ms, const void *oJ, const void *ov, const void *oout) {
    long w = 3 * p, m = n + 2, size = n * p, j0, j1;
    const double *J;
    double *v, *out;
    NEED(1, n >= 0 && p >= 1 && ms >= 0);
    NEED(2, stage3(oJ, ms, w, m, &J, &j0, &j1));
    NEED(3, dense(ov, ms, m, 0, 0, &v));
    NEED(4, dense(oout, size, -1, 0, 1, &out));
    double *e = malloc(sizeof(double) * (m > 0 ? m : 1));
    NEED(5, e != NULL);
    jt_scatter(n, p, ms, J, j0, j1, v, out, e);
    free(e);
    return 0;
}

long ipm_rhs(long n, long p, long ms, const void *oJ, const void *ograd, double mu, const void *ocs,
             const void *os, const void *osig, const void *or_, const void *ocl, const void *ocu,
             const void *odl, const void *odu, const void *ohl, const void *ohu, const void *omcs,
             const void *ov, const void *omcl, const void *omcu, const void *orhs) {
    long w = 3 * p, m = n + 2, size = n * p, j0, j1;
    const double *J;
    double *grad, *cs, *s, *sig, *r, *cl, *cu, *dl, *du, *mcs, *v, *mcl, *mcu, *rhs;
    const unsigned char *hl, *hu;
    NEED(1, n >= 0 && p >= 1 && ms >= 0);
    NEED(2, stage3(oJ, ms, w, m, &J, &j0, &j1));
    NEED(3, dense(ograd, size, -1, 0, 0, &grad));
    NEED(4, dense(ocs, ms, m, 1, 0, &cs));
    NEED(5, dense(os, ms, m, 0, 0, &s));
    NEED(6, dense(osig, ms, m, 0, 0, &sig));
    NEED(7, dense(or_, ms, m, 1, 0, &r));
    NEED(8, dense(ocl, size, -1, 1, 0, &cl));
    NEED(9, dense(ocu, size, -1, 1, 0, &cu));
    NEED(10, dense(odl, size, -1, 0, 0, &dl));
    NEED(11, dense(odu, size, -1, 0, 0, &du));
    NEED(12, bmask(ohl, size, &hl));
    NEED(13, bmask(ohu, size, &hu));
    NEED(14, dense(omcs, ms, m, 0, 1, &mcs));
    NEED(15, dense(ov, ms, m, r == NULL, 1, &v));
    NEED(16, dense(omcl, size, -1, 0, 1, &mcl));
    NEED(17, dense(omcu, size, -1, 0, 1, &mcu));
    NEED(18, dense(orhs, size, -1, 0, 1, &rhs));
    double *e = malloc(sizeof(double) * (m > 0 ? m : 1));
    NEED(19, e != NULL);
    k_rhs(n, p, ms, J, j0, j1, grad, mu, cs, s, sig, r, cl, cu, dl, du, hl, hu, mcs, v, mcl, mcu, rhs, e);
    free(e);
    return 0;
}

long ipm_step(long n, long p, long ms, const void *oJ, const void *odx, const void *oc, const void *os,
              const void *oz, const void *osig, const void *omcs, const void *ozl, const void *ozu,
              const void *odl, const void *odu, const void *omcl, const void *omcu, const void *ozl_dl,
              const void *ozu_du, const void *ohl, const void *ohu, const void *oJdx, const void *ods,
              const void *odz, const void *odzl, const void *odzu, const void *omins, const void *oqs,
              const void *oql, const void *oqu) {
    long w = 3 * p, m = n + 2, size = n * p, j0, j1;
    const double *J;
    double *dx, *c, *s, *z, *sig, *mcs, *zl, *zu, *dl, *du, *mcl, *mcu, *zl_dl, *zu_du;
    double *Jdx, *ds, *dz, *dzl, *dzu, *mins, *qs, *ql, *qu;
    const unsigned char *hl, *hu;
    NEED(1, n >= 0 && p >= 1 && ms >= 0);
    NEED(2, stage3(oJ, ms, w, m, &J, &j0, &j1));
    NEED(3, dense(odx, size, -1, 0, 0, &dx));
    NEED(4, dense(oc, ms, m, 0, 0, &c));
    NEED(5, dense(os, ms, m, 0, 0, &s));
    NEED(6, dense(oz, ms, m, 0, 0, &z));
    NEED(7, dense(osig, ms, m, 0, 0, &sig));
    NEED(8, dense(omcs, ms, m, 1, 0, &mcs));
    NEED(9, dense(ozl, size, -1, 0, 0, &zl));
    NEED(10, dense(ozu, size, -1, 0, 0, &zu));
    NEED(11, dense(odl, size, -1, 0, 0, &dl));
    NEED(12, dense(odu, size, -1, 0, 0, &du));
    NEED(13, dense(omcl, size, -1, 1, 0, &mcl));
    NEED(14, dense(omcu, size, -1, 1, 0, &mcu));
    NEED(15, dense(ozl_dl, size, -1, 0, 0, &zl_dl));
    NEED(16, dense(ozu_du, size, -1, 0, 0, &zu_du));
    NEED(17, bmask(ohl, size, &hl));
    NEED(18, bmask(ohu, size, &hu));
    NEED(19, dense(oJdx, ms, m, 0, 1, &Jdx));
    NEED(20, dense(ods, ms, m, 0, 1, &ds));
    NEED(21, dense(odz, ms, m, 0, 1, &dz));
    NEED(22, dense(odzl, size, -1, 0, 1, &dzl));
    NEED(23, dense(odzu, size, -1, 0, 1, &dzu));
    NEED(24, dense(omins, 6, -1, 0, 1, &mins));
    NEED(25, dense(oqs, ms, m, 0, 1, &qs));
    NEED(26, dense(oql, size, -1, 0, 1, &ql));
    NEED(27, dense(oqu, size, -1, 0, 1, &qu));
    double *dpad = malloc(sizeof(double) * (n + 4) * p);
    NEED(28, dpad != NULL);
    k_step(n, p, ms, J, j0, j1, dx, c, s, z, sig, mcs, zl, zu, dl, du, mcl, mcu, zl_dl, zu_du, hl, hu, Jdx, ds,
           dz, dzl, dzu, mins, qs, ql, qu, dpad);
    free(dpad);
    return 0;
}

long ipm_update(long n, long p, long ms, double ad, double mu, double ks, double ksmu, const void *oz,
                const void *odz, const void *os, const void *ozl, const void *odzl, const void *ozu,
                const void *odzu, const void *ox, const void *olb, const void *oub, const void *ohl,
                const void *ohu, const void *ozo, const void *ozlo, const void *ozuo, const void *odl,
                const void *odu) {
    long m = n + 2, size = n * p;
    double *z, *dz, *s, *zl, *dzl, *zu, *dzu, *x, *lb, *ub, *zo, *zlo, *zuo, *dl, *du;
    const unsigned char *hl, *hu;
    NEED(1, n >= 0 && p >= 1 && ms >= 0);
    NEED(2, dense(oz, ms, m, 0, 0, &z));
    NEED(3, dense(odz, ms, m, 0, 0, &dz));
    NEED(4, dense(os, ms, m, 0, 0, &s));
    NEED(5, dense(ozl, size, -1, 0, 0, &zl));
    NEED(6, dense(odzl, size, -1, 0, 0, &dzl));
    NEED(7, dense(ozu, size, -1, 0, 0, &zu));
    NEED(8, dense(odzu, size, -1, 0, 0, &dzu));
    NEED(9, dense(ox, size, -1, 0, 0, &x));
    NEED(10, dense(olb, size, -1, 0, 0, &lb));
    NEED(11, dense(oub, size, -1, 0, 0, &ub));
    NEED(12, bmask(ohl, size, &hl));
    NEED(13, bmask(ohu, size, &hu));
    NEED(14, dense(ozo, ms, m, 0, 1, &zo));
    NEED(15, dense(ozlo, size, -1, 0, 1, &zlo));
    NEED(16, dense(ozuo, size, -1, 0, 1, &zuo));
    NEED(17, dense(odl, size, -1, 0, 1, &dl));
    NEED(18, dense(odu, size, -1, 0, 1, &du));
    k_update(ms * m, size, ad, mu, ks, ksmu, z, dz, s, zl, dzl, zu, dzu, x, lb, ub, hl, hu, zo, zlo, zuo, dl, du);
    return 0;
}

long ipm_kkt(long n, long p, long ms, const void *ograd, const void *ojtz, const void *ozl, const void *ozu,
             const void *os, const void *oz, const void *orp, const void *odl, const void *odu, const void *ohl,
             const void *ohu, const void *osz, const void *odlzl, const void *oduzu, const void *osig,
             const void *ozl_dl, const void *ozu_du, const void *oout) {
    long m = n + 2, size = n * p;
    double *grad, *jtz, *zl, *zu, *s, *z, *rp, *dl, *du, *sz, *dlzl, *duzu, *sig, *zl_dl, *zu_du, *out;
    const unsigned char *hl, *hu;
    NEED(1, n >= 0 && p >= 1 && ms >= 0);
    NEED(2, dense(ograd, size, -1, 0, 0, &grad));
    NEED(3, dense(ojtz, size, -1, 0, 0, &jtz));
    NEED(4, dense(ozl, size, -1, 0, 0, &zl));
    NEED(5, dense(ozu, size, -1, 0, 0, &zu));
    NEED(6, dense(os, ms, m, 0, 0, &s));
    NEED(7, dense(oz, ms, m, 0, 0, &z));
    NEED(8, dense(orp, ms, m, 1, 0, &rp));
    NEED(9, dense(odl, size, -1, 0, 0, &dl));
    NEED(10, dense(odu, size, -1, 0, 0, &du));
    NEED(11, bmask(ohl, size, &hl));
    NEED(12, bmask(ohu, size, &hu));
    NEED(13, dense(osz, ms, m, 0, 1, &sz));
    NEED(14, dense(odlzl, size, -1, 0, 1, &dlzl));
    NEED(15, dense(oduzu, size, -1, 0, 1, &duzu));
    NEED(16, dense(osig, ms, m, 0, 1, &sig));
    NEED(17, dense(ozl_dl, size, -1, 0, 1, &zl_dl));
    NEED(18, dense(ozu_du, size, -1, 0, 1, &zu_du));
    NEED(19, dense(oout, 5, -1, 0, 1, &out));
    k_kkt(ms * m, size, grad, jtz, zl, zu, s, z, rp, dl, du, hl, hu, sz, dlzl, duzu, sig, zl_dl, zu_du, out);
    return 0;
}

long ipm_comp_mu(long n, long p, long ms, double mu, const void *osz, const void *ozl, const void *ozu,
                 const void *odl, const void *odu, const void *ohl, const void *ohu, const void *oout) {
    long m = n + 2, size = n * p;
    double *sz, *zl, *zu, *dl, *du, *out;
    const unsigned char *hl, *hu;
    NEED(1, n >= 0 && p >= 1 && ms >= 0);
    NEED(2, dense(osz, ms, m, 0, 0, &sz));
    NEED(3, dense(ozl, size, -1, 0, 0, &zl));
    NEED(4, dense(ozu, size, -1, 0, 0, &zu));
    NEED(5, dense(odl, size, -1, 0, 0, &dl));
    NEED(6, dense(odu, size, -1, 0, 0, &du));
    NEED(7, bmask(ohl, size, &hl));
    NEED(8, bmask(ohu, size, &hu));
    NEED(9, dense(oout, 3, -1, 0, 1, &out));
    k_comp_mu(ms * m, size, mu, sz, zl, zu, dl, du, hl, hu, out);
    return 0;
}

long ipm_predictor(long n, long p, long ms, double ap, double ad, double napad, const void *os, const void *ods, const void *oz,
                   const void *odz, const void *odl, const void *odx, const void *ozl, const void *odzl,
                   const void *odu, const void *ozu, const void *odzu, const void *ohl, const void *ohu,
                   const void *osz, const void *odlzl, const void *oduzu, const void *ocs, const void *ocl,
                   const void *ocu) {
    long m = n + 2, size = n * p;
    double *s, *ds, *z, *dz, *dl, *dx, *zl, *dzl, *du, *zu, *dzu, *sz, *dlzl, *duzu, *cs, *cl, *cu;
    const unsigned char *hl, *hu;
    NEED(1, n >= 0 && p >= 1 && ms >= 0);
    NEED(2, dense(os, ms, m, 0, 0, &s));
    NEED(3, dense(ods, ms, m, 0, 0, &ds));
    NEED(4, dense(oz, ms, m, 0, 0, &z));
    NEED(5, dense(odz, ms, m, 0, 0, &dz));
    NEED(6, dense(odl, size, -1, 0, 0, &dl));
    NEED(7, dense(odx, size, -1, 0, 0, &dx));
    NEED(8, dense(ozl, size, -1, 0, 0, &zl));
    NEED(9, dense(odzl, size, -1, 0, 0, &dzl));
    NEED(10, dense(odu, size, -1, 0, 0, &du));
    NEED(11, dense(ozu, size, -1, 0, 0, &zu));
    NEED(12, dense(odzu, size, -1, 0, 0, &dzu));
    NEED(13, bmask(ohl, size, &hl));
    NEED(14, bmask(ohu, size, &hu));
    NEED(15, dense(osz, ms, m, 0, 1, &sz));
    NEED(16, dense(odlzl, size, -1, 0, 1, &dlzl));
    NEED(17, dense(oduzu, size, -1, 0, 1, &duzu));
    NEED(18, dense(ocs, ms, m, 0, 1, &cs));
    NEED(19, dense(ocl, size, -1, 0, 1, &cl));
    NEED(20, dense(ocu, size, -1, 0, 1, &cu));
    k_predictor(ms * m, size, ap, ad, napad, s, ds, z, dz, dl, dx, zl, dzl, du, zu, dzu, hl, hu, sz, dlzl, duzu, cs, cl, cu);
    return 0;
}

long ipm_log_factors(long n, long p, long ms, const void *oss, const void *ox, const void *olb, const void *oub,
                     const void *ohl, const void *ohu, const void *ops, const void *opb, const void *oext) {
    long m = n + 2, size = n * p;
    double *ss, *x, *lb, *ub, *ps, *pb, *ext;
    const unsigned char *hl, *hu;
    NEED(1, n >= 0 && p >= 1 && ms >= 0);
    NEED(2, dense(oss, ms, m, 0, 0, &ss));
    NEED(3, dense(ox, size, -1, 0, 0, &x));
    NEED(4, dense(olb, size, -1, 0, 0, &lb));
    NEED(5, dense(oub, size, -1, 0, 0, &ub));
    NEED(6, bmask(ohl, size, &hl));
    NEED(7, bmask(ohu, size, &hu));
    NEED(8, dense(ops, m, -1, 0, 1, &ps));
    NEED(9, dense(opb, size, -1, 0, 1, &pb));
    NEED(10, dense(oext, 2, -1, 0, 1, &ext));
    k_log_factors(ms, m, size, ss, x, lb, ub, hl, hu, ps, pb, ext);
    return 0;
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


class Kernels:
    """The interior point's fused elementwise passes (:data:`_BANDED_SRC`'s ipm_band, ipm_jt,
    ipm_rhs, ipm_step, ipm_update, ipm_kkt, ipm_comp_mu, ipm_predictor, ipm_log_factors): each the numpy
    function of
    :mod:`vicopt.designer.ipm` it replaces (``_band_np``, ``_rhs_np``, ``_step_np``, the J^T v
    scatter, ``_update_np``, ``_kkt_np``, ``_comp_mu_np``, ``_predictor_np``, ``_log_factors_np``), with the same
    operations in the
    same order (tested bit for bit against them). The stage arrays J (ms, 3p, n + 2) and H (3p, 3p,
    n + 2) may have any strides but a unit one along the samples (the stage derivatives' are
    transposed views); the other arrays are C-contiguous float64 ((ms, n + 2) per stage, (n p,)
    per variable), the masks (n p,) bool or None (every bound finite). The arrays are passed as
    Python objects and checked in C (type, dtype, shape, layout: ValueError naming the argument):
    ndarray.ctypes.data costs 1-4 us an array, 24 of them a call. The C code reads numpy's array
    struct at fixed offsets, which :func:`kernels` verifies first (:meth:`probe_ok`)."""

    def __init__(self, lib: ctypes.CDLL):
        obj, L_, d = ctypes.py_object, ctypes.c_long, ctypes.c_double
        lib.ipm_init.restype, lib.ipm_probe.restype = None, None
        lib.ipm_init.argtypes = [obj, obj]
        lib.ipm_probe.argtypes = [obj, ctypes.c_void_p]
        lib.ipm_init(None, np.ndarray)
        self._lib = lib
        self._band, self._jt, self._rhs, self._step = lib.ipm_band, lib.ipm_jt, lib.ipm_rhs, lib.ipm_step
        self._update, self._kkt, self._comp_mu = lib.ipm_update, lib.ipm_kkt, lib.ipm_comp_mu
        self._predictor, self._log_factors = lib.ipm_predictor, lib.ipm_log_factors
        for f, args in ((self._band, [obj] * 9), (self._jt, [obj] * 3), (self._rhs, [obj, obj, d] + [obj] * 15),
                        (self._step, [obj] * 26), (self._update, [d] * 4 + [obj] * 17), (self._kkt, [obj] * 18),
                        (self._comp_mu, [d] + [obj] * 8), (self._predictor, [d, d, d] + [obj] * 19),
                        (self._log_factors, [obj] * 9)):
            f.restype = L_
            f.argtypes = [L_, L_, L_] + args

    def probe_ok(self) -> bool:
        """Whether the C side reads numpy's arrays as numpy does (data, shape, strides, flags,
        dtype, byte order, type) on a few arrays."""
        tests = [np.zeros((3, 5)), np.zeros((3, 3, 7)).transpose(1, 0, 2), np.zeros(4, bool),
                 np.zeros(3, np.float32), np.zeros(3, ">f8"), np.zeros((2, 4))[:, ::2]]
        out = np.zeros(10, dtype=np.int64)
        for a in tests:
            self._lib.ipm_probe(a, out.ctypes.data)
            want = [a.ctypes.data, a.ndim, a.shape[0], a.shape[1] if a.ndim > 1 else -1, a.strides[0],
                    a.strides[1] if a.ndim > 1 else -1, None, a.dtype.num, ord(a.dtype.byteorder), 1]
            got = out.tolist()
            if [g for g, w in zip(got, want, strict=True) if w is not None] != [w for w in want if w is not None]:
                return False
            if bool(got[6] & 0x1) != a.flags.c_contiguous or bool(got[6] & 0x400) != a.flags.writeable:
                return False
        return True

    @staticmethod
    def _rows(a) -> int:
        """The first dimension of an array (-1 otherwise: refused in C as argument 1)."""
        return a.shape[0] if isinstance(a, np.ndarray) and a.ndim else -1

    @staticmethod
    def _ok(code: int, name: str) -> None:
        if code:
            raise ValueError(f"{name}: argument {code} has the wrong type, shape or layout")

    def band(self, n: int, p: int, J, H, sig, zl_dl, zu_du, hl, hu) -> tuple:
        """(band, max |band[0]|) of ``ipm._band_np``: the lower band (3p, n p).

        Parameters
        ----------
        n, p : int
            Samples and variables per sample.
        J, H : ndarray, (ms, 3p, n + 2) and (3p, 3p, n + 2)
            The stages' constraint Jacobians and Lagrangian Hessians (normalised units).
        sig, zl_dl, zu_du : ndarray, (ms, n + 2), (n p,), (n p,)
            z / s and the bounds' zl / (x - lb), zu / (ub - x).
        hl, hu : ndarray of bool, (n p,), or None
            Where the bounds are finite (None: everywhere).
        """
        out, top = np.empty((3 * p, n * p)), np.empty(1)
        self._ok(self._band(n, p, self._rows(sig), J, H, sig, zl_dl, zu_du, hl, hu, out, top), "band")
        return out, float(top[0])

    def jt(self, n: int, p: int, J, v) -> np.ndarray:
        """scatter_vec(einsum("rai,ri->ai", J, v)), (n p,): J^T v summed onto the variables.

        Parameters
        ----------
        n, p : int
            Samples and variables per sample.
        J : ndarray, (ms, 3p, n + 2)
            The stages' constraint Jacobians.
        v : ndarray, (ms, n + 2)
            Per-stage multipliers (e.g. z).
        """
        out = np.empty(n * p)
        self._ok(self._jt(n, p, self._rows(v), J, v, out), "jt")
        return out

    def rhs(self, n: int, p: int, J, grad, mu: float, cs, s, sig, r, cl, cu, dl, du, hl, hu) -> tuple:
        """(rhs, mcs, mcl, mcu) of ``ipm._rhs_np``: the condensed Newton right-hand side.

        Parameters
        ----------
        n, p : int
            Samples and variables per sample.
        J : ndarray, (ms, 3p, n + 2)
        grad : ndarray, (n p,)
            The objective's gradient.
        mu : float
            Barrier parameter.
        cs, cl, cu : ndarray or None
            Mehrotra's corrections of s z (ms, n + 2), (x - lb) zl and (ub - x) zu (n p,); None: 0.
        s, sig : ndarray, (ms, n + 2)
            Slacks and z / s.
        r : ndarray, (ms, n + 2), or None
            Primal residual c - s (None: 0).
        dl, du : ndarray, (n p,)
            x - lb and ub - x (1 where the bound is infinite).
        hl, hu : ndarray of bool, (n p,), or None
            Where the bounds are finite (None: everywhere).
        """
        ms = self._rows(s)
        mcs, mcl, mcu, out = np.empty((max(ms, 0), n + 2)), np.empty(n * p), np.empty(n * p), np.empty(n * p)
        v = None if r is None else np.empty(mcs.shape)
        self._ok(self._rhs(n, p, ms, J, grad, float(mu), cs, s, sig, r, cl, cu, dl, du, hl, hu, mcs, v, mcl,
                           mcu, out), "rhs")
        return out, mcs, mcl, mcu

    def step(self, n: int, p: int, J, dx, c, s, z, sig, mcs, zl, zu, dl, du, mcl, mcu, zl_dl, zu_du,
             hl, hu) -> tuple:
        """(Jdx, ds, dz, dzl, dzu, mins, qs, ql, qu) of ``ipm._step_np``: the step of s and of the
        multipliers from dx, the smallest ratios of the fraction to the boundary and the ratios ds / s,
        L(dx / dl, 0), U(dx / du, 0) of the barrier's directional derivative.

        Parameters
        ----------
        n, p : int
            Samples and variables per sample.
        J : ndarray, (ms, 3p, n + 2)
        dx : ndarray, (n p,)
            The step of x.
        c, s, z, sig : ndarray, (ms, n + 2)
            Constraint values, slacks, multipliers, z / s.
        mcs, mcl, mcu : ndarray or None
            (mu - cs) / s (ms, n + 2), (mu - cl) / dl, (mu - cu) / du (n p,); None: the affine step.
        zl, zu, dl, du, zl_dl, zu_du : ndarray, (n p,)
            Bound multipliers, distances and their ratios.
        hl, hu : ndarray of bool, (n p,), or None
            Where the bounds are finite (None: everywhere).
        """
        ms = self._rows(s)
        Jdx, ds, dz, qs = (np.empty((max(ms, 0), n + 2)) for _ in range(4))
        dzl, dzu, mins, ql, qu = np.empty(n * p), np.empty(n * p), np.empty(6), np.empty(n * p), np.empty(n * p)
        self._ok(self._step(n, p, ms, J, dx, c, s, z, sig, mcs, zl, zu, dl, du, mcl, mcu, zl_dl, zu_du,
                            hl, hu, Jdx, ds, dz, dzl, dzu, mins, qs, ql, qu), "step")
        return Jdx, ds, dz, dzl, dzu, mins, qs, ql, qu

    def update(self, n: int, p: int, ad: float, mu: float, ks: float, z, dz, s, zl, dzl, zu, dzu, x, lb, ub,
               hl, hu) -> tuple:
        """(z, zl, zu, dl, du) of ``ipm._update_np``: the multipliers after the step ad (dz, dzl, dzu)
        kept within [mu / (ks s), ks mu / s] (likewise zl, zu with the bound distances), and the
        distances dl = x - lb, du = ub - x (1 where the bound is infinite) of the new x.

        Parameters
        ----------
        n, p : int
            Samples and variables per sample.
        ad : float
            The dual step length.
        mu, ks : float
            Barrier parameter and the safeguard's factor kappa_sigma.
        z, dz, s : ndarray, (ms, n + 2)
            Multipliers, their step and the new slacks.
        zl, dzl, zu, dzu, x, lb, ub : ndarray, (n p,)
            Bound multipliers and their steps, the new x and the bounds (normalised units).
        hl, hu : ndarray of bool, (n p,), or None
            Where the bounds are finite (None: everywhere).
        """
        ms = self._rows(s)
        zo = np.empty((max(ms, 0), n + 2))
        zlo, zuo, dl, du = (np.empty(n * p) for _ in range(4))
        self._ok(self._update(n, p, ms, float(ad), float(mu), float(ks), float(ks * mu), z, dz, s, zl, dzl, zu,
                              dzu, x, lb, ub, hl, hu, zo, zlo, zuo, dl, du), "update")
        return zo, zlo, zuo, dl, du

    def kkt(self, n: int, p: int, grad, jtz, zl, zu, s, z, rp, dl, du, hl, hu) -> tuple:
        """(sz, dlzl, duzu, maxima, sig, zl_dl, zu_du) of ``ipm._kkt_np``: s z, L(dl zl, 0), U(du zu, 0),
        the largest entries of those three, of |grad - jtz - zl + zu| and max(0, |rp|) (NaN where one is
        NaN), and the Newton matrix's ratios z / s, zl / dl, zu / du.

        Parameters
        ----------
        n, p : int
            Samples and variables per sample.
        grad, jtz, zl, zu, dl, du : ndarray, (n p,)
            The objective's gradient, J^T z, bound multipliers and distances (normalised units).
        s, z : ndarray, (ms, n + 2)
            Slacks and multipliers.
        rp : ndarray, (ms, n + 2), or None
            The primal residual c - s (None: 0).
        hl, hu : ndarray of bool, (n p,), or None
            Where the bounds are finite (None: everywhere).
        """
        ms = self._rows(s)
        sz, sig = np.empty((max(ms, 0), n + 2)), np.empty((max(ms, 0), n + 2))
        dlzl, duzu, zl_dl, zu_du, out = np.empty(n * p), np.empty(n * p), np.empty(n * p), np.empty(n * p), np.empty(5)
        self._ok(self._kkt(n, p, ms, grad, jtz, zl, zu, s, z, rp, dl, du, hl, hu, sz, dlzl, duzu, sig, zl_dl, zu_du,
                           out), "kkt")
        return sz, dlzl, duzu, out.tolist(), sig, zl_dl, zu_du

    def comp_mu(self, n: int, p: int, mu: float, sz, zl, zu, dl, du, hl, hu) -> list:
        """The largest |sz - mu|, |L(dl zl - mu, 0)|, |U(du zu - mu, 0)| (from 0; NaN where one is NaN):
        ``ipm._comp_mu_np``'s three maxima.

        Parameters
        ----------
        n, p : int
            Samples and variables per sample.
        mu : float
            Barrier parameter.
        sz : ndarray, (ms, n + 2)
            The products s z.
        zl, zu, dl, du : ndarray, (n p,)
            Bound multipliers and distances (normalised units).
        hl, hu : ndarray of bool, (n p,), or None
            Where the bounds are finite (None: everywhere).
        """
        ms = self._rows(sz)
        out = np.empty(3)
        self._ok(self._comp_mu(n, p, ms, float(mu), sz, zl, zu, dl, du, hl, hu, out), "comp_mu")
        return out.tolist()


    def predictor(self, n: int, p: int, ap: float, ad: float, s, ds, z, dz, dl, dx, zl, dzl, du, zu, dzu,
                  hl, hu) -> tuple:
        """(sz, dlzl, duzu, cs, cl, cu) of ``ipm._predictor_np``: Mehrotra's predictor, the complementarity
        products at the affine-scaling trial point (steps ap, ad) and the second-order corrections.

        Parameters
        ----------
        n, p : int
            Samples and variables per sample.
        ap, ad : float
            The affine step's primal and dual lengths.
        s, ds, z, dz : ndarray, (ms, n + 2)
            Slacks, multipliers and their affine steps.
        dl, dx, zl, dzl, du, zu, dzu : ndarray, (n p,)
            Bound distances, the affine step of x, bound multipliers and their affine steps.
        hl, hu : ndarray of bool, (n p,), or None
            Where the bounds are finite (None: everywhere).
        """
        ms = self._rows(s)
        sz, cs = np.empty((max(ms, 0), n + 2)), np.empty((max(ms, 0), n + 2))
        dlzl, duzu, cl, cu = (np.empty(n * p) for _ in range(4))
        self._ok(self._predictor(n, p, ms, float(ap), float(ad), float(-ap * ad), s, ds, z, dz, dl, dx, zl, dzl, du, zu, dzu, hl, hu,
                                 sz, dlzl, duzu, cs, cl, cu), "predictor")
        return sz, dlzl, duzu, cs, cl, cu

    def log_factors(self, n: int, p: int, ss, x, lb, ub, hl, hu) -> tuple:
        """(ps, pb, lo, hi) of ``ipm._log_factors_np``: the barrier's products, each stage's slacks' and
        each variable's two bound distances', and the smallest and largest of 1 and their entries (NaN
        where one is NaN).

        Parameters
        ----------
        n, p : int
            Samples and variables per sample.
        ss : ndarray, (ms, n + 2)
            Slacks.
        x, lb, ub : ndarray, (n p,)
            The point and its bounds (normalised units).
        hl, hu : ndarray of bool, (n p,), or None
            Where the bounds are finite (None: everywhere).
        """
        ms = self._rows(ss)
        ps, pb, ext = np.empty(n + 2), np.empty(n * p), np.empty(2)
        self._ok(self._log_factors(n, p, ms, ss, x, lb, ub, hl, hu, ps, pb, ext), "log_factors")
        return ps, pb, float(ext[0]), float(ext[1])

def kernels() -> Optional[Kernels]:
    """The interior point's fused passes (:class:`Kernels`) where the C replay is available
    (:func:`enabled`, :func:`library`) and reads numpy's arrays as numpy does
    (:meth:`Kernels.probe_ok`), else None."""
    if not enabled():
        return None
    lib = library(_BANDED_SRC)
    if lib is None:
        return None
    k = Kernels(lib)
    return k if k.probe_ok() else None
