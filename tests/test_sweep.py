"""Sweeps: expansion, parallel runs, resuming after a kill, Dask executor, bad sweep files."""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import PROBLEMS
from vicopt.errors import InputError
from vicopt.sweep import load_sweep, run_sweep
from vicopt.sweep.cases import expand

SMALL = """name: small
base: {base}
task: filter
methods: [v4, v4-smooth]
mode: {mode}
samples: {samples}
seed: 3
parameters:
  beta: {beta}
  axes.x.stiffness.1.1: {k}
"""


def small_problem(tmp_path: Path) -> Path:
    p = tmp_path / "base.yaml"
    p.write_text("name: base\nrate_hz: 200\nduration_s: 3\nbeta: 10\naxes:\n  x:\n    mass: 2\n"
                 "    stiffness: [[0, 5], [0.5, 50], [2, 5]]\n    damping_ratio: 0.3\n")
    return p


def write_sweep(tmp_path, mode="grid", samples=10, beta="[5, 10, 20]", k="[20, 80]", base=None):
    base = base or small_problem(tmp_path)
    s = tmp_path / "sweep.yaml"
    s.write_text(SMALL.format(base=base.name, mode=mode, samples=samples, beta=beta, k=k))
    return s


def test_grid_expands_every_combination_into_the_problem(tmp_path):
    spec = load_sweep(write_sweep(tmp_path))
    import yaml

    cases = expand(spec, yaml.safe_load(spec.base_path.read_text()))
    assert len(cases) == 6
    assert {(c.values["beta"], c.values["axes.x.stiffness.1.1"]) for c in cases} == \
        {(b, k) for b in (5, 10, 20) for k in (20, 80)}
    c = cases[3]
    assert c.problem["beta"] == c.values["beta"]
    assert c.problem["axes"]["x"]["stiffness"][1][1] == c.values["axes.x.stiffness.1.1"]
    assert len({c.case_id for c in cases}) == 6


def test_random_mode_is_reproducible_and_in_range(tmp_path):
    s = write_sweep(tmp_path, mode="random", samples=25, beta="{low: 2, high: 40, log: true}", k="[20, 80]")
    import yaml

    spec = load_sweep(s)
    a = expand(spec, yaml.safe_load(spec.base_path.read_text()))
    b = expand(spec, yaml.safe_load(spec.base_path.read_text()))
    assert [c.values for c in a] == [c.values for c in b]
    assert all(2 <= c.values["beta"] <= 40 for c in a)


def test_sweep_table_matches_direct_runs(tmp_path):
    from vicopt.filters import filter_problem
    from vicopt.metrics import ise
    from vicopt.problem import problem_from_dict

    spec = load_sweep(write_sweep(tmp_path))
    res = run_sweep(spec, tmp_path / "out", workers=2, progress=False)
    assert res.n_cases == 6 and res.n_run == 6 and len(res.rows) == 12
    with open(res.table) as f:
        table = list(csv.DictReader(f))
    assert len(table) == 12
    row = next(r for r in table
               if r["method"] == "v4-smooth" and r["beta"] == "10" and r["axes.x.stiffness.1.1"] == "80")
    import yaml

    data = yaml.safe_load((tmp_path / "base.yaml").read_text())
    data["beta"], data["axes"]["x"]["stiffness"][1][1] = 10, 80
    prob = problem_from_dict(data)
    expected = ise(filter_problem(prob, "v4-smooth"), prob.desired_profile())
    assert float(row["ise_s"]) == pytest.approx(expected, rel=1e-12)
    assert row["v4_holds"] == "True"


def _children(pid):
    """Pids of the live child processes of ``pid`` (from /proc)."""
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                kids.append(int(d.name))
    return kids


def _gone(pids, timeout=10.0):
    """True when none of ``pids`` runs any more (zombies count as gone) within ``timeout`` s."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        alive = []
        for p in pids:
            try:
                state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except OSError:
                continue
            if state != "Z":
                alive.append(p)
        if not alive:
            return True
        time.sleep(0.05)
    return False


def test_resume_after_kill_does_not_redo_finished_cases(tmp_path):
    """Kill a running sweep after some cases have finished; the rerun only runs the rest."""
    spec_path = write_sweep(tmp_path, beta="[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]", k="[20, 40, 60, 80, 100]")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "vicopt", "sweep", str(spec_path), "-o", str(out),
                             "--workers", "1", "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    while time.time() < deadline and len(list((out / "cases").glob("*.json"))) < 5:
        time.sleep(0.05)
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert workers and _gone(workers), "a worker outlived the killed sweep"
    first = {p.name: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")}
    assert 5 <= len(first) < 60, len(first)
    r = subprocess.run([sys.executable, "-m", "vicopt", "sweep", str(spec_path), "-o", str(out), "--no-progress"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"{len(first)} reused" in r.stdout and f"{60 - len(first)} run now" in r.stdout
    after = {p.name: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")}
    assert len(after) == 60
    assert all(after[n] == t for n, t in first.items())  # finished cases untouched
    assert json.loads((out / "sweep.json").read_text())["status"] == "complete"


def test_changed_sweep_refuses_old_directory(tmp_path):
    spec = load_sweep(write_sweep(tmp_path))
    run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    other = load_sweep(write_sweep(tmp_path, beta="[7]"))
    with pytest.raises(InputError, match="different sweep"):
        run_sweep(other, tmp_path / "out", workers=1, progress=False)


def test_dask_executor(tmp_path):
    import distributed

    spec = load_sweep(write_sweep(tmp_path, beta="[5, 10]", k="[20]"))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cl:
        res = run_sweep(spec, tmp_path / "out", scheduler=cl.scheduler_address, progress=False)
    assert res.n_run == 2 and all(r["error"] == "" for r in res.rows)


@pytest.mark.parametrize("edit, field", [
    ("task: filter", "task"),
    ("mode: grid", "parameters.beta"),
    ("axes.x.stiffness.1.1", "parameters.axes.x.stiffness.9.1"),
    ("methods: [v4, v4-smooth]", "methods"),
])
def test_bad_sweep_files_exit_2(tmp_path, edit, field):
    s = write_sweep(tmp_path)
    text = s.read_text()
    if edit == "task: filter":
        text = text.replace(edit, "task: dance")
    elif edit == "mode: grid":
        text = text.replace("beta: [5, 10, 20]", "beta: {low: 1, high: 2}")
    elif edit == "methods: [v4, v4-smooth]":
        text = text.replace(edit, "methods: []")
    else:
        text = text.replace(edit, "axes.x.stiffness.9.1")
    s.write_text(text)
    r = subprocess.run([sys.executable, "-m", "vicopt", "sweep", str(s), "-o", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert field in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "results.csv").exists()


def test_shipped_sweep_file_is_valid():
    spec = load_sweep(Path(__file__).resolve().parents[1] / "sweeps" / "paper_beta_damping.yaml")
    assert spec.base_path == (PROBLEMS / "paper_1d.yaml").resolve()


def test_parquet_table(tmp_path):
    import pyarrow.parquet as pq

    spec = load_sweep(write_sweep(tmp_path, beta="[5, 10]", k="[20]"))
    res = run_sweep(spec, tmp_path / "out", workers=1, table="results.parquet", progress=False)
    t = pq.read_table(res.table).to_pylist()
    assert len(t) == 4 and {r["method"] for r in t} == {"v4", "v4-smooth"}
    assert all(isinstance(r["ise_s"], float) for r in t)
