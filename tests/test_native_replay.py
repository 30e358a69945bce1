"""The C replay of the stage functions (vicopt.designer.native) against the numpy replay, bit for bit."""

from __future__ import annotations

import os

import casadi as ca
import numpy as np
import pytest

from vicopt import compile_cache
from vicopt.designer import native
from vicopt.designer import vectorize as vz
from conftest import native_built_afresh, window_model

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the numpy replay on NaN and inf
needs_cc = pytest.mark.skipif(compile_cache._compiler() is None, reason="no C compiler")


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """No program known yet (each VectorFunction builds its replays), libraries in tmp_path."""
    monkeypatch.setattr(vz, "_PROGRAMS", {})
    monkeypatch.setattr(native, "_LOADED", {})
    monkeypatch.setattr(native, "_FAILED", set())
    monkeypatch.setenv("VICOPT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("VICOPT_REPLAY", raising=False)
    return monkeypatch


def _both(monkeypatch, fun, *args):
    """(C replay's outputs, numpy replay's outputs) of fun on args."""
    vf = vz.VectorFunction(fun)
    assert vf._native is not None
    got = vf(*args)
    monkeypatch.setenv("VICOPT_REPLAY", "numpy")
    monkeypatch.setattr(vz, "_PROGRAMS", {})
    ref = vz.VectorFunction(fun)
    assert ref._native is None
    want = ref(*args)
    monkeypatch.delenv("VICOPT_REPLAY")
    monkeypatch.setattr(vz, "_PROGRAMS", {})
    return got, want


def _same_bits(got, want):
    for g, w in zip(got, want, strict=True):
        assert g.shape == w.shape
        same = (g.view(np.uint64) == w.view(np.uint64)) | (np.isnan(g) & np.isnan(w))
        assert same.all(), (np.flatnonzero(~same)[:10], g[~same][:5], w[~same][:5])


def _special(rng, shape):
    """Random values with signed zeros, NaN, +-inf and equal pairs mixed in."""
    X = rng.normal(size=shape) * 10.0 ** rng.integers(-3, 4, size=shape)
    pick = rng.random(shape)
    X[pick < 0.08] = 0.0
    X[(pick >= 0.08) & (pick < 0.16)] = -0.0
    X[(pick >= 0.16) & (pick < 0.20)] = np.nan
    X[(pick >= 0.20) & (pick < 0.22)] = np.inf
    X[(pick >= 0.22) & (pick < 0.24)] = -np.inf
    return X


@needs_cc
def test_every_translated_operation_matches_numpy_bit_for_bit(fresh):
    # fmin / fmax of +0 / -0 and NaN (numpy's choice of operand), sign of -0 and NaN, the
    # comparisons into a float row, division by zero, constants in either operand
    x = ca.SX.sym("x", 3)
    exprs = [ca.fmin(x[0], x[1]), ca.fmax(x[0], x[1]), ca.fmin(x[1], x[0]), ca.fmax(x[1], x[0]),
             ca.fmax(x[0], 0.0), ca.fmin(-0.0, x[1]), ca.sign(x[0]), ca.fabs(x[1]), -x[2], x[0] ** 2,
             ca.sqrt(x[1]), 1 / x[2], x[0] / x[1], x[0] * x[1] + x[2], x[0] - 3.5 * x[2],
             x[0] < x[1], x[0] <= x[1], x[0] == x[1], x[0] != x[1], 2 * x[1], ca.SX(7.25),
             x[2], (x[0] * x[1] - x[2]) / (x[0] + 1e-3)]
    fun = ca.Function("f", [x], [ca.vertcat(*exprs)])
    rng = np.random.default_rng(11)
    X = _special(rng, (3, 4000))
    X[1, :200] = X[0, :200]  # equal operands
    X[1, 200:300] = -X[0, 200:300]
    _same_bits(*_both(fresh, fun, X))


@needs_cc
@pytest.mark.parametrize("storage,free,held", [("v4", False, False), ("v4", False, True), ("v2", True, False),
                                               ("v3", False, False)])
def test_the_designer_stage_functions_match_numpy_bit_for_bit(fresh, storage, free, held):
    from vicopt.designer.transcription import DampingRule

    model = window_model(held, storage=storage, damping=DampingRule(free=free, c=0.0 if free else 1.3))
    stage, deriv, names = model.stage_functions()
    rng = np.random.default_rng(4)
    for m, special in ((3001, False), (500, True)):
        Z = rng.uniform(-0.2, 1.2, size=(3 * model.p, m))
        if special:
            Z = _special(rng, Z.shape)
        on, end = np.ones(m), np.zeros(m)
        on[-40:], end[-40:-20] = 0.0, 1.0
        P = np.vstack([rng.uniform(0, 1, m), np.ones(m), rng.uniform(0, 1, m), np.ones(m), on, end])
        lam = rng.uniform(0, 1, size=(len(names), m))
        for fn, args in ((stage, (Z, P)), (deriv, (Z, P, lam))):
            vf = vz.VectorFunction(fn)
            assert vf._native is not None, f"{fn.name()}: an operation without a C translation"
            _same_bits(*_both(fresh, fn, *args))


@needs_cc
def test_strided_inputs_and_a_cached_library(fresh, tmp_path):
    # a non-contiguous input (a transposed view) and the library loaded again from the cache
    x = ca.SX.sym("x", 2)
    fun = ca.Function("f", [x], [ca.vertcat(x[0] * x[1] - 0.5, ca.fmax(x[0], x[1]) / 3.0)])
    X = np.random.default_rng(2).normal(size=(50, 2)).T
    got, want = _both(fresh, fun, X)
    _same_bits(got, want)
    libs = list(tmp_path.glob("vic_replay_*.so"))
    assert len(libs) == 1
    fresh.setattr(native, "_LOADED", {})
    again = vz.VectorFunction(fun)(X)
    _same_bits(again, want)
    assert list(tmp_path.glob("vic_replay_*.so")) == libs
    with pytest.raises(ValueError):
        vz.VectorFunction(fun)(X[:1])


def test_untranslated_operations_and_no_compiler_stay_on_numpy(fresh):
    x = ca.SX.sym("x", 2)
    exact = ca.Function("g", [x], [x[0] * x[1]])
    inexact = ca.Function("h", [x], [ca.exp(x[0]) * x[1]])
    assert native.encode(vz.VectorFunction(inexact).prog) is None
    assert vz.VectorFunction(inexact)._native is None
    fresh.setattr(compile_cache, "_compiler", lambda: None)
    vf = vz.VectorFunction(exact)
    assert vf._native is None
    X = np.random.default_rng(1).normal(size=(2, 9))
    np.testing.assert_array_equal(vf(X)[0][0], X[0] * X[1])
    fresh.setattr(vz, "_PROGRAMS", {})
    fresh.setattr(compile_cache, "_compiler", lambda: "a-compiler-that-does-not-exist")
    assert vz.VectorFunction(exact)._native is None  # the failed compilation is remembered
    np.testing.assert_array_equal(vz.VectorFunction(exact)(X)[0][0], X[0] * X[1])


@needs_cc
def test_a_design_is_the_same_bit_for_bit_with_either_replay(fresh):
    from vicopt.designer import run
    from vicopt.designer.options import DesignOptions
    from vicopt.problem import load_problem

    problem = load_problem("problems/paper_1d.yaml")
    got = run.design(problem, DesignOptions())
    assert vz._PROGRAMS and all(known[-1] is not None for known in vz._PROGRAMS.values())  # the C replay
    fresh.setenv("VICOPT_REPLAY", "numpy")
    fresh.setattr(vz, "_PROGRAMS", {})
    want = run.design(problem, DesignOptions())
    assert vz._PROGRAMS and all(known[-1] is None for known in vz._PROGRAMS.values())  # numpy's
    assert got.ise == want.ise
    for name, ax in want.profile.axes.items():
        np.testing.assert_array_equal(got.profile.axes[name].k, ax.k)
        np.testing.assert_array_equal(got.profile.axes[name].d, ax.d)


@pytest.fixture(scope="module")
def banded(tmp_path_factory):
    """native.banded()'s (factor, solve), built afresh into a new cache once for the module (the
    banded tests check the loops, not the cache: each building its own library cost 10-20 s)."""
    return native_built_afresh(tmp_path_factory, native.banded)


def _band(rng, kd, n, shift):
    """A random symmetric band (LAPACK lower storage, C order), diagonal raised by shift."""
    A = rng.normal(size=(kd + 1, n))
    A[0] = np.abs(A[0]) + shift
    for k in range(1, kd + 1):
        A[k, n - k:] = 0.0
    return A


@needs_cc
@pytest.mark.parametrize("kd,n", [(2, 9675), (2, 1), (2, 2), (5, 700), (0, 50), (8, 40)])
def test_the_banded_factorisation_and_solve_are_lapacks(banded, kd, n):
    from scipy.linalg.lapack import dpbtrf, dpbtrs

    factor, solve = banded
    rng = np.random.default_rng(kd * 1000 + n)
    for pd in (True, False):
        A = _band(rng, kd, n, 2.0 * kd + 1.0)
        if not pd:
            A[0, n // 3] = -1.0
        want, info = dpbtrf(A.copy(), lower=1)
        got = A.copy()
        assert factor(got) == info
        if pd:
            assert info == 0
            np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-300)
            b = rng.normal(size=n)
            x = b.copy()
            solve(got, x)
            np.testing.assert_allclose(x, dpbtrs(want, b, lower=1)[0], rtol=1e-12, atol=1e-14)
            # and A x = b (the full matrix from its band)
            full = np.zeros((n, n))
            for k in range(kd + 1):
                idx = np.arange(n - k)
                full[idx + k, idx] = full[idx, idx + k] = A[k, :n - k]
            np.testing.assert_allclose(full @ x, b, rtol=1e-10, atol=1e-10 * np.max(np.abs(b)))
        else:
            assert info == n // 3 + 1  # not positive definite there
    nan = _band(rng, kd, n, 3.0 * kd + 1.0)
    nan[0, n // 2] = np.nan
    assert factor(nan) == n // 2 + 1
    with pytest.raises(ValueError):
        factor(np.asfortranarray(_band(rng, kd, n, 1.0)) if n > 1 and kd > 0 else np.zeros((kd + 1, n), np.float32))


@needs_cc
@pytest.mark.parametrize("kd,n", [(2, 3), (2, 4), (2, 5), (2, 17), (2, 9675), (5, 6), (5, 7), (5, 11), (5, 16190),
                                  (8, 9), (8, 10), (8, 25), (8, 3000)])
def test_the_special_bandwidths_factorisation_and_solve_are_the_general_loops(banded, kd, n):
    # kd = 2 runs its own loops (the running entries in registers), the solve at kd = 5 and 8 its
    # loops with the bandwidth a constant: the same operations as the general ones, which a band
    # with one more, zero subdiagonal takes (x - 0 y = x), bit for bit
    factor, solve = banded
    rng = np.random.default_rng(n + 1000 * kd)
    for pd in (True, False):
        A = _band(rng, kd, n, 2.0 * kd + 1.0)
        if not pd:
            A[0, n // 2] = -1.0
        A3 = np.vstack([A, np.zeros((1, n))])
        info, info3 = factor(A), factor(A3)
        assert info == info3 == (0 if pd else n // 2 + 1)
        np.testing.assert_array_equal(A, A3[:kd + 1])
        if pd:
            b = rng.normal(size=n)
            x, x3 = b.copy(), b.copy()
            solve(A, x)
            solve(A3, x3)
            np.testing.assert_array_equal(x, x3)


@needs_cc
def test_the_interior_point_is_the_same_with_either_factorisation(monkeypatch):
    from vicopt.designer import ipm

    from test_ipm import _track_with_floor

    results = []
    for fast in (native.banded(), None):
        monkeypatch.setattr(ipm, "_NATIVE", [fast])
        a = np.sin(np.linspace(0, 6, 300))
        res = ipm.solve(_track_with_floor(a, np.full(300, 0.2)), np.full(300, 1.0))
        assert res.success
        np.testing.assert_allclose(res.x, np.maximum(a, 0.2), atol=1e-4)
        results.append(res)
    np.testing.assert_allclose(results[0].x, results[1].x, rtol=1e-12, atol=1e-12)


@needs_cc
@pytest.mark.parametrize("damage", ["planted", "truncated", "garbage"])
def test_a_planted_or_damaged_library_in_the_cache_is_never_loaded(fresh, tmp_path, damage, capfd):
    # the replay's library in the private cache replaced by another library (whose constructor
    # would leave a marker file and whose replay writes nonsense), cut short, or overwritten
    x = ca.SX.sym("x", 2)
    fun = ca.Function("f", [x], [ca.vertcat(x[0] * x[1] - 0.5, ca.fmax(x[0], x[1]) / 3.0)])
    X = np.random.default_rng(2).normal(size=(2, 37))
    got, want = _both(fresh, fun, X)
    (lib_path,) = tmp_path.glob("vic_replay_*.so")
    marker = tmp_path / "planted-ran"
    if damage == "planted":
        src = tmp_path / "evil.c"
        src.write_text(f"""#include <stdio.h>
__attribute__((constructor)) static void mark(void) {{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}
void vm(long n, long ch, const long *p, long ni, double **A, double **Y, const double *K, double *W)
{{ for (long s = 0; s < n; ++s) Y[0][s] = 42.0; }}
""")
        evil = tmp_path / "evil.so"
        import subprocess

        subprocess.run([compile_cache._compiler(), "-shared", "-fPIC", "-o", str(evil), str(src)], check=True)
        data = evil.read_bytes()
    elif damage == "truncated":
        data = lib_path.read_bytes()[:1000]
    else:
        data = b"\x7fELF" + bytes(range(256)) * 20
    # a new file in its place (this process has the old one mapped: writing into it would crash it)
    staged = tmp_path / "staged"
    staged.write_bytes(data)
    os.chmod(staged, 0o600)
    os.replace(staged, lib_path)
    fresh.setattr(native, "_LOADED", {})
    fresh.setattr(vz, "_PROGRAMS", {})
    vf = vz.VectorFunction(fun)
    assert vf._native is not None  # rebuilt
    _same_bits(vf(X), want)
    assert not marker.exists()
    assert "failed verification" in capfd.readouterr().err


@needs_cc
def test_long_inputs_go_to_numpy_with_the_same_values(fresh):
    # beyond MAX_SAMPLES the numpy replay runs (faster there); the values are the same either way
    x = ca.SX.sym("x", 2)
    fun = ca.Function("f", [x], [ca.vertcat(x[0] * x[1] - 0.5, ca.fmax(x[0], x[1]) / 3.0)])
    X = np.random.default_rng(5).normal(size=(2, 301))
    vf = vz.VectorFunction(fun)
    short = vf(X)
    assert -1 in vf._work and 301 not in vf._work  # the interpreter's chunk, no numpy work rows
    fresh.setattr(native, "MAX_SAMPLES", 300)
    long = vf(X)
    assert 301 in vf._work  # the numpy replay's work rows of that length
    _same_bits(short, long)


def test_chunks_follow_the_work_slots_and_fit_the_budget():
    # the largest power of two of samples whose work rows fit CHUNK_BYTES, within 64 .. CHUNK
    sizes = (0, 1, 19, 56, 100, 200, 500, 10 ** 5)
    assert [native.chunk(w) for w in sizes] == [1024, 1024, 1024, 512, 256, 128, 64, 64]
    for w in range(1, 600):
        ch = native.chunk(w)
        assert 64 <= ch <= native.CHUNK and ch & (ch - 1) == 0
        assert ch == 64 or 8 * w * ch <= native.CHUNK_BYTES < 8 * w * ch * 2 or ch == native.CHUNK


@needs_cc
@pytest.mark.parametrize("n", [1023, 1024, 1025, 2500, 9677])
def test_inputs_over_several_chunks_are_numpys_bit_for_bit(fresh, n):
    # several chunks, the last one short; a program of few slots (1024 samples a chunk) and one of
    # many (64 samples a chunk: about 600 work slots)
    x = ca.SX.sym("x", 2)
    small = ca.Function("f", [x], [ca.vertcat(x[0] * x[1] - 0.5, ca.fmax(x[0], x[1]) / 3.0)])
    terms = [x[0] * (k + 1.0) + x[1] / (k + 2.0) for k in range(600)]
    a, b = terms[0], terms[-1]
    for t in terms[1:]:
        a = a * 0.5 + t
    for t in reversed(terms[:-1]):  # every term live until here: about 600 work slots
        b = b / 3.0 - t * t
    big = ca.Function("g", [x], [ca.vertcat(a, b)])
    assert native.chunk(big.sz_w()) == 64 and native.chunk(small.sz_w()) == 1024
    X = _special(np.random.default_rng(n), (2, n))
    for fun in (small, big):
        got, want = _both(fresh, fun, X)
        _same_bits(got, want)


@needs_cc
def test_slots_read_in_place_and_outputs_computed_where_they_go(fresh):
    """The interpreter reads an input row in place and computes an output's value into the output row
    (native.encode's bindings): a slot bound to an input or an output row and then written in place
    (its own operand), a value output twice, an input row output and copied; the inputs unchanged,
    the outputs the numpy replay's bit for bit, over several chunks."""
    prog = [("in", 0, 0, 0), ("in", 1, 0, 1),
            ("bin", np.multiply, 0, 0, 1), ("out", 0, 0, 0),  # into output 0 row 0 directly
            ("bin", np.add, 0, 0, 2.5),  # the output-bound slot written in place: back to its work row
            ("un", np.negative, 1, 1),  # the input-bound slot written in place: likewise
            ("bin", np.subtract, 2, 0, 1), ("out", 2, 0, 1), ("out", 2, 1, 0),  # output twice (then copied)
            ("in", 3, 0, 2), ("copy", 1, 3), ("out", 1, 1, 1), ("out", 3, 1, 2),  # an input row output
            ("bin", np.divide, 3, 1.0, 3), ("out", 3, 0, 2), ("bin", np.multiply, 0, 0, 0), ("out", 0, 0, 3),
            ("out", 0, 1, 3)]
    direct = vz._direct_outputs(prog)
    assert direct  # some outputs are computed in place
    n = 3 * native.chunk(4) + 17
    rng = np.random.default_rng(5)
    A = [_special(rng, (3, n))]
    keep = A[0].copy()
    run = native.replay(prog, [3], [4, 4], 4, direct)
    assert run is not None
    got = [np.full((4, n), np.nan), np.full((4, n), np.nan)]
    run(A, got, np.empty(4 * native.chunk(4)))
    want = [np.full((4, n), np.nan), np.full((4, n), np.nan)]
    vz._compile(prog, "bindings")(list(np.empty((4, n))), A, want)
    assert (A[0].view(np.uint64) == keep.view(np.uint64)).all()
    _same_bits(got, want)
