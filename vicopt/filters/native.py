"""The online filters' batch run in C, for the designer's start (:func:`vicopt.filters.filter_problem`
with ``native=True``): the smooth V4 filter and filter (19).

``vicopt/export/c/vic_filter.c`` is the operation-by-operation mirror of
:class:`~vicopt.filters.smooth.SmoothV4Filter` and :class:`~vicopt.filters.paper.MultiLevelFilter`
(docs/export.md); compiled with the export's flags (:data:`vicopt.export.ccode.CFLAGS`: no
floating-point contraction, no fast-math) it returns the same doubles as the Python step
(``tests/test_export_c.py``; ``tests/test_filters_native.py``: every axis of the random suite's
seeds 9, 31, 73 and 137 bit for bit, ``v4-smooth`` and ``v2``). The library is built once into the
private compile cache (:func:`vicopt.compile_cache.cached_library`) and loaded once per process.
Where it is not available (no compiler, no private cache, ``VICOPT_FILTER=python``), where
``vic_filter_init`` refuses the parameters or where an output is not finite, :func:`run_c` returns
None and the caller runs the Python filter (whose errors and outputs then stand).

paper_1d's smooth filter (7,904 of 30,001 samples stepped in Python, the others held): 35 ms in
Python, 2 ms in C.
"""

from __future__ import annotations

import ctypes
import os
from importlib import resources
from typing import Optional, Tuple

import numpy as np

from ..compile_cache import cached_library

#: ``enum vic_law`` values (vic_filter.h; ``vicopt.export.ccode.LAWS``) of the filters run in C: those
#: compared bit for bit on the random suites (filter (36), ``v4``, is not used by the designer).
LAWS = {"v2": 0, "v4-smooth": 2}
#: The export's flags (``vicopt.export.ccode.CFLAGS`` without the warnings) and a shared library's.
FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-shared", "-fPIC")

_state: dict = {}  # "lib": the bound library, or None once it failed to load (per process)


def enabled() -> bool:
    """Whether the C filter may be used: not with VICOPT_FILTER=python."""
    return os.environ.get("VICOPT_FILTER", "").strip().lower() != "python"


def source() -> str:
    """vic_filter.c with vic_filter.h in place of its ``#include`` (one translation unit)."""
    c_dir = resources.files("vicopt.export").joinpath("c")
    header = c_dir.joinpath("vic_filter.h").read_text()
    text = c_dir.joinpath("vic_filter.c").read_text()
    return text.replace('#include "vic_filter.h"', header, 1)


def library() -> Optional[ctypes.CDLL]:
    """The compiled vic_filter.c with its argument types set, None where it is not available."""
    if "lib" in _state:
        return _state["lib"]
    lib, _ = cached_library(source().encode(), stem="vic_filter", flags=list(FLAGS), fallback="the Python filter")
    if lib is not None:
        dbl, p_dbl = ctypes.c_double, ctypes.POINTER(ctypes.c_double)
        lib.vic_filter_init.argtypes = [ctypes.c_void_p, ctypes.c_int] + [dbl] * 6
        lib.vic_filter_init.restype = ctypes.c_int
        lib.vic_filter_set_range.argtypes = [ctypes.c_void_p, dbl, dbl]
        lib.vic_filter_set_range.restype = ctypes.c_int
        lib.vic_filter_run.argtypes = [ctypes.c_void_p, ctypes.c_long, p_dbl, p_dbl, p_dbl, p_dbl]
        lib.vic_filter_run.restype = ctypes.c_long
        lib.vic_filter_sizeof.argtypes = []
        lib.vic_filter_sizeof.restype = ctypes.c_size_t
    _state["lib"] = lib
    return lib


def run_c(method: str, mass: float, beta: float, dt: float, k_des: np.ndarray, d_des: np.ndarray,
          alpha: float = 0.0) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """Filter ``method`` over whole desired arrays in C, as :func:`vicopt.filters.run` of
    ``make_stepper(problem, axis, method)`` computes it: started at (k_des[0], d_des[0]), the smooth
    filter with the run's range (max k_des, max d_des); None where the C filter is not available or
    not applicable (module docstring).

    Parameters
    ----------
    method : {"v2", "v4-smooth"}
        Filter (19) or the smooth V4 filter (:data:`LAWS`; another name: None).
    mass : float
        m [kg].
    beta : float
        Filter gain beta [1/s].
    dt : float
        Control period [s].
    k_des : ndarray, shape (N + 1,)
        Desired stiffness [N/m].
    d_des : ndarray, shape (N + 1,)
        Desired damping [N s/m].
    alpha : float, optional
        alpha of V2 [1/s] (``v2``; the problem's, as :func:`vicopt.filters.make_stepper` takes it).

    Returns
    -------
    (k, d) or None
        Filtered stiffness [N/m] and damping [N s/m], shape (N + 1,).
    """
    law = LAWS.get(method)
    k_in = np.ascontiguousarray(k_des, dtype=float)
    d_in = np.ascontiguousarray(d_des, dtype=float)
    if law is None or not enabled() or k_in.ndim != 1 or k_in.shape != d_in.shape or k_in.size == 0:
        return None
    lib = library()
    if lib is None:
        return None
    state = ctypes.create_string_buffer(int(lib.vic_filter_sizeof()))
    if lib.vic_filter_init(state, law, float(mass), float(beta), float(dt), float(k_in[0]), float(d_in[0]),
                           float(alpha) if method == "v2" else 0.0) != 0:
        return None
    if method == "v4-smooth" and lib.vic_filter_set_range(state, float(np.max(k_in)), float(np.max(d_in))) != 0:
        return None
    k, d = np.empty_like(k_in), np.empty_like(d_in)
    p = ctypes.POINTER(ctypes.c_double)
    lib.vic_filter_run(state, len(k_in), k_in.ctypes.data_as(p), d_in.ctypes.data_as(p), k.ctypes.data_as(p),
                       d.ctypes.data_as(p))
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(d))):
        return None
    return k, d
