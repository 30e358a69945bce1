"""design()'s one BLAS thread (vicopt.designer.blas): threadpoolctl's limit on every BLAS library
loaded, restored after, with the library scan reused until the loader loads another object."""

import ctypes
import os

import casadi
import pytest
from threadpoolctl import threadpool_info

from vicopt.designer import blas


def _blas_threads():
    return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def test_one_blas_thread_limits_every_blas_library_and_restores_them():
    before = _blas_threads()
    assert before  # numpy's OpenBLAS at least
    with blas.one_blas_thread():
        assert set(_blas_threads().values()) == {1}
    with blas.one_blas_thread():  # the reused scan limits them again
        assert set(_blas_threads().values()) == {1}
    assert _blas_threads() == before


@pytest.mark.skipif(blas._adds is None, reason="no glibc load counter: every call scans")
def test_the_scan_is_redone_after_a_library_is_loaded():
    with blas.one_blas_thread():
        pass
    first = blas._state["controller"]
    with blas.one_blas_thread():
        pass
    assert blas._state["controller"] is first  # nothing loaded in between: the scan is reused
    with open("/proc/self/maps") as f:
        maps = f.read()
    folder = os.path.dirname(casadi.__file__)
    fresh = [n for n in sorted(os.listdir(folder)) if n.startswith("libcasadi_") and n.endswith(".so")
             and os.path.join(folder, n) not in maps]
    assert fresh
    adds = blas._adds()
    ctypes.CDLL(os.path.join(folder, fresh[0]))
    assert blas._adds() > adds
    with blas.one_blas_thread():
        assert set(_blas_threads().values()) == {1}
    assert blas._state["controller"] is not first
