"""C code of the online filters: the shipped C99 sources, a generated problem header, a build
helper and a ctypes binding.

The filters (paper (19) ``v2``, paper (36) ``v4`` and the smooth V4 filter ``v4-smooth``) are
written by hand in ``vicopt/export/c/vic_filter.c`` as an operation-by-operation mirror of
:mod:`vicopt.filters.paper` and :mod:`vicopt.filters.smooth`; compiled without floating-point
contraction they return the same doubles as the Python steppers (the tests compare them).
Hand-written rather than CasADi-generated because the filters are branchy scalar code whose
state (the current segment) changes at level switches; CasADi's generated code would evaluate
every branch and carry work arrays, which suits neither the 0.2 us target nor exact agreement.

``vicopt export --format c`` writes into a directory:

- ``vic_filter.h``, ``vic_filter.c``: the filters (no allocation in the step);
- ``vic_problem.h``: generated from the problem: per axis the law, m [kg], beta [1/s], dt [s],
  k(0) [N/m], d(0) [N s/m], alpha [1/s] and the desired levels (first sample, k, d);
- ``vic_example.c``: a program that filters the problem's desired profile and prints the
  profile CSV (the same format as ``vicopt filter``).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
from importlib import resources
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from .. import __version__
from ..errors import InputError, SolveError
from ..filters import METHODS
from ..problem import Problem
from ..atomic import OutputSet

#: Filter names -> ``enum vic_law`` values of vic_filter.h.
LAWS: Dict[str, int] = {"v2": 0, "v4": 1, "v4-smooth": 2}
#: Names of the C enum constants.
LAW_CONSTANTS: Dict[str, str] = {"v2": "VIC_LAW_V2", "v4": "VIC_LAW_V4", "v4-smooth": "VIC_LAW_V4_SMOOTH"}
#: Shipped sources (package data under ``vicopt/export/c/``).
SOURCES = ("vic_filter.h", "vic_filter.c", "vic_example.c")
#: Flags that keep C arithmetic identical to Python's (IEEE double, no contraction).
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra", "-pedantic")


def source_text(name: str) -> str:
    """Text of one shipped C file (``vic_filter.h``, ``vic_filter.c`` or ``vic_example.c``)."""
    if name not in SOURCES:
        raise ValueError(f"unknown C source {name!r}; one of {SOURCES}")
    return resources.files(__package__).joinpath("c", name).read_text()


# ------------------------------------------------------------------ generated header
def _c_double(x: float) -> str:
    """A C double literal that reads back as exactly ``x`` (Python's shortest repr)."""
    x = float(x)
    if not np.isfinite(x):
        raise ValueError(f"not finite: {x!r}")
    return repr(x)


def _c_string(s: str) -> str:
    """A C string literal of ``s`` (UTF-8; non-printable and non-ASCII bytes as octal escapes)."""
    out = []
    for b in s.encode("utf-8"):
        ch = chr(b)
        if ch in '"\\?':
            out.append("\\" + ch)
        elif 32 <= b < 127:
            out.append(ch)
        else:
            out.append(f"\\{b:03o}")
    return '"' + "".join(out) + '"'


#: Characters kept as they are in a C comment; every other character becomes ``_``.
_COMMENT_SAFE = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 _-.,:;+=()[]{}<>@%~!|^&")


def _c_comment(s: str, limit: int = 120) -> str:
    """``s`` reduced to text that is inert inside a ``/* */`` comment.

    Only letters, digits, spaces and punctuation that can neither end the comment (``*/``),
    splice lines (backslash, the trigraph ``??/``), start a directive (``#``) nor open a string
    are kept; everything else (newlines, quotes, ``*``, ``/``, ``?``, ``#``, non-ASCII) becomes
    ``_``. The exact name is in ``VIC_PROBLEM_NAME`` as an escaped string literal.
    """
    out = "".join(ch if ch in _COMMENT_SAFE else "_" for ch in s)
    return out if len(out) <= limit else out[: limit - 3] + "..."


def _c_identifier(s: str) -> str:
    """``s`` as a C identifier fragment: [A-Za-z0-9_] kept, anything else ``_``; a leading digit prefixed."""
    out = "".join(ch if (ch.isascii() and (ch.isalnum() or ch == "_")) else "_" for ch in s)
    if not out or out[0].isdigit():
        out = "_" + out
    return out


def axis_parameters(problem: Problem, axis: str, method: str) -> Tuple[float, float, float, float, float, float]:
    """The scalar parameters of one axis's filter, exactly as :func:`vicopt.filters.make_stepper` builds it.

    Parameters
    ----------
    problem : Problem
        The problem whose desired profile is filtered.
    axis : str
        Axis name.
    method : {"v2", "v4", "v4-smooth"}
        The filter; only ``v2`` uses alpha.

    Returns
    -------
    tuple of 6 float
        (mass [kg], beta [1/s], dt [s], k_init [N/m], d_init [N s/m], alpha [1/s]); alpha is the
        problem's for ``v2`` and 0 otherwise.
    """
    des = problem.desired_axis(axis)
    alpha = problem.alpha() if method == "v2" else 0.0
    return (float(des.mass), float(problem.beta), float(problem.dt), float(des.k[0]), float(des.d[0]),
            float(alpha))


def desired_levels(problem: Problem, axis: str) -> Tuple[List[int], List[float], List[float]]:
    """The desired profile of one axis as levels: first sample index, k [N/m], d [N s/m].

    Taken from the sampled desired profile (so damping from a damping ratio is the same double
    as in Python), one level per run of equal (k, d) samples.
    """
    des = problem.desired_axis(axis)
    k, d = des.k, des.d
    change = np.flatnonzero((k[1:] != k[:-1]) | (d[1:] != d[:-1])) + 1
    starts = [0] + change.tolist()
    return starts, [float(k[i]) for i in starts], [float(d[i]) for i in starts]


def problem_header(problem: Problem, method: str, problem_sha256: str = "") -> str:
    """Text of ``vic_problem.h``: the filter configuration of every axis of ``problem``.

    Parameters
    ----------
    problem : Problem
        Its desired levels (:func:`desired_levels`) and filter parameters are written.
    method : {"v2", "v4", "v4-smooth"}
        The filter law of every axis.
    problem_sha256 : str, optional
        Digest of the problem file, named in the header comment.

    Returns
    -------
    str

    Raises
    ------
    InputError
        ``method`` is not a law of the C filters.
    """
    if method not in LAWS:
        raise InputError("--method", method, f"must be one of {', '.join(LAWS)}")
    lines = [
        "/*",
        f" * vic_problem.h -- generated by vicopt {__version__} (`vicopt export --format c`). Do not edit.",
        f" * Problem {_c_comment(problem.name)} (exact name: VIC_PROBLEM_NAME)"
        + (f", problem file sha256 {_c_comment(problem_sha256)}" if problem_sha256 else "") + ".",
        f" * Filter: {_c_comment(method)} ({_c_comment(METHODS[method], 200)}).",
        " * Units: mass [kg] (kg m^2 on rotations), beta [1/s], dt [s], k [N/m], d [N s/m], alpha [1/s].",
        " * Levels: the desired (k, d) holds from sample level_start[i] to the next level's start.",
        " */",
        "#ifndef VIC_PROBLEM_H",
        "#define VIC_PROBLEM_H",
        "",
        '#include "vic_filter.h"',
        "",
        f"#define VIC_PROBLEM_NAME {_c_string(problem.name)}",
        f"#define VIC_PROBLEM_RATE_HZ {_c_double(problem.rate_hz)}",
        f"#define VIC_PROBLEM_N_SAMPLES {problem.n_intervals + 1}L",
        f"#define VIC_PROBLEM_N_AXES {len(problem.axes)}",
        "",
    ]
    entries = []
    for axis in problem.axes:
        ident = _c_identifier(axis)  # axis names are x..rz (validated); reduced anyway
        starts, ks, ds = desired_levels(problem, axis)
        n = len(starts)
        lines.append(f"static const long vic_problem_{ident}_start[{n}] = {{{', '.join(f'{s}L' for s in starts)}}};")
        lines.append(f"static const double vic_problem_{ident}_k[{n}] = {{{', '.join(_c_double(v) for v in ks)}}};")
        lines.append(f"static const double vic_problem_{ident}_d[{n}] = {{{', '.join(_c_double(v) for v in ds)}}};")
        m, beta, dt, k0, d0, alpha = axis_parameters(problem, axis, method)
        entries.append(f"    {{{_c_string(axis)}, {LAW_CONSTANTS[method]}, {_c_double(m)}, {_c_double(beta)}, "
                       f"{_c_double(dt)}, {_c_double(k0)}, {_c_double(d0)}, {_c_double(alpha)}, {n}, "
                       f"vic_problem_{ident}_start, vic_problem_{ident}_k, vic_problem_{ident}_d}}")
    lines += ["", "static const vic_axis_config vic_problem_axes[VIC_PROBLEM_N_AXES] = {",
              ",\n".join(entries), "};", "", "#endif /* VIC_PROBLEM_H */", ""]
    return "\n".join(lines)


def c_files(problem: Problem, method: str, problem_sha256: str = "") -> Dict[str, str]:
    """All files of the C export: the shipped sources and ``vic_problem.h``.

    Parameters
    ----------
    problem : Problem
        The problem written into ``vic_problem.h``.
    method : {"v2", "v4", "v4-smooth"}
        The filter law.
    problem_sha256 : str, optional
        Digest of the problem file, named in the header comment.

    Returns
    -------
    dict of str to str
        File name to text.
    """
    files = {name: source_text(name) for name in SOURCES}
    files["vic_problem.h"] = problem_header(problem, method, problem_sha256)
    return files


def write_c_dir(out_dir: str | Path, files: Dict[str, str], inputs=()) -> None:
    """Write the C export into ``out_dir``, all files or none (:class:`vicopt.atomic.OutputSet`).

    A missing directory is staged whole and renamed into place; into an existing directory the
    files are staged beside their destinations and renamed together (other files there stay).

    Parameters
    ----------
    out_dir : str or Path
        Destination directory.
    files : dict of str to str
        File name to text (:func:`c_files`).
    inputs : iterable of path, optional
        Files the command read, refused as destinations.

    Raises
    ------
    InputError
        ``out_dir`` exists and is not a directory.
    OutputError
        A file cannot be written, or would overwrite an input.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("-o", str(out), "exists and is not a directory (--format c writes a directory)")
    with OutputSet(inputs=inputs) as staged:
        if out.is_dir():
            for name, text in files.items():
                staged.write_text(out / name, text, "-o")
        else:
            tmp = staged.directory(out, "-o")
            for name, text in files.items():
                (tmp / name).write_text(text, encoding="utf-8")


# ------------------------------------------------------------------ build and bind
def find_cc() -> Optional[str]:
    """The C compiler used for builds: $CC, else gcc, else cc (None if none is found)."""
    for cand in (os.environ.get("CC"), "gcc", "cc"):
        if cand and shutil.which(cand):
            return cand
    return None


def compile_c(sources: List[Path], output: Path, shared: bool = False, extra: Tuple[str, ...] = ()) -> Path:
    """Compile C sources with :data:`CFLAGS`.

    Parameters
    ----------
    sources : list of Path
        C files.
    output : Path
        What to build: an executable, with ``shared`` a shared library, with ``-c`` in ``extra``
        an object file.
    shared : bool, optional
        Build a shared library (``-fPIC -shared``).
    extra : tuple of str, optional
        Further compiler flags.

    Returns
    -------
    Path
        ``output``.

    Raises
    ------
    SolveError
        No C compiler found, or the compilation failed (with the compiler's first error line).
    """
    cc = find_cc()
    if cc is None:
        raise SolveError("no C compiler found (set CC, or install gcc)")
    cmd = [cc, *CFLAGS, *extra]
    if shared:
        cmd += ["-fPIC", "-shared"]
    cmd += [str(s) for s in sources] + ["-o", str(output)]
    if "-c" not in extra:
        cmd.append("-lm")
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        first = (proc.stderr.strip().splitlines() or ["(no output)"])[0]
        raise SolveError(f"C compilation failed: {first}")
    return output


class CFilterLibrary:
    """ctypes binding of a compiled ``vic_filter.c`` (for tests and benchmarks).

    Parameters
    ----------
    path : Path
        Shared library built from ``vic_filter.c`` (see :func:`build_library`).
    """

    def __init__(self, path: str | Path):
        lib = self._lib = ctypes.CDLL(str(path))
        dbl, p_dbl = ctypes.c_double, ctypes.POINTER(ctypes.c_double)
        lib.vic_filter_init.argtypes = [ctypes.c_void_p, ctypes.c_int] + [dbl] * 6
        lib.vic_filter_init.restype = ctypes.c_int
        lib.vic_filter_set_range.argtypes = [ctypes.c_void_p, dbl, dbl]
        lib.vic_filter_set_range.restype = ctypes.c_int
        lib.vic_filter_step.argtypes = [ctypes.c_void_p, dbl, dbl, p_dbl, p_dbl]
        lib.vic_filter_step.restype = None
        lib.vic_filter_run.argtypes = [ctypes.c_void_p, ctypes.c_long, p_dbl, p_dbl, p_dbl, p_dbl]
        lib.vic_filter_run.restype = ctypes.c_long
        lib.vic_filter_sizeof.argtypes = []
        lib.vic_filter_sizeof.restype = ctypes.c_size_t
        self._state_bytes = int(lib.vic_filter_sizeof())

    def new_state(self) -> ctypes.Array:
        """Zeroed storage for one ``vic_filter`` (size from the library's sizeof)."""
        return ctypes.create_string_buffer(self._state_bytes)

    def init(self, state, law: str, mass: float, beta: float, dt: float, k_init: float, d_init: float,
             alpha: float = 0.0) -> int:
        """Initialise a filter state (``vic_filter_init``).

        Parameters
        ----------
        state : ctypes buffer
            From :meth:`new_state`.
        law : {"v2", "v4", "v4-smooth"}
            The filter law.
        mass : float
            m [kg].
        beta : float
            Filter gain beta [1/s].
        dt : float
            Sample period [s].
        k_init, d_init : float
            Initial stiffness [N/m] and damping [N s/m].
        alpha : float, optional
            alpha of V2 [1/s] (``v2`` only).

        Returns
        -------
        int
            0 when accepted, -1 when the C code refuses the parameters.
        """
        return int(self._lib.vic_filter_init(state, LAWS[law], mass, beta, dt, k_init, d_init, alpha))

    def step(self, state, k_des: float, d_des: float) -> Tuple[float, float]:
        """One filter step (``vic_filter_step``).

        Parameters
        ----------
        state : ctypes buffer
            An initialised state (:meth:`init`), advanced in place.
        k_des : float
            Desired stiffness of this sample [N/m].
        d_des : float
            Desired damping of this sample [N s/m].

        Returns
        -------
        k, d : float
            The filtered stiffness [N/m] and damping [N s/m] of this sample.
        """
        k, d = ctypes.c_double(), ctypes.c_double()
        self._lib.vic_filter_step(state, k_des, d_des, ctypes.byref(k), ctypes.byref(d))
        return k.value, d.value

    def set_range(self, state, k_max: float, d_max: float) -> int:
        """``vic_filter_set_range``: the run's largest stiffness and damping (smooth law).

        Parameters
        ----------
        state : ctypes buffer
            A filter initialised by :meth:`init`.
        k_max, d_max : float
            Largest stiffness [N/m] and damping [N s/m] of the run.
        """
        return int(self._lib.vic_filter_set_range(state, k_max, d_max))

    def run(self, law: str, params: Tuple[float, float, float, float, float, float],
            k_des: np.ndarray, d_des: np.ndarray, range_: Optional[Tuple[float, float]] = None
            ) -> Tuple[np.ndarray, np.ndarray, int]:
        """Filter whole desired arrays in C (``vic_filter_run``).

        Parameters
        ----------
        law : {"v2", "v4", "v4-smooth"}
            The filter law.
        params : tuple of 6 float
            (mass, beta, dt, k_init, d_init, alpha) as :func:`axis_parameters` returns them.
        k_des : ndarray, shape (N + 1,)
            Desired stiffness [N/m].
        d_des : ndarray, shape (N + 1,)
            Desired damping [N s/m].
        range_ : (float, float), optional
            (k_max, d_max) for :meth:`set_range`, as :func:`vicopt.filters.make_stepper` passes it.

        Returns
        -------
        k, d : ndarray, shape (N + 1,)
            Filtered stiffness [N/m] and damping [N s/m].
        conflicts : int
            Samples where (29)-(30) left no admissible rate (the smooth filter; 0 for the others).

        Raises
        ------
        InputError
            ``vic_filter_init`` refused the parameters.
        """
        state = self.new_state()
        if self.init(state, law, *params) != 0:
            raise InputError("filter parameters", params, "rejected by vic_filter_init")
        if range_ is not None and self.set_range(state, *range_) != 0:
            raise InputError("filter range", range_, "rejected by vic_filter_set_range")
        k_in = np.ascontiguousarray(k_des, dtype=float)
        d_in = np.ascontiguousarray(d_des, dtype=float)
        k, d = np.empty_like(k_in), np.empty_like(d_in)
        p = ctypes.POINTER(ctypes.c_double)
        conflicts = self._lib.vic_filter_run(state, len(k_in), k_in.ctypes.data_as(p), d_in.ctypes.data_as(p),
                                             k.ctypes.data_as(p), d.ctypes.data_as(p))
        return k, d, int(conflicts)

    def filter_axis(self, problem: Problem, axis: str, method: str) -> Tuple[np.ndarray, np.ndarray, int]:
        """The C filter over one axis of the problem's desired profile (as :func:`vicopt.filters.filter_problem` does
        in Python).

        Parameters
        ----------
        problem : Problem
            Its desired profile of ``axis`` is filtered.
        axis : str
            Axis name.
        method : {"v2", "v4", "v4-smooth"}
            The filter law.

        Returns
        -------
        k, d : ndarray, shape (N + 1,)
            Filtered stiffness [N/m] and damping [N s/m].
        conflicts : int
            As :meth:`run`.
        """
        des = problem.desired_axis(axis)
        return self.run(method, axis_parameters(problem, axis, method), des.k, des.d,
                        (float(np.max(des.k)), float(np.max(des.d))))


def build_library(build_dir: str | Path) -> CFilterLibrary:
    """Compile the shipped ``vic_filter.c`` into ``build_dir`` and bind it."""
    build = Path(build_dir)
    build.mkdir(parents=True, exist_ok=True)
    src = build / "vic_filter.c"
    for name in ("vic_filter.h", "vic_filter.c"):
        (build / name).write_text(source_text(name))
    digest = hashlib.sha256(src.read_bytes()).hexdigest()[:12]
    lib = compile_c([src], build / f"libvic_filter_{digest}.so", shared=True)
    return CFilterLibrary(lib)
