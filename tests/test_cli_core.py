"""The CLI: filter -> check round trip, exit codes, and the bad-input table."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from conftest import PROBLEMS
from vicopt.filters import filter_problem
from vicopt.problem import load_problem
from vicopt.profile_io import profile_to_csv_text, read_profile_csv, write_profile_csv

PAPER = str(PROBLEMS / "paper_1d.yaml")


def vicopt(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "vicopt", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


def test_csv_round_trip_is_exact(tmp_path, paper_problem):
    prof = filter_problem(paper_problem, "v4-smooth")
    path = tmp_path / "p.csv"
    write_profile_csv(prof, path)
    back = read_profile_csv(path, paper_problem)
    assert np.array_equal(back.axes["x"].k, prof.axes["x"].k)
    assert np.array_equal(back.axes["x"].d, prof.axes["x"].d)
    assert "gamma" in back.axes["x"].extra


def test_filter_then_check_exit_codes(tmp_path):
    out36, outs = tmp_path / "v4.csv", tmp_path / "s.csv"
    assert vicopt("filter", PAPER, "--method", "v4", "-o", out36).returncode == 0
    assert vicopt("filter", PAPER, "--method", "v4-smooth", "-o", outs).returncode == 0
    r = vicopt("check", PAPER, out36, "--storage", "v4", "--json", tmp_path / "m.json")
    assert r.returncode == 1
    assert "FAIL" in r.stdout and "40.002" in r.stdout
    # the JSON's (30) row against (30) evaluated here on the independent filter (36) of
    # test_filters, with the checker's stencils written out: central first and three-point second
    # differences, relative margin on the scale 2 d k / m (floored at 1e-6 of its largest value)
    import json

    from test_filters import reference_filter

    rows = {m["condition"]: m for m in json.loads((tmp_path / "m.json").read_text())["margins"]}
    pb = load_problem(PAPER)
    des = pb.desired_axis("x")
    k, d = reference_filter("v4", des.k, des.d, des.mass, pb.beta, pb.dt)
    dt, m = pb.dt, des.mass
    kdot, ddot = (k[2:] - k[:-2]) / (2 * dt), (d[2:] - d[:-2]) / (2 * dt)
    dddot = (d[2:] - 2 * d[1:-1] + d[:-2]) / dt**2
    kc, dc = k[1:-1], d[1:-1]
    margin = 2 * dc / m * (kc - ddot) - kdot + dddot
    scale = 2 * dc * kc / m
    i = int(np.argmin(margin / np.maximum(scale, 1e-6 * scale.max())))
    assert not rows["(30)"]["holds"] and rows["(29)"]["holds"]
    assert rows["(30)"]["t_min_s"] == pytest.approx(pb.times()[1 + i], abs=1e-9)
    assert rows["(30)"]["min_margin"] == pytest.approx(margin[i], rel=1e-9)
    assert rows["(30)"]["violations"] == int(np.sum(margin < -1e-6 * np.maximum(scale, 1e-6 * scale.max())))
    r = vicopt("check", PAPER, outs, "--storage", "v4")
    assert r.returncode == 0, r.stdout
    r = vicopt("check", PAPER, out36, "--storage", "v2")
    assert r.returncode == 1  # (36) is faster than V2 allows
    assert vicopt("check", PAPER, tmp_path / "s.csv", "--storage", "v3").returncode == 0


def test_check_relative_column_where_the_scale_is_zero(tmp_path):
    """d = 0 throughout (alpha = 0): (13) is -kdot >= 0 with scale 0. A rise of 1e-9 of k per
    sample fails (exit 1), and the relative column is that rise per sample (it was margin / 1e-300,
    -2e+295), marked as relative to the reference scale in the table and the JSON."""
    import json

    prob = tmp_path / "p.yaml"
    prob.write_text("name: zero\nrate_hz: 500\nduration_s: 1\nbeta: 10\naxes:\n  x:\n    mass: 2\n"
                    "    stiffness: [[0, 40]]\n    damping: [[0, 0]]\n")
    t = np.arange(501) / 500.0
    k = 40.0 * (1.0 + 1e-9) ** np.arange(501)
    csv = tmp_path / "k.csv"
    csv.write_text("t,k_x,d_x\n" + "".join(f"{float(a)!r},{float(b)!r},0.0\n" for a, b in zip(t, k, strict=True)))
    r = vicopt("check", prob, csv, "--storage", "v2", "--json", tmp_path / "m.json")
    assert r.returncode == 1, r.stdout + r.stderr
    line = next(x for x in r.stdout.splitlines() if x.startswith("x     (13)"))
    assert "FAIL" in line and "reference scale" in line and "e+" not in line
    row = next(m for m in json.loads((tmp_path / "m.json").read_text())["margins"] if m["condition"] == "(13)")
    assert row["relative_to"] == "reference" and not row["holds"] and row["violations"] == 499
    assert row["min_relative"] == pytest.approx(-1e-9, rel=1e-3)


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = ("name: p\nrate_hz: 100\nduration_s: 1\nbeta: 10\naxes:\n  x:\n    mass: 2\n"
        "    stiffness: [[0, 5], [0.5, 50]]\n    damping_ratio: 0.5\n")

BAD_PROBLEMS = {
    "not yaml": ("name: [unclosed\n", "not valid YAML"),
    "not a mapping": ("- 1\n- 2\n", "mapping"),
    "unknown key": (GOOD + "colour: red\n", "colour"),
    "unknown axis": (GOOD.replace("  x:", "  w:"), "axes"),
    "zero mass": (GOOD.replace("mass: 2", "mass: 0"), "axes.x.mass"),
    "negative mass": (GOOD.replace("mass: 2", "mass: -2"), "axes.x.mass"),
    "negative stiffness": (GOOD.replace("[0.5, 50]", "[0.5, -50]"), "axes.x.stiffness"),
    "negative damping ratio": (GOOD.replace("damping_ratio: 0.5", "damping_ratio: -0.5"), "axes.x.damping_ratio"),
    "negative damping": (GOOD.replace("damping_ratio: 0.5", "damping: [[0, -1]]"), "axes.x.damping"),
    "nan": (GOOD.replace("mass: 2", "mass: .nan"), "axes.x.mass"),
    "inf": (GOOD.replace("beta: 10", "beta: .inf"), "beta"),
    "times not increasing": (GOOD.replace("[0.5, 50]", "[0.0, 50]"), "axes.x.stiffness"),
    "time after duration": (GOOD.replace("[0.5, 50]", "[1.5, 50]"), "axes.x.stiffness"),
    "zero rate": (GOOD.replace("rate_hz: 100", "rate_hz: 0"), "rate_hz"),
    "negative rate": (GOOD.replace("rate_hz: 100", "rate_hz: -100"), "rate_hz"),
}


@pytest.mark.parametrize("case", list(BAD_PROBLEMS))
def test_bad_problem_files_exit_2_one_line_no_output(tmp_path, case):
    text, field = BAD_PROBLEMS[case]
    prob = _write(tmp_path, "p.yaml", text)
    out = tmp_path / "out.csv"
    r = vicopt("filter", prob, "--method", "v4", "-o", out)
    assert r.returncode == 2, (case, r.stderr)
    assert field in r.stderr, (case, r.stderr)
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [prob]


def _good_csv(tmp_path):
    prob = _write(tmp_path, "p.yaml", GOOD)
    csv = tmp_path / "good.csv"
    write_profile_csv(filter_problem(load_problem(prob), "v4-smooth"), csv)
    return prob, csv.read_text().splitlines()


def _mutations():
    def col(lines, name, value, row=5):
        head = lines[0].split(",")
        j = head.index(name)
        cells = lines[row].split(",")
        cells[j] = value
        return lines[:row] + [",".join(cells)] + lines[row + 1:]
    return {
        "missing column": (lambda L: [",".join(c for c in ln.split(",")[:2]) for ln in L], "d_x"),
        "unknown axis column": (lambda L: [L[0] + ",k_y"] + [ln + ",1" for ln in L[1:]], "k_y"),
        "wrong grid": (lambda L: col(L, "t", "0.0123"), "column t"),
        "too few samples": (lambda L: L[:-3], "samples"),
        "nan value": (lambda L: col(L, "k_x", "nan"), "k_x"),
        "negative damping": (lambda L: col(L, "d_x", "-1"), "d_x"),
        "not a number": (lambda L: col(L, "k_x", "abc"), "k_x"),
        "first column not t": (lambda L: [L[0].replace("t,", "time,", 1)] + L[1:], "t"),
    }


@pytest.mark.parametrize("case", list(_mutations()))
def test_bad_profile_csv_exit_2(tmp_path, case):
    prob, lines = _good_csv(tmp_path)
    mutate, field = _mutations()[case]
    bad = _write(tmp_path, "bad.csv", "\n".join(mutate(lines)) + "\n")
    js = tmp_path / "m.json"
    r = vicopt("check", prob, bad, "--storage", "v4", "--json", js)
    assert r.returncode == 2, (case, r.stdout, r.stderr)
    assert field in r.stderr, (case, r.stderr)
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not js.exists()


def test_bad_arguments_exit_2(tmp_path):
    r = vicopt("filter", PAPER, "--method", "v7", "-o", tmp_path / "x.csv")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = vicopt("check", PAPER, tmp_path / "missing.csv", "--storage", "v4")
    assert r.returncode == 2 and "cannot be read" in r.stderr


def test_demo_writes_report_and_figure(tmp_path):
    r = vicopt("demo", PAPER, "-o", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    for f in ("report.md", "fig1_gamma.png", "v2.csv", "v4.csv", "v4-smooth.csv"):
        assert (tmp_path / "out" / f).stat().st_size > 0
    text = (tmp_path / "out" / "report.md").read_text()
    assert "v4-smooth" in text and "omega_n" in text and "| x | 5.002 | 22 |" in text


def test_csv_text_has_header_and_17_digits(paper_problem):
    text = profile_to_csv_text(filter_problem(paper_problem, "v2"))
    assert text.splitlines()[0] == "t,k_x,d_x,gamma_x"
    # numbers that need all 17 significant digits to survive a text round trip: 0.1 + 0.2 is
    # 0.30000000000000004, and 1/3 has 17 significant digits in its shortest exact form
    from vicopt.profile import AxisProfile, Profile

    k = np.array([0.1 + 0.2, 1.0 / 3.0, 2.0 ** -40])
    prof = Profile(t=np.array([0.0, 0.01, 0.02]), axes={"x": AxisProfile(k=k, d=np.array([1e-300, 5e300, 7.0]),
                                                                         mass=1.0)})
    rows = [line.split(",") for line in profile_to_csv_text(prof).splitlines()[1:]]
    assert [r[1] for r in rows][:2] == ["0.30000000000000004", "0.33333333333333331"]
    assert [float(r[1]) for r in rows] == k.tolist()  # exact, not approximately
    assert [float(r[2]) for r in rows] == [1e-300, 5e300, 7.0]


def test_cli_start_up_imports_no_heavy_library():
    code = ("import sys, vicopt.cli as c; c.build_parser(); "
            "print(','.join(m for m in ('matplotlib', 'casadi', 'pinocchio', 'rosbags') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""


def test_solve_cli_solver_names_match_the_designer():
    from vicopt.cli.solve import SOLVER_NAMES
    from vicopt.designer import SOLVERS

    assert set(SOLVER_NAMES) == set(SOLVERS)


def test_check_v2_tries_the_problems_alpha(tmp_path):
    """V2 holds when some alpha satisfies (12) and (13). Filter (19)'s output on this problem
    fails (13) with its own alpha (min d / max m = 2.36 1/s: d rises faster than 2 k after the
    1 -> 2.718 N/m step) and holds with the problem's 1.51 1/s, which `vicopt check` tries next
    (exit 0, and it says so); with --alpha given, only that alpha is checked (exit 1)."""
    import yaml

    prob = tmp_path / "p.yaml"
    prob.write_text(yaml.safe_dump({"name": "cex", "rate_hz": 200, "duration_s": 2.0, "beta": 9.0,
                                    "axes": {"x": {"mass": 7.0, "damping_ratio": 2.0,
                                                   "stiffness": [[0, 7.389], [0.9375, 20.086], [1.0, 1.0],
                                                                 [1.125, 2.718]]}}}))
    out = tmp_path / "f.csv"
    assert vicopt("filter", prob, "--method", "v2", "-o", out).returncode == 0
    r = vicopt("check", prob, out, "--storage", "v2")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "holds with the problem's alpha 1.51186 1/s" in r.stdout
    r = vicopt("check", prob, out, "--storage", "v2", "--alpha", "2.361862803245938")
    assert r.returncode == 1 and "FAIL" in r.stdout
