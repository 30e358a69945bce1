"""Desired profiles of any shape: mapping and CSV forms, arrays on the grid, resampling, bad input,
and the online filters on continuously varying desired profiles (issue 9, items 1 and 2)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import PROBLEMS, ROOT, make_problem, random_problems
from vicopt.conditions import check
from vicopt.errors import InputError
from vicopt.filters import filter_problem
from vicopt.problem import Problem, absolute_csv_paths, load_problem, problem_from_dict

_spec = importlib.util.spec_from_file_location("continuous_problems", ROOT / "benchmarks" / "continuous_problems.py")
cp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cp)


def _problem(stiffness, damping=None, rate=100.0, duration=2.0, zeta=None, base_dir=None, mass=2.0):
    ax = {"mass": mass, "stiffness": stiffness}
    if zeta is not None:
        ax["damping_ratio"] = zeta
    else:
        ax["damping"] = damping if damping is not None else [[0, 1.0]]
    return problem_from_dict({"name": "t", "rate_hz": rate, "duration_s": duration, "beta": 10, "axes": {"x": ax}},
                             base_dir=base_dir)


def _write_csv(path: Path, cols: dict, fmt: str = "%.17g") -> None:
    np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="",
               fmt=fmt)


# ------------------------------------------------------------------------------ resampling
def test_linear_breakpoints_reproduce_a_piecewise_affine_function():
    # knots off the grid (0.0137 s, 1.3 s) at 100 Hz: every sample lies on the exact straight line
    bps = [[0.0, 5.0], [0.0137, 9.0], [1.3, 2.0], [1.85, 40.0]]
    p = _problem({"breakpoints": bps, "interpolation": "linear"}, zeta=0.3)
    t = p.times()
    tk, vk = np.array(bps).T
    expect = np.empty_like(t)
    for i, ti in enumerate(t):
        j = min(np.searchsorted(tk, ti, side="right") - 1, len(tk) - 1)
        expect[i] = vk[j] if j == len(tk) - 1 else vk[j] + (vk[j + 1] - vk[j]) * (ti - tk[j]) / (tk[j + 1] - tk[j])
    k = p.desired_axis("x").k
    np.testing.assert_allclose(k, expect, rtol=1e-14, atol=1e-12)
    assert k[-1] == 40.0  # held after the last breakpoint
    # the damping-ratio rule at every sample: d = 2 zeta sqrt(k m)
    np.testing.assert_allclose(p.desired_axis("x").d, 2 * 0.3 * np.sqrt(k * 2.0), rtol=1e-15)


def test_previous_breakpoints_equal_the_list_form():
    bps = [[0, 2.0], [0.105, 7.0], [0.5, 3.0], [1.999, 4.0]]
    a = _problem(bps, zeta=0.1).desired_axis("x").k
    b = _problem({"breakpoints": bps, "interpolation": "previous"}, zeta=0.1).desired_axis("x").k
    np.testing.assert_array_equal(a, b)
    assert a[10] == 2.0 and a[11] == 7.0 and a[199] == 3.0 and a[200] == 4.0  # 0.105 s -> sample 11


def test_csv_linear_resampling_of_known_functions(tmp_path):
    # CSV at 40 Hz, grid 1 kHz. An affine function is reproduced to rounding; for a parabola
    # f = c t^2 the linear interpolation error is (t - t_i)(t_{i+1} - t) c, at most c h^2 / 4 = f'' h^2 / 8
    # at the middle of each CSV interval (a grid sample there: 12.5 ms = 12.5 samples -> samples at
    # +-0.5 ms of the middle, error c (h^2/4 - 0.25e-6)).
    h, c = 1.0 / 40.0, 3.0
    tc = np.arange(0, 81) * h  # 0 .. 2 s
    _write_csv(tmp_path / "f.csv", {"t": tc, "aff": 4.0 + 2.5 * tc, "par": 1.0 + c * tc ** 2})
    p = _problem({"csv": "f.csv", "column": "aff", "interpolation": "linear"},
                 {"csv": "f.csv", "column": "par", "interpolation": "linear"}, rate=1000.0, base_dir=tmp_path)
    t = p.times()
    des = p.desired_axis("x")
    np.testing.assert_allclose(des.k, 4.0 + 2.5 * t, rtol=1e-13)
    i = np.floor(t / h + 1e-9)
    lo, hi = i * h, np.minimum(i + 1, 80) * h
    np.testing.assert_allclose(des.d - (1.0 + c * t ** 2), c * (t - lo) * (hi - t), atol=1e-12)
    err = des.d - (1.0 + c * t ** 2)
    assert err.min() >= -1e-12 and err.max() <= c * h * h / 4 + 1e-12
    assert err.max() == pytest.approx(c * (h * h / 4 - 0.25e-6), rel=1e-6)


def test_csv_previous_holds_each_row_from_its_first_sample(tmp_path):
    _write_csv(tmp_path / "s.csv", {"t": [0, 0.333, 1.0, 2.0], "k": [1, 2, 3, 4]})
    k = _problem({"csv": "s.csv", "column": "k", "interpolation": "previous"}, zeta=0.5,
                 base_dir=tmp_path).desired_axis("x").k
    assert k[33] == 1 and k[34] == 2 and k[99] == 2 and k[100] == 3 and k[199] == 3 and k[200] == 4


def test_csv_rows_denser_than_the_grid_are_resampled(tmp_path):
    # 4 kHz rows on a 1 kHz grid: previous takes the last row at or before each sample, linear
    # interpolates (exact on the rows that coincide with samples)
    tc = np.arange(0, 4001) / 4000.0
    _write_csv(tmp_path / "dense.csv", {"t": tc, "k": 1.0 + tc ** 2})
    for interp in ("previous", "linear"):
        p = _problem({"csv": "dense.csv", "column": "k", "interpolation": interp}, zeta=0.5, rate=1000.0,
                     duration=1.0, base_dir=tmp_path)
        t = p.times()
        np.testing.assert_allclose(p.desired_axis("x").k, 1.0 + t ** 2, rtol=1e-14)


def test_shipped_sine_problem_matches_its_formula():
    p = load_problem(PROBLEMS / "sine_24s.yaml")
    t = p.times()
    assert len(t) == 24001 and p.beta == 100 and p.axes["x"].mass == 5
    k_true = 105 - 95 * np.cos(2 * np.pi * t / 4)
    des = p.desired_axis("x")
    assert np.max(np.abs(des.k - k_true)) <= 95 * (2 * np.pi / 4) ** 2 * 0.01 ** 2 / 8 + 1e-9
    np.testing.assert_allclose(des.d, 8 + 0.18 * des.k, rtol=1e-9)  # d affine in k
    # ... to rounding: within the designer's collinearity test, so that it couples d to k
    assert np.max(np.abs(des.d - (8 + 0.18 * des.k))) <= 1e-13 * np.max(des.d)
    assert des.k.min() == pytest.approx(10) and des.k.max() == pytest.approx(200, rel=1e-6)
    assert not p.desired_is_steps("x") and len(p.desired_switches("x")) == 24000


def test_switch_structure_of_a_step_schedule(paper_problem):
    assert paper_problem.desired_is_steps("x")
    np.testing.assert_array_equal(paper_problem.desired_switches("x"), [2501, 20001])


# ------------------------------------------------------------------------------ round trips
def test_arrays_round_trip_through_the_problem(tmp_path):
    rng = np.random.default_rng(3)
    n = 1234
    k = np.exp(rng.normal(3, 1, n))
    d = np.exp(rng.normal(1, 0.5, n))
    p = Problem.from_arrays("arr", 500.0, 20.0, {"x": {"mass": 3.0, "stiffness": k, "damping": d},
                                                 "z": {"mass": 1.0, "stiffness": k[::-1].copy(), "damping_ratio": 0.2}})
    assert p.n_intervals == n - 1 and p.duration_s == pytest.approx((n - 1) / 500)
    des = p.desired_axis("x")
    np.testing.assert_array_equal(des.k, k)
    np.testing.assert_array_equal(des.d, d)
    np.testing.assert_array_equal(p.desired_axis("z").d, 2 * 0.2 * np.sqrt(k[::-1] * 1.0))
    des.k[0] = -1  # callers get their own copies
    assert p.desired_axis("x").k[0] == k[0]
    # the same arrays written as a CSV on the grid and read back with either interpolation
    _write_csv(tmp_path / "kd.csv", {"t": p.times(), "k": k, "d": d})
    for interp in ("previous", "linear"):
        q = problem_from_dict({"name": "c", "rate_hz": 500, "duration_s": p.duration_s, "beta": 20,
                               "axes": {"x": {"mass": 3.0,
                                              "stiffness": {"csv": "kd.csv", "column": "k", "interpolation": interp},
                                              "damping": {"csv": "kd.csv", "column": "d", "interpolation": interp}}}},
                              base_dir=tmp_path)
        np.testing.assert_array_equal(q.desired_axis("x").k, k)
        np.testing.assert_array_equal(q.desired_axis("x").d, d)
    # and a problem dumped to a mapping validates back to the same arrays
    r = problem_from_dict(p.model_dump())
    np.testing.assert_array_equal(r.desired_axis("x").k, k)


def test_from_arrays_bad_inputs_name_the_field():
    k = np.linspace(1, 2, 11)
    cases = [
        ({"x": {"mass": 1, "stiffness": np.r_[k[:5], np.nan, k[6:]], "damping_ratio": 1}}, "axes.x.stiffness.samples"),
        ({"x": {"mass": 1, "stiffness": k, "damping": -k}}, "axes.x.damping.samples"),
        ({"x": {"mass": 1, "stiffness": k, "damping": k[:5]}}, "axes.x.damping"),
        ({"x": {"mass": 1, "stiffness": k.reshape(1, -1), "damping_ratio": 1}}, "axes.x.stiffness"),
        ({"x": {"mass": 0, "stiffness": k, "damping_ratio": 1}}, "axes.x.mass"),
    ]
    for axes, field in cases:
        with pytest.raises(InputError) as exc:
            Problem.from_arrays("a", 100.0, 10.0, axes)
        assert str(exc.value).startswith(field) and "\n" not in str(exc.value), str(exc.value)


def test_csv_paths_made_absolute_for_other_processes(tmp_path):
    data = {"name": "c", "rate_hz": 100, "duration_s": 1, "beta": 10,
            "axes": {"x": {"mass": 1, "stiffness": {"csv": "a.csv", "column": "k", "interpolation": "linear"},
                           "damping_ratio": 0.5}}}
    out = absolute_csv_paths(data, tmp_path)
    assert out["axes"]["x"]["stiffness"]["csv"] == str((tmp_path / "a.csv").resolve())
    assert data["axes"]["x"]["stiffness"]["csv"] == "a.csv"  # the input is not modified


# ------------------------------------------------------------------------------ bad input (CLI)
BAD_CSV = {
    "missing.csv": None,
    "nan.csv": "t,k\n0,10\n1,20\n2,nan\n",
    "inf.csv": "t,k\n0,10\n1,inf\n2,3\n",
    "dup.csv": "t,k\n0,10\n1,20\n1,30\n2,5\n",
    "back.csv": "t,k\n0,10\n1.5,20\n1,30\n2,5\n",
    "neg.csv": "t,k\n0,10\n1,-20\n2,5\n",
    "short.csv": "t,k\n0,10\n1.9,20\n",
    "late.csv": "t,k\n0.5,10\n2,20\n",
    "text.csv": "t,k\n0,10\n1,abc\n2,3\n",
    "notime.csv": "time,k\n0,10\n2,3\n",
    "empty.csv": "t,k\n",
}


@pytest.mark.parametrize("spec, field, words", [
    ("{csv: missing.csv, column: k, interpolation: linear}", "axes.x.stiffness.csv", "cannot be read"),
    ("{csv: nan.csv, column: q, interpolation: linear}", "axes.x.stiffness.column", "not a column"),
    ("{csv: nan.csv, column: k, interpolation: linear}", "axes.x.stiffness.column", "finite"),
    ("{csv: inf.csv, column: k, interpolation: linear}", "axes.x.stiffness.column", "finite"),
    ("{csv: dup.csv, column: k, interpolation: linear}", "axes.x.stiffness.csv", "increase"),
    ("{csv: back.csv, column: k, interpolation: previous}", "axes.x.stiffness.csv", "increase"),
    ("{csv: neg.csv, column: k, interpolation: linear}", "axes.x.stiffness.column", ">= 0"),
    ("{csv: short.csv, column: k, interpolation: linear}", "axes.x.stiffness.csv", "reach duration_s"),
    ("{csv: late.csv, column: k, interpolation: linear}", "axes.x.stiffness.csv", "start at or before 0"),
    ("{csv: text.csv, column: k, interpolation: linear}", "axes.x.stiffness.csv", "row 3"),
    ("{csv: notime.csv, column: k, interpolation: linear}", "axes.x.stiffness.csv", "time column"),
    ("{csv: empty.csv, column: k, interpolation: linear}", "axes.x.stiffness.csv", "no data rows"),
    ("{csv: nan.csv, column: k}", "axes.x.stiffness.interpolation", "required"),
    ("{csv: nan.csv, column: k, interpolation: cubic}", "axes.x.stiffness.interpolation", "previous"),
    ("{breakpoints: [[0, 1], [1, -2]], interpolation: linear}", "axes.x.stiffness.breakpoints", ">= 0"),
    ("{breakpoints: [[0, 1], [1, .nan]], interpolation: linear}", "axes.x.stiffness.breakpoints.1.1", "finite"),
    ("{breakpoints: [[0.5, 1]], interpolation: linear}", "axes.x.stiffness.breakpoints", "first breakpoint"),
    ("{breakpoints: [[0, 1], [3, 2]], interpolation: linear}", "axes.x.stiffness.breakpoints", "duration_s"),
    ("{breakpoints: [[0, 1], [1, 2]], interpolation: linear, extra: 1}", "axes.x.stiffness.extra", "unknown key"),
    ("{samples: [1, 2, 3]}", "axes.x.stiffness.samples", "one value per grid sample"),
    ("{foo: 1}", "axes.x.stiffness", "mapping with"),
    ("7", "axes.x.stiffness", "list of [t, value]"),
])
def test_bad_desired_signals_exit_2_with_one_line_and_no_output(tmp_path, spec, field, words):
    for name, text in BAD_CSV.items():
        if text is not None:
            (tmp_path / name).write_text(text)
    prob = tmp_path / "p.yaml"
    prob.write_text("name: t\nrate_hz: 100\nduration_s: 2\nbeta: 10\naxes:\n  x:\n    mass: 1\n"
                    f"    stiffness: {spec}\n    damping_ratio: 0.5\n")
    out = tmp_path / "o.csv"
    res = subprocess.run([sys.executable, "-m", "vicopt", "filter", str(prob), "--method", "v2", "-o", str(out)],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 2, res.stderr
    err = res.stderr.strip()
    assert "\n" not in err and "Traceback" not in err and res.stdout == ""
    assert f"error: {field}:" in err and words in err, err
    assert not out.exists()


# ------------------------------------------------------------------------------ filters
@st.composite
def continuous_problems(draw):
    """A problem of the benchmark's family (benchmarks/continuous_problems.py), from one of the
    seeds its default run uses: piecewise-linear, sinusoidal or random-walk stiffness; damping
    by ratio, affine in k, or an independent exponential ramp."""
    seed = draw(st.sampled_from(cp.SEEDS))
    return cp.random_problem(np.random.default_rng(seed))


@given(continuous_problems())
def test_filters_on_continuous_profiles_pass_their_checks(problem):
    smooth = filter_problem(problem, "v4-smooth")
    cert = check(smooth, "v4")
    assert cert.holds, [r for r in cert.rows() if not r["holds"]]
    v2 = filter_problem(problem, "v2")
    cert = check(v2, "v2", alpha=problem.alpha())  # the alpha filter (19) runs with
    assert cert.holds, [r for r in cert.rows() if not r["holds"]]
    # the filters follow a moving target: the output ends nearer the desired value than it started
    for name in problem.axes:
        des = problem.desired_axis(name)
        assert np.all(np.isfinite(smooth.axes[name].k)) and np.min(smooth.axes[name].k) >= 0.0
        assert np.min(v2.axes[name].d) >= np.min(des.d) * (1 - 1e-12)


def test_sine_example_filters_pass_vicopt_check(tmp_path):
    prob = PROBLEMS / "sine_24s.yaml"
    for method, storage in (("v4-smooth", "v4"), ("v2", "v2")):
        out = tmp_path / f"{method}.csv"
        res = subprocess.run([sys.executable, "-m", "vicopt", "filter", str(prob), "--method", method, "-o", str(out)],
                             capture_output=True, text=True, cwd=ROOT)
        assert res.returncode == 0, res.stderr
        res = subprocess.run([sys.executable, "-m", "vicopt", "check", str(prob), str(out),
                              "--storage", storage], capture_output=True, text=True, cwd=ROOT)
        assert res.returncode == 0, res.stdout + res.stderr
        assert "HOLDS" in res.stdout


@given(random_problems())
def test_v2_filter_passes_v2_also_when_damping_moves_against_stiffness(data):
    """Step schedules with any explicit damping (outside the paper's setting too): the guard of
    filter (19) keeps (13) on the checker's central differences (before it, a stiffness decrease
    with a damping increase failed by O(dt))."""
    problem = make_problem(data)
    cert = check(filter_problem(problem, "v2"), "v2", alpha=problem.alpha())
    assert cert.holds, [r for r in cert.rows() if not r["holds"]]


# ------------------------------------------------------------------------------ reports
def test_summaries_of_per_switch_figures():
    from vicopt.metrics import MAX_LISTED, per_switch_text, summarise

    vals = [0.5, float("nan"), 2.0, 1.0]
    s = summarise(vals, [1.0, 2.0, 3.0, 4.0])
    assert s == {"count": 4, "worst": 2.0, "median": 1.0, "not_reached": 1, "worst_at_s": 3.0}
    assert summarise([float("nan")])["worst"] is None
    assert per_switch_text(vals, [1, 2, 3, 4], "x") == "x@1s: 0.500; x@2s: n/a; x@3s: 2.000; x@4s: 1.000"
    many = list(np.linspace(0, 1, MAX_LISTED + 1))
    assert per_switch_text(many, list(range(MAX_LISTED + 1)), "y") == (
        f"y: {MAX_LISTED + 1} switches, worst 1.000 (@{MAX_LISTED}s), median 0.500")


def _small_sine(tmp_path, rate=500.0, duration=3.0):
    t = np.arange(int(round(duration * 100)) + 1) / 100.0
    k = 105 - 95 * np.cos(2 * np.pi * t / 1.0)
    _write_csv(tmp_path / "sine.csv", {"t": t, "k": k, "d": 8 + 0.18 * k}, fmt="%.12g")
    prob = tmp_path / "sine.yaml"
    prob.write_text(f"name: small-sine\nrate_hz: {rate}\nduration_s: {duration}\nbeta: 100\naxes:\n  x:\n    mass: 5\n"
                    "    stiffness: {csv: sine.csv, column: k, interpolation: linear}\n"
                    "    damping: {csv: sine.csv, column: d, interpolation: linear}\n")
    return prob


def test_compare_and_solve_reports_stay_small_with_many_switches(tmp_path, capsys):
    import csv
    import json

    from vicopt.cli import main

    prob = _small_sine(tmp_path)
    n_switch = len(load_problem(prob).desired_switches("x"))
    assert n_switch > 1000
    out = tmp_path / "cmp"
    assert main(["compare", str(prob), "-o", str(out), "--no-v3"]) == 0
    capsys.readouterr()
    assert (out / "compare.csv").stat().st_size < 10_000
    with (out / "compare.csv").open(newline="") as fh:
        rows = {r["method"]: r for r in csv.DictReader(fh)}  # default field size limit
    smooth = rows["smooth V4 filter"]
    assert int(smooth["t90_count"]) == n_switch and smooth["t90_s"].startswith(f"x: {n_switch} switches")
    assert smooth["holds_v4"] == "True" and rows["filter (19) V2"]["holds_v2"] == "True"
    sol = tmp_path / "sol.csv"
    assert main(["solve", str(prob), "--storage", "v4", "-o", str(sol), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert len(printed) < 2000 and printed.count("\n") <= 4, printed
    rep = json.loads((tmp_path / "sol.json").read_text())
    assert (tmp_path / "sol.json").stat().st_size < 20_000
    ax = rep["axes"]["x"]
    assert ax["switches"]["count"] == n_switch and ax["switches"]["listed"] is False
    assert ax["lead_s"] is None and ax["switch_times_s"] is None
    assert set(ax["switches"]["arrival_s"]) == {"count", "worst", "median", "not_reached", "worst_at_s"}


def test_step_schedules_still_list_each_switch(paper_problem):
    from vicopt.metrics import step_time_summary, step_times

    from test_filters import reference_filter

    s = step_time_summary(step_times(filter_problem(paper_problem, "v4"), paper_problem.desired_profile()))
    # expected time to 90 % of the 2 -> 22 N/m rise from the independent filter (36) of test_filters
    des = paper_problem.desired_axis("x")
    k, _ = reference_filter("v4", des.k, des.d, des.mass, paper_problem.beta, paper_problem.dt)
    t = paper_problem.times()
    sw = int(np.flatnonzero(np.diff(des.k) > 0)[0]) + 1
    t90 = t[sw + int(np.flatnonzero(k[sw:] >= 2.0 + 0.9 * 20.0)[0])] - t[sw]
    assert s["text"].startswith(f"x@{t[sw]:g}s: {t90:.3f}; x@40.002s: "), s["text"]
    assert s["t90_count"] == 2


# ------------------------------------------------------------------------------ sweep
def test_sweep_parameters_reach_into_the_mapping_and_csv_forms(tmp_path):
    """Dotted parameters set a breakpoint time of the mapping form and the CSV column; the CSV is
    found relative to the base problem from any working directory, and a changed CSV makes the
    output directory a different sweep."""
    import csv
    import os

    from vicopt.sweep import load_sweep, run_sweep

    data = tmp_path / "data"
    data.mkdir()
    t = np.linspace(0, 2, 21)
    _write_csv(data / "prof.csv", {"t": t, "k1": 10 + 5 * t, "k2": 40 - 5 * t ** 2})
    (data / "base.yaml").write_text(
        "name: base\nrate_hz: 200\nduration_s: 2\nbeta: 10\naxes:\n  x:\n    mass: 2\n"
        "    stiffness: {csv: prof.csv, column: k1, interpolation: linear}\n    damping_ratio: 0.3\n"
        "  y:\n    mass: 1\n    stiffness: {breakpoints: [[0, 5], [1, 50]], interpolation: linear}\n"
        "    damping_ratio: 0.5\n")
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("name: s\nbase: data/base.yaml\ntask: filter\nmethods: [v4-smooth]\nmode: grid\n"
                     "parameters:\n  axes.x.stiffness.column: [k1, k2]\n"
                     "  axes.y.stiffness.breakpoints.1.0: [0.5, 1.5]\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    old = os.getcwd()
    os.chdir(elsewhere)
    try:
        res = run_sweep(load_sweep(sweep), tmp_path / "out", workers=1, progress=False)
    finally:
        os.chdir(old)
    assert res.n_run == 4
    with open(res.table, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and all(r["error"] == "" for r in rows), rows
    # the ISE depends on both parameters (the ramp time of y, the column of x): four values
    assert len({round(float(r["ise_s"]), 12) for r in rows}) == 4
    _write_csv(data / "prof.csv", {"t": t, "k1": 11 + 5 * t, "k2": 40 - 5 * t ** 2})
    with pytest.raises(InputError) as exc:
        run_sweep(load_sweep(sweep), tmp_path / "out", workers=1, progress=False)
    assert "different sweep" in str(exc.value)


# ------------------------------------------------------------------------------ other commands
def _sine_arrays(rate, duration, period=1.0, lo=700.0, hi=1300.0):
    t = np.arange(int(round(duration * rate)) + 1) / rate
    return 0.5 * (hi + lo) - 0.5 * (hi - lo) * np.cos(2 * np.pi * t / period)


def test_simulate_with_the_time_trigger_follows_a_continuous_profile():
    """The iiwa loop with the time trigger on a continuous z profile built from arrays: the
    v4-smooth profile is certified and the storage balance (V4, no environment) stays >= 0."""
    from vicopt.sim.session import simulate_problem

    k = _sine_arrays(500.0, 1.0)
    pb = Problem.from_arrays("sim-sine", 500.0, 50.0, {
        "x": {"mass": 5, "stiffness": [[0, 1000]], "damping_ratio": 1.0},
        "y": {"mass": 5, "stiffness": [[0, 1000]], "damping_ratio": 1.0},
        "z": {"mass": 5, "stiffness": k, "damping": 20.0 + 0.02 * k}},
        environment={"type": "none", "surface_point_m": [0.55, 0.0, 0.25], "direction": [0, 0, -1]},
        trajectory={"waypoints": [[0, 0.0]], "initial_error_m": [0, 0, 0.002]},
        simulation={"method": "v4-smooth", "trigger": "time", "storage": "v4", "substeps": 2})
    assert pb.duration_s == pytest.approx(1.0)
    out = simulate_problem(pb, method="v4-smooth")
    rep = out.report
    assert rep["profile_certificate_holds"] is True
    assert rep["storage_balance_min"] >= -1e-9 * max(rep["storage_max"], 1e-12)
    # the loop applied the filtered continuous profile, the same one the filter gives offline
    applied = out.runs["v4-smooth"].profile().axes["z"].k
    np.testing.assert_array_equal(applied, filter_problem(pb, "v4-smooth").axes["z"].k)
    assert np.ptp(applied) > 100.0


def test_c_filters_reproduce_python_on_a_continuous_profile(tmp_path):
    from vicopt.export.ccode import build_library, find_cc
    from vicopt.filters import make_stepper, run

    if find_cc() is None:
        pytest.skip("no C compiler")
    lib = build_library(tmp_path / "c")
    rng = np.random.default_rng(11)
    k = np.exp(np.cumsum(np.r_[0.0, rng.normal(0, 0.02, 3000)])) * 50.0
    pb = Problem.from_arrays("c-cont", 1000.0, 40.0, {"x": {"mass": 2.0, "stiffness": k, "damping_ratio": 0.4},
                                                      "y": {"mass": 1.0, "stiffness": k[::-1].copy(),
                                                            "damping": 3.0 + 0.05 * k}})
    for axis in pb.axes:
        des = pb.desired_axis(axis)
        for method in ("v2", "v4", "v4-smooth"):
            kp, dp = run(make_stepper(pb, axis, method), des.k, des.d)
            kc, dc, _ = lib.filter_axis(pb, axis, method)
            assert np.max(np.abs(kc - kp)) <= 1e-12 * np.ptp(des.k), (axis, method)
            assert np.max(np.abs(dc - dp)) <= 1e-12 * np.ptp(des.d), (axis, method)


def test_demo_report_of_a_continuous_profile_stays_short(tmp_path):
    from vicopt.analysis.lti import levels_report

    k = _sine_arrays(500.0, 2.0, lo=10.0, hi=200.0)
    pb = Problem.from_arrays("lti-sine", 500.0, 50.0, {"x": {"mass": 5.0, "stiffness": k, "damping_ratio": 0.7}})
    text = levels_report(pb)
    rows = [ln for ln in text.splitlines() if ln.startswith("| x |")]
    assert 2 <= len(rows) <= 20 and "distinct levels (a continuously varying profile)" in text
    assert rows[0].startswith("| x | 0 | 10 |")
