"""Sweeps: expansion, parallel runs, resuming after a kill, Dask executor, bad sweep files."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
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


def test_resume_does_not_redo_finished_cases(tmp_path):
    """A sweep that died leaves some case files and maybe a half-written one; the rerun reuses
    exactly the finished cases (untouched) and runs the rest. Deterministic: the dead run is
    made by removing case files of a finished sweep and planting a truncated one (killing a
    live sweep is tests/test_hostile.py::test_killed_sweep_leaves_no_worker_and_resumes)."""
    spec_path = write_sweep(tmp_path, beta="[1, 2, 3, 4]", k="[20, 60, 100]")  # 12 cases
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "vicopt", "sweep", str(spec_path), "-o", str(out), "--no-progress"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    files = sorted((out / "cases").glob("*.json"))
    assert len(files) == 12
    gone, kept = files[:4], files[4:]
    truncated = files[4]  # a writer killed halfway: not valid JSON, must be redone
    for f in gone:
        f.unlink()
    truncated.write_text(truncated.read_text()[:20])
    first = {p.name: p.stat().st_mtime_ns for p in kept[1:]}
    def results():  # the table without its wall-clock column
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader((out / "results.csv").open())]

    table_before = results()
    r = subprocess.run([sys.executable, "-m", "vicopt", "sweep", str(spec_path), "-o", str(out), "--no-progress"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "7 reused" in r.stdout and "5 run now" in r.stdout, r.stdout
    after = {p.name: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")}
    assert len(after) == 12
    assert all(after[n] == t for n, t in first.items())  # finished cases untouched
    json.loads(truncated.read_text())  # rewritten whole
    assert results() == table_before  # the same results, case for case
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


LOOP_BASE = """name: loop
rate_hz: 200
duration_s: 3
beta: 10
axes:
  x: {mass: 2, stiffness: [[0, 5], [0.5, 50], [2, 5]], damping_ratio: 0.3}
loop1d:
  reference: {breakpoints: [[0, 0.3]], interpolation: linear}
  initial_position_m: 0.3
  force: {csv: force.csv, column: f, interpolation: previous}
  environment: {stiffness_n_per_m: 0, position_m: 0.25, contact: bilateral}
  tank: {initial_energy_j: 1.0, max_energy_j: 5.0, hard_cap: false}
