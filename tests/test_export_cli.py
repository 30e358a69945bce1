"""``vicopt export`` end to end: every format writes, every bad input is one line, exit 2 and
nothing written."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import run_cli
from vicopt.filters import filter_problem
from vicopt.problem import load_problem
from vicopt.conditions import check
from vicopt.profile_io import profile_to_csv_text, read_profile_csv, write_profile_csv

PROBLEM = """\
name: cli-small
rate_hz: 100
duration_s: 2
beta: 10
axes:
  x:
    mass: 2
    stiffness: [[0, 50], [0.5, 150], [1.5, 80]]
    damping_ratio: 0.5
  rz:
    mass: 0.1
    stiffness: [[0, 3], [1, 6]]
    damping: [[0, 0.3], [1, 0.5]]
"""


@pytest.fixture()
def files(tmp_path):
    prob = tmp_path / "p.yaml"
    prob.write_text(PROBLEM)
    problem = load_problem(prob)
    prof = tmp_path / "good.csv"
    write_profile_csv(filter_problem(problem, "v4-smooth"), prof)
    out = tmp_path / "out"
    out.mkdir()
    return prob, prof, out


@pytest.mark.parametrize("fmt,name", [("csv", "o.csv"), ("json", "o.json"), ("ros2-bag", "bag"), ("c", "cdir")])
def test_every_format_writes(capsys, files, fmt, name):
    prob, prof, out = files
    rc, so, se = run_cli(capsys, ["export", str(prob), str(prof), "--format", fmt, "-o", str(out / name)])
    assert rc == 0 and se == "" and so.startswith(f"wrote {out / name}")
    assert sorted(p.name for p in out.iterdir()) == [name]  # no temporary leftovers
    problem = load_problem(prob)
    want = read_profile_csv(prof, problem)
    n = len(want.t)  # 201 samples of the 2 s, 100 Hz problem
    assert n == 201
    if fmt == "csv":  # the same numbers, exactly
        got = read_profile_csv(out / name, problem)
        for ax in ("x", "rz"):
            assert got.axes[ax].k.tolist() == want.axes[ax].k.tolist()
            assert got.axes[ax].d.tolist() == want.axes[ax].d.tolist()
    if fmt == "json":  # arrays and the certificate the checker gives
        doc = json.loads((out / name).read_text())
        for ax in ("x", "rz"):
            assert doc["axes"][ax]["k"] == want.axes[ax].k.tolist()
            assert doc["axes"][ax]["d"] == want.axes[ax].d.tolist()
        assert doc["t"] == want.t.tolist() and doc["problem"]["n_samples"] == n
        assert doc["certificate"]["holds"] is check(want, "v4").holds is True
    if fmt == "c":
        assert sorted(p.name for p in (out / name).iterdir()) == ["vic_example.c", "vic_filter.c", "vic_filter.h",
                                                                  "vic_problem.h"]
        header = (out / name / "vic_problem.h").read_text()
        assert "100" in header and "cli-small" in header  # the problem's rate and name
    if fmt == "ros2-bag":  # one message per sample, counted by the bag's own metadata
        import yaml

        meta = yaml.safe_load((out / name / "metadata.yaml").read_text())
        assert meta["rosbag2_bagfile_information"]["message_count"] == n


def _mutated_csv(prof, how):
    lines = prof.read_text().splitlines()
    header = lines[0].split(",")
    if how == "wrong-axes":
        lines[0] = lines[0].replace("k_rz", "k_ry").replace("d_rz", "d_ry")
    elif how == "missing-axis":
        keep = [i for i, h in enumerate(header) if not h.endswith("_rz")]
        lines = [",".join(row.split(",")[i] for i in keep) for row in lines]
    elif how == "non-uniform":
        row = lines[50].split(",")
        row[0] = repr(float(row[0]) + 0.003)
        lines[50] = ",".join(row)
    elif how in ("nan", "negative"):
        j = header.index("k_x")
        row = lines[30].split(",")
        row[j] = "nan" if how == "nan" else "-1.5"
        lines[30] = ",".join(row)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("how,field", [("wrong-axes", "profile header"), ("missing-axis", "profile header"),
                                       ("non-uniform", "profile column t row 51"),
                                       ("nan", "profile column k_x row 31"),
                                       ("negative", "profile column k_x row 31")])
@pytest.mark.parametrize("fmt", ["json", "ros2-bag"])
def test_bad_profiles_exit_2_and_write_nothing(capsys, files, how, field, fmt):
    prob, prof, out = files
    bad = prof.parent / "bad.csv"
    bad.write_text(_mutated_csv(prof, how))
    target = out / ("x.json" if fmt == "json" else "x")  # -o: a .json FILE, a bag DIR
    rc, so, se = run_cli(capsys, ["export", str(prob), str(bad), "--format", fmt, "-o", str(target)])
    assert rc == 2 and so == ""
    assert se.count("\n") == 1 and se.startswith(f"vicopt export: error: {field}"), se
    assert list(out.iterdir()) == []


def test_wrong_rate_grid_exit_2(capsys, files):
    prob, prof, out = files
    other = prob.parent / "p200.yaml"
    other.write_text(PROBLEM.replace("rate_hz: 100", "rate_hz: 200"))
    fast = prob.parent / "fast.csv"
    fast.write_text(profile_to_csv_text(filter_problem(load_problem(other), "v4-smooth")))
    rc, so, se = run_cli(capsys, ["export", str(prob), str(fast), "--format", "csv",
                               "-o", str(out / "x.csv")])
    assert rc == 2 and "profile column t" in se and se.count("\n") == 1
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("extra,needle", [
    (["--format", "xml"], "invalid choice: 'xml'"),
    (["--format", "ros2-bag", "--pose", "0", "0", "0", "0", "0", "0", "nan"], "--pose"),
    (["--format", "ros2-bag", "--unnamed-axis", "x=1,2,3"], "--unnamed-axis"),
    (["--format", "ros2-bag", "--unnamed-axis", "y=0,2,3"], "--unnamed-axis"),
    (["--format", "ros2-bag", "--unnamed-axis", "q=1,2,3"], "--unnamed-axis"),
    (["--format", "ros2-bag", "--start-time", "-1"], "--start-time"),
    (["--format", "ros2-bag", "--topic", "/has space"], "--topic"),
    (["--format", "json", "--rtol", "nan"], "--rtol"),
])
def test_bad_options_exit_2_and_write_nothing(capsys, files, extra, needle):
    prob, prof, out = files
    target = out / ("x.json" if "json" in extra else "x")  # -o: a .json FILE, a bag DIR
    rc, so, se = run_cli(capsys, ["export", str(prob), str(prof), "-o", str(target), *extra])
    assert rc == 2 and needle in se and se.count("\n") == 1, se
    assert list(out.iterdir()) == []


def test_failing_certificate_exit_1_unless_allowed(capsys, files):
    prob, prof, out = files
    v4 = prof.parent / "v4.csv"
    write_profile_csv(filter_problem(load_problem(prob), "v4"), v4)  # (36) fails (30) on decreases
    argv = ["export", str(prob), str(v4), "--format", "ros2-bag", "-o", str(out / "bag")]
    rc, so, se = run_cli(capsys, argv)
    assert rc == 1 and "certificate fails" in se and se.count("\n") == 1
    assert list(out.iterdir()) == []
    rc, so, se = run_cli(capsys, argv + ["--allow-failing"])
    assert rc == 0 and "FAILS" in so


def test_unwritable_output_exit_2(capsys, files):
    prob, prof, out = files
    blocker = out / "file"
    blocker.write_text("x")
    rc, so, se = run_cli(capsys, ["export", str(prob), str(prof), "--format", "json",
                               "-o", str(blocker / "sub" / "o.json")])
    assert rc == 2 and se.startswith("vicopt export: error: -o") and se.count("\n") == 1
    assert sorted(p.name for p in out.iterdir()) == ["file"] and blocker.read_text() == "x"


def test_csv_cli_output_equals_input_profile(capsys, files):
    prob, prof, out = files
    rc, _, _ = run_cli(capsys, ["export", str(prob), str(prof), "--format", "csv", "-o", str(out / "o.csv")])
    assert rc == 0
    a = np.loadtxt(prof, delimiter=",", skiprows=1)
    b = np.loadtxt(out / "o.csv", delimiter=",", skiprows=1)
    assert np.array_equal(a, b)
