"""Evaluate a scalar-stage CasADi SX function over many samples at once, with numpy.

CasADi's own ``map`` evaluates fast, but converting numpy arrays to and from ``DM`` costs about
100 ns per element, more than the evaluation. :class:`VectorFunction` instead replays the SX
function's instruction list (``Function.instruction_*``), one numpy ufunc per instruction on
arrays of length n (all samples), writing into a preallocated work array: no conversion, no
Python loop over samples. The instructions are compiled once into a straight-line Python
function (:func:`_compile`: no dispatch per instruction; the stage derivatives of a
1,284-sample window 0.46 -> 0.28 ms a call); an output's value is computed into its output row
(:func:`_direct_outputs`, no copy). The replay follows CasADi's semantics: fmin/fmax ignore a NaN operand
(``np.fmin``/``np.fmax``, not ``np.minimum``/``np.maximum``, which propagate it).

Where a C compiler is found, the same program runs in a C interpreter instead, with the same
values bit for bit (:mod:`vicopt.designer.native`: one library for every program, chunks of
samples, inputs of up to ``native.MAX_SAMPLES`` samples; paper_1d's stage derivatives 0.67 -> 0.28 ms a call on its 1,286-sample window, 2.4 ->
1.7 ms on the 9,677-sample one); the numpy replay stays the reference and the fallback
(``VICOPT_REPLAY=numpy``).
"""

from __future__ import annotations

from typing import Dict, List

import casadi as ca
import numpy as np

from . import native

_BINARY = {ca.OP_ADD: np.add, ca.OP_SUB: np.subtract, ca.OP_MUL: np.multiply, ca.OP_DIV: np.divide,
           ca.OP_POW: np.power, ca.OP_CONSTPOW: np.power, ca.OP_FMIN: np.fmin, ca.OP_FMAX: np.fmax,
           ca.OP_ATAN2: np.arctan2,
           # comparisons (derivatives of fmin/fmax): 1.0 / 0.0 into the float work array
           ca.OP_LT: np.less, ca.OP_LE: np.less_equal, ca.OP_EQ: np.equal, ca.OP_NE: np.not_equal}
_UNARY = {ca.OP_NEG: np.negative, ca.OP_SQRT: np.sqrt, ca.OP_SQ: np.square, ca.OP_EXP: np.exp,
          ca.OP_LOG: np.log, ca.OP_FABS: np.fabs, ca.OP_SIN: np.sin, ca.OP_COS: np.cos,
          ca.OP_TANH: np.tanh, ca.OP_INV: np.reciprocal, ca.OP_SIGN: np.sign}


#: Columns evaluated at once (longer inputs are evaluated in equal chunks of at most this).
CHUNK = 16384