"""


def test_sweep_parameters_reach_the_loop1d_section(tmp_path):
    """Dotted paths set the 1-D loop's fields (environment, tank, the force's CSV), every case is
    validated with them, its CSV is carried as an absolute path, and the loop the case describes
    is the one its values say (the spring changes the run, the tank settings reach the tank)."""
    import yaml

    from vicopt.problem import problem_from_dict
    from vicopt.reports.compare import tank_settings
    from vicopt.sim.loop1d import loop_inputs, simulate_1d

    (tmp_path / "force.csv").write_text("t,f\n0,1.5\n3,1.5\n")
    (tmp_path / "base.yaml").write_text(LOOP_BASE)
    (tmp_path / "sweep.yaml").write_text(
        "name: loop\nbase: base.yaml\ntask: filter\nmethods: [v4]\nparameters:\n"
        "  loop1d.environment.stiffness_n_per_m: [0, 40]\n  loop1d.tank.hard_cap: [false, true]\n")
    spec = load_sweep(tmp_path / "sweep.yaml")
    cases = expand(spec, yaml.safe_load(spec.base_path.read_text()), base_dir=tmp_path)
    assert len(cases) == 4
    for c in cases:
        assert Path(c.problem["loop1d"]["force"]["csv"]) == (tmp_path / "force.csv").resolve()
        pb = problem_from_dict(c.problem)
        assert pb.loop1d_spec.environment.stiffness_n_per_m == c.values["loop1d.environment.stiffness_n_per_m"]
        assert tank_settings(pb).hard_cap is c.values["loop1d.tank.hard_cap"]
        run = simulate_1d(pb, **loop_inputs(pb).kwargs())
        ke = c.values["loop1d.environment.stiffness_n_per_m"]
        # f_ext = the CSV's 1.5 N plus the attached spring's k_e (p - 0.25)
        np.testing.assert_allclose(run.f_ext, 1.5 + ke * (run.p - 0.25), rtol=1e-12, atol=1e-12)
        assert (run.p.min() < 0.3 - 0.2) == (ke == 0)  # alone, 1.5 N pushes the 5 N/m spring 0.3 m back
    bad = spec.model_copy(update={"parameters": {"loop1d.environment.stiffness_n_per_m": [-1.0]}})
    with pytest.raises(InputError, match=r"case 0 .*loop1d\.environment\.stiffness_n_per_m"):
        expand(bad, yaml.safe_load(spec.base_path.read_text()), base_dir=tmp_path)


def test_statuses_are_values_of_their_enums(tmp_path):
    """A case with a failing method is stored as CaseStatus.FAILED, the sweep as
    SweepStatus.FAILED_CASES; a rerun redoes exactly the failed cases (their stored status is
    what decides, not a message)."""
    from vicopt.sweep import CaseStatus, SweepStatus

    base = small_problem(tmp_path)
    s = tmp_path / "sweep.yaml"
    s.write_text(SMALL.format(base=base.name, mode="grid", samples=1, beta="[5, 10]", k="[20]")
                 .replace("methods: [v4, v4-smooth]", "methods: [v4, v9]"))
    spec = load_sweep(s)
    res = run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    assert res.status is SweepStatus.FAILED_CASES and res.n_failed == 2
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["status"] == SweepStatus.FAILED_CASES.value
    records = [json.loads(p.read_text()) for p in sorted((tmp_path / "out" / "cases").glob("*.json"))]
    assert [CaseStatus(r["status"]) for r in records] == [CaseStatus.FAILED] * 2
    again = run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    assert (again.n_reused, again.n_run, again.n_invalid) == (0, 2, 2)
    # a case file whose status is not a CaseStatus value is not reused either
    ok = load_sweep(write_sweep(tmp_path, beta="[5]", k="[20]"))
    first = run_sweep(ok, tmp_path / "ok", workers=1, progress=False)
    assert first.status is SweepStatus.COMPLETE
    case = next((tmp_path / "ok" / "cases").glob("*.json"))
    rec = json.loads(case.read_text())
    assert rec["status"] == CaseStatus.OK.value
    case.write_text(json.dumps({**rec, "status": "OK!"}))
    assert run_sweep(ok, tmp_path / "ok", workers=1, progress=False).n_invalid == 1


def test_the_loop1d_task_runs_the_loop_each_case_describes(tmp_path):
    """Task loop1d: each row is the closed loop of its case (the same figures as a direct
    closed_loop call), and a swept environment stiffness changes them."""
    import yaml

    from vicopt.filters import filter_problem
    from vicopt.problem import problem_from_dict
    from vicopt.sim.loop1d import closed_loop, tank_settings

    (tmp_path / "force.csv").write_text("t,f\n0,1.5\n3,1.5\n")
    (tmp_path / "base.yaml").write_text(LOOP_BASE)
    (tmp_path / "sweep.yaml").write_text(
        "name: loop\nbase: base.yaml\ntask: loop1d\nmethods: [raw, v4-smooth, tank]\nparameters:\n"
        "  loop1d.environment.stiffness_n_per_m: [0, 40]\n")
    spec = load_sweep(tmp_path / "sweep.yaml")
    res = run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    assert res.n_failed == 0 and len(res.rows) == 6
    cases = expand(spec, yaml.safe_load(spec.base_path.read_text()), base_dir=tmp_path)
    for row in res.rows:
        pb = problem_from_dict(next(c for c in cases if c.case_id == row["case_id"]).problem)
        if row["method"] == "tank":
            figures = closed_loop(pb, tank_params=tank_settings(pb))[1]
            assert row["tank_energy_max_J"] == figures["tank_energy_max_J"]
        else:
            prof = pb.desired_profile() if row["method"] == "raw" else filter_problem(pb, row["method"])
            figures = closed_loop(pb, profile=prof)[1]
        assert row["cl_v4_balance_min_J"] == figures["cl_v4_balance_min_J"]
    by = {(r["loop1d.environment.stiffness_n_per_m"], r["method"]): r for r in res.rows}
    assert by[(0, "raw")]["cl_v4_balance_min_J"] != by[(40, "raw")]["cl_v4_balance_min_J"]
    bad = spec.model_copy(update={"methods": ["offline"]})
    rows = run_sweep(bad, tmp_path / "bad", workers=1, progress=False).rows
    assert rows[0]["error"].startswith("InputError: methods: loop1d methods are raw, v2, v4, v4-smooth, tank")
