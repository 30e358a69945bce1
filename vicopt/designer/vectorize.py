"""Evaluate a scalar-stage CasADi SX function over many samples at once, with numpy.

CasADi's own ``map`` evaluates fast, but converting numpy arrays to and from ``DM`` costs about
100 ns per element, more than the evaluation. :class:`VectorFunction` instead replays the SX
function's instruction list (``Function.instruction_*``), one numpy ufunc per instruction on
arrays of length n (all samples), writing into a preallocated work array: no conversion, no
Python loop over samples. The replay follows CasADi's semantics: fmin/fmax ignore a NaN operand
(``np.fmin``/``np.fmax``, not ``np.minimum``/``np.maximum``, which propagate it).
"""

from __future__ import annotations

from typing import Dict, List

import casadi as ca
import numpy as np

_BINARY = {ca.OP_ADD: np.add, ca.OP_SUB: np.subtract, ca.OP_MUL: np.multiply, ca.OP_DIV: np.divide,
           ca.OP_POW: np.power, ca.OP_CONSTPOW: np.power, ca.OP_FMIN: np.fmin, ca.OP_FMAX: np.fmax,
           ca.OP_ATAN2: np.arctan2}
_UNARY = {ca.OP_NEG: np.negative, ca.OP_SQRT: np.sqrt, ca.OP_SQ: np.square, ca.OP_EXP: np.exp,
          ca.OP_LOG: np.log, ca.OP_FABS: np.fabs, ca.OP_SIN: np.sin, ca.OP_COS: np.cos,
          ca.OP_TANH: np.tanh, ca.OP_INV: np.reciprocal}


class VectorFunction:
    """A CasADi SX function evaluated column-wise over arrays of shape (nnz, n).

    Parameters
    ----------
    fun : casadi.Function
        SX function; its inputs and outputs are read and written by nonzero index (dense
        column-major order for dense matrices).
    """

    def __init__(self, fun: ca.Function):
        if not fun.is_a("SXFunction"):
            raise TypeError("VectorFunction needs an SX function")
        self.name = fun.name()
        self.n_out = fun.n_out()
        self.out_nnz = [fun.nnz_out(i) for i in range(self.n_out)]
        self.sz_w = fun.sz_w()
        prog = []
        for k in range(fun.n_instructions()):
            op = fun.instruction_id(k)
            ins = list(fun.instruction_input(k))
            outs = list(fun.instruction_output(k))
            if op == ca.OP_CONST:
                prog.append(("const", outs[0], float(fun.instruction_constant(k))))
            elif op == ca.OP_INPUT:
                prog.append(("in", outs[0], ins[0], ins[1]))
            elif op == ca.OP_OUTPUT:
                prog.append(("out", ins[0], outs[0], outs[1]))
            elif op == ca.OP_ASSIGN:
                prog.append(("copy", outs[0], ins[0]))
            elif op == ca.OP_TWICE:
                prog.append(("bin", np.add, outs[0], ins[0], ins[0]))
            elif op in _BINARY:
                prog.append(("bin", _BINARY[op], outs[0], ins[0], ins[1]))
            elif op in _UNARY:
                prog.append(("un", _UNARY[op], outs[0], ins[0]))
            else:
                raise NotImplementedError(f"{self.name}: CasADi operation {op} is not vectorised")
        self.prog = prog
        self._work: Dict[int, np.ndarray] = {}

    def __call__(self, *args: np.ndarray) -> List[np.ndarray]:
        n = args[0].shape[1]
        w = self._work.get(n)
        if w is None:
            w = self._work[n] = np.empty((self.sz_w, n))
        outs = [np.zeros((nnz, n)) for nnz in self.out_nnz]
        for ins in self.prog:
            kind = ins[0]
            if kind == "bin":
                ins[1](w[ins[3]], w[ins[4]], out=w[ins[2]])
            elif kind == "un":
                ins[1](w[ins[3]], out=w[ins[2]])
            elif kind == "in":
                w[ins[1]] = args[ins[2]][ins[3]]
            elif kind == "const":
                w[ins[1]] = ins[2]
            elif kind == "out":
                outs[ins[2]][ins[3]] = w[ins[1]]
            else:  # copy
                w[ins[1]] = w[ins[2]]
        return outs
