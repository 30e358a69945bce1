"""One BLAS thread for a design, without rescanning the process's libraries every time.

``threadpoolctl.threadpool_limits`` finds the BLAS libraries by reading /proc/self/maps at every
call: about 1 ms of CPU per design here (70 kB of maps: numpy, scipy and CasADi are loaded),
0.5 % of a paper_1d design. A ``ThreadpoolController`` holds what one scan found and its
``limit`` costs about 20 us, but it does not see a library loaded after the scan (CasADi's
OpenBLAS arrives with the IPOPT fallback's MUMPS). So the controller is rebuilt whenever the
dynamic loader has loaded an object since the last scan: glibc counts every load
(``dlpi_adds`` of ``dl_iterate_phdr``, read in a few microseconds); where that counter cannot be
read (no glibc), every call scans as ``threadpool_limits`` does.
"""

from __future__ import annotations

import ctypes
from typing import Callable, Optional

from threadpoolctl import ThreadpoolController

_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)
#: offset of dlpi_adds in glibc's struct dl_phdr_info (after dlpi_addr, dlpi_name, dlpi_phdr and
#: dlpi_phnum padded to 8 bytes, on 64-bit Linux); the struct is at least 48 bytes where it has it
_ADDS_OFFSET = 32
_ADDS_SIZE = 48


def _loads_counter() -> Optional[Callable[[], int]]:
    """A function returning glibc's count of objects loaded so far, or None where there is none."""
    if ctypes.sizeof(ctypes.c_void_p) != 8:
        return None
    try:
        iterate = ctypes.CDLL(None).dl_iterate_phdr
    except (OSError, AttributeError):
        return None
    iterate.restype = ctypes.c_int
    iterate.argtypes = [_CALLBACK, ctypes.c_void_p]
    seen = [-1]

    def first(info, size, _data):  # the counter is the same in every entry: stop at the first
        seen[0] = ctypes.c_ulonglong.from_address(info + _ADDS_OFFSET).value if size >= _ADDS_SIZE else -1
        return 1

    callback = _CALLBACK(first)

    def adds() -> int:
        seen[0] = -1
        iterate(callback, None)
        return seen[0]

    return adds if adds() > 0 else None


_adds = _loads_counter()
_state = {"adds": None, "controller": None}


def one_blas_thread():
    """Context manager: every BLAS library loaded in the process limited to one thread
    (``threadpoolctl`` ``limit(limits=1, user_api="blas")``), restored on exit."""
    count = _adds() if _adds is not None else None
    if count is None or count != _state["adds"] or _state["controller"] is None:
        _state["controller"], _state["adds"] = ThreadpoolController(), count
    return _state["controller"].limit(limits=1, user_api="blas")
