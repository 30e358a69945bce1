"""The C filters (vicopt/export/c) against the Python steppers: compiled with gcc, compared over
whole profiles on the shipped problems and on random problems; the exported directory builds
and its example program reproduces `vicopt filter`."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings

from conftest import PROBLEMS, make_problem, random_problems
from vicopt.export.ccode import (CFLAGS, build_library, c_files, compile_c, find_cc, problem_header,
                                 source_text, write_c_dir)
from vicopt.filters import METHODS, filter_problem, make_stepper, run
from vicopt.problem import load_problem
from vicopt.profile_io import read_profile_csv

pytestmark = pytest.mark.skipif(find_cc() is None, reason="no C compiler")

#: Agreement required by the issue: 1e-12 relative to the axis's stiffness (damping) range.
RTOL = 1e-12


@pytest.fixture(scope="module")
def clib(tmp_path_factory):
    return build_library(tmp_path_factory.mktemp("vic_c"))


def _compare(clib, problem, axis, method):
    des = problem.desired_axis(axis)
    st = make_stepper(problem, axis, method)
    kp, dp = run(st, des.k, des.d)
    kc, dc, conflicts = clib.filter_axis(problem, axis, method)
    k_scale = max(float(np.ptp(des.k)), float(np.max(des.k)) * 1e-3, 1e-300)
    d_scale = max(float(np.ptp(des.d)), float(np.max(des.d)) * 1e-3, 1e-300)
    err_k = float(np.max(np.abs(kc - kp))) / k_scale
    err_d = float(np.max(np.abs(dc - dp))) / d_scale
    assert err_k <= RTOL and err_d <= RTOL, (axis, method, err_k, err_d)
    assert conflicts == getattr(st, "conflicts", 0)
    return err_k, err_d


@pytest.mark.parametrize("name", ["paper_1d", "three_axis"])
@pytest.mark.parametrize("method", list(METHODS))
def test_c_matches_python_on_shipped_problems(clib, name, method):
    problem = load_problem(PROBLEMS / f"{name}.yaml")
    for axis in problem.axes:
        _compare(clib, problem, axis, method)


@settings(max_examples=25)
@given(data=random_problems(max_axes=2))
def test_c_matches_python_on_random_problems(clib, data):
    problem = make_problem(data)
    for axis in problem.axes:
        for method in METHODS:
            _compare(clib, problem, axis, method)


def test_c_bit_identical_on_paper_problem(clib, paper_problem):
    """Compiled without contraction the C arithmetic is Python's, operation by operation."""
    for method in METHODS:
        des = paper_problem.desired_axis("x")
        kp, dp = run(make_stepper(paper_problem, "x", method), des.k, des.d)
        kc, dc, _ = clib.filter_axis(paper_problem, "x", method)
        assert np.array_equal(kc, kp) and np.array_equal(dc, dp), method


def test_c_smooth_filter_bit_identical_on_suite_problems(clib, tmp_path):
    """The C filter writes the conditions' formulas (vicopt.formulas, which the Python smooth
    filter calls) out in C; it must agree with the Python step bit for bit on problems of every
    class of the random suite (all 341 axes of seed 9's 200 problems do): a reassociated
    operation fails it."""
    from suite_util import rp
    from vicopt.problem import problem_from_dict

    for _, data in rp.suite(tmp_path, seed=9, count=20):
        problem = problem_from_dict(data)
        for axis in problem.axes:
            des = problem.desired_axis(axis)
            kp, dp = run(make_stepper(problem, axis, "v4-smooth"), des.k, des.d)
            kc, dc, _ = clib.filter_axis(problem, axis, "v4-smooth")
            assert np.array_equal(kc, kp) and np.array_equal(dc, dp), (data["name"], axis)


def test_streaming_step_equals_batch(clib, paper_problem):
    des = paper_problem.desired_axis("x")
    from vicopt.export.ccode import axis_parameters
    params = axis_parameters(paper_problem, "x", "v4-smooth")
    kb, db, _ = clib.run("v4-smooth", params, des.k[:4000], des.d[:4000])
    state = clib.new_state()
    assert clib.init(state, "v4-smooth", *params) == 0
    out = np.array([clib.step(state, kk, dd) for kk, dd in zip(des.k[:4000], des.d[:4000], strict=True)])
    assert np.array_equal(out[:, 0], kb) and np.array_equal(out[:, 1], db)