class VectorFunction:
    """A CasADi SX function evaluated column-wise over arrays of shape (nnz, n).

    Parameters
    ----------
    fun : casadi.Function
        SX function; its inputs and outputs are read and written by nonzero index (dense
        column-major order for dense matrices).
    """

    def __init__(self, fun: ca.Function):
        self._work: Dict[int, list] = {}  # per instance: the work arrays are not shared
        known = _PROGRAMS.get(id(fun))
        if known is not None and known[0] is fun:  # the same function object: its program
            (self.name, self.n_out, self.out_nnz, self.sz_w, self.prog, self._replay, self._fill,
             self._native) = known[1:]
            return
        if not fun.is_a("SXFunction"):
            raise TypeError("VectorFunction needs an SX function")
        self.name = fun.name()
        self.n_out = fun.n_out()
        self.out_nnz = [fun.nnz_out(i) for i in range(self.n_out)]
        self.sz_w = fun.sz_w()
        # constants are folded into the program (operands passed to the ufuncs as Python floats,
        # operations on constants only evaluated here once): no work row is filled per call
        consts: Dict[int, float] = {}  # work slot -> the constant it holds at this point
        prog = []

        def operand(slot: int):
            return consts.get(slot, slot)

        for k in range(fun.n_instructions()):
            op = fun.instruction_id(k)
            ins = list(fun.instruction_input(k))
            outs = list(fun.instruction_output(k))
            if op == ca.OP_CONST:
                consts[outs[0]] = float(fun.instruction_constant(k))
                continue
            if op == ca.OP_OUTPUT:
                prog.append(("out", operand(ins[0]), outs[0], outs[1]))
                continue
            dest = outs[0]
            if op == ca.OP_INPUT:
                consts.pop(dest, None)
                prog.append(("in", dest, ins[0], ins[1]))
                continue
            if op == ca.OP_ASSIGN:
                src = [ins[0]]
                fn = None
            elif op == ca.OP_TWICE:
                src, fn = [ins[0], ins[0]], np.add
            elif op in _BINARY:
                src, fn = [ins[0], ins[1]], _BINARY[op]
            elif op in _UNARY:
                src, fn = [ins[0]], _UNARY[op]
            else:
                raise NotImplementedError(f"{self.name}: CasADi operation {op} is not vectorised")
            args = [operand(i) for i in src]
            if all(isinstance(a, float) for a in args):  # constant folding (numpy's own semantics)
                with np.errstate(all="ignore"):
                    consts[dest] = float(args[0]) if fn is None else float(fn(*[np.float64(a) for a in args]))
                continue
            consts.pop(dest, None)
            if fn is None:
                prog.append(("copy", dest, args[0]))
            elif len(args) == 2:
                prog.append(("bin", fn, dest, args[0], args[1]))
            else:
                prog.append(("un", fn, dest, args[0]))
        self.prog = prog
        # every output nonzero written by the program: the outputs need not be zeroed first
        written = {(ins[2], ins[3]) for ins in prog if ins[0] == "out"}
        self._fill = np.empty if len(written) == sum(self.out_nnz) else np.zeros
        self._replay = _compile(prog, self.name)
        # the same program as one C loop over the samples where it can be (module docstring)
        self._native = native.replay(prog, [fun.nnz_in(i) for i in range(fun.n_in())], self.out_nnz, self.sz_w,
                                     _direct_outputs(prog))
        if len(_PROGRAMS) >= _CACHE_MAX:
            _PROGRAMS.clear()
        _PROGRAMS[id(fun)] = (fun, self.name, self.n_out, self.out_nnz, self.sz_w, self.prog, self._replay,
                              self._fill, self._native)

    def __call__(self, *args: np.ndarray) -> List[np.ndarray]:
        n = args[0].shape[1]
        outs = [self._fill((nnz, n)) for nnz in self.out_nnz]
        if self._native is not None and n <= native.MAX_SAMPLES:  # the C interpreter (its own chunks)
            work = self._work.get(-1)  # this instance's work rows of one chunk
            if work is None:
                work = self._work[-1] = np.empty(max(1, self.sz_w) * native.chunk(self.sz_w))
            self._native(args, outs, work)
            return outs
        # long arrays in chunks of at most CHUNK columns: the work array of a chunk stays in the
        # cache (the stage derivatives of a 96,000-sample window: 320 -> 220 ns per sample)
        parts = -(-n // CHUNK)
        if parts == 1:
            self._run(args, outs, n)
            return outs
        size = -(-n // parts)
        for lo in range(0, n, size):
            hi = min(n, lo + size)
            self._run([a[:, lo:hi] for a in args], [o[:, lo:hi] for o in outs], hi - lo)
        return outs

    def _run(self, args, outs, n: int) -> None:
        rows = self._work.get(n)
        if rows is None:  # the work array and its rows, once per length
            w = np.empty((self.sz_w, n))
            rows = self._work[n] = list(w)
        self._replay(rows, args, outs)


def _operand(a, names, consts: list, rows: set) -> str:
    """Source text of an operand: a constant (``k<j>``, entry j of the constant table K) or the
    row it is in (an input row's alias, or ``r<slot>``, the work row; slot added to ``rows``)."""
    if type(a) is float:
        consts.append(a)
        return f"k{len(consts) - 1}"
    if a in names:
        return names[a]
    rows.add(a)
    return f"r{a}"


#: The programs of the functions seen, by id (with the function, which keeps the id its own): a
#: CasADi function is immutable, and the designer's windows of one model share their stage
#: functions (transcription's cache), so their programs are read from CasADi once (5-7 ms for the
#: stage derivatives of a V4 window with the held conditions); cleared when it exceeds
#: _CACHE_MAX entries.
_PROGRAMS: Dict[int, tuple] = {}

#: Compiled replays by source text (the source does not hold the constants: windows of one
#: design share theirs); cleared when it exceeds _CACHE_MAX entries.
_CACHE: Dict[str, object] = {}
_CACHE_MAX = 256


def _direct_outputs(prog: list) -> Dict[int, int]:
    """{instruction: its "out" instruction} for the output rows an instruction can compute in
    place: the value a slot holds when it is output was written by a ufunc (or copy) of the
    program, and this is the first output of that value (a value output twice, e.g. a symmetric
    Hessian's entry, is copied from the first output row). The replay then writes that row
    instead of the work row and reads it where the slot is read until the slot is overwritten:
    the same values without the output copy (27 row copies of the stage derivatives)."""
    last: Dict[int, int] = {}  # slot -> the instruction that wrote its current value
    direct: Dict[int, int] = {}
    for k, ins in enumerate(prog):
        kind = ins[0]
        if kind == "out":
            src = ins[1]
            if type(src) is not float and src in last and last[src] not in direct:
                direct[last[src]] = k
        elif kind == "in":
            last.pop(ins[1], None)  # an input row: read in place, not written by the program
        else:
            last[ins[1] if kind == "copy" else ins[2]] = k
    return direct


def _compile(prog: list, name: str):
    """The program as one straight-line Python function ``replay(R, A, Y)`` (R the work rows, A
    the inputs, Y the outputs; the rows and the constants bound to locals ``r<slot>``, ``k<j>``): one ufunc call per instruction with its operands bound, no
    dispatch per instruction (the interpreter loop cost 0.3 ms per call of 450 instructions).
    An input row is read where it is, not copied into the work array, until its slot is
    overwritten."""
    ufuncs: Dict[str, np.ufunc] = {}
    names: Dict[int, str] = {}  # work slot -> the input or output row it holds (until overwritten)
    consts: list = []
    rows: set = set()  # the work slots the program uses
    lines = []
    direct = _direct_outputs(prog)
    direct_outs = set(direct.values())

    def fn(f) -> str:
        key = f"u_{f.__name__}"
        ufuncs[key] = f
        return key

    for k, ins in enumerate(prog):
        kind = ins[0]
        if kind == "in":
            dest, i, j = ins[1], ins[2], ins[3]
            alias = f"a{i}_{j}"
            lines.append(f"    {alias} = A[{i}][{j}]")
            names[dest] = alias
        elif kind == "out":
            if k not in direct_outs:  # (else written where it was computed)
                lines.append(f"    Y[{ins[2]}][{ins[3]}] = {_operand(ins[1], names, consts, rows)}")
        else:
            dest = ins[1] if kind == "copy" else ins[2]
            src = [ins[2]] if kind == "copy" else ([ins[3], ins[4]] if kind == "bin" else [ins[3]])
            ops = ", ".join(_operand(a, names, consts, rows) for a in src)
            target = direct.get(k)
            if target is None:
                names.pop(dest, None)
                rows.add(dest)
                out = f"r{dest}"
            else:  # the output row itself, which later reads of the slot read
                out = f"Y[{prog[target][2]}][{prog[target][3]}]"
                names[dest] = f"y{prog[target][2]}_{prog[target][3]}"
                lines.append(f"    {names[dest]} = {out}")
                out = names[dest]
            lines.append(f"    copyto({out}, {ops})" if kind == "copy" else f"    {fn(ins[1])}({ops}, {out})")
    # the work rows and the constants bound to local names once per call (a list or tuple
    # subscript per operand cost ~30 ns of the ~1 us of an instruction on 1,286 samples)
    head = [f"    r{i} = R[{i}]" for i in sorted(rows)]
    if consts:
        head.append("    " + ", ".join(f"k{i}" for i in range(len(consts))) + ", = K")
    src = "def replay(R, A, Y, K):\n" + ("\n".join(head + lines) if lines else "    pass") + "\n"
    replay = _CACHE.get(src)
    if replay is None:
        env = {"copyto": np.copyto, **ufuncs}
        exec(compile(src, f"<vectorize {name}>", "exec"), env)  # the program above, from CasADi's instructions
        replay = env["replay"]
        if len(_CACHE) >= _CACHE_MAX:
            _CACHE.clear()
        _CACHE[src] = replay
    # the constants as 0-d float64 arrays: a ufunc converts a Python float operand on every call
    # (0.3 us of the 0.9 .. 2.9 us of a multiplication on 1,286 .. 9,677 samples); the values
    # and the float64 results are the same
    table = tuple(np.array(c, dtype=np.float64) for c in consts)
    return lambda R, A, Y: replay(R, A, Y, table)