@pytest.mark.parametrize("bad", [dict(mass=0.0), dict(mass=float("nan")), dict(dt=-1.0), dict(beta=0.0),
                                 dict(k_init=-1.0), dict(d_init=float("inf")), dict(alpha=-0.1)])
def test_init_rejects_bad_parameters(clib, bad):
    args = dict(mass=10.0, beta=10.0, dt=0.002, k_init=2.0, d_init=0.9, alpha=0.0)
    args.update(bad)
    assert clib.init(clib.new_state(), "v4", **args) == -1
    assert clib.init(clib.new_state(), "v4", 10.0, 10.0, 0.002, 2.0, 0.9, 0.0) == 0
    assert clib._lib.vic_filter_init(clib.new_state(), 7, 10.0, 10.0, 0.002, 2.0, 0.9, 0.0) == -1


def test_compiles_without_warnings_and_step_does_not_allocate(tmp_path):
    src = tmp_path / "vic_filter.c"
    (tmp_path / "vic_filter.h").write_text(source_text("vic_filter.h"))
    src.write_text(source_text("vic_filter.c"))
    obj = tmp_path / "vic_filter.o"
    proc = subprocess.run([find_cc(), *CFLAGS, "-Werror", "-c", str(src), "-o", str(obj)],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    nm = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout
    undefined = {line.split()[-1] for line in nm.splitlines() if line.strip()}
    assert undefined <= {"sqrt", "_GLOBAL_OFFSET_TABLE_"}, undefined  # no malloc, no I/O


def test_exported_directory_builds_and_reproduces_vicopt_filter(tmp_path):
    problem_path = PROBLEMS / "three_axis.yaml"
    problem = load_problem(problem_path)
    out = tmp_path / "c"
    write_c_dir(out, c_files(problem, "v4-smooth", "0" * 64))
    assert sorted(p.name for p in out.iterdir()) == ["vic_example.c", "vic_filter.c", "vic_filter.h",
                                                      "vic_problem.h"]
    exe = compile_c([out / "vic_example.c", out / "vic_filter.c"], tmp_path / "vic_example", extra=("-Werror",))
    proc = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    assert proc.stderr == ""
    csv = tmp_path / "c_profile.csv"
    csv.write_text(proc.stdout)
    got = read_profile_csv(csv, problem)
    want = filter_problem(problem, "v4-smooth")
    for axis in problem.axes:
        assert np.array_equal(got.axes[axis].k, want.axes[axis].k)
        assert np.array_equal(got.axes[axis].d, want.axes[axis].d)


def test_problem_header_levels_are_the_desired_profile(paper_problem):
    text = problem_header(paper_problem, "v4", "")
    assert "static const long vic_problem_x_start[3] = {0L, 2501L, 20001L};" in text
    assert "VIC_LAW_V4," in text and "#define VIC_PROBLEM_N_SAMPLES 30001L" in text
    # breakpoints 5.001 s and 40.001 s fall on the first samples at or after them (500 Hz)
    des = paper_problem.desired_axis("x")
    assert des.k[2500] == 2.0 and des.k[2501] == 22.0 and des.k[20000] == 22.0 and des.k[20001] == 2.0


def test_c_string_escapes_problem_name(tmp_path):
    data = {"name": 'a "quoted"\\ name é', "rate_hz": 100, "duration_s": 1, "beta": 5,
            "axes": {"x": {"mass": 1, "stiffness": [[0, 10], [0.5, 20]], "damping_ratio": 0.5}}}
    problem = make_problem(data)
    out = tmp_path / "c"
    write_c_dir(out, c_files(problem, "v2"))
    main = tmp_path / "name.c"
    main.write_text('#include <stdio.h>\n#include "vic_problem.h"\nint main(void) { fputs(VIC_PROBLEM_NAME, stdout);'
                    ' return 0; }\n')
    exe = compile_c([main, out / "vic_filter.c"], tmp_path / "name", extra=(f"-I{out}",))
    assert subprocess.run([str(exe)], capture_output=True, check=True).stdout.decode("utf-8") == data["name"]


def test_write_c_dir_leaves_nothing_on_error(tmp_path):
    target = tmp_path / "file_not_dir"
    target.write_text("x")
    from vicopt.errors import InputError
    with pytest.raises(InputError):
        write_c_dir(target, {"a.h": "x"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file_not_dir"]
    assert Path(target).read_text() == "x"
